"""The study's report on disk: passive against active, per vehicle and track scenario.

`write_report(scenarios, folder, config, vehicles, csv=None)` writes into a folder `report.md`,
read as an engineer reads it: a one-screen summary (per vehicle the verdict and the headline
numbers), how to read the numbers (definitions, units, comfort scales, the start from rest, the
paper's input), what was run, the controller design, then a section per vehicle and scenario
(the paper's Tables 3-8 with each figure's co-simulation error estimate, the actuator effort,
the suspension stroke, ride comfort at the centre of gravity and on the floor, the plots) and
per vehicle the bandwidth and robustness studies. Beside it `summary.json` (every number, in
SI units) and one folder per vehicle and scenario, `<vehicle>/<scenario>/`, with the plots and
each run's JSON (status and configuration), and its CSV only where ``csv`` asks for it
("gz" or "plain"). A rerun into the same folder removes the files the previous report wrote
and the new one does not. `main_table_text(report)` is one scenario's main table for a terminal.

The numbers come from `cosim.study.output.report_model` (which computes them with `metrics`,
`comfort` and `controller_design`) and `cosim.study.drivers.robustness`; the plots from
`cosim.study.output.report_plots`. This module arranges and writes them. What each number
means: docs/report.md, and the report's own "How to read this report".
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

from cosim.engine.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text
from cosim.engine.results import CSV_FORMS, RunResult, versions, write_result, write_run_json

from ..evaluation.comfort import (EN12299_COMFORT_SCALE, EN12299_CONTINUOUS_COMFORT_SCALE, SPERLING_RIDE_COMFORT,
                                  SPERLING_RIDE_QUALITY, band_scale_reading, point_scale_reading)
from ..evaluation.figures import BOGIES, FIGURE_IDS, IMPROVEMENT_CLAIM_PCT, QUANTITIES, STATISTICS, Quantity
from ..model.config import KMH_PER_MPS, SCENARIOS
from . import report_plots as plots
from .report_model import (COMFORT_IMPROVEMENT_KEYS, START_WINDOW_S, ScenarioReport, comfort_points, comfort_signal,
                           run_description, scenario_report, unit_of, vehicle_of, vehicle_stability,
                           with_error_estimate)
from .units import display, shown, sig

__all__ = ["IMPROVEMENT_CLAIM_PCT", "QUANTITIES", "STATISTICS", "Quantity", "ScenarioRuns", "VehicleStudy",
           "run_description", "scenario_report", "verdict_text", "main_table_text", "write_report", "REPORT_CSV"]

#: What `write_report` keeps of each run's values: None (its JSON only: status, configuration,
#: columns), "gz" (CSV, gzip-compressed) or "plain" (CSV). The demo's 12 runs take about 311 MB
#: as plain CSV, about 40 % of that (125 MB) compressed.
REPORT_CSV = (None, *CSV_FORMS)


@dataclass(frozen=True)
class ScenarioRuns:
    """One vehicle on one track: the passive run and the active runs over the same track,
    keyed by the name of their actuator (the headline one first); ``half_step_figures`` the
    twelve improvements [%] of each pair run again at half the step (the error estimate).
    ``labels``: "vehicle" and "scenario" name the report's section and folder."""
    title: str
    passive: RunResult
    actives: dict
    labels: dict = field(default_factory=dict)
    half_step_figures: dict = field(default_factory=dict)

    @property
    def short(self) -> str:
        """"paper, german_high": the vehicle and scenario, or the title without labels."""
        if "vehicle" in self.labels and "scenario" in self.labels:
            return f"{self.labels['vehicle']}, {self.labels['scenario']}"
        return self.title


@dataclass(frozen=True)
class VehicleStudy:
    """What the study found for one vehicle beyond its headline runs (cosim.study.drivers.compare)."""
    vehicle: object                      # compare.VehicleSpec
    line_speed_kmh: float
    design: object                       # design.ControllerDesign
    actuator: object                     # controller.ActuatorSpec of the headline
    bandwidth: tuple = ()                # robustness.ConditionResult per bandwidth
    robustness: tuple = ()               # robustness.RobustnessSummary per scenario and actuator
    conditions: tuple = ()               # robustness.ConditionResult per condition


# --- numbers as text ------------------------------------------------------------------------

def _pct(x) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.1f}"


def _err(x) -> str:
    return "n/a" if x is None else f"{x:.2f}"


def _figure_name(report: ScenarioReport, figure_id: str) -> str:
    """"y_c RMS (Table 3)" for "y_c.rms"."""
    symbol, stat = figure_id.split(".")
    return f"{symbol} {dict(STATISTICS)[stat]} (Table {report.main_table[symbol].table})"


def _figure_list(report: ScenarioReport, ids) -> str:
    return "; ".join(f"{_figure_name(report, f)} {report.figure(f):.1f} %" for f in ids)


def _sperling_words(wz: float) -> str:
    return (f"ride comfort {point_scale_reading(wz, SPERLING_RIDE_COMFORT)}; "
            f"ride quality {point_scale_reading(wz, SPERLING_RIDE_QUALITY)}")


def verdict_text(report: ScenarioReport) -> str:
    """The verdict of one pair in plain words, with numbers: how many figures reach the 60 %,
    the smaller of the two groups by name, a sentence for every figure where the active
    suspension is worse, the comfort at the centre of gravity and the actuator effort."""
    if not report.main_table:
        return "No verdict: the runs have no common samples to compare."
    v = report.verdict
    ids = v.reached + v.not_reached
    lo, hi = min(ids, key=report.figure), max(ids, key=report.figure)
    count = {0: "none", len(ids): f"all {len(ids)}"}.get(len(v.reached), f"{len(v.reached)}")
    words = [f"Of the {len(ids)} figures of Tables 3-8, {count} reach the paper's claimed "
             f"{v.threshold_pct:g} % improvement; they range from {report.figure(lo):.1f} % for "
             f"{_figure_name(report, lo)} to {report.figure(hi):.1f} % for {_figure_name(report, hi)}."]
    if v.reached and v.not_reached:
        if len(v.reached) <= len(v.not_reached):
            words.append(f"Reaching {v.threshold_pct:g} %: {_figure_list(report, v.reached)}.")
        else:
            words.append(f"Not reaching it: {_figure_list(report, v.not_reached)}.")
    if v.worse:
        words.append(f"The active suspension is worse than the passive one in: {_figure_list(report, v.worse)}: "
                     "a negative improvement is that much more motion with the controller than without it.")
    words.append("The paper's claim " + ("holds" if v.claim_holds else "does not hold") + " for this pair of runs.")
    cg = report.comfort[0] if report.comfort else None
    if cg is not None and cg.passive.sperling_wz is not None and cg.active.sperling_wz is not None:
        words.append(f"Sperling's Wz at the centre of gravity goes from {cg.passive.sperling_wz:.2f} to "
                     f"{cg.active.sperling_wz:.2f} ({_sperling_words(cg.active.sperling_wz)}).")
    if report.effort:
        e = report.effort
        power = max(e[b].peak_power_delivered_w for b in BOGIES)
        unit, factor = _power_unit(power)
        words.append(f"The actuators need up to {sig(max(e[b].peak_force_n for b in BOGIES) / 1e3, 3)} kN and "
                     f"deliver at most {sig(power * factor, 3)} {unit}.")
    if report.partial:
        words.append("These numbers come from a partial run (see the header) and cover only the part "
                     "both runs recorded.")
    return " ".join(words)


