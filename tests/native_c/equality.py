"""How the native FMUs are compared with the pythonfmu flavour (tests/native_c/test_equality.py,
whose last test prints the equality table).

The bar: every output within 1e-12 of its peak over the run. Where the pythonfmu flavour is
itself not reproducible to that (an output that is a small difference of large terms, such as
a bogie's yaw acceleration, whose last bits follow any rounding of the state), the bar is the
rounding floor of the reference: how far the reference moves when only the rounding of its
exact discretization changes (`ROUNDING_CHANGES`: the matrix exponential of the transposed
matrix, transposed back, and of a permuted one, permuted back; mathematically the same
matrices; the floor is the larger of the two distances). Then the native output must lie
within FLOOR_FACTOR times that floor. An output that is zero over the run must be zero in both.
"""
from __future__ import annotations

import contextlib
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg

from cosim.engine.slave import FmuSlave
from fmus.adapters import adapter_class

BAR = 1e-12
#: How far above the reference's own rounding floor a native output may lie. The floor is one
#: sample of a rounding difference, the native's another: they agree to a small factor.
FLOOR_FACTOR = 4.0
#: The study's step [s] (cosim.study.model.config.STUDY_STEP_S of its coupling).
STUDY_STEP_S = 5e-4
#: The horizon of every case [s]. 2 s holds every path a case takes: more than one and a half
#: periods of the slowest input (the controller's sensors from 0.8 Hz, the plant's forces from
#: 0.9 Hz; the faster ones many), 2.5 time constants of the sensor high-pass (0.2-0.3 Hz) and over
#: a hundred of the actuator lag (16 ms), the real actuator at its 10 kN limit (asserted), input
#: derivatives from the first step, about 275 changes of a variable step's size (each a miss of
#: the plant's cache of matrices). Nor did a longer run find larger differences: over 10 s (the
#: horizon until 2026-12-25) every case's largest difference per output group was within a
#: factor 3.6 of its value over 2 s, and within 1.9 wherever it came near the 1e-12 bar.
RUN_S = 2.0

#: The output groups of the equality table, by the first matching prefix of the name.
GROUPS = (("y_a_", "alignment"), ("theta_cl_", "cross-level"), ("dy_a_", "alignment rate"),
          ("dtheta_cl_", "cross-level rate"), ("a_", "accelerations"), ("stroke", "strokes"), ("v_stroke", "strokes"), ("v_body", "sensors"),
          ("v_bogie", "sensors"), ("psi_w", "wheelset yaw"), ("v_psi_w", "wheelset yaw"), ("y_w", "wheelsets"),
          ("v_", "velocities"), ("F_", "forces"), ("", "displacements"))


def group_of(name: str) -> str:
    short = name.split(".")[-1]
    return next(g for prefix, g in GROUPS if short.startswith(prefix))


def _transposed(matrix):
    """e^(M^T)^T: the same matrix, the products summed in another order."""
    return scipy.linalg.expm(np.ascontiguousarray(matrix.T)).T


def _permuted(matrix):
    """P^T e^(P M P^T) P for a fixed permutation P: the same matrix (the 1-norms, hence the
    Pade degree and the scaling, are unchanged), the products summed in another order."""
    p = np.random.default_rng(0).permutation(matrix.shape[0])
    q = np.argsort(p)
    return scipy.linalg.expm(matrix[np.ix_(p, p)])[np.ix_(q, q)]


#: The rounding changes the floor is measured under. One change is one sample of how far a
#: rounding difference carries in this output; the native flavour's difference is another. With
#: a single sample an output's floor can fall well below its typical spread by chance (seen: a
#: bogie's yaw over 10 s, 2e-13 under one change, 7e-13 under the other), so the floor is the
#: largest of two.
ROUNDING_CHANGES = (_transposed, _permuted)


@contextlib.contextmanager
def rounding_floor(change=_transposed):
    """While active, every loaded copy of plant.discrete (the installed one and any an FMU
    bundled into this process) discretizes with `change` of the exponential: the same matrices,
    other rounding."""
    modules = {id(m): m for name, m in list(sys.modules.items()) if name.endswith("plant.discrete") and hasattr(m, "expm")}
    originals = [(module, module.expm) for module in modules.values()]
    try:
        for module, _ in originals:
            module.expm = change
        yield
    finally:
        for module, original in originals:   # the very module objects, whatever sys.modules holds now
            module.expm = original


