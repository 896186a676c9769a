"""The report: every number recomputed here, independently, from the CSVs the report wrote
(main table, effort, stroke, comfort at the centre of gravity and on the floor), and compared
with summary.json and with the Markdown tables in report.md; the typed report model, the error
estimate, the verdict over many conditions and the plots."""
from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from controller import ActuatorSpec, ControllerParameters
from cosim.engine.master import RunConfig
from cosim.engine.results import RunResult
from cosim.study.model import design
from cosim.track import TRACK_SOURCE_CODES
from cosim.study.evaluation.comfort import en12299_lateral, sperling_wz_lateral
from cosim.study.evaluation.reference import run_reference
from cosim.study.output.report import main_table_text, scenario_report, write_report
from cosim.study.output.report_model import FIGURE_IDS, ScenarioReport, with_error_estimate
from cosim.study.drivers.robustness import ConditionResult, summarize
from cosim.study.model.system import write_system_ssp
from plant import preset

PASSIVE = {"controller": {"law": 0}}
ACTIVE = {"controller": {"law": 3, "C_front": 1e5, "C_rear": 1e5, "alpha": 0.5}}
PLANT = {"plant": {"preset": 0}}
SYMBOLS = ("y_c", "psi_c", "theta_c", "a_y_c", "a_psi_c", "a_theta_c")
# The report's tables show mm, mrad, m/s², mrad/s²: (unit shown, factor from the SI value).
UNITS = {"y_c": ("mm", 1e3), "psi_c": ("mrad", 1e3), "theta_c": ("mrad", 1e3), "a_y_c": ("m/s²", 1.0),
         "a_psi_c": ("mrad/s²", 1e3), "a_theta_c": ("mrad/s²", 1e3)}
# title, track, stop time [s]: 6 s gives one 5 s EN 12299 block, 3 s none (Sperling needs 2 s).
SCENARIOS = (("Paper bounded, seed 1", {"spectrum": TRACK_SOURCE_CODES["paper_bounded"], "seed": 1}, 6.0),
             ("German high, seed 1", {"spectrum": TRACK_SOURCE_CODES["german_high"], "seed": 1}, 3.0))
CONFIG = {"command": "pytest tests/test_report.py", "note": "short runs"}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _run(system_ssp, controller: dict, track: dict, stop_time: float):
    # At 1 ms, whatever the .ssp's step: these tests check the report, not the coupling.
    return run_reference(RunConfig(system_ssp, stop_time=stop_time, step_size=1e-3,
                                   overrides={**PLANT, **controller, "track": track}))


@pytest.fixture(scope="module")
def runs(fmu_dir):
    system_ssp = write_system_ssp(fmu_dir)
    return [(title, _run(system_ssp, PASSIVE, track, stop), _run(system_ssp, ACTIVE, track, stop))
            for title, track, stop in SCENARIOS]


