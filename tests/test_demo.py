"""The study as `make demo` runs it (`cosim compare` on the native FMUs, built here from this
checkout's sources: two vehicles, two scenarios, real and ideal actuator, error estimate,
bandwidth and robustness studies), on a shorter horizon and fewer seeds and bandwidths
(DEMO_ARGS), its numbers checked against independent computations: the figures recomputed with
numpy from the CSVs the report wrote, the headline co-simulation (compiled C) against the
monolithic reference (the Python libraries), robustness conditions re-run here through the FMUs with
their parameters set by hand, the error estimate against half-step runs made here, the gains
against the design rule, and the worst-case verdict against the per-condition numbers.

CI runs `make demo` itself, every default, right after the tests; what this file checks, each
number of the report against its own computation, holds at any size, so it runs the smallest
study that still takes every path the assertions look at."""
import json
import math

import numpy as np
import pytest

from cosim.cli import main as cosim_main
from cosim.engine.master import RunConfig, run
from cosim.engine.results import read_result
from cosim.study.model.design import design_controller
from cosim.study.evaluation.reference import run_reference
from cosim.study.model.config import DEFAULT_ALGORITHM, STUDY_STEP_S as STUDY_STEPS
from cosim.study.model.system import write_system_ssp
from cosim.study.output.units import sig
from cosim.track import TRACK_SOURCE_CODES
from plant import PRESET_CODES, preset

STUDY_STEP_S = STUDY_STEPS[DEFAULT_ALGORITHM]

SYMBOLS = ("y_c", "psi_c", "theta_c", "a_y_c", "a_psi_c", "a_theta_c")
FIGURES = tuple(f"{s}.{stat}" for s in SYMBOLS for stat in ("ptp", "rms"))
VEHICLES, SCENARIOS = ("paper", "high_speed"), ("paper_bounded", "german_high")
REAL, IDEAL = "electro-mechanical, 10 kN, 10 Hz", "ideal"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Half the last digit the report prints an improvement with (0.1 %) [percentage points].
REPORT_RESOLUTION_PP = 0.05

#: The study's size. 3 s: every figure of the report is computed (Sperling's Wz needs 2 s of
#: signal) and 2 s remain after the 1 s the report leaves out to show the start from rest's
#: share (report_model.START_WINDOW_S); the report computes its figures from t = 0 whatever the
#: horizon, so the independent runs here run the same 3 s. (EN 12299's 5 s blocks need longer
#: runs: tests/test_report.py checks those.) Two seeds: seed 1 is the headline condition, seed 2
#: another one. The bandwidths: the headline's 10 Hz, the two above it the physics assertion
#: compares it with, and a low one. The many-run studies run in this process (--workers 0):
#: `make demo` runs them on a local Dask cluster, whose rows tests/test_cluster.py and
#: tests/test_compare.py check to be the serial ones bit for bit; here the cluster's start and its
#: two workers' imports were a quarter of the study's time.
STOP_S = 3.0
SEEDS = 2
BANDWIDTHS_HZ = (0.5, 10.0, 20.0, 50.0)
DEMO_ARGS = ["--stop-time", f"{STOP_S:g}", "--seeds", str(SEEDS),
             "--bandwidths", ",".join(f"{b:g}" for b in BANDWIDTHS_HZ), "--workers", "0"]


def _figures(passive: dict, active: dict) -> dict[str, float]:
    """The twelve improvements [%] of two runs' columns, by numpy alone."""
    out = {}
    for s in SYMBOLS:
        p, a = passive[f"plant.{s}"], active[f"plant.{s}"]
        for stat, fn in (("ptp", lambda x: x.max() - x.min()), ("rms", lambda x: np.sqrt(np.mean(x * x)))):
            out[f"{s}.{stat}"] = 100.0 * (fn(p) - fn(a)) / fn(p)
    return out


def _csv(path) -> dict[str, np.ndarray]:
    """{"component.variable": values} of a run's CSV."""
    time, columns, _ = read_result(path)
    return {name: np.asarray(values, dtype=float) for name, values in columns.items()}


def _columns(result) -> dict[str, np.ndarray]:
    return {name: result.column(name) for name in result.names}