def main_table_text(report: ScenarioReport) -> str:
    """One pair's Tables 3-8 (in mm, mrad, m/s², mrad/s²) and the count of figures reaching
    60 %, as fixed-width text."""
    head = (f"{'quantity':<10} {'unit':<8} {'ptp passive':>12} {'ptp active':>12} {'impr %':>7} "
            f"{'rms passive':>12} {'rms active':>12} {'impr %':>7}")
    lines = [report.title, head, "-" * len(head)]
    for symbol, r in report.main_table.items():
        lines.append(f"{symbol:<10} {display(r.unit)[0]:<8} {shown(r.ptp_passive, r.unit, 5):>12} "
                     f"{shown(r.ptp_active, r.unit, 5):>12} {_pct(r.ptp_improvement_pct):>7} "
                     f"{shown(r.rms_passive, r.unit, 5):>12} {shown(r.rms_active, r.unit, 5):>12} "
                     f"{_pct(r.rms_improvement_pct):>7}")
    v = report.verdict
    lines.append(f"reach {v.threshold_pct:g} %: {len(v.reached)} of {len(v.reached) + len(v.not_reached)}"
                 + (f" ({', '.join(v.reached)})" if v.reached else ""))
    lines += [f"note: {n}" for n in report.partial + report.notes]
    return "\n".join(lines)


# --- the sections ---------------------------------------------------------------------------

def _claim_words(holds: bool) -> str:
    return "**holds**" if holds else "does not hold"


def _stability_words(s) -> str:
    """" critical speed 419 km/h passive (margin 1.40), ..." of one vehicle's stability record."""
    words = []
    for loop in s.loops:
        if loop.critical_speed_kmh is None:
            words.append(f"{loop.loop}: no critical speed below {s.search_top_kmh:.0f} km/h")
        else:
            words.append(f"{loop.loop}: critical speed {loop.critical_speed_kmh:.0f} km/h, margin {loop.margin:.2f}"
                         + ("" if loop.margin >= s.required_margin else f" (**under {s.required_margin:g}**)"))
    return "; ".join(words)


def _summary_md(groups, vehicles, stabilities=()) -> list[str]:
    """One screen: per vehicle the verdict over the conditions, the margin to its critical
    speeds and the headline numbers."""
    lines = ["## Summary", ""]
    stability = {s.vehicle: s for s in stabilities}
    by_vehicle: dict[str, list] = {}
    for runs, reports in groups:
        by_vehicle.setdefault(runs.labels.get("vehicle", runs.title), []).append((runs, reports))
    studies = {v.vehicle.label: v for v in vehicles}
    for vehicle, items in by_vehicle.items():
        v = studies.get(vehicle)
        speed = f" at {v.line_speed_kmh:g} km/h" if v is not None else ""
        verdicts = []
        for s in (v.robustness if v is not None else ()):
            if not s.figures:
                verdicts.append(f"{s.actuator.name} actuator on {s.scenario}: every run failed")
                continue
            weakest = min(s.figures, key=lambda f: s.figures[f].worst_pct)
            verdicts.append(f"{s.actuator.name} actuator on {s.scenario}: the claim {_claim_words(s.claim_holds)} "
                            f"over {s.conditions - s.failed} conditions, seeds × speeds (weakest worst case {weakest} "
                            f"{s.figures[weakest].worst_pct:.1f} %)")
        lines += [f"**{vehicle}**{speed}: " + ("; ".join(verdicts) + "." if verdicts else
                                                "no robustness study run; the headline pairs below are one seed."), ""]
        if vehicle in stability:
            lines += [f"Stability (section Stability): {_stability_words(stability[vehicle])}.", ""]
        lines += ["| scenario | actuator | figures ≥ 60 % | smallest figure | a_y_c RMS improvement "
                  "| Wz floor centre, passive → active | peak force [kN] |", "|---|---|---:|---|---:|---|---:|"]
        for runs, reports in items:
            scenario = runs.labels.get("scenario", runs.title)
            for name, r in reports.items():
                if not r.main_table:
                    lines.append(f"| {scenario} | {name} | – | – | – | – | – |")
                    continue
                lo = min(FIGURE_IDS, key=r.figure)
                floor = next((c for c in r.comfort if c.name == "floor, centre"), r.comfort[0] if r.comfort else None)
                wz = ("n/a" if floor is None or floor.active.sperling_wz is None else
                      f"{floor.passive.sperling_wz:.2f} → {floor.active.sperling_wz:.2f}")
                force = max(r.effort[b].peak_force_n for b in BOGIES) if r.effort else None
                lines.append(f"| {scenario} | {name} | {len(r.verdict.reached)} of 12 | {lo} {r.figure(lo):.1f} % "
                             f"| {r.figure('a_y_c.rms'):.1f} % | {wz} | {shown(force, 'N', 3)} |")
        lines.append("")
    worse = sorted({(runs.short, name, f) for runs, reports in groups for name, r in reports.items()
                    for f in r.verdict.worse})
    if worse:
        lines += [f"Negative improvements (the active suspension moves the car body more than the passive one) "
                  f"in {len(worse)} headline figure(s): "
                  + "; ".join(f"{where}, {name}: {f}" for where, name, f in worse[:8])
                  + ("; …" if len(worse) > 8 else "") + ".", ""]
    lines += ["Improvement % = (passive − active) / passive × 100, the paper's formula: positive means the "
              "active suspension does better, negative that it does worse. The claim holds only if every one of "
              "the twelve figures reaches 60 % in the worst case over the seeds and speeds; one seed at one speed "
              "is an anecdote.", ""]
    return lines


