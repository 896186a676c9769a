"""The system file RailVehicle.ssp in OSP libcosim, against our master (docs/interop.md).

The paper scenario as the .ssd describes it (track spectrum 5 = paper_bounded, seed 1, the
plant's paper preset, the controller's default law 3 at its default gains), at the .ssd's step
(`cosim.study.model.system.SSP_STEP_S`, 1/8 ms: the step at which hosts that hold their inputs
give the study's figures), and the same system at 1 ms. libcosim's fixed-step algorithm steps
every FMU, then passes each output to the inputs it drives (Jacobi), so it is compared with our
master's algorithm="jacobi". Three things differ besides the coupling order, and the tests pin
them down:

1. libcosim samples an output right after fmi2DoStep, before it sets that point's inputs; our
   master records every output with the inputs of its point (for an output with direct
   feedthrough, read again after the inputs are set). `with_the_points_inputs` turns
   libcosim's samples into the latter, from libcosim's own samples.
2. libcosim calls fmi2SetupExperiment with no stop time (its execution is built with
   `setup(start, nullopt)`), so the track FMU covers its default 10 s; our master announces
   the stop time of the run. The track is the same function of position either way (tested).
3. libcosim's time is an integer number of nanoseconds, converted to seconds for each
   fmi2DoStep(t_k, h_k) with h_k = t_{k+1} - t_k: these differ from our master's
   t_k = start + k*h and constant h in the last bits, at 1/8 ms as at 1 ms (at 1 ms h_k
   takes 10 different values over 2 s). The plant's exact discretization is computed for each
   distinct h, so results differ at the 1e-14 level. At 1 ms: a Jacobi loop with libcosim's
   time arithmetic reproduces libcosim bit for bit; the same loop with the master's time
   arithmetic reproduces the master bit for bit.

Then the figures: libcosim's passive and active runs, computed from its own samples, give our
Jacobi's figures, and agree within 1 percentage point with our Gauss-Seidel's and with the
study's converged ones.
"""
from __future__ import annotations

import dataclasses
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.engine import ssp as sspmod
from cosim.engine.master import RunConfig, run
from cosim.study.drivers import convergence as cv
from cosim.study.model.config import DEFAULT_ALGORITHM, STUDY_STEP_S, StudyConfig
from cosim.study.model.system import CONTROLLER, SSP_STEP_S, rail_vehicle_system, write_system_ssp
from blas_helpers import blas_pools
from libcosim_helpers import PLANT_FORCES, run_libcosim_time_series, with_the_points_inputs

STEP_NS = round(SSP_STEP_S * 1e9)   # the .ssd's step
STEPS = round(0.5 / SSP_STEP_S)     # 0.5 s of samples
MS_STEP_NS = 1_000_000
MS_STEPS = 2000                         # 2 s at 1 ms
FIGURES_S = 3.0                         # the runs of the figures (Sperling's Wz needs 2 s)
COMPARED = ["plant.y_c", "plant.a_y_c", "controller.F_front", "plant.v_body_front"]
# libcosim also records the inputs the FMUs were stepped with, to see the one-step lag.
LAGGED = {"plant.F_front": "controller.F_front", "plant.F_rear": "controller.F_rear",
          "controller.v_body_front": "plant.v_body_front", "plant.y_a_1": "track.y_a_1"}
RELATIVE_TOLERANCE = 1e-12      # of the series' peak


@pytest.fixture(scope="module")
def system_ssp(fmu_dir) -> Path:
    return write_system_ssp(fmu_dir)


@pytest.fixture(scope="module")
def ms_ssp(fmu_dir) -> Path:
    return write_system_ssp(fmu_dir, fmu_dir / "RailVehicle_1ms.ssp", rail_vehicle_system(step_size_s=1e-3))


#: The figures' pair runs on the native FMUs: the passive and the active system. The figures do not
#: hang on the flavour (tests/native_c/test_equality.py: the native FMUs give the pythonfmu ones'
#: numbers bit for bit), and libcosim with the pythonfmu FMUs is the subject of the tests above.
@pytest.fixture(scope="module")
def native_system_ssp(native_fmu_dir) -> Path:
    return write_system_ssp(native_fmu_dir)


@pytest.fixture(scope="module")
def native_passive_ssp(native_fmu_dir) -> Path:
    system = rail_vehicle_system()
    components = tuple(dataclasses.replace(c, parameters={**c.parameters, "law": 0}) if c.name == CONTROLLER else c
                       for c in system.components)
    return write_system_ssp(native_fmu_dir, native_fmu_dir / "RailVehicle_passive.ssp",
                            dataclasses.replace(system, components=components))


