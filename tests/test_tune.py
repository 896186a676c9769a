"""`cosim tune`: the chosen point and the Pareto front against independent runs and a
brute-force front; limits that bind; resume; bad input."""
import csv

import numpy as np
import pytest

from cosim.cli import main as cosim_main
from cosim.engine.master import RunConfig
from cosim.study.evaluation.comfort import wd_weighted
from cosim.engine.overrides import parse_overrides
from cosim.study.model.config import DEFAULT_ALGORITHM, STUDY_STEP_S, StudyConfig
from cosim.study.evaluation.metrics import rms
from cosim.study.evaluation.reference import run_reference
from cosim.study.model.system import rail_vehicle_system, write_system_ssp
from cosim.study.drivers.tune import Candidate, TuneConfig, pareto_front, tune
from cosim.track import TRACK_SOURCE_CODES

STOP_S = 0.4
SMALL = {"popsize": 3, "generations": 2}


@pytest.fixture(scope="module")
def system_ssp(native_fmu_dir):
    # what is tested here does not hang on the step: the .ssp at 1 ms keeps the runs short. The
    # tunings co-simulate the native FMUs (the default engine, as a user's tuning does); the
    # chosen point is checked against the monolithic reference (`_independent`).
    return write_system_ssp(native_fmu_dir, native_fmu_dir / "RailVehicle_1ms.ssp",
                            rail_vehicle_system(step_size_s=1e-3))


@pytest.fixture(scope="module")
def study(system_ssp):
    return StudyConfig(system_ssp, scenarios=("german_high",), stop_time=STOP_S)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _independent(system_ssp, controller, seed):
    """The active run of a candidate on one condition, monolithically: (Wd RMS [m/s^2], peak force [N])."""
    track = {"spectrum": TRACK_SOURCE_CODES["german_high"], "seed": seed}
    r = run_reference(RunConfig(system_ssp, stop_time=STOP_S, step_size=STUDY_STEP_S[DEFAULT_ALGORITHM],
                                algorithm=DEFAULT_ALGORITHM, overrides={"track": track, "controller": controller}))
    force = max(np.abs(r.column("controller.F_front")).max(), np.abs(r.column("controller.F_rear")).max())
    return rms(wd_weighted(r.column("plant.a_y_c"), 1.0 / r.step_size)), force


def test_the_pareto_front_is_the_set_no_candidate_dominates():
    rng = np.random.default_rng(5)
    candidates = [Candidate(i, None, {}, objective=float(o), force_n=float(f), complete=True)
                  for i, (o, f) in enumerate(rng.random((60, 2)))]
    front = pareto_front(candidates)
    dominated = {c.index for c in candidates for d in candidates
                 if d.objective <= c.objective and d.force_n <= c.force_n and (d.objective, d.force_n) != (c.objective, c.force_n)}
    assert {c.index for c in front} == {c.index for c in candidates} - dominated
    assert [c.force_n for c in front] == sorted(c.force_n for c in front)


