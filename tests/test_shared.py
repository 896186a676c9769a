"""One value for what plant and track share (V, l, l1, b), and a speed at or above a critical
speed refused before anything runs: the library function, `cosim run`, `compare` and `sweep`."""
import csv
import json

import pytest

from cosim.cli import main as cosim_main
from cosim.engine import ssp
from cosim.engine.master import RunConfig
from cosim.study.evaluation.figures import PAPER_QUANTITIES
from cosim.study.model.config import StudyConfig
from cosim.study.evaluation.metrics import improvement_pct, rms
from cosim.study.evaluation.reference import run_reference
from cosim.study.drivers.sweep import sweep
from cosim.study.model.system import rail_vehicle_system, reconcile_shared, write_system_ssp
from cosim.track import TRACK_SOURCE_CODES


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    # what is tested here does not hang on the step: the .ssp at 1 ms keeps the runs short
    return write_system_ssp(fmu_dir, fmu_dir / "RailVehicle_1ms.ssp", rail_vehicle_system(step_size_s=1e-3))


@pytest.fixture(scope="module")
def system():
    return rail_vehicle_system()


def test_a_shared_value_set_on_one_side_reaches_the_other(system):
    out, notes = reconcile_shared(system, {"plant": {"preset": 1}})
    assert out["track"] == {"l": 9.0, "l1": 1.25} and len(notes) == 2 and "track.l = 9 with" in notes[0]
    out, notes = reconcile_shared(system, {"plant": {"V": 50}})
    assert out["track"] == {"V": 50.0} and out["plant"] == {"V": 50}
    out, notes = reconcile_shared(system, {"track": {"V": 50}})
    assert out["plant"] == {"V": 50.0} and "plant.V = 50" in notes[0]
    out, notes = reconcile_shared(system, {"plant": {"V": 50}, "track": {"V": 50.0}})
    assert notes == [] and out == {"plant": {"V": 50}, "track": {"V": 50.0}}
    assert reconcile_shared(system, {"controller": {"law": 0}}) == ({"controller": {"law": 0}}, [])


def test_two_values_of_one_shared_parameter_are_refused(system):
    with pytest.raises(ValueError, match="plant.V = 50.0 and track.V = 60 are not allowed together: V is one value"):
        reconcile_shared(system, {"plant": {"V": 50}, "track": {"V": 60}})
    # a plant it cannot build is left to the FMU, which refuses it with its own reason
    assert reconcile_shared(system, {"plant": {"preset": 7}}) == ({"plant": {"preset": 7}}, [])
    # an .ssp whose plant and track disagree (written by hand) is refused until one side is chosen
    bad = ssp.System(system.name, tuple(ssp.Component(c.name, c.source, {**c.parameters, "l1": 1.25})
                                        if c.name == "track" else c for c in system.components), system.connections)
    with pytest.raises(ValueError, match=r"l1 is not the same in the plant \(3.5\) and in the track \(1.25\) of the .ssp"):
        reconcile_shared(bad, {})
    assert reconcile_shared(bad, {"track": {"l1": 3.5}})[0] == {"track": {"l1": 3.5}}


def test_cosim_run_reconciles_and_refuses(system_ssp, tmp_path, capsys):
    out = tmp_path / "run"
    assert cosim_main(["run", str(system_ssp), "--set", "plant.V=50", "--stop", "0.01", "--out", str(out)]) == 0
    assert "note: track.V = 50 with the plant" in capsys.readouterr().out
    parameters = json.loads((out / "result.json").read_text())["config"]["parameters"]
    assert parameters["plant"]["V"] == parameters["track"]["V"] == 50.0
    assert cosim_main(["run", str(system_ssp), "--set", "plant.preset=1", "--stop", "0.01", "--out", str(out)]) == 0
    parameters = json.loads((out / "result.json").read_text())["config"]["parameters"]
    assert (parameters["track"]["l"], parameters["track"]["l1"]) == (9.0, 1.25)
    assert cosim_main(["run", str(system_ssp), "--set", "plant.V=50", "--set", "track.V=60", "--stop", "0.01",
                       "--out", str(out)]) == 2
    assert "V is one value for the system" in capsys.readouterr().err


def test_compare_refuses_a_speed_at_or_above_a_critical_speed(system_ssp, tmp_path, capsys, unrasterized_plots):
    args = ["compare", str(system_ssp), "--vehicle", "high_speed", "--scenario", "german_high", "--stop", "0.05",
            "--out", str(tmp_path / "report")]
    # high_speed hunts at 757.1 km/h passive, at 753.2 km/h with its design gains on an ideal actuator
    assert cosim_main(args + ["--speed", "760"]) == 2
    err = capsys.readouterr().err
    assert "760 km/h) is not allowed for the passive vehicle (17 DOF): it is at or above its critical speed" in err
    assert cosim_main(args + ["--speed", "755"]) == 2   # the passive vehicle holds, the controller's loop does not
    assert "is not allowed for the active (paper law, C_front = " in capsys.readouterr().err   # the gains it used
    assert not (tmp_path / "report").exists()
    # its own running speed, 300 km/h, is not refused: the headline runs and the report, without
    # the many-run studies (the check above comes before any of them)
    assert cosim_main(args + ["--seeds", "0", "--bandwidths", "", "--no-error-estimate"]) == 0


def _rows(folder):
    with open(folder / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_a_sweep_over_speed_moves_the_track_and_the_passive_run_with_it(system_ssp, tmp_path):
    study = StudyConfig(system_ssp, scenarios=("german_high",), stop_time=0.5, vehicle="high_speed")
    # in this process, no plots: what is checked here is which values the runs got
    sweep(study, ["plant.V=60,70,215"], tmp_path, engine="reference", workers=0, plots=False, echo=lambda s: None)
    rows = _rows(tmp_path)
    assert [r["status"] for r in rows] == ["complete", "complete", "unstable"]   # 215 m/s: above 210.3 m/s
    for row, V in zip(rows[:2], (60.0, 70.0)):
        runs = {}
        for label, law in (("passive", {"law": 0}), ("active", {})):
            overrides = {"plant": {"preset": 2, "V": V}, "track": {"V": V, "l": 8.75, "l1": 1.25, "b": 0.7465,
                                                                   "spectrum": TRACK_SOURCE_CODES["german_high"],
                                                                   "seed": 1}, "controller": law}
            runs[label] = run_reference(RunConfig(system_ssp, stop_time=0.5, overrides=overrides,
                                                  algorithm=study.algorithm, step_size=study.macro_step_s))
        assert runs["passive"].config["parameters"]["track"]["V"] == V
        for q in PAPER_QUANTITIES:
            expected = improvement_pct(rms(runs["passive"].column(q)), rms(runs["active"].column(q)))
            assert float(row[f"rms improvement {q} [%]"]) == pytest.approx(expected, abs=1e-6)
