"""Many runs at once, on Dask: the one engine every multi-run study uses.

    results = map_runs(evaluate, items, workers=2)

    with Runner(workers=None) as runner:            # a LocalCluster, one worker per core
        context = runner.share(context)             # sent to every worker once
        results = runner.map(evaluate, items, context, on_result=write_row)

``evaluate`` is a module-level function (a worker imports it by name), called as
``evaluate(item)``, or ``evaluate(item, shared)`` when a shared object is given; items and
results stay small (parameters in, figures out), never whole time series. Where the runs go:

- ``workers=0``: one after another in this process, in order (debugging, profiling);
- ``scheduler="tcp://HOST:PORT"``: an existing Dask cluster, started with ``dask scheduler``
  and ``dask worker --nthreads 1 tcp://HOST:PORT`` on each machine. The workers need the
  project installed, not a shared filesystem: what the runs read travels with ``share`` (a
  :class:`SharedFile` is written once into each worker's own folder);
- otherwise a ``distributed.LocalCluster`` of ``workers`` processes (None: one per core), one
  thread each, started here and closed at the end.

Results come back as the runs finish: ``on_result(index, result)`` is called in this process in
the order they finish; ``map`` returns them in the order of the items. A worker that dies takes
its running runs with it: the scheduler runs them again on another worker (up to
``distributed.scheduler.allowed-failures`` times, 3 by default; after that the run is lost,
``KilledWorker``). ``retries`` re-runs an item whose ``evaluate`` raised. With
``errors="return"`` an item that could not be evaluated gives its exception as its result
instead of ending the map. Ctrl-C cancels what has not finished and closes the cluster.

A worker keeps what it loaded between runs: :func:`process_slave_pool` is the process's
:class:`~cosim.engine.reuse.SlavePool` (FMUs loaded once, reset between runs).
"""
from __future__ import annotations

import atexit
import hashlib
import importlib.util
import logging
import os
import shutil
import sys
import tempfile
import threading
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator, TypeVar

from cosim.engine import interrupts

T = TypeVar("T")
R = TypeVar("R")

#: How long a client waits for an existing cluster to answer, and for its first worker [s].
CONNECT_TIMEOUT_S = 20.0
WORKER_WAIT_S = 60.0
ERRORS = ("raise", "return")
#: Dask's periodic monitoring, coarser for a study's cluster. A study's runs last 0.1-10 s; the
#: defaults check every 10-500 ms (event-loop watchdog, system and memory monitors, work
#: stealing, the statistical profiler), which costs an idle one-worker LocalCluster about
#: 50 ms of CPU per second, these settings about 17 ms (measured here), for nothing a study
#: reads. A cluster started by hand gets them as environment variables (``dask_environment``).
QUIET_CLUSTER = {
    "distributed.admin.tick.interval": "200ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing-interval": "1s",
    "distributed.worker.profile.enabled": False,
}


def dask_environment(config: dict = QUIET_CLUSTER) -> dict[str, str]:
    """Dask settings as the environment variables ``dask scheduler`` and ``dask worker`` read."""
    return {"DASK_" + "__".join(part.upper().replace("-", "_") for part in key.split(".")): str(value)
            for key, value in config.items()}