@pytest.fixture(scope="module")
def written(runs, tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    path = write_report(runs, folder, CONFIG, csv="plain")
    summary = json.loads((folder / "summary.json").read_text())
    return folder, path, path.read_text(encoding="utf-8"), summary


# --- independent recomputation ------------------------------------------------------------

#: The CSVs read so far, by path and the file's size and modification time: the tests of the
#: module's report (`written`) read its four CSVs again and again, and fmpy's read_csv (the
#: independent reader: plain Python parsing) was a sixth of this file's time.
_READ: dict[tuple, dict[str, np.ndarray]] = {}


def _csv_columns(path: Path) -> dict[str, np.ndarray]:
    """{"component.variable": values} straight from the CSV, plus "time" (read-only arrays:
    one file's columns are shared by the tests that read it)."""
    stat = Path(path).stat()
    key = (str(path), stat.st_size, stat.st_mtime_ns)
    if key not in _READ:
        table = read_csv(str(path))
        columns = {name.split(" [")[0]: np.array(table[name], dtype=float) for name in table.dtype.names}
        for values in columns.values():
            values.setflags(write=False)
        _READ[key] = columns
    return _READ[key]


def _ptp(x):
    return float(np.max(x) - np.min(x))


def _rms(x):
    return float(np.sqrt(np.sum(x * x) / x.size))


def _improvement(p, a):
    return (p - a) / p * 100.0


def _expected_table(passive: dict, active: dict, n: int | None = None) -> dict[str, dict[str, float]]:
    out = {}
    for s in SYMBOLS:
        xp, xa = passive[f"plant.{s}"][:n], active[f"plant.{s}"][:n]
        row = {"ptp_passive": _ptp(xp), "ptp_active": _ptp(xa), "rms_passive": _rms(xp), "rms_active": _rms(xa)}
        row["ptp_improvement_pct"] = _improvement(row["ptp_passive"], row["ptp_active"])
        row["rms_improvement_pct"] = _improvement(row["rms_passive"], row["rms_active"])
        out[s] = row
    return out


def _expected_from_files(folder: Path, scenario: dict, n: int | None = None):
    files = scenario["files"]
    passive = _csv_columns(folder / files["passive_csv"])
    active = _csv_columns(folder / files["active_csv"])
    return passive, active, _expected_table(passive, active, n)


def _markdown_section(text: str, title: str) -> str:
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def _markdown_main_table(section: str) -> dict[str, dict[str, object]]:
    """{symbol: {unit, ptp_passive, ...}} from the first Markdown table after its heading."""
    lines = section[section.index("### Car body response"):].splitlines()
    rows = [ln for ln in lines if ln.startswith("| ")]
    header = [c.strip() for c in rows[0].strip("|").split("|")]
    assert header == ["quantity", "unit", "ptp passive", "ptp active", "ptp improvement %", "ptp error (pp)",
                      "rms passive", "rms active", "rms improvement %", "rms error (pp)"]
    keys = ["ptp_passive", "ptp_active", "ptp_improvement_pct", "ptp_error_pp", "rms_passive", "rms_active",
            "rms_improvement_pct", "rms_error_pp"]
    table = {}
    for row in rows[1:7]:
        cells = [c.strip() for c in row.strip("|").split("|")]
        symbol = cells[0].split()[0]
        table[symbol] = {"unit": cells[1], **{k: None if v == "n/a" else float(v) for k, v in zip(keys, cells[2:])}}
    return table


# --- the main table ------------------------------------------------------------------------

def test_summary_main_table_matches_numbers_recomputed_from_the_csvs(written):
    folder, _, _, summary = written
    assert [s["title"] for s in summary["scenarios"]] == [t for t, _, _ in SCENARIOS]
    for scenario, (_, _, stop) in zip(summary["scenarios"], SCENARIOS):
        passive, _, expected = _expected_from_files(folder, scenario)
        assert passive["time"].size == scenario["samples"] == round(stop / 1e-3) + 1
        assert list(scenario["main_table"]) == list(SYMBOLS)
        for symbol, row in expected.items():
            got = scenario["main_table"][symbol]
            for key, value in row.items():
                assert got[key] == pytest.approx(value, rel=1e-9, abs=0.0), (scenario["title"], symbol, key)


def test_markdown_main_table_matches_numbers_recomputed_from_the_csvs(written):
    folder, _, text, summary = written
    for scenario in summary["scenarios"]:
        _, _, expected = _expected_from_files(folder, scenario)
        table = _markdown_main_table(_markdown_section(text, scenario["title"]))
        assert list(table) == list(SYMBOLS)
        for symbol, row in expected.items():
            unit, factor = UNITS[symbol]
            assert table[symbol]["unit"] == unit
            assert table[symbol]["ptp_error_pp"] is None      # no half-step runs given: not estimated
            for key, value in row.items():
                if key.endswith("_pct"):   # printed with one decimal
                    assert table[symbol][key] == pytest.approx(value, abs=0.051), (symbol, key)
                else:                       # printed in the unit shown, with 5 significant digits
                    assert table[symbol][key] == pytest.approx(value * factor, rel=5.1e-5), (symbol, key)


def test_main_table_text_shows_every_number(runs, written):
    _, _, _, summary = written
    for (title, passive, active), scenario in zip(runs, summary["scenarios"]):
        report = scenario_report(passive, active, title, labels={"actuator": "active"})
        assert isinstance(report, ScenarioReport)
        assert json.loads(json.dumps(report.to_dict())) == {k: v for k, v in scenario.items() if k != "files"}
        text = main_table_text(report)
        assert scenario["title"] in text
        for symbol, row in scenario["main_table"].items():
            line = next(ln for ln in text.splitlines() if ln.split() and ln.split()[0] == symbol)
            cells = line.split()
            unit, k = UNITS[symbol]
            assert cells[1] == unit
            assert [float(c) for c in cells[2:]] == pytest.approx(
                [k * row["ptp_passive"], k * row["ptp_active"], row["ptp_improvement_pct"],
                 k * row["rms_passive"], k * row["rms_active"], row["rms_improvement_pct"]], rel=5.1e-5, abs=0.051)
        assert "reach 60 %: 0 of 12" in text


# --- effort, stroke, comfort ---------------------------------------------------------------

def test_effort_and_stroke_match_numbers_recomputed_from_the_csvs(written):
    folder, _, text, summary = written
    for scenario in summary["scenarios"]:
        passive, active, _ = _expected_from_files(folder, scenario)
        for bogie in ("front", "rear"):
            force, v_stroke = active[f"controller.F_{bogie}"], active[f"plant.v_stroke_{bogie}"]
            delivered = -force * v_stroke
            expected = {"peak_force_n": np.max(np.abs(force)), "rms_force_n": _rms(force),
                        "peak_abs_power_w": np.max(np.abs(delivered)),
                        "peak_power_delivered_w": np.max(delivered),
                        "mean_power_delivered_w": np.sum(delivered[delivered > 0]) / delivered.size,
                        "mean_power_absorbed_w": -np.sum(delivered[delivered < 0]) / delivered.size,
                        "net_mean_power_delivered_w": np.mean(delivered)}
            got = scenario["effort"][bogie]
            for key, value in expected.items():
                assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-15), (bogie, key)
            assert got["peak_force_n"] > 0.0 and got["saturated_fraction"] is None   # no force limit
            for label, run in (("passive", passive), ("active", active)):
                stroke = run[f"plant.stroke_{bogie}"]
                assert scenario["stroke"][label][bogie]["peak_stroke_m"] == pytest.approx(np.max(np.abs(stroke)), rel=1e-12)
                assert scenario["stroke"][label][bogie]["rms_stroke_m"] == pytest.approx(_rms(stroke), rel=1e-9)
            peaks = [np.max(np.abs(run[f"plant.stroke_{bogie}"])) for run in (passive, active)]
            assert scenario["stroke_improvement_pct"][bogie]["peak_stroke_m"] == pytest.approx(
                _improvement(*peaks), rel=1e-9)
        # the passive run's actuators do nothing
        assert np.all(passive["controller.F_front"] == 0.0)
        section = _markdown_section(text, scenario["title"])
        # in kN, 4 significant digits, positional
        kn = float(re.search(r"\| active \| rear \| ([0-9.]+) \|", section).group(1))
        assert kn == pytest.approx(scenario["effort"]["rear"]["peak_force_n"] / 1e3, rel=5e-4)


