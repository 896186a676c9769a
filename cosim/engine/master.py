"""The co-simulation master: runs the components of an `.ssp` system, FMUs on fmpy by default.

    result = run(RunConfig(Path("fmus/RailVehicle.ssp"), stop_time=10.0, algorithm="jacobi"))

`run` reads the `.ssd` (the only place the wiring comes from), checks every connector,
connection and start value against the FMUs' model descriptions (types, the FMI types'
ranges, the declared min/max; values in another unit converted), makes one slave per
component (``FmuSlave``; an in-process ``slave_factory`` makes the monolithic reference), and
hands them to an :class:`~cosim.engine.execution.Execution` with the chosen coupling
algorithm, a recorder, a progress bar and a divergence watch. Bad configuration raises
ValueError before any FMU binary is loaded (`check_run` makes the same checks alone); an FMU
that refuses its start values at initialization ends the run ``refused`` (bad input, nothing
ran); what a slave does mid-run ends the run with status "partial" (or "diverged") and the
reason, never an exception.
"""
from __future__ import annotations

import math
import shutil
import tempfile
import time as _time
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

from cosim.fmi_rules import settable

from . import ssp
from .algorithms import make_algorithm
from .blas import one_blas_thread
from .execution import Execution, check_exchange_loop
from .interface import check_replacement, declared_range, load_model_description, typed_value
from .observers import DivergenceWatch, InterruptWatch, Observer, ProgressBar
from .recorders import MemoryRecorder, Recorder
from .results import RunResult
from .slave import FmuSlave

#: slave_factory(component name, FMU file, work folder, model_description=...) -> a slave
#: (FmuSlave by default); ``model_description`` is the FMU's, read once by the checks before it.
SlaveFactory = Callable[..., object]


@dataclass
class RunConfig:
    """What to run. Times in s; overrides as {component: {variable: value}}; `record` names
    "component.variable" (None: every output of every component)."""
    ssp_path: Path
    stop_time: float | None = None       # None: the .ssd's DefaultExperiment
    step_size: float | None = None       # None: the .ssd's step (default 1 ms)
    start_time: float | None = None
    algorithm: str = "gauss-seidel"
    order: tuple[str, ...] | None = None  # None: the order of the components in the .ssd
    overrides: dict[str, dict[str, float | int | bool | str]] = field(default_factory=dict)
    record: list[str] | None = None
    progress: bool | None = None          # None: a bar on a terminal for runs over ~2 s
    replace: dict[str, Path] = field(default_factory=dict)   # component -> another FMU to use
    exchange_loop: str = "auto"           # "auto": the fixed steps in C where it can, "python": in Python

    def to_json(self) -> dict:
        return {"ssp": str(self.ssp_path), "stop_time_s": self.stop_time, "step_size_s": self.step_size,
                "start_time_s": self.start_time, "algorithm": self.algorithm,
                "order": list(self.order) if self.order else None, "overrides": self.overrides,
                "record": self.record, "replace": {c: str(p) for c, p in self.replace.items()},
                "exchange_loop": self.exchange_loop}


@dataclass(frozen=True)
class TimeGrid:
    """The communication points start + k*step, k = 0..n_steps [s]."""
    start: float
    stop: float
    step: float
    n_steps: int


#: The most macro steps a run may have: k must count exactly in a double (t_k = start + k*h).
MAX_STEPS = 2**53
#: A step must be at least this many units in the last place of the run's largest time, so that
#: every communication point is a time of its own, exact to 0.1 % of a step.
MIN_STEP_ULPS = 1000


class CosimWarning(UserWarning):
    """Something a run goes on with but the user should know (an input no connection drives)."""


