"""Fault suite, studies: sweeps and comparisons refuse empty, duplicate or non-finite variations
and bad seeds as bad input, before anything runs or is written; a sweep point an FMU refuses is
a row with the FMU's reason, in both engines."""
from __future__ import annotations

import csv

import pytest

from cosim import cli
from cosim.study.model.system import write_system_ssp


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    return write_system_ssp(fmu_dir)


@pytest.mark.parametrize("vary,text", [
    (["controller.C_front=nan,1e6"], "nan is not allowed: must be a finite number"),
    (["controller.C_front=inf"], "inf is not allowed: must be a finite number"),
    (["controller.C_front=,,,"], "an empty value"),
    (["controller.C_front=1e6,"], "an empty value"),
    (["controller.C_front="], "is not allowed: must be component.variable=value"),
    (["controller.C_front=1e6,1e6"], "1e6 given twice"),
    (["controller.C_front=1,2", "controller.C_front=3"], "controller.C_front is varied already"),
    (["controller.C_front+controller.C_front=1,2"], "controller.C_front is varied already"),
    (["controller.alpha=0.5,1.5"], "controller.alpha = 1.5 is not allowed: must be in [0.0, 1.0]"),
    (["controller.gain=1,2"], "override controller.gain: no such parameter"),
])
def test_a_sweep_refuses_bad_variations_before_it_runs(system_ssp, tmp_path, capsys, vary, text):
    out = tmp_path / "sweep"
    capsys.readouterr()
    code = cli.main(["sweep", str(system_ssp), "--stop", "0.1", "--out", str(out),
                     *[a for v in vary for a in ("--vary", v)]])
    err = capsys.readouterr().err
    assert code == 2 and text in err and "Traceback" not in err and not out.exists()


@pytest.mark.parametrize("command", ["compare", "sweep"])
@pytest.mark.parametrize("seed", ["-1", "3000000000"])
def test_a_study_refuses_a_bad_seed(system_ssp, tmp_path, capsys, command, seed):
    out = tmp_path / command
    capsys.readouterr()
    extra = ["--vary", "controller.alpha=0.5"] if command == "sweep" else []
    code = cli.main([command, str(system_ssp), "--stop", "0.1", "--seed", seed, "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2 and f"seed = {seed} is not allowed" in err and not out.exists()


@pytest.mark.parametrize("engine", ["cosim", "reference"])
def test_a_sweep_point_the_fmu_refuses_is_a_row_with_the_fmus_reason(system_ssp, tmp_path, capsys, engine):
    out = tmp_path / "sweep"
    # in this process (a refused run is a result like any other: tests/test_cluster.py has
    # results from workers), with the plots, which draw the refused point's missing figures:
    # once, on the cosim engine (they are drawn from the rows, whichever engine made them; 1.5 s
    # of the 2 s each case took were the plots)
    plots = [] if engine == "cosim" else ["--no-plots"]
    assert cli.main(["sweep", str(system_ssp), "--stop", "0.1", "--out", str(out), "--engine", engine,
                     "--workers", "0", "--vary", "controller.F_max=0,5000", *plots]) == 0
    assert (out / "plots" / "comfort_vs_force.png").exists() == (engine == "cosim")
    md = (out / "sweep.md").read_text()
    assert "| 0 |" in md and "refused" in md and "component 'controller'" in md
    assert "F_max = 0.0 is not allowed: must be > 0" in md
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["controller.F_max"], r["status"]) for r in rows] == [("0", "refused"), ("5000", "complete")]
    assert "F_max = 0.0 is not allowed" in rows[0]["error"]


