"""The fixed-step loop in C (cosim.engine.compiled) against the Python loop of the execution: the
same calls on the same buffers, so every run gives the same table bit for bit, and ends where the
Python loop ends, with the same error, when an FMU call fails, a signal leaves its range or an
observer raises; runs it cannot serve take the Python loop."""
import ctypes
from pathlib import Path

import numpy as np
import pytest

from cosim.engine import compiled
from cosim.engine.master import RunConfig, fmu_slave, run
from cosim.engine.observers import Diverged, DivergenceWatch, Observer, ProgressBar, SignalOverride
from cosim.engine.recorders import StreamingCsvRecorder
from cosim.study.evaluation.reference import in_process_slave
from cosim.study.model.system import CONTROLLER, rail_vehicle_system, write_system_ssp

ALGORITHMS = ("gauss-seidel", "jacobi", "gauss-seidel-ramp")
FMI2_ERROR = 3


@pytest.fixture(scope="module")
def native_ssp(native_fmu_dir, tmp_path_factory):
    # 1 ms steps: 600 points make a run of several blocks without making it long
    return write_system_ssp(native_fmu_dir, tmp_path_factory.mktemp("loop") / "RailVehicle_1ms.ssp",
                            rail_vehicle_system(step_size_s=1e-3))


@pytest.fixture(scope="module")
def python_ssp(fmu_dir, tmp_path_factory):
    return write_system_ssp(fmu_dir, tmp_path_factory.mktemp("loop_py") / "RailVehicle_1ms.ssp",
                            rail_vehicle_system(step_size_s=1e-3))


def _config(ssp, loop, stop=2.6, **kwargs):
    # a stop that is not a whole number of blocks: the last block is cut short
    overrides = {"track": {"seed": 3, "spectrum": 5}, CONTROLLER: {"law": 4, "alpha": 0.8, "tau_s": 0.01}}
    return RunConfig(ssp, stop_time=stop, overrides=overrides, exchange_loop=loop, **kwargs)


def _same_run(a, b):
    assert (a.status, a.error, a.points, a.last_time) == (b.status, b.error, b.points, b.last_time)
    assert a.names == b.names and np.array_equal(a.time, b.time) and np.array_equal(a.data, b.data)


def test_there_is_a_compiled_loop_here():
    # make test's machines have a C compiler (the native FMUs need one): no silent fallback
    assert compiled.unavailable_reason() is None and compiled.library() is not None


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_the_compiled_loop_gives_the_python_loops_run_bit_for_bit(native_ssp, algorithm):
    python, c = (run(_config(native_ssp, loop, algorithm=algorithm)) for loop in ("python", "auto"))
    assert (python.config["exchange_loop_used"], c.config["exchange_loop_used"]) == ("python", "c")
    assert c.status == "complete" and c.points == 2601 > 2 * compiled.BLOCK_STEPS
    _same_run(python, c)
    assert np.ptp(c.data[:, c.names.index("plant.a_y_c")]) > 0   # the run is not a flat line


def test_on_the_pythonfmu_fmus_too(python_ssp):
    # The pythonfmu FMUs are FMUs as well. (The first pythonfmu run of a process can differ
    # from later ones in the last place; the runs compared here are not the first.)
    warm = run(_config(python_ssp, "python", stop=0.05))
    c, python = (run(_config(python_ssp, loop, stop=1.2, algorithm="gauss-seidel-ramp")) for loop in ("auto", "python"))
    assert warm.status == "complete" and c.config["exchange_loop_used"] == "c"
    _same_run(python, c)


class _Failing:
    """A slave factory that wraps one FMI function of one component: after ``calls`` calls it
    returns fmi2Error (the call itself still made), for the Python loop and the C loop alike."""

    prototypes = {"fmi2DoStep": (ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int),
                  "fmi2GetReal": (ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p),
                  "fmi2SetReal": (ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)}

    def __init__(self, component, function, calls):
        self.component, self.function, self.calls = component, function, calls

    def __call__(self, name, fmu_path, work_dir, model_description=None):
        slave = fmu_slave(name, fmu_path, work_dir, model_description=model_description)
        if name == self.component:
            prototype = ctypes.CFUNCTYPE(*self.prototypes[self.function])
            real, state = prototype(slave.fmi_address(self.function)), {"n": 0}

            def call(*args):
                status = real(*args)
                state["n"] += 1
                return FMI2_ERROR if state["n"] > self.calls else status
            wrapped = prototype(call)
            bare = slave._bare
            slave._bare = lambda function: (ctypes.cast(wrapped, prototype) if function == self.function
                                            else bare(function))
            slave._keep = wrapped
        return slave


@pytest.mark.parametrize("component, function, calls", [("plant", "fmi2DoStep", 1500),
                                                         ("controller", "fmi2SetReal", 1700),
                                                         ("track", "fmi2GetReal", 1100)])
