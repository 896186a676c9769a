"""The `cosim` command line: run, compare, sweep, tune, stability and validate the RailVehicle system.

    cosim run fmus/RailVehicle.ssp --set controller.law=0 --stop-time 5 --out results/
    cosim compare --out report/
    cosim sweep --vary controller.C_front+controller.C_rear=3e5,1e6 --vary controller.alpha=0.5,0.7
    cosim tune --over seed=1,2 --over speed=250,300 --max-force 10000
    cosim stability --vehicle high_speed --speeds 50:600:10 --out stability/
    cosim validate fmus/RailVehicle.ssp            (or one FMU: cosim validate fmus/VehiclePlant.fmu)

Each subcommand mirrors a library function (cosim.engine.master.run, cosim.study.drivers.compare.compare,
cosim.study.drivers.sweep.sweep, cosim.study.drivers.tune.tune, cosim.study.model.stability.analyse,
cosim.engine.validation.validate_path with fmpy's validate_fmu); `cosim CMD --help` explains its
options, its defaults and its exit status. Times are in seconds (--stop-time, --step-size, as in
fmpy; --stop and --step are the same), values in the FMUs' SI units, except speeds on the
command line: --speed in km/h (plant.V is m/s: --speed 300 is plant.V = 83.33). -q prints only
warnings and errors, -v adds the notes a study makes for itself. sweep and tune run on a Dask
cluster (--workers, --scheduler; docs/studies.md).

Exit status: 0 done; 1 the command ran but its result is not what was asked (run: an FMU failed
or the run diverged; tune: no candidate within the limits; validate: a problem found); 2 bad
input, with a message naming it, nothing run; 128 + the signal's number when stopped by Ctrl-C
(130), SIGHUP (129) or SIGTERM (143), what was computed kept and marked partial.
"""
from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import warnings
from pathlib import Path

#: The system files `make fmus` writes, by the flavour of their FMUs (docs/native.md): the native
#: C FMUs, the default since they give the pythonfmu FMUs' figures (to 1e-9 percentage points,
#: tests/native_c/test_native_system.py) at a fraction of the cost, and the pythonfmu FMUs.
SYSTEM_FILES = {"native": Path("fmus/native/RailVehicle.ssp"), "pythonfmu": Path("fmus/RailVehicle.ssp")}
DEFAULT_FLAVOUR = "native"
DEFAULT_SSP = SYSTEM_FILES[DEFAULT_FLAVOUR]


def _flavour_option(p: argparse.ArgumentParser):
    p.add_argument("--flavour", choices=tuple(SYSTEM_FILES), default=None,
                   help=f"which FMUs the default system file holds: native (C, {SYSTEM_FILES['native']}, the default) "
                        f"or pythonfmu ({SYSTEM_FILES['pythonfmu']})")


#: The checkout this package is installed from (editable): its system files are the defaults
#: too, from any folder.
CHECKOUT = Path(__file__).resolve().parents[1]
#: A sweep runs the first demo scenario unless --scenario names others.
SWEEP_SCENARIOS = ("paper_bounded",)


def _vehicle_options(p: argparse.ArgumentParser, default_help: str, many: bool = False):
    from plant import OPTION_INFO
    from .study.model.system import VEHICLES
    if many:
        p.add_argument("--vehicle", dest="vehicles", action="append", default=None, choices=VEHICLES,
                       help=f"vehicle preset (docs/model.md), set consistently in plant and track (repeatable; "
                            f"{default_help})")
    else:
        p.add_argument("--vehicle", choices=VEHICLES, default=None,
                       help=f"vehicle preset (docs/model.md), set consistently in plant and track ({default_help})")
    p.add_argument("--dof", type=int, choices=OPTION_INFO["dof"].allowed, default=None,
                   help="13: the paper's model, wheelset yaw held at zero; 17: wheelset yaw free "
                        "(default: each preset's; paper and coach 13, high_speed 17)")


def _ssp_argument(p: argparse.ArgumentParser, what: str = "the system file"):
    p.add_argument("ssp", nargs="?", type=Path, default=None,
                   help=f"{what} (default: {DEFAULT_SSP}, or {SYSTEM_FILES['pythonfmu']} with --flavour pythonfmu; "
                        "here, else in the railcosim checkout; `make fmus` writes them)")
    _flavour_option(p)


