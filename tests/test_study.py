"""`cosim sweep`: the active runs of a design, each row against the passive run on its own
track, vehicle and speed, checked against independent runs; designs, resume, failing runs."""
import csv
import json

import numpy as np
import pytest

from cosim.cli import main as cosim_main
from cosim.engine.master import RunConfig
from cosim.study.evaluation.figures import PAPER_QUANTITIES
from cosim.study.model.config import DEFAULT_ALGORITHM, STUDY_STEP_S, StudyConfig
from cosim.study.drivers.study_design import make_design
from cosim.study.evaluation.metrics import improvement_pct, peak_to_peak, rms
from cosim.study.evaluation.reference import run_reference
from cosim.study.drivers.sweep import sweep
from cosim.study.model.system import write_system_ssp
from cosim.track import TRACK_SOURCE_CODES

QUIET = {"echo": lambda s: None}


@pytest.fixture(scope="module")
def system_ssp(native_fmu_dir):
    # the sweeps co-simulate the native FMUs (the default engine and flavour, as a user's sweep
    # does); the rows are checked against the monolithic reference (`_reference`)
    return write_system_ssp(native_fmu_dir)


def _rows(folder, name="sweep.csv"):
    with open(folder / name, newline="") as f:
        return list(csv.DictReader(f))


def _reference(system_ssp, stop, controller, seed=1, speed=None, scenario="paper_bounded"):
    """One run of a scenario, monolithically, with these controller values (speed in m/s), the
    study's default algorithm at its default step."""
    track = {"spectrum": TRACK_SOURCE_CODES[scenario], "seed": seed}
    overrides = {"track": track, "controller": controller}
    if speed is not None:
        overrides = {"track": {**track, "V": speed}, "plant": {"V": speed}, "controller": controller}
    return run_reference(RunConfig(system_ssp, stop_time=stop, step_size=STUDY_STEP_S[DEFAULT_ALGORITHM],
                                   algorithm=DEFAULT_ALGORITHM, overrides=overrides))


def _check_row(row, passive, active):
    """A row's twelve figures against the two runs it compares, computed here."""
    for q in PAPER_QUANTITIES:
        for stat, fn in (("rms", rms), ("ptp", peak_to_peak)):
            expected = improvement_pct(fn(passive.column(q)), fn(active.column(q)))
            assert float(row[f"{stat} improvement {q} [%]"]) == pytest.approx(expected, abs=1e-6)
    assert float(row["peak F_front [N]"]) == pytest.approx(np.abs(active.column("controller.F_front")).max(), rel=1e-9)
    stroke = max(np.abs(active.column(f"plant.stroke_{b}")).max() for b in ("front", "rear"))
    assert float(row["peak stroke active [m]"]) == pytest.approx(stroke, rel=1e-9)


def test_sweep_rows_equal_independent_runs(system_ssp, tmp_path):
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=1.0)
    sweep(study, ["controller.C_front+controller.C_rear=6e5,1.5e6", "controller.alpha=0.5"], tmp_path,
          engine="cosim", workers=0, plots=False, **QUIET)   # the plots: test_sweep_from_the_command_line
    rows = _rows(tmp_path)
    assert [(float(r["controller.C_front + controller.C_rear"]), float(r["controller.alpha"])) for r in rows] \
        == [(6e5, 0.5), (1.5e6, 0.5)]
    passive = _reference(system_ssp, 1.0, {"law": 0})
    for row in rows:
        C = float(row["controller.C_front + controller.C_rear"])
        assert row["status"] == "complete" and row["error"] == ""
        _check_row(row, passive, _reference(system_ssp, 1.0, {"C_front": C, "C_rear": C, "alpha": 0.5}))
    # the larger gain improves every figure over the smaller one on this track
    assert all(float(rows[1][f"rms improvement {q} [%]"]) > float(rows[0][f"rms improvement {q} [%]"])
               for q in PAPER_QUANTITIES)
    assert "| 1500000.0 | 0.5 |" in (tmp_path / "sweep.md").read_text()
    assert len(_rows(tmp_path, "passive.csv")) == 1


def test_every_row_is_compared_with_the_passive_run_on_its_own_track_and_speed(system_ssp, tmp_path):
    # Two seeds, two speeds, two gains: four passive runs, each shared by the two gains on it.
    study = StudyConfig(system_ssp, scenarios=("german_high",), stop_time=0.6)
    sweep(study, ["controller.C_front+controller.C_rear=3e5,1.5e6", "seed=1,2", "speed=200,300"], tmp_path,
          engine="cosim", workers=0, plots=False, **QUIET)
    rows, passives = _rows(tmp_path), _rows(tmp_path, "passive.csv")
    assert len(rows) == 8 and len(passives) == 4
    assert {(p["track.seed"], p["speed [km/h]"]) for p in passives} == {(s, v) for s in "12" for v in ("200", "300")}
    passive_runs = {}   # (seed, speed [m/s]): the passive run, made here once for the two gains on it
    for row in rows:
        seed, speed = int(row["track.seed"]), float(row["speed [km/h]"]) / 3.6
        C = float(row["controller.C_front + controller.C_rear"])
        if (seed, speed) not in passive_runs:
            passive_runs[seed, speed] = _reference(system_ssp, 0.6, {"law": 0}, seed, speed, "german_high")
        passive = passive_runs[seed, speed]
        active = _reference(system_ssp, 0.6, {"C_front": C, "C_rear": C}, seed, speed, "german_high")
        _check_row(row, passive, active)
        mine = passives[int(row["passive"])]
        assert (mine["track.seed"], mine["speed [km/h]"]) == (row["track.seed"], row["speed [km/h]"])
        assert float(mine["rms plant.a_y_c [m/s2]"]) == pytest.approx(rms(passive.column("plant.a_y_c")), rel=1e-9)