def _point(scenario: dict, name: str) -> dict:
    return next(p for p in scenario["comfort"] if p["name"] == name)


def test_comfort_at_the_centre_of_gravity_uses_a_y_c_at_the_run_rate(written):
    folder, _, text, summary = written
    long, short = summary["scenarios"]
    for scenario in (long, short):
        passive, active, _ = _expected_from_files(folder, scenario)
        for label, run in (("passive", passive), ("active", active)):
            a = run["plant.a_y_c"]
            cg = _point(scenario, "centre of gravity")
            assert (cg["x_m"], cg["z_m"], cg["gravity"]) == (0.0, 0.0, False)
            assert cg[label]["sperling_wz"] == pytest.approx(sperling_wz_lateral(a, 1000.0), rel=1e-12)
    for label, run in zip(("passive", "active"), _expected_from_files(folder, long)[:2]):
        en = en12299_lateral(run["plant.a_y_c"], 1000.0)
        got = _point(long, "centre of gravity")[label]
        assert got["a_yp95_mps2"] == pytest.approx(en["a_yp95_mps2"], rel=1e-12)
        assert got["cc_y_max_mps2"] == pytest.approx(en["cc_y_max_mps2"], rel=1e-12)
        assert len(got["block_rms_mps2"]) == 1          # 6 s: one complete 5 s block
    # 3 s: too short for a 5 s window; said so, not crashed, not made up
    assert _point(short, "centre of gravity")["passive"]["a_yp95_mps2"] is None
    assert any("EN 12299 measures not computed" in n for n in short["notes"])
    section = _markdown_section(text, short["title"])
    assert "Passive run: EN 12299 measures not computed" in section
    assert re.search(r"\| a_YP95[^\n]*\| n/a \| n/a \|", section)