def _add_run_options(p: argparse.ArgumentParser, study: tuple[str, dict] | None = None):
    """The options of one run, with the defaults of ``run``, or with ``study`` = (the studies'
    algorithm, their step per algorithm [s]) those of the studies (`cosim run` imports nothing
    of the study: the caller gives them)."""
    from .engine.algorithms import ALGORITHMS
    _ssp_argument(p)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override a parameter, e.g. controller.law=0 or plant.m_c=30000 (repeatable); "
                        "components: track, plant, controller")
    steps = ", ".join(f"{1e3 * step:g} ms with {name}" for name, step in (study[1] if study else {}).items())
    p.add_argument("--step-size", "--step", dest="step_size", type=float, default=None, metavar="SECONDS",
                   help="macro step [s] (default: " + (f"{steps}, the step the study's figures are converged "
                                                        "at; the .ssp's with another --algorithm)" if study
                                                        else "the .ssp's)"))
    p.add_argument("--stop-time", "--stop", dest="stop_time", type=float, default=None, metavar="SECONDS",
                   help="stop time [s] (default: the .ssp's, 10 s)")
    p.add_argument("--replace", action="append", default=[], metavar="COMPONENT=FMU",
                   help="run another FMU in place of a component, e.g. controller=MyController.fmu; its "
                        "interface (names, causality, type, units) is checked first (repeatable)")
    p.add_argument("--algorithm", choices=tuple(ALGORITHMS), default=None,
                   help="coupling: gauss-seidel passes the controller's force to the plant at the same "
                        "communication point; jacobi delays it by one step; gauss-seidel-ramp is "
                        "gauss-seidel with the plant's inputs ramped over the step, from their last two "
                        f"values (default: {study[0] if study else 'gauss-seidel'})")


def _study_options(p: argparse.ArgumentParser, many_vehicles: bool = False,
                   scenario_default: str = "paper_bounded and german_high"):
    from .study.model.config import DEFAULT_ALGORITHM, SCENARIOS, STUDY_STEP_S
    _add_run_options(p, study=(DEFAULT_ALGORITHM, STUDY_STEP_S))
    p.add_argument("--scenario", dest="scenarios", action="append", default=None,
                   choices=tuple(SCENARIOS),
                   help=f"track scenario (repeatable; default: {scenario_default})")
    p.add_argument("--seed", type=int, default=1, help="track seed (default: 1)")
    if many_vehicles:
        _vehicle_options(p, "default: the demo's vehicles", many=True)
    else:
        _vehicle_options(p, "default: the .ssp's, paper")
    p.add_argument("--speed", dest="speed_kmh", type=float, default=None, metavar="KM/H",
                   help="vehicle speed in km/h (plant.V is in m/s: 300 km/h = 83.33 m/s), one value for plant "
                        "and track (default: the vehicle's line "
                        "speed, its preset's V); a speed at or above the vehicle's critical speed is refused "
                        "before the run")
    p.add_argument("--active", dest="active", action="append", default=[], metavar="COMPONENT.VARIABLE=VALUE",
                   help="override for the active run only, e.g. controller.C_front=6e5 (repeatable)")


def _compare_options(p: argparse.ArgumentParser):
    from .study.drivers.robustness import BANDWIDTHS_HZ, ROBUSTNESS_SEEDS
    from controller import ELECTROMECHANICAL_ACTUATOR as real
    _study_options(p, many_vehicles=True)
    p.add_argument("--force-limit", dest="force_limit_n", type=float, default=real.force_limit_n, metavar="N",
                   help=f"the real actuator's force limit [N] (default: {real.force_limit_n:g})")
    p.add_argument("--bandwidth", dest="bandwidth_hz", type=float, default=real.bandwidth_hz, metavar="HZ",
                   help=f"the real actuator's bandwidth [Hz], a first-order lag (default: {real.bandwidth_hz:g})")
    p.add_argument("--seeds", type=int, default=ROBUSTNESS_SEEDS, metavar="N",
                   help=f"robustness study over seeds 1..N at four speeds up to the line speed "
                        f"(default: {ROBUSTNESS_SEEDS}; 0: none)")
    p.add_argument("--robustness-scenario", dest="robustness_scenarios", action="append", default=None,
                   choices=("paper_bounded", "german_high", "german_low"),
                   help="scenario of the robustness and bandwidth studies (repeatable; default: the first --scenario)")
    p.add_argument("--bandwidths", default=",".join(f"{f:g}" for f in BANDWIDTHS_HZ), metavar="HZ,HZ,...",
                   help="actuator bandwidths of the bandwidth study [Hz] (default: %(default)s; empty: none)")
    p.add_argument("--no-error-estimate", dest="error_estimate", action="store_false",
                   help="do not run the headline pairs again at half the step")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="parallel workers of the many-run studies (default: one per core; 0: serial)")
    from .study.output.report import REPORT_CSV
    p.add_argument("--csv", choices=[c for c in REPORT_CSV if c], default=None,
                   help="keep every headline run's values as CSV beside its JSON: gz (compressed, about 40 %% "
                        "of the size: 125 MB for the demo's 12 runs) or plain (about 311 MB); default: no CSV, "
                        "each run's JSON (status, configuration) only")


def _engine_option(p: argparse.ArgumentParser, runs: str) -> None:
    p.add_argument("--engine", choices=("cosim", "reference"), default="cosim",
                   help=f"how {runs} are simulated: cosim, the system's FMUs through the master (the native "
                        "ones by default, the fastest); reference, the monolithic reference (the pythonfmu FMUs' "
                        "libraries in-process, no FMI) (default: cosim)")


def _multi_run_options(p: argparse.ArgumentParser, out_default: str, resume_help: str):
    """What sweep and tune share: the simulation engine, the output folder, resume, the cluster."""
    _engine_option(p, "the runs")
    p.add_argument("--out", type=Path, default=Path(out_default), help=f"output folder (default: {out_default}/)")
    p.add_argument("--resume", action="store_true", help=resume_help)
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local Dask cluster (default: one per core; 0: serially in this "
                        "process, for debugging)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on an existing Dask cluster (`dask scheduler`, `dask worker --nthreads 1 ADDRESS`)")