@pytest.fixture(scope="module")
def libcosim(system_ssp):
    names = sorted(set(COMPARED) | set(LAGGED) | set(LAGGED.values()))
    return run_libcosim_time_series(system_ssp, STEPS, names)


@pytest.fixture(scope="module")
def libcosim_ms(ms_ssp):
    return run_libcosim_time_series(ms_ssp, MS_STEPS, COMPARED + list(PLANT_FORCES))


@pytest.fixture(scope="module")
def master_jacobi(system_ssp):
    return run(RunConfig(system_ssp, stop_time=STEPS * SSP_STEP_S, algorithm="jacobi", record=COMPARED,
                         progress=False))


@pytest.fixture(scope="module")
def master_jacobi_ms(ms_ssp):
    return run(RunConfig(ms_ssp, stop_time=2.0, algorithm="jacobi", record=COMPARED, progress=False))


def series(libcosim_result, name) -> np.ndarray:
    return np.array(libcosim_result["series"][name]["values"])


def all_series(libcosim_result) -> dict[str, np.ndarray]:
    return {name: series(libcosim_result, name) for name in libcosim_result["series"]}


def peak_relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_the_ssd_step_is_a_whole_number_of_nanoseconds():
    assert STEP_NS / 1e9 == SSP_STEP_S and STEPS * SSP_STEP_S == 0.5


def test_libcosim_loads_the_system_file_and_runs_the_scenario(libcosim, system_ssp):
    result, log = libcosim
    assert result["ok"] and result["error_code"] == 0, log[-2000:]
    assert "SSP parameter set" not in log          # every .ssd value was applied
    assert result["current_time"] == STEPS * STEP_NS
    for name, s in result["series"].items():
        assert s["steps"] == list(range(1, STEPS + 1)), name
        assert s["times"] == [STEP_NS * k for k in range(1, STEPS + 1)], name
        assert np.isfinite(s["values"]).all(), name
    # the vehicle moves and the controller pushes: an active, non-trivial run
    assert np.ptp(series(result, "plant.y_c")) > 1e-5
    assert np.ptp(series(result, "controller.F_front")) > 10.0
    # the .ssd asked for the paper_bounded track: uniform samples within 10 mm
    assert 5e-3 < np.max(np.abs(series(result, "track.y_a_1"))) <= 0.010


def test_libcosim_inputs_lag_their_sources_by_one_step(libcosim):
    result, _ = libcosim
    for destination, source in LAGGED.items():
        # after step k the FMU's input holds what the source output had after step k-1
        assert (series(result, destination)[1:] == series(result, source)[:-1]).all(), destination
        assert not (series(result, destination) == series(result, source)).all(), destination


def test_libcosim_matches_the_master_with_jacobi_coupling(libcosim, master_jacobi):
    result, _ = libcosim
    assert master_jacobi.status == "complete", master_jacobi.error
    theirs = with_the_points_inputs(all_series(result), COMPARED)
    for name in COMPARED:
        ours = master_jacobi.column(name)[1:STEPS]     # the master records t = 0 too
        difference = peak_relative_difference(theirs[name], ours)
        assert 0 < difference <= RELATIVE_TOLERANCE, (name, difference)   # not 0: the time arithmetic


def test_libcosim_samples_a_feedthrough_output_before_the_points_inputs(libcosim, master_jacobi):
    # Without the correction the acceleration and the force are off by far more than rounding.
    result, _ = libcosim
    for name in ("plant.a_y_c", "controller.F_front"):
        raw = series(result, name)[:STEPS - 1]
        assert peak_relative_difference(raw, master_jacobi.column(name)[1:STEPS]) > 1e6 * RELATIVE_TOLERANCE, name


def test_gauss_seidel_coupling_differs_from_libcosim(libcosim, system_ssp):
    # The master's Gauss-Seidel passes the controller force at the same point: not libcosim's coupling.
    result, _ = libcosim
    gauss_seidel = run(RunConfig(system_ssp, stop_time=STEPS * SSP_STEP_S, algorithm="gauss-seidel",
                                 record=COMPARED, progress=False))
    theirs = with_the_points_inputs(all_series(result), COMPARED)
    force = gauss_seidel.column("controller.F_front")[1:STEPS]
    assert peak_relative_difference(theirs["controller.F_front"], force) > 1e6 * RELATIVE_TOLERANCE


def test_libcosim_gives_no_stop_time_and_sees_the_track_of_a_short_run(libcosim, system_ssp):
    # libcosim announces no stop time, our master the run's 0.5 s: the track is a function of
    # its parameters and seed alone, so both see the same track.
    result, _ = libcosim
    theirs = series(result, "track.y_a_1")
    ours = run(RunConfig(system_ssp, stop_time=STEPS * SSP_STEP_S, record=["track.y_a_1"],
                         progress=False)).column("track.y_a_1")[1:]
    assert peak_relative_difference(theirs, ours) < 1e-12


