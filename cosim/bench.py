"""`make bench`: what a macro step costs, as ratios measured side by side in one run.

    python -m cosim.bench [--repeats 7] [--seconds 4] [--ssp fmus/RailVehicle.ssp] [--out docs/performance.md]
    python -m cosim.bench --studies [--repeats 3] [--seconds 10]    # the study engine: cosim.bench_studies

Prints a table and writes it, with the machine and the method, into `docs/performance.md`
(between the `bench:begin` / `bench:end` markers; the hand-written text around them stays).

Contenders, each timed once per round, rounds interleaved (the order rotates every round), so
that the noise of a shared machine hits all of them alike; figures are medians over the rounds,
ratios are medians of the per-round ratios:

- our master (`cosim.engine.master.run`, Gauss-Seidel and Jacobi, its fixed steps made by the
  compiled loop, `cosim.engine.compiled`; "Python loop": the same run with the steps made in
  Python, `exchange_loop="python"`) on the `.ssp`'s three FMUs. Its cost
  per macro step is the wall time of the steps from t = 0.5 s to the end of one complete run,
  per step, taken by an observer (`Stopwatch`): loading, initializing and the first steps stay
  out, as in libcosim's child below (the differential timing of a long and a short run, used
  before, lost a fast loop's 10 ms of stepping in the initialization's noise);
- OSP libcosim (libcosimpy) running the same `.ssp` at the same step, in a child Python kept
  alive for the whole bench (as in the tests: a crash there must not end the bench). The child
  times `execution.step(n)` itself, after a warm-up, with and without a time-series observer
  on every Real output (what our master records);
- the same three on trivial FMUs with the same interface (names, inputs, outputs, declared
  dependencies) whose `do_step` does nothing and whose get/set are a C-level map over a list,
  with our pythonfmu binary: the cost of the FMI calls and of the master alone;
- a hand loop of the same raw ctypes calls (fmi2GetReal/SetReal/DoStep, preallocated arrays,
  no checks, no copies) on the trivial FMUs: the bare FMI-call cost;
- the monolithic reference (`cosim.study.evaluation.reference.run_reference`: the adapters in-process through the same algorithm), per step the same way;
- per call: one fmi2DoStep and one fmi2GetReal of all outputs of each FMU, through fmpy's
  FMU2Slave and as the bare ctypes call the master makes;
- the same system on the native C FMUs (`--native-ssp`, default fmus/native/RailVehicle.ssp):
  our master (Gauss-Seidel, Jacobi), the hand loop, libcosim, the hand
  loop's calls as a C program (`cosim.bench_c_loop.CLoop`: dlopen, no master, no Python, the
  floor of any host of these FMUs) and the same Gauss-Seidel step with no FMI at all
  (`PlainCLoop`: the models' C called directly, values copied between their arrays; the floor
  of the arithmetic), with the native FMUs' per-call costs; libcosim without and with its
  observer, and our master, against the per-step goals of the native FMUs (`NATIVE_GOALS`).
"""
from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .bench_common import interleaved_rounds, machine, write_markdown
from .engine.observers import Observer

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SSP = ROOT / "fmus" / "RailVehicle.ssp"
DEFAULT_NATIVE_SSP = ROOT / "fmus" / "native" / "RailVehicle.ssp"
DEFAULT_OUT = ROOT / "docs" / "performance.md"
SHORT_S = 0.5            # the short run of the differential timing [s]
LIBCOSIM_LIMIT_S = 9.5   # libcosim's track profile covers 10 s (+1 s margin): rebuild before that
WARMUP_STEPS = 1000       # libcosim's first few hundred steps are slow (first expm, caches)
#: The step the bench times at [s]: a step costs the same whatever its length, and at 1 ms the
#: timed runs, libcosim's warm-up and its 10 s of track stay as this module says.
BENCH_STEP_S = 1e-3
TRIVIAL = {"track": "TrivialTrack", "plant": "TrivialPlant", "controller": "TrivialController"}
GOAL_VS_LIBCOSIM = 2.0   # libcosim / our master, per step, at least
GOAL_VS_BARE = 1.5       # our master / bare FMI calls (trivial FMUs), per step, at most
#: Per macro step on the native FMUs, at most [s] (absolute: they hold on this kind of machine
#: only): (contender, goal, what it is).
NATIVE_GOALS = (("native: master GS", 10e-6, "our master, Gauss-Seidel, every output recorded"),
                ("native: libcosim + observer", 5e-6, "libcosim, an observer on every output"),
                ("native: libcosim", 5e-6, "libcosim, no observer (its best case)"))


# --- trivial FMUs ---------------------------------------------------------------------------