def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def check_workers(workers) -> int | None:
    """``workers`` as an int >= 0, or None; ValueError naming what is allowed."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise ValueError(f"workers = {workers!r} is not allowed: must be an integer >= 0 "
                         "(0 = serially in this process)")
    return workers


def check_scheduler(address) -> str | None:
    """A scheduler address "tcp://HOST:PORT" (or another Dask protocol), or None."""
    if address is None:
        return None
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    host, colon, port = rest.rpartition(":")
    if not sep or not scheme or not colon or not host or not port.isdigit():
        raise ValueError(f"scheduler = {address!r} is not allowed: must be an address like tcp://HOST:PORT")
    return text


def _check_listening(address: str) -> None:
    """ValueError at once if nothing listens at a tcp:// scheduler address (Dask's client would
    retry for CONNECT_TIMEOUT_S before it says so)."""
    import socket
    scheme, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    if scheme != "tcp":
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as err:
        raise ValueError(f"scheduler = {address!r} is not allowed: no Dask scheduler answers there "
                         f"({err.strerror or err}); start one with `dask scheduler`, or leave --scheduler out "
                         "for a local cluster") from None


@dataclass
class Shared:
    """An object every run of a map receives: the object itself (serial) or a Dask future of
    it, held by every worker (``Runner.share``)."""
    value: object = None
    future: object = None


def started_runner(runner: "Runner | None", n_items: int | None = None, **options) -> tuple["Runner", bool]:
    """The runner a study uses, started, and whether this call made it (then the study closes it).

    A study calls it before it makes its output folder: a scheduler that does not answer leaves
    nothing behind. `options` make a Runner when none is given (workers, scheduler, echo, ...)."""
    own = runner is None
    runner = runner or Runner(**options)
    try:
        runner.start(n_items)
    except BaseException:
        if own:
            runner.close()
        raise
    return runner, own


class Runner:
    """Where a study's runs go (see the module docstring); a context manager that closes the
    cluster it started. ``echo`` receives one-line notes (the dashboard address)."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, *, retries: int = 0,
                 progress: bool | None = None, echo: Callable[[str], None] | None = None,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S):
        self.workers = check_workers(workers)
        self.scheduler = check_scheduler(scheduler)
        if self.scheduler is not None and self.workers is not None:
            raise ValueError(f"workers = {workers!r} and scheduler = {scheduler!r} are not allowed together: "
                             "workers sets the size of a local cluster; a scheduler brings its own workers")
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise ValueError(f"retries = {retries!r} is not allowed: must be an integer >= 0")
        self.retries = retries
        self.progress = progress
        self.echo = echo or (lambda text: None)
        self.connect_timeout_s = connect_timeout_s
        self.client = None
        self.cluster = None

    @property
    def serial(self) -> bool:
        return self.scheduler is None and self.workers == 0

    def start(self, n_items: int | None = None) -> "Runner":
        """Connect to the scheduler, or start the local cluster (at most one worker per item)."""
        if self.serial or self.client is not None:
            return self
        from distributed import Client, LocalCluster
        if self.scheduler is not None:
            _check_listening(self.scheduler)
            try:
                self.client = Client(self.scheduler, timeout=f"{self.connect_timeout_s}s")
            except (OSError, TimeoutError) as err:
                raise ValueError(f"scheduler = {self.scheduler!r}: no Dask scheduler answers there ({err})") from None
            try:
                self.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                self.close()
                raise ValueError(f"scheduler = {self.scheduler!r}: no worker joined within {WORKER_WAIT_S:g} s "
                                 "(start some with `dask worker --nthreads 1 ADDRESS`)") from None
        else:
            n = default_workers() if self.workers is None else self.workers
            if n_items is not None:
                n = max(1, min(n, n_items))
            # Any free port: a fixed one (Dask's 8787) clashes with another study on the machine.
            # The cluster's own logs only from CRITICAL: its ERRORs are about its connections (a
            # worker's heartbeat that meets the scheduler closing after a stop request prints a
            # traceback); what a run does reaches the study as its result, a lost worker as a row.
            import dask
            with dask.config.set(QUIET_CLUSTER):   # the scheduler and the workers read them at start
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            dashboard_address=":0", silence_logs=logging.CRITICAL)
            self.client = Client(self.cluster)
        # The scheduler serves its web pages in any case; they are a dashboard with bokeh only
        # (`pip install railcosim[dashboard]`). A remote scheduler may have it: say where.
        has_page = "dashboard" in self.client.scheduler_info().get("services", {})
        if has_page and (self.scheduler is not None or importlib.util.find_spec("bokeh")):
            self.echo(f"Dask dashboard: {self.client.dashboard_link}")
        return self

    def n_workers(self) -> int:
        """Workers the runs go to now (1 when serial)."""
        if self.serial:
            return 1
        self.start()
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def share(self, obj) -> Shared:
        """``obj`` sent once to every worker; pass the handle to ``map``/``imap``."""
        if self.serial:
            return Shared(value=obj)
        self.start()
        return Shared(future=self.client.scatter(obj, broadcast=True, hash=False))

    def imap(self, evaluate: Callable, items: Iterable, shared: Shared | None = None, *,
             errors: str = "raise") -> Iterator[tuple[int, object]]:
        """(index, result) of every item, in the order the runs finish."""
        if errors not in ERRORS:
            raise ValueError(f"errors = {errors!r} is not allowed: must be one of {ERRORS}")
        items = list(items)
        if self.serial:
            yield from self._serial(evaluate, items, shared, errors)
            return
        self.start(len(items))
        extra = [] if shared is None else [[shared.future] * len(items)]
        token = uuid.uuid4().hex[:12]
        name = getattr(evaluate, "__name__", "run")
        futures = self.client.map(evaluate, items, *extra, key=[f"{name}-{token}-{i}" for i in range(len(items))],
                                  pure=False, retries=self.retries or None)
        index = {f.key: i for i, f in enumerate(futures)}
        pending = {f.key: f for f in futures}
        del futures
        try:
            for future in _finished_or_stopped(pending):
                pending.pop(future.key, None)
                i = index[future.key]
                if future.status == "finished":
                    yield i, future.result()
                    continue
                err = run_error(future)
                if errors == "raise":
                    raise err
                yield i, err
        finally:
            if pending:
                self.client.cancel(list(pending.values()))

    def _serial(self, evaluate, items, shared, errors) -> Iterator[tuple[int, object]]:
        extra = () if shared is None else (shared.value,)
        for i, item in enumerate(items):
            interrupts.check()   # a stop that came between two runs: the next one does not start
            for attempt in range(self.retries + 1):
                try:
                    result = evaluate(item, *extra)
                    break
                except Exception as err:
                    if attempt < self.retries:
                        continue
                    if errors == "raise":
                        raise
                    result = err
            yield i, result

    def map(self, evaluate: Callable[..., R], items: Iterable, shared: Shared | None = None, *,
            on_result: Callable[[int, R], None] | None = None, errors: str = "raise",
            label: str = "runs") -> list[R]:
        """Every item's result, in the order of the items; ``on_result`` as each finishes; a
        progress bar with the rate and ETA on a terminal (``progress``)."""
        items = list(items)
        results: list = [None] * len(items)
        bar = progress_bar(len(items), label, self.progress)
        try:
            for i, result in self.imap(evaluate, items, shared, errors=errors):
                results[i] = result
                if on_result is not None:
                    on_result(i, result)
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        return results

    def close(self) -> None:
        """Disconnect, and close the cluster if this runner started it; idempotent."""
        client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    def __enter__(self) -> "Runner":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_error(future) -> Exception:
    """Why a run's future did not finish: the exception ``evaluate`` raised, or, when the
    scheduler gave up on the run (every worker that took it died: KilledWorker; the cluster
    closed or the run was cancelled: no exception at all), a RuntimeError that says so."""
    try:
        err = future.exception()
    except BaseException as cancelled:   # CancelledError is not an Exception
        err = cancelled
    if isinstance(err, Exception) and type(err).__name__ not in ("KilledWorker", "CancelledError",
                                                                 "FutureCancelledError"):
        return err
    cause = f", {type(err).__name__}: {err}" if err is not None else ""
    return RuntimeError(f"no worker finished the run (Dask: {future.status}{cause}): its workers were lost or the "
                        "cluster closed; run it again (--resume)")