def _partial_md(partial: dict | None) -> list[str]:
    """The mark of a study stopped part-way, above its verdict: what ran, what did not."""
    if not partial:
        return []
    lines = [f"**PARTIAL REPORT: the study was stopped by {partial['stopped_by']}.** Headline pairs complete: "
             f"{partial['headline_pairs']}; error estimate, bandwidth and robustness tasks finished: "
             f"{partial['study_tasks']}. The verdict below covers only what ran; a section whose study did not run "
             "is left out. Not run:", ""]
    return lines + [f"- {m}" for m in partial["missing"] or ["nothing (the stop came as the last task finished)"]] + [""]


def _stability_md(stabilities) -> list[str]:
    """The section "Stability": per vehicle the linear critical speeds, passive and active, and
    the margin over the run's speed (report_model.vehicle_stability; docs/stability.md)."""
    if not stabilities:
        return []
    lines = ["", "## Stability", "",
             "Linear critical speeds (eigenvalues of the vehicle, and of the vehicle with each active run's controller "
             "and actuator lag closed around it, gains as run) and the margin over the run's speed; EN 14363 asks "
             f"for {stabilities[0].required_margin:g}. The map over conicity and creep: "
             "`cosim stability`.", "",
             "| vehicle | speed [km/h] | loop | critical speed [km/h] | margin | mode that goes unstable "
             "| least damping ratio at the speed | its mode |",
             "|---|---:|---|---:|---:|---|---:|---|"]
    for s in stabilities:
        for loop in s.loops:
            critical = (f"> {s.search_top_kmh:.0f}" if loop.critical_speed_kmh is None
                        else f"{loop.critical_speed_kmh:.1f}")
            margin = (f"> {s.search_top_kmh / s.speed_kmh:.2f}" if loop.margin is None else
                      f"{loop.margin:.2f}" + ("" if loop.margin >= s.required_margin else " **(under the margin)**"))
            unstable = ("–" if loop.unstable_motion is None
                        else f"{loop.unstable_motion}, {loop.unstable_frequency_hz:.2f} Hz")
            lines.append(f"| {s.vehicle} | {s.speed_kmh:.0f} | {loop.loop} | {critical} | {margin} | {unstable} "
                         f"| {loop.damping_ratio:.3f} | {loop.least_damped_motion}, "
                         f"{loop.least_damped_frequency_hz:.2f} Hz |")
    lines += [""] + [f"- **{s.vehicle}**: {s.statement}" for s in stabilities if s.statement]
    return lines


def _definitions_md(groups) -> list[str]:
    """How to read the numbers, once: symbols, statistics, units, comfort scales, the start
    from rest, the paper's input and the paper's published values."""
    lines = ["## How to read this report", "",
             "| symbol | what | unit shown | the paper's |", "|---|---|---|---|"]
    for q in QUANTITIES:
        lines.append(f"| {q.symbol} | {q.description} | {display(q.unit)[0]} | Table {q.table}, Figure {q.figure} |")
    sperling = "; ".join(f"{v:g} {w}" for v, w in SPERLING_RIDE_COMFORT)
    quality = "; ".join(f"{v:g} {w}" for v, w in SPERLING_RIDE_QUALITY)
    n_mv = "; ".join(f"< {u:g} {w}" if math.isfinite(u) else f"above: {w}" for u, w in EN12299_COMFORT_SCALE)
    cc = "; ".join(f"< {u:g} m/s² {w}" if math.isfinite(u) else f"above: {w}"
                   for u, w in EN12299_CONTINUOUS_COMFORT_SCALE)
    lines += ["",
              "- **ptp**: peak-to-peak, max − min; **RMS** about zero; both over the whole record, as the paper's.",
              "- **error (pp)**: how far an improvement moves when the pair is run again at half the step (the "
              "co-simulation's error estimate), in percentage points.",
              "- **Units**: displacements in mm, angles in mrad, accelerations in m/s² and mrad/s², forces in kN, "
              "powers in W (kW where a table's peak reaches 1 kW), in the tables and the plots; summary.json "
              "holds SI values at full precision.",
              f"- **Sperling's Wz** (lateral), ride comfort: {sperling}. Ride quality of the vehicle: {quality}. "
              "Wz depends on the record length: compare passive with active of one run only.",
              f"- **EN 12299**: continuous comfort Cc_y: {cc}. Comfort index N_MV: {n_mv}. Only the lateral term "
              "of N_MV is computed (6·a_YP95): a lower bound of N_MV, indicative on a 10 s record (EN 12299 "
              "takes 60 blocks of 5 s; a 10 s record has two).",
              f"- **Start from rest**: every run starts with the vehicle at rest and centred, while the track "
              f"already has its offset at t = 0; the first fraction of a second is that start's transient (the "
              f"spike at t = 0 in Figures 13-15). The figures keep it, as the paper's 10 s runs do; under each "
              f"main table the report says how far the figures move when the first {START_WINDOW_S:g} s are left "
              "out.",
              "- **The paper's input** (scenarios paper_bounded and paper_verification): Simulink's Uniform "
              "Random Number block holds each sample over its sample time; here the samples (one per 8.33 m, the "
              "block's default 0.1 s at 300 km/h) are joined by a shape-preserving cubic (PCHIP) along the track. "
              "A held input is a staircase whose rate, which the vehicle's primary suspension sees, is zero between "
              "steps and a Dirac impulse at each step: it cannot be fed as the plant's rate inputs, and it would "
              "put far more energy above a few Hz into the car body's accelerations than the interpolated track. "
              "No held-input run is made (railcosim's track documentation, section 4).",
              "- **The paper's published values** of Tables 3-8 are not shown beside ours: the project's copy of "
              "the paper (sections 3.2-3.3) gives the tables' layout and its claims only (every figure improves, "
              "\"more than 60 % improvement\" in the abstract), not their numbers.", ""]
    return lines


def _controller_text(c: dict | None) -> str:
    if c is None:
        return "not recorded"
    if c["law"] == "passive":
        return "passive (F = 0)"
    actuator = "no lag" if c["tau_s"] == 0 else f"lag τ = {c['tau_s'] * 1e3:.3g} ms"
    limit = "no force limit" if c["F_max_n"] is None else f"F_max = {sig(c['F_max_n'] / 1e3, 4)} kN"
    hp = "" if c["highpass_hz"] == 0 else f", high-pass {c['highpass_hz']:g} Hz"
    return (f"{c['law']}: C_front = {sig(c['C_front_nspm'])} N·s/m, C_rear = {sig(c['C_rear_nspm'])} N·s/m, "
            f"alpha = {c['alpha']:g}, {actuator}, {limit}{hp}")


def _track_text(d: dict) -> str:
    t = d["track"]
    if t is None:
        return "not recorded"
    extra = "".join(f", {k} = {_value_text(v)}" for k, v in t["other"].items())
    return f"{t['source']}, seed {t['seed']}{extra}"