TRIVIAL_SLAVE = '''\
"""Benchmark slave: the interface of {real}, no model. get/set are a C-level map over a list."""
from xml.etree.ElementTree import SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

INPUTS = {inputs!r}
OUTPUTS = {outputs!r}
DEPENDS = {depends!r}


class {cls}(Fmi2Slave):
    description = "benchmark: the interface of {real}, a do_step that does nothing"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._v = [0.0] * (len(INPUTS) + len(OUTPUTS))   # indexed by value reference
        for name in INPUTS:
            self._add(name, Fmi2Causality.input, 0.0)
        for name in OUTPUTS:
            self._add(name, Fmi2Causality.output, None)

    def _add(self, name, causality, start):
        i = len(self.vars)
        self.register_variable(Real(name, causality=causality, variability=Fmi2Variability.continuous,
                                    start=start, getter=lambda: self._v[i],
                                    setter=lambda v: self._v.__setitem__(i, v)), nested=False)

    def get_real(self, vrs):
        return list(map(self._v.__getitem__, vrs))

    def set_real(self, vrs, values):
        list(map(self._v.__setitem__, vrs, values))

    def do_step(self, current_time, step_size):
        return True

    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        index = {{v.name: i + 1 for i, v in enumerate(self.vars.values())}}
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for name in OUTPUTS:
            deps = " ".join(str(index[d]) for d in DEPENDS[name])
            SubElement(outputs, "Unknown", index=str(index[name]), dependencies=deps)
            SubElement(initial, "Unknown", index=str(index[name]), dependencies=deps)
        return root
'''


def _interface(fmu: Path) -> tuple[list[str], list[str], dict[str, list[str]]]:
    """Real inputs, outputs (in value-reference order) and each output's direct inputs."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    depends = {u.variable.name: [d.name for d in (u.dependencies or []) if d.causality == "input"]
               for u in md.outputs}
    return inputs, outputs, depends


def build_trivial_system(real_ssp: Path, work: Path) -> Path:
    """Trivial twins of the `.ssp`'s FMUs (our pythonfmu binary installed) and their `.ssp`."""
    from pythonfmu.builder import FmuBuilder

    from fmus.pythonfmu_binary.build import build_library, install_into_fmu

    from .engine import ssp
    system = ssp.read_ssp(real_ssp)
    real = ssp.extract_ssp(real_ssp, work / "real")
    pyfmi2cs_so = build_library(work / "pyfmi2cs.so")
    fmus, components = {}, []
    for c in system.components:
        cls = TRIVIAL[c.name]
        inputs, outputs, depends = _interface(real[c.name])
        src = work / f"src_{cls}"
        src.mkdir()
        module = f"bench_trivial_{c.name}"     # unique module names: one process loads all three
        script = src / f"{module}.py"
        script.write_text(TRIVIAL_SLAVE.format(real=real[c.name].name, cls=cls, inputs=inputs,
                                               outputs=outputs, depends=depends))
        saved = list(sys.path)
        try:
            fmu = Path(FmuBuilder.build_FMU(script, dest=work / "trivial"))
        finally:
            sys.path[:] = saved
            sys.modules.pop(module, None)
        install_into_fmu(fmu, pyfmi2cs_so)
        fmus[f"resources/{cls}.fmu"] = fmu
        components.append(ssp.Component(c.name, f"resources/{cls}.fmu", {}))
    trivial = ssp.System("Trivial" + system.name, tuple(components), system.connections,
                         system.start_time, system.stop_time, system.step_size)
    return ssp.write_ssp(trivial, fmus, work / "Trivial.ssp")


# --- libcosim, in a child Python ------------------------------------------------------------

def libcosim_worker(ssp_path: str, observe: bool, step_ns: int, all_cores: bool) -> int:
    """The child: reads "n" lines, answers "BENCH <ns for n steps> <steps done>"; "quit" ends.
    With `all_cores` it undoes the bench's pinning before libcosim starts its thread pool."""
    import gc
    if all_cores:
        os.sched_setaffinity(0, range(os.cpu_count()))

    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    state = {}

    def build():
        state.clear()
        gc.collect()
        execution = CosimExecution.from_ssp_file(ssp_path)   # the step of the OSP annotation
        observed = 0
        if observe:
            observer = CosimObserver.create_time_series()     # keeps every sample, like our data array
            execution.add_observer(observer)
            for i in range(execution.num_slaves()):
                for v in execution.slave_variables(i):
                    if (v.causality == CosimVariableCausality.OUTPUT.value
                            and v.type == CosimVariableType.REAL.value):
                        if not observer.start_time_series(i, v.reference, CosimVariableType.REAL):
                            raise RuntimeError("start_time_series failed")
                        observed += 1
            state["observer"] = observer
        state["execution"] = execution
        if not execution.step(WARMUP_STEPS):
            raise RuntimeError("libcosim: warm-up steps failed")
        return observed

    observed = build()
    print(f"BENCH ready {observed}", flush=True)
    for line in sys.stdin:
        if line.strip() == "quit":
            break
        n = int(line)
        now = state["execution"].status().current_time
        if now + n * step_ns > LIBCOSIM_LIMIT_S * 1e9:
            build()
            now = state["execution"].status().current_time
        t0 = time.perf_counter_ns()
        ok = state["execution"].step(n)
        elapsed = time.perf_counter_ns() - t0
        done = (state["execution"].status().current_time - now) // step_ns
        print(f"BENCH {elapsed if ok else -1} {done}", flush=True)
    state.clear()
    gc.collect()   # fmi2Terminate / fmi2FreeInstance while Python still runs
    return 0


