"""Fault suite, runs: results stream to disk in bounded memory; SIGINT, SIGTERM and SIGHUP at
any moment (during the run, during a write, during the commit) leave a complete prefix marked
partial and no work folder; a CSV and its JSON always come from the same run, also when two
runs write the same name at once or the disk fills between them; --out and --name are checked
before the run; a response that leaves its model or stops being finite ends "diverged"."""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from cosim import cli
from cosim.engine import interrupts, results
from cosim.engine.execution import Diverged
from cosim.engine.master import RunConfig, run
from cosim.engine.observers import DivergenceWatch, RunInfo, SignalOverride
from cosim.engine.recorders import StreamingCsvRecorder
from cosim.engine.results import commit_streamed, read_result
from cosim.study.model.system import rail_vehicle_system, write_system_ssp

RECORD = ["plant.y_c", "plant.a_y_c", "controller.F_front"]


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    # what is tested here does not hang on the step: the .ssp at 1 ms keeps the runs short
    return write_system_ssp(fmu_dir, fmu_dir / "RailVehicle_1ms.ssp", rail_vehicle_system(step_size_s=1e-3))


@pytest.fixture(scope="module")
def native_system_ssp(native_fmu_dir):
    # the same system at 1 ms on the native FMUs (the default of every command)
    return write_system_ssp(native_fmu_dir, native_fmu_dir / "RailVehicle_1ms.ssp",
                            rail_vehicle_system(step_size_s=1e-3))


def check_pair(folder: Path, stem: str = "result") -> dict:
    """The pair in ``folder`` is whole and from one run: the JSON names the CSV's size and
    SHA-256, its rows are the CSV's, the times are the grid's; no temporary file is left."""
    csv_path, json_path = folder / f"{stem}.csv", folder / f"{stem}.json"
    meta = json.loads(json_path.read_text())
    data = csv_path.read_bytes()
    assert meta["csv_bytes"] == len(data) and meta["csv_sha256"] == hashlib.sha256(data).hexdigest()
    assert len(meta["run_id"]) == 32
    lines = data.decode().splitlines()
    assert len(lines) == meta["rows"] + 1 and all(line.count(",") == lines[0].count(",") for line in lines)
    if meta["rows"] >= 1:
        traj = read_csv(str(csv_path))
        t = traj["time"]
        assert t[0] == 0.0 and t[-1] == meta["last_time_s"]
        assert np.allclose(np.diff(t), meta["config"]["step_size_s"], rtol=1e-9, atol=1e-12)
        assert all(np.isfinite(traj[n]).all() for n in traj.dtype.names)
    assert not [p for p in folder.iterdir() if p.name.endswith(".partial")]
    return meta


# --- streaming ---------------------------------------------------------------------------------

def test_the_streamed_csv_equals_the_run_in_memory_bit_for_bit(system_ssp, tmp_path, capsys):
    assert cli.main(["run", str(system_ssp), "--stop", "0.5", "--out", str(tmp_path), "--record", RECORD[0],
                     "--record", RECORD[1], "--record", RECORD[2]]) == 0
    meta = check_pair(tmp_path)
    assert meta["status"] == "complete" and meta["rows"] == 501
    memory = run(RunConfig(system_ssp, stop_time=0.5, record=RECORD))
    time_s, columns, units = read_result(tmp_path / "result.csv")
    assert np.array_equal(time_s, memory.time)
    for name in RECORD:
        assert np.array_equal(columns[name], memory.column(name))
    assert units == {"plant.y_c": "m", "plant.a_y_c": "m/s2", "controller.F_front": "N"}