#: How often a loop waiting for a cluster's runs looks for a stop request [s].
STOP_POLL_S = 0.2


def _finished_or_stopped(pending: dict) -> Iterator:
    """The futures of ``pending`` {key: future} as they finish (the caller takes each one out of
    it); KeyboardInterrupt within STOP_POLL_S of a stop request (Ctrl-C, SIGTERM, SIGHUP under
    `interrupts.stop_signals`), which only asks: nothing else looks at it while the runs go on
    in other processes."""
    from distributed import wait
    while pending:
        interrupts.check()
        try:
            done, _ = wait(list(pending.values()), timeout=STOP_POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:
            continue
        yield from sorted(done, key=lambda f: str(f.key))


def progress_bar(total: int, label: str, enabled: bool | None):
    """A tqdm bar on stderr (runs, rate, ETA); None if off (``enabled`` None: on a terminal)."""
    if enabled is False or total == 0 or (enabled is None and not sys.stderr.isatty()):
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit="run", desc=label, dynamic_ncols=True)


def map_runs(evaluate: Callable[[T], R], items: Iterable[T], workers: int | None = None, *,
             scheduler: str | None = None, shared=None, on_result: Callable[[int, R], None] | None = None,
             progress: bool | None = False, retries: int = 0, errors: str = "raise") -> list[R]:
    """``[evaluate(item) for item in items]`` (``evaluate(item, shared)`` with a shared object)
    on a Dask cluster; see the module docstring. One item runs in this process."""
    items = list(items)
    if scheduler is None and len(items) <= 1:
        workers = 0
    with Runner(workers, scheduler, retries=retries, progress=progress) as runner:
        handle = None if shared is None else runner.share(shared)
        return runner.map(evaluate, items, handle, on_result=on_result, errors=errors)


# --- what a worker keeps between runs ---------------------------------------------------------

_PROCESS_LOCK = threading.Lock()
_PROCESS_FOLDER: list[Path] = []
_MATERIALIZED: dict[str, Path] = {}
_POOLS: dict[object, object] = {}


def process_folder() -> Path:
    """This process's scratch folder: a Dask worker's own local directory (removed with the
    worker), else a temporary folder removed at exit."""
    with _PROCESS_LOCK:
        if not _PROCESS_FOLDER:
            folder = None
            if "distributed" in sys.modules:
                try:
                    from distributed import get_worker
                    folder = Path(get_worker().local_directory) / "railcosim"
                except ValueError:   # not inside a worker
                    folder = None
            if folder is None:
                folder = Path(tempfile.mkdtemp(prefix="cosim_process_"))
                atexit.register(shutil.rmtree, folder, True)
            folder.mkdir(parents=True, exist_ok=True)
            _PROCESS_FOLDER.append(folder)
        return _PROCESS_FOLDER[0]