def test_comfort_on_the_floor_reads_the_point_acceleration_and_tilted_gravity(written):
    """Floor points of the paper preset: x = 0, +l, -l; z = the floor's 1.25 m above rail less the
    car body's centre of gravity above rail, r0 + h4 + h3 + h1 (docs/model.md, "The floor").
    Recomputed here from the CSV's a_y_c, a_psi_c, a_theta_c, theta_c with the accelerometer's
    kinematics."""
    folder, _, text, summary = written
    p = preset("paper")
    z = 1.25 - (p.r0 + p.h4 + p.h3 + p.h1)
    long = summary["scenarios"][0]
    passive, active, _ = _expected_from_files(folder, long)
    expected_points = {"floor, centre": 0.0, "floor above front bogie": p.l, "floor above rear bogie": -p.l}
    assert [pt["name"] for pt in long["comfort"]] == ["centre of gravity", *expected_points]
    for name, x in expected_points.items():
        point = _point(long, name)
        assert (point["x_m"], point["gravity"]) == (x, True) and point["z_m"] == pytest.approx(z, abs=1e-12)
        for label, run in (("passive", passive), ("active", active)):
            a = (run["plant.a_y_c"] + x * run["plant.a_psi_c"] + z * run["plant.a_theta_c"]
                 - 9.80665 * run["plant.theta_c"])
            assert point[label]["sperling_wz"] == pytest.approx(sperling_wz_lateral(a, 1000.0), rel=1e-12)
            assert point[label]["a_wd_rms_mps2"] == pytest.approx(en12299_lateral(a, 1000.0)["a_wd_rms_mps2"],
                                                                  rel=1e-12)
        improvement = _improvement(point["passive"]["a_yp95_mps2"], point["active"]["a_yp95_mps2"])
        assert point["improvement_pct"]["a_yp95_mps2"] == pytest.approx(improvement, rel=1e-12)
    # the roll term matters: the floor does not read what the centre of gravity does
    assert _point(long, "floor, centre")["passive"]["a_wd_rms_mps2"] != pytest.approx(
        _point(long, "centre of gravity")["passive"]["a_wd_rms_mps2"], rel=0.01)
    assert f"floor above front bogie (x = +1.25 m, z = {z:+.3f} m, with −g·θ)" in _markdown_section(text, long["title"])


def test_controller_summary_gives_the_equivalent_skyhook_and_the_sway_damping_it_gives(written):
    _, _, text, summary = written
    c = summary["scenarios"][0]["controller"]
    # the paper's law at alpha = 0.5 is a skyhook of C/2
    assert (c["law"], c["skyhook_front_n_s_per_m"], c["skyhook_rear_n_s_per_m"]) == ("paper", 5e4, 5e4)
    p = preset("paper")
    expected = design.sway_mode(p, ControllerParameters(law="skyhook", C_front=5e4, C_rear=5e4))
    assert c["sway_damping_ratio"] == pytest.approx(expected.damping_ratio, rel=1e-12)
    assert c["passive_sway_damping_ratio"] == pytest.approx(design.sway_mode(p).damping_ratio, rel=1e-12)
    assert c["passive_sway_damping_ratio"] < c["sway_damping_ratio"]
    assert f"{c['passive_sway_damping_ratio']:.3f} → {c['sway_damping_ratio']:.3f}" in text


def test_the_error_estimate_is_the_move_of_each_figure_at_half_the_step(runs, fmu_dir, tmp_path, unrasterized_plots):
    title, passive, active = runs[1]                  # 3 s, German high
    system_ssp = write_system_ssp(fmu_dir)
    track = SCENARIOS[1][1]
    half = [run_reference(RunConfig(system_ssp, stop_time=3.0, step_size=5e-4,
                                    overrides={**PLANT, **controller, "track": track}))
            for controller in (PASSIVE, ACTIVE)]
    at_half = scenario_report(*half, "half step").figures()
    report = with_error_estimate(scenario_report(passive, active, title), at_half)
    for f in FIGURE_IDS:
        symbol, stat = f.split(".")
        row = report.main_table[symbol]
        assert row.error(stat) == pytest.approx(abs(row.improvement(stat) - at_half[f]), abs=1e-12)
    assert 0.0 < max(report.main_table[s].rms_error_pp for s in SYMBOLS) < 5.0
    from cosim.study.output.report import ScenarioRuns
    write_report([ScenarioRuns(title, passive, {"active": active}, {}, {"active": at_half})], tmp_path, {})
    table = _markdown_main_table((tmp_path / "report.md").read_text(encoding="utf-8"))
    assert table["a_y_c"]["rms_error_pp"] == pytest.approx(report.main_table["a_y_c"].rms_error_pp, abs=0.0051)


# --- the verdict ---------------------------------------------------------------------------

def _expected_verdict(expected: dict) -> tuple[list[str], list[str]]:
    ids = [(f"{s}.{stat}", expected[s][f"{stat}_improvement_pct"]) for s in SYMBOLS for stat in ("ptp", "rms")]
    return [f for f, v in ids if v >= 60.0], [f for f, v in ids if v < 60.0]


