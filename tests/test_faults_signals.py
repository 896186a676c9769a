"""Fault suite, signals on every command: one SIGTERM (or Ctrl-C) stops a sweep on a local
cluster, a tuning and a comparison within seconds, cancels the pending runs, keeps the finished
ones and says how many of how many; a comparison stopped part-way writes a report marked
partial; a second signal while the kept results are written is only noted; a host's own
handler (pytest's session here) gets the signal when the command's block ends."""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from cosim.engine import interrupts
from cosim.study.model.system import write_system_ssp

#: How long a command may take to stop after the signal [s]: the run in hand ends at its next
#: communication point, the pending ones are cancelled; the rest is closing the cluster.
STOP_WITHIN_S = 15.0


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    return write_system_ssp(fmu_dir)


def _command(tmp_path, *args, plots_rasterized=True):
    """`cosim ARGS` in a child process; without ``plots_rasterized``, a report's plots are built
    but written as one-pixel PNGs (tests/unrasterized_cosim.py), for a test of what it writes."""
    env = dict(os.environ, TMPDIR=str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir(exist_ok=True)
    cosim = ["-m", "cosim"] if plots_rasterized else [str(Path(__file__).with_name("unrasterized_cosim.py"))]
    return subprocess.Popen([sys.executable, *cosim, *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _signal_after(proc, marker: str, signum=signal.SIGTERM, timeout_s=180.0) -> tuple[str, str, float]:
    """Send ``signum`` once a stdout line contains ``marker``; (stdout, stderr, seconds to exit)."""
    seen = []
    deadline = time.monotonic() + timeout_s
    for line in proc.stdout:
        seen.append(line)
        if marker in line:
            break
        if time.monotonic() > deadline:
            break
    else:
        raise AssertionError("the command ended before " + repr(marker) + ": " + "".join(seen) + (proc.stderr.read() if proc.stderr else ""))
    t0 = time.monotonic()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    return "".join(seen) + out, err, time.monotonic() - t0


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# --- class: one signal stops every command, keeping and counting what finished --------------------

def test_one_sigterm_stops_a_sweep_on_a_local_cluster_within_seconds(system_ssp, tmp_path):
    out = tmp_path / "sweep"
    # 1 s runs: the seven left after the first row take about 2 s on the two workers, against the
    # 0.2 s the study takes to see the stop. With 3 s runs the stop took 3.5-4 s after the signal,
    # with 1 s runs 1.8-1.9 s (the runs the workers hold are not cut short).
    proc = _command(tmp_path, "sweep", str(system_ssp), "--stop", "1", "--workers", "2", "--no-plots",
                    "--vary", "controller.alpha=0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8", "--out", str(out))
    said, err, took = _signal_after(proc, "[1/8]")
    assert proc.returncode == 143, err
    assert took < STOP_WITHIN_S, f"stopped {took:.1f} s after the signal"
    rows = _rows(out / "sweep.csv")
    assert 1 <= len(rows) < 8 and all(r["status"] == "complete" for r in rows)
    assert f"interrupted: {len(rows)} of 8 rows written" in said and "Traceback" not in err
    assert "Interrupted:" in (out / "sweep.md").read_text()
    assert not any((tmp_path / "tmp").glob("cosim_*"))


def test_one_sigterm_stops_a_tuning_and_says_what_it_kept(system_ssp, tmp_path):
    out = tmp_path / "tune"
    proc = _command(tmp_path, "tune", str(system_ssp), "--stop", "1", "--workers", "0", "--engine", "reference",
                    "--tune", "controller.alpha=0:1", "--popsize", "3", "--generations", "3", "--out", str(out))
    said, err, took = _signal_after(proc, "differential evolution")
    assert proc.returncode == 143, err
    assert took < STOP_WITHIN_S, f"stopped {took:.1f} s after the signal"
    runs = _rows(out / "tune_runs.csv")
    assert f"interrupted: {len(runs)} runs and 1 of 1 passive runs kept" in said
    assert not (out / "tune.md").exists()   # no candidate is chosen from a part of a generation


def test_a_comparison_stopped_in_its_studies_writes_a_report_marked_partial(system_ssp, tmp_path):
    out = tmp_path / "report"
    proc = _command(tmp_path, "compare", str(system_ssp), "--stop", "0.5", "--vehicle", "paper",
                    "--scenario", "paper_bounded", "--seeds", "2", "--bandwidths", "", "--no-error-estimate",
                    "--workers", "0", "--out", str(out), plots_rasterized=False)
    said, err, took = _signal_after(proc, "tasks of the error estimate")
    assert proc.returncode == 143, err
    # The report is written after the stop; its plots are built but not rasterized (5 s of the
    # 7 s this took with them): what is tested is what the report says, its PNGs are tested in
    # tests/test_report.py, also those of runs cut short.
    assert took < STOP_WITHIN_S
    report = (out / "report.md").read_text()
    verdict = report.index("## Summary")
    mark = report.index("**PARTIAL REPORT: the study was stopped by SIGTERM.**")
    assert mark < verdict and "Headline pairs complete: 1 of 1" in report
    assert "robustness study over seeds and speeds: " in report and " of 8 tasks finished" in report
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "partial" and summary["partial"]["stopped_by"] == "SIGTERM"
    assert "partial report written" in said


# --- class: a second signal while the kept results are written -----------------------------------

def test_a_second_signal_after_the_stop_was_taken_up_is_only_noted(capsys):
    session = signal.signal(signal.SIGTERM, signal.SIG_DFL)   # not the session's handler: it would stop pytest
    try:
        with interrupts.stop_signals() as stop:
            os.kill(os.getpid(), signal.SIGTERM)      # the first: a request
            with pytest.raises(KeyboardInterrupt):
                interrupts.check()                    # taken up where the run looks for it
            os.kill(os.getpid(), signal.SIGINT)       # the second, while writing: noted, not raised
            time.sleep(0.01)
        assert stop.signal == signal.SIGTERM
        with interrupts.stop_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            with pytest.raises(KeyboardInterrupt):    # not taken up yet: a run stuck in an FMU
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.01)
    finally:
        signal.signal(signal.SIGTERM, session)
    assert "Ctrl-C (SIGINT) again: stopping already, writing what was kept" in capsys.readouterr().err


def test_a_hosts_own_handler_gets_the_signal_when_the_command_ends():
    got = []
    previous = signal.signal(signal.SIGTERM, lambda s, f: got.append(s))
    try:
        with interrupts.stop_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
            assert got == []                          # the command's: a request to stop
        assert got == [signal.SIGTERM]                # then the host's, which stops too
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_sigterm_stops_a_pytest_session_whose_test_runs_a_command(tmp_path):
    """CI's time limit sends SIGTERM: the session stops, though the test was inside `cosim run`."""
    root = Path(__file__).resolve().parents[1]
    # the project's conftest and what it imports
    for name in ("conftest.py", "blas_helpers.py", "built_once.py", "one_pixel_png.py"):
        (tmp_path / name).write_text((root / "tests" / name).read_text())
    (tmp_path / "test_long.py").write_text(textwrap.dedent(f"""
        from cosim import cli

        def test_a_long_command(tmp_path):
            print("started", flush=True)
            for _ in range(50):
                cli.main(["run", {str(root / "fmus" / "RailVehicle.ssp")!r}, "--stop", "100",
                          "--out", str(tmp_path)])
    """))
    proc = subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", str(tmp_path)],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    said, _, took = _signal_after(proc, "started")
    time.sleep(0)
    assert took < STOP_WITHIN_S and proc.returncode != 0, said
    assert "KeyboardInterrupt" in said and "pytest stopped by SIGTERM" in said


def test_a_second_ctrl_c_while_a_run_cleans_up_leaks_nothing(system_ssp, tmp_path, monkeypatch, capsys):
    # before: the work folder stayed (3 of 3 tries) and the JSON lost the time of the stop. The
    # first Ctrl-C from another thread once the run is under way (its CSV is opened at the first
    # communication point); the second as the run removes its work folder.
    import tempfile
    import threading
    from types import SimpleNamespace

    from cosim import cli
    from cosim.engine import master

    def rmtree(path, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
        shutil.rmtree(path, *args, **kwargs)
    import shutil
    monkeypatch.setattr(master, "shutil", SimpleNamespace(rmtree=rmtree))
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    out = tmp_path / "out"
    cancelled = threading.Event()

    def first_ctrl_c():   # polled, where a timer of 1 s waited for the run to be under way
        deadline = time.monotonic() + 120.0
        while not cancelled.is_set() and not list(out.glob(".result.csv.*.partial")):
            if time.monotonic() > deadline:
                return
            time.sleep(0.01)
        if not cancelled.is_set():
            os.kill(os.getpid(), signal.SIGINT)
    timer = threading.Thread(target=first_ctrl_c)
    timer.start()
    try:
        code = cli.main(["run", str(system_ssp), "--stop", "300", "--out", str(out)])
    finally:
        cancelled.set()
        timer.join()
    assert code == 130
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "partial" and "interrupted by Ctrl-C (SIGINT) at t = " in meta["error"]
    assert not any((tmp_path / "tmp").iterdir()) and not list(out.glob(".*partial"))
    assert "Ctrl-C (SIGINT) again: stopping already" in capsys.readouterr().err