def _vehicle_overrides(vehicle: str, speed_kmh: float, scenario: str, seed: int) -> dict:
    """Plant and track parameters for a vehicle at a speed, written out here by hand."""
    p = preset(vehicle, V=speed_kmh / 3.6)
    code = {name: c for c, name in PRESET_CODES.items()}[vehicle]
    return {"plant": {"preset": code, "V": p.V},
            "track": {"V": p.V, "l": p.l, "l1": p.l1, "b": p.b, "spectrum": TRACK_SOURCE_CODES[scenario], "seed": seed}}


@pytest.fixture(scope="module")
def demo(native_fmu_dir, tmp_path_factory, unrasterized_plots_module):
    # the plots as one-pixel PNGs: this file checks the report's numbers, files and links; the
    # plots' pixels are checked where tests/conftest.py's unrasterized_plots says
    ssp_path = write_system_ssp(native_fmu_dir)
    out = tmp_path_factory.mktemp("demo") / "report"
    # plain CSVs: gzip (level 9) was a fifth of this study's time; the compressed CSVs are
    # checked to read back as the plain ones in tests/test_report.py
    assert cosim_main(["compare", str(ssp_path), "--out", str(out), "--csv", "plain", *DEMO_ARGS]) == 0
    summary = json.loads((out / "summary.json").read_text())
    entries = {(e["labels"]["vehicle"], e["labels"]["scenario"], e["labels"]["actuator"]): e for e in summary["scenarios"]}
    return ssp_path, out, summary, entries, (out / "report.md").read_text(encoding="utf-8")


def test_the_demo_runs_every_vehicle_scenario_and_actuator_completely(demo):
    _, out, summary, entries, text = demo
    assert sorted(entries) == sorted((v, s, a) for v in VEHICLES for s in SCENARIOS for a in (REAL, IDEAL))
    assert "PARTIAL" not in text
    for run_json in out.rglob("*.json"):
        if run_json.name != "summary.json":
            meta = json.loads(run_json.read_text())
            assert meta["status"] == "complete" and meta["config"]["algorithm"] == DEFAULT_ALGORITHM
            assert meta["rows"] == round(STOP_S / STUDY_STEP_S) + 1
    pngs = list(out.rglob("*.png"))
    assert len(pngs) == 4 * 9 + 2 * 2            # per vehicle and scenario 9; per vehicle bandwidth, robustness
    assert all(p.read_bytes().startswith(PNG_SIGNATURE) and f"]({p.relative_to(out)})" in text for p in pngs)
    # a folder per vehicle and scenario, and nothing on disk the summary does not list
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == sorted(VEHICLES)
    assert sorted(str(f.relative_to(out)) for f in out.rglob("*") if f.is_file()) == sorted(summary["written"])


def test_headline_figures_equal_numpy_on_the_csvs_and_the_monolithic_reference(demo):
    ssp_path, out, _, entries, _ = demo
    read = {}   # CSV path -> its columns: the real and the ideal actuator's entries share a passive run

    def csv_of(name):
        if name not in read:
            read[name] = _csv(out / name)
        return read[name]
    for key, e in entries.items():
        passive, active = csv_of(e["files"]["passive_csv"]), csv_of(e["files"]["active_csv"])
        for f, value in _figures(passive, active).items():
            symbol, stat = f.split(".")
            assert e["main_table"][symbol][f"{stat}_improvement_pct"] == pytest.approx(value, abs=1e-9), (key, f)
    # one pair again on the monolithic reference, from the parameters the co-simulation recorded
    e = entries[("high_speed", "german_high", REAL)]
    again = {}
    for label in ("passive", "active"):
        config = json.loads((out / e["files"][f"{label}_json"]).read_text())["config"]
        again[label] = _columns(run_reference(RunConfig(ssp_path, stop_time=STOP_S, step_size=config["step_size_s"],
                                                        algorithm=config["algorithm"], overrides=config["parameters"])))
    for f, value in _figures(again["passive"], again["active"]).items():
        symbol, stat = f.split(".")
        assert e["main_table"][symbol][f"{stat}_improvement_pct"] == pytest.approx(value, abs=1e-6), f