def test_several_scenarios_in_one_study(system_ssp, tmp_path):
    study = StudyConfig(system_ssp, scenarios=("paper_bounded", "german_low"), stop_time=0.3)
    sweep(study, ["controller.alpha=0.5,0.8"], tmp_path, engine="cosim", workers=0, plots=False, **QUIET)
    rows, passives = _rows(tmp_path), _rows(tmp_path, "passive.csv")
    assert [(r["scenario"], r["controller.alpha"]) for r in rows] == [
        ("paper_bounded", "0.5"), ("paper_bounded", "0.8"), ("german_low", "0.5"), ("german_low", "0.8")]
    assert [p["scenario"] for p in passives] == ["paper_bounded", "german_low"]
    assert [int(r["passive"]) for r in rows] == [0, 0, 1, 1]


def test_latin_hypercube_and_random_designs_over_ranges():
    plan = make_design(["controller.alpha=0.2:0.9", "controller.C_front=1e5:1e7:log", "seed=1,2"],
                       ("paper_bounded",), "lhs", samples=8, seed=3)
    assert len(plan.points) == 16 and plan.labels == ["controller.alpha", "controller.C_front", "track.seed"]
    alpha = np.array([p.values[1] for p in plan.points[:8]])
    gain = np.array([p.values[2] for p in plan.points[:8]])
    # A Latin hypercube puts one point in each of the 8 equal strata of every range (in log for the gain).
    assert sorted(np.floor((alpha - 0.2) / 0.7 * 8).astype(int)) == list(range(8))
    assert sorted(np.floor(np.log10(gain / 1e5) / 2 * 8).astype(int)) == list(range(8))
    assert [p.values[1:3] for p in plan.points[8:]] == [p.values[1:3] for p in plan.points[:8]]   # crossed with seeds
    again = make_design(["controller.alpha=0.2:0.9", "controller.C_front=1e5:1e7:log", "seed=1,2"],
                        ("paper_bounded",), "lhs", samples=8, seed=3)
    assert again.points == plan.points
    random = make_design(["seed=1:1000", "controller.alpha=0:1"], ("paper_bounded",), "random", samples=50, seed=3)
    seeds = [p.values[1] for p in random.points]
    assert all(isinstance(s, int) and 1 <= s <= 1000 for s in seeds) and len(set(seeds)) > 40
    other = make_design(["seed=1:1000", "controller.alpha=0:1"], ("paper_bounded",), "random", samples=50, seed=4)
    assert other.points != random.points


def test_bad_designs_are_refused_before_anything_runs():
    cases = [
        (["controller.alpha=0.2:0.9"], "grid", None, "a range needs a sampled design"),
        (["controller.alpha=0.5,0.7"], "lhs", 4, "design = 'lhs' is not allowed without a range factor"),
        (["controller.alpha=0.2:0.9"], "lhs", 0, "samples = 0 is not allowed"),
        (["speed=250", "plant.V=70"], "grid", None, "is varied already"),
        (["seed=1,2", "track.seed=3"], "grid", None, "is varied already"),
        (["controller.alpha=0.9:0.2"], "lhs", 4, "the range 0.9:0.2 is not allowed: must have lo < hi"),
        (["controller.C_front=0:1e6:log"], "lhs", 4, "lo = 0 is not allowed: a log range must have lo > 0"),
        (["speed=0,100"], "grid", None, "must be a finite number > 0"),
        (["scenario=paper_bounded,flat"], "grid", None, "scenario = 'flat' is not allowed"),
        (["seed=1.5:7"], "lhs", 4, "Integer parameter takes a range lo:hi of integers"),
        (["controller.alpha=0.5"], "sobol", None, "design = 'sobol' is not allowed"),
    ]
    for specs, design, samples, message in cases:
        with pytest.raises(ValueError, match=message):
            make_design(specs, ("paper_bounded",), design, samples)


def test_a_failing_run_is_a_row_with_its_reason(system_ssp, tmp_path):
    # F_max = 0 is inside the range the FMU declares, and the controller refuses it when it
    # initializes: the point is a row with the FMU's own reason, the study goes on.
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=0.3)
    sweep(study, ["controller.F_max=5000,0"], tmp_path, workers=0, plots=False, **QUIET)
    good, bad = _rows(tmp_path)
    assert good["status"] == "complete" and good["error"] == ""
    assert bad["status"] == "refused" and "component 'controller'" in bad["error"]
    assert "F_max = 0.0 is not allowed" in bad["error"]
    assert bad["rms improvement plant.y_c [%]"] == "nan"