#: How much a command prints: -1 (-q) warnings and errors only; 0 its progress, results and
#: the notes that tell the user something; 1 (-v) the notes a study makes for itself too.
VERBOSITY = [0]


def _echo(text: str) -> None:
    """A line of a command's progress, printed above its progress bar (if there is one); not with -q."""
    if VERBOSITY[0] >= 0:
        from tqdm import tqdm
        tqdm.write(text)


def _detail(text: str) -> None:
    """A line printed with -v only."""
    if VERBOSITY[0] > 0:
        _echo(text)


def _progress() -> bool | None:
    """Progress bars: none with -q, else on a terminal (None)."""
    return False if VERBOSITY[0] < 0 else None


def _runner(args):
    from .study.drivers.runner import Runner
    return Runner(args.workers, args.scheduler, echo=_echo, progress=_progress())


def _run_parser(p: argparse.ArgumentParser) -> None:
    from .engine.execution import EXCHANGE_LOOPS
    from .engine.recorders import RECORDERS
    _add_run_options(p)
    p.add_argument("--record", action="append", default=None, metavar="COMPONENT.VARIABLE",
                   help="record only these outputs (repeatable; default: every output)")
    p.add_argument("--recorder", choices=tuple(RECORDERS), default="csv",
                   help="how the results are kept: " + "; ".join(f"{n}: {r.description}" for n, r in RECORDERS.items())
                        + " (default: csv)")
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results/)")
    p.add_argument("--name", default="result", help="file name stem (default: result)")
    p.add_argument("--exchange-loop", choices=EXCHANGE_LOOPS, default="auto",
                   help="auto: the fixed steps made in C where the run allows it (FMUs only, a fixed-step "
                        "algorithm, no override), the same numbers bit for bit; python: every step in Python "
                        "(default: auto)")


def _compare_parser(p: argparse.ArgumentParser) -> None:
    _compare_options(p)
    _engine_option(p, "the error estimate, bandwidth and robustness runs")
    p.add_argument("--out", type=Path, default=Path("report"), help="report folder (default: report/)")


def _sweep_parser(p: argparse.ArgumentParser) -> None:
    from .study.drivers.study_design import DESIGNS
    _study_options(p, scenario_default="the first of paper_bounded, german_high")
    p.add_argument("--vary", action="append", required=True, metavar="NAME[+NAME...]=V1,V2,...|LO:HI[:log]",
                   help="a factor: a component parameter (or linked ones), or seed, speed [km/h], vehicle, "
                        "bandwidth [Hz], scenario; levels V1,V2,... or a range LO:HI (sampled designs) (repeatable)")
    p.add_argument("--design", choices=DESIGNS, default="grid",
                   help="grid: every combination of the levels; random or lhs (Latin hypercube): --samples points "
                        "over the ranges, crossed with the levels (default: grid)")
    p.add_argument("--samples", type=int, default=None, metavar="N", help="points of a random or lhs design")
    p.add_argument("--design-seed", type=int, default=1, metavar="N",
                   help="seed of a random or lhs design (default: 1; the same seed gives the same points)")
    _multi_run_options(p, "sweep", "continue the study already in --out: keep its rows, run only the missing ones")
    p.add_argument("--no-plots", dest="plots", action="store_false", help="write no plots")


def _tune_parser(p: argparse.ArgumentParser) -> None:
    _study_options(p, scenario_default="the first of paper_bounded, german_high")
    p.add_argument("--tune", dest="tuned", action="append", default=None, metavar="NAME[+NAME...]=LO:HI[:log]",
                   help="a tuned value: a controller parameter or the bandwidth [Hz], its range (repeatable; "
                        "default: controller.C_front+controller.C_rear=1e5:5e6:log and controller.alpha=0:1)")
    p.add_argument("--law", dest="laws", default=None, metavar="LAW[,LAW...]",
                   help="tune each of these laws (skyhook, groundhook, paper, hybrid) and keep the best "
                        "(default: the configured law)")
    p.add_argument("--over", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="a condition factor the worst case is taken over, e.g. seed=1,2,3 or speed=200,300 [km/h] "
                        "(repeatable; default: the study's one track and speed)")
    p.add_argument("--objective", default="wd_cg", metavar="NAME",
                   help="what to minimize, worst case over the conditions: wd_cg (Wd-weighted RMS lateral "
                        "acceleration of the car body, centre of gravity, m/s^2) or wz_cg (Sperling's Wz) "
                        "(default: wd_cg)")
    p.add_argument("--max-force", dest="max_force_n", type=float, default=None, metavar="N",
                   help="limit on the peak actuator force of either bogie [N]")
    p.add_argument("--max-power", dest="max_power_w", type=float, default=None, metavar="W",
                   help="limit on the peak actuator power |F v| [W]")
    p.add_argument("--max-stroke", dest="max_stroke_m", type=float, default=None, metavar="M",
                   help="limit on the peak secondary lateral stroke [m]")
    p.add_argument("--popsize", type=int, default=8, metavar="N",
                   help="candidates per generation, per tuned value (default: 8)")
    p.add_argument("--generations", type=int, default=10, metavar="N", help="at most this many generations (default: 10)")
    p.add_argument("--tune-seed", dest="tune_seed", type=int, default=1, metavar="N",
                   help="seed of the optimizer (default: 1; the same seed asks for the same candidates)")
    _multi_run_options(p, "tune", "continue the tuning already in --out: the runs made there are not made again")


