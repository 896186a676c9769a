"""The native FMUs equal the pythonfmu FMUs: every output within 1e-12 of its peak over 2 s at
the study's step (equality.RUN_S says why 2 s is enough; or within a small factor of the
reference's own rounding floor, where the reference itself is not reproducible to 1e-12; see
tests/native_c/equality.py), for

- the plant alone, driven by the Python track library's outputs (cosim.track) and actuator
  forces: both vehicles (paper, high_speed) and the coach at 13 and 17 DOF with the options on
  and off, both input modes, input derivatives set and not set, a changing step size;
- the controller alone: every law, the real actuator (10 kN, 10 Hz) and the ideal one, the
  sensor high-pass on and off;
- the system through our master (`RunConfig(replace=...)`, `--replace` on fmus/RailVehicle.ssp):
  the native plant and controller in the loop against the all-pythonfmu system;
- randomized vehicles: every Real parameter drawn in [1/2, 2] of its preset value (fixed seeds),
  a draw kept when the passive vehicle is stable.

The equality table of every case is printed by the last test (pytest -s)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import plant
from controller import ELECTROMECHANICAL_ACTUATOR, LAW_CODES
from cosim.engine.master import RunConfig, run
from cosim.study.evaluation.reference import run_reference
from cosim.study.model.system import vehicle_overrides, write_system_ssp
from cosim.track import OUTPUT_NAMES, TRACK_SOURCE_CODES, write_profile_csv
from cosim.track.generation import generate_profile
from cosim.track.parameters import track_from_parameters
from plant.statespace import INPUTS, OUTPUTS

from .equality import (RUN_S, STUDY_STEP_S, NativeFlavour, PythonFlavour, compare, drive, floor_runs,
                      markdown_table)

PLANT_INPUTS = [s.name for s in INPUTS]
PLANT_OUTPUTS = [s.name for s in OUTPUTS]
SENSORS = ["v_body_front", "v_body_rear", "v_bogie_front", "v_bogie_rear"]
FORCES = ["F_front", "F_rear"]
REAL_ACTUATOR = ELECTROMECHANICAL_ACTUATOR.controller_values()
IDEAL_ACTUATOR = {"F_max": 1.0e12, "tau_s": 0.0}   # the FMU's start values: no limit, no lag
TABLE = []   # every case's comparison, for the equality table


def plant_inputs(vehicle: plant.VehicleParameters, times: np.ndarray, seed: int) -> np.ndarray:
    """(len(times), 18): actuator forces of a few kN, and the German high spectrum under the
    four wheelsets of this vehicle (the track library's TrackInput: `track_outputs`)."""
    track = track_from_parameters({"spectrum": 2, "seed": seed, "V": vehicle.V, "l": vehicle.l,
                                   "l1": vehicle.l1, "b": vehicle.b}, stop_time_s=float(times[-1]))
    u = np.zeros((times.size, len(PLANT_INPUTS)))
    u[:, 0] = 3.0e3 * np.sin(2 * math.pi * 0.9 * times) + 1.0e3 * np.sin(2 * math.pi * 4.3 * times + 1.0)
    u[:, 1] = -2.5e3 * np.sin(2 * math.pi * 1.1 * times + 0.4) + 8.0e2 * np.sin(2 * math.pi * 6.1 * times)
    u[:, 2:] = track_outputs(track, times)
    return u


def track_outputs(track, times: np.ndarray) -> np.ndarray:
    """(len(times), 16): `track.outputs_at(t)` at every time, by `outputs_over` (one evaluation
    of the profile: 20 000 calls of outputs_at cost more than a run of the plant). Checked
    equal to outputs_at, bit for bit, at every 500th time."""
    out = track.outputs_over(times)
    for k in range(0, times.size, 500):
        assert np.array_equal(out[k], track.outputs_at(times[k])), k
    return out


PLANT_CASES = {
    # name: (preset, options, input_mode, derivatives, variable step)
    "paper 13 DOF": ("paper", {}, 1, False, False),
    "paper 17 DOF, options on, derivatives": ("paper", {"dof": 17, "roll_gravity": 1, "cross_level_roll": 1}, 1, True,
                                              False),
    "paper 13 DOF, held inputs, variable step, derivatives": ("paper", {}, 0, True, True),
    "high_speed 17 DOF, derivatives": ("high_speed", {}, 1, True, False),
    "high_speed 13 DOF, options off, held inputs": ("high_speed", {"dof": 13, "roll_gravity": 0,
                                                                   "cross_level_roll": 0}, 0, False, False),
    "coach 13 DOF, held inputs, derivatives": ("coach", {}, 0, True, False),
    "coach 17 DOF, options on, variable step": ("coach", {"dof": 17, "roll_gravity": 1, "cross_level_roll": 1}, 1,
                                                False, True),
}


#: Steps each size of a variable-step run is held for (see `steps_of`).
HOLD_STEPS = 10


def steps_of(variable: bool) -> np.ndarray:
    """RUN_S of steps: the study's, or ten sizes in turn from 0.5 to 0.95 ms, each held for
    HOLD_STEPS steps. A size comes back after nine others, more than the plant's cache of 8
    holds: every change of size misses the cache and computes the size's matrices again (about
    275 times in each flavour; a change at every step computed the same ten matrices 2750
    times, nine tenths of the test's time), and the steps between changes hit it."""
    if not variable:
        return np.full(int(round(RUN_S / STUDY_STEP_S)), STUDY_STEP_S)
    cycle = np.repeat(STUDY_STEP_S * (1.0 + 0.1 * np.arange(10)), HOLD_STEPS)
    return np.resize(cycle, int(RUN_S / cycle.mean()))


def run_plant_case(native_plant, name, preset, options, input_mode, derivatives, variable, reals=None, seed=3):
    steps = steps_of(variable)
    times = np.concatenate([[0.0], np.cumsum(steps)])
    vehicle = plant.preset(preset, **options, **(reals or {}))
    u = plant_inputs(vehicle, times, seed)
    # backward differences, as the gauss-seidel-ramp coupling sets them (0 over the first step)
    du = None
    if derivatives:
        du = np.zeros_like(u)
        du[1:] = np.diff(u, axis=0) / steps[:, None]
    integers = {"preset": plant.PRESET_CODES_BY_NAME[preset], "input_mode": input_mode, **options}
    args = (PLANT_INPUTS, PLANT_OUTPUTS, u, steps, integers, dict(reals or {}), du)
    reference = drive(PythonFlavour("VehiclePlant"), *args)
    native = drive(NativeFlavour(native_plant), *args)
    result = compare(name, PLANT_OUTPUTS, reference, native)
    if result.needs_floor():
        floors = floor_runs(lambda: drive(PythonFlavour("VehiclePlant"), *args))
        result = compare(name, PLANT_OUTPUTS, reference, native, floors)
    TABLE.append(result)
    return result


@pytest.mark.parametrize("name", list(PLANT_CASES))
def test_plant_alone_equals_the_pythonfmu_plant(native_plant, name):
    result = run_plant_case(native_plant, name, *PLANT_CASES[name])
    assert not result.failures(), "\n".join(result.failures())
    # the wheelset yaw of a 13-DOF model stays exactly 0; a 17-DOF model moves every output
    assert (result.peak > 0).sum() >= len(PLANT_OUTPUTS) - 8


CONTROLLER_CASES = [(law, actuator, highpass) for law in LAW_CODES for actuator in ("real", "ideal")
                    for highpass in (0.0, 0.3)]


@pytest.mark.parametrize("law,actuator,highpass_hz", CONTROLLER_CASES)
def test_controller_alone_equals_the_pythonfmu_controller(native_controller, law, actuator, highpass_hz):
    steps = steps_of(False)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    # body and bogie velocities of the order a vehicle's are, 0.1 m/s: the 10 kN limit is reached
    u = np.column_stack([0.1 * np.sin(2 * math.pi * (0.8 + 0.35 * i) * t + 0.7 * i)
                         + 0.02 * np.sin(2 * math.pi * 7.0 * t + i) for i in range(4)])
    reals = {"C_front": 1.89e5, "C_rear": 1.6e5, "alpha": 0.3, "highpass_hz": highpass_hz,
             **(REAL_ACTUATOR if actuator == "real" else IDEAL_ACTUATOR)}
    args = (SENSORS, FORCES, u, steps, {"law": LAW_CODES[law]}, reals)
    reference = drive(PythonFlavour("SkyhookController"), *args)
    native = drive(NativeFlavour(native_controller), *args)
    result = compare(f"controller {law}, {actuator} actuator, high-pass {highpass_hz} Hz", FORCES, reference, native)
    TABLE.append(result)
    assert not result.failures(), "\n".join(result.failures())
    if law != "passive":
        assert np.abs(reference).max() > 1e3   # forces of kN
    if actuator == "real" and law != "passive":
        assert np.abs(reference).max() == pytest.approx(1.0e4, rel=0.05)   # the limit is reached


SYSTEM_CASES = {
    # name: (vehicle, dof, track source, law, actuator, high-pass [Hz], algorithm)
    "system paper, law paper, real actuator, german_high": ("paper", None, 2, "paper", "real", 0.0, "gauss-seidel-ramp"),
    "system high_speed, hybrid, ideal, high-pass, paper_bounded": ("high_speed", None, 5, "hybrid", "ideal", 0.2,
                                                                   "gauss-seidel-ramp"),
    "system coach 17 DOF, skyhook, real actuator, jacobi": ("coach", 17, 2, "skyhook", "real", 0.0, "jacobi"),
    "system paper, groundhook, ideal, german_low, gauss-seidel": ("paper", None, 1, "groundhook", "ideal", 0.3,
                                                                  "gauss-seidel"),
}


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    return write_system_ssp(fmu_dir)


@pytest.mark.parametrize("name", list(SYSTEM_CASES))
def test_the_system_with_the_native_plant_and_controller_equals_the_pythonfmu_system(system_ssp, native_plant,
                                                                                    native_controller, name):
    vehicle, dof, source, law, actuator, highpass_hz, algorithm = SYSTEM_CASES[name]
    overrides = vehicle_overrides(vehicle, dof=dof)
    overrides["track"].update({"spectrum": source, "seed": 11})
    overrides["controller"] = {"law": LAW_CODES[law], "C_front": 1.0e5, "C_rear": 1.0e5, "alpha": 0.5,
                               "highpass_hz": highpass_hz, **(REAL_ACTUATOR if actuator == "real" else IDEAL_ACTUATOR)}
    config = dict(stop_time=RUN_S, step_size=STUDY_STEP_S, overrides=overrides, algorithm=algorithm)
    reference = run(RunConfig(system_ssp, **config))
    native = run(RunConfig(system_ssp, replace={"plant": native_plant, "controller": native_controller}, **config))
    assert reference.status == native.status == "complete", (reference.error, native.error)
    assert native.names == reference.names
    columns = [i for i, n in enumerate(reference.names) if not n.startswith("track.")]
    names = [reference.names[i] for i in columns]
    result = compare(name, names, reference.data[:, columns], native.data[:, columns])
    if result.needs_floor():
        # the in-process reference is the pythonfmu system bit for bit; under a rounding change only
        floors = floor_runs(lambda: run_reference(RunConfig(system_ssp, **config)).data[:, columns])
        result = compare(name, names, reference.data[:, columns], native.data[:, columns], floors)
    TABLE.append(result)
    assert not result.failures(), "\n".join(result.failures())
    assert np.abs(native.column("controller.F_front")).max() > (0.0 if law == "passive" else 100.0)


TRACK_TABLE = []   # the track's cases, a table of their own (other output groups)
TRACK_OUTPUTS = list(OUTPUT_NAMES)


@pytest.fixture(scope="module")
def native_track(native_fmu_dir) -> Path:
    return native_fmu_dir / "TrackIrregularity.fmu"


@pytest.mark.parametrize("source", list(TRACK_SOURCE_CODES))
def test_the_track_alone_equals_the_pythonfmu_track(native_track, tmp_path, source):
    """Every track source under the high_speed vehicle's geometry and speed, from x0 = 25 m,
    scaled by 0.8, RUN_S (2 s) at the study's step: every output within 1e-12 of its peak (the C
    track library's arithmetic is the Python library's; no floor is needed or measured)."""
    vehicle = plant.preset("high_speed")
    reals = {"V": vehicle.V, "l": vehicle.l, "l1": vehicle.l1, "b": vehicle.b, "x0": 25.0, "scale": 0.8}
    integers = {"spectrum": TRACK_SOURCE_CODES[source], "seed": 17}
    if source == "csv":   # a measured-profile stand-in: a German-low profile over the run, from a file
        profile = tmp_path / "profile.csv"
        write_profile_csv(profile, generate_profile("german_low", 4, vehicle.V * (RUN_S + 1.0) + 60.0, start_m=-30.0))
        integers["profile_file"] = str(profile)
    steps = steps_of(False)
    args = ([], TRACK_OUTPUTS, np.zeros((steps.size + 1, 0)), steps, integers, reals)
    reference = drive(PythonFlavour("TrackIrregularity"), *args)
    native = drive(NativeFlavour(native_track), *args)
    result = compare(f"track {source}", TRACK_OUTPUTS, reference, native)
    TRACK_TABLE.append(result)
    assert (result.peak > 0).all(), "a track, not zeros"
    assert not result.failures(), "\n".join(result.failures())


def random_vehicle(preset: str, seed: int) -> dict:
    """Every Real parameter in [1/2, 2] of the preset's value (log-uniform; a zero stays 0,
    the heights keep their sign), the first draw of the seed whose passive vehicle is stable."""
    rng = np.random.default_rng(seed)
    base = plant.preset(preset)
    for _ in range(100):
        values = {name: value * 2.0 ** rng.uniform(-1.0, 1.0) for name, value in base.real_values().items()}
        vehicle = base.with_values(**values)
        if np.linalg.eigvals(plant.state_space(vehicle).A).real.max() < 0.0:
            return values
    raise AssertionError(f"no stable draw of {preset} for seed {seed}")


@pytest.mark.parametrize("preset,seed", [("paper", 1), ("paper", 2), ("high_speed", 3), ("high_speed", 4),
                                         ("coach", 5)])
def test_randomized_vehicles_equal_the_pythonfmu_plant(native_plant, preset, seed):
    reals = random_vehicle(preset, seed)
    result = run_plant_case(native_plant, f"random {preset} (seed {seed})", preset, {}, 1, seed % 2 == 1, False,
                            reals=reals, seed=seed)
    assert not result.failures(), "\n".join(result.failures())


def test_the_equality_table():
    """Prints the table of every case above (largest difference relative to peak per output
    group; the reference's rounding floor in brackets where it was measured)."""
    if not TABLE and not TRACK_TABLE:
        pytest.skip("no equality case ran in this session")
    print("\n" + "\n\n".join(markdown_table(t) for t in (TABLE, TRACK_TABLE) if t))
