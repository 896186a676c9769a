"""The native system file (fmus/native/RailVehicle.ssp, written by `make fmus`): the same system
as the pythonfmu one, on the three native FMUs; `--replace` between the two flavours in either
direction gives the all-pythonfmu system's run."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from cosim.cli import main as cosim_main
from cosim.engine.master import RunConfig, run
from cosim.study.model.system import SOURCES, write_system_ssp
from fmpy.util import read_csv
from fmus.c.build import GENERATION_TOOL

from .equality import STUDY_STEP_S

RUN_S = 1.0
#: The bar of a mixed system against the all-pythonfmu one, relative to each output's peak: the
#: equality tests' largest difference (5.3e-12 of the peak over the 10 s they ran until
#: 2026-12-25, with the reference's own rounding floor as large) rounded up to 1e-11; this run is 1 s.
BAR = 1e-11
CASE = {"track": {"spectrum": 2, "seed": 11}, "controller": {"law": 3, "C_front": 1.0e5, "C_rear": 1.0e5}}


@pytest.fixture(scope="module")
def python_ssp(fmu_dir):
    return write_system_ssp(fmu_dir)


@pytest.fixture(scope="module")
def native_ssp(native_fmu_dir):
    return write_system_ssp(native_fmu_dir)


def test_the_native_system_is_the_same_system_on_the_native_fmus(python_ssp, native_ssp, tmp_path):
    """One system description: the .ssd of the two files is the same text (components,
    connections, parameters, experiment); every FMU the native file packs is a native one."""
    with zipfile.ZipFile(python_ssp) as a, zipfile.ZipFile(native_ssp) as b:
        assert a.read("SystemStructure.ssd") == b.read("SystemStructure.ssd")
        assert sorted(b.namelist()) == sorted(["SystemStructure.ssd", *SOURCES.values()])
        for source in SOURCES.values():
            fmu = tmp_path / source.replace("/", "_")
            fmu.write_bytes(b.read(source))
            md = read_model_description(str(fmu))
            assert md.generationTool == GENERATION_TOOL and not md.coSimulation.needsExecutionTool, source


def _run(ssp, replace=None):
    result = run(RunConfig(ssp, stop_time=RUN_S, step_size=STUDY_STEP_S, algorithm="gauss-seidel-ramp",
                           overrides=CASE, replace=replace or {}))
    assert result.status == "complete", result.error
    return result


def _assert_same(reference, other, what):
    assert other.names == reference.names
    peak = np.abs(reference.data).max(axis=0)
    difference = np.abs(other.data - reference.data).max(axis=0)
    bad = [f"{n}: {d / p:.1e} of its peak" for n, d, p in zip(reference.names, difference, peak)
           if not d <= BAR * p]
    assert not bad, f"{what}: " + "; ".join(bad)
    assert np.abs(reference.column("controller.F_front")).max() > 10.0   # a closed loop: the skyhook force acts


@pytest.fixture(scope="module")
def reference(python_ssp):
    return _run(python_ssp)


def test_the_native_system_runs_the_pythonfmu_systems_run(reference, native_ssp):
    _assert_same(reference, _run(native_ssp), "native system")


@pytest.mark.parametrize("component", ["track", "plant", "controller"])
def test_a_pythonfmu_fmu_replaces_a_native_one_in_the_native_system(reference, native_ssp, fmu_dir, component):
    _assert_same(reference, _run(native_ssp, {component: fmu_dir / f"{SOURCES[component].split('/')[-1]}"}),
                 f"native system, pythonfmu {component}")


def test_native_fmus_replace_the_pythonfmu_ones_in_the_pythonfmu_system(reference, python_ssp, native_fmu_dir):
    replace = {c: native_fmu_dir / SOURCES[c].split("/")[-1] for c in ("track", "plant")}
    _assert_same(reference, _run(python_ssp, replace), "pythonfmu system, native track and plant")


def test_replace_on_the_command_line_between_flavours(native_ssp, fmu_dir, tmp_path):
    """`cosim run fmus/native/RailVehicle.ssp --replace plant=fmus/VehiclePlant.fmu` and the
    native system alone record the same run."""
    tables = {}
    for name, extra in (("native", []), ("mixed", ["--replace", f"plant={fmu_dir / 'VehiclePlant.fmu'}"])):
        assert cosim_main(["run", str(native_ssp), "--stop", "0.2", "--step", str(STUDY_STEP_S), *extra,
                           "--record", "plant.a_y_c", "--record", "controller.F_front", "--out", str(tmp_path),
                           "--name", name]) == 0
        tables[name] = read_csv(str(tmp_path / f"{name}.csv"))
    a, b = tables["native"], tables["mixed"]
    for column in a.dtype.names[1:]:
        assert np.abs(a[column] - b[column]).max() <= BAR * np.abs(a[column]).max(), column


# --- the study's figures ----------------------------------------------------------------------

#: `cosim compare`'s figures on the two systems agree to this, in percentage points (issue 15).
FIGURES_PP = 1e-9
#: The horizon of the figures' test [s]: the figures are compared, not judged, so a short run
#: serves (the same runs, the same figure code; each figure's inputs are the whole runs).
FIGURES_STOP_S = 1.0


def _headline_figures(ssp, vehicle):
    """The twelve figures (peak-to-peak and RMS improvement [%] of the six car body signals) of
    every scenario and actuator of `cosim compare`'s headline, for one vehicle on one system:
    the runs compare() makes (its design, its study config, its actuators)."""
    from controller import ELECTROMECHANICAL_ACTUATOR, IDEAL_ACTUATOR
    from cosim.study.drivers.compare import _vehicle_parameters, checked_run, vehicle_study_config
    from cosim.study.drivers.robustness import with_actuator
    from cosim.study.model.config import DEFAULT_SCENARIOS, StudyConfig
    from cosim.study.model.design import design_controller
    from cosim.study.output.report_model import scenario_report
    study = StudyConfig(ssp, stop_time=FIGURES_STOP_S)
    vs = vehicle_study_config(study, vehicle, design_controller(_vehicle_parameters(vehicle, study)))
    figures = {}
    for scenario in DEFAULT_SCENARIOS:
        passive = checked_run(vs.run_config(scenario, passive=True))
        for actuator in (ELECTROMECHANICAL_ACTUATOR, IDEAL_ACTUATOR):
            active = checked_run(with_actuator(vs.run_config(scenario, passive=False), actuator))
            table = scenario_report(passive, active, scenario).to_dict()["main_table"]
            for signal, row in table.items():
                for kind in ("ptp", "rms"):
                    figures[(scenario, actuator.name, signal, kind)] = row[f"{kind}_improvement_pct"]
    return figures


@pytest.mark.parametrize("name", ["paper", "high_speed"])
def test_the_native_system_gives_the_pythonfmu_systems_figures(python_ssp, native_ssp, name):
    from cosim.study.drivers.compare import DEMO_VEHICLES
    vehicle = next(v for v in DEMO_VEHICLES if v.name == name)
    python = _headline_figures(python_ssp, vehicle)
    native = _headline_figures(native_ssp, vehicle)
    assert native.keys() == python.keys() and len(python) == 2 * 2 * 12   # scenarios x actuators x twelve
    worst = max(abs(native[k] - python[k]) for k in python)
    print(f"\n{name}: the largest figure difference native - pythonfmu is {worst:.1e} pp")
    assert worst <= FIGURES_PP, {k: native[k] - python[k] for k in python if abs(native[k] - python[k]) > FIGURES_PP}
    assert max(abs(v) for v in python.values()) > 10.0   # the active suspension acts


# --- the flavour switch -----------------------------------------------------------------------

def test_each_fmus_flavour_is_read_from_its_model_description(python_ssp, native_ssp, fmu_dir):
    from cosim.study.drivers.flavours import flavour_text, fmu_flavours
    assert flavour_text(fmu_flavours(native_ssp)) == "native"
    assert flavour_text(fmu_flavours(python_ssp)) == "pythonfmu"
    mixed = fmu_flavours(native_ssp, {"plant": fmu_dir / "VehiclePlant.fmu"})
    assert mixed == {"track": "native", "plant": "pythonfmu", "controller": "native"}
    assert flavour_text(mixed) == "mixed: track native, plant pythonfmu, controller native"


@pytest.mark.parametrize("command", ["run", "compare", "sweep", "tune", "validate"])
def test_the_commands_run_the_native_system_unless_told_otherwise(command, capsys, tmp_path, monkeypatch):
    from cosim.cli import SYSTEM_FILES, _missing_ssp, build_parser
    for path in SYSTEM_FILES.values():        # both defaults present here: which one is chosen
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).touch()
    monkeypatch.chdir(tmp_path)
    extra = ["--vary", "controller.alpha=0.5"] if command == "sweep" else []
    for flavour, expected in ((None, SYSTEM_FILES["native"]), ("native", SYSTEM_FILES["native"]),
                              ("pythonfmu", SYSTEM_FILES["pythonfmu"])):
        args = build_parser(command).parse_args([command, *extra, *(["--flavour", flavour] if flavour else [])])
        assert _missing_ssp(args) is None          # found here
        assert args.ssp == expected
    assert SYSTEM_FILES == {"native": Path("fmus/native/RailVehicle.ssp"), "pythonfmu": Path("fmus/RailVehicle.ssp")}
    assert cosim_main([command, "elsewhere.ssp", *extra, "--flavour", "pythonfmu"]) == 2
    assert ("--flavour 'pythonfmu' and ssp = 'elsewhere.ssp' are not allowed together: --flavour chooses the "
            "system file when none is named") in capsys.readouterr().err
