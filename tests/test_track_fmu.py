"""TrackIrregularity.fmu against the track library, and its bad-input handling."""
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cosim.track import OUTPUT_NAMES, TrackInput, write_profile_csv
from cosim.track.generation import generate_profile


@pytest.fixture(scope="module")
def track_fmu(fmu_dir):
    return fmu_dir / "TrackIrregularity.fmu"


def test_track_fmu_validates(track_fmu):
    assert validate_fmu(str(track_fmu)) == []


def test_track_fmu_interface(track_fmu, open_fmu):
    f = open_fmu(track_fmu)
    outputs = [(v.name, v.unit) for v in f.md.modelVariables if v.causality == "output"]
    assert [n for n, _ in outputs] == list(OUTPUT_NAMES)
    assert {u for _, u in outputs} == {"m", "rad", "m/s", "rad/s"}
    assert not [v for v in f.md.modelVariables if v.causality == "input"]
    assert all(u.dependencies == [] for u in f.md.outputs)
    params = {v.name: v.type for v in f.md.modelVariables if v.causality == "parameter"}
    assert params["spectrum"] == "Integer" and params["seed"] == "Integer" and params["profile_file"] == "String"


def _run(f, steps, h, integers=None, reals=None, stop=2.0):
    f.init(reals=reals, integers=integers, stop_time=stop)
    out = []
    for k in range(steps):
        out.append(f.slave.getReal(f.vrs(OUTPUT_NAMES)))
        f.slave.doStep(k * h, h)
    return np.array(out)


def _with_csv_profile(open_fmu, track_fmu, tmp_path, length_m):
    """A Track FMU instance reading a generated profile of `length_m` from a CSV file."""
    path = tmp_path / f"profile_{length_m:g}.csv"
    write_profile_csv(path, generate_profile("german_low", 4, length_m, start_m=-30.0))
    f = open_fmu(track_fmu)
    f.slave.setString([f.vr("profile_file")], [str(path)])
    return f, path


@pytest.mark.parametrize("spectrum,seed", [(1, 3), (2, 11), (5, 1), (6, 2)])
def test_track_fmu_equals_library(track_fmu, open_fmu, spectrum, seed):
    h = 1e-3
    reals = {"V": 70.0, "l": 9.0, "l1": 1.25, "x0": 12.0, "scale": 0.8}
    got = _run(open_fmu(track_fmu), 1500, h, {"spectrum": spectrum, "seed": seed}, reals, stop=1.5)
    lib = TrackInput(spectrum, seed, speed_m_per_s=70.0, half_bogie_spacing_m=9.0, half_wheelbase_m=1.25,
                     start_position_m=12.0, scale=0.8, stop_time_s=1.5)
    want = np.array([lib.outputs_at(k * h) for k in range(1500)])
    scale = np.abs(want).max(axis=0)
    assert (scale > 0).all()
    # equal to rounding: the FMU's clock is t + h, the library's k*h
    assert (np.abs(got - want) <= 1e-11 * scale).all()


def test_track_fmu_same_seed_same_outputs_in_two_instances(track_fmu, open_fmu):
    a = _run(open_fmu(track_fmu, instance_name="a"), 200, 1e-3, {"spectrum": 2, "seed": 5})
    b = _run(open_fmu(track_fmu, instance_name="b"), 200, 1e-3, {"spectrum": 2, "seed": 5})
    c = _run(open_fmu(track_fmu, instance_name="c"), 200, 1e-3, {"spectrum": 2, "seed": 6})
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_track_fmu_reads_a_csv_profile(track_fmu, open_fmu, tmp_path):
    f, path = _with_csv_profile(open_fmu, track_fmu, tmp_path, 400.0)
    got = _run(f, 300, 1e-3, {"spectrum": 4}, stop=0.3)
    lib = TrackInput("csv", profile_file=str(path), stop_time_s=0.3)
    want = np.array([lib.outputs_at(k * 1e-3) for k in range(300)])
    assert (np.abs(got - want) <= 1e-11 * np.abs(want).max(axis=0)).all()


