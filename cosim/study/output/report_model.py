"""The report's model: every number of one scenario, passive against active, as typed records.

`scenario_report(passive, active, title)` computes, from two runs over the same track, the
paper's Tables 3-8 (peak-to-peak and RMS of the car body's lateral, yaw and roll displacement
and acceleration, with the improvement %), the actuator effort, the secondary suspension
stroke, ride comfort at the centre of gravity and on the floor where passengers sit, the
controller's equivalent skyhook coefficient and the damping it gives the car body's sway mode,
and the verdict on the paper's claim of "more than 60 % improvement". The result is a
`ScenarioReport`, a tree of frozen dataclasses; ``to_dict()`` gives its JSON form.

Every number is computed by `cosim.study.evaluation.metrics`, `cosim.study.evaluation.comfort` and
`cosim.study.model.design`; this module chooses the signals and arranges the results. What each
number means: docs/report.md.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant import PARAMETER_INFO, PRESET_CODES, PRESET_FLOOR, PRESETS, VehicleParameters, preset
from plant.parameters import FLOOR_HEIGHT_ABOVE_RAIL_M, cog_height_above_rail_m

from cosim.engine.results import RunResult

from controller.linear import law_coefficients
from cosim.track.parameters import INTEGER_PARAMETERS as TRACK_INTEGER_PARAMETERS
from cosim.track.sources import track_source_name

from ..evaluation.comfort import LateralComfort, floor_lateral_acceleration, lateral_comfort
from ..evaluation.figures import (BOGIES, FIGURE_IDS, IMPROVEMENT_CLAIM_PCT, QUANTITIES, RECORDED, STATISTICS,
                                  columns_of, pair_figures)
from ..evaluation.metrics import ActuatorEffort, Stroke, improvement_pct
from ..model.config import KMH_PER_MPS, controller_from_values
from ..model.design import sway_mode


#: The start from rest: the figures are computed over the whole record from t = 0, as the paper's
#: runs are, and again from t = START_WINDOW_S, to show how much the start moves them. The
#: vehicle starts at rest and centred while the track already has its offset at t = 0. 1 s is
#: about one period of the car body's sway mode (0.6-0.8 Hz on the presets): a stated window,
#: not a converged one, so the report prints how far each pair's figures move with it.
START_WINDOW_S = 1.0

#: EN 12299 measures given an improvement %. Sperling's Wz is not proportional to amplitude
#: (it grows as amplitude^0.3): it gets none.
COMFORT_IMPROVEMENT_KEYS = ("a_wd_rms_mps2", "cc_y_max_mps2", "a_yp95_mps2", "n_mv_lateral_only")


# --- the records ----------------------------------------------------------------------------

@dataclass(frozen=True)
class FigureRow:
    """One quantity's row of the paper's Tables 3-8 (values in ``unit``, improvements in %).

    ``*_error_pp`` is the co-simulation error estimate of the improvement: how far it moves
    [percentage points] when the pair is run again at half the step; None if not estimated."""
    symbol: str
    unit: str
    description: str
    table: int
    figure: int
    ptp_passive: float
    ptp_active: float
    ptp_improvement_pct: float
    rms_passive: float
    rms_active: float
    rms_improvement_pct: float
    ptp_error_pp: float | None = None
    rms_error_pp: float | None = None

    def improvement(self, stat: str) -> float:
        """The improvement [%] of statistic "ptp" or "rms"."""
        return getattr(self, f"{stat}_improvement_pct")

    def error(self, stat: str) -> float | None:
        return getattr(self, f"{stat}_error_pp")


@dataclass(frozen=True)
class Verdict:
    """Which of the twelve figures reach IMPROVEMENT_CLAIM_PCT; ids "<symbol>.<stat>"."""
    threshold_pct: float
    reached: tuple[str, ...]
    not_reached: tuple[str, ...]
    worse: tuple[str, ...]          # active worse than passive (improvement < 0)
    claim_holds: bool               # all twelve reached


@dataclass(frozen=True)
class ComfortPoint:
    """Ride comfort at one point of the car body, passive and active.

    x_m, z_m: position ahead of and above the car body's centre of gravity [m]; ``gravity``:
    the signal includes the -g*theta_c a floor accelerometer reads (comfort.floor_lateral_acceleration)."""
    name: str
    x_m: float
    z_m: float
    gravity: bool
    passive: LateralComfort
    active: LateralComfort
    improvement_pct: dict[str, float | None]     # per COMFORT_IMPROVEMENT_KEYS


@dataclass(frozen=True)
class ControllerSummary:
    """The active run's controller, its equivalent skyhook and the sway mode it gives."""
    law: str
    C_front_n_s_per_m: float
    C_rear_n_s_per_m: float
    alpha: float
    force_limit_n: float | None                  # None: no saturation
    tau_s: float                                 # actuator lag [s]; 0 = ideal
    bandwidth_hz: float | None                   # 1/(2 pi tau_s) [Hz]; None: ideal
    highpass_hz: float
    skyhook_front_n_s_per_m: float               # coefficient of v_body in the law [N s/m]
    skyhook_rear_n_s_per_m: float
    passive_sway_damping_ratio: float | None     # the vehicle's sway mode without control [-]
    sway_damping_ratio: float | None             # with this controller and actuator lag [-]
    sway_frequency_hz: float | None              # [Hz]


