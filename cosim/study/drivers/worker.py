"""One run of a multi-run study, on a worker.

The study sends every worker a :class:`StudyContext` once (the ``.ssp`` and any replacement
FMU as file content, the engine, the time grid), then a small :class:`RunSpec` per run (its
overrides). :func:`evaluate_run` runs it there, on FMUs the worker keeps from run to run
(``cosim.study.drivers.runner.process_slave_pool``), and returns its
:class:`~cosim.study.evaluation.runs.RunSummary`. :func:`run_pairs` carries the passive and
active runs of a study on a runner; :class:`SystemParameters` checks every run's overrides by
name and type before the first one starts.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

from cosim.engine import ssp
from cosim.engine.interface import load_model_description
from cosim.engine.master import RunConfig, fmu_slave, run, start_values
from cosim.engine.results import RunResult

from ..evaluation.figures import RECORDED
from ..evaluation.reference import in_process_slave, run_reference
from ..evaluation.runs import ERROR, LOST, RunSummary, failed, summarize
from ..model.config import StudyConfig
from .runner import SharedFile, process_folder, process_slave_pool

ENGINES = ("cosim", "reference")


@dataclass(frozen=True)
class StudyContext:
    """What every run of a study shares, sent once to each worker: the system file and any
    replacement FMUs as content, the engine ("cosim": the FMUs; "reference": the same
    libraries in-process), the time grid [s] (None: the ``.ssp``'s) and the coupling."""
    ssp: SharedFile
    replace: tuple[tuple[str, SharedFile], ...] = ()
    engine: str = "cosim"
    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str = "gauss-seidel"
    reuse_fmus: bool = True

    @classmethod
    def of(cls, study: StudyConfig, engine: str = "cosim", reuse_fmus: bool = True) -> "StudyContext":
        if engine not in ENGINES:
            raise ValueError(f"engine = {engine!r} is not allowed: must be one of {ENGINES}")
        return cls(SharedFile.read(study.ssp_path),
                   tuple((c, SharedFile.read(p)) for c, p in sorted(study.replace.items())),
                   engine, study.stop_time, study.macro_step_s, study.algorithm, reuse_fmus)

    def to_json(self) -> dict:
        return {"ssp": self.ssp.name, "ssp_sha256": self.ssp.digest,
                "replace": {c: [f.name, f.digest] for c, f in self.replace}, "engine": self.engine,
                "stop_time_s": self.stop_time, "step_size_s": self.step_size, "algorithm": self.algorithm}


@dataclass(frozen=True)
class RunSpec:
    """One run: every override {component: {variable: value}} it applies (base and varied)."""
    overrides: dict


def run_config(spec: RunSpec, context: StudyContext) -> RunConfig:
    """The master's configuration of one run, on this process's copy of the files."""
    return RunConfig(context.ssp.path(), stop_time=context.stop_time, step_size=context.step_size,
                     algorithm=context.algorithm, overrides=spec.overrides, record=list(RECORDED),
                     progress=False, replace={c: f.path() for c, f in context.replace})


def run_here(config: RunConfig, engine: str = "cosim", reuse_fmus: bool = True) -> RunResult:
    """``config`` run in this process on ``engine`` ("cosim": the FMUs; "reference": the same
    libraries in-process), in the process's scratch folder (a worker's own: it goes with the
    worker, also one ended mid-run), on the slaves the process keeps from run to run
    (`process_slave_pool`: loaded once, reset between runs) unless ``reuse_fmus`` is False."""
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r} is not allowed: must be one of {ENGINES}")
    where = process_folder()
    if engine == "reference":
        factory = process_slave_pool(in_process_slave).factory if reuse_fmus else in_process_slave
        return run_reference(config, slave_factory=factory, work_root=where)
    return run(config, slave_factory=process_slave_pool().factory if reuse_fmus else fmu_slave, work_root=where)


def evaluate_run(spec: RunSpec, context: StudyContext) -> RunSummary:
    """Run ``spec`` on this worker and summarize it; never raises for what the run does (a
    configuration the run refuses gives status "error" with the reason)."""
    t0 = time.perf_counter()
    try:
        result = run_here(run_config(spec, context), context.engine, context.reuse_fmus)
    except Exception as err:
        return failed(ERROR, f"{type(err).__name__}: {err}", time.perf_counter() - t0)
    return summarize(result)


# --- checks before anything runs --------------------------------------------------------------

class SystemParameters:
    """The settable variables of a study's system (its ``.ssp``, with the replacements), to
    check overrides by name and type before any run starts."""

    def __init__(self, study: StudyConfig, work_dir: Path):
        self.system = ssp.read_ssp(Path(study.ssp_path))
        paths = ssp.extract_ssp(Path(study.ssp_path), Path(work_dir))
        paths.update({c: Path(p) for c, p in study.replace.items()})
        unknown = sorted(set(study.replace) - {c.name for c in self.system.components})
        if unknown:
            raise ValueError(f"--replace {unknown[0]}: no such component; components: "
                             f"{[c.name for c in self.system.components]}")
        self.views = {c.name: SimpleNamespace(variables={v.name: v for v in load_model_description(
            paths[c.name], f"component {c.name!r}",
            None if c.name in study.replace else f"{study.ssp_path}!{c.source}").modelVariables})
            for c in self.system.components}

    def integer_parameters(self) -> frozenset[tuple[str, str]]:
        return frozenset((c, n) for c, view in self.views.items() for n, v in view.variables.items()
                         if v.type in ("Integer", "Enumeration"))

    def check(self, overrides: dict) -> None:
        """ValueError naming an unknown component or parameter, or a value of the wrong type."""
        start_values(self.system, self.views, overrides)



# --- pairs of runs on a runner ----------------------------------------------------------------

def run_pairs(runner, context, passive_specs: dict, active_specs: list, passives: dict,
              on_passive=None, on_active=None, label: str = "runs") -> None:
    """Every passive run of ``passive_specs`` {key: RunSpec} not already in ``passives``
    {key: RunSummary}, then every active run of ``active_specs`` [(passive key, RunSpec)], on
    ``runner`` (``context``: its shared StudyContext handle). As runs finish:
    ``on_passive(key, summary)`` and, once an active run and its passive run are both done,
    ``on_active(index in active_specs, passive summary, active summary)``. A run no worker
    could finish has status "lost"; an interrupted run (Ctrl-C) raises KeyboardInterrupt."""
    todo = [k for k in passive_specs if k not in passives]
    items = [passive_specs[k] for k in todo] + [spec for _, spec in active_specs]
    waiting: dict[str, list] = {}

    def on_result(i: int, result) -> None:
        summary = result if isinstance(result, RunSummary) else failed(LOST, f"{type(result).__name__}: {result}")
        if summary.interrupted:
            raise KeyboardInterrupt
        if i < len(todo):
            key = todo[i]
            passives[key] = summary
            if on_passive is not None:
                on_passive(key, summary)
            for j, active in waiting.pop(key, []):
                if on_active is not None:
                    on_active(j, summary, active)
            return
        j = i - len(todo)
        key = active_specs[j][0]
        if key in passives:
            if on_active is not None:
                on_active(j, passives[key], summary)
        else:
            waiting.setdefault(key, []).append((j, summary))

    runner.map(evaluate_run, items, context, on_result=on_result, errors="return", label=label)