def _stability_parser(p: argparse.ArgumentParser) -> None:
    _vehicle_options(p, "default: paper")
    p.add_argument("--speeds", default="20:600:10", metavar="FROM:TO:STEP",
                   help="speed grid in km/h (default: 20:600:10)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="plant.VARIABLE=VALUE",
                   help="a vehicle parameter, e.g. plant.lambda_e=0.2 (repeatable)")
    p.add_argument("--active", dest="active", action="append", default=[], metavar="controller.VARIABLE=VALUE",
                   help="the active controller's parameters, e.g. controller.C_front=6e5 or controller.tau_s=0.01 "
                        "(repeatable; default: the vehicle's gains by the design rule, as cosim compare "
                        "runs them, with an ideal actuator)")
    p.add_argument("--passive-only", action="store_true", help="leave out the closed loop")
    p.add_argument("--creep", choices=("table", "contact"), default=None,
                   help="where f11, f22 come from: 'table' the preset's values, 'contact' Hertz and Kalker for the "
                        "vehicle's own wheel load and contact (docs/model.md; default: each preset's own, contact "
                        "for high_speed, table for paper and coach)")
    p.add_argument("--contact", action="append", default=[], metavar="NAME=VALUE",
                   help="a contact input with --creep contact, e.g. creep_factor=0.8 or rail_profile_curvature=4 "
                        "(repeatable; [1/m], [Pa], [-]; the preset's contact for the others)")
    p.add_argument("--conicity", default=None, metavar="VALUES",
                   help="the map's equivalent conicities [-], e.g. 0.05,0.1,0.3 or 0.05:0.3:0.05 (default: 0.05 to "
                        "0.3 in steps of 0.05, new to worn wheels)")
    p.add_argument("--creep-factor", dest="creep_factor", default=None, metavar="VALUES",
                   help="the map's creep factors: f11, f22 = factor x the vehicle's (default: 0.6 to 1.0 in steps "
                        "of 0.1)")
    p.add_argument("--yaw-damping-factor", dest="yaw_damping_factor", default=None, metavar="VALUES",
                   help="the yaw damping axis: c2x = factor x the vehicle's (default: 0.4,0.6,0.8,1,1.3,1.7)")
    p.add_argument("--no-map", dest="no_map", action="store_true",
                   help="leave out the stability map (the critical speed over conicity, creep and yaw damping)")
    p.add_argument("--out", type=Path, default=Path("stability"), help="output folder (default: stability/)")


def _validate_parser(p: argparse.ArgumentParser) -> None:
    _ssp_argument(p, "the .ssp, or one .fmu")