class LibcosimChild:
    """A libcosim execution of one `.ssp` in a child Python, stepped on request."""

    def __init__(self, ssp_path: Path, observe: bool, step_s: float, all_cores: bool = False):
        self.step_ns = int(round(step_s * 1e9))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cosim.bench", "--libcosim-worker", str(ssp_path),
             "--step-ns", str(self.step_ns)] + (["--observe"] if observe else [])
            + (["--all-cores"] if all_cores else []),
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            cwd=str(ROOT), env=dict(os.environ, PYTHONPATH=str(ROOT)))
        self.observed = int(self._reply()[1])

    def _reply(self) -> list[str]:
        for line in self.proc.stdout:
            if line.startswith("BENCH "):
                return line.split()[1:]
        raise RuntimeError(f"libcosim child ended with {self.proc.wait()}")

    def per_step(self, steps: int) -> float:
        self.proc.stdin.write(f"{steps}\n")
        self.proc.stdin.flush()
        ns, done = (int(x) for x in self._reply())
        if ns < 0 or done != steps:
            raise RuntimeError(f"libcosim: {steps} steps asked, {done} done, ok = {ns >= 0}")
        return ns * 1e-9 / steps

    def close(self):
        try:
            self.proc.stdin.write("quit\n")
            self.proc.stdin.close()
            self.proc.wait(timeout=60)
        except Exception:
            self.proc.kill()


# --- our master, the hand loop, the reference -----------------------------------------------

class Stopwatch(Observer):
    """An observer that times a run's stepping alone: the wall time from the first point it sees
    at or after ``from_point`` to the run's last point, per macro step between them. Loading,
    initializing and the first steps (the first matrix exponentials, caches) stay out, as they
    do in libcosim's child, which times `execution.step(n)` after a warm-up. It takes the
    compiled loop's blocks whole (a block is seen at its last point)."""

    def __init__(self, from_point: int):
        self.from_point = from_point
        self.first = self.last = None

    def start(self, info):
        self.first = self.last = None
        self._final = info.n_steps

    def observe(self, k, t, signals):
        if k == self.from_point or k == self._final:   # two comparisons a point: the Python loop stays as it is
            self._mark(k)

    def observe_block(self, k, times, table):
        if k + times.size - 1 >= self.from_point:
            self._mark(k + times.size - 1)

    def _mark(self, k: int) -> None:
        now = time.perf_counter()
        if self.first is None:
            self.first = (k, now)
        self.last = (k, now)

    def per_step(self) -> float:
        (k0, t0), (k1, t1) = self.first, self.last
        return (t1 - t0) / (k1 - k0)


def _per_step(run_with, long_s: float, label: str) -> float:
    """Seconds per macro step of ``run_with(stop_time, observers)`` (a complete run returning a
    RunResult), timed by a `Stopwatch` from t = SHORT_S to the end: the steps the other
    contenders time."""
    watch = Stopwatch(round(SHORT_S / BENCH_STEP_S))
    result = run_with(long_s, [watch])
    if result.status != "complete":
        raise RuntimeError(f"{label} failed: {result.error}")
    return watch.per_step()


def master_per_step(ssp_path: Path, algorithm: str, long_s: float, overrides: dict,
                    exchange_loop: str = "auto") -> float:
    """Seconds per macro step of `cosim.engine.master.run` (``exchange_loop`` as RunConfig's:
    "auto" makes the steps in C where it can, "python" in Python)."""
    from .engine.master import RunConfig, run
    return _per_step(lambda stop, observers: run(RunConfig(ssp_path, stop_time=stop, algorithm=algorithm,
                                                           overrides=overrides, progress=False,
                                                           exchange_loop=exchange_loop), observers=observers),
                     long_s, f"master run on {ssp_path.name}")


def reference_per_step(ssp_path: Path, long_s: float, overrides: dict) -> float:
    """Seconds per macro step of the monolithic reference (in-process slaves, same algorithm)."""
    from .engine.master import RunConfig
    from .study.evaluation.reference import run_reference
    return _per_step(lambda stop, observers: run_reference(RunConfig(ssp_path, stop_time=stop, overrides=overrides,
                                                                     progress=False), observers=observers),
                     long_s, "reference run")