@dataclass(frozen=True)
class StartTransient:
    """The start from rest: the track under wheelset 1 at t = 0 [m, rad] (None if not
    recorded) and the twelve improvements [%] computed from t = ``window_s`` [s] instead of 0."""
    track_y_a_m: float | None
    track_theta_cl_rad: float | None
    window_s: float
    figures_after_window: dict[str, float]

    def largest_move(self, figures: dict[str, float]) -> tuple[str, float] | None:
        """(figure id, move [pp]) of the figure the window moves most, against ``figures``."""
        moves = {f: abs(figures[f] - v) for f, v in self.figures_after_window.items() if f in figures}
        if not moves:
            return None
        worst = max(moves, key=moves.get)
        return worst, moves[worst]


@dataclass(frozen=True)
class ScenarioReport:
    """Every number of one scenario, passive against active (docs/report.md)."""
    title: str
    runs: dict                                   # {"passive"|"active": run_description(...)}
    samples: int                                 # common samples the statistics use
    span_s: tuple[float, float] | None
    sample_rate_hz: float
    partial: tuple[str, ...]                     # what a run that did not finish recorded
    notes: tuple[str, ...]                       # measures not computed, a "passive" run that is not
    main_table: dict[str, FigureRow]
    effort: dict[str, ActuatorEffort] | None     # per bogie, active run
    stroke: dict[str, dict[str, Stroke]] | None  # {run: {bogie: Stroke}}
    stroke_improvement_pct: dict[str, dict[str, float | None]] | None
    comfort: tuple[ComfortPoint, ...]
    controller: ControllerSummary | None
    verdict: Verdict
    labels: dict = field(default_factory=dict)   # what the caller says this is (vehicle, scenario, actuator)
    start: StartTransient | None = None          # the start from rest (None: fewer samples than the window)

    def to_dict(self) -> dict:
        """JSON-ready nested dicts and lists (tuples become lists)."""
        return dataclasses.asdict(self)

    def figure(self, figure_id: str) -> float:
        """The improvement [%] of one of the twelve figures, e.g. "a_y_c.rms"."""
        symbol, stat = figure_id.split(".")
        return self.main_table[symbol].improvement(stat)

    def figures(self) -> dict[str, float]:
        """{figure id: improvement [%]} of the twelve figures (empty without common samples)."""
        return {f: self.figure(f) for f in FIGURE_IDS} if self.main_table else {}


# --- what was run ---------------------------------------------------------------------------