#: The subcommands: name -> keyword arguments of their parser (help, description).
SUBCOMMANDS = {
    "run": dict(
        help="co-simulate an .ssp once and write the results (CSV + JSON)",
        description="Co-simulate the FMUs of an .ssp with the fmpy master, streaming <name>.csv to disk as the "
                    "run goes (time and every recorded output, SI units in the header), and write <name>.json "
                    "beside it (the run's full configuration, status complete/partial/diverged)."),
    "compare": dict(
        help="the study: passive vs active per vehicle, real and ideal actuator, over seeds and speeds; report "
             "written",
        description="For each vehicle: the controller gains from the design rule (damping ratio 1/sqrt(2) of the "
                    "car body's sway mode); each track scenario run through the FMUs passive (controller.law=0), "
                    "active with the real actuator (--force-limit, --bandwidth) and active with an ideal one, "
                    "each figure with its error estimate at half the step; the active run against actuator "
                    "bandwidth; the twelve figures over --seeds seeds and four speeds up to the line speed (in "
                    "parallel, on the same FMUs; --engine reference: on the monolithic reference). Writes report.md, summary.json and a folder per "
                    "vehicle and scenario (plots, each run's JSON, CSVs with --csv) into --out; a rerun into the "
                    "same --out removes the files of the previous report that the new one does not write."),
    "sweep": dict(
        help="active runs over a design of parameter values, each against its passive run",
        description="Repeat the active run over every point of a design of the --vary values (a full grid of "
                    "levels, or random / Latin-hypercube samples of ranges), for every --scenario; each row is "
                    "compared with the passive run on the same track, vehicle and speed. Writes sweep.csv (one "
                    "row per run: varied values, the twelve improvement figures, comfort, peak force, power and "
                    "stroke, status, error, wall time) as the runs finish, passive.csv, sweep.md and plots/. Link "
                    "variables with '+', e.g. --vary controller.C_front+controller.C_rear=3e5,1e6. Runs go to a "
                    "local Dask cluster (one worker per core) unless --workers or --scheduler say otherwise; see "
                    "docs/studies.md."),
    "tune": dict(
        help="tune the controller for the best comfort under actuator and stroke limits",
        description="Find the controller values (by default C of both bogies and alpha) with the best worst-case "
                    "comfort over the --over conditions (seeds, speeds, vehicles, scenarios), under limits on the "
                    "peak actuator force and power and the peak suspension stroke, by differential evolution "
                    "(scipy), each generation's runs in parallel on the study's Dask cluster. Writes "
                    "tune_runs.csv (every run), tune.csv (every candidate), pareto.csv and pareto.png (comfort "
                    "against peak force), and tune.md with the chosen point as --active options. See "
                    "docs/studies.md."),
    "stability": dict(
        help="eigenvalues over speed, passive and active: the critical speed",
        description="Eigenvalues of the linear vehicle over a range of speeds, passive and with the controller's "
                    "linear model (law, gains, actuator lag, sensor high-pass) closed around it; the critical "
                    "speed is where the least damped mode's damping ratio turns negative (found by bisection). "
                    "The stability map: the critical speed over equivalent conicity x creep factor and over the yaw "
                    "damping, passive and active, the mode that goes unstable named by its kinetic energy per body, "
                    "and the margin over the vehicle's speed against EN 14363's 1.1 (--no-map leaves it out). "
                    "Writes stability.json, damping_ratio.png, root_locus.png, stability_map.png and "
                    "yaw_damping.png into --out. No FMU is run."),
    "validate": dict(
        help="validate an .ssp (every FMU and its .ssd) or one FMU",
        description="For an .ssp: fmpy's validation of each FMU in it, the SSP 1.0 schema check of its "
                    "SystemStructure.ssd, and the check of the .ssd against the FMUs: every connector (kind, "
                    "type, unit), parameter binding (name, type, unit, range) and connection (causality, type, "
                    "unit); inputs no connection drives are warnings. For an .fmu: FMI 2.0 co-simulation, fmpy's "
                    "validation, a binary for this platform, and (warnings) Real variables without a unit."),
}
#: Each subcommand's exit status, at the end of its --help.
_STOPPED = ("128 + the signal's number if stopped by Ctrl-C (130), SIGHUP (129) or SIGTERM (143): what was "
            "computed is kept, marked partial")
EXIT_STATUS = {
    "run": f"0 complete; 1 an FMU failed or the run diverged (what was recorded is written, marked); 2 bad input "
           f"(nothing written); {_STOPPED}.",
    "compare": f"0 report written (whatever its verdict; a run that did not finish is marked PARTIAL in it); 2 bad "
               f"input (nothing run, nothing written); {_STOPPED} (the report of what finished is written).",
    "sweep": f"0 every run made (a failed run is a row with its status); 2 bad input (nothing run); {_STOPPED} "
             "(--resume continues it).",
    "tune": f"0 a point within the limits chosen; 1 no candidate within the limits; 2 bad input (nothing run); "
            f"{_STOPPED} (--resume continues it).",
    "stability": f"0 analysis written; 2 bad input (nothing written); {_STOPPED}.",
    "validate": f"0 valid (warnings allowed); 1 a problem found; 2 the file does not exist; {_STOPPED}.",
}
#: The options of each subcommand, added only to the parser of the command being run, so that a
#: command imports only what it needs (`cosim run` and `cosim validate` nothing of the study).
OPTIONS = {name: globals()[f"_{name}_parser"] for name in SUBCOMMANDS}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; with ``command``, only that subcommand's options are built (the others keep
    their help line)."""
    parser = argparse.ArgumentParser(prog="cosim", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=_version())
    _verbosity_options(parser, 0)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, texts in SUBCOMMANDS.items():
        p = sub.add_parser(name, **texts, epilog=f"Exit status: {EXIT_STATUS[name]}")
        _verbosity_options(p, argparse.SUPPRESS)   # -q/-v after the subcommand too, without resetting them
        if command is None or command == name:
            OPTIONS[name](p)
    return parser


def _verbosity_options(p: argparse.ArgumentParser, default) -> None:
    p.add_argument("-q", "--quiet", action="count", default=default,
                   help="print warnings and errors only (no progress, no notes)")
    p.add_argument("-v", "--verbose", action="count", default=default,
                   help="print the notes a study makes for itself too")


def _version() -> str:
    """"cosim 0.1.0 (railcosim; fmpy 0.3.x, Python 3.11.x)"."""
    import platform
    from importlib.metadata import PackageNotFoundError, version
    try:
        ours = version("railcosim")
    except PackageNotFoundError:
        ours = "unknown (not installed)"
    try:
        fmpy = version("fmpy")
    except PackageNotFoundError:
        fmpy = "not installed"
    return f"cosim {ours} (railcosim; fmpy {fmpy}, Python {platform.python_version()})"


def _command_of(argv: list[str]) -> str | None:
    """The subcommand named on the command line (its first word that is not an option), if known."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in SUBCOMMANDS else None