def test_gains_are_the_design_rules_and_the_actuator_the_stated_one(demo):
    _, out, summary, entries, text = demo
    for v in summary["vehicles"]:
        rule = design_controller(preset(v["vehicle"]["name"]))
        assert v["design"]["C_n_s_per_m"] == rule.C_n_s_per_m and v["design"]["alpha"] == 0.5
        assert v["design"]["active"]["damping_ratio"] == pytest.approx(1 / math.sqrt(2), abs=1e-3)
        for scenario in SCENARIOS:
            for actuator, tau, force_limit in ((REAL, 1 / (2 * math.pi * 10.0), 1e4), (IDEAL, 0.0, 1e12)):
                e = entries[(v["vehicle"]["name"], scenario, actuator)]
                controller = json.loads((out / e["files"]["active_json"]).read_text())["config"]["parameters"]["controller"]
                assert (controller["C_front"], controller["C_rear"], controller["alpha"]) == (rule.C_n_s_per_m,) * 2 + (0.5,)
                assert controller["tau_s"] == pytest.approx(tau, rel=1e-12) and controller["F_max"] == force_limit
                assert e["controller"]["skyhook_front_n_s_per_m"] == rule.C_n_s_per_m / 2
        assert f"C = {sig(rule.C_n_s_per_m)} N·s/m" in text


def test_error_estimate_is_the_pair_again_at_half_the_step(demo):
    ssp_path, _, _, entries, _ = demo
    e = entries[("high_speed", "german_high", REAL)]
    controller = {"law": 3, "C_front": e["controller"]["C_front_n_s_per_m"], "C_rear": e["controller"]["C_rear_n_s_per_m"],
                  "alpha": 0.5, "F_max": 1e4, "tau_s": 1 / (2 * math.pi * 10.0)}
    base = _vehicle_overrides("high_speed", preset("high_speed").V * 3.6, "german_high", 1)
    half = {label: _columns(run_reference(RunConfig(ssp_path, stop_time=STOP_S, step_size=STUDY_STEP_S / 2,
                                                    algorithm=DEFAULT_ALGORITHM, overrides=base | {"controller": c})))
            for label, c in (("passive", {"law": 0}), ("active", controller))}
    for f, value in _figures(half["passive"], half["active"]).items():
        symbol, stat = f.split(".")
        row = e["main_table"][symbol]
        assert row[f"{stat}_error_pp"] == pytest.approx(abs(row[f"{stat}_improvement_pct"] - value), abs=1e-6), f
    for entry in entries.values():
        assert all(entry["main_table"][s][f"{stat}_error_pp"] is not None for s in SYMBOLS for stat in ("ptp", "rms"))