def _controller_description(values: dict) -> dict:
    c = controller_from_values(values)
    return {"law": c.law, "C_front_nspm": c.C_front, "C_rear_nspm": c.C_rear, "alpha": c.alpha,
            "F_max_n": None if math.isinf(c.F_max) else c.F_max, "tau_s": c.tau_s,
            "highpass_hz": c.highpass_hz}


def _track_description(values: dict) -> dict:
    """The track source and seed, with the Track FMU's defaults for missing ones."""
    spectrum = int(values.get("spectrum", TRACK_INTEGER_PARAMETERS["spectrum"][1]))
    return {"source": track_source_name(spectrum),
            "seed": int(values.get("seed", TRACK_INTEGER_PARAMETERS["seed"][1])),
            "other": {k: v for k, v in values.items() if k not in ("spectrum", "seed", "V", "l", "l1", "b")}}


def run_description(result: RunResult) -> dict:
    """What a run simulated, from its `config`: simulation, vehicle preset and speed [m/s],
    step and stop time [s], controller law and gains [N s/m], track source and seed, status.
    Without `config["parameters"]` the preset, speed, controller and track are None."""
    cfg = result.config or {}
    params = cfg.get("parameters")
    if cfg.get("reference"):
        simulation = "monolithic reference (no FMI)"
    elif "ssp" in cfg:
        simulation = f"co-simulation ({cfg.get('algorithm', '?')}) of {Path(str(cfg['ssp'])).name}"
    else:
        simulation = "not recorded"
    out = {"simulation": simulation, "status": result.status, "error": result.error,
           "recorded_until_s": float(result.time[-1]) if result.time.size else None,
           "samples": int(result.time.size), "start_time_s": cfg.get("start_time_s"),
           "stop_time_s": cfg.get("stop_time_s"), "step_size_s": float(result.step_size),
           "vehicle_preset": None, "plant_overrides": {}, "speed_mps": None, "track_speed_mps": None,
           "controller": None, "track": None}
    if params is None:
        return out
    plant_p, ctrl_p, track_p = (dict(params.get(c) or {}) for c in ("plant", "controller", "track"))
    preset_name = PRESET_CODES.get(int(plant_p.get("preset", 0)), f"unknown ({plant_p.get('preset')})")
    speed = plant_p.get("V", PRESETS.get(preset_name, {}).get("V"))
    out.update(vehicle_preset=preset_name,
               plant_overrides={k: v for k, v in plant_p.items() if k not in ("preset", "V")},
               speed_mps=None if speed is None else float(speed),
               track_speed_mps=None if "V" not in track_p else float(track_p["V"]),
               controller=_controller_description(ctrl_p), track=_track_description(track_p))
    return out


def vehicle_of(result: RunResult) -> VehicleParameters | None:
    """The vehicle parameters a run simulated (its preset, speed and the plant overrides that are
    vehicle parameters), or None if the run did not record them."""
    d = run_description(result)
    if d["vehicle_preset"] not in PRESETS:
        return None
    try:
        changes = {k: float(v) for k, v in d["plant_overrides"].items() if k in PARAMETER_INFO}
        return preset(d["vehicle_preset"], V=d["speed_mps"], **changes)
    except (TypeError, ValueError):
        return None


# --- the numbers ----------------------------------------------------------------------------

def _column(result: RunResult, name: str) -> np.ndarray:
    """A recorded column; empty for a run that recorded nothing (a run that failed early)."""
    if result.time.size == 0:
        return np.zeros(0)
    return result.column(name)


def unit_of(runs, column: str, default: str) -> str:
    """The unit a run recorded `column` in; `default` if no run recorded it."""
    for run in runs:
        if column in run.names:
            return run.units[run.names.index(column)]
    return default