def _study(args, with_vehicle: bool = True, default_scenarios=None):
    from .engine.overrides import parse_overrides
    from .study.model.config import DEFAULT_ALGORITHM, DEFAULT_SCENARIOS, StudyConfig
    vehicle, speed, dof = (args.vehicle, args.speed_kmh, args.dof) if with_vehicle else (None, None, None)
    scenarios = tuple(args.scenarios) if args.scenarios else (default_scenarios or DEFAULT_SCENARIOS)
    return StudyConfig(args.ssp, scenarios=scenarios,
                       seed=args.seed, vehicle=vehicle, dof=dof,
                       speed_m_per_s=None if speed is None else speed / 3.6,
                       stop_time=args.stop_time, step_size=args.step_size,
                       algorithm=args.algorithm or DEFAULT_ALGORITHM,
                       overrides=parse_overrides(args.overrides, "--set"), active=parse_overrides(args.active, "--active"),
                       replace=_replacements(args.replace))


def _replacements(specs: list[str]) -> dict[str, Path]:
    out = {}
    for spec in specs:
        comp, sep, path = spec.partition("=")
        if not sep or not comp or not path:
            raise ValueError(f"--replace {spec!r} is not allowed: must be COMPONENT=FMU, e.g. controller=MyController.fmu")
        out[comp.strip()] = Path(path.strip())
    return out


def _compare_study_options(args):
    from controller import ELECTROMECHANICAL_ACTUATOR, ActuatorSpec
    from .study.drivers.compare import DEMO_VEHICLES, CompareOptions, VehicleSpec
    vehicles = (tuple(VehicleSpec(name, args.dof) for name in args.vehicles) if args.vehicles
                else tuple(VehicleSpec(v.name, args.dof if args.dof is not None else v.dof) for v in DEMO_VEHICLES))
    actuator = ActuatorSpec(f"{args.force_limit_n / 1e3:g} kN, {args.bandwidth_hz:g} Hz",
                            force_limit_n=args.force_limit_n, bandwidth_hz=args.bandwidth_hz)
    if (actuator.force_limit_n, actuator.bandwidth_hz) == (ELECTROMECHANICAL_ACTUATOR.force_limit_n,
                                                           ELECTROMECHANICAL_ACTUATOR.bandwidth_hz):
        actuator = ELECTROMECHANICAL_ACTUATOR
    try:
        bandwidths = tuple(float(x) for x in args.bandwidths.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"--bandwidths {args.bandwidths!r} is not allowed: must be numbers [Hz] separated by "
                         "commas") from None
    return CompareOptions(vehicles=vehicles, actuator=actuator, speed_kmh=args.speed_kmh, seeds=args.seeds,
                          robustness_scenarios=tuple(args.robustness_scenarios) if args.robustness_scenarios else None,
                          bandwidths_hz=bandwidths, error_estimate=args.error_estimate, workers=args.workers,
                          engine=args.engine, csv=args.csv, progress=_progress())


def cmd_run(args) -> int:
    from .engine.master import RunConfig, check_run, checked_system, result_shape, run
    from .engine.overrides import parse_overrides, reconcile
    from .engine.recorders import make_recorder
    from .engine.results import RunResult, check_output_place, check_output_room
    config = RunConfig(args.ssp, stop_time=args.stop_time, step_size=args.step_size,
                       algorithm=args.algorithm or RunConfig.algorithm,   # the field's default
                       overrides=parse_overrides(args.overrides, "--set"), record=args.record,
                       replace=_replacements(args.replace), exchange_loop=args.exchange_loop)
    check_run(config)   # every value as the user gave it, against the FMUs, first
    config, notes = reconcile(config, checked_system(config))   # the system's own rule (one V for plant and track)
    for note in notes:
        _echo(f"note: {note}")
    made_out = not Path(args.out).exists()
    csv_path, _ = check_output_place(args.out, args.name)   # before the run, not after it
    try:
        check_output_room(args.out, *result_shape(config))
    except ValueError:
        _remove_if_empty(args.out, made_out)
        raise
    recorder = make_recorder(args.recorder, csv_path, args.record)
    try:
        result = run(config, recorder=recorder)
    except KeyboardInterrupt:
        # A second signal, outside the loop: keep the rows recorded so far, marked partial.
        recorder.finish(None)
        time, data = recorder.table()
        result = RunResult(time, recorder.names, recorder.units, data, "partial",
                           "interrupted before the run ended", config.to_json(), 0.0, 0.0, interrupted=True)
    except BaseException:
        recorder.discard()
        raise
    if result.refused:   # bad input, told by the FMU itself: nothing ran, nothing is written
        recorder.discard()
        _remove_if_empty(args.out, made_out)
        raise ValueError(result.error)
    csv_path, json_path = recorder.commit(result, args.out, args.name)
    _echo(f"{result.status}: {recorder.rows} points to t = {recorder.last_time or 0:g} s "
          f"in {result.wall_time_s:.2f} s; wrote {csv_path} and {json_path}")
    if result.error:
        print(f"error: {result.error}", file=sys.stderr)
        return EXIT_INTERRUPTED if result.interrupted else 1
    return 0


def _remove_if_empty(folder: Path, made_here: bool) -> None:
    """Remove the output folder a refused command made, if nothing is in it."""
    if made_here:
        try:
            Path(folder).rmdir()
        except OSError:   # not empty, or gone
            pass