def time_grid(system: ssp.System, config: RunConfig) -> TimeGrid:
    """The run's time grid from the config, else the `.ssd`'s experiment; ValueError if bad."""
    try:
        start = system.start_time if config.start_time is None else float(config.start_time)
        stop = system.stop_time if config.stop_time is None else float(config.stop_time)
        h = system.step_size if config.step_size is None else float(config.step_size)
    except (TypeError, ValueError):
        raise ValueError(f"start, stop and step times {config.start_time!r}, {config.stop_time!r}, "
                         f"{config.step_size!r} are not allowed: must be numbers [s]") from None
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"step size = {h!r} s is not allowed: must be finite and > 0")
    if not (np.isfinite(start) and np.isfinite(stop) and stop > start):
        raise ValueError(f"stop time = {stop!r} s is not allowed: must be finite and > start time {start!r} s")
    resolution = MIN_STEP_ULPS * math.ulp(max(abs(start), abs(stop)))
    if h < resolution:
        raise ValueError(f"step size = {h!r} s is not allowed: at t = {max(abs(start), abs(stop))!r} s the "
                         f"communication points would not be distinct times; must be >= {resolution:.3g} s")
    n_steps = int(round((stop - start) / h))
    if n_steps >= MAX_STEPS:
        raise ValueError(f"stop time = {stop!r} s with step size = {h!r} s is not allowed: {n_steps:.3g} steps, "
                         f"a run has fewer than 2**53 = {MAX_STEPS:.3g}")
    if abs(n_steps * h - (stop - start)) > 1e-9 * max(1.0, abs(stop)):
        raise ValueError(f"stop time - start time = {stop - start!r} s is not allowed: must be a whole number of "
                         f"steps of {h!r} s")
    return TimeGrid(start, stop, h, n_steps)


def _variables(component) -> dict:
    """name -> ScalarVariable of a slave or of an fmpy ModelDescription."""
    if hasattr(component, "variables"):
        return component.variables
    return {v.name: v for v in component.modelVariables}


def start_values(system: ssp.System, components: dict, overrides: dict) -> dict[str, dict]:
    """The .ssd's parameter values merged with the user's overrides, every name and value
    checked against its variable (type, the type's range, the declared min/max).
    ``components`` maps component name -> its slave or its FMU's model description."""
    merged = {c.name: dict(c.parameters) for c in system.components}
    sources = input_sources(system)
    for comp, values in overrides.items():
        if comp not in components:
            raise ValueError(f"override for unknown component {comp!r}; components: {sorted(components)}")
        variables = _variables(components[comp])
        may_set = {n for n, v in variables.items() if settable(v.causality, v.variability)}
        for var, value in values.items():
            if var not in may_set:
                raise ValueError(f"override {comp}.{var}: no such parameter; parameters of {comp!r}: "
                                 f"{sorted(n for n in may_set if variables[n].causality == 'parameter')}")
            if (comp, var) in sources:
                raise ValueError(f"override {comp}.{var}: it is an input driven by {'.'.join(sources[comp, var])}, "
                                 "which sets it at every communication point: a value given here would never count")
            merged[comp][var] = typed_value(variables[var], value, f"{comp}.{var}")
    return merged


def _replacements(system: ssp.System, fmu_paths: dict[str, Path], replace: dict[str, Path]) -> dict[str, Path]:
    """Check each replacement FMU against the interface the system uses of the original."""
    names = [c.name for c in system.components]
    out = {}
    for comp, path in replace.items():
        if comp not in names:
            raise ValueError(f"--replace {comp}: no such component; components: {names}")
        original = load_model_description(fmu_paths[comp], comp)
        used = {k.start_connector for k in system.connections if k.start_component == comp}
        used |= {k.end_connector for k in system.connections if k.end_component == comp}
        used |= set(system.component(comp).parameters)
        check_replacement(comp, original, Path(path), used)
        out[comp] = Path(path)
    return out


def member_name(ssp_path: Path, system: ssp.System, component: str) -> str:
    """A component's FMU as the user knows it: the .ssp's member, ``fmus/RailVehicle.ssp!resources/X.fmu``."""
    return f"{ssp_path}!{system.component(component).source}"


def input_sources(system: ssp.System) -> dict[tuple[str, str], tuple[str, str]]:
    """(component, input) -> (component, output) that drives it, from the `.ssd`'s connections."""
    return {(k.end_component, k.end_connector): (k.start_component, k.start_connector)
            for k in system.connections}


def fmu_slave(name: str, fmu_path: Path, work_dir: Path, model_description=None) -> FmuSlave:
    """The default slave factory: the FMU itself, on fmpy."""
    return FmuSlave(name, fmu_path, work_dir / "fmus", model_description=model_description)


