"""Shared fixtures: the FMUs are built once per test run from the current sources (`built_once`).

One BLAS thread in this process and in every process it starts (the C host, the libcosim
child, Dask's workers), set here before numpy is first imported: the number of threads a BLAS
kernel runs on picks its summation order, so two processes agree to the last bit only with the
same thread count, and the interoperability tests compare numbers across processes bit for
bit. (Dask's nanny sets these variables in the environment of the process that starts a local
cluster: without them pinned from the start, a test after a cluster's gave the children one
thread and this process two, and their numbers differed in the last bits.)
"""
from __future__ import annotations

import os
import sys

from blas_helpers import BLAS_THREADS, blas_pools

if "numpy" in sys.modules and any(os.environ.get(k) != v for k, v in BLAS_THREADS.items()):
    raise RuntimeError("numpy was imported before tests/conftest.py could pin one BLAS thread (a pytest plugin?): "
                       "run pytest with " + " ".join(f"{k}={v}" for k, v in BLAS_THREADS.items())
                       + " in its environment, as `make test` does")
os.environ.update(BLAS_THREADS)

import signal  # noqa: E402
from pathlib import Path  # noqa: E402  (after the environment is set)

import pytest  # noqa: E402

from built_once import built_once  # noqa: E402
from cosim.engine.slave import FmuSlave  # noqa: E402
from fmus import build  # noqa: E402
from one_pixel_png import ONE_PIXEL_PNG  # noqa: E402


# What the variables promise, checked in the libraries: a BLAS loaded before the variables were
# set (or a library that ignores them) would run on its default thread count.
if any(threads != 1 for _, threads in blas_pools()):
    raise RuntimeError(f"the test session runs BLAS on one thread; its libraries run {blas_pools()}")


def _stop_the_session(signum, frame):
    """SIGTERM (CI's time limit) stops the session as Ctrl-C does: Python's default would end
    pytest with no teardown, and a test inside `cosim`'s own handlers would take the signal as
    that command's stop only. `cosim.engine.interrupts.stop_signals` hands it on to this handler
    when its block ends, so the session stops within seconds of the signal."""
    raise KeyboardInterrupt(f"pytest stopped by {signal.Signals(signum).name}")


signal.signal(signal.SIGTERM, _stop_the_session)


@pytest.fixture(scope="session")
def pyfmi2cs_so(tmp_path_factory) -> Path:
    """Our FMI binary for Python slaves (fmus/pythonfmu_binary), compiled once per run."""
    from fmus.pythonfmu_binary.build import build_library
    return built_once(tmp_path_factory, "pyfmi2cs", lambda folder: build_library(folder / "pyfmi2cs.so")) \
        / "pyfmi2cs.so"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """The pythonfmu FMUs, built once per run."""
    return built_once(tmp_path_factory, "fmus", build.build_all)


@pytest.fixture(scope="session")
def native_fmu_dir(tmp_path_factory) -> Path:
    """The native FMUs (compiled C, with their FMI 3.0 variants in fmi3/), built once per run from
    this checkout's sources (fmus/c): tests/native_c tests them, tests/test_demo.py runs the study
    on them as `make demo` does."""
    from fmus.c.build import build_native_fmus
    return built_once(tmp_path_factory, "native_c_fmus", build_native_fmus)


def _unrasterized_plots():
    """The report's plots built as always (figure, axes, every line and label) but not
    rasterized: each PNG file is ONE_PIXEL_PNG (tests/unrasterized_cosim.py: the same for
    `cosim` in a child process). For tests of what a report writes, names and
    references, not of how a plot looks: rasterizing (matplotlib's savefig: layout, drawing,
    PNG encoding) is about 0.4 s a plot, most of a small report's time. The plots themselves
    are rasterized in tests/test_report.py (every scenario plot, checked sized and not blank by
    test_pngs_are_valid_and_referenced, and those of runs cut short), in tests/test_compare.py
    (the bandwidth and robustness plots: `unrasterized_scenario_plots`) and by `make demo` in CI."""
    with pytest.MonkeyPatch.context() as patch:
        _one_pixel_pngs(patch)
        yield