def floor_runs(run_reference) -> list:
    """`run_reference()` (a table of the reference's outputs) under each rounding change."""
    runs = []
    for change in ROUNDING_CHANGES:
        with rounding_floor(change):
            runs.append(run_reference())
    return runs


@dataclass
class Comparison:
    """One case: per variable its peak, the native's largest difference and the floor's."""
    case: str
    names: list[str]
    peak: np.ndarray
    native: np.ndarray
    floor: np.ndarray | None = None
    notes: dict = field(default_factory=dict)

    def allowed(self) -> np.ndarray:
        bar = BAR * self.peak
        return bar if self.floor is None else np.maximum(bar, FLOOR_FACTOR * self.floor)

    def failures(self) -> list[str]:
        bad = []
        for i, name in enumerate(self.names):
            if self.peak[i] == 0.0:
                if self.native[i] != 0.0:
                    bad.append(f"{name}: zero in the reference, {self.native[i]!r} in the native FMU")
            elif not self.native[i] <= self.allowed()[i]:
                floor = "" if self.floor is None else f", reference's rounding floor {self.floor[i] / self.peak[i]:.2e}"
                bad.append(f"{name}: differs by {self.native[i] / self.peak[i]:.2e} of its peak{floor}")
        return bad

    def needs_floor(self) -> bool:
        return bool(np.any((self.peak > 0) & (self.native > BAR * self.peak)))

    def groups(self) -> dict[str, tuple[float, float] | None]:
        """Per group: the largest difference relative to peak, native and floor (NaN: not
        measured); None for a group whose outputs are all zero in the reference (and, checked
        by `failures`, in the native FMU)."""
        out = {}
        for g in dict.fromkeys(group_of(n) for n in self.names):
            idx = [i for i, n in enumerate(self.names) if group_of(n) == g and self.peak[i] > 0]
            if not idx:
                out[g] = None
                continue
            rel = self.native[idx] / self.peak[idx]
            floor = math.nan if self.floor is None else float(np.max(self.floor[idx] / self.peak[idx]))
            out[g] = (float(np.max(rel)), floor)
        return out


def compare(case: str, names: list[str], reference: np.ndarray, native: np.ndarray,
            floor: np.ndarray | None = None) -> Comparison:
    """Compare two (steps, variables) tables with the same columns."""
    peak = np.abs(reference).max(axis=0)
    result = Comparison(case, list(names), peak, np.abs(native - reference).max(axis=0))
    if floor is not None:   # one run or several (floor_runs): the largest distance of any
        runs = floor if isinstance(floor, (list, tuple)) else [floor]
        result.floor = np.max([np.abs(run - reference).max(axis=0) for run in runs], axis=0)
    return result


# ---- driving a plant or controller alone ------------------------------------------------------

class PythonFlavour:
    """The pythonfmu flavour's slave class (the adapter the pythonfmu FMU runs) in this process."""

    def __init__(self, model_identifier: str):
        self.slave = adapter_class(model_identifier)(instance_name=f"python_{model_identifier}")
        self.vr = {v.name: vr for vr, v in self.slave.vars.items()}

    def init(self, integers: dict, reals: dict, stop_time: float):
        s = self.slave
        s.setup_experiment(0.0, stop_time, None)
        strings = {n: v for n, v in integers.items() if isinstance(v, str)}   # e.g. the track's profile_file
        integers = {n: v for n, v in integers.items() if n not in strings}
        if strings:
            s.set_string([self.vr[n] for n in strings], list(strings.values()))
        if integers:
            s.set_integer([self.vr[n] for n in integers], list(integers.values()))
        if reals:
            s.set_real([self.vr[n] for n in reals], list(reals.values()))
        s.enter_initialization_mode()
        s.exit_initialization_mode()

    def run(self, inputs, outputs, u, steps_s, derivatives):
        """The calls the pythonfmu FMU's binary makes on this slave, one by one."""
        s = self.slave
        ins = [self.vr[n] for n in inputs]
        outs = [self.vr[n] for n in outputs]
        orders = [1] * len(ins)
        rows, t = [], 0.0
        for k, h in enumerate(steps_s.tolist()):
            s.set_real(ins, u[k].tolist())
            if derivatives is not None:
                s.set_real_input_derivatives(ins, orders, derivatives[k].tolist())
            rows.append(s.get_real(outs))
            s.do_step(t, h)
            t += h
        s.set_real(ins, u[len(steps_s)].tolist())
        rows.append(s.get_real(outs))
        return np.array(rows)

    def close(self):
        pass