def _common_samples(passive: RunResult, active: RunResult) -> int:
    """Samples both runs recorded at the same times; ValueError if their time grids differ."""
    n = min(passive.time.size, active.time.size)
    if not np.allclose(passive.time[:n], active.time[:n], rtol=0.0, atol=1e-9):
        raise ValueError("passive and active runs are not allowed to have different time grids: "
                         f"steps {passive.step_size!r} s and {active.step_size!r} s")
    return n


def _improvement_or_none(p: float | None, a: float | None) -> float | None:
    return None if p is None or a is None or p == 0.0 else improvement_pct(p, a)


def comfort_points(p: VehicleParameters | None, preset_name: str | None = None) -> list[tuple[str, float, float, bool]]:
    """(name, x [m], z [m], with gravity) of every point ride comfort is measured at: the car
    body's centre of gravity (the paper's a_y_c), then the floor at the centre and above each
    bogie (x = 0, +l, -l), at the floor's height above the centre of gravity
    (`floor_height_m`; docs/metrics.md, "On the floor"). Without vehicle parameters, the centre
    of gravity only."""
    points = [("centre of gravity", 0.0, 0.0, False)]
    if p is not None:
        z = floor_height_m(p, preset_name)
        points += [("floor, centre", 0.0, z, True), ("floor above front bogie", p.l, z, True),
                   ("floor above rear bogie", -p.l, z, True)]
    return points


def floor_height_m(p: VehicleParameters, preset_name: str | None = None) -> float:
    """Height of the car body's floor above its centre of gravity [m], < 0: below it. The
    preset's floor above rail (`plant.PRESET_FLOOR`; without a preset, the floor every preset
    states, `FLOOR_HEIGHT_ABOVE_RAIL_M`) less the centre of gravity's height above rail from p's
    own heights (r0 + h4 + h3 + h1, `plant.parameters.cog_height_above_rail_m`): an override of a
    height moves the centre of gravity, not the floor."""
    floor = PRESET_FLOOR[preset_name].height_above_rail_m if preset_name in PRESET_FLOOR else FLOOR_HEIGHT_ABOVE_RAIL_M
    return floor - cog_height_above_rail_m(p.as_dict())


def comfort_signal(result: RunResult, n: int, x_m: float, z_m: float, gravity: bool) -> np.ndarray:
    """The lateral acceleration [m/s²] at (x_m, z_m) on the car body, with the -g*theta term a
    floor accelerometer sees when ``gravity``; its first n samples."""
    a_y = _column(result, "plant.a_y_c")[:n]
    if not gravity:
        return a_y
    return floor_lateral_acceleration(a_y, _column(result, "plant.a_psi_c")[:n], _column(result, "plant.a_theta_c")[:n],
                                      _column(result, "plant.theta_c")[:n], x_m, z_m)


def _comfort(passive: RunResult, active: RunResult, n: int, fs_hz: float, p: VehicleParameters | None,
             notes: list[str]) -> tuple[ComfortPoint, ...]:
    out = []
    for name, x, z, gravity in comfort_points(p, run_description(active)["vehicle_preset"]):
        measured = {}
        for label, run in (("passive", passive), ("active", active)):
            measured[label], why = lateral_comfort(comfort_signal(run, n, x, z, gravity), fs_hz)
            if name == "centre of gravity":   # the same reason holds at every point: say it once
                notes.extend(f"{label.capitalize()} run: {reason}" for reason in why)
        improvement = {k: _improvement_or_none(getattr(measured["passive"], k), getattr(measured["active"], k))
                       for k in COMFORT_IMPROVEMENT_KEYS}
        out.append(ComfortPoint(name, x, z, gravity, measured["passive"], measured["active"], improvement))
    return tuple(out)