@dataclass
class Prepared:
    """A run checked and ready to load: the system (parameter values in the FMUs' units), the
    FMU file and model description of each component, the run order, the start values and
    the warnings (inputs no connection drives)."""
    system: ssp.System
    fmu_paths: dict[str, Path]
    descriptions: dict
    order: list[str]
    values: dict[str, dict]
    warnings: list[str]


def prepare(config: RunConfig, system: ssp.System, work_dir: Path) -> Prepared:
    """Every check of a run against the FMUs' model descriptions, with no FMU binary loaded:
    the FMUs are extracted into ``work_dir``; ValueError for bad configuration."""
    names = [c.name for c in system.components]
    order = list(config.order) if config.order else names
    if sorted(order) != sorted(names):
        raise ValueError(f"order = {order} is not allowed: must name each component once: {names}")
    fmu_paths = ssp.extract_ssp(Path(config.ssp_path), work_dir / "ssp")
    fmu_paths.update(_replacements(system, fmu_paths, config.replace))
    descriptions = {c: load_model_description(fmu_paths[c], f"component {c!r}",
                                              None if c in config.replace else member_name(config.ssp_path, system, c))
                    for c in order}
    system = ssp.check_system(system, descriptions)
    for (c, var), _ in input_sources(system).items():
        if _variables(descriptions[c])[var].type != "Real":
            raise ValueError(f"connection to {c}.{var}: only Real connections are supported")
    values = start_values(system, descriptions, config.overrides)
    return Prepared(system, fmu_paths, descriptions, order, values,
                    ssp.unconnected_inputs(system, descriptions, values))


def load_slaves(config: RunConfig, system: ssp.System, work_dir: Path,
                slave_factory: SlaveFactory = fmu_slave) -> dict:
    """One slave per component of the `.ssd`, in run order, everything checked first."""
    prepared = prepare(config, system, work_dir)
    return {c: slave_factory(c, prepared.fmu_paths[c], work_dir, model_description=prepared.descriptions[c])
            for c in prepared.order}


def check_run(config: RunConfig) -> None:
    """The checks `run` makes before it loads anything (the algorithm, the time grid, the
    `.ssd` against the FMUs, every start value), alone: ValueError for bad configuration. For
    a study that must refuse bad input before its first run."""
    make_algorithm(config.algorithm)
    time_grid(ssp.read_ssp(Path(config.ssp_path)), config)
    system, descriptions = _checked(config)
    start_values(system, descriptions, config.overrides)


def result_shape(config: RunConfig) -> tuple[int, int]:
    """(rows, columns) of the table a run of ``config`` records: a row per communication point,
    the time and every recorded output (``config.record``, else every output of every FMU)."""
    grid = time_grid(ssp.read_ssp(Path(config.ssp_path)), config)
    if config.record:
        outputs = len(config.record)
    else:
        _, descriptions = _checked(config)
        outputs = sum(1 for md in descriptions.values() for v in md.modelVariables if v.causality == "output")
    return grid.n_steps + 1, 1 + outputs


def checked_system(config: RunConfig) -> ssp.System:
    """The `.ssd` of ``config`` checked against its FMUs (and replacements), every parameter
    value converted to the unit its FMU declares: the values a run starts from."""
    return _checked(config)[0]


def _checked(config: RunConfig):
    path = Path(config.ssp_path).resolve()
    stat = path.stat()
    return _described_system(path, stat.st_mtime_ns, stat.st_size,
                             tuple(sorted((c, str(p)) for c, p in config.replace.items())),
                             tuple(config.order) if config.order else None)


@lru_cache(maxsize=8)
def _described_system(path: Path, mtime_ns: int, size: int, replace: tuple, order: tuple | None):
    """(checked system, model descriptions) of an .ssp file, cached by its path and stamp."""
    with tempfile.TemporaryDirectory(prefix="cosim_check_") as tmp:
        config = RunConfig(path, replace={c: Path(p) for c, p in replace}, order=order)
        prepared = prepare(config, ssp.read_ssp(path), Path(tmp))
    return prepared.system, prepared.descriptions