def _speed_text(d: dict) -> str:
    if d["speed_mps"] is None:
        return "not recorded"
    text = f"{d['speed_mps'] * KMH_PER_MPS:.4g} km/h ({d['speed_mps']:.4g} m/s)"
    if d["track_speed_mps"] is not None and abs(d["track_speed_mps"] - d["speed_mps"]) > 1e-9:
        text += f"; **track V = {d['track_speed_mps']:.4g} m/s differs**"
    return text


def _value_text(v) -> str:
    """A configuration value for reading: floats to 4 significant digits, containers flat."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        return sig(v, 4)
    if isinstance(v, dict):
        return ", ".join(f"{k} = {_value_text(x)}" for k, x in v.items()) or "none"
    if isinstance(v, (list, tuple)):
        return ", ".join(_value_text(x) for x in v) or "none"
    return str(v)


def _runs_md(groups, config: dict) -> list[str]:
    lines = ["## What was run", ""]
    if config.get("fmus"):   # the FMU flavour of the co-simulated runs (cosim.study.drivers.flavours.fmu_flavours)
        lines += [f"The co-simulated runs ran the **{config['fmus']}** FMUs of `{config.get('ssp')}`.", ""]
    lines += ["| scenario | track |", "|---|---|"]
    scenarios = dict.fromkeys(runs.labels.get("scenario") for runs, _ in groups)
    lines += [f"| {s} | {SCENARIOS[s]} |" for s in scenarios if s in SCENARIOS]
    lines += ["", "| vehicle, scenario | run | simulation | status | vehicle preset | speed | step [ms] | stop [s] "
              "| controller | track |", "|---|---|---|---|---|---|---:|---:|---|---|"]
    for runs, reports in groups:
        described = [("passive", run_description(runs.passive))]
        described += [(name, r.runs["active"]) for name, r in reports.items()]
        for label, d in described:
            status = d["status"] if d["status"] == "complete" else f"**{d['status'].upper()}**"
            overrides = "".join(f", {k} = {_value_text(v)}" for k, v in d["plant_overrides"].items())
            lines.append(f"| {runs.short} | {label} | {d['simulation']} | {status} "
                         f"| {d['vehicle_preset'] or 'not recorded'}{overrides} | {_speed_text(d)} "
                         f"| {sig(d['step_size_s'] * 1e3, 4)} | {d['stop_time_s']} | {_controller_text(d['controller'])} "
                         f"| {_track_text(d)} |")
    if config:
        lines += ["", "Run configuration:", ""]
        lines += [f"- {k}: {_value_text(v)}" for k, v in config.items()]
    partial = [(runs.short, note) for runs, reports in groups for r in reports.values() for note in r.partial]
    if partial:
        lines += ["", "**PARTIAL RUN: some runs did not finish; their numbers cover only what was "
                  "recorded.**", ""]
        lines += [f"- {title}: {note}" for title, note in dict.fromkeys(partial)]
    return lines


def _design_md(groups, vehicles) -> list[str]:
    """The controller each vehicle ran: the rule's gains and the sway mode they give."""
    summaries = {(runs.labels.get("vehicle", runs.title), name): r.controller
                 for runs, reports in groups for name, r in reports.items() if r.controller is not None}
    if not summaries:
        return []
    lines = ["", "## Controller and actuator", ""]
    for v in vehicles:
        d = v.design
        lines.append(f"- {v.vehicle.label}: the design rule (a damping ratio of 1/√2 for the car body's sway "
                     f"mode) gives the skyhook coefficient "
                     f"c_sky = {sig(d.skyhook_n_s_per_m)} N·s/m per bogie, i.e. the paper's law with C = "
                     f"{sig(d.C_n_s_per_m)} N·s/m and alpha = {d.alpha:g}: it takes the car body's sway mode "
                     f"(undamped natural frequency {d.passive.frequency_hz:.3f} Hz without control) from a damping "
                     f"ratio of {d.passive.damping_ratio:.3f} to {d.active.damping_ratio:.3f} (target "
                     f"{d.target_damping_ratio:.3f}) with an ideal actuator.")
    if vehicles:
        a = vehicles[0].actuator
        lines.append(f"- The headline actuator, \"{a.name}\": force limit {sig(a.force_limit_n / 1e3, 4)} kN, "
                     f"bandwidth {a.bandwidth_hz:g} Hz (first-order lag, τ = {a.tau_s * 1e3:.3g} ms), as railcosim's "
                     "controller documentation sources it. An ideal actuator (no limit, no lag) runs beside it.")
    lines += ["", "Per active run: the equivalent skyhook coefficient (the law's coefficient of the body velocity) "
              "and the car body's sway mode in the closed loop, actuator lag included (no saturation: the linear "
              "loop). Its frequency is the closed loop's undamped natural frequency, which the controller and the "
              "lag move away from the passive vehicle's.", "",
              "| vehicle | run | law | C front / rear [N·s/m] | alpha | skyhook front / rear [N·s/m] "
              "| force limit [kN] | bandwidth [Hz] | sway mode ζ passive → active "
              "| sway mode, closed loop: undamped f [Hz] |",
              "|---|---|---|---|---:|---|---:|---:|---|---:|"]
    for (vehicle, name), c in summaries.items():
        zeta = ("n/a" if c.sway_damping_ratio is None
                else f"{c.passive_sway_damping_ratio:.3f} → {c.sway_damping_ratio:.3f}")
        lines.append(f"| {vehicle} | {name} | {c.law} | {sig(c.C_front_n_s_per_m)} / {sig(c.C_rear_n_s_per_m)} "
                     f"| {c.alpha:g} | {sig(c.skyhook_front_n_s_per_m)} / {sig(c.skyhook_rear_n_s_per_m)} "
                     f"| {'none' if c.force_limit_n is None else sig(c.force_limit_n / 1e3, 4)} "
                     f"| {'ideal' if c.bandwidth_hz is None else f'{c.bandwidth_hz:.3g}'} | {zeta} "
                     f"| {'n/a' if c.sway_frequency_hz is None else f'{c.sway_frequency_hz:.3f}'} |")
    return lines


