"""Gain tuning: the controller values (C and alpha by default; any controller parameter, the
actuator bandwidth, and a choice of laws) with the best comfort under limits on the actuator's
peak force and power and on the suspension's stroke.

    result = tune(study, TuneConfig(over=["seed=1,2", "speed=250,300"], max_force_n=10e3), Path("tune"))

A *candidate* is one set of tuned values. Its figures are worst cases over the tuning
*conditions* (every combination of the ``over`` factors: seeds, speeds, vehicles, scenarios):
the objective (``OBJECTIVES``; by default the Wd-weighted RMS lateral acceleration of the car
body at its centre of gravity [m/s^2], EN 12299's weighting), the peak force of either
actuator [N], its peak power |F v| [W] and the peak secondary stroke [m]. A candidate whose
run on any condition did not complete has an infinite objective.

The optimizer is scipy's differential evolution, seeded (the same command asks for the same
candidates), vectorized: each generation's candidates on every condition are one batch of runs
on the study's engine (a Dask cluster, or serially); the limits are its constraints. Each law
of ``laws`` is tuned on its own (alpha is tuned only for the laws that use it). The passive
run of each condition is made once.

Written into the output folder:

- ``tune_runs.csv``: one row per run (candidate and condition), with the row figures of a
  sweep; a resumed tuning finds its candidates there instead of running them again;
- ``passive.csv``: the passive run of each condition;
- ``tune.csv``: one row per candidate: its values, worst cases, whether it meets the limits;
- ``pareto.csv`` and ``pareto.png``: the candidates that meet the power and stroke limits and
  that no other beats in both comfort and peak force;
- ``tune.md``: the chosen candidate (the best one that meets every limit) and its ``--active``
  options for ``cosim compare`` and ``cosim sweep``.
"""
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controller.laws import ALPHA_LAWS, LAW_CODES

from cosim.engine.atomic import atomic_write_text

from ..evaluation.runs import FIGURE_COLUMNS, LOST, OBJECTIVES, PASSIVE_COLUMNS, comparison
from ..model.config import StudyConfig, merge
from ..model.system import CONTROLLER
from .flavours import engine_text
from ..output.table import SUMMARY_COLUMNS, ResultTable, cell, number, summary_cells, summary_from_cells
from .runner import Runner, started_runner
from .study_design import Factor, make_design, parse_factors
from .sweep import point_runs, prepare_folder, study_definition
from .worker import StudyContext, SystemParameters, run_pairs

DEFAULT_TUNED = ("controller.C_front+controller.C_rear=1e5:5e6:log", "controller.alpha=0:1")
INF = math.inf


