"""`cosim compare`: the study per vehicle with its design rule, real and ideal actuator, error
estimate, bandwidth and robustness studies; its options and bad input."""
import json
import re

import numpy as np
import pytest

from controller import ActuatorSpec
from cosim.cli import main as cosim_main
from cosim.study.drivers.compare import DEMO_VEHICLES, CompareOptions, VehicleSpec, compare, vehicle_study_config
from cosim.study.model.config import StudyConfig
from cosim.study.model.design import design_controller
from cosim.study.drivers.robustness import Task, evaluate
from cosim.study.drivers.runner import map_runs
from cosim.study.model.system import write_system_ssp
from plant import PRESET_CODES_BY_NAME, preset, state_space


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    return write_system_ssp(fmu_dir)


@pytest.fixture(scope="module")
def native_ssp(native_fmu_dir):
    return write_system_ssp(native_fmu_dir)


#: The many-run studies in this process, co-simulated (the default engine) on the native FMUs,
#: as `make demo` runs them: tests/test_demo.py checks the headline co-simulation against the
#: monolithic reference, tests/native_c/test_equality.py the native FMUs against the pythonfmu
#: ones bit for bit, and the test below one condition on one worker or two.
SMALL = CompareOptions(vehicles=(VehicleSpec("coach"),), actuator=ActuatorSpec("5 kN, 4 Hz", 5e3, 4.0), seeds=2,
                       speed_fractions=(0.5, 1.0), bandwidths_hz=(2.0,), workers=0)


#: The horizon of the small study [s]: what it asserts (which runs, which tables, the reference
#: engine's seed 1 equal to the headline co-simulation) holds at any horizon; 3 s is the shortest
#: at which every figure is computed (Sperling's Wz needs 2 s of signal).
SMALL_STOP_S = 3.0