def _main_table_md(r: ScenarioReport) -> list[str]:
    lines = ["| quantity | unit | ptp passive | ptp active | ptp improvement % | ptp error (pp) "
             "| rms passive | rms active | rms improvement % | rms error (pp) |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for symbol, row in r.main_table.items():
        u = row.unit
        lines.append(f"| {symbol} ({row.description}, Table {row.table}) | {display(u)[0]} "
                     f"| {shown(row.ptp_passive, u, 5)} | {shown(row.ptp_active, u, 5)} | {_pct(row.ptp_improvement_pct)} "
                     f"| {_err(row.ptp_error_pp)} | {shown(row.rms_passive, u, 5)} | {shown(row.rms_active, u, 5)} "
                     f"| {_pct(row.rms_improvement_pct)} | {_err(row.rms_error_pp)} |")
    return lines


def _start_md(r: ScenarioReport) -> list[str]:
    """One sentence on the start from rest: the track at t = 0 and how far the window moves the figures."""
    start = r.start
    if start is None:
        return []
    at_zero = []
    if start.track_y_a_m is not None:
        at_zero.append(f"y_a = {shown(start.track_y_a_m, 'm', 3)} mm")
    if start.track_theta_cl_rad is not None:
        at_zero.append(f"θ_cl = {shown(start.track_theta_cl_rad, 'rad', 3)} mrad")
    words = (f"Start from rest: the track under wheelset 1 starts at {' and '.join(at_zero)}. " if at_zero else
             "Start from rest: ")
    move = start.largest_move(r.figures())
    if move is not None:
        f, pp = move
        crossing = [g for g, after in start.figures_after_window.items()
                    if (r.figure(g) >= IMPROVEMENT_CLAIM_PCT) != (after >= IMPROVEMENT_CLAIM_PCT)]
        words += (f"Leaving out the first {start.window_s:g} s moves the figures by at most {pp:.1f} pp "
                  f"({f}: {r.figure(f):.1f} % → {start.figures_after_window[f]:.1f} %); "
                  + (f"it takes {', '.join(crossing)} across {IMPROVEMENT_CLAIM_PCT:g} %." if crossing
                     else f"no figure crosses {IMPROVEMENT_CLAIM_PCT:g} % with it."))
    return [words, ""]


def _power_unit(peak_w: float) -> tuple[str, float]:
    """("kW", 1e-3) from a peak of 1 kW, else ("W", 1): powers read without leading zeros."""
    return ("kW", 1e-3) if abs(peak_w) >= 1e3 else ("W", 1.0)


def _effort_md(reports: dict[str, ScenarioReport]) -> list[str]:
    unit, factor = _power_unit(max(r.effort[b].peak_abs_power_w for r in reports.values() for b in BOGIES))
    lines = [f"| actuator | bogie | peak force [kN] | RMS force [kN] | peak power, either way [{unit}] "
             f"| peak delivered [{unit}] | mean delivered [{unit}] | mean absorbed [{unit}] "
             f"| net mean delivered [{unit}] | time at the force limit [%] |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, r in reports.items():
        for b in BOGIES:
            e = r.effort[b]
            saturated = "no limit" if e.saturated_fraction is None else f"{100 * e.saturated_fraction:.1f}"
            powers = [sig(x * factor) for x in (e.peak_abs_power_w, e.peak_power_delivered_w, e.mean_power_delivered_w,
                                                e.mean_power_absorbed_w, e.net_mean_power_delivered_w)]
            lines.append(f"| {name} | {b} | {shown(e.peak_force_n, 'N')} | {shown(e.rms_force_n, 'N')} | "
                         + " | ".join(powers) + f" | {saturated} |")
    return lines


def _stroke_md(reports: dict[str, ScenarioReport]) -> list[str]:
    names = list(reports)
    head = "| bogie | statistic | passive [mm] | " + " | ".join(f"{n} [mm] | {n}: improvement %" for n in names) + " |"
    lines = [head, "|---|---|---:|" + "---:|---:|" * len(names)]
    first = reports[names[0]]
    more = []
    for b in BOGIES:
        for key, label in (("peak_stroke_m", "peak"), ("rms_stroke_m", "RMS")):
            cells = [shown(getattr(first.stroke["passive"][b], key), "m")]
            for n in names:
                improvement = reports[n].stroke_improvement_pct[b][key]
                cells += [shown(getattr(reports[n].stroke["active"][b], key), "m"), _pct(improvement)]
                if improvement is not None and improvement < 0:
                    more.append(f"{n}, {b} {label} {-improvement:.1f} %")
            lines.append(f"| {b} | {label} | " + " | ".join(cells) + " |")
    if more:
        lines += ["", "A negative improvement here is more stroke with the controller than without it: "
                  + "; ".join(more) + " more (what the lateral bump stops must clear)."]
    return lines


_COMFORT_ROWS = (
    ("sperling_wz", "Sperling Wz, 0.5-30 Hz", "-"),
    ("a_wd_rms_mps2", "Wd-weighted RMS, whole record", "m/s²"),
    ("cc_y_max_mps2", "Cc_y, max of the 5 s running RMS", "m/s²"),
    ("a_yp95_mps2", "a_YP95, 95th percentile of 5 s blocks", "m/s²"),
    ("n_mv_lateral_only", "6 a_YP95, the lateral term of N_MV only", "-"),
)


def _comfort_reading(key: str, x: float | None) -> str:
    """The scale's word for a comfort value (Wz, Cc_y, the N_MV lower bound), or "" for none."""
    if x is None:
        return ""
    if key == "sperling_wz":
        return point_scale_reading(x, SPERLING_RIDE_COMFORT)
    if key == "cc_y_max_mps2":
        return band_scale_reading(x, EN12299_CONTINUOUS_COMFORT_SCALE)
    if key == "n_mv_lateral_only":
        return f"at least {band_scale_reading(x, EN12299_COMFORT_SCALE)}"
    return ""


def _comfort_md(reports: dict[str, ScenarioReport]) -> list[str]:
    names = list(reports)
    first = reports[names[0]]
    lines = ["| point | measure | unit | passive | " + " | ".join(f"{n} | {n}: improvement %" for n in names)
             + " | on the scale: passive → " + names[0] + " |",
             "|---|---|---|---:|" + "---:|---:|" * len(names) + "---|"]
    worse = []
    for i, point in enumerate(first.comfort):
        where = f"{point.name} (x = {point.x_m:+.2f} m, z = {point.z_m:+.3f} m{', with −g·θ' if point.gravity else ''})"
        for key, label, unit in _COMFORT_ROWS:
            fmt = (lambda x: "n/a" if x is None else f"{x:.3f}")
            cells = [fmt(getattr(point.passive, key))]
            for n in names:
                other = reports[n].comfort[i]
                improvement = other.improvement_pct[key] if key in COMFORT_IMPROVEMENT_KEYS else None
                cells += [fmt(getattr(other.active, key)), "–" if key not in COMFORT_IMPROVEMENT_KEYS else _pct(improvement)]
                if improvement is not None and improvement < 0:
                    worse.append(f"{n}, {point.name}, {label.split(',')[0]} {improvement:.1f} %")
            scale = ""
            if _comfort_reading(key, getattr(point.passive, key)):
                scale = (f"{_comfort_reading(key, getattr(point.passive, key))} → "
                         f"{_comfort_reading(key, getattr(reports[names[0]].comfort[i].active, key))}")
            lines.append(f"| {where} | {label} | {unit} | " + " | ".join(cells) + f" | {scale} |")
            where = ""
    blocks = first.comfort[0].passive.block_rms_mps2 if first.comfort else None
    lines += ["", f"Sampled at {first.sample_rate_hz:g} Hz; causal Wd filter; "
              f"{'no' if blocks is None else len(blocks)} complete 5 s block(s) (EN 12299 takes 60). "
              "Wz has no improvement %: it grows as amplitude^0.3. The floor points read what a floor "
              "accelerometer reads, including −g·θ_c. Scales: How to read this report."]
    if worse:
        lines += ["", "Comfort worse with the controller (negative improvement): " + "; ".join(worse) + "."]
    return lines


def _scenario_md(runs: ScenarioRuns, reports: dict[str, ScenarioReport], plot_files: dict[str, str]) -> list[str]:
    first = next(iter(reports.values()))
    lines = ["", f"## {runs.short}", ""]
    scenario = runs.labels.get("scenario")
    if scenario in SCENARIOS:
        lines += [f"Track: {SCENARIOS[scenario]}.", ""]
    if first.span_s is not None:
        lines += [f"{first.samples} samples, t = {first.span_s[0]:g} to {first.span_s[1]:g} s.", ""]
    notes = list(dict.fromkeys(n for r in reports.values() for n in r.partial + r.notes))
    lines += [f"- {n}" for n in notes] + ([""] if notes else [])
    for name, r in reports.items():
        heading = "" if list(reports) == ["active"] else f", {name}"
        if r.main_table:
            lines += [f"### Car body response{heading} (the paper's Tables 3-8)", ""] + _main_table_md(r) + [""]
            lines += _start_md(r)
        lines += [f"### Verdict{heading}", "", verdict_text(r), ""]
    with_tables = {n: r for n, r in reports.items() if r.main_table}
    if with_tables:
        lines += ["### Actuator effort (active runs)", ""] + _effort_md(with_tables)
        lines += ["", "Power delivered by an actuator is −F·v_stroke; \"mean delivered\" and \"mean absorbed\" are "
                  "the time averages of its positive and negative parts.", ""]
        lines += ["### Secondary suspension stroke", ""] + _stroke_md(with_tables) + [""]
        lines += ["### Ride comfort: centre of gravity and floor", ""] + _comfort_md(with_tables) + [""]
    if plot_files:
        lines += ["### Plots", ""]
        lines += [f"![{what}]({name})" for what, name in plot_files.items()]
        lines.append("")
    return lines


def _negative_cells(rows: dict[str, dict[str, float]]) -> list[str]:
    """"<where>: <figure> -10.2 %" for every negative improvement of a study table."""
    return [f"{where}: {f} {v:.1f} %" for where, figures in rows.items() for f, v in figures.items()
            if v is not None and v < 0]


#: How the report names the engine of the many-run studies (CompareOptions.engine).
MANY_RUN_ENGINE_TEXT = {"cosim": "co-simulation of the study's FMUs", "reference": "monolithic reference engine"}


def _bandwidth_md(v, plot_names: dict[str, str], engine: str) -> list[str]:
    lines = []
    for scenario in dict.fromkeys(r.scenario for r in v.bandwidth):
        rows = sorted((r for r in v.bandwidth if r.scenario == scenario),
                      key=lambda r: r.actuator.bandwidth_hz)
        if not rows:
            continue
        seed, speed = rows[0].seed, rows[0].speed_kmh
        lines += ["", f"## Actuator bandwidth: {v.vehicle.label}, {scenario}", "",
                  f"Seed {seed}, {speed:g} km/h, the active run with a force limit of "
                  f"{sig(v.actuator.force_limit_n / 1e3, 4)} kN and a first-order lag of the given bandwidth "
                  f"({engine}). Improvement %:", "",
                  "| bandwidth [Hz] | τ [ms] | " + " | ".join(FIGURE_IDS) + " | peak force [kN] | status |",
                  "|---:|---:|" + "---:|" * len(FIGURE_IDS) + "---:|---|"]
        named = {}
        for r in rows:
            bw = "ideal" if math.isinf(r.actuator.bandwidth_hz) else f"{r.actuator.bandwidth_hz:g}"
            tau = "0" if math.isinf(r.actuator.bandwidth_hz) else f"{r.actuator.tau_s * 1e3:.3g}"
            cells = [_pct(r.figures.get(f)) for f in FIGURE_IDS]
            lines.append(f"| {bw} | {tau} | " + " | ".join(cells) + f" | {shown(r.peak_force_n, 'N', 3)} | {r.status} |")
            named[f"{bw} Hz" if bw != "ideal" else "ideal"] = r.figures
        negative = _negative_cells(named)
        if negative:
            lines += ["", "Where an improvement is negative, the active suspension with that slow an actuator moves "
                      "the car body more than the passive one: its lag turns the skyhook force against the motion "
                      "it should damp. " + "; ".join(negative) + "."]
        if scenario in plot_names:
            lines += ["", f"![Improvement against actuator bandwidth, {v.vehicle.label}]({plot_names[scenario]})"]
    return lines


def _robustness_md(v, plot_names: dict[str, str], engine: str) -> list[str]:
    lines = []
    for scenario in dict.fromkeys(s.scenario for s in v.robustness):
        summaries = [s for s in v.robustness if s.scenario == scenario]
        s0 = summaries[0]
        lines += ["", f"## Robustness: {v.vehicle.label}, {scenario}", "",
                  f"Seeds {', '.join(str(x) for x in s0.seeds)} at {', '.join(f'{x:g}' for x in s0.speeds_kmh)} km/h "
                  f"(line speed {v.line_speed_kmh:g} km/h): {s0.conditions} conditions per actuator, {engine}. "
                  "Improvement % over the conditions; the claim holds only where the worst case "
                  f"reaches {IMPROVEMENT_CLAIM_PCT:g} %.", ""]
        for s in summaries:
            lines += [f"**{s.actuator.name}**: all twelve figures reach {s.threshold_pct:g} % in "
                      f"{s.conditions_meeting_claim} of {s.conditions - s.failed} conditions"
                      + (f" ({s.failed} failed runs left out)" if s.failed else "")
                      + f"; the claim {_claim_words(s.claim_holds)} in the worst case.", ""]
            if not s.figures:
                continue
            lines += ["| figure | mean % | worst % | worst at (seed, speed) | best % | worst ≥ 60 % |",
                      "|---|---:|---:|---|---:|---|"]
            for f in FIGURE_IDS:
                spread = s.figures[f]
                lines.append(f"| {f} | {spread.mean_pct:.1f} | {spread.worst_pct:.1f} | seed {spread.worst_seed}, "
                             f"{spread.worst_speed_kmh:g} km/h | {spread.best_pct:.1f} "
                             f"| {'yes' if spread.worst_pct >= s.threshold_pct else 'no'} |")
            negative = [f for f in FIGURE_IDS if s.figures[f].worst_pct < 0]
            if negative:
                lines += ["", "In its worst case the active suspension is worse than the passive one in "
                          + "; ".join(f"{f} ({s.figures[f].worst_pct:.1f} % at seed {s.figures[f].worst_seed}, "
                                      f"{s.figures[f].worst_speed_kmh:g} km/h)" for f in negative) + "."]
            lines.append("")
        if scenario in plot_names:
            lines += [f"![Improvement over seeds and speeds, {v.vehicle.label}]({plot_names[scenario]})"]
    return lines


# --- files ----------------------------------------------------------------------------------

SLUG_MAX_CHARS = 40


def _slug(title: str) -> str:
    """A file-name stem from a title: "German high, seed 1" -> "german_high_seed_1"
    (lower case, other characters as "_", at most SLUG_MAX_CHARS, cut at a "_")."""
    slug = re.sub(r"[^a-z0-9]+", "_", title.lower()).strip("_") or "scenario"
    if len(slug) > SLUG_MAX_CHARS:
        cut = slug[:SLUG_MAX_CHARS + 1].rsplit("_", 1)[0]
        slug = cut if len(cut) >= SLUG_MAX_CHARS // 2 else slug[:SLUG_MAX_CHARS]
    return slug


def _folder_of(runs: ScenarioRuns) -> str:
    """"<vehicle>/<scenario>" from the labels; the title's slug without them."""
    if "vehicle" in runs.labels and "scenario" in runs.labels:
        return f"{_slug(runs.labels['vehicle'])}/{_slug(runs.labels['scenario'])}"
    return _slug(runs.title)


def _unique(names: list[str]) -> list[str]:
    """The names, a repeated one with "_2", "_3", ..."""
    out: list[str] = []
    for name in names:
        k = 1
        while (name if k == 1 else f"{name}_{k}") in out:
            k += 1
        out.append(name if k == 1 else f"{name}_{k}")
    return out


def _as_runs(item) -> ScenarioRuns:
    """A ScenarioRuns, or a (title, passive, active) triple as one with the actuator "active"."""
    if isinstance(item, ScenarioRuns):
        return item
    title, passive, active = item
    return ScenarioRuns(title, passive, {"active": active})


def _reports(runs: ScenarioRuns) -> dict[str, ScenarioReport]:
    """One ScenarioReport per active run, with its error estimate where one was computed."""
    out = {}
    for name, active in runs.actives.items():
        title = runs.title if list(runs.actives) == ["active"] else f"{runs.title}, {name} actuator"
        labels = runs.labels | {"actuator": name}
        report = scenario_report(runs.passive, active, title, labels)
        if name in runs.half_step_figures:
            report = with_error_estimate(report, runs.half_step_figures[name])
        out[name] = report
    return out


def _floor_centre(run: RunResult, n: int):
    """The lateral acceleration on the floor at the centre [m/s²], or None."""
    p = vehicle_of(run)
    points = comfort_points(p)
    if len(points) < 2 or run.time.size == 0:
        return None
    _, x, z, _ = points[1]
    return comfort_signal(run, n, x, z, True)


class _Writer:
    """Writes the report's files under one folder and remembers each (relative path)."""

    def __init__(self, root: Path):
        self.root, self.written = root, []

    def path(self, relative: str) -> Path:
        path = self.root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        self.written.append(relative)
        return path

    def png(self, relative: str, data: bytes) -> str:
        atomic_write_bytes(self.path(relative), data)
        return relative

    def run(self, relative_stem: str, run: RunResult, csv: str | None) -> dict[str, str]:
        """A run's JSON, and its CSV where ``csv`` asks; {"json": path, "csv": path}."""
        folder, stem = (self.root / relative_stem).parent, Path(relative_stem).name
        folder.mkdir(parents=True, exist_ok=True)
        files = {"json": f"{relative_stem}.json"}
        if csv is None:
            write_run_json(run, folder, stem)
        else:
            write_result(run, folder, stem, csv)
            files["csv"] = f"{relative_stem}{CSV_FORMS[csv]}"
        self.written += list(files.values())
        return files


def _scenario_plots(runs: ScenarioRuns, reports: dict[str, ScenarioReport], where: str, out: _Writer) -> dict[str, str]:
    """Write the plots of one scenario into ``where``; {what it shows: relative path}."""
    files = {}
    passive, actives = runs.passive, runs.actives
    everything = (passive, *actives.values())
    for q in QUANTITIES:
        if any(q.column in r.names for r in everything):
            unit = unit_of(everything, q.column, q.unit)
            files[f"Figure {q.figure}: {q.description} {q.symbol}"] = out.png(
                f"{where}/fig{q.figure}_{q.symbol}.png",
                plots.time_history_png(q.column, unit, f"Figure {q.figure}, {q.description}", runs.short, passive, actives))
    n = next(iter(reports.values())).samples
    if n > 16 and all("plant.a_y_c" in r.names for r in everything):
        signals = {"car body centre of gravity, a_y_c": {"passive": passive.column("plant.a_y_c")[:n]}}
        signals["car body centre of gravity, a_y_c"] |= {name: r.column("plant.a_y_c")[:n] for name, r in actives.items()}
        floor = {"passive": _floor_centre(passive, n)} | {name: _floor_centre(r, n) for name, r in actives.items()}
        if all(a is not None for a in floor.values()):
            signals["floor, centre (with −g·θ_c)"] = floor
        files["PSD of the car body lateral acceleration"] = out.png(
            f"{where}/psd_a_y.png", plots.psd_png(runs.short, signals, next(iter(reports.values())).sample_rate_hz))
    if any("controller.F_front" in r.names for r in actives.values()):
        files["Actuator force"] = out.png(f"{where}/force.png", plots.force_png(runs.short, actives))
    if "track.y_a_1" in passive.names:
        files["Track input"] = out.png(f"{where}/track.png", plots.track_png(runs.short, passive))
    return files


def _vehicle_plots(v, out: _Writer) -> tuple[dict[str, str], dict[str, str]]:
    """Write the bandwidth and robustness plots of one vehicle into its scenario folders;
    ({scenario: relative path}, {scenario: relative path})."""
    bandwidth, robustness = {}, {}
    slug = _slug(v.vehicle.label)
    for scenario in dict.fromkeys(r.scenario for r in v.bandwidth):
        rows = [r for r in v.bandwidth if r.scenario == scenario]
        if any(r.figures for r in rows):
            bandwidth[scenario] = out.png(f"{slug}/{_slug(scenario)}/bandwidth.png", plots.bandwidth_png(
                f"{v.vehicle.label}, {scenario}", rows, FIGURE_IDS, v.actuator.bandwidth_hz, IMPROVEMENT_CLAIM_PCT))
    for scenario in dict.fromkeys(s.scenario for s in v.robustness):
        summaries = [s for s in v.robustness if s.scenario == scenario and s.figures]
        if summaries:
            robustness[scenario] = out.png(f"{slug}/{_slug(scenario)}/robustness.png", plots.robustness_png(
                f"{v.vehicle.label}, {scenario}, {summaries[0].conditions} conditions", summaries, FIGURE_IDS,
                IMPROVEMENT_CLAIM_PCT))
    return bandwidth, robustness


def _vehicle_dict(v, bandwidth_plots: dict, robustness_plots: dict) -> dict:
    from dataclasses import asdict
    return {"vehicle": asdict(v.vehicle), "line_speed_kmh": v.line_speed_kmh, "design": asdict(v.design),
            "actuator": asdict(v.actuator) | {"tau_s": v.actuator.tau_s},
            "bandwidth": [asdict(r) for r in v.bandwidth],
            "robustness": [s.to_dict() for s in v.robustness],
            "conditions": [asdict(r) for r in v.conditions],
            "files": {"bandwidth_plots": bandwidth_plots, "robustness_plots": robustness_plots}}


def _previous_files(folder: Path) -> list[str]:
    """The files (relative paths) the report already in ``folder`` wrote, from its summary.json;
    [] if there is none or it cannot be read."""
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    written = summary.get("written") if isinstance(summary, dict) else None
    return [w for w in written if isinstance(w, str)] if isinstance(written, list) else []


def _remove_stale(folder: Path, previous: list[str], current: list[str]) -> list[str]:
    """Remove the files of the previous report that the new one did not write, and the folders
    left empty; returns what was removed. Only paths inside ``folder`` are touched."""
    root, keep, removed = folder.resolve(), set(current), []
    for relative in previous:
        path = (folder / relative).resolve()
        if relative in keep or root not in path.parents or not path.is_file():
            continue
        path.unlink()
        removed.append(relative)
        for parent in path.parents:
            if parent == root or any(parent.iterdir()):
                break
            parent.rmdir()
    return removed


def write_report(scenarios, folder: Path, config: dict, vehicles=(), csv: str | None = None) -> Path:
    """Write the study's report into `folder`; returns the path of report.md.

    ``scenarios``: ScenarioRuns, or (title, passive run, active run) triples; ``vehicles``:
    VehicleStudy per vehicle (design, bandwidth and robustness studies), may be empty;
    ``csv``: what is kept of each run's values (REPORT_CSV: None, "gz" or "plain").
    Writes `report.md`, `summary.json` (every number, `config`, the package versions and the
    list of files written) and per scenario a folder `<vehicle>/<scenario>` (from its labels;
    the title's slug without them, made unique with "_2", ...) with the plots and
    `passive.json`, `<actuator>.json` (`active.json` for a triple), with `.csv` or `.csv.gz`
    beside each where ``csv`` asks. Files the previous report in `folder` wrote and this one
    does not are removed. Every file is written atomically."""
    import matplotlib
    matplotlib.use("Agg")
    if csv not in REPORT_CSV:
        raise ValueError(f"write_report: csv = {csv!r} is not allowed: must be one of {list(REPORT_CSV)}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    previous = _previous_files(folder)
    out = _Writer(folder)
    groups = [(runs, _reports(runs)) for runs in (_as_runs(s) for s in scenarios)]
    wheres = _unique([_folder_of(runs) for runs, _ in groups])
    entries, sections = [], []
    for where, (runs, reports) in zip(wheres, groups):
        stems = {"passive": "passive"} | {name: "active" if name == "active" else _slug(name) for name in runs.actives}
        written = {label: out.run(f"{where}/{stems[label]}", run, csv)
                   for label, run in (("passive", runs.passive), *runs.actives.items())}
        plot_files = _scenario_plots(runs, reports, where, out)
        for name, report in reports.items():
            files = {"folder": where, "passive_json": written["passive"]["json"], "active_json": written[name]["json"],
                     "passive_csv": written["passive"].get("csv"), "active_csv": written[name].get("csv"),
                     "plots": plot_files}
            entries.append(report.to_dict() | {"files": files})
        sections += _scenario_md(runs, reports, plot_files)
    vehicle_entries, studies = [], []
    engine = MANY_RUN_ENGINE_TEXT.get(config.get("many_run_engine", "cosim"), config.get("many_run_engine"))
    for v in vehicles:
        bandwidth_plots, robustness_plots = _vehicle_plots(v, out)
        studies += _bandwidth_md(v, bandwidth_plots, engine) + _robustness_md(v, robustness_plots, engine)
        vehicle_entries.append(_vehicle_dict(v, bandwidth_plots, robustness_plots))
    head = ["# Passive vs active secondary suspension: report", "",
            "Does the active lateral secondary suspension (the paper's modified skyhook) improve the car body's "
            "lateral, yaw and roll motion over the passive one by the paper's claimed \"more than "
            f"{IMPROVEMENT_CLAIM_PCT:g} %\"? Per vehicle: the verdict, the headline runs, then the details.", ""]
    first_runs = {runs.labels.get("vehicle", runs.title): runs for runs, _ in groups}   # one per vehicle
    stabilities = [s for s in (vehicle_stability(name, r.passive, r.actives) for name, r in first_runs.items()) if s]
    # The outline: a stopped study's mark, the summary, the stability, how to read, what was run,
    # the controller, per vehicle and scenario, the studies.
    outline = (head + _partial_md(config.get("partial")) + _summary_md(groups, vehicles, stabilities)
               + _stability_md(stabilities) + _definitions_md(groups) + _runs_md(groups, config)
               + _design_md(groups, vehicles) + sections + studies)
    text = "\n".join(outline) + "\n"
    written_files = out.written + ["report.md", "summary.json"]
    summary = {"status": "partial" if config.get("partial") else "complete", "partial": config.get("partial"),
               "threshold_pct": IMPROVEMENT_CLAIM_PCT, "config": config, "versions": versions(), "csv": csv,
               "scenarios": entries, "vehicles": vehicle_entries, "stability": [asdict(s) for s in stabilities],
               "written": written_files}
    atomic_write_json(folder / "summary.json", summary, default=str)
    path = atomic_write_text(folder / "report.md", text)
    _remove_stale(folder, previous, written_files)
    return path