class Loaded:
    """The `.ssp`'s FMUs instantiated and initialized through the engine's public API, with an
    algorithm's exchange plan as bare ctypes calls (for the hand loop and the per-call costs)."""

    def __init__(self, ssp_path: Path, work: Path, algorithm: str = "gauss-seidel"):
        from .engine import ssp
        from .engine.algorithms import Coupling, Read, make_algorithm
        from .engine.master import RunConfig, input_sources, load_slaves, start_values
        self.system = ssp.read_ssp(ssp_path)
        self.instances = load_slaves(RunConfig(ssp_path), self.system, work)
        values = start_values(self.system, self.instances, {})
        for name, slave in self.instances.items():
            slave.initialize(self.system.start_time, self.system.stop_time, values[name])
        self.start_values = values
        coupling = Coupling(self.instances, input_sources(self.system))
        self.calls = []   # (ctypes function, component, vr array, n, value array)
        self.plan = []    # the same calls as (component, "get" or "set", value references): the C loop's
        for op in make_algorithm(algorithm).plan(coupling):
            slave = self.instances[op.component]
            names = op.outputs if isinstance(op, Read) else [i for i, _ in coupling.connected_inputs(op.component)]
            if names:
                kind, vrs = "get" if isinstance(op, Read) else "set", [slave.vr(n) for n in names]
                self.calls.append(slave.raw_call(kind, vrs))
                self.plan.append((op.component, kind, vrs))
        self.steps = [slave.raw_step() for slave in self.instances.values()]
        self.outputs, self.inputs = (
            {c: [v.name for v in s.md.modelVariables if v.causality == causality] for c, s in self.instances.items()}
            for causality in ("output", "input"))
        # Every timing starts again from the state at the start time (fmi2SetFMUstate, untimed),
        # so that the track stays on its profile however many rounds are run; an FMU steps only
        # from its current time.
        self._initial = [(s.fmu, s.fmu.getFMUstate()) for s in self.instances.values()]
        self._check_calls(self.system.start_time)   # the hand loop checks nothing: these must work

    def restart(self) -> None:
        """Every FMU back to its state at the start time."""
        for fmu, state in self._initial:
            fmu.setFMUstate(state)

    def hand_loop(self, steps: int) -> float:
        """Seconds per macro step of the bare calls: no checks, no copies, no recording.

        The loop starts from the start time (`restart`); the calls' statuses are checked once
        after it."""
        calls, stepping, h = self.calls, self.steps, self.system.step_size
        self.restart()
        t = self.system.start_time
        t0 = time.perf_counter_ns()
        for _, _, _, h_arg in stepping:
            h_arg.value = h
        for _ in range(steps):
            for fn, comp, vrs, n, values in calls:
                fn(comp, vrs, n, values)
            for step, comp, t_arg, h_arg in stepping:
                t_arg.value = t
                step(comp, t_arg, h_arg, 1)
            t += h
        elapsed = time.perf_counter_ns() - t0
        self._check_calls(t)
        return elapsed * 1e-9 / steps

    def _check_calls(self, t: float) -> None:
        statuses = [fn(*args) for fn, *args in self.calls] + [
            step(comp, ctypes.c_double(t), ctypes.c_double(self.system.step_size), 1)
            for step, comp, _, _ in self.steps]
        if any(statuses):
            raise RuntimeError(f"{self.system.name}: FMI calls of the hand loop returned {statuses}")

    def per_call(self, component: str, calls: int) -> dict[str, float]:
        """Median seconds per call of one FMU: doStep, then getReal of all outputs (the first one
        after the step computes them, the second reads them back), setReal of all inputs;
        through fmpy's FMU2Slave methods and as bare ctypes calls."""
        inst = self.instances[component]
        slave = inst.fmu
        outs = [inst.vr(n) for n in self.outputs[component]]
        ins = [inst.vr(n) for n in self.inputs[component]]
        get, comp, out_vr, out_n, out_v = inst.raw_call("get", outs)
        set_, _, in_vr, in_n, in_v = inst.raw_call("set", ins)
        step, _, t_arg, h_arg = inst.raw_step()
        h_arg.value = self.system.step_size
        in_list = [0.0] * len(ins)
        # Each round starts again from the state at the start time (untimed), so that the track
        # stays on its profile however many calls are made.
        t, h = self.system.start_time, self.system.step_size
        clock = time.perf_counter_ns
        samples = {k: [] for k in ("fmpy doStep", "fmpy getReal", "fmpy getReal again", "fmpy setReal",
                                   "ctypes doStep", "ctypes getReal", "ctypes getReal again",
                                   "ctypes setReal")}
        for _ in range(calls):
            self.restart()
            a = clock(); slave.doStep(t, h)
            b = clock(); slave.getReal(outs)
            c = clock(); slave.getReal(outs)
            d = clock()
            if ins:
                slave.setReal(ins, in_list)
            t_arg.value = t + h
            e = clock(); step(comp, t_arg, h_arg, 1)
            f = clock(); get(comp, out_vr, out_n, out_v)
            g = clock(); get(comp, out_vr, out_n, out_v)
            i = clock()
            if ins:
                set_(comp, in_vr, in_n, in_v)
            j = clock()
            for key, dt in zip(samples, (b - a, c - b, d - c, e - d, f - e, g - f, i - g, j - i)):
                samples[key].append(dt)
        return {k: statistics.median(v) * 1e-9 for k, v in samples.items()}

    def close(self):
        for inst in self.instances.values():
            inst.free()


# --- the run --------------------------------------------------------------------------------