@dataclass
class TuneConfig:
    """What to tune and how: ``tuned`` range factors (design syntax, lo:hi[:log]); ``laws``
    (names; empty: the study's active law); ``over`` the condition factors (levels); the
    ``objective`` (a key of OBJECTIVES); limits [N], [W], [m] (None: none); differential
    evolution's ``popsize`` (candidates per generation per tuned value), ``generations`` and
    ``seed``."""
    tuned: tuple[str, ...] = DEFAULT_TUNED
    laws: tuple[str, ...] = ()
    over: tuple[str, ...] = ()
    objective: str = "wd_cg"
    max_force_n: float | None = None
    max_power_w: float | None = None
    max_stroke_m: float | None = None
    popsize: int = 8
    generations: int = 10
    seed: int = 1

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective = {self.objective!r} is not allowed: must be one of {sorted(OBJECTIVES)}")
        for law in self.laws:
            if law not in LAW_CODES or law == "passive":
                raise ValueError(f"law = {law!r} is not allowed: must be one of "
                                 f"{[n for n in LAW_CODES if n != 'passive']}")
        for name in ("max_force_n", "max_power_w", "max_stroke_m"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r} is not allowed: must be a finite number > 0 (or none)")
        for name, low in (("popsize", 1), ("generations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} = {value!r} is not allowed: must be an integer >= {low}")

    @property
    def limits(self) -> dict[str, float | None]:
        return {"force": self.max_force_n, "power": self.max_power_w, "stroke": self.max_stroke_m}


@dataclass
class Candidate:
    """One set of tuned values (law, the tuned factors' values) and its worst cases."""
    index: int
    law: str | None
    values: dict                      # tuned label -> value
    objective: float = INF
    force_n: float = INF
    power_w: float = INF
    stroke_m: float = INF
    complete: bool = False

    def meets(self, limits: dict, which=("force", "power", "stroke")) -> bool:
        """It completed on every condition and its worst cases are within ``limits`` (those of
        ``which``; a None limit is no limit)."""
        worst = {"force": self.force_n, "power": self.power_w, "stroke": self.stroke_m}
        return self.complete and all(limits[k] is None or worst[k] <= limits[k] for k in which)


@dataclass
class TuneResult:
    """Every candidate, the chosen one (None if none meets the limits), the Pareto front, the
    chosen point as --active options, and the paths of tune.md and pareto.png."""
    candidates: list[Candidate]
    chosen: Candidate | None
    pareto: list[Candidate]
    active_options: list[str] = field(default_factory=list)
    markdown: Path | None = None
    plot: Path | None = None


def pareto_front(candidates: list[Candidate]) -> list[Candidate]:
    """The candidates no other beats in both objective and peak force (lower is better in
    both), by increasing force."""
    front, best = [], INF
    for c in sorted(candidates, key=lambda c: (c.force_n, c.objective)):
        if c.objective < best:
            front.append(c)
            best = c.objective
    return front


def _value(factor: Factor, u: float):
    """A tuned factor's value from the optimizer's coordinate (log10 of it for a log range)."""
    return float(10.0 ** u) if factor.log else (int(round(u)) if factor.integer else float(u))


class _Tuning:
    """The evaluations of one tuning: candidates run in batches, remembered by their values
    (also across a resume: the rows of tune_runs.csv)."""

    def __init__(self, study, config, tuned, plan, conditions, parameters, runner, handle, runs_table, kept, passives,
                 echo):
        self.study, self.config, self.tuned, self.plan, self.conditions = study, config, tuned, plan, conditions
        self.echo = echo
        self.parameters, self.runner, self.handle, self.runs_table = parameters, runner, handle, runs_table
        self.kept = kept               # row key -> row (cells as text)
        self.passives = passives       # passive key -> RunSummary
        self.candidates: dict[tuple, Candidate] = {}
        self.batches = 0

    def row_key(self, law, values: dict, k) -> tuple:
        """What identifies a run: the law, the tuned values as table text, the condition."""
        return (law or "", *(cell(values.get(f.label)) for f in self.tuned), str(k))

    def evaluate(self, law, factors, batch: list[tuple]) -> list[Candidate]:
        """The candidates of ``batch`` (tuples of the ``factors``' values), running on the
        engine, in one batch, the runs not made yet."""
        pairs, where = [], []
        for values in batch:
            key = (law, *(cell(v) for v in values))
            if key in self.candidates:
                continue
            candidate = Candidate(len(self.candidates), law, {f.label: v for f, v in zip(factors, values)})
            self.candidates[key] = candidate
            layer = merge(*[f.layer(v) for f, v in zip(factors, values)],
                          {} if law is None else {CONTROLLER: {"law": LAW_CODES[law]}})
            for k, point in enumerate(self.plan.points):
                if self.row_key(law, candidate.values, k) in self.kept:
                    continue
                key, _, spec = point_runs(self.study, self.plan, point, self.parameters, layer)
                pairs.append((key, spec))
                where.append((candidate, k))
        # condition by condition: the runs of one track condition follow each other, so that a
        # worker's reused Track FMU keeps its track from run to run (the native one synthesizes a
        # spectrum's profile again only when the track changes); the tables sort the rows anyway
        order = sorted(range(len(pairs)), key=lambda j: where[j][1])
        pairs, where = [pairs[j] for j in order], [where[j] for j in order]
        if pairs:
            self.batches += 1

            def on_active(j, passive, active):
                candidate, k = where[j]
                point = self.plan.points[k]
                row = {"candidate": candidate.index, "law": candidate.law or "", **candidate.values, "condition": k,
                       **dict(zip(self.plan.labels, self.plan.varied(point))), "scenario": point.scenario,
                       **comparison(passive, active), "wall time [s]": active.wall_time_s}
                self.kept[self.row_key(law, candidate.values, k)] = {c: cell(row.get(c)) for c in self.runs_table.columns}
                self.runs_table.add(row)

            run_pairs(self.runner, self.handle, {}, pairs, self.passives, None, on_active,
                      label=f"batch {self.batches}")
            self.runs_table.flush()
        out = [self.candidates[(law, *(cell(v) for v in values))] for values in batch]
        for candidate in out:
            self._worst_cases(candidate)
        if pairs:
            limits = self.config.limits
            best = min((c.objective for c in self.candidates.values() if c.meets(limits)), default=INF)
            self.echo(f"  batch {self.batches}: {len(pairs)} runs, {len(out)} candidates; best meeting the limits so "
                      f"far: {self.config.objective} = {best:.4g} {OBJECTIVES[self.config.objective][2]}")
        return out

    def _worst_cases(self, candidate: Candidate) -> None:
        column = OBJECTIVES[self.config.objective][0]
        rows = [self.kept.get(self.row_key(candidate.law, candidate.values, k)) for k in range(len(self.conditions))]
        figures = [] if any(r is None or r["status"] != "complete" for r in rows) else [
            (number(r[column]), max(number(r["peak F_front [N]"]), number(r["peak F_rear [N]"])),
             number(r["peak power [W]"]), number(r["peak stroke active [m]"])) for r in rows]
        worst = [max(f[i] for f in figures) for i in range(4)] if figures else [INF] * 4
        candidate.complete = bool(figures) and all(math.isfinite(w) for w in worst)
        candidate.objective, candidate.force_n, candidate.power_w, candidate.stroke_m = \
            worst if candidate.complete else [INF] * 4

    def rows(self) -> list[dict]:
        """The row of every run of this tuning's candidates, by candidate then condition."""
        out = []
        for candidate in sorted(self.candidates.values(), key=lambda c: c.index):
            for k in range(len(self.conditions)):
                row = self.kept.get(self.row_key(candidate.law, candidate.values, k))
                if row is not None:
                    out.append({**row, "candidate": str(candidate.index)})
        return out


#: What the optimizer gets for a candidate with no finite objective (a run failed or diverged).
PENALTY = 1e30


def tune(study: StudyConfig, config: TuneConfig, out_dir: Path, engine: str = "cosim", echo=print, *,
         workers: int | None = None, scheduler: str | None = None, resume: bool = False,
         runner: Runner | None = None) -> TuneResult:
    """Tune the controller of ``study`` (see the module docstring); writes into ``out_dir``."""
    context = StudyContext.of(study, engine)
    with tempfile.TemporaryDirectory(prefix="cosim_tune_") as tmp:
        parameters = SystemParameters(study, Path(tmp))
    integer = parameters.integer_parameters()
    tuned = parse_factors(list(config.tuned), integer)
    if not tuned:
        raise ValueError("nothing to tune: give at least one range NAME=lo:hi")
    for f in tuned:
        if not (f.is_range and f.controller_only):
            raise ValueError(f"tuned {f.spec!r} is not allowed: a tuned value is a range lo:hi[:log] of a controller "
                             "parameter or of the bandwidth (vary the vehicle and the track with --over)")
    plan = make_design(list(config.over), study.scenarios, "grid", None, 1, integer)
    for f in plan.factors:
        if f.controller_only:
            raise ValueError(f"--over {f.spec!r} is not allowed: the conditions are the track, the vehicle and the "
                             "speed; a controller value is tuned")
    conditions, passive_specs = [], {}
    for point in plan.points:
        key, passive, _ = point_runs(study, plan, point, parameters)
        passive_specs[key] = passive
        conditions.append(key)
    laws = list(config.laws) or [None]

    runner, own = started_runner(runner, workers=workers, scheduler=scheduler, echo=echo)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # the study's definition as a sweep writes it (its track seed too), and what is tuned how
    definition = {**study_definition(study, context, plan, "tune"), "tune": dict(vars(config))}
    prepare_folder(out_dir, definition, resume)
    tuned_labels = [f.label for f in tuned]
    runs_table = ResultTable(out_dir / "tune_runs.csv", ["candidate", "law", *tuned_labels, "condition", *plan.labels,
                                                         "scenario", *FIGURE_COLUMNS, "status", "error",
                                                         "wall time [s]"])
    passive_table = ResultTable(out_dir / "passive.csv", ["condition", *plan.labels, "scenario", *SUMMARY_COLUMNS])
    kept_runs = [r for r in runs_table.open(resume) if r["status"] != LOST]
    kept_passive = {r["condition"]: r for r in passive_table.open(resume) if r["status"] != LOST}
    passives = {key: summary_from_cells(kept_passive[str(k)]) for k, key in enumerate(conditions)
                if str(k) in kept_passive}
    passive_rows = {int(k): r for k, r in kept_passive.items()}

    tuning = None
    try:
        handle = runner.share(context)

        def on_passive(key, summary):
            k = conditions.index(key)
            point = plan.points[k]
            passive_rows[k] = {"condition": k, **dict(zip(plan.labels, plan.varied(point))),
                               "scenario": point.scenario, **summary_cells(summary)}
            passive_table.add(passive_rows[k])

        echo(f"tuning {', '.join(tuned_labels)} over {len(conditions)} condition(s); the passive runs first")
        run_pairs(runner, handle, passive_specs, [], passives, on_passive, label="passive runs")
        passive_table.flush()
        tuning = _Tuning(study, config, tuned, plan, conditions, parameters, runner, handle, runs_table, {}, passives,
                         echo)
        for row in kept_runs:   # a resumed tuning: the runs made already (the candidate indices are made anew)
            key = (row["law"], *(row[label] for label in tuned_labels), row["condition"])
            tuning.kept[key] = row
        for law in laws:
            _optimize(tuning, law, config, echo)
    except KeyboardInterrupt:   # every finished run is in the tables (appended as it finished)
        kept = len(tuning.kept) if tuning is not None else len(kept_runs)
        echo(f"interrupted: {kept} runs and {len(passive_rows)} of {len(conditions)} passive runs kept in "
             f"{out_dir} (tune_runs.csv, passive.csv); no candidate chosen; run again with --resume to continue")
        raise
    finally:
        runs_table.flush()
        passive_table.flush()
        if own:
            runner.close()
    candidates = sorted(tuning.candidates.values(), key=lambda c: c.index)
    runs_table.finish(tuning.rows())
    passive_table.finish([passive_rows[k] for k in sorted(passive_rows)])
    passive_worst = max((number(r[PASSIVE_COLUMNS[config.objective]]) for r in tuning.rows()), default=None)
    return _report(config, plan, tuned, candidates, passive_worst, out_dir, echo,
                   engine_text(engine, study.ssp_path, study.replace))


def _optimize(tuning: _Tuning, law: str | None, config: TuneConfig, echo) -> None:
    """Differential evolution over the tuned values for one law (alpha left out of the laws
    that do not use it), its generations as batches of runs."""
    from scipy.optimize import NonlinearConstraint, differential_evolution
    factors = [f for f in tuning.tuned
               if law is None or law in ALPHA_LAWS or f.targets != ((CONTROLLER, "alpha"),)]
    bounds = [(math.log10(f.low), math.log10(f.high)) if f.log else (f.low, f.high) for f in factors]
    limits = config.limits

    def batch(x) -> list[Candidate]:
        xs = np.atleast_2d(np.asarray(x, dtype=float).T)   # DE passes (N, S): S candidates
        return tuning.evaluate(law, factors, [tuple(_value(f, u) for f, u in zip(factors, row)) for row in xs])

    def objective(x) -> np.ndarray:
        return np.array([c.objective if c.complete else PENALTY for c in batch(x)])

    def load(x) -> np.ndarray:
        """Each worst case over its limit (<= 1 meets it), per candidate: shape (3, S)."""
        out = [[(worst / limits[k] if limits[k] else 0.0) if c.complete else PENALTY
                for k, worst in (("force", c.force_n), ("power", c.power_w), ("stroke", c.stroke_m))]
               for c in batch(x)]
        return np.array(out).T

    constraints = (NonlinearConstraint(load, -INF, 1.0),) if any(v is not None for v in limits.values()) else ()
    echo(f"law {law or '(as configured)'}: differential evolution over {', '.join(f.label for f in factors)}, "
         f"{config.popsize * len(factors)} candidates per generation, at most {config.generations} generations")
    differential_evolution(objective, bounds, popsize=config.popsize, maxiter=config.generations,
                           rng=np.random.default_rng(config.seed), polish=False, vectorized=True,
                           updating="deferred", constraints=constraints, integrality=[f.integer for f in factors])


def active_options(candidate: Candidate, tuned: list[Factor]) -> list[str]:
    """The chosen candidate as ``--active`` options of cosim compare and cosim sweep."""
    options = [] if candidate.law is None else [f"{CONTROLLER}.law={LAW_CODES[candidate.law]}"]
    for factor in tuned:
        if factor.label not in candidate.values:
            continue
        layer = factor.layer(candidate.values[factor.label])[CONTROLLER]
        names = "+".join(f"{CONTROLLER}.{v}" for v in layer)
        value = next(iter(layer.values()))
        options.append(f"{names}={value:.6g}" if isinstance(value, float) else f"{names}={value}")
    return [f"--active {o}" for o in options]


def _report(config, plan, tuned, candidates, passive_worst, out_dir, echo, ran_on: str = "") -> TuneResult:
    objective_column, meaning, unit = OBJECTIVES[config.objective]
    limits = config.limits
    feasible = [c for c in candidates if c.meets(limits)]
    chosen = min(feasible, key=lambda c: c.objective) if feasible else None
    front = pareto_front([c for c in candidates if c.meets(limits, ("power", "stroke"))])
    labels = [f.label for f in tuned]
    head = ["candidate", "law", *labels, f"worst {config.objective} [{unit}]", "worst peak force [N]",
            "worst peak power [W]", "worst peak stroke [m]", "meets the limits", "complete"]

    def row(c: Candidate) -> dict:
        return {"candidate": c.index, "law": c.law or "", **c.values, head[2 + len(labels)]: c.objective,
                "worst peak force [N]": c.force_n, "worst peak power [W]": c.power_w,
                "worst peak stroke [m]": c.stroke_m, "meets the limits": c.meets(limits), "complete": c.complete}

    for name, listed in (("tune.csv", candidates), ("pareto.csv", front)):
        ResultTable(out_dir / name, head).finish([row(c) for c in listed])
    from ..output.study_plots import pareto_plot
    plot = pareto_plot(candidates, front, chosen, config, passive_worst, out_dir / "pareto.png")
    options = active_options(chosen, tuned) if chosen is not None else []
    limit_text = ", ".join(f"{k} <= {v:g} {u}" for (k, v), u in zip(limits.items(), ("N", "W", "m")) if v is not None)
    md = ["# Gain tuning", "",
          f"Objective: the worst case over {len(plan.points)} condition(s) of the {meaning} [{unit}], minimized; "
          f"limits: {limit_text or 'none'}. {len(candidates)} candidates evaluated (every run: tune_runs.csv). "
          f"The passive vehicle's worst case: {cell(passive_worst)} {unit}." + (f" Engine: {ran_on}." if ran_on else ""),
          ""]
    if chosen is None:
        md += ["**No candidate meets the limits.** Widen the ranges or the limits; every candidate: tune.csv.", ""]
    else:
        md += ["## Chosen", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head),
               "| " + " | ".join(cell(v) for v in row(chosen).values()) + " |", "",
               "As options of `cosim compare` and `cosim sweep`:", "", "    " + " ".join(options), ""]
    md += [f"## Pareto front: {config.objective} against peak force", "",
           "The candidates meeting the power and stroke limits that no other beats in both (pareto.csv).", "",
           "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    md += ["| " + " | ".join(cell(v) for v in row(c).values()) + " |" for c in front]
    md += ["", "![Pareto front](pareto.png)"]
    path = atomic_write_text(out_dir / "tune.md", "\n".join(md) + "\n")
    if chosen is not None:
        echo(f"chosen: candidate {chosen.index}, worst {config.objective} {chosen.objective:.4g} {unit}, "
             f"peak force {chosen.force_n:.4g} N; " + " ".join(options))
    else:
        echo("no candidate meets the limits")
    return TuneResult(candidates, chosen, front, options, path, plot)