def test_verdict_of_real_runs_lists_exactly_the_figures_reaching_60_percent(written):
    folder, _, text, summary = written
    for scenario in summary["scenarios"]:
        _, _, expected = _expected_from_files(folder, scenario)
        reached, not_reached = _expected_verdict(expected)
        assert scenario["verdict"]["reached"] == reached
        assert scenario["verdict"]["not_reached"] == not_reached
        assert len(reached) + len(not_reached) == 12
        assert scenario["verdict"]["claim_holds"] is (not not_reached)
        section = _markdown_section(text, scenario["title"])
        assert f"{'none' if not reached else len(reached)} reach the paper's claimed 60 %" in section


def _scaled(run, factors: dict[str, float]):
    """A copy of `run` with the named plant columns multiplied by their factors."""
    data = run.data.copy()
    for symbol, factor in factors.items():
        data[:, run.names.index(f"plant.{symbol}")] *= factor
    return data


def test_verdict_threshold_with_constructed_improvements(runs, tmp_path, unrasterized_plots):
    """Active = passive scaled: 70 %, 61 %, 59 %, 50 %, 0 % and -20 % improvement."""
    title, passive, active = runs[0]
    factors = {"y_c": 0.30, "psi_c": 0.39, "theta_c": 0.41, "a_y_c": 0.50, "a_psi_c": 1.20}
    fake = dataclasses.replace(active, data=_scaled(passive, factors))
    write_report([("Constructed", passive, fake)], tmp_path, {}, csv="plain")
    scenario = json.loads((tmp_path / "summary.json").read_text())["scenarios"][0]
    _, _, expected = _expected_from_files(tmp_path, scenario)
    reached, not_reached = _expected_verdict(expected)
    assert reached == ["y_c.ptp", "y_c.rms", "psi_c.ptp", "psi_c.rms"]
    assert scenario["verdict"]["reached"] == reached
    assert scenario["verdict"]["not_reached"] == not_reached
    assert scenario["verdict"]["worse"] == ["a_psi_c.ptp", "a_psi_c.rms"]
    assert scenario["verdict"]["claim_holds"] is False
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    # the smaller group is named (4 reaching, 8 not): once, not both
    reaching = re.search(r"Reaching 60 %: (.*?)\. ", text)
    assert reaching, text
    assert "Not reaching it" not in text
    assert reaching.group(1).count("Table") == 4
    assert "y_c RMS (Table 3) 70.0 %" in reaching.group(1) and "psi_c peak-to-peak (Table 4) 61.0 %" in reaching.group(1)
    assert "theta_c" not in reaching.group(1)
    assert "worse than the passive one in: a_psi_c peak-to-peak (Table 7) -20.0 %" in text
    assert "4 reach the paper's claimed 60 %" in text
    # and the summary says it too, for the negative figures only
    summary_text = text[:text.index("\n## How to read")]
    assert "Negative improvements" in summary_text and "a_psi_c.ptp" in summary_text and "y_c.ptp" not in summary_text


# --- files, header, partial runs -----------------------------------------------------------
# The plots are rasterized in `written` (checked here, below) and in the partial runs' report
# (a run cut short, a run with no samples); the other reports of this file, written for their
# tables, files and words, take `unrasterized_plots` (tests/conftest.py).

def test_pngs_are_valid_and_referenced(written):
    import matplotlib.image
    folder, _, text, summary = written
    for scenario in summary["scenarios"]:
        plots = scenario["files"]["plots"]
        figures = [name for what, name in plots.items() if what.startswith("Figure")]
        assert figures == [f"{scenario['files']['folder']}/fig{q}_{s}.png" for q, s in zip(range(10, 16), SYMBOLS)]
        assert {"PSD of the car body lateral acceleration", "Actuator force", "Track input"} <= set(plots)
        for name in plots.values():
            data = (folder / name).read_bytes()
            assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000
            image = matplotlib.image.imread(folder / name)
            assert image.shape[0] > 300 and image.shape[1] > 600 and image.shape[2] in (3, 4)
            assert image.std() > 0.05                # not a blank canvas
            assert f"]({name})" in text
    assert len(list(folder.rglob("*.png"))) == 2 * 9
    assert not list(folder.rglob("*.partial")) and not list(folder.rglob(".*"))
    # every file on disk is one the summary lists as written
    on_disk = sorted(str(f.relative_to(folder)) for f in folder.rglob("*") if f.is_file())
    assert on_disk == sorted(summary["written"])


def _cells(line: str) -> int:
    """Cells of a Markdown table row: its "|" separators that are not escaped, less one."""
    return len(re.findall(r"(?<!\\)\|", line.strip())) - 1