def cmd_compare(args) -> int:
    from .study.drivers.compare import compare
    path = compare(_study(args, with_vehicle=False), args.out, _compare_study_options(args), echo=_echo,
                   note=_detail)
    _echo(f"report written: {path}")
    return 0


def cmd_sweep(args) -> int:
    from .study.drivers.sweep import sweep
    study = _study(args, default_scenarios=SWEEP_SCENARIOS)
    with _runner(args) as runner:
        path = sweep(study, args.vary, args.out, engine=args.engine, echo=_echo, design=args.design,
                     samples=args.samples, design_seed=args.design_seed, resume=args.resume, plots=args.plots,
                     runner=runner)
    _echo(Path(path).read_text())
    _echo(f"written: {path}, {Path(path).with_suffix('.csv')} and {Path(path).parent / 'passive.csv'}")
    return 1 if _lost_rows(Path(path).with_suffix(".csv")) else 0   # the study is not complete: --resume


def _lost_rows(table: Path) -> int:
    """The rows of a study's table whose runs no worker finished (status "lost")."""
    import csv
    with open(table, newline="") as f:
        return sum(1 for row in csv.DictReader(f) if row.get("status") == "lost")


def cmd_tune(args) -> int:
    from .study.drivers.tune import DEFAULT_TUNED, TuneConfig, tune
    config = TuneConfig(tuned=tuple(args.tuned or DEFAULT_TUNED),
                        laws=tuple(l.strip() for l in (args.laws or "").split(",") if l.strip()),
                        over=tuple(args.over), objective=args.objective, max_force_n=args.max_force_n,
                        max_power_w=args.max_power_w, max_stroke_m=args.max_stroke_m, popsize=args.popsize,
                        generations=args.generations, seed=args.tune_seed)
    with _runner(args) as runner:
        result = tune(_study(args, default_scenarios=SWEEP_SCENARIOS), config, args.out, engine=args.engine,
                      echo=_echo, resume=args.resume, runner=runner)
    _echo(f"written: {result.markdown}, {result.plot} and the tables beside them")
    return 0 if result.chosen is not None else 1


def _contact_values(specs: list[str]) -> dict:
    """--contact NAME=VALUE ... -> {name: float}, names among plant.contact.ContactInputs's."""
    from plant.contact import ContactInputs
    known = [f.name for f in dataclasses.fields(ContactInputs) if f.name != "source"]
    out = {}
    for spec in specs:
        name, sep, text = spec.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(f"--contact {spec!r} is not allowed: must be NAME=VALUE, e.g. creep_factor=0.8")
        if name not in known:
            raise ValueError(f"--contact {name}: no such contact input; contact inputs: {known}")
        try:
            out[name] = float(text)
        except ValueError:
            raise ValueError(f"--contact {spec!r} is not allowed: the value must be a number") from None
    return out


def _stability_vehicle(args):
    """The vehicle of `cosim stability`: the preset, its creep from --creep and --contact, --set and --dof."""
    import plant
    from .engine.overrides import parse_overrides
    vehicle = args.vehicle or "paper"
    values = _only_component(parse_overrides(args.overrides, "--set"), "plant", "--set")
    if "V" in values:   # each speed of the grid is the vehicle's V in turn
        raise ValueError(f"--set: plant.V = {values['V']!r} is not allowed in stability: the speeds are those of "
                         "--speeds [km/h]")
    if args.dof is not None:
        values["dof"] = args.dof
    contact = _contact_values(args.contact)
    creep = args.creep or ("contact" if contact else plant.PRESET_CREEP[vehicle])
    if contact and creep != "contact":
        raise ValueError(f"--contact {args.contact[0]!r} and --creep {creep!r} are not allowed together: contact "
                         "inputs need --creep contact")
    return vehicle, plant.preset(vehicle, creep=creep, contact=contact or None, **values), creep, contact


def cmd_stability(args) -> int:
    from controller import ControllerParameters
    from .engine.overrides import parse_overrides
    from .study.model import stability
    from .study.output.stability_plots import summary_text, write_stability
    vehicle, p, creep, contact = _stability_vehicle(args)
    speeds = stability.parse_speeds_kmh(args.speeds)
    axes = {}
    for key, option, example, default in (
            ("conicities", "--conicity", "0.05,0.1,0.3", stability.DEFAULT_CONICITIES),
            ("creep_factors", "--creep-factor", "0.6:1.0:0.1", stability.DEFAULT_CREEP_FACTORS),
            ("yaw_damping_factors", "--yaw-damping-factor", "0.5,1,2", stability.DEFAULT_YAW_DAMPING_FACTORS)):
        text = getattr(args, option[2:].replace("-", "_"))
        axes[key] = default if text is None else stability.parse_values(text, option, example)
        if text is not None and args.no_map:
            raise ValueError(f"{option} {text!r} and --no-map are not allowed together: the axis is the map's")
    controller = None
    if args.passive_only and args.active:
        raise ValueError(f"--active {args.active[0]!r} and --passive-only are not allowed together: the passive "
                         "analysis has no controller")
    if not args.passive_only:
        values = _only_component(parse_overrides(args.active, "--active"), "controller", "--active")
        known = sorted(f.name for f in dataclasses.fields(ControllerParameters))
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise ValueError(f"--active controller.{unknown[0]}: no such controller parameter; parameters: {known}")
        # the study's loop by default: this vehicle's gains by the design rule, ideal actuator
        from .study.model.design import design_controller
        controller = ControllerParameters(**(design_controller(p).controller_values() | values))
    report = stability.analyse(p, speeds, controller, vehicle=vehicle)
    report["vehicle"] |= {"creep": creep, "contact": contact}
    if not args.no_map:
        report["map"] = stability.stability_map(p, speeds, controller, **axes)
    paths = write_stability(report, args.out)
    _echo(summary_text(report))
    _echo("written: " + ", ".join(str(path) for path in paths))
    return 0


