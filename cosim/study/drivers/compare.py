"""The study: passive against active, per vehicle, with a real actuator, over many conditions.

`compare(study, out_dir, options)` does, for every vehicle of ``options.vehicles``:

1. **Design**: the controller's gains by the rule of `cosim.study.model.design` (the damping ratio
   1/sqrt(2) of the car body's sway mode), for that vehicle at its line speed.
2. **Headline**: each track scenario of ``study`` co-simulated through the FMUs three times
   on the same track: passive (controller law 0), active with the stated real actuator
   (``options.actuator``: force limit and bandwidth) and active with an ideal actuator beside it.
   Each figure gets its co-simulation error estimate: the pair run again at half the step.
3. **Bandwidth**: the active run at a range of actuator bandwidths (the real force limit).
4. **Robustness**: the twelve figures over ``options.seeds`` seeds and the speeds
   ``options.speed_fractions`` of the line speed, real and ideal actuator; the paper's claim
   "holds" only where every figure's worst case reaches 60 %.

Steps 2's error estimate, 3 and 4 are many small runs: they go through
`cosim.study.drivers.runner.map_runs` in parallel, on ``options.engine``: the study's system
through the master by default (its native FMUs), or the monolithic reference (the same
libraries and coupling as the FMUs, in-process; the same numbers to rounding). Then the report
is written (`cosim.study.output.report.write_report`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from controller import ELECTROMECHANICAL_ACTUATOR, IDEAL_ACTUATOR, ActuatorSpec
from plant import PARAMETER_INFO, preset

from cosim.engine import ssp
from cosim.engine.interrupts import signal_name
from cosim.engine.master import check_run, run
from cosim.engine.results import RunResult

from ..model.config import SCENARIOS, StudyConfig, merge
from ..model.design import ControllerDesign, design_controller
from .robustness import (BANDWIDTHS_HZ, KMH_PER_MPS, ROBUSTNESS_SEEDS, SPEED_FRACTIONS, ConditionResult, Task, evaluate,
                         speeds_kmh, summarize, with_actuator)
from ..output.report import REPORT_CSV, ScenarioRuns, VehicleStudy, main_table_text, write_report
from ..output.report_model import scenario_report
from .runner import map_runs, progress_bar
from ..model.system import CONTROLLER, PLANT
from .flavours import flavour_text, fmu_flavours

#: Controller parameters the actuator owns: the runs set them from an ActuatorSpec.
ACTUATOR_PARAMETERS = ("F_max", "tau_s")


def checked_run(config, execute=run) -> RunResult:
    """``execute(config)``; ValueError with the FMU's reason if an FMU refused its start values
    (bad input: no report is written)."""
    result = execute(config)
    if result.refused:
        raise ValueError(result.error)
    return result


@dataclass(frozen=True)
class VehicleSpec:
    """A vehicle the study runs: a plant preset and its number of degrees of freedom (None: the
    preset's own, e.g. 13 for the paper's, 17 for high_speed)."""
    name: str
    dof: int | None = None

    def overrides(self) -> dict:
        """Plant parameters beyond the preset that select this vehicle."""
        return {} if self.dof is None else {PLANT: {"dof": self.dof}}

    def parameters(self, **plant):
        """The vehicle's parameters: its preset in its dof, with ``plant`` values on top."""
        return preset(self.name, **plant, **self.overrides().get(PLANT, {}))

    @property
    def label(self) -> str:
        """The preset's name; with a dof other than the preset's own, the dof too."""
        return self.name if self.dof is None else f"{self.name} ({self.dof} DOF)"


#: The vehicles `make demo` runs, by name: the paper's Table 1 (13 DOF) and the sourced
#: high-speed vehicle (17 DOF, roll gravity and the cross-level's roll; docs/model.md), each at its
#: preset's running speed.
DEMO_VEHICLES = (VehicleSpec("paper"), VehicleSpec("high_speed"))