def output_ranges(slaves: dict) -> dict[str, tuple[float | None, float | None]]:
    """"component.output" -> the (min, max) its FMU declares, for every Real output that has one."""
    ranges = {}
    for c, slave in slaves.items():
        for name in slave.real_outputs():
            lo, hi = declared_range(slave.variables[name])
            if lo is not None or hi is not None:
                ranges[f"{c}.{name}"] = (lo, hi)
    return ranges


def run(config: RunConfig, observers: list[Observer] = (), manipulators=(),
        slave_factory: SlaveFactory = fmu_slave, recorder: Recorder | None = None,
        work_root: Path | None = None) -> RunResult:
    """Run the system of `config.ssp_path`; results are kept (status "partial") on failure.

    ``observers`` are added to the recorder, the progress bar and the divergence watch;
    ``slave_factory`` makes the slaves (default: the FMUs on fmpy); ``recorder`` records the
    run (default: a MemoryRecorder of ``config.record``); the result holds what the recorder
    holds in memory (`Recorder.table`: a StreamingCsvRecorder's rows are on disk). Raises ValueError
    for bad configuration before anything is loaded, and nothing after that: an FMU that
    refuses its start values gives a result with ``refused`` set, a failure mid-run the error
    in `RunResult.error`. Every input no connection drives is a CosimWarning. The run's work
    folder (the FMUs unpacked) is made in ``work_root`` (None: the temporary directory) and
    removed at the end; a Dask worker gives its own folder, which goes with the worker even
    when the worker is ended in the middle of a run."""
    with one_blas_thread():   # the same numbers in this process and on a Dask worker (cosim.engine.blas)
        return _run(config, observers, manipulators, slave_factory, recorder, work_root)


def _run(config: RunConfig, observers, manipulators, slave_factory: SlaveFactory,
         recorder: Recorder | None, work_root: Path | None) -> RunResult:
    make_algorithm(config.algorithm)   # a bad name fails before anything is read, as a bad loop does
    check_exchange_loop(config.exchange_loop)
    system = ssp.read_ssp(Path(config.ssp_path))
    grid = time_grid(system, config)
    work_dir = Path(tempfile.mkdtemp(prefix="cosim_", dir=work_root))
    wall0 = _time.perf_counter()
    slaves = {}
    try:
        prepared = prepare(config, system, work_dir)
        for text in prepared.warnings:
            warnings.warn(text, CosimWarning, stacklevel=2)
        try:
            slaves = {c: slave_factory(c, prepared.fmu_paths[c], work_dir, model_description=prepared.descriptions[c])
                      for c in prepared.order}
            recorder = MemoryRecorder(config.record) if recorder is None else recorder
            algorithm = make_algorithm(config.algorithm)
            execution = Execution(slaves, input_sources(prepared.system), algorithm,
                                  [recorder, ProgressBar(config.progress), *observers,
                                   DivergenceWatch(output_ranges(slaves)), InterruptWatch()], manipulators,
                                  exchange_loop=config.exchange_loop)
            outcome = execution.run(grid.start, grid.stop, grid.step, grid.n_steps, prepared.values)
        except BaseException:
            for slave in slaves.values():   # the loop frees them itself; this is for what failed before it
                slave.free()
            raise
    finally:
        shutil.rmtree(work_dir, ignore_errors=True)
    values = prepared.values
    cfg = config.to_json() | {"start_time_s": grid.start, "stop_time_s": grid.stop, "step_size_s": grid.step,
                              "order": list(slaves), "parameters": values,
                              "algebraic_loops_broken_at": outcome.broken_loops,
                              "slaves": sorted({s.kind for s in slaves.values()}),
                              "exchange_loop_used": "c" if execution.loop is not None else "python",
                              "warnings": prepared.warnings}
    time, data = recorder.table()
    return RunResult(time=time, names=list(recorder.names), units=list(recorder.units), data=data,
                     status=outcome.status, error=outcome.error, config=cfg,
                     wall_time_s=_time.perf_counter() - wall0, step_size=grid.step,
                     interrupted=outcome.interrupted, refused=outcome.refused,
                     points=outcome.points, last_time=outcome.last_time)