class NativeFlavour:
    """A native FMU through fmpy's loaded library, with the exchange calls our master makes
    (`FmuSlave.reader`/`writer`/`derivative_writer`/`stepper`: the same fmi2SetReal,
    fmi2SetRealInputDerivatives, fmi2GetReal and fmi2DoStep, each status checked, without
    fmpy's per-call argument conversion, which cost more than the native FMU's step)."""

    def __init__(self, fmu: Path, name: str = "native"):
        self.f = FmuSlave(name, fmu)
        self.f.instantiate()
        self.vr = {v.name: v.valueReference for v in self.f.md.modelVariables}

    def init(self, integers: dict, reals: dict, stop_time: float):
        self.f.initialize(0.0, stop_time, {**integers, **reals})

    def run(self, inputs, outputs, u, steps_s, derivatives):
        ins, outs = np.zeros(len(inputs)), np.zeros(len(outputs))
        d_ins = np.zeros(len(inputs))
        write = self.f.writer([self.vr[n] for n in inputs], ins, np.arange(len(inputs)))
        write_derivatives = None if derivatives is None else \
            self.f.derivative_writer([self.vr[n] for n in inputs], d_ins, np.arange(len(inputs)))
        read = self.f.reader([self.vr[n] for n in outputs], outs, np.arange(len(outputs)))
        step = self.f.stepper()
        rows = np.empty((len(steps_s) + 1, len(outputs)))
        t = 0.0
        for k, h in enumerate(steps_s.tolist()):
            ins[:] = u[k]
            write(t)
            if write_derivatives is not None:
                d_ins[:] = derivatives[k]
                write_derivatives(t)
            read(t)
            rows[k] = outs
            step(t, h)
            t += h
        ins[:] = u[len(steps_s)]
        write(t)
        read(t)
        rows[len(steps_s)] = outs
        return rows

    def close(self):
        self.f.free()


def drive(flavour, inputs: list[str], outputs: list[str], u: np.ndarray, steps_s: np.ndarray,
          integers: dict, reals: dict, derivatives: np.ndarray | None = None) -> np.ndarray:
    """Run a flavour: at point k set the inputs u[k] (and their derivatives[k], if given), read
    the outputs, step by steps_s[k]. Returns the outputs at every point (steps + 1 rows).
    `integers` may hold String parameters too (their values are str)."""
    stop = float(np.sum(steps_s))
    flavour.init(integers, reals, stop * (1 + 1e-12))
    try:
        return flavour.run(inputs, outputs, u, steps_s, derivatives)
    finally:
        flavour.close()


def markdown_table(comparisons: list[Comparison]) -> str:
    """The equality table: per case and output group, the largest difference relative to peak
    (the reference's rounding floor in brackets where it was measured; "0 = 0": the group's
    outputs are zero in both)."""
    groups = list(dict.fromkeys(g for c in comparisons for g in c.groups()))
    lines = ["| case | " + " | ".join(groups) + " |", "|---|" + "---:|" * len(groups)]
    for c in comparisons:
        cells = []
        for g in groups:
            value = c.groups().get(g, ())
            if value == ():
                cells.append("")
            elif value is None:
                cells.append("0 = 0")
            elif math.isnan(value[1]):
                cells.append(f"{value[0]:.1e}")
            else:
                cells.append(f"{value[0]:.1e} ({value[1]:.1e})")
        lines.append(f"| {c.case} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