def test_sweep_flags_a_law_that_grows_without_bound(system_ssp, tmp_path):
    # alpha = 0.3 leaves a negative damper on the bogie: at 1.5e6 N s/m the loop is unstable.
    # Its eigenvalues tell it before anything runs: "unstable", with the reason, not run.
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=3.0)
    sweep(study, ["controller.alpha=0.3,0.5", "controller.C_front+controller.C_rear=1.5e6"], tmp_path,
          engine="cosim", workers=0, plots=False, **QUIET)
    unstable, complete = _rows(tmp_path)
    assert (unstable["status"], complete["status"]) == ("unstable", "complete")
    # A negative damper destabilises the loop at any speed, so there is no crossing to name:
    # the reason says that no speed is safe (a law stable at low speed would name its critical speed).
    assert "is not allowed" in unstable["error"] and "no speed is safe" in unstable["error"]
    # At a 5 ms step the sampled loop of a 1.5e6 N s/m skyhook diverges, although the continuous
    # one is stable: only the run finds it.
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=3.0, step_size=5e-3)
    sweep(study, ["controller.alpha=0.5", "controller.C_front+controller.C_rear=1.5e6"], tmp_path / "h5",
          engine="cosim", workers=0, plots=False, **QUIET)
    assert [r["status"] for r in _rows(tmp_path / "h5")] == ["diverged"]


def _without_wall_time(rows):
    return [{k: v for k, v in r.items() if k != "wall time [s]"} for r in rows]


def test_an_interrupted_study_resumes_where_it_stopped(system_ssp, tmp_path):
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=0.3)
    specs = ["controller.alpha=0.5,0.8", "seed=1,2,3"]
    whole = tmp_path / "whole"
    sweep(study, specs, whole, engine="cosim", workers=0, plots=False, **QUIET)
    # A study cut short: two rows and one passive run lost, the last batch cut mid-line.
    cut = tmp_path / "cut"
    cut.mkdir()
    for name in ("study.json", "passive.csv"):
        (cut / name).write_text((whole / name).read_text())
    lines = (whole / "sweep.csv").read_text().splitlines(keepends=True)
    (cut / "sweep.csv").write_text("".join(lines[:1] + lines[1:4] + lines[5:6]) + lines[6][:25])
    passive_lines = (whole / "passive.csv").read_text().splitlines(keepends=True)
    (cut / "passive.csv").write_text("".join(passive_lines[:2] + passive_lines[3:]))
    said = []
    sweep(study, specs, cut, engine="cosim", workers=0, plots=False, resume=True, echo=said.append)
    assert "to run now: 2 active, 1 passive" in said[0]
    assert _without_wall_time(_rows(cut)) == _without_wall_time(_rows(whole))
    assert _without_wall_time(_rows(cut, "passive.csv")) == _without_wall_time(_rows(whole, "passive.csv"))
    said.clear()
    sweep(study, specs, cut, engine="cosim", workers=0, plots=False, resume=True, echo=said.append)
    assert "to run now: 0 active, 0 passive" in said[0]
    # Another study in the same folder is refused, not mixed in.
    with pytest.raises(ValueError, match="holds another study"):
        sweep(study, ["controller.alpha=0.5,0.9", "seed=1,2,3"], cut, engine="cosim", workers=0,
              resume=True, **QUIET)
    assert json.loads((cut / "study.json").read_text())["design"]["points"] == 6


def test_sweep_from_the_command_line_and_its_bad_input(system_ssp, tmp_path, capsys):
    out = tmp_path / "cli"
    assert cosim_main(["sweep", str(system_ssp), "--stop", "0.2", "--engine", "reference", "--workers", "0",
                       "--vary", "controller.alpha=0.5,1.0", "--out", str(out)]) == 0
    assert len(_rows(out)) == 2 and (out / "sweep.md").exists() and (out / "plots" / "comfort_vs_force.png").exists()
    assert cosim_main(["sweep", str(system_ssp), "--stop", "0.2", "--workers", "0", "--design", "lhs",
                       "--samples", "3", "--vary", "controller.alpha=0.4:0.9", "--out", str(tmp_path / "lhs")]) == 0
    assert len(_rows(tmp_path / "lhs")) == 3
    capsys.readouterr()
    bad = [(["--vary", "controller.alpha"], "is not allowed: must be component.variable=value"),
           (["--vary", "brake.gain=1"], "brake"),
           (["--vary", "controller.gain=1"], "no such parameter"),
           (["--vary", "controller.law=skyhook"], "controller.law = 'skyhook' is not allowed"),
           (["--vary", "controller.alpha=0.2:0.8"], "a range needs a sampled design"),
           (["--vary", "controller.alpha=0.5", "--workers", "-2"], "workers = -2 is not allowed"),
           (["--vary", "controller.alpha=0.5", "--scheduler", "localhost"], "tcp://HOST:PORT")]
    for args, message in bad:
        assert cosim_main(["sweep", str(system_ssp), "--stop", "0.2", "--out", str(tmp_path / "bad"), *args]) == 2
        assert message in capsys.readouterr().err