def controller_summary(active: RunResult, p: VehicleParameters | None) -> ControllerSummary | None:
    """The active run's controller, its equivalent skyhook coefficient and the damping ratio of
    the car body's sway mode it gives (with the lag), or None without recorded parameters."""
    params = (active.config or {}).get("parameters")
    if params is None:
        return None
    c = controller_from_values(dict(params.get("controller") or {}))
    sky = law_coefficients(c)
    passive_mode = active_mode = None
    if p is not None:
        passive_mode, active_mode = sway_mode(p), sway_mode(p, c)
    return ControllerSummary(
        law=c.law, C_front_n_s_per_m=c.C_front, C_rear_n_s_per_m=c.C_rear, alpha=c.alpha,
        force_limit_n=None if math.isinf(c.F_max) else c.F_max, tau_s=c.tau_s,
        bandwidth_hz=None if c.tau_s == 0.0 else 1.0 / (2.0 * math.pi * c.tau_s), highpass_hz=c.highpass_hz,
        skyhook_front_n_s_per_m=sky["front"][0], skyhook_rear_n_s_per_m=sky["rear"][0],
        passive_sway_damping_ratio=None if passive_mode is None else passive_mode.damping_ratio,
        sway_damping_ratio=None if active_mode is None else active_mode.damping_ratio,
        sway_frequency_hz=None if active_mode is None else active_mode.frequency_hz)


def verdict_of(main_table: dict[str, FigureRow]) -> Verdict:
    """Which of the twelve figures reach IMPROVEMENT_CLAIM_PCT."""
    reached, not_reached, worse = [], [], []
    for symbol, row in main_table.items():
        for stat, _ in STATISTICS:
            value, figure = row.improvement(stat), f"{symbol}.{stat}"
            (reached if value >= IMPROVEMENT_CLAIM_PCT else not_reached).append(figure)
            if value < 0.0:
                worse.append(figure)
    return Verdict(IMPROVEMENT_CLAIM_PCT, tuple(reached), tuple(not_reached), tuple(worse),
                   bool(main_table) and not not_reached)


def _partial_notes(passive: RunResult, active: RunResult) -> list[str]:
    """One sentence per run that did not finish: how far it got and its error."""
    notes = []
    for label, r in (("passive", passive), ("active", active)):
        if r.status != "complete":
            until = f"t = {r.time[-1]:.6g} s" if r.time.size else "no sample"
            notes.append(f"The {label} run is {r.status}: it recorded up to {until} "
                         f"of a {r.config.get('stop_time_s', '?')} s run. Error: {r.error}")
    return notes


def _span_note(passive: RunResult, active: RunResult, n: int) -> list[str]:
    """A sentence if the runs differ in length: the statistics use the common samples only."""
    if n == max(passive.time.size, active.time.size):
        return []
    span = f"t = {passive.time[0]:g} to {passive.time[n - 1]:.6g} s" if n else "no common samples"
    return [f"Statistics cover the samples both runs recorded: {span} ({n} samples)."]