def _one_pixel_pngs(patch: pytest.MonkeyPatch) -> None:
    """Every PNG the report's plots write is ONE_PIXEL_PNG while ``patch`` holds."""
    from cosim.study.output import report_plots
    patch.setattr(report_plots, "_png", lambda fig: ONE_PIXEL_PNG)


#: `_unrasterized_plots` for one test, and for a module's fixtures (a study computed once per file).
unrasterized_plots = pytest.fixture(_unrasterized_plots, name="unrasterized_plots")
unrasterized_plots_module = pytest.fixture(_unrasterized_plots, scope="module", name="unrasterized_plots_module")


#: The plots of each scenario (its time histories, PSD, forces and track); the study plots
#: (bandwidth, robustness) are the report's others.
SCENARIO_PLOTS = ("time_history_png", "psd_png", "force_png", "track_png")


@pytest.fixture
def unrasterized_scenario_plots():
    """`unrasterized_plots` for the scenario plots alone (SCENARIO_PLOTS, rasterized in
    tests/test_report.py): a study's bandwidth and robustness plots are rasterized as always."""
    from cosim.study.output import report_plots

    def unrasterized(draw):
        def drawn(*args, **kwargs):
            with pytest.MonkeyPatch.context() as inner:
                _one_pixel_pngs(inner)
                return draw(*args, **kwargs)
        return drawn
    with pytest.MonkeyPatch.context() as patch:
        for name in SCENARIO_PLOTS:
            patch.setattr(report_plots, name, unrasterized(getattr(report_plots, name)))
        yield


class OpenFmu(FmuSlave):
    """An instantiated FMU for tests: the project's one FMU wrapper, plus name-based start
    values and fmpy's FMU2Slave methods as ``slave`` for calls the tests make one by one."""

    def __init__(self, path: Path, instance_name: str = "test"):
        super().__init__(instance_name, path)
        self.vr_of = {v.name: v.valueReference for v in self.md.modelVariables}
        self.instantiate()

    @property
    def slave(self):
        return self.fmu

    def init(self, reals: dict | None = None, integers: dict | None = None, start_time: float = 0.0,
             stop_time: float | None = None):
        self.setup_experiment(start_time, stop_time)
        self.set_values({**(integers or {}), **(reals or {})})
        self.enter_initialization()
        self.exit_initialization()

    def close(self):
        self.free()


@pytest.fixture
def open_fmu():
    opened = []

    def _open(path, **kwargs):
        f = OpenFmu(path, **kwargs)
        opened.append(f)
        return f

    yield _open
    for f in opened:
        try:
            f.close()
        except Exception:
            pass


#: The test files that take longest (`pytest --durations=0`, summed per file), longest first,
#: started first when `make test` runs on several processes: pytest-xdist (--dist loadfile)
#: hands whole files to its processes as they free up, and a long file handed out last would
#: run alone at the end (test_tune.py, 19 s, ended one process 12 s after the other). Every file
#: of 10 s or more, so that the files handed out last are the short ones.
LONGEST_FILES = ("test_report.py", "test_faults_runs.py", "test_faults_signals.py", "test_demo.py", "test_contract.py",
                 "test_fmi3.py", "test_cluster.py", "test_tune.py", "test_track_c.py", "test_study.py", "test_compare.py",
                 "test_interop_libcosim.py")


def pytest_collection_modifyitems(config, items):
    """On an xdist worker, the LONGEST_FILES' tests first, each file's in its own order (a stable
    sort); not when --random-order shuffles them."""
    if not hasattr(config, "workerinput") or getattr(config.option, "random_order_enabled", False):
        return
    rank = {name: i for i, name in enumerate(LONGEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@pytest.fixture(autouse=True)
def _python_handles_ctrl_c(request):
    """A test marked own_process (the Ctrl-C tests) runs with SIGINT handled by Python, as in a
    terminal: a shell that starts a job in the background has it ignored from the process's
    start, and then no Ctrl-C (nor a simulated one) reaches the run."""
    if request.node.get_closest_marker("own_process") is None:
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
