"""Slaves reused from run to run (cosim.engine.reuse): fmi2Reset and a new initialization give
the run a fresh FMU would give, bit for bit, also after a run that failed."""
import threading

import numpy as np
import pytest

from cosim.engine.master import RunConfig, run
from cosim.engine.observers import SignalOverride
from cosim.engine.reuse import SlavePool
from cosim.study.model.system import CONTROLLER, rail_vehicle_system, write_system_ssp
from cosim.study.evaluation.reference import in_process_slave


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    # what is tested here does not hang on the step: the .ssp at 1 ms keeps the runs short
    return write_system_ssp(fmu_dir, fmu_dir / "RailVehicle_1ms.ssp", rail_vehicle_system(step_size_s=1e-3))


def _configs(system_ssp):
    """Runs that differ in every component: track seed and spectrum, vehicle speed, law and gain."""
    return [RunConfig(system_ssp, stop_time=0.3, overrides={"track": {"seed": seed, "spectrum": spectrum, "V": v},
                                                           "plant": {"V": v}, CONTROLLER: controller})
            for seed, spectrum, v, controller in ((1, 5, 83.3, {"law": 3, "C_front": 1e6}),
                                                  (2, 2, 60.0, {"law": 0}),
                                                  (3, 1, 83.3, {"law": 4, "alpha": 0.8, "tau_s": 0.01}))]


def test_reused_fmus_give_the_runs_of_fresh_ones_bit_for_bit(system_ssp):
    configs = _configs(system_ssp)
    fresh = [run(c) for c in configs]
    with SlavePool() as pool:
        reused = [run(c, slave_factory=pool.factory) for c in configs + configs[::-1]]
        assert (pool.created, pool.reused, pool.idle()) == (3, 3 * 5, 3)
    for a, b in zip(fresh + fresh[::-1], reused):
        assert a.status == b.status == "complete"
        assert b.names == a.names and np.array_equal(a.data, b.data)
        assert a.config["parameters"] == b.config["parameters"]


def test_a_failed_run_leaves_nothing_behind_for_the_next(system_ssp):
    good = _configs(system_ssp)[0]
    expected = run(good)
    # inside the declared ranges, refused by the first and the last slave when they initialize
    refused = {"track": {"wavelength_min": 50.0, "wavelength_max": 10.0}}, {CONTROLLER: {"F_max": 0.0}}
    with SlavePool() as pool:
        for overrides in refused:
            bad = RunConfig(system_ssp, stop_time=0.3, overrides=overrides)
            first = run(bad, slave_factory=pool.factory)
            assert first.status == "partial" and first.refused
            assert "is not allowed" in first.error or "are not allowed together" in first.error
            again = run(good, slave_factory=pool.factory)
            assert np.array_equal(again.data, expected.data)
            # The error of a reused instance quotes its own run's messages, not those of the runs before
            # (the first also has the instantiation's: the library found its module loaded already).
            second = run(bad, slave_factory=pool.factory)
            assert first.error.endswith(second.error.split("FMU said: ")[1])
            assert second.error.count("wavelength_min_m") == first.error.count("wavelength_min_m")
            assert second.error.count("is not allowed") == first.error.count("is not allowed")
        # A run that fails mid-way: a non-finite track input from t = 0.1 s, which the divergence
        # watch stops at, naming the signal.
        nan_input = SignalOverride("track.y_a_1", lambda t: float("nan") if t > 0.1 else 0.0)
        failed = run(good, manipulators=[nan_input], slave_factory=pool.factory)
        assert failed.status == "diverged" and "track.y_a_1 is not finite at t = 0.101 s" in failed.error
        assert 0.1 <= failed.time[-1] < 0.3
        assert np.array_equal(run(good, slave_factory=pool.factory).data, expected.data)


def test_in_process_slaves_are_pooled_too(system_ssp):
    configs = _configs(system_ssp)
    fresh = [run(c, slave_factory=in_process_slave) for c in configs]
    with SlavePool(in_process_slave) as pool:
        reused = [run(c, slave_factory=pool.factory) for c in configs]
        assert pool.created == 3 and pool.reused == 6
    assert all(np.array_equal(a.data, b.data) for a, b in zip(fresh, reused))


def test_a_slave_serves_one_run_at_a_time(system_ssp, tmp_path):
    from cosim.engine import ssp
    fmu = ssp.extract_ssp(system_ssp, tmp_path)["controller"]
    with SlavePool() as pool:
        a, b = pool.factory("controller", fmu, tmp_path), pool.factory("controller", fmu, tmp_path)
        assert a is not b and a.slave is not b.slave and pool.created == 2
        for lent in (a, b):
            lent.initialize(0.0, 1.0, {})
            lent.free()
        assert pool.idle() == 2
        again = {id(pool.factory("controller", fmu, tmp_path).slave) for _ in range(2)}
        assert again == {id(a.slave), id(b.slave)} and pool.reused == 2
        # Another component name is another instance, even of the same file.
        assert pool.factory("other", fmu, tmp_path).slave not in (a.slave, b.slave)


def test_concurrent_runs_on_one_pool_give_the_serial_results(system_ssp):
    configs = _configs(system_ssp)[:2]
    expected = [run(c) for c in configs]
    results = [None, None]
    with SlavePool() as pool:
        threads = [threading.Thread(target=lambda i=i: results.__setitem__(i, run(configs[i], slave_factory=pool.factory)))
                   for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert all(np.array_equal(e.data, r.data) for e, r in zip(expected, results))


def test_a_closed_pool_lends_nothing(system_ssp, tmp_path):
    pool = SlavePool(directory=tmp_path / "pool")
    run(_configs(system_ssp)[0], slave_factory=pool.factory)
    pool.close()
    assert pool.idle() == 0
    with pytest.raises(RuntimeError, match="closed"):
        run(_configs(system_ssp)[0], slave_factory=pool.factory)


def test_fmus_loaded_by_many_threads_at_once_leave_the_working_directory_alone(fmu_dir, tmp_path):
    # fmpy enters an FMU's binaries folder to load it, and goes back to the folder it found on
    # entry; loads that interleave go back to each other's folders, which are removed later.
    # A switch interval of 1 µs makes them interleave: without FmuSlave's lock, 10 runs of 10 of
    # this test ended in a removed folder.
    import os
    import shutil
    import sys

    from cosim.engine.slave import FmuSlave
    start, errors = os.getcwd(), []

    def load(i):
        try:
            for k in range(25):
                folder = tmp_path / f"t{i}-{k}"
                FmuSlave(f"c{i}", fmu_dir / "SkyhookController.fmu", folder).free()
                shutil.rmtree(folder)
        except Exception as error:   # noqa: BLE001 - the assertion below names it
            errors.append(error)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=load, args=(i,)) for i in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        try:
            cwd = os.getcwd()
        except FileNotFoundError:
            cwd = "a removed folder"
    finally:
        sys.setswitchinterval(interval)
        os.chdir(start)   # the other tests of this worker run where they started
    assert errors == [] and cwd == start