def scenario_report(passive: RunResult, active: RunResult, title: str, labels: dict | None = None) -> ScenarioReport:
    """Every number of one scenario, passive against active (docs/report.md).

    The two runs must share a time grid; a run that did not finish is used as far as both
    recorded (`partial` says so). ``labels`` is stored as given (e.g. vehicle, scenario)."""
    n = _common_samples(passive, active)
    fs_hz = 1.0 / passive.step_size
    partial = _partial_notes(passive, active)
    notes: list[str] = []
    (partial if partial else notes).extend(_span_note(passive, active, n))
    runs = {"passive": run_description(passive), "active": run_description(active)}
    if runs["passive"]["controller"] is not None and runs["passive"]["controller"]["law"] != "passive":
        notes.append(f"The run given as passive has controller law {runs['passive']['controller']['law']!r}, "
                     "not 'passive'.")
    p = vehicle_of(active)
    common = dict(title=title, runs=runs, samples=n,
                  span_s=(float(passive.time[0]), float(passive.time[n - 1])) if n else None,
                  sample_rate_hz=fs_hz, controller=controller_summary(active, p), labels=dict(labels or {}))
    if n < 2:
        notes.append("Fewer than 2 common samples: nothing to compare.")
        return ScenarioReport(**common, partial=tuple(partial), notes=tuple(notes), main_table={}, effort=None,
                              stroke=None, stroke_improvement_pct=None, comfort=(), verdict=verdict_of({}))
    force_limit = None if common["controller"] is None else common["controller"].force_limit_n
    pair = pair_figures(columns_of(passive, RECORDED, n), columns_of(active, RECORDED, n), fs_hz, force_limit)
    main_table = {q.symbol: FigureRow(symbol=q.symbol, unit=unit_of((passive, active), q.column, q.unit),
                                      description=q.description, table=q.table, figure=q.figure,
                                      **{f"{stat}_{label}": getattr(getattr(pair, label), stat)[q.column]
                                         for stat, _ in STATISTICS for label in ("passive", "active")},
                                      **{f"{stat}_improvement_pct": pair.improvement[f"{q.symbol}.{stat}"]
                                         for stat, _ in STATISTICS})
                  for q in QUANTITIES}
    stroke = {"passive": pair.passive.stroke, "active": pair.active.stroke}
    stroke_improvement = {b: {k: _improvement_or_none(getattr(stroke["passive"][b], k), getattr(stroke["active"][b], k))
                              for k in ("peak_stroke_m", "rms_stroke_m")} for b in BOGIES}
    comfort = _comfort(passive, active, n, fs_hz, p, notes)
    return ScenarioReport(**common, partial=tuple(partial), notes=tuple(notes), main_table=main_table,
                          effort=pair.active.effort, stroke=stroke,
                          stroke_improvement_pct=stroke_improvement, comfort=comfort, verdict=verdict_of(main_table),
                          start=start_transient(passive, active, n, fs_hz, force_limit))


def _first(result: RunResult, name: str) -> float | None:
    return float(result.column(name)[0]) if result.time.size and name in result.names else None


def start_transient(passive: RunResult, active: RunResult, n: int, fs_hz: float, force_limit_n: float | None,
                    window_s: float = START_WINDOW_S) -> StartTransient | None:
    """The track at t = 0 and the twelve improvements over the common samples from
    ``window_s`` on (the same evaluation as the main table's); None if fewer than 2 samples
    remain after the window."""
    k = int(round(window_s * fs_hz))
    if n - k < 2:
        return None
    after = pair_figures(*({c: v[k:] for c, v in columns_of(r, RECORDED, n).items()} for r in (passive, active)),
                         fs_hz, force_limit_n)
    return StartTransient(_first(passive, "track.y_a_1"), _first(passive, "track.theta_cl_1"), window_s,
                          dict(after.improvement))


def with_error_estimate(report: ScenarioReport, half_step_figures: dict[str, float]) -> ScenarioReport:
    """``report`` with each figure's co-simulation error estimate: |improvement - improvement
    of the same pair at half the step| [percentage points]; ``half_step_figures`` holds the
    latter, {figure id: improvement [%]} (a figure missing there keeps no estimate)."""
    rows = {}
    for symbol, row in report.main_table.items():
        errors = {}
        for stat, _ in STATISTICS:
            other = half_step_figures.get(f"{symbol}.{stat}")
            errors[f"{stat}_error_pp"] = None if other is None else abs(row.improvement(stat) - other)
        rows[symbol] = dataclasses.replace(row, **errors)
    return dataclasses.replace(report, main_table=rows)


# --- stability: the critical speeds and the margin at the run's speed -------------------------

#: The critical speed is searched on a 10 km/h grid up to this multiple of the run's speed
#: (refined by bisection to 1 mm/s): far enough past the 1.1 margin to give a sound vehicle's
#: critical speed itself (high_speed's 757 km/h at 300 km/h); one stable there is reported as
#: stable beyond it.
STABILITY_SEARCH_MULTIPLE = 3.0
STABILITY_GRID_KMH = 10.0