@dataclass(frozen=True)
class SharedFile:
    """A file's content, to send to workers that cannot read the original path; ``path()``
    writes it once per process and returns where."""
    name: str
    data: bytes = field(repr=False)
    digest: str

    @classmethod
    def of_bytes(cls, name: str, data: bytes) -> "SharedFile":
        return cls(name, data, hashlib.sha256(data).hexdigest())

    @classmethod
    def read(cls, path: Path) -> "SharedFile":
        return cls.of_bytes(Path(path).name, Path(path).read_bytes())

    def path(self) -> Path:
        with _PROCESS_LOCK:
            known = _MATERIALIZED.get(self.digest)
        if known is not None:
            return known
        target = process_folder() / self.digest[:16] / self.name
        if not target.exists():
            from cosim.engine.atomic import atomic_write_bytes
            atomic_write_bytes(target, self.data)
        with _PROCESS_LOCK:
            _MATERIALIZED[self.digest] = target
        return target


def process_slave_pool(factory=None):
    """This process's slave pool for ``factory`` (None: FMUs on fmpy): FMUs loaded once per
    process and reset between runs; freed at exit."""
    from cosim.engine.reuse import SlavePool
    key = factory or "fmu"
    with _PROCESS_LOCK:
        pool = _POOLS.get(key)
    if pool is None:
        folder = process_folder()
        with _PROCESS_LOCK:
            pool = _POOLS.get(key)
            if pool is None:
                pool = _POOLS[key] = SlavePool(factory, folder / f"slaves{len(_POOLS)}")
                atexit.register(pool.close)
    return pool


# --- a cluster of command-line processes on this machine ----------------------------------------

class CommandLineCluster:
    """A ``dask scheduler`` and ``n_workers`` ``dask worker --nthreads 1`` processes on
    127.0.0.1, started as a user starts them (with ``dask_environment()``); a context manager
    that ends them. ``address`` is the scheduler's; the processes' output goes to
    ``folder/cluster.log``."""

    def __init__(self, n_workers: int = 2, folder: Path | None = None, start_timeout_s: float = WORKER_WAIT_S):
        self.n_workers = n_workers
        self._own_dir = folder is None
        self.folder = Path(tempfile.mkdtemp(prefix="cosim_cluster_")) if folder is None else Path(folder)
        self.start_timeout_s = start_timeout_s
        self.address: str | None = None
        self._processes: list = []

    def _spawn(self, *args: str):
        import subprocess
        log = open(self.folder / "cluster.log", "ab")
        process = subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, cwd=self.folder, start_new_session=True,
                                   env={**os.environ, **dask_environment()})
        log.close()
        self._processes.append(process)
        return process

    def __enter__(self) -> "CommandLineCluster":
        import json
        import time
        self.folder.mkdir(parents=True, exist_ok=True)
        scheduler_file = self.folder / "scheduler.json"
        scheduler_file.unlink(missing_ok=True)
        try:
            scheduler = self._spawn("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                    "--scheduler-file", str(scheduler_file))
            deadline = time.monotonic() + self.start_timeout_s
            while not scheduler_file.exists():
                if scheduler.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"the dask scheduler did not start; see {self.folder / 'cluster.log'}")
                time.sleep(0.1)
            time.sleep(0.1)   # the file is written in one go, but give it a moment
            self.address = json.loads(scheduler_file.read_text())["address"]
            for i in range(self.n_workers):
                self._spawn("worker", self.address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1",
                            "--local-directory", str(self.folder / f"worker{i}"))
            from distributed import Client
            with Client(self.address, timeout=f"{CONNECT_TIMEOUT_S}s") as client:
                client.wait_for_workers(self.n_workers, timeout=self.start_timeout_s)
        except BaseException:
            self.close()
            raise
        return self

    @property
    def scheduler_pid(self) -> int:
        """The process id of the scheduler."""
        return self._processes[0].pid

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> the process id of the worker (not its nanny)."""
        from distributed import Client
        with Client(self.address, timeout=f"{CONNECT_TIMEOUT_S}s") as client:
            return client.run(os.getpid)

    def close(self) -> None:
        """End the workers, then the scheduler (SIGTERM, then SIGKILL after 10 s)."""
        import subprocess
        # Workers first, so that they do not see their scheduler go and try to reconnect.
        for group in (self._processes[1:], self._processes[:1]):
            for process in group:
                if process.poll() is None:
                    process.terminate()
            for process in group:
                try:
                    process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
        self._processes = []
        if self._own_dir:
            shutil.rmtree(self.folder, ignore_errors=True)

    def __exit__(self, *exc) -> None:
        self.close()