def _fmt_us(seconds: float) -> str:
    return f"{seconds * 1e6:.1f} us"


def at_bench_step(ssp_path: Path, work: Path) -> Path:
    """The system of ``ssp_path`` with BENCH_STEP_S as its step (the file itself if it has it)."""
    import dataclasses

    from .engine import ssp
    system = ssp.read_ssp(ssp_path)
    if system.step_size == BENCH_STEP_S:
        return ssp_path
    extracted = ssp.extract_ssp(ssp_path, work / "bench_ssp")
    fmus = {c.source: extracted[c.name] for c in system.components}
    return ssp.write_ssp(dataclasses.replace(system, step_size=BENCH_STEP_S), fmus, work / Path(ssp_path).name)


def measure(ssp_path: Path, repeats: int, long_s: float, work: Path, log=print, pinned: bool = True,
            native_ssp: Path | None = None) -> dict:
    from .engine import ssp
    system = ssp.read_ssp(ssp_path)
    h = system.step_size
    steps = round((long_s - SHORT_S) / h)
    params = {c.name: dict(c.parameters) for c in system.components}
    # The same track profile length in the short and the long run, so its generation cancels.
    track = params.get("track", {})
    track_length = {"track_length": float(track.get("V", 300 / 3.6)) * (long_s + 1.0)}
    overrides = {"track": track_length} if "track" in params else {}

    log("building the trivial FMUs ...")
    trivial_ssp = build_trivial_system(ssp_path, work / "trivial")
    log("starting libcosim (5 child processes) ...")
    children = {
        "libcosim": LibcosimChild(ssp_path, False, h),
        "libcosim + observer": LibcosimChild(ssp_path, True, h),
        "trivial: libcosim": LibcosimChild(trivial_ssp, False, h),
        "trivial: libcosim + observer": LibcosimChild(trivial_ssp, True, h),
    }
    if pinned:
        children["libcosim + observer, both cores"] = LibcosimChild(ssp_path, True, h, all_cores=True)
    hand = {alg: Loaded(trivial_ssp, work / f"hand_{alg}", alg) for alg in ("gauss-seidel", "jacobi")}
    hand["real"] = Loaded(ssp_path, work / "hand_real", "gauss-seidel")
    contenders = {
        "master GS": lambda: master_per_step(ssp_path, "gauss-seidel", long_s, overrides),
        "master Jacobi": lambda: master_per_step(ssp_path, "jacobi", long_s, overrides),
        "master GS, Python loop": lambda: master_per_step(ssp_path, "gauss-seidel", long_s, overrides, "python"),
        "reference": lambda: reference_per_step(ssp_path, long_s, overrides),
        "hand loop GS": lambda: hand["real"].hand_loop(steps),
        "trivial: master GS": lambda: master_per_step(trivial_ssp, "gauss-seidel", long_s, {}),
        "trivial: master Jacobi": lambda: master_per_step(trivial_ssp, "jacobi", long_s, {}),
        "trivial: master GS, Python loop": lambda: master_per_step(trivial_ssp, "gauss-seidel", long_s, {}, "python"),
        "trivial: master Jacobi, Python loop": lambda: master_per_step(trivial_ssp, "jacobi", long_s, {}, "python"),
        "trivial: hand loop GS": lambda: hand["gauss-seidel"].hand_loop(steps),
        "trivial: hand loop Jacobi": lambda: hand["jacobi"].hand_loop(steps),
    }
    if native_ssp is not None:
        # the same system on the native C FMUs: our master, the hand loop, the C loop of the
        # hand loop's calls (no master, no Python: the floor of any host of these FMUs) and the
        # plain C loop of the same arithmetic (no FMI: the floor of the step itself)
        from .bench_c_loop import CLoop, PlainCLoop
        hand["native"] = Loaded(native_ssp, work / "hand_native", "gauss-seidel")
        c_loop = CLoop(hand["native"], work / "c_loop")
        plain_c = PlainCLoop(hand["native"], work / "plain_c_loop")
        contenders.update({
            "native: master GS": lambda: master_per_step(native_ssp, "gauss-seidel", long_s, overrides),
            "native: master Jacobi": lambda: master_per_step(native_ssp, "jacobi", long_s, overrides),
            "native: master GS, Python loop": lambda: master_per_step(native_ssp, "gauss-seidel", long_s,
                                                                      overrides, "python"),
            "native: hand loop GS": lambda: hand["native"].hand_loop(steps),
            "native: C loop GS": lambda: c_loop.per_step(steps),
            "native: plain C, no FMI": lambda: plain_c.per_step(steps),
        })
        children["native: libcosim"] = LibcosimChild(native_ssp, False, h)
        children["native: libcosim + observer"] = LibcosimChild(native_ssp, True, h)
    for name, child in children.items():
        contenders[name] = (lambda c=child: c.per_step(steps))
    observed = {name: c.observed for name, c in children.items() if "observer" in name}
    try:
        rounds = interleaved_rounds(contenders, repeats, log)
        log("per-call costs ...")
        per_call = {}
        real, triv = hand["real"], hand["gauss-seidel"]
        systems = [("", real), ("trivial: ", triv)] + ([("native: ", hand["native"])] if "native" in hand else [])
        for _ in range(3):   # interleaved, medians of the medians
            for label, loaded in systems:
                for c in loaded.instances:
                    for k, v in loaded.per_call(c, 300).items():
                        per_call.setdefault(label + c, {}).setdefault(k, []).append(v)
        per_call = {c: {k: statistics.median(v) for k, v in d.items()} for c, d in per_call.items()}
    finally:
        for c in children.values():
            c.close()
        for l in hand.values():
            l.close()
    return {"rounds": rounds, "per_call": per_call, "steps": steps, "h": h, "long_s": long_s,
            "repeats": repeats, "observed": observed, "machine": machine(), "pinned": pinned}