@dataclass(frozen=True)
class CompareOptions:
    """What `compare` runs beyond the StudyConfig: vehicles, actuator, the many-run studies.

    speed_kmh: headline speed [km/h] (None: each vehicle's line speed, its preset's V).
    seeds: robustness seeds 1..seeds (0: no robustness study).
    robustness_scenarios: scenarios of the bandwidth and robustness studies (None: the
        study's first scenario).
    bandwidths_hz: bandwidths of the bandwidth study [Hz] (empty: none).
    error_estimate: run each headline pair again at half the step.
    workers: parallel workers of map_runs (None: one per core, 0: serial in this process).
    engine: how the many-run studies (error estimate, bandwidth, robustness) run: "cosim", the
        study's system through the master (its native FMUs by default, the fastest), or
        "reference", the monolithic reference (the pythonfmu FMUs' libraries in-process).
    csv: what the report keeps of each headline run's values (report.REPORT_CSV: None, its
        JSON only; "gz"; "plain").
    progress: a progress bar with the ETA over the many-run studies (None: on a terminal).
    """
    vehicles: tuple[VehicleSpec, ...] = DEMO_VEHICLES
    actuator: ActuatorSpec = ELECTROMECHANICAL_ACTUATOR
    speed_kmh: float | None = None
    seeds: int = ROBUSTNESS_SEEDS
    speed_fractions: tuple[float, ...] = SPEED_FRACTIONS
    robustness_scenarios: tuple[str, ...] | None = None
    bandwidths_hz: tuple[float, ...] = BANDWIDTHS_HZ
    error_estimate: bool = True
    workers: int | None = None
    engine: str = "cosim"
    csv: str | None = None
    progress: bool | None = None

    def __post_init__(self):
        if not self.vehicles:
            raise ValueError("vehicles = () is not allowed: name at least one vehicle")
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 0:
            raise ValueError(f"seeds = {self.seeds!r} is not allowed: must be an integer >= 0 (0 = no robustness study)")
        bad = [s for s in self.robustness_scenarios or () if s not in SCENARIOS]
        if bad:
            raise ValueError(f"robustness scenarios = {bad} are not allowed: must be among {sorted(SCENARIOS)}")
        if any(not f > 0 for f in self.bandwidths_hz):
            raise ValueError(f"bandwidths_hz = {self.bandwidths_hz!r} is not allowed: every bandwidth must be > 0 [Hz]")
        if self.speed_kmh is not None and not self.speed_kmh > 0:
            raise ValueError(f"speed_kmh = {self.speed_kmh!r} is not allowed: must be > 0 [km/h]")
        if self.csv not in REPORT_CSV:
            raise ValueError(f"csv = {self.csv!r} is not allowed: must be one of {list(REPORT_CSV)}")


def _vehicle_parameters(vehicle: VehicleSpec, study: StudyConfig):
    """The vehicle at its line speed, in its dof, with the study's plant overrides that are
    vehicle parameters."""
    plant = {k: float(v) for k, v in (study.overrides.get(PLANT) or {}).items() if k in PARAMETER_INFO and k != "V"}
    return vehicle.parameters(**plant)


def _actuator_free(active: dict) -> dict:
    """The user's active-run overrides; ValueError for a parameter the actuator sets (the study
    runs the real and the ideal actuator: their force limit and lag come from CompareOptions)."""
    owned = sorted(set(active.get(CONTROLLER, {})) & set(ACTUATOR_PARAMETERS))
    if owned:
        raise ValueError(f"--active controller.{owned[0]} is not allowed in compare: the actuator's force limit "
                         "and lag come from --force-limit and --bandwidth (the real actuator; the ideal one "
                         "runs beside it)")
    return active


def vehicle_study_config(study: StudyConfig, vehicle: VehicleSpec, design: ControllerDesign,
                         speed_kmh: float | None = None, seed: int | None = None) -> StudyConfig:
    """``study`` for one vehicle (and speed, seed): the designed gains under the user's
    active-run overrides, the actuator parameters left to each run."""
    return dataclasses.replace(
        study, vehicle=vehicle.name, seed=study.seed if seed is None else seed,
        speed_m_per_s=None if speed_kmh is None else speed_kmh / KMH_PER_MPS,
        overrides=merge(vehicle.overrides(), study.overrides),
        active=merge({CONTROLLER: design.controller_values()}, _actuator_free(study.active)))


def _check_raw(study: StudyConfig):
    if study.vehicle is not None or study.speed_m_per_s is not None:
        raise ValueError("compare takes the vehicles and the speed from CompareOptions: build the StudyConfig "
                         f"with vehicle = None and speed_m_per_s = None (got {study.vehicle!r}, {study.speed_m_per_s!r})")