@pytest.mark.parametrize("integers,reals,text", [
    ({"spectrum": 9}, None, "spectrum = 9 is not allowed"),
    (None, {"wavelength_min": 50.0, "wavelength_max": 10.0}, "wavelength"),
    (None, {"scale": -1.0}, "scale"),
    ({"spectrum": 4}, None, "profile"),
])
def test_track_fmu_bad_parameter_is_an_error_at_initialization(track_fmu, open_fmu, integers, reals, text):
    f = open_fmu(track_fmu)
    with pytest.raises(Exception) as err:
        _run(f, 1, 1e-3, integers, reals)
    assert err.value.status == 3
    assert text in f.log_text()


def test_track_fmu_running_past_a_measured_profile_is_an_error(track_fmu, open_fmu, tmp_path):
    f, _ = _with_csv_profile(open_fmu, track_fmu, tmp_path, 60.0)
    with pytest.raises(Exception) as err:
        _run(f, 2000, 1e-3, {"spectrum": 4}, stop=2.0)
    assert err.value.status == 3
    assert "range" in f.log_text() or "profile" in f.log_text()


# --- a track is a function of its parameters and seed only ---------------------------------

GENERATED = [("german_low", 1), ("german_high", 2), ("paper_bounded", 5), ("paper_verification", 6)]


@pytest.mark.parametrize("name,code", GENERATED, ids=[n for n, _ in GENERATED])
def test_cosim_run_for_2_s_sees_the_first_2_s_of_a_10_s_run(fmu_dir, tmp_path, name, code):
    """`cosim run --stop 2` and `cosim run --stop 10` on the same .ssp (at 1 ms, which does not
    matter to the track): the track's outputs of the short run equal the first 2 s of the long
    one (the same time arithmetic: bit for bit). The .ssp is RailVehicle's track alone, with
    its parameters: the track has no inputs, so the plant and the controller change nothing it
    outputs (they were a third of the runs' time)."""
    import dataclasses

    from cosim.cli import main as cosim_main
    from cosim.engine import ssp as sspmod
    from cosim.study.model.system import TRACK, rail_vehicle_system
    from fmpy.util import read_csv
    system = rail_vehicle_system()
    (track,) = [c for c in system.components if c.name == TRACK]
    ssp = sspmod.write_ssp(dataclasses.replace(system, name="TrackAlone", components=(track,), connections=()),
                           {track.source: fmu_dir / "TrackIrregularity.fmu"}, tmp_path / "TrackAlone.ssp")
    record = [a for n in ("y_a_1", "theta_cl_4", "dy_a_2", "dtheta_cl_3") for a in ("--record", f"track.{n}")]
    tables = {}
    for stop in (2, 10):
        assert cosim_main(["run", str(ssp), "--stop", str(stop), "--step", "0.001", "--set", f"track.spectrum={code}",
                           "--set", "track.seed=7", *record, "--out", str(tmp_path), "--name", f"s{stop}"]) == 0
        tables[stop] = read_csv(str(tmp_path / f"s{stop}.csv"))
    short, long = tables[2], tables[10]
    assert short.size == 2001 and long.size == 10001
    for column in short.dtype.names:
        assert np.array_equal(short[column], long[column][:short.size]), column
    assert np.abs(short[short.dtype.names[1]]).max() > 1e-4   # a track, not zeros


@pytest.mark.parametrize("name,code", GENERATED, ids=[n for n, _ in GENERATED])
def test_a_host_that_gives_no_stop_time_gets_the_same_track(track_fmu, open_fmu, name, code):
    """fmi2SetupExperiment without a stop time (libcosim, Ecos): the same outputs as with one."""
    integers = {"spectrum": code, "seed": 3}
    announced = _run(open_fmu(track_fmu, instance_name="announced"), 1000, 1e-3, integers, stop=1.0)
    unannounced = _run(open_fmu(track_fmu, instance_name="unannounced"), 1000, 1e-3, integers, stop=None)
    assert np.array_equal(announced, unannounced)