def test_robustness_conditions_equal_runs_made_here_and_the_verdict_is_the_worst_case(demo):
    ssp_path, _, summary, entries, text = demo
    for v in summary["vehicles"]:
        name = v["vehicle"]["name"]
        conditions = v["conditions"]
        seeds = sorted({c["seed"] for c in conditions})
        speeds = sorted({c["speed_kmh"] for c in conditions})
        line_kmh = v["line_speed_kmh"]
        # half, two thirds, five sixths of the line speed and the line speed, to 1 km/h
        assert seeds == list(range(1, SEEDS + 1)) and speeds == [round(line_kmh * f) for f in (1 / 2, 2 / 3, 5 / 6, 1)]
        assert len(conditions) == SEEDS * 4 * 2 and all(c["status"] == "complete" for c in conditions)
        for s in v["robustness"]:
            rows = [c for c in conditions if c["actuator"]["name"] == s["actuator"]["name"]]
            for f in FIGURES:
                values = np.array([c["figures"][f] for c in rows])
                assert s["figures"][f]["mean_pct"] == pytest.approx(values.mean(), abs=1e-9)
                assert s["figures"][f]["worst_pct"] == pytest.approx(values.min(), abs=1e-12)
            assert s["claim_holds"] is all(s["figures"][f]["worst_pct"] >= 60.0 for f in FIGURES)
            meeting = sum(all(c["figures"][f] >= 60.0 for f in FIGURES) for c in rows)
            assert s["conditions_meeting_claim"] == meeting
            summary_line = next(line for line in text.splitlines() if line.startswith(f"**{name}**"))
            said = f"{s['actuator']['name']} actuator on paper_bounded: the claim "
            assert said + ("**holds**" if s["claim_holds"] else "does not hold") in summary_line
        # seed 1 at the line speed is the headline condition: the many-run studies' runs (the same
        # co-simulation, by default) give the headline's numbers
        for actuator in (REAL, IDEAL):
            headline = entries[(name, "paper_bounded", actuator)]
            same = next(c for c in conditions if (c["seed"], c["speed_kmh"], c["actuator"]["name"]) == (1, round(line_kmh), actuator))
            for f in FIGURES:
                symbol, stat = f.split(".")
                assert same["figures"][f] == pytest.approx(headline["main_table"][symbol][f"{stat}_improvement_pct"],
                                                           abs=1e-6)
    # another condition (another seed, another speed) re-run here through the FMUs, every
    # parameter written out by hand
    coach = next(v for v in summary["vehicles"] if v["vehicle"]["name"] == "high_speed")
    five_sixths = round(coach["line_speed_kmh"] * 5 / 6)
    target = next(c for c in coach["conditions"]
                  if (c["seed"], c["speed_kmh"], c["actuator"]["name"]) == (SEEDS, five_sixths, REAL))
    base = _vehicle_overrides("high_speed", five_sixths, "paper_bounded", SEEDS)
    C = coach["design"]["C_n_s_per_m"]
    active = {"law": 3, "C_front": C, "C_rear": C, "alpha": 0.5, "F_max": 1e4, "tau_s": 1 / (2 * math.pi * 10.0)}
    runs = [_columns(run(RunConfig(ssp_path, stop_time=STOP_S, step_size=STUDY_STEP_S, algorithm=DEFAULT_ALGORITHM,
                                   overrides=base | {"controller": c})))
            for c in ({"law": 0}, active)]
    for f, value in _figures(*runs).items():
        assert target["figures"][f] == pytest.approx(value, abs=1e-6), f


def test_bandwidth_study_ends_at_the_headline_runs(demo):
    _, _, summary, entries, _ = demo
    for v in summary["vehicles"]:
        rows = {r["actuator"]["bandwidth_hz"]: r for r in v["bandwidth"]}
        assert sorted(b for b in rows if b is not None) == sorted(BANDWIDTHS_HZ)
        for bandwidth, actuator in ((10.0, REAL), (None, IDEAL)):   # None: the ideal one (JSON has no infinity)
            headline = entries[(v["vehicle"]["name"], "paper_bounded", actuator)]
            for f in FIGURES:
                symbol, stat = f.split(".")
                assert rows[bandwidth]["figures"][f] == pytest.approx(
                    headline["main_table"][symbol][f"{stat}_improvement_pct"], abs=1e-6)
        # A first-order lag tau departs from the ideal actuator's force by about tau*dF/dt, so
        # at high bandwidth every figure closes on the ideal one. An RMS figure is a smooth
        # functional of the force, its gap about in proportion to tau: it shrinks at every step
        # from 10 to 50 Hz, to under half. A peak-to-peak one is a maximum over the run, its gap
        # only bounded by the force's deviation (the peak may move to another instant as tau
        # changes): smaller at 50 Hz than at 10 Hz, not at every step. That holds for the
        # figures the lag moves by what the report resolves (half its 0.1 % digit); a figure the
        # lateral actuator hardly touches (high_speed's theta_c.rms) sits at higher orders in tau.
        resolved = 0
        for f in FIGURES:
            gaps = [abs(rows[b]["figures"][f] - rows[None]["figures"][f]) for b in (10.0, 20.0, 50.0)]
            if gaps[0] < REPORT_RESOLUTION_PP:
                continue
            resolved += 1
            if f.endswith(".rms"):
                assert gaps[0] > gaps[1] > gaps[2], (v["vehicle"]["name"], f, gaps)
                assert gaps[2] < 0.5 * gaps[0], (v["vehicle"]["name"], f, gaps)
            else:
                assert gaps[2] < gaps[0], (v["vehicle"]["name"], f, gaps)
        assert resolved >= len(FIGURES) // 2, (v["vehicle"]["name"], resolved)