# --- the figures ---------------------------------------------------------------------------------

FIGURE_SERIES = sorted(set(cv.RECORDED) | set(PLANT_FORCES))


def _study_pair(system_ssp, algorithm: str, step_s: float | None) -> dict[str, dict[str, np.ndarray]]:
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=FIGURES_S, step_size=step_s,
                        algorithm=algorithm)
    runs = {label: run(dataclasses.replace(study.run_config("paper_bounded", label == "passive"),
                                           record=cv.RECORDED, progress=False))
            for label in ("passive", "active")}
    for r in runs.values():
        assert r.status == "complete", r.error
    return {label: {n: r.column(n) for n in cv.RECORDED} for label, r in runs.items()}


def test_libcosim_gives_the_figures_of_our_master_and_of_the_study(native_system_ssp, native_passive_ssp, capsys):
    """The 12 improvements, the peak force and Wz of a passive/active pair over 3 s at the .ssd's
    step: libcosim's (from its own samples) equal our Jacobi's on the same samples; Jacobi and
    Gauss-Seidel agree within 1 pp (and %); every one is within 1 pp of the study's converged
    figures (gauss-seidel-ramp at half the study's step)."""
    steps = round(FIGURES_S / SSP_STEP_S)
    lib = {}
    for label, path in (("passive", native_passive_ssp), ("active", native_system_ssp)):
        result, log = run_libcosim_time_series(path, steps, FIGURE_SERIES)
        assert result["ok"], log[-2000:]
        lib[label] = with_the_points_inputs(all_series(result), cv.RECORDED)   # samples 1..steps-1
    fs = 1.0 / SSP_STEP_S
    figures = {"libcosim": cv.figures_of(lib["passive"], lib["active"], fs)}
    pairs = {alg: _study_pair(native_system_ssp, alg, None) for alg in cv.HOLDING_ALGORITHMS}   # at the .ssd's step
    window = {label: {n: v[1:steps] for n, v in pairs["jacobi"][label].items()} for label in ("passive", "active")}
    same_samples = cv.figures_of(window["passive"], window["active"], fs)
    assert max(cv.changes(figures["libcosim"], same_samples).values()) < 1e-6
    for alg, pair in pairs.items():
        figures[alg] = cv.figures_of(pair["passive"], pair["active"], fs)
    study_step = STUDY_STEP_S[DEFAULT_ALGORITHM] / 2
    study = _study_pair(native_system_ssp, DEFAULT_ALGORITHM, study_step)
    figures["study"] = cv.figures_of(study["passive"], study["active"], 1.0 / study_step)
    assert max(cv.changes(figures["jacobi"], figures["gauss-seidel"]).values()) < 1.0
    for host in ("libcosim", "jacobi", "gauss-seidel"):
        distance = cv.changes(figures[host], figures["study"])
        assert max(distance.values()) < cv.HOST_TOLERANCE_PP, (host, max(distance, key=distance.get))
    with capsys.disabled():   # the side-by-side table of docs/interop.md (pytest -s shows it)
        print(f"\n| figure | study ({DEFAULT_ALGORITHM}, {study_step * 1e3:g} ms) | gauss-seidel | jacobi | libcosim |")
        for fid in cv.FIGURE_IDS:
            print(f"| {fid} | " + " | ".join(f"{figures[k][fid]:.2f}" for k in ("study", "gauss-seidel", "jacobi", "libcosim")) + " |")


# --- the exact explanation: a Jacobi loop with either time arithmetic (at 1 ms) -----------------

