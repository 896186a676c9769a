"""Studies on real Dask clusters on 127.0.0.1: a LocalCluster, and a `dask scheduler` with two
`dask worker` processes started here from the command line and ended after. The rows equal
the serial study's bit for bit (every cell but the wall time); a worker killed mid-study takes
its run with it, the scheduler runs it again on the other worker, and the study completes.
The serial studies run here with two BLAS threads, as in a process a user starts on a machine
with several cores (a Dask worker runs one): the runs pin one thread themselves
(cosim.engine.blas), so the numbers agree. The local cluster's study runs on the pythonfmu
FMUs, whose plant computes with numpy, so that a run that did not pin its BLAS thread would
show; the command-line cluster's on the native FMUs (the default of every command), on which
its runs take a fraction of the time: what it adds is how a study reaches a scheduler's own
workers and survives one of them dying, the same whichever FMUs the runs load."""
import csv
import os
import signal

import pytest
from threadpoolctl import threadpool_limits

from cosim.study.model.config import StudyConfig
from cosim.study.drivers.runner import CommandLineCluster, Runner
from cosim.study.drivers.sweep import sweep
from cosim.study.model.system import write_system_ssp

SPECS = ["controller.C_front+controller.C_rear=5e5,1.5e6", "seed=1,2", "speed=250,300"]


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    return write_system_ssp(fmu_dir)


@pytest.fixture(scope="module")
def study(system_ssp):
    return StudyConfig(system_ssp, scenarios=("german_high",), stop_time=0.5)


@pytest.fixture(scope="module")
def native_study(native_fmu_dir):
    return StudyConfig(write_system_ssp(native_fmu_dir), scenarios=("german_high",), stop_time=0.5)


def _serial_rows(study, out):
    with threadpool_limits(2, user_api="blas"):
        sweep(study, SPECS, out, workers=0, plots=False, echo=lambda s: None)
    return _cells(out)


@pytest.fixture(scope="module")
def serial_rows(study, tmp_path_factory):
    return _serial_rows(study, tmp_path_factory.mktemp("serial"))


@pytest.fixture(scope="module")
def native_serial_rows(native_study, tmp_path_factory):
    return _serial_rows(native_study, tmp_path_factory.mktemp("native_serial"))


@pytest.fixture(scope="module")
def command_line_cluster(tmp_path_factory):
    with CommandLineCluster(2, tmp_path_factory.mktemp("cluster")) as cluster:
        yield cluster


def _cells(folder):
    """Every cell of sweep.csv and passive.csv but the wall times, as text."""
    out = []
    for name in ("sweep.csv", "passive.csv"):
        with open(folder / name, newline="") as f:
            out.append([{k: v for k, v in r.items() if k != "wall time [s]"} for r in csv.DictReader(f)])
    return out


def test_a_local_cluster_gives_the_serial_rows_bit_for_bit(study, serial_rows, tmp_path):
    said = []
    sweep(study, SPECS, tmp_path, workers=2, plots=False, echo=said.append)
    rows, passives = _cells(tmp_path)
    assert len(rows) == 8 and len(passives) == 4 and all(r["status"] == "complete" for r in rows)
    assert [rows, passives] == serial_rows


def test_a_command_line_cluster_gives_the_serial_rows_bit_for_bit(native_study, native_serial_rows,
                                                                    command_line_cluster, tmp_path):
    with Runner(scheduler=command_line_cluster.address) as runner:
        assert runner.n_workers() == 2
        sweep(native_study, SPECS, tmp_path, plots=False, runner=runner, echo=lambda s: None)
    assert _cells(tmp_path) == native_serial_rows


def test_a_worker_killed_mid_study_and_the_study_still_completes(native_study, native_serial_rows, command_line_cluster,
                                                                 tmp_path):
    # The command-line cluster's study and its serial rows (a 2 s study on the pythonfmu FMUs with
    # a serial reference of its own took 5 to 8 times as long): its 12 runs (4 passive, then 8
    # active) are submitted at once and handed out in that order, so the second row comes in with
    # about half of them still to run, and the scheduler has given each worker its next ones (the
    # victim held two in each of five tries); `lost` is what it held, and the test fails if it
    # held nothing.
    address, victim = sorted(command_line_cluster.worker_pids().items())[0]
    lost = []

    with Runner(scheduler=command_line_cluster.address) as runner:
        def echo(line):
            if line.startswith("  [2/") and not lost:
                lost.extend(runner.client.processing()[address])   # the runs it takes with it
                os.kill(victim, signal.SIGKILL)

        sweep(native_study, SPECS, tmp_path, plots=False, runner=runner, echo=echo)
    assert lost, "the killed worker was running nothing"
    with pytest.raises(ProcessLookupError):
        os.kill(victim, 0)
    assert _cells(tmp_path) == native_serial_rows
    assert all(r["status"] == "complete" for r in _cells(tmp_path)[0])