def _png_pixels(path) -> int:
    """Width x height of a PNG, from its IHDR chunk (bytes 16-24)."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", path
    return int.from_bytes(head[16:20], "big") * int.from_bytes(head[20:24], "big")


def test_compare_of_one_vehicle_writes_its_design_headline_and_many_run_studies(native_ssp, tmp_path,
                                                                            unrasterized_scenario_plots):
    # the bandwidth and robustness plots rasterized (here only, besides make demo); the scenario
    # plots are rasterized in tests/test_report.py
    study = StudyConfig(native_ssp, scenarios=("german_high",), stop_time=SMALL_STOP_S)
    lines = []
    path = compare(study, tmp_path, SMALL, echo=lines.append)
    summary = json.loads((tmp_path / "summary.json").read_text())
    rule = design_controller(preset("coach"))
    assert any(f"C = {rule.C_n_s_per_m:.3g} N s/m" in line for line in lines)
    assert [(e["labels"]["vehicle"], e["labels"]["actuator"]) for e in summary["scenarios"]] == [
        ("coach", "5 kN, 4 Hz"), ("coach", "ideal")]
    (vehicle,) = summary["vehicles"]
    assert vehicle["design"]["C_n_s_per_m"] == rule.C_n_s_per_m
    conditions = vehicle["conditions"]
    assert sorted((c["seed"], c["speed_kmh"], c["actuator"]["name"]) for c in conditions) == sorted(
        (seed, speed, a) for seed in (1, 2) for speed in (150.0, 300.0) for a in ("5 kN, 4 Hz", "ideal"))
    # the robustness study's seed 1 at the line speed is the headline run: the same condition, to
    # rounding (its figures summed over a table of fewer columns)
    for entry in summary["scenarios"]:
        same = next(c for c in conditions if (c["seed"], c["speed_kmh"]) == (1, 300.0)
                    and c["actuator"]["name"] == entry["labels"]["actuator"])
        for f, value in same["figures"].items():
            symbol, stat = f.split(".")
            assert entry["main_table"][symbol][f"{stat}_improvement_pct"] == pytest.approx(value, rel=1e-12, abs=1e-12)
            assert entry["main_table"][symbol][f"{stat}_error_pp"] is not None
    # the bandwidth study: the chosen bandwidths at the real force limit, and the ideal actuator
    assert [(b["actuator"]["bandwidth_hz"], b["actuator"]["force_limit_n"]) for b in vehicle["bandwidth"]] == [
        (2.0, 5e3), (None, None)]
    text = path.read_text(encoding="utf-8")
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    # the outline: the summary first, the definitions once, then the runs, the sections, the studies
    assert headings == ["## Summary", "## Stability", "## How to read this report", "## What was run",
                        "## Controller and actuator",
                        "## coach, german_high", "## Actuator bandwidth: coach, german_high",
                        "## Robustness: coach, german_high"]
    assert text.count("German high-speed spectrum, high interference") == 2     # the scenario's words, in 2 places
    # the study plots rasterized (the scenario plots are the one-pixel stand-ins here)
    plots = tmp_path / "coach" / "german_high"
    assert _png_pixels(plots / "bandwidth.png") > 10_000 and _png_pixels(plots / "robustness.png") > 10_000
    assert _png_pixels(plots / "track.png") == 1
    assert not list(tmp_path.rglob("*.csv*"))                                     # no CSV unless asked
    # the report says which FMUs the co-simulated runs ran (tests/native_c/test_native_system.py
    # tells the flavours of other system files apart)
    assert summary["config"]["fmus"] == "native"
    assert f"The co-simulated runs ran the **native** FMUs of `{native_ssp}`." in text


def test_a_condition_gives_the_same_numbers_on_one_worker_or_two(native_ssp):
    # co-simulated on the native FMUs, as compare's studies run by default: on a worker, on the
    # FMUs it keeps from run to run
    design = design_controller(preset("paper"))
    study = StudyConfig(native_ssp, scenarios=("german_high",), stop_time=1.0)
    tasks = [Task(vehicle_study_config(study, VehicleSpec("paper"), design, 250.0, seed), "german_high",
                  (ActuatorSpec("ideal"),), "cosim", "paper") for seed in (3, 4)]
    serial, parallel = map_runs(evaluate, tasks, workers=0), map_runs(evaluate, tasks, workers=2)
    assert serial == parallel
    assert [r.seed for (r,) in serial] == [3, 4] and serial[0][0].figures != serial[1][0].figures
    assert all(r.speed_kmh == 250.0 and r.status == "complete" for (r,) in serial)


def test_user_active_overrides_win_over_the_design_but_the_actuator_is_set_per_run(system_ssp):
    study = StudyConfig(system_ssp, active={"controller": {"C_front": 5e4}})
    design = design_controller(preset("coach"))
    config = vehicle_study_config(study, VehicleSpec("coach"), design)
    assert config.active["controller"] == {"law": 3, "C_front": 5e4, "C_rear": design.C_n_s_per_m, "alpha": 0.5}
    # the actuator's parameters come from CompareOptions, one actuator per run: refused, not ignored
    for owned in ({"tau_s": 0.5}, {"F_max": 10.0}):
        with pytest.raises(ValueError, match="is not allowed in compare: the actuator's force limit and lag"):
            vehicle_study_config(StudyConfig(system_ssp, active={"controller": owned}), VehicleSpec("coach"), design)
    assert config.overrides["plant"]["preset"] == PRESET_CODES_BY_NAME["coach"]
    assert VehicleSpec("coach").overrides() == {} and VehicleSpec("coach", dof=17).overrides() == {"plant": {"dof": 17}}


def test_the_demo_vehicles_are_the_papers_and_a_17_dof_one_each_stable_at_its_line_speed():
    # What the demo promises of its vehicles (docs/report.md): the paper's Table 1 vehicle in the
    # paper's 13 DOF and a vehicle of the 17-DOF model, each run at its preset's line speed,
    # where the passive vehicle is stable: every eigenvalue of its state matrix, computed here
    # from the plant library alone, in the left half-plane.
    assert DEMO_VEHICLES[0] == VehicleSpec("paper")
    dofs = []
    for v in DEMO_VEHICLES:
        p = v.parameters()
        dofs.append(p.dof)
        assert p.V == preset(v.name).V and np.linalg.eigvals(state_space(p).A).real.max() < 0, v.label
    assert sorted(dofs) == [13, 17]


@pytest.mark.parametrize("changes, message", [
    ({"seeds": -1}, "seeds = -1 is not allowed: must be an integer >= 0"),
    ({"vehicles": ()}, "vehicles = () is not allowed"),
    ({"bandwidths_hz": (10.0, 0.0)}, "bandwidths_hz = (10.0, 0.0) is not allowed: every bandwidth must be > 0 [Hz]"),
    ({"robustness_scenarios": ("bumpy",)}, "robustness scenarios = ['bumpy'] are not allowed"),
    ({"speed_kmh": -5.0}, "speed_kmh = -5.0 is not allowed"),
])
def test_compare_options_refuse_bad_values(changes, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        CompareOptions(**changes)


def test_compare_refuses_a_study_with_its_vehicle_set_and_the_command_line_its_bad_input(system_ssp, tmp_path, capsys):
    with pytest.raises(ValueError, match="takes the vehicles and the speed from CompareOptions"):
        compare(StudyConfig(system_ssp, vehicle="coach"), tmp_path, SMALL)
    assert cosim_main(["compare", str(system_ssp), "--bandwidths", "10,fast", "--out", str(tmp_path)]) == 2
    assert "--bandwidths '10,fast' is not allowed: must be numbers [Hz] separated by commas" in capsys.readouterr().err
    assert cosim_main(["compare", str(system_ssp), "--bandwidth", "0", "--out", str(tmp_path)]) == 2
    assert "bandwidth_hz = 0.0 is not allowed: must be > 0 [Hz]" in capsys.readouterr().err
    assert cosim_main(["compare", str(system_ssp), "--seeds", "-2", "--out", str(tmp_path)]) == 2
    assert "seeds = -2 is not allowed" in capsys.readouterr().err
    assert not (tmp_path / "report.md").exists()