def test_the_markdown_renders_with_well_formed_tables_and_resolving_images(written):
    """report.md through a CommonMark renderer with GFM tables (markdown-it-py): every table
    row has its header's cell count in the source (a renderer pads or drops cells silently),
    every table line renders as a row, and every image link names a PNG that exists."""
    from markdown_it import MarkdownIt
    folder, path, text, _ = written
    tokens = MarkdownIt("commonmark").enable("table").parse(text)
    lines = text.splitlines()
    tables = [t for t in tokens if t.type == "table_open"]
    assert len(tables) >= 2 * 6                     # per scenario: main table, effort, stroke, comfort; header ones
    table_lines = set()
    for t in tables:
        start, end = t.map
        rows = lines[start:end]
        header = _cells(rows[0])
        assert header >= 2 and all(_cells(r) == header for r in rows), rows[0]
        table_lines.update(range(start, end))
    rendered_rows = [t for t in tokens if t.type == "tr_open"]
    assert len(rendered_rows) == len(table_lines) - len(tables)      # every line but the delimiter row
    # no table line left outside a table (a broken header would leave its rows as text)
    strays = [i for i, line in enumerate(lines) if line.startswith("|") and i not in table_lines]
    assert strays == []
    images = [c.attrs["src"] for t in tokens if t.type == "inline" for c in t.children or () if c.type == "image"]
    assert len(images) == 2 * 9
    for src in images:
        assert (path.parent / src).is_file() and src.endswith(".png"), src
    html = MarkdownIt("commonmark").enable("table").render(text)
    assert html.count("<table>") == len(tables) and "<h2>Summary</h2>" in html


def test_header_says_what_was_run(written):
    folder, path, text, summary = written
    assert path == folder / "report.md"
    header = text[:text.index("\n## Paper bounded")]
    for fragment in ("monolithic reference", "| paper |", "300 km/h (83.33 m/s)", "| 1 |", "| 6.0 |",
                     "| 3.0 |", "passive (F = 0)", "paper: C_front = 100000 N·s/m, C_rear = 100000 N·s/m, alpha = 0.5",
                     "paper_bounded, seed 1", "german_high, seed 1", "pytest tests/test_report.py"):
        assert fragment in header, fragment
    assert "PARTIAL" not in text
    assert summary["config"] == CONFIG
    for scenario in summary["scenarios"]:
        for label in ("passive", "active"):
            meta = json.loads((folder / scenario["files"][f"{label}_json"]).read_text())
            assert meta["status"] == "complete"


def test_partial_run_is_reported_as_such(runs, tmp_path):
    title, passive, active = runs[1]                        # 3 s runs
    n = 2501                                                  # stopped at t = 2.5 s
    broken = dataclasses.replace(active, time=active.time[:n], data=active.data[:n], status="partial",
                                 error="component 'plant': fmi2DoStep at t = 2.5 s returned fmi2Error")
    empty = dataclasses.replace(active, time=np.zeros(0), data=np.zeros((0, 0)), names=[], units=[],
                                status="partial", error="component 'track': fmi2Instantiate returned fmi2Error")
    path = write_report([("Stopped early", passive, broken), ("Failed at once", passive, empty)], tmp_path, {},
                        csv="plain")
    text = path.read_text(encoding="utf-8")
    header = text[:text.index("\n## Stopped early")]
    assert "PARTIAL RUN" in header and "**PARTIAL**" in header
    assert "The active run is partial: it recorded up to t = 2.5 s of a 3.0 s run" in header
    assert "fmi2DoStep at t = 2.5 s returned fmi2Error" in header
    assert "fmi2Instantiate returned fmi2Error" in header
    scenarios = json.loads((tmp_path / "summary.json").read_text())["scenarios"]
    stopped, failed = scenarios
    assert stopped["samples"] == n and stopped["partial"]
    _, _, expected = _expected_from_files(tmp_path, stopped, n)
    for symbol, row in expected.items():
        for key, value in row.items():
            assert stopped["main_table"][symbol][key] == pytest.approx(value, rel=1e-9)
    assert failed["samples"] == 0 and failed["main_table"] == {}
    assert "No verdict" in _markdown_section(text, "Failed at once")
    assert "partial" in main_table_text(scenario_report(passive, empty, "Failed at once"))


def test_scenario_report_refuses_runs_on_different_time_grids(runs):
    _, passive, active = runs[1]
    coarse = dataclasses.replace(active, time=active.time[::2], data=active.data[::2], step_size=2e-3)
    with pytest.raises(ValueError, match="different time grids"):
        scenario_report(passive, coarse, "mismatch")


def test_a_passive_run_that_is_not_passive_is_flagged(runs):
    _, _, active = runs[1]
    report = scenario_report(active, active, "active twice")
    assert any("given as passive has controller law 'paper'" in n for n in report.notes)
    assert all(report.main_table[s].ptp_improvement_pct == 0.0 for s in SYMBOLS)