def jacobi_loop(ssp_path: Path, steps: int, names: list[str], libcosim_time: bool) -> dict[str, np.ndarray]:
    """Our own minimal Jacobi loop on fmpy's FMU2Slave: the values after each step, before
    the exchange (as libcosim samples) with libcosim_time, after it (as our master records)
    otherwise.

    libcosim_time: t_k = k*1e6/1e9 and h_k = t_{k+1} - t_k, no stop time announced (libcosim);
    otherwise t_k = k*h, constant h and the .ssd's stop time (our master)."""
    system = sspmod.read_ssp(ssp_path)
    work = Path(tempfile.mkdtemp(prefix="jacobi_"))
    slaves, variables = {}, {}
    try:
        fmus = sspmod.extract_ssp(ssp_path, work / "ssp")
        for component in system.components:
            md = read_model_description(str(fmus[component.name]))
            slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmus[component.name]), str(work / component.name)),
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=component.name)
            slave.instantiate()
            slaves[component.name] = slave
            variables[component.name] = {v.name: v for v in md.modelVariables}
            slave.setupExperiment(startTime=0.0, stopTime=None if libcosim_time else system.stop_time)
            setters = {"Real": slave.setReal, "Integer": slave.setInteger, "String": slave.setString,
                       "Boolean": slave.setBoolean}
            for name, value in component.parameters.items():
                variable = variables[component.name][name]
                setters[variable.type]([variable.valueReference], [value])
            slave.enterInitializationMode()
            slave.exitInitializationMode()
        wires = [(k.start_component, variables[k.start_component][k.start_connector].valueReference,
                  k.end_component, variables[k.end_component][k.end_connector].valueReference)
                 for k in system.connections]
        recorded = [(n, n.split(".")[0], variables[n.split(".")[0]][n.split(".")[1]].valueReference) for n in names]

        def exchange():
            values = [slaves[source].getReal([vr])[0] for source, vr, _, _ in wires]
            for (_, _, destination, vr), value in zip(wires, values):
                slaves[destination].setReal([vr], [value])

        out = {n: np.empty(steps) for n in names}
        h = system.step_size
        exchange()
        for k in range(steps):
            if libcosim_time:
                t = k * MS_STEP_NS / 1e9
                dt = (k + 1) * MS_STEP_NS / 1e9 - t
            else:
                t, dt = k * h, h
            for slave in slaves.values():
                slave.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            if not libcosim_time:
                exchange()
            for name, component, vr in recorded:
                out[name][k] = slaves[component].getReal([vr])[0]
            if libcosim_time:
                exchange()
        return out
    finally:
        for slave in slaves.values():
            slave.terminate()
            slave.freeInstance()
        shutil.rmtree(work, ignore_errors=True)


def test_at_1_ms_libcosim_differs_from_the_master_by_its_time_arithmetic(libcosim_ms, master_jacobi_ms):
    result, _ = libcosim_ms
    assert master_jacobi_ms.status == "complete", master_jacobi_ms.error
    theirs = with_the_points_inputs(all_series(result), COMPARED)
    for name in COMPARED:
        difference = peak_relative_difference(theirs[name], master_jacobi_ms.column(name)[1:MS_STEPS])
        assert 0 < difference <= RELATIVE_TOLERANCE, (name, difference)


def test_with_libcosim_time_arithmetic_a_jacobi_loop_equals_libcosim_bit_for_bit(libcosim_ms, ms_ssp):
    # libcosim's child and this process run BLAS on one thread each (tests/conftest.py): the
    # same summation order in both
    assert all(threads == 1 for _, threads in blas_pools()), blas_pools()
    result, _ = libcosim_ms
    ours = jacobi_loop(ms_ssp, MS_STEPS, COMPARED, libcosim_time=True)
    for name in COMPARED:
        assert np.array_equal(ours[name], series(result, name)), name


def test_with_the_master_time_arithmetic_the_same_loop_equals_the_master_bit_for_bit(master_jacobi_ms, ms_ssp):
    ours = jacobi_loop(ms_ssp, MS_STEPS, COMPARED, libcosim_time=False)
    for name in COMPARED:
        assert np.array_equal(ours[name], master_jacobi_ms.column(name)[1:MS_STEPS + 1]), name


def test_our_communication_points_are_exact_multiples_of_the_step(ms_ssp):
    # Our master's points are start + k*h, not a running sum (which drifts: at 1 ms, 282 of
    # 2000 points of libcosim's ns arithmetic differ from k*1e-3, docs/interop.md), and the
    # track FMU is stepped from exactly those times: after fmi2DoStep(t_k, h) its time is
    # t_k + h (FMI), so its outputs at point k+1 equal the library's at t_k + h, bit for bit.
    from cosim.track.parameters import track_from_parameters
    r = run(RunConfig(ms_ssp, stop_time=2.0, record=["track.y_a_1", "track.dy_a_3"]))
    assert r.time.tolist() == [k * 1e-3 for k in range(MS_STEPS + 1)]
    assert sum(t != k * MS_STEP_NS / 1e9 for k, t in enumerate(r.time)) == 282   # libcosim's, stated in the docs
    assert sum(t != sum([1e-3] * k) for k, t in enumerate(r.time[:300])) > 0   # what a running sum gives
    track = track_from_parameters(r.config["parameters"]["track"], 2.0)
    expected = np.array([track.outputs_at(t) for t in [0.0] + [t + 1e-3 for t in r.time[:-1]]])
    assert np.array_equal(r.column("track.y_a_1"), expected[:, 0])
    assert np.array_equal(r.column("track.dy_a_3"), expected[:, 10])