def test_tuning_chooses_the_best_candidate_within_the_limits(system_ssp, study, tmp_path):
    # The unconstrained tuning first; then a force limit below its choice, which must bind.
    free = tune(study, TuneConfig(over=("seed=1,2",), seed=2, **SMALL), tmp_path / "free", workers=0,
                echo=lambda s: None)
    limit = 0.6 * free.chosen.force_n
    result = tune(study, TuneConfig(over=("seed=1,2",), seed=2, max_force_n=limit, **SMALL), tmp_path / "limited",
                  workers=0, echo=lambda s: None)
    chosen = result.chosen
    assert chosen.force_n <= limit < free.chosen.force_n and chosen.objective >= free.chosen.objective
    rows = _rows(tmp_path / "limited" / "tune.csv")
    feasible = [r for r in rows if r["meets the limits"] == "True"]
    assert len(rows) == len(result.candidates) and feasible
    assert all(float(r["worst peak force [N]"]) <= limit for r in feasible)
    assert chosen.objective == min(float(r["worst wd_cg [m/s2]"]) for r in feasible)
    # Its worst cases, recomputed from independent runs of its values on both seeds.
    controller = {"C_front": chosen.values["controller.C_front + controller.C_rear"],
                  "C_rear": chosen.values["controller.C_front + controller.C_rear"],
                  "alpha": chosen.values["controller.alpha"]}
    figures = [_independent(system_ssp, controller, seed) for seed in (1, 2)]
    assert chosen.objective == pytest.approx(max(f[0] for f in figures), rel=1e-9)
    assert chosen.force_n == pytest.approx(max(f[1] for f in figures), rel=1e-9)
    # The --active options give that point (to their 6 digits).
    active = parse_overrides([o.removeprefix("--active ") for o in result.active_options])
    rounded = _independent(system_ssp, active["controller"], 1)
    assert rounded[0] == pytest.approx(figures[0][0], rel=1e-4)
    # The front: the candidates no other beats in both, among those that completed.
    front = {r["candidate"] for r in _rows(tmp_path / "limited" / "pareto.csv")}
    done = [(r["candidate"], float(r["worst wd_cg [m/s2]"]), float(r["worst peak force [N]"]))
            for r in rows if r["complete"] == "True"]
    assert front == {c for c, o, f in done if not any(o2 <= o and f2 <= f and (o2, f2) != (o, f) for _, o2, f2 in done)}
    assert (tmp_path / "limited" / "pareto.png").stat().st_size > 10_000
    assert "--active controller.C_front+controller.C_rear=" in (tmp_path / "limited" / "tune.md").read_text()


def test_a_resumed_tuning_runs_nothing_again(study, tmp_path):
    config = TuneConfig(over=("seed=1",), laws=("skyhook",), seed=3, **SMALL)
    first = tune(study, config, tmp_path, workers=0, echo=lambda s: None)
    said = []
    again = tune(study, config, tmp_path, workers=0, resume=True, echo=said.append)
    assert not [s for s in said if "runs," in s]   # no batch of runs
    assert again.active_options == first.active_options and len(again.candidates) == len(first.candidates)
    assert "controller.alpha" not in " ".join(first.active_options)   # the skyhook has no alpha


def test_tune_from_the_command_line_and_its_bad_input(system_ssp, tmp_path, capsys):
    out = tmp_path / "cli"
    assert cosim_main(["tune", str(system_ssp), "--stop", "0.3", "--workers", "0",
                       "--popsize", "2", "--generations", "1", "--tune", "controller.alpha=0.5:1",
                       "--out", str(out)]) == 0
    assert "--active controller.alpha=" in capsys.readouterr().out
    bad = [(["--objective", "speed"], "objective = 'speed' is not allowed"),
           (["--tune", "plant.m_c=1e4:4e4"], "a tuned value is a range"),
           (["--tune", "controller.alpha=0.5,0.7"], "a tuned value is a range"),
           (["--over", "controller.alpha=0.5,0.7"], "a controller value is tuned"),
           (["--law", "skyhook,magic"], "law = 'magic' is not allowed"),
           (["--max-force", "-1"], "max_force_n = -1.0 is not allowed"),
           (["--generations", "0"], "generations = 0 is not allowed")]
    for args, message in bad:
        assert cosim_main(["tune", str(system_ssp), "--stop", "0.3", "--workers", "0",
                           "--out", str(tmp_path / "bad"), *args]) == 2
        assert message in capsys.readouterr().err
    # A limit no candidate can meet: the tuning says so and exits 1.
    assert cosim_main(["tune", str(system_ssp), "--stop", "0.3", "--workers", "0", "--engine", "reference",
                       "--popsize", "2", "--generations", "1", "--max-force", "1e-3", "--out", str(tmp_path / "none")]) == 1
    assert "no candidate meets the limits" in capsys.readouterr().out