def test_a_failing_call_ends_both_loops_at_the_same_point_with_the_same_error(native_ssp, component, function, calls):
    python, c = (run(_config(native_ssp, loop), slave_factory=_Failing(component, function, calls))
                 for loop in ("python", "auto"))
    assert c.config["exchange_loop_used"] == "c" and c.status == "partial"
    assert function in c.error and component in c.error, c.error
    _same_run(python, c)
    assert 500 < c.points < 2000   # in the middle of a block, not at its edge


def test_a_signal_out_of_range_ends_both_loops_at_the_same_point(native_ssp):
    # A watch with a bound at half the car body's largest lateral displacement: the response
    # leaves it mid-run
    free = run(_config(native_ssp, "auto"))
    bound = 0.5 * free.data[:, free.names.index("plant.y_c")].max()

    def watched(loop):
        return run(_config(native_ssp, loop), observers=[DivergenceWatch({"plant.y_c": (None, bound)})])
    python, c = watched("python"), watched("auto")
    assert c.status == "diverged" and "plant.y_c" in c.error and c.config["exchange_loop_used"] == "c"
    _same_run(python, c)
    assert 0 < c.points < 2601


class _StopAt(Observer):
    """An observer of the Python kind (no block method): raises at point ``k_stop``."""

    def __init__(self, k_stop):
        self.k_stop, self.seen = k_stop, []

    def observe(self, k, t, signals):
        self.seen.append((k, t, float(signals[0])))
        if k == self.k_stop:
            raise Diverged(f"stopped at point {k}")


def test_an_observer_that_sees_points_one_by_one_sees_the_same_points(native_ssp):
    observers = {loop: _StopAt(1400) for loop in ("python", "auto")}
    python, c = (run(_config(native_ssp, loop), observers=[observers[loop]]) for loop in ("python", "auto"))
    assert c.status == "diverged" and c.error == "stopped at point 1400"
    _same_run(python, c)
    assert observers["python"].seen == observers["auto"].seen and len(observers["auto"].seen) == 1401


def test_the_streamed_csv_is_the_same_file(native_ssp, tmp_path):
    texts = {}
    for loop in ("python", "auto"):
        recorder = StreamingCsvRecorder(tmp_path / loop / "result.csv", record=["plant.y_c", "controller.F_front"],
                                        block_rows=300)   # blocks of rows that do not line up with the loop's
        result = run(_config(native_ssp, loop), recorder=recorder)
        texts[loop] = recorder.partial_path.read_bytes()
        recorder.discard()
        assert result.status == "complete"
    assert texts["python"] == texts["auto"] and texts["auto"].count(b"\n") == 1 + 2601


def test_the_progress_bar_moves_as_point_by_point():
    class Bar:   # tqdm's part the progress bar uses
        def __init__(self):
            self.n, self.log = 0, []

        def update(self, by):
            self.n += by
            self.log.append(by)
    logs = {}
    for mode in ("points", "blocks"):
        bar = ProgressBar(every=500)
        bar._bar, bar._n = Bar(), 2600
        if mode == "points":
            for k in range(2601):
                bar.observe(k, 0.0, None)
        else:
            for k in range(0, 2601, 1024):
                bar.observe_block(k, np.zeros(min(1024, 2601 - k)), None)
        logs[mode] = bar._bar.log
    assert logs["points"] == logs["blocks"] == [500] * 5


def test_runs_the_compiled_loop_cannot_serve_take_the_python_loop(native_ssp, fmu_dir):
    overridden = run(_config(native_ssp, "auto", stop=0.2), manipulators=[SignalOverride("controller.F_front", 0.0)])
    assert overridden.config["exchange_loop_used"] == "python" and overridden.status == "complete"
    in_process = run(_config(write_system_ssp(fmu_dir), "auto", stop=0.01), slave_factory=in_process_slave)
    assert in_process.config["exchange_loop_used"] == "python" and in_process.status == "complete"


def test_a_bad_exchange_loop_is_refused_before_anything_runs(native_ssp):
    with pytest.raises(ValueError, match=r"exchange_loop = 'fortran' is not allowed: must be one of \('auto', 'python'\)"):
        run(_config(native_ssp, "fortran"))


def test_processes_compiling_at_once_each_get_a_whole_library(tmp_path, monkeypatch):
    # a cache folder of its own: compiled here, then found there by the next process
    import subprocess
    import sys
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    code = "from cosim.engine import compiled; assert compiled.library() is not None, compiled.unavailable_reason()"
    procs = [subprocess.Popen([sys.executable, "-c", code], cwd=str(Path(compiled.__file__).parents[2]))
             for _ in range(4)]
    assert [p.wait(timeout=120) for p in procs] == [0] * 4
    built = list((tmp_path / "railcosim").iterdir())
    assert len(built) == 1 and built[0].name.startswith("fixed_step_loop-") and built[0].suffix == ".so"
