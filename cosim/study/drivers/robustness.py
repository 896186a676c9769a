"""The verdict over many conditions: the twelve figures over seeds and speeds, per vehicle and
actuator, and against the actuator's bandwidth.

One seed at one speed is an anecdote. A `Task` is one condition (vehicle, track scenario and
seed, speed) with the actuators to try; `evaluate(task)` runs it passive and once per actuator
and returns one small `ConditionResult` per actuator (the twelve improvements and the peak force
of `cosim.study.evaluation.figures`, the status), never a time series. Tasks go through `cosim.study.drivers.runner.map_runs`, so they run
in parallel: `evaluate` is a module-level function and tasks and results pickle.

`summarize(results)` turns the results into one `RobustnessSummary` per vehicle, scenario and
actuator: the mean and the worst case of each figure over the conditions, and whether the
paper's claim holds in the worst case ("the claim holds" only where every figure's worst case
reaches 60 %).

A task runs on the co-simulation of the study's system (``engine="cosim"``, the native FMUs by
default) or on the monolithic reference (``"reference"``: the same libraries and coupling as the
pythonfmu FMUs, in-process; the same numbers to rounding, tests/test_master.py), on the slaves
the process keeps from run to run (`cosim.study.drivers.worker.run_here`).
"""
from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from controller import ActuatorSpec

from cosim.engine.master import RunConfig

from ..evaluation.figures import FIGURE_IDS, IMPROVEMENT_CLAIM_PCT, RECORDED, columns_of, pair_figures
from ..model.config import KMH_PER_MPS, NO_SATURATION_N, StudyConfig, merge
from ..model.system import CONTROLLER
from .worker import run_here

#: Speeds of the robustness runs, as fractions of the vehicle's line speed.
SPEED_FRACTIONS = (0.5, 2.0 / 3.0, 5.0 / 6.0, 1.0)
#: Seeds of the robustness runs: 1 .. ROBUSTNESS_SEEDS.
ROBUSTNESS_SEEDS = 8
#: Actuator bandwidths of the bandwidth study [Hz] (with the headline's force limit), plus the ideal one.
BANDWIDTHS_HZ = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)


@dataclass(frozen=True)
class Task:
    """One condition to evaluate: ``study`` fixes vehicle, seed, speed, step, stop time and the
    active controller (gains); ``scenario`` the track; each actuator gives one active run."""
    study: StudyConfig
    scenario: str
    actuators: tuple[ActuatorSpec, ...]
    engine: str = "cosim"
    vehicle: str = ""            # the vehicle's name in the study (e.g. "coach")


@dataclass(frozen=True)
class ConditionResult:
    """The twelve figures of one condition with one actuator."""
    vehicle: str
    scenario: str
    seed: int
    speed_kmh: float
    step_size_s: float | None
    actuator: ActuatorSpec
    figures: dict[str, float]    # {"y_c.ptp": improvement [%], ...}; empty if the runs failed
    peak_force_n: float | None   # max |F| over both bogies [N]
    status: str                  # "complete", or the first run's status that is not


def actuator_values(actuator: ActuatorSpec) -> dict:
    """The controller FMU's parameters of ``actuator``: its force limit (no limit as the FMU's
    NO_SATURATION_N, FMI start values being finite) and its lag."""
    values = actuator.controller_values()
    values["F_max"] = min(values["F_max"], NO_SATURATION_N)
    return values


def with_actuator(config: RunConfig, actuator: ActuatorSpec) -> RunConfig:
    """``config`` with the controller driving ``actuator`` (`actuator_values`)."""
    return dataclasses.replace(config, overrides=merge(config.overrides, {CONTROLLER: actuator_values(actuator)}))


def speeds_kmh(line_speed_kmh: float, fractions=SPEED_FRACTIONS) -> tuple[float, ...]:
    """The robustness speeds [km/h]: the fractions of the line speed, rounded to 1 km/h."""
    return tuple(float(round(line_speed_kmh * f)) for f in fractions)