def compare(study: StudyConfig, out_dir: Path, options: CompareOptions = CompareOptions(), echo=print,
            note=None) -> Path:
    """Run the study of this module's docstring, write the report into `out_dir`, return its path.

    ``echo`` prints the study's progress and the notes that tell the user something (a value of
    theirs carried to the other side of plant and track); ``note`` (None: not shown) the ones
    the study makes for itself (the track following the vehicle it chose).

    Before anything runs, every vehicle's headline speed is checked against its passive and
    active critical speeds (`cosim.study.model.stability.check_study`): an unstable point is bad input."""
    from ..model.stability import check_study
    _check_raw(study)
    actuators = (options.actuator, IDEAL_ACTUATOR)
    designs = {v: design_controller(_vehicle_parameters(v, study)) for v in options.vehicles}
    line_speeds = {v: preset(v.name).V * KMH_PER_MPS for v in options.vehicles}
    for v in options.vehicles:   # every headline run checked before the first runs: nothing written
        vs = vehicle_study_config(study, v, designs[v], options.speed_kmh)
        for actuator in actuators:
            check_study(vs, {CONTROLLER: actuator.controller_values()})
        for scenario in study.scenarios:
            check_run(vs.run_config(scenario, passive=True))
            for actuator in actuators:
                check_run(with_actuator(vs.run_config(scenario, passive=False), actuator))
        for text in vs.notes:
            # "track.V = ... with the plant": the track follows the vehicle the study chose, which
            # tells the user nothing; a value of the user's own carried to the other side does.
            if not text.startswith("track."):
                echo(f"note: {text}")
            elif note is not None:
                note(f"note: {text}")
    for v, d in designs.items():
        echo(f"{v.label}: C = {d.C_n_s_per_m:.3g} N s/m, alpha = {d.alpha:g} (skyhook {d.skyhook_n_s_per_m:.3g} N s/m "
             f"per bogie): sway mode damping {d.passive.damping_ratio:.3f} -> {d.active.damping_ratio:.3f}")
    bar = progress_bar(len(options.vehicles) * len(study.scenarios) * (1 + len(actuators)),
                       "headline runs (FMUs)", options.progress)
    try:
        headline, interrupted = _headline_runs(study, options, designs, actuators, echo, bar)
    finally:
        if bar is not None:
            bar.close()
    if interrupted and not headline:
        raise KeyboardInterrupt
    n_headline = len(options.vehicles) * len(study.scenarios)
    tasks = [] if interrupted else _tasks(study, options, designs, line_speeds, actuators)
    n_tasks = len(tasks) if not interrupted else len(_tasks(study, options, designs, line_speeds, actuators))
    done: dict[int, list] = {}   # task index -> its results, as the tasks finish
    if tasks:
        echo(f"{len(tasks)} tasks of the error estimate, bandwidth and robustness studies on the {options.engine} "
             f"engine, {'serially' if options.workers == 0 else 'in parallel'}")
        try:
            map_runs(evaluate, [t for _, t in tasks], options.workers, on_result=done.__setitem__,
                     progress=options.progress)
        except KeyboardInterrupt:   # the finished tasks are kept
            interrupted = True
    finished = [i for i in sorted(done)]
    kinds = [tasks[i][0] for i in finished for _ in tasks[i][1].actuators]
    results = [r for i in finished for r in done[i]]
    headline = _with_half_step(headline, [r for k, r in zip(kinds, results) if k == "error"])
    vehicles = [_vehicle_study(v, line_speeds[v], designs[v], options.actuator,
                               [r for k, r in zip(kinds, results) if k == "bandwidth" and r.vehicle == v.label],
                               [r for k, r in zip(kinds, results) if k == "robustness" and r.vehicle == v.label])
                for v in options.vehicles]
    config = {"ssp": str(study.ssp_path), "fmus": flavour_text(fmu_flavours(study.ssp_path, study.replace)),
              "scenarios": list(study.scenarios), "seed": study.seed,
              "vehicles": [v.label for v in options.vehicles], "overrides": study.overrides, "active": study.active,
              "algorithm": study.algorithm, "actuator": dataclasses.asdict(options.actuator),
              "robustness_seeds": options.seeds, "speed_fractions": list(options.speed_fractions),
              "bandwidths_hz": list(options.bandwidths_hz), "many_run_engine": options.engine}
    if interrupted:
        complete_headline = sum(1 for h in headline if len(h.actives) == len(actuators) and not h.passive.interrupted
                                and not any(r.interrupted for r in h.actives.values()))
        config["interrupted"] = True
        config["partial"] = {"stopped_by": signal_name(), "headline_pairs": f"{complete_headline} of {n_headline}",
                             "study_tasks": f"{len(finished)} of {n_tasks}",
                             "missing": _missing(tasks, finished, n_tasks, complete_headline, n_headline)}
    path = write_report(headline, Path(out_dir), config, vehicles, csv=options.csv)
    if interrupted:
        p = config["partial"]
        echo(f"interrupted: partial report written: {path} (headline pairs {p['headline_pairs']}, "
             f"study tasks {p['study_tasks']}); it is marked PARTIAL at its top")
        raise KeyboardInterrupt
    return path