def test_memory_does_not_grow_with_the_runs_length(native_system_ssp, tmp_path):
    """Resident memory during a 30 s run, every output recorded, in a child process
    (tests/memory_probe.py): streamed to disk it stays where it was after the first 2 s; held in
    memory (the studies' recorder) it grows by the table, which shows the probe sees growth.
    On the native FMUs: what may grow is the master's and the recorders', the same Python on
    either flavour (the pythonfmu FMUs took 2.7 times as long and grew as much). The 30 s
    stay: at 10 s the held table's growth from 2 s (2.1 MB) was under half the table (2.6 MB),
    the test's bar, so a much shorter run would not tell growth from none."""
    probe = Path(__file__).with_name("memory_probe.py")
    done = subprocess.run([sys.executable, str(probe), str(native_system_ssp), str(tmp_path), "30"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    table = 8 * 30001 * (report["columns"] + 1)
    assert report["growth"]["memory"] > 0.5 * table, report
    assert report["growth"]["streaming"] < 0.1 * table, report


# --- output place ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["../../escape", "sub/result", "", ".hidden", ".."])
def test_a_name_that_leaves_the_output_folder_is_refused_before_the_run(system_ssp, tmp_path, capsys, name):
    started = time.perf_counter()
    code = cli.main(["run", str(system_ssp), "--stop", "5", "--out", str(tmp_path / "out"), "--name", name])
    assert code == 2 and "--name" in capsys.readouterr().err
    assert time.perf_counter() - started < 5.0   # refused, not run
    assert not list(tmp_path.parent.glob("escape*")) and not list(tmp_path.rglob("*.csv"))


def test_an_output_folder_that_cannot_be_one_is_refused_before_the_run(system_ssp, tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for out in (a_file, a_file / "below"):
        code = cli.main(["run", str(system_ssp), "--stop", "5", "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2 and f"--out {out} is not allowed" in err
    (tmp_path / "out" / "result.csv").mkdir(parents=True)
    assert cli.main(["run", str(system_ssp), "--stop", "5", "--out", str(tmp_path / "out")]) == 2
    assert "is a folder" in capsys.readouterr().err


# --- signals -----------------------------------------------------------------------------------

def _start(system_ssp, tmp_path, stop="300"):
    env = dict(os.environ, TMPDIR=str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", str(system_ssp), "--stop", stop,
                             "--out", str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, out


def _wait_for_rows(out: Path, proc, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        partial = [p for p in out.glob(".result.csv.*.partial")] if out.exists() else []
        if partial and partial[0].stat().st_size > 100_000:
            return
        time.sleep(0.05)
    raise AssertionError(f"the run wrote nothing in {timeout} s: {proc.communicate()}")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_during_the_run_keeps_a_complete_prefix_marked_partial(system_ssp, tmp_path, signum):
    proc, out = _start(system_ssp, tmp_path)
    _wait_for_rows(out, proc)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    assert f"stopped by {interrupts.signal_name(signum)}" in err and "Traceback" not in err
    meta = check_pair(out)
    assert meta["status"] == "partial" and f"interrupted by {interrupts.signal_name(signum)}" in meta["error"]
    assert 100 < meta["rows"] < 300001
    assert not any((tmp_path / "tmp").iterdir())   # no work folder behind


@pytest.mark.parametrize("delay_s", [0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.1])
def test_sigterm_at_any_moment_leaves_a_whole_pair_or_nothing(system_ssp, tmp_path, delay_s):
    """A short run, SIGTERM at a spread of moments from start-up to the final write: the
    process ends cleanly, and whatever it left is a whole pair from one run."""
    proc, out = _start(system_ssp, tmp_path, stop="1")
    time.sleep(delay_s)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err
    if (out / "result.json").exists():
        meta = check_pair(out)
        # (complete, -15): the signal came after the command was done, while Python shut down
        assert (meta["status"], proc.returncode) in {("complete", 0), ("complete", 143), ("complete", -15),
                                                     ("partial", 143)}, err
    else:   # stopped before the command began: nothing written
        assert proc.returncode in (-signal.SIGTERM, 143) and not (out / "result.csv").exists()
    assert not (tmp_path / "tmp").exists() or not any((tmp_path / "tmp").iterdir())


class _Choppy:
    """A file whose ``cut``-th write writes half its bytes and is then interrupted."""

    def __init__(self, file, cut):
        self._file, self._cut, self._n = file, cut, 0

    def write(self, data):
        self._n += 1
        if self._n == self._cut:
            self._file.write(data[: len(data) // 2])
            raise KeyboardInterrupt("during the write")
        return self._file.write(data)

    def __getattr__(self, name):
        return getattr(self._file, name)


def test_an_interrupt_in_the_middle_of_a_write_leaves_whole_rows(system_ssp, tmp_path):
    class ChoppyRecorder(StreamingCsvRecorder):
        def _open(self):
            super()._open()
            self._file = _Choppy(self._file, cut=3)   # the header, one block, then half a block
    recorder = ChoppyRecorder(tmp_path / "result.csv", RECORD, block_rows=100)
    r = run(RunConfig(system_ssp, stop_time=1.0, record=RECORD), recorder=recorder)
    assert r.interrupted and r.status == "partial"
    commit_streamed(recorder, r, tmp_path, "result")
    meta = check_pair(tmp_path)
    # the cut block is cut off and written again whole: every observed row, each one whole
    assert meta["rows"] == recorder.rows == 300 and meta["last_time_s"] == pytest.approx(0.299)


def test_a_signal_during_the_commit_is_held_until_the_pair_is_in_place(system_ssp, tmp_path, monkeypatch):
    r = run(RunConfig(system_ssp, stop_time=0.1, record=RECORD))
    real_replace = os.replace
    calls = []

    def replace(src, dst):
        real_replace(src, dst)
        calls.append(dst)
        if len(calls) == 1:   # between the CSV's rename and the JSON's
            os.kill(os.getpid(), signal.SIGTERM)
    monkeypatch.setattr(results.os, "replace", replace)
    session = signal.signal(signal.SIGTERM, signal.SIG_DFL)   # not the session's: it would stop the tests
    try:
        with interrupts.stop_signals() as stop:
            results.write_result(r, tmp_path, "result")
            assert len(calls) == 2
    finally:
        signal.signal(signal.SIGTERM, session)
    assert stop.signal == signal.SIGTERM   # delivered, after both renames
    check_pair(tmp_path)


# --- two runs, one output ---------------------------------------------------------------------

def test_concurrent_commits_to_one_name_never_mix_a_pair(system_ssp, tmp_path, monkeypatch):
    short = run(RunConfig(system_ssp, stop_time=0.01, record=RECORD))
    long = run(RunConfig(system_ssp, stop_time=0.05, record=RECORD))
    real_replace, rng = os.replace, np.random.default_rng(1)

    def slow_replace(src, dst):   # widen the window between the two renames of a commit
        real_replace(src, dst)
        time.sleep(rng.uniform(0, 0.004))
    monkeypatch.setattr(results.os, "replace", slow_replace)
    for attempt in range(30):
        threads = [threading.Thread(target=results.write_result, args=(r, tmp_path, "result")) for r in (short, long)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert check_pair(tmp_path)["rows"] in (11, 51)


def test_two_processes_writing_one_output_leave_one_runs_pair(native_system_ssp, tmp_path):
    # On the native FMUs the two runs take milliseconds, so the two commits come closer together
    # than on the pythonfmu FMUs' (about 0.1 s apart there): the same lock, harder pressed.
    out = tmp_path / "out"
    procs = [subprocess.Popen([sys.executable, "-m", "cosim", "run", str(native_system_ssp), "--stop", stop,
                               "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for stop in ("0.5", "0.6")]
    for p in procs:
        p.communicate(timeout=300)
        assert p.returncode == 0
    assert check_pair(out)["rows"] in (501, 601)


def test_a_full_disk_before_the_json_leaves_the_old_pair_untouched(system_ssp, tmp_path, monkeypatch):
    old = run(RunConfig(system_ssp, stop_time=0.01, record=RECORD))
    results.write_result(old, tmp_path, "result")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    new = run(RunConfig(system_ssp, stop_time=0.05, record=RECORD))
    real_dumps = json.dumps

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(results.json, "dumps", full)
    with pytest.raises(OSError, match="No space left"):
        results.write_result(new, tmp_path, "result")
    monkeypatch.setattr(results.json, "dumps", real_dumps)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    assert check_pair(tmp_path)["rows"] == 11


# --- divergence --------------------------------------------------------------------------------

def test_a_loop_that_grows_without_bound_ends_diverged_at_the_time_it_left_the_model(system_ssp, tmp_path, capsys):
    out = tmp_path / "out"
    code = cli.main(["run", str(system_ssp), "--stop", "10", "--set", "controller.C_front=1e9",
                     "--set", "controller.C_rear=1e9", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "the response diverged" in err and "the range its FMU is designed to operate in" in err
    meta = check_pair(out)
    assert meta["status"] == "diverged" and meta["rows"] < 100
    # independently: the last row recorded holds a displacement beyond the plant's declared 1 m / 1 rad
    traj = read_csv(str(out / "result.csv"))
    last = {n: traj[n][-1] for n in traj.dtype.names}
    beyond = [n for n, v in last.items() if (n.endswith("[m]") or n.endswith("[rad]")) and abs(v) > 1.0]
    assert beyond and f"at t = {meta['last_time_s']:g} s" in meta["error"]
    assert all(abs(traj[n][:-1]).max() <= 1.0 for n in traj.dtype.names if n.endswith(("[m]", "[rad]")))


def test_a_non_finite_output_ends_the_run_diverged_naming_it(system_ssp):
    nan_after = SignalOverride("plant.v_body_front", lambda t: float("nan") if t >= 0.05 - 1e-12 else 0.0)
    r = run(RunConfig(system_ssp, stop_time=1.0, record=RECORD), manipulators=[nan_after])
    assert r.status == "diverged" and "plant.v_body_front is not finite at t = 0.05 s" in r.error
    assert "input v_body_front = nan" in r.error   # and who refused it
    assert r.time.size == 50 and np.isfinite(r.data).all()


@pytest.mark.parametrize("scenario", [2, 5])
def test_healthy_runs_are_not_called_diverged(system_ssp, scenario):
    r = run(RunConfig(system_ssp, stop_time=3.0, overrides={"track": {"spectrum": scenario}}, record=RECORD))
    assert r.status == "complete" and r.error is None


def test_the_watch_uses_the_declared_ranges_and_catches_non_finite_values():
    info = RunInfo(0.0, 1.0, 0.1, 10, ("a.x", "a.v", "b.f"), ("m", "m/s", "N"))
    watch = DivergenceWatch({"a.x": (-1.0, 1.0), "b.f": (0.0, None)})
    watch.start(info)
    watch.observe(0, 0.0, np.array([1.0, 1e300, 0.0]))          # on the bounds, a huge but finite value
    for values, text in [([1.0001, 0.0, 0.0], "a.x = 1.0001 m at t = 0.5 s is outside [-1, 1] m"),
                         ([0.0, np.inf, 0.0], "a.v = inf m/s at t = 0.5 s is not finite"),
                         ([0.0, np.nan, 0.0], "a.v = nan m/s at t = 0.5 s is not finite"),
                         ([0.0, 0.0, -1.0], "b.f = -1 N at t = 0.5 s is outside >= 0 N")]:
        with pytest.raises(Diverged, match=text.replace("[", "\\[").replace("]", "\\]").replace("+", "\\+")):
            watch.observe(5, 0.5, np.array(values))


def test_the_watch_screen_decides_as_the_direct_comparison_with_every_kind_of_range():
    """The watch screens each point with a sum of squares (cosim.engine.observers) and takes
    the exact test only when the screen fails: over random ranges (both sides, one side, min =
    max, none) and random values (in and out of range, inf, nan, huge), it must end a run exactly
    where lo <= value <= hi fails for some signal, and never warn."""
    rng = np.random.default_rng(20261224)
    names = tuple(f"c.v{i}" for i in range(12))
    kinds = [(-1.0, 1.0), (None, 2.0), (0.5, None), (0.0, 3.0), (1.0, 1.0), (None, None)]
    for _ in range(3000):
        ranges = {n: kinds[rng.integers(len(kinds))] for n in names if rng.random() < 0.8}
        watch = DivergenceWatch(ranges)
        watch.start(RunInfo(0.0, 1.0, 1.0, 1, names, ("1",) * len(names)))
        values = rng.normal(scale=rng.choice([0.1, 1.0, 3.0]), size=len(names))
        if rng.random() < 0.2:
            values[rng.integers(len(names))] = rng.choice([np.nan, np.inf, -np.inf, 1e300, -1e303])
        lo = np.array([-np.inf if ranges.get(n, (None, None))[0] is None else ranges[n][0] for n in names])
        hi = np.array([np.inf if ranges.get(n, (None, None))[1] is None else ranges[n][1] for n in names])
        outside = not (np.isfinite(values).all() and (lo <= values).all() and (values <= hi).all())
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                watch.observe(0, 0.0, values)
                ended = False
            except Diverged:
                ended = True
        assert ended == outside, (ranges, values)
    # one unit in the last place outside a two-sided range, the rest well inside
    watch = DivergenceWatch({n: (-1.0, 1.0) for n in names})
    watch.start(RunInfo(0.0, 1.0, 1.0, 1, names, ("1",) * len(names)))
    watch.observe(0, 0.0, np.full(len(names), 1.0))
    with pytest.raises(Diverged, match="c.v3 = 1 1 at t = 0 s is outside"):
        watch.observe(0, 0.0, np.where(np.arange(len(names)) == 3, np.nextafter(1.0, 2.0), 0.5))