def test_scenarios_with_the_same_title_get_their_own_files(runs, tmp_path, unrasterized_plots):
    _, passive, active = runs[1]
    write_report([("Same, title", passive, active), ("same title", passive, active)], tmp_path, {})
    first, second = json.loads((tmp_path / "summary.json").read_text())["scenarios"]
    assert (first["files"]["folder"], second["files"]["folder"]) == ("same_title", "same_title_2")
    assert first["files"]["passive_json"] == "same_title/passive.json" and first["files"]["passive_csv"] is None
    assert len(list(tmp_path.rglob("*.png"))) == 2 * 9
    assert not list(tmp_path.rglob("*.csv*"))          # no CSV unless asked


def test_a_rerun_leaves_only_what_the_new_report_references(runs, tmp_path, unrasterized_plots):
    """A second report into the same folder, with other scenarios and no CSV: the first one's
    files are gone, a file of the user's stays, and every file left is referenced."""
    _, passive, active = runs[1]
    write_report([("First A", passive, active), ("First B", passive, active)], tmp_path, {}, csv="gz")
    (tmp_path / "notes.txt").write_text("mine")
    assert (tmp_path / "first_a" / "passive.csv.gz").stat().st_size > 0
    path = write_report([("Second", passive, active)], tmp_path, {})
    text = path.read_text(encoding="utf-8")
    left = sorted(str(f.relative_to(tmp_path)) for f in tmp_path.rglob("*") if f.is_file())
    assert not (tmp_path / "first_a").exists() and not (tmp_path / "first_b").exists()
    assert (tmp_path / "notes.txt").read_text() == "mine"
    for name in left:
        if name.endswith(".png"):
            assert f"]({name})" in text
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert sorted(summary["written"] + ["notes.txt"]) == left


def test_compressed_csvs_read_back_as_the_plain_ones(runs, tmp_path, unrasterized_plots):
    _, passive, active = runs[1]
    write_report([("Plain", passive, active)], tmp_path / "plain", {}, csv="plain")
    write_report([("Plain", passive, active)], tmp_path / "gz", {}, csv="gz")
    plain, gz = tmp_path / "plain" / "plain" / "passive.csv", tmp_path / "gz" / "plain" / "passive.csv.gz"
    from cosim.engine.results import read_result
    a = read_csv(str(plain))
    b = np.genfromtxt(str(gz), delimiter=",", names=True, deletechars="", replace_space=" ")     # numpy reads gzip as it is
    assert a.dtype.names == b.dtype.names and all(np.array_equal(a[n], b[n]) for n in a.dtype.names)
    time, columns, _ = read_result(gz)
    assert np.array_equal(time, a["time"]) and np.array_equal(columns["plant.y_c"], a["plant.y_c [m]"])
    assert gz.stat().st_size < 0.6 * plain.stat().st_size
    meta = json.loads((tmp_path / "gz" / "plain" / "passive.json").read_text())
    assert meta["csv"] == "passive.csv.gz" and meta["csv_bytes"] == gz.stat().st_size
    with pytest.raises(ValueError, match="csv = 'zip' is not allowed"):
        write_report([("Plain", passive, active)], tmp_path / "bad", {}, csv="zip")


# --- the verdict over many conditions -----------------------------------------------------------

def _condition(seed, speed, actuator, value, status="complete"):
    figures = {} if status != "complete" else {f: value + (seed if f == "y_c.rms" else 0.0) for f in FIGURE_IDS}
    return ConditionResult("coach", "german_high", seed, speed, 1e-3, actuator, figures, 100.0, status)