RATIOS = (
    # (label, numerator, denominator, goal: (">=" or "<=", value) or None)
    ("libcosim + observer / our master Jacobi (both record all 57 outputs)",
     "libcosim + observer", "master Jacobi", (">=", GOAL_VS_LIBCOSIM)),
    ("libcosim + observer / our master Gauss-Seidel", "libcosim + observer", "master GS", (">=", GOAL_VS_LIBCOSIM)),
    ("libcosim + observer on both cores / our master Jacobi", "libcosim + observer, both cores",
     "master Jacobi", None),
    ("libcosim, no observer / our master Jacobi", "libcosim", "master Jacobi", None),
    ("libcosim, no observer / our master Gauss-Seidel", "libcosim", "master GS", None),
    ("real FMUs: our master GS / hand loop of the same raw ctypes calls", "master GS", "hand loop GS",
     ("<=", GOAL_VS_BARE)),
    ("our master GS: real FMUs / trivial FMUs", "master GS", "trivial: master GS", None),
    ("our master Jacobi: real FMUs / trivial FMUs", "master Jacobi", "trivial: master Jacobi", None),
    ("trivial FMUs: our master GS / hand loop of raw ctypes calls", "trivial: master GS",
     "trivial: hand loop GS", ("<=", GOAL_VS_BARE)),
    ("trivial FMUs: our master Jacobi / hand loop of raw ctypes calls", "trivial: master Jacobi",
     "trivial: hand loop Jacobi", ("<=", GOAL_VS_BARE)),
    ("trivial FMUs: libcosim + observer / our master Jacobi", "trivial: libcosim + observer",
     "trivial: master Jacobi", None),
    ("trivial FMUs: libcosim, no observer / our master Jacobi", "trivial: libcosim", "trivial: master Jacobi", None),
    ("our master GS / monolithic reference", "master GS", "reference", None),
    ("our master GS: pythonfmu FMUs / native FMUs", "master GS", "native: master GS", None),
    ("our master Jacobi: pythonfmu FMUs / native FMUs", "master Jacobi", "native: master Jacobi", None),
    ("native FMUs: our master GS / the C loop of the same calls (the floor of an FMI host)", "native: master GS",
     "native: C loop GS", None),
    ("native FMUs: our master GS / plain C, no FMI (the floor of the arithmetic)", "native: master GS",
     "native: plain C, no FMI", None),
    ("native FMUs: the C loop of the FMI calls / plain C, no FMI (what the FMI layer costs a C host)",
     "native: C loop GS", "native: plain C, no FMI", None),
    ("native FMUs: our master GS / hand loop of the same raw ctypes calls", "native: master GS",
     "native: hand loop GS", ("<=", GOAL_VS_BARE)),
    ("native FMUs: our master GS, steps in Python / in C (the compiled loop)", "native: master GS, Python loop",
     "native: master GS", None),
    ("pythonfmu FMUs: our master GS, steps in Python / in C (the compiled loop)", "master GS, Python loop",
     "master GS", None),
    ("native FMUs: hand loop of raw ctypes calls / the C loop of the same calls", "native: hand loop GS",
     "native: C loop GS", None),
    ("native FMUs: libcosim + observer / our master Jacobi", "native: libcosim + observer",
     "native: master Jacobi", None),
    ("native FMUs: libcosim, no observer / the C loop of the same calls", "native: libcosim",
     "native: C loop GS", None),
)


def _ratio(rounds: dict, a: str, b: str) -> tuple[float, float, float]:
    """Median and quartiles of the per-round ratios a/b."""
    per_round = [x / y for x, y in zip(rounds[a], rounds[b])]
    q1, q2, q3 = statistics.quantiles(per_round, n=4) if len(per_round) > 1 else per_round * 3
    return statistics.median(per_round), q1, q3