@dataclass(frozen=True)
class LoopStability:
    """One loop of a vehicle (passive, or an active run's controller and actuator) at the run's speed."""
    loop: str
    critical_speed_kmh: float | None     # None: stable up to VehicleStability.search_top_kmh
    margin: float | None                 # critical speed / the run's speed [-]; None: stable over the search
    unstable_motion: str | None          # the mode that goes unstable, named by its energy per body
    unstable_frequency_hz: float | None  # its damped frequency at the critical speed [Hz]
    damping_ratio: float                 # the least damping ratio at the run's speed [-]
    least_damped_motion: str             # that mode, at the run's speed
    least_damped_frequency_hz: float     # its damped frequency [Hz]


@dataclass(frozen=True)
class VehicleStability:
    """A vehicle's linear critical speeds, passive and with each active run's controller, and
    the margin over the run's speed against REQUIRED_MARGIN (EN 14363; docs/stability.md)."""
    vehicle: str
    speed_kmh: float
    search_top_kmh: float
    required_margin: float
    loops: tuple[LoopStability, ...]
    margin_holds: bool
    statement: str | None                # when the margin does not hold: what the verdict measures


@functools.lru_cache(maxsize=64)
def _loop_stability(name: str, p: VehicleParameters, controller, top_kmh: float) -> LoopStability:
    """One loop's stability (about 90 eigen-decompositions and a bisection), computed once per
    process for its frozen parameters: a report written again (a rerun, a partial report) or
    another report of the same vehicle and controller reuses it."""
    from ..model.stability import analyse_one, least_damped
    speeds_kmh = np.append(np.arange(STABILITY_GRID_KMH, top_kmh, STABILITY_GRID_KMH), top_kmh)
    found = analyse_one(p, speeds_kmh / KMH_PER_MPS, controller)
    here = least_damped(p, controller)
    v = found["critical_speed_km_per_h"]
    mode = found["unstable_mode"]
    return LoopStability(name, v, None if v is None else v / (p.V * KMH_PER_MPS),
                         None if mode is None else mode["motion"], None if mode is None else mode["damped_frequency_hz"],
                         here.damping_ratio, here.motion, here.damped_frequency_hz)


def vehicle_stability(vehicle: str, passive: RunResult, actives: dict) -> VehicleStability | None:
    """The stability of the vehicle the runs simulated, at their speed: the passive vehicle's
    critical speed and each active run's (its controller's linear model, actuator lag included,
    gains as run), the margins and, when one is under REQUIRED_MARGIN, the statement that the
    ride figures then measure the vehicle's closeness to hunting. None if the runs did not
    record their vehicle."""
    from ..model.stability import REQUIRED_MARGIN
    p = vehicle_of(passive)
    if p is None:
        return None
    speed_kmh = p.V * KMH_PER_MPS
    top = STABILITY_SEARCH_MULTIPLE * speed_kmh
    loops = [_loop_stability("passive", p, None, top)]
    for name, run in actives.items():
        params = (run.config or {}).get("parameters") or {}
        c = controller_from_values(dict(params.get("controller") or {}))
        if c.law != "passive":
            loops.append(_loop_stability(name, p, c, top))
    short = [loop for loop in loops if loop.margin is not None and loop.margin < REQUIRED_MARGIN]
    statement = None
    if short:
        worst = min(short, key=lambda loop: loop.margin)
        statement = (f"The margin over the run's speed is under {REQUIRED_MARGIN:g} ({worst.loop}: critical speed "
                     f"{worst.critical_speed_kmh:.1f} km/h, {worst.margin:.2f} x {speed_kmh:.0f} km/h; least damping "
                     f"ratio at the run's speed {worst.damping_ratio:.3f}, {worst.least_damped_motion} at "
                     f"{worst.least_damped_frequency_hz:.2f} Hz): the vehicle runs close to hunting, its lightly "
                     "damped kinematic mode shapes the car body's response, and the verdict on this vehicle measures "
                     "its stability, not the suspension.")
    return VehicleStability(vehicle, speed_kmh, top, REQUIRED_MARGIN, tuple(loops), not short, statement)