def test_robustness_summary_is_the_mean_and_worst_over_the_conditions():
    real, ideal = ActuatorSpec("real", 1e4, 10.0), ActuatorSpec("ideal")
    results = [_condition(seed, speed, real, 50.0 + speed / 10) for seed in (1, 2, 3) for speed in (200.0, 300.0)]
    results += [_condition(seed, speed, ideal, 61.0) for seed in (1, 2, 3) for speed in (200.0, 300.0)]
    summaries = summarize(results)
    assert [(s.actuator.name, s.conditions, s.failed) for s in summaries] == [("real", 6, 0), ("ideal", 6, 0)]
    r, i = summaries
    a = r.figures["a_y_c.ptp"]
    assert (a.mean_pct, a.worst_pct, a.best_pct, a.worst_speed_kmh) == pytest.approx((75.0, 70.0, 80.0, 200.0))
    y = r.figures["y_c.rms"]
    assert (y.worst_pct, y.worst_seed, y.best_pct) == pytest.approx((71.0, 1, 83.0))
    assert r.claim_holds and r.conditions_meeting_claim == 6
    assert i.claim_holds and i.figures["psi_c.ptp"].worst_pct == 61.0
    # one condition below 60 % in one figure is enough to lose the claim in the worst case
    low = [_condition(1, 300.0, ideal, 61.0)]
    low[0].figures["a_theta_c.rms"] = 59.9
    s = summarize(results[6:] + low)[0]
    assert not s.claim_holds and s.conditions_meeting_claim == 6 and s.figures["a_theta_c.rms"].worst_pct == 59.9
    # a failed run is left out of the statistics, counted, and the claim is not granted
    failed = summarize(results[6:] + [_condition(4, 300.0, ideal, 0.0, status="diverged")])[0]
    assert (failed.conditions, failed.failed, failed.figures["psi_c.ptp"].mean_pct) == (7, 1, 61.0)
    assert not failed.claim_holds and failed.to_dict()["claim_holds"] is False


# --- stability ------------------------------------------------------------------------------

def _recorded(plant_values: dict, controller_values: dict) -> RunResult:
    """A run that recorded only its configuration (what the stability section reads)."""
    return RunResult(time=np.zeros(0), names=[], units=[], data=np.zeros((0, 0)), status="complete", error=None,
                     config={"parameters": {"plant": plant_values, "controller": controller_values, "track": {}}},
                     wall_time_s=0.0, step_size=1e-3)


def test_stability_section_gives_the_critical_speeds_and_says_when_the_margin_is_short():
    """high_speed (code 2) at 700 km/h is under 1.1 x its passive critical speed 757 km/h: the
    report says the verdict then measures stability; at 300 km/h the margin holds (2.52).
    The critical speeds against plant.hunting's search on the same grid, the active loop with
    the run's gains and 10 Hz lag."""
    from cosim.study.model.closed_loop import closed_loop_matrix
    from cosim.study.output.report import _stability_md
    from cosim.study.output.report_model import vehicle_stability
    from controller import ControllerParameters
    from plant.hunting import critical_speed
    tau = 1 / (2 * math.pi * 10.0)
    gains = {"law": 3, "C_front": 6.3e4, "C_rear": 6.3e4, "alpha": 0.5, "tau_s": tau}
    fast = vehicle_stability("high_speed", _recorded({"preset": 2, "V": 700 / 3.6}, {"law": 0}),
                             {"real": _recorded({"preset": 2, "V": 700 / 3.6}, gains)})
    p = preset("high_speed")
    speeds = np.append(np.arange(10.0, 1400.0, 10.0), 1400.0) / 3.6
    controller = ControllerParameters(law="paper", C_front=6.3e4, C_rear=6.3e4, alpha=0.5, tau_s=tau)
    expected = {"passive": critical_speed(p, speeds),
                "real": critical_speed(p, speeds, lambda q: closed_loop_matrix(q, controller))}
    assert [loop.loop for loop in fast.loops] == ["passive", "real"]
    for loop in fast.loops:
        assert loop.critical_speed_kmh == pytest.approx(expected[loop.loop] * 3.6, abs=0.01)
        assert loop.margin == pytest.approx(loop.critical_speed_kmh / 700.0, rel=1e-12)
        assert loop.unstable_motion.startswith("wheelsets + bogie frames")
    assert not fast.margin_holds and "measures its stability, not the suspension" in fast.statement
    slow = vehicle_stability("high_speed", _recorded({"preset": 2}, {"law": 0}), {})
    assert slow.speed_kmh == pytest.approx(300.0) and slow.search_top_kmh == pytest.approx(900.0)
    assert slow.loops[0].critical_speed_kmh == pytest.approx(fast.loops[0].critical_speed_kmh, abs=1e-6)
    assert slow.margin_holds and slow.statement is None and slow.loops[0].damping_ratio > 0
    paper = vehicle_stability("paper", _recorded({"preset": 0}, {"law": 0}), {})   # 13 DOF: no kinematic mode
    assert paper.loops[0].critical_speed_kmh is None and paper.loops[0].margin is None and paper.margin_holds
    text = "\n".join(_stability_md([fast, slow, paper]))
    assert "## Stability" in text and "| paper | 300 | passive | > 900 | > 3.00 |" in text
    assert f"| high_speed | 300 | passive | {slow.loops[0].critical_speed_kmh:.1f} | 2.52 |" in text
    assert "**(under the margin)**" in text and "- **high_speed**: The margin over the run's speed is under 1.1" in text