def report(m: dict) -> str:
    """The generated part of docs/performance.md (also printed)."""
    rounds, med = m["rounds"], {k: statistics.median(v) for k, v in m["rounds"].items()}
    mach = m["machine"]
    lines = [
        f"Measured {mach['date']} on {mach['cpu']}, {mach['cores']} cores (shared), {mach['os']}; "
        f"Python {mach['python']}, numpy {mach['numpy']}, fmpy {mach['fmpy']}, libcosimpy {mach['libcosimpy']}.",
        f"Step {m['h'] * 1e3:g} ms, {m['steps']} macro steps per timing "
        f"({SHORT_S:g} s to {m['long_s']:g} s of simulated time), {m['repeats']} interleaved rounds; "
        "figures are medians over the rounds, ratios medians of the per-round ratios (quartiles in brackets). "
        + ("Everything runs pinned to one core (children inherit it), except the libcosim child marked "
           "\"both cores\"." if m["pinned"] else "Nothing is pinned to a core."),
        "",
        "| ratio | median [quartiles] | per step | goal |",
        "| --- | --- | --- | --- |",
    ]
    for label, a, b, goal in RATIOS:
        if a not in rounds or b not in rounds:
            continue
        r, lo, hi = _ratio(rounds, a, b)
        verdict = ""
        if goal is not None:
            op, value = goal
            met = r >= value if op == ">=" else r <= value
            verdict = f"{op} {value:g}: " + ("met" if met else "**not met**")
        lines.append(f"| {label} | {r:.2f}x [{lo:.2f}-{hi:.2f}] | {_fmt_us(med[a])} / {_fmt_us(med[b])} | {verdict} |")
    goals = [(name, goal, what) for name, goal, what in NATIVE_GOALS if name in rounds]
    if goals:
        lines += ["", "Goals of the native FMUs, per macro step (absolute times: they hold on this machine only):", "",
                  "| contender | per step, median [quartiles] | goal | |", "| --- | --- | --- | --- |"]
        for name, goal, what in goals:
            q1, _, q3 = statistics.quantiles(rounds[name], n=4) if len(rounds[name]) > 1 else [med[name]] * 3
            verdict = "met" if med[name] <= goal else "**not met**"
            lines.append(f"| {what} | {_fmt_us(med[name])} [{_fmt_us(q1)}-{_fmt_us(q3)}] | <= {_fmt_us(goal)} | {verdict} |")
        if "native: C loop GS" in med and "native: libcosim" in med:
            # libcosim's own cost: its step on these FMUs less the same FMI calls made by plain C
            lines.append("")
            lines.append(f"libcosim's own cost per step on the native FMUs (libcosim - the C loop of the same "
                         f"calls): {_fmt_us(med['native: libcosim'] - med['native: C loop GS'])} without an "
                         f"observer, {_fmt_us(med['native: libcosim + observer'] - med['native: C loop GS'])} "
                         f"with one; ours (our master GS - the C loop): "
                         f"{_fmt_us(med['native: master GS'] - med['native: C loop GS'])}.")
    lines += ["", "| contender | per macro step |", "| --- | --- |"]
    for name, v in med.items():
        note = f" ({m['observed'][name]} variables observed)" if name in m["observed"] else ""
        lines.append(f"| {name}{note} | {_fmt_us(v)} |")

    # where the time of our master goes (Gauss-Seidel, steps in Python: the loop whose parts can
    # be told apart from Python); from the trivial FMUs, which vary least
    floor, master_t = med["trivial: hand loop GS"], med["trivial: master GS, Python loop"]
    master_r = med["master GS, Python loop"]
    lines += ["", "Where a Gauss-Seidel macro step of our master goes, its steps made in Python "
              "(differences of the medians above):", "",
              "| part | per step | share |", "| --- | --- | --- |"]
    for label, v in (("FMI-call floor: 9 ctypes calls into our binary, each calling a near-empty Python "
                      "method (hand loop, trivial FMUs)", floor),
                     ("master overhead: status checks, copies through the signal buffer, recording, the "
                      "loop (master - hand loop, trivial FMUs)", master_t - floor),
                     ("work inside the FMUs: fmi_base, the adapters, the libraries (master: real - "
                      "trivial FMUs)", master_r - master_t)):
        lines.append(f"| {label} | {_fmt_us(v)} | {v / master_r:.0%} |")
    lines.append(f"| (cross-check: master - hand loop, both on the real FMUs) | "
                 f"{_fmt_us(master_r - med['hand loop GS'])} | |")
    lines += ["", f"With the compiled loop (the steps in C, the calls made from C, the observers once a block) the "
              f"same step on the trivial FMUs is {_fmt_us(med['trivial: master GS'])}, "
              f"{_fmt_us(floor - med['trivial: master GS'])} less than the Python hand loop of its calls."]
    # What each master adds to the same FMI calls, recording every output (trivial FMUs, Jacobi:
    # libcosim's coupling): the part of a step a master can cut; the rest is the FMUs'.
    bare = med["trivial: hand loop Jacobi"]
    ours, theirs = med["trivial: master Jacobi, Python loop"] - bare, med["trivial: libcosim + observer"] - bare
    lines += ["", f"Overhead of the master itself over the bare FMI calls from Python (trivial FMUs, Jacobi, every "
              f"output recorded): ours with its steps in Python {_fmt_us(ours)}, libcosim's {_fmt_us(theirs)} per step"
              + (f" ({theirs / ours:.1f}x)." if ours > 0 else ".")]

    pc = m["per_call"]
    keys = ("fmpy doStep", "fmpy getReal", "fmpy getReal again", "fmpy setReal",
            "ctypes doStep", "ctypes getReal", "ctypes getReal again", "ctypes setReal")
    lines += ["", "Per call (median), through fmpy's `FMU2Slave` methods and as the bare ctypes call our "
              "master makes; \"getReal\" is the first read of all outputs after a doStep (it computes "
              "them), \"again\" the second (cached); setReal sets all inputs:", "",
              "| FMU | " + " | ".join(keys) + " |", "| --- |" + " --- |" * len(keys)]
    for c, d in pc.items():
        cells = [_fmt_us(d[k]) if not (k.endswith("setReal") and c.endswith("track")) else "-" for k in keys]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cosim.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--ssp", type=Path, default=DEFAULT_SSP, help=f"the system (default: {DEFAULT_SSP})")
    parser.add_argument("--native-ssp", type=Path, default=DEFAULT_NATIVE_SSP,
                        help=f"the same system on the native FMUs, timed beside it (default: {DEFAULT_NATIVE_SSP}; "
                             "skipped when absent)")
    parser.add_argument("--repeats", type=int, default=None, help="interleaved rounds (default: 11)")
    parser.add_argument("--no-pin", action="store_true",
                        help="do not pin the bench (and libcosim) to one core; see docs/performance.md")
    parser.add_argument("--seconds", type=float, default=None,
                        help=f"simulated time of the timed runs [s] (default: 4.5; each is timed from {SHORT_S} s on)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"markdown to update (default: {DEFAULT_OUT})")
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--studies", action="store_true",
                        help="the study engine instead: runs per second with 1 and 2 workers and on a command-line "
                             "cluster, the engine's overhead per run, what FMU reuse saves (cosim.bench_studies); "
                             "--seconds is then the length of each run (default 10) and --repeats the rounds (default 3)")
    parser.add_argument("--studies-loop", help=argparse.SUPPRESS)
    parser.add_argument("--libcosim-worker", help=argparse.SUPPRESS)
    parser.add_argument("--observe", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--step-ns", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--all-cores", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.libcosim_worker:
        return libcosim_worker(args.libcosim_worker, args.observe, args.step_ns, args.all_cores)
    if args.studies_loop:
        from .bench_studies import plain_loop_child
        return plain_loop_child(Path(args.studies_loop), args.seconds)
    if not args.ssp.exists():
        print(f"{args.ssp} not found: run `make fmus` first", file=sys.stderr)
        return 2
    if args.studies:
        return studies_main(args)
    args.seconds = 4.5 if args.seconds is None else args.seconds
    args.repeats = 11 if args.repeats is None else args.repeats
    if not SHORT_S < args.seconds <= LIBCOSIM_LIMIT_S - WARMUP_STEPS * 1e-3 - SHORT_S:
        parser.error(f"--seconds must be in ({SHORT_S}, {LIBCOSIM_LIMIT_S - WARMUP_STEPS * 1e-3 - SHORT_S}]")
    pinned = not args.no_pin and hasattr(os, "sched_setaffinity") and (os.cpu_count() or 1) > 1
    if pinned:
        # libcosim's thread pool hands every step across cores; on this 2-vCPU VM each such
        # wake-up costs tens of microseconds, at random (its figure flips between ~17 and ~50 us
        # on trivial FMUs). One core for everything: libcosim's best case, and the same for all.
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    work = Path(tempfile.mkdtemp(prefix="cosim_bench_"))
    t0 = time.perf_counter()
    try:
        (work / "native").mkdir()
        native = at_bench_step(args.native_ssp, work / "native") if args.native_ssp.exists() else None
        m = measure(at_bench_step(args.ssp, work), args.repeats, args.seconds, work,
                    log=lambda s: print(s, file=sys.stderr, flush=True), pinned=pinned, native_ssp=native)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    text = report(m)
    print(text)
    print(f"\n(bench took {time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if not args.no_write:
        write_markdown(args.out, text)
        print(f"written to {args.out}", file=sys.stderr)
    return 0


STUDIES_BEGIN, STUDIES_END = "<!-- bench-studies:begin -->", "<!-- bench-studies:end -->"


def studies_main(args) -> int:
    """The study engine's bench (cosim.bench_studies); no core pinning: it needs them all."""
    from . import bench_studies
    seconds = 10.0 if args.seconds is None else args.seconds
    repeats = 3 if args.repeats is None else args.repeats
    if not (seconds > 0 and repeats >= 1):
        print("--seconds must be > 0 and --repeats >= 1", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    m = bench_studies.measure(args.ssp, repeats, seconds, log=lambda s: print(s, file=sys.stderr, flush=True))
    text = bench_studies.report(m, machine())
    print(text)
    print(f"\n(bench took {time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if not args.no_write:
        write_markdown(args.out, text, STUDIES_BEGIN, STUDIES_END)
        print(f"written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