def _headline_runs(study, options, designs, actuators, echo, bar) -> tuple[list[ScenarioRuns], bool]:
    """Every vehicle's and scenario's passive and active runs through the FMUs, one after another;
    (what finished, whether Ctrl-C stopped them)."""
    def execute(config):
        result = checked_run(config)
        if bar is not None:
            bar.update(1)
        return result

    headline, interrupted = [], False
    for v in options.vehicles:
        vs = vehicle_study_config(study, v, designs[v], options.speed_kmh)
        for scenario in study.scenarios:
            echo(f"running {v.label}, {scenario}: {SCENARIOS[scenario]} (passive, {actuators[0].name}, ideal)")
            passive = execute(vs.run_config(scenario, passive=True))
            if passive.interrupted:
                interrupted = True
                break
            actives = {}
            for actuator in actuators:
                actives[actuator.name] = execute(with_actuator(vs.run_config(scenario, passive=False), actuator))
                if actives[actuator.name].interrupted:
                    interrupted = True
                    break
            for label, r in (("passive", passive), *actives.items()):
                if r.status != "complete":
                    echo(f"  {label} run is {r.status}: {r.error}")
            labels = {"vehicle": v.label, "scenario": scenario}
            headline.append(ScenarioRuns(f"{v.label}, {scenario}: {SCENARIOS[scenario]}", passive, actives, labels))
            if interrupted:
                break
            echo(main_table_text(scenario_report(passive, actives[actuators[0].name], f"{v.label}, {scenario}, "
                                                 f"{actuators[0].name}")))
        if interrupted:
            break
    return headline, interrupted


def _missing(tasks, finished, n_tasks, complete_headline, n_headline) -> list[str]:
    """What an interrupted comparison did not run, by study, for its report."""
    out = []
    if complete_headline < n_headline:
        out.append(f"headline pairs: {n_headline - complete_headline} of {n_headline} not run or cut short")
    kinds = {"error": "error estimate at half the step", "bandwidth": "bandwidth study",
             "robustness": "robustness study over seeds and speeds"}
    if not tasks and n_tasks:
        out.append("error estimate, bandwidth and robustness studies: not started")
    for kind, words in kinds.items():
        total = [i for i, (k, _) in enumerate(tasks) if k == kind]
        ran = [i for i in total if i in set(finished)]
        if total and len(ran) < len(total):
            out.append(f"{words}: {len(ran)} of {len(total)} tasks finished")
    return out


def _step_size(study: StudyConfig) -> float:
    """The step the study's runs use [s] (its own, else its algorithm's default, else the .ssp's)."""
    step = study.macro_step_s
    return step if step is not None else ssp.read_ssp(Path(study.ssp_path)).step_size


def _tasks(study, options, designs, line_speeds, actuators) -> list[tuple[str, Task]]:
    """(kind, task) of the many-run studies, the longest tasks first (the bandwidth sweeps)."""
    scenarios = options.robustness_scenarios or study.scenarios[:1]
    bandwidth_actuators = tuple(ActuatorSpec(f"{f:g} Hz", force_limit_n=options.actuator.force_limit_n, bandwidth_hz=f)
                                for f in options.bandwidths_hz) + (IDEAL_ACTUATOR,)
    tasks = []
    for v in options.vehicles:
        design = designs[v]
        if options.bandwidths_hz:
            for scenario in scenarios:
                tasks.append(("bandwidth", Task(vehicle_study_config(study, v, design, options.speed_kmh), scenario,
                                                bandwidth_actuators, options.engine, v.label)))
        if options.error_estimate:
            half = dataclasses.replace(vehicle_study_config(study, v, design, options.speed_kmh),
                                       step_size=_step_size(study) / 2)
            for scenario in study.scenarios:
                tasks.append(("error", Task(half, scenario, actuators, options.engine, v.label)))
        for scenario in scenarios:
            for speed in speeds_kmh(line_speeds[v], options.speed_fractions) if options.seeds else ():
                for seed in range(1, options.seeds + 1):
                    tasks.append(("robustness", Task(vehicle_study_config(study, v, design, speed, seed), scenario,
                                                     actuators, options.engine, v.label)))
    return tasks


def _with_half_step(headline: list[ScenarioRuns], half_step: list[ConditionResult]) -> list[ScenarioRuns]:
    out = []
    for runs in headline:
        found = {r.actuator.name: r.figures for r in half_step
                 if r.vehicle == runs.labels["vehicle"] and r.scenario == runs.labels["scenario"] and r.figures}
        out.append(dataclasses.replace(runs, half_step_figures=found))
    return out


def _vehicle_study(vehicle, line_speed_kmh, design, actuator, bandwidth, conditions) -> VehicleStudy:
    return VehicleStudy(vehicle=vehicle, line_speed_kmh=line_speed_kmh, design=design, actuator=actuator,
                        bandwidth=tuple(bandwidth), robustness=tuple(summarize(conditions)),
                        conditions=tuple(conditions))