def test_a_comparison_whose_run_the_fmu_refuses_writes_no_report(system_ssp, tmp_path, capsys):
    out = tmp_path / "report"
    capsys.readouterr()
    code = cli.main(["compare", str(system_ssp), "--stop", "0.1", "--scenario", "paper_bounded",
                     "--set", "plant.V=0", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "component 'plant'" in err and "V = 0.0 is not allowed: must be finite and > 0" in err
    assert not out.exists()
    # the actuator's parameters belong to --force-limit and --bandwidth: refused, not ignored
    code = cli.main(["compare", str(system_ssp), "--stop", "0.1", "--scenario", "paper_bounded",
                     "--active", "controller.F_max=0", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "--active controller.F_max is not allowed in compare" in err and not out.exists()


# --- class: a sweep's point reconciled as --set is (the geometry and the preset follow the track) ----

def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("vary,shared", [
    ("plant.l=2.0,1.25", {"l": 2.0}),
    ("plant.l1=1.5,3.5", {"l1": 1.5}),
    ("plant.preset=1,0", None),   # the coach: its own V, l, l1, b
])
def test_a_sweep_over_the_geometry_runs_the_track_on_each_points_geometry(system_ssp, tmp_path, vary, shared):
    from cosim.engine.master import RunConfig
    from cosim.study.drivers.sweep import sweep
    from cosim.study.evaluation.metrics import rms
    from cosim.study.evaluation.reference import run_reference
    from cosim.study.model.config import StudyConfig
    from cosim.study.model.system import SHARED_PARAMETERS, vehicle_overrides
    from cosim.track import TRACK_SOURCE_CODES
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=0.3)
    sweep(study, [vary], tmp_path, engine="reference", workers=0, plots=False, echo=lambda s: None)
    passives = _csv(tmp_path / "passive.csv")
    assert len(passives) == 2
    # the first level's passive run, made independently with plant and track on one geometry
    if shared is None:
        chosen = vehicle_overrides("coach")
        plant, track = chosen["plant"], chosen["track"]
    else:
        plant, track = dict(shared), dict(shared)
    expected = run_reference(RunConfig(system_ssp, stop_time=0.3, step_size=study.macro_step_s,
                                       algorithm=study.algorithm, overrides={
                                           "plant": plant, "controller": {"law": 0},
                                           "track": {**track, "spectrum": TRACK_SOURCE_CODES["paper_bounded"],
                                                     "seed": 1}}))
    assert set(track) <= set(SHARED_PARAMETERS)
    assert float(passives[0]["rms plant.y_c [m]"]) == pytest.approx(rms(expected.column("plant.y_c")), rel=1e-9)
    assert passives[0]["rms plant.y_c [m]"] != passives[1]["rms plant.y_c [m]"]


# --- class: resume keeps rows of this study only (its seed, its definition) -----------------------

def _sweep_args(system_ssp, out, *extra):
    return ["sweep", str(system_ssp), "--stop", "0.1", "--engine", "reference", "--workers", "0", "--no-plots",
            "--vary", "controller.alpha=0.5", "--out", str(out), *extra]


def test_a_resume_refuses_a_folder_whose_study_json_is_gone_or_whose_table_is_empty(system_ssp, tmp_path, capsys):
    out = tmp_path / "sweep"
    assert cli.main(_sweep_args(system_ssp, out)) == 0
    (out / "study.json").unlink()
    capsys.readouterr()
    assert cli.main(_sweep_args(system_ssp, out, "--resume", "--seed", "2")) == 2
    err = capsys.readouterr().err
    assert "holds tables but no study.json: which study made them is unknown" in err
    assert cli.main(_sweep_args(system_ssp, out)) == 0          # afresh: study.json again
    (out / "sweep.csv").write_text("")                          # a table cut before its header
    capsys.readouterr()
    assert cli.main(_sweep_args(system_ssp, out, "--resume")) == 2
    assert "sweep.csv is empty: it holds no header and no rows of this study" in capsys.readouterr().err


def test_a_tuning_resumed_with_another_track_seed_is_refused(system_ssp, tmp_path):
    from cosim.study.drivers.tune import TuneConfig, tune
    from cosim.study.model.config import StudyConfig
    config = TuneConfig(tuned=("controller.alpha=0:1",), popsize=1, generations=1)
    study = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=0.1, seed=1)
    tune(study, config, tmp_path, engine="reference", workers=0, echo=lambda s: None)
    other = StudyConfig(system_ssp, scenarios=("paper_bounded",), stop_time=0.1, seed=2)
    with pytest.raises(ValueError, match=r"holds another study \(it differs in \['seed'\]\)"):
        tune(other, config, tmp_path, engine="reference", workers=0, resume=True, echo=lambda s: None)


# --- class: --active is the controller's values only, in every command ----------------------------

@pytest.mark.parametrize("command", ["compare", "sweep", "tune", "stability"])
def test_active_takes_only_the_controllers_values_in_every_command(system_ssp, tmp_path, capsys, command):
    out = tmp_path / command
    extra = {"sweep": ["--vary", "controller.alpha=0.5"], "stability": ["--speeds", "50:100:10"]}.get(command, [])
    ssp = [] if command == "stability" else [str(system_ssp), "--stop", "0.1"]
    capsys.readouterr()
    code = cli.main([command, *ssp, "--active", "plant.m_c=30000", "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2 and "plant" in err and "Traceback" not in err and not out.exists()
    if command != "stability":
        assert "--active: override plant.m_c = 30000 is not allowed: the active run differs from the passive " \
               "one in the controller's values only" in err


# --- class: leftovers and the disk ------------------------------------------------------------------

def test_a_scheduler_that_does_not_answer_is_refused_at_once_leaving_nothing(system_ssp, tmp_path, capsys):
    import time

    from cosim.study.drivers.runner import Runner
    out = tmp_path / "sweep"
    capsys.readouterr()
    code = cli.main(["sweep", str(system_ssp), "--stop", "0.1", "--vary", "controller.alpha=0.5",
                     "--scheduler", "tcp://127.0.0.1:1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "scheduler = 'tcp://127.0.0.1:1' is not allowed: no Dask scheduler answers there" in err
    assert not out.exists()   # before: header-only tables
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="no Dask scheduler answers there"):
        Runner(scheduler="tcp://127.0.0.1:1").start()
    assert time.monotonic() - t0 < 2.0   # before: Dask's client retried for 20 s


def test_a_full_disk_during_a_sweep_keeps_the_rows_written_and_says_so(system_ssp, tmp_path, capsys, monkeypatch):
    import errno

    from cosim.study.output import table
    out = tmp_path / "sweep"
    real_finish = table.ResultTable.finish

    def finish(self, rows):   # the table rewritten in order at the end: the disk is full by then
        if self.path.name == "sweep.csv":
            raise OSError(errno.ENOSPC, "No space left on device", str(self.path))
        return real_finish(self, rows)
    monkeypatch.setattr(table.ResultTable, "finish", finish)
    capsys.readouterr()
    code = cli.main(["sweep", str(system_ssp), "--stop", "0.1", "--engine", "reference", "--workers", "0",
                     "--no-plots", "--vary", "controller.alpha=0.2,0.5,0.8", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "writing the results failed: [Errno 28] No space left on device" in err
    assert "Traceback" not in err and len(_csv(out / "sweep.csv")) >= 1