def _only_component(overrides: dict, component: str, option: str) -> dict:
    other = sorted(set(overrides) - {component})
    if other:
        raise ValueError(f"{option} {other[0]}.…: only {component}.VARIABLE is allowed here")
    return dict(overrides.get(component, {}))


def cmd_validate(args) -> int:
    from .engine.validation import validate_path
    report = validate_path(args.ssp)
    for line in report.lines:
        _echo(line)
    for text in report.warnings:
        print(f"warning: {text}", file=sys.stderr)
    for p in report.problems:
        print(f"problem: {p}", file=sys.stderr)
    return 0 if report.ok else 1


EXIT_INTERRUPTED = 130   # the shell's code for a process ended by SIGINT (128 + the signal's number)

COMMANDS = {"run": cmd_run, "compare": cmd_compare, "sweep": cmd_sweep, "tune": cmd_tune, "stability": cmd_stability,
            "validate": cmd_validate}


def _format_warning(message, category, filename, lineno, line=None) -> str:
    return f"cosim: warning: {message}\n"


def main(argv=None) -> int:
    from .engine.interrupts import signal_name, stop_signals
    argv = _negative_values_joined(sys.argv[1:] if argv is None else list(argv))
    args = build_parser(_command_of(argv)).parse_args(argv)
    VERBOSITY[0] = args.verbose - args.quiet
    if hasattr(args, "ssp"):
        try:
            missing = _missing_ssp(args)
        except ValueError as err:
            missing = str(err)
        if missing:
            print(f"cosim {args.command}: error: {missing}", file=sys.stderr)
            return 2
    formatwarning, warnings.formatwarning = warnings.formatwarning, _format_warning
    with stop_signals() as stop:
        try:
            code = COMMANDS[args.command](args)
        except (ValueError, FileNotFoundError) as err:
            print(f"cosim {args.command}: error: {err}", file=sys.stderr)
            code = 2
        except OSError as err:   # the disk, not the input: a full disk, a folder gone mid-run
            print(f"cosim {args.command}: error: writing the results failed: {err}; what was written before is "
                  "kept (a study continues with --resume once there is room)", file=sys.stderr)
            code = 1
        except KeyboardInterrupt:   # what was computed is written already (marked partial)
            code = EXIT_INTERRUPTED
        finally:
            warnings.formatwarning = formatwarning
    if stop.signal is not None or code == EXIT_INTERRUPTED:
        signum = stop.signal if stop.signal is not None else signal.SIGINT
        _say(f"cosim {args.command}: stopped by {signal_name(signum)}; what was computed is kept, marked partial")
        return 128 + int(signum)
    return code


def _missing_ssp(args) -> str | None:
    """Sets ``args.ssp`` to the default system file of ``--flavour`` where none was given (here,
    else in the checkout); the reason it cannot be used, or None. A missing default and a missing
    path of the user's get their own message; a path and --flavour together are refused."""
    flavour = getattr(args, "flavour", None)
    if args.ssp is not None:
        if flavour is not None:
            raise ValueError(f"--flavour {flavour!r} and ssp = {str(args.ssp)!r} are not allowed together: --flavour "
                             "chooses the system file when none is named")
        return None if Path(args.ssp).exists() else f"{args.ssp} does not exist (the file given)"
    default = SYSTEM_FILES[flavour or DEFAULT_FLAVOUR]
    for candidate in (default, CHECKOUT / default):
        if candidate.exists():
            args.ssp = candidate
            return None
    return (f"no system file given, and the default {default} is neither here ({Path.cwd()}) nor in the "
            f"railcosim checkout ({CHECKOUT}): run `make fmus` in the checkout, or name an .ssp")


def _negative_values_joined(argv: list[str]) -> list[str]:
    """``--speeds -100:100:10`` as ``--speeds=-100:100:10``: argparse takes a value that starts
    with '-' and is not a plain number for an option of its own, and its message then names no
    value; joined, the value reaches the option's own check, which names both."""
    out: list[str] = []
    for word in argv:
        if (out and out[-1].startswith("--") and "=" not in out[-1] and len(word) > 1 and word[0] == "-"
                and (word[1].isdigit() or word[1] == ".")):
            out[-1] = f"{out[-1]}={word}"
        else:
            out.append(word)
    return out


def _say(text: str) -> None:
    """A last line on stderr, which a hang-up (SIGHUP) may have closed."""
    try:
        print(text, file=sys.stderr)
    except OSError:
        pass


if __name__ == "__main__":
    raise SystemExit(main())