def evaluate(task: Task) -> tuple[ConditionResult, ...]:
    """Run ``task`` passive, then once per actuator; one ConditionResult per actuator."""
    study = task.study

    def execute(config: RunConfig):   # what the figures need, not every output
        result = run_here(dataclasses.replace(config, record=list(RECORDED)), task.engine)
        if result.interrupted:   # a task cut short by a stop is not a condition's result
            raise KeyboardInterrupt(result.error)
        return result
    passive = execute(study.run_config(task.scenario, passive=True))
    speed_kmh = _speed_kmh(passive)
    out = []
    for actuator in task.actuators:
        active = execute(with_actuator(study.run_config(task.scenario, passive=False), actuator))
        status = next((r.status for r in (passive, active) if r.status != "complete"), "complete")
        figures, peak = {}, None
        if status == "complete":
            pair = pair_figures(columns_of(passive), columns_of(active), 1.0 / passive.step_size)
            figures, peak = pair.improvement, pair.active.peak_force_n
            if not all(math.isfinite(v) for v in figures.values()):
                status = "diverged"
        out.append(ConditionResult(vehicle=task.vehicle, scenario=task.scenario, seed=study.seed,
                                   speed_kmh=speed_kmh, step_size_s=passive.step_size, actuator=actuator,
                                   figures=figures, peak_force_n=peak, status=status))
    return tuple(out)


def _speed_kmh(result) -> float:
    plant = ((result.config or {}).get("parameters") or {}).get("plant") or {}
    track = ((result.config or {}).get("parameters") or {}).get("track") or {}
    speed = plant.get("V", track.get("V"))
    return float("nan") if speed is None else round(float(speed) * KMH_PER_MPS, 6)


# --- the summary ----------------------------------------------------------------------------

@dataclass(frozen=True)
class FigureSpread:
    """One figure over the conditions [%]: mean, worst (smallest) and best improvement, and
    the condition of the worst."""
    mean_pct: float
    worst_pct: float
    best_pct: float
    worst_seed: int
    worst_speed_kmh: float


@dataclass(frozen=True)
class RobustnessSummary:
    """The twelve figures of one vehicle, scenario and actuator over seeds and speeds."""
    vehicle: str
    scenario: str
    actuator: ActuatorSpec
    seeds: tuple[int, ...]
    speeds_kmh: tuple[float, ...]
    conditions: int                      # conditions evaluated
    failed: int                          # of them, runs that did not complete (left out of the statistics)
    figures: dict[str, FigureSpread]
    conditions_meeting_claim: int        # conditions in which all twelve figures reach the threshold
    threshold_pct: float = IMPROVEMENT_CLAIM_PCT

    @property
    def claim_holds(self) -> bool:
        """True only if every figure's worst case reaches the threshold and no run failed."""
        return (self.failed == 0 and bool(self.figures)
                and all(s.worst_pct >= self.threshold_pct for s in self.figures.values()))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self) | {"claim_holds": self.claim_holds}


def summarize(results) -> list[RobustnessSummary]:
    """One summary per (vehicle, scenario, actuator), in the order they first appear."""
    groups: dict[tuple, list[ConditionResult]] = defaultdict(list)
    for r in results:
        groups[(r.vehicle, r.scenario, r.actuator)].append(r)
    out = []
    for (vehicle, scenario, actuator), rows in groups.items():
        done = [r for r in rows if r.status == "complete"]
        figures = {}
        for f in FIGURE_IDS if done else ():
            values = np.array([r.figures[f] for r in done])
            worst = done[int(np.argmin(values))]
            figures[f] = FigureSpread(mean_pct=float(values.mean()), worst_pct=float(values.min()),
                                      best_pct=float(values.max()), worst_seed=worst.seed,
                                      worst_speed_kmh=worst.speed_kmh)
        meeting = sum(all(v >= IMPROVEMENT_CLAIM_PCT for v in r.figures.values()) for r in done)
        out.append(RobustnessSummary(vehicle=vehicle, scenario=scenario, actuator=actuator,
                                     seeds=tuple(sorted({r.seed for r in rows})),
                                     speeds_kmh=tuple(sorted({r.speed_kmh for r in rows})),
                                     conditions=len(rows), failed=len(rows) - len(done), figures=figures,
                                     conditions_meeting_claim=meeting))
    return out
