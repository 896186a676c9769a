"""The native FMUs in hosts other than this test session, each run in a temporary folder outside
the repository (docs/native.md, "Hosts"):

- fmpy in a venv that holds fmpy and its own requirements only: no scipy, not the project
  (made once under build/ like the other test venvs, from this environment's installed copies:
  `c_host_helpers.venv_of_installed`), FMI 2.0 and FMI 3.0;
- the project's C host (tests/interop/c_host.c, an FMI 2.0 host) with PATH as its whole
  environment: no Python anywhere; and the same host compiled for Windows with mingw-w64,
  running the win64 DLLs under Wine (skipped, with the reason, without either);
- OSP libcosim (libcosimpy) on a native `.ssp` written here: the native plant and controller and
  the native track where the build has one (else the pythonfmu track), against our master on
  the same file.

Every host gives the numbers of fmpy in this process bit for bit (no BLAS, no Python in the
native FMUs: nothing else that could round differently), except libcosim, whose time arithmetic
(integer nanoseconds) differs from our master's in the last bits (tests/test_interop_libcosim.py).
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from packaging.utils import canonicalize_name

from c_host_helpers import (RUNS, STEPS, cases_and_specs, compile_c_host, parse, requirement_closure,
                            run_fmpy_host, run_host, venv_of_installed)
from cosim.engine.master import RunConfig, run
from fmus.c import build
from cosim.study.model.system import SSP_STEP_S, write_system_ssp
from libcosim_helpers import PLANT_FORCES, run_libcosim_time_series, with_the_points_inputs

ROOT = Path(__file__).resolve().parents[2]
MODELS = tuple(m.model_identifier for m in build.NATIVE_MODELS)
#: The hosts' whole environment: no PYTHON* variable, no LD_PRELOAD, nothing of this session.
CLEAN_ENV = {"PATH": "/usr/bin:/bin"}


def outside_the_repository(folder: Path) -> Path:
    assert ROOT not in folder.resolve().parents, folder
    return folder


@pytest.fixture(scope="module")
def native_cases(native_fmu_dir, native_fmi3_dir, tmp_path_factory):
    """{FMI version: (cases, spec files)} of the native plant and controller, extracted into a
    temporary folder."""
    work = outside_the_repository(tmp_path_factory.mktemp("native_hosts"))
    return {"2.0": cases_and_specs(native_fmu_dir, work / "fmi2", MODELS),
            "3.0": cases_and_specs(native_fmi3_dir, work / "fmi3", MODELS)}


@pytest.fixture(scope="module")
def in_process(native_cases) -> dict:
    """fmpy in this process, the same calls as the hosts: {(version, model): outputs}."""
    return {(version, case.model): case.run_with_fmpy()
            for version, (cases, _) in native_cases.items() for case in cases}


# --- fmpy in a venv with fmpy only ----------------------------------------------------------------

@pytest.fixture(scope="module")
def fmpy_only_venv() -> Path:
    """A venv with this session's fmpy and what fmpy itself requires, nothing else."""
    return venv_of_installed("fmpy-only", ["fmpy"])


def test_the_fmpy_venv_has_no_scipy_and_no_project(fmpy_only_venv, tmp_path):
    probe = ("import importlib.util as u, importlib.metadata as md; print(*(u.find_spec(m) is not None "
             "for m in ('fmpy', 'scipy', 'fmus', 'cosim', 'plant', 'controller', 'pythonfmu'))); "
             "print(*(d.metadata['Name'] for d in md.distributions()))")
    done = subprocess.run([str(fmpy_only_venv), "-I", "-c", probe], capture_output=True, text=True, env=CLEAN_ENV,
                          cwd=outside_the_repository(tmp_path), check=True)
    found, distributions = done.stdout.splitlines()
    assert found.split() == ["True"] + ["False"] * 6, done.stdout
    # exactly fmpy and its requirements (numpy among them), as installed here
    distributions = sorted(canonicalize_name(name) for name in distributions.split())
    assert distributions == sorted(requirement_closure(["fmpy"])), distributions
    assert "numpy" in distributions and "scipy" not in distributions


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fmpy_without_scipy_or_the_project_runs_the_native_fmus(fmpy_only_venv, native_cases, in_process, version):
    cases, specs = native_cases[version]
    done = run_fmpy_host(fmpy_only_venv, specs, CLEAN_ENV)     # in the specs' (temporary) folder
    assert done.returncode == 0, done.stderr[-3000:]
    results = parse(done.stdout)
    for case in cases:
        for k in range(1, RUNS + 1):
            assert np.array_equal(results[(case.model, k)], in_process[(version, case.model)]), (case.model, k)


def test_fmi3_and_fmi2_give_the_same_numbers_in_every_host(in_process):
    for model in MODELS:
        assert np.ptp(in_process[("2.0", model)], axis=0).max() > 0
        assert np.array_equal(in_process[("3.0", model)], in_process[("2.0", model)]), model


# --- the project's C host -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    exe = compile_c_host(outside_the_repository(tmp_path_factory.mktemp("native_c_host")) / "c_host")
    if exe is None:
        pytest.skip("no C compiler")
    return exe


def test_the_c_host_runs_the_native_fmus_with_no_python(c_host, native_cases, in_process):
    cases, specs = native_cases["2.0"]
    done = run_host(c_host, specs, CLEAN_ENV)   # no RAILCOSIM_PYTHON: the native FMUs start no Python
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stderr == "" and done.stdout.splitlines()[-1] == "exit", done.stderr[-3000:]
    results = parse(done.stdout)
    for case in cases:
        assert results[(case.model, 1)].shape == (STEPS + 1, len(case.outputs))
        for k in range(1, RUNS + 1):
            assert np.array_equal(results[(case.model, k)], in_process[("2.0", case.model)]), (case.model, k)


# --- the win64 DLL in the C host built for Windows, under Wine ----------------------------------

def wine() -> str | None:
    """Wine's 64-bit loader: the `wine64` or `wine` command, or Debian's wine64 package's."""
    for candidate in (shutil.which("wine64"), shutil.which("wine"), "/usr/lib/wine/wine64"):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


@pytest.fixture(scope="module")
def windows_c_host(tmp_path_factory) -> Path:
    mingw = build.find_compiler(build.WIN64)
    if mingw is None:
        pytest.skip(build.skip_message(build.WIN64))
    if wine() is None:
        pytest.skip("Wine is not installed (Debian: apt-get install wine64): the win64 DLL is not run")
    return compile_c_host(outside_the_repository(tmp_path_factory.mktemp("windows_c_host")) / "c_host.exe", mingw)


def test_the_win64_dll_runs_in_a_windows_host_to_the_linux_numbers(windows_c_host, native_cases, in_process):
    """The C host compiled with mingw-w64 loads each FMU's win64 DLL (LoadLibrary), under Wine:
    the linux64 binary's numbers (the same sources, -ffp-contract=off), twice in one process.
    The Wine prefix is made once under build/ (it takes a while)."""
    cases, _ = native_cases["2.0"]
    env = {**CLEAN_ENV, "WINEPREFIX": str(ROOT / "build" / "wine-prefix"), "WINEDEBUG": "-all",
           "HOME": str(windows_c_host.parent)}
    specs = []
    for case in cases:
        dll = case.unzip / "binaries" / "win64" / f"{case.model}.dll"
        specs.append("Z:" + str(case.write_spec(case.unzip.parent / f"{case.model}.win64.spec", so=f"Z:{dll}")))
    done = subprocess.run([wine(), str(windows_c_host), *specs], env=env, capture_output=True, text=True,
                          timeout=600, cwd=windows_c_host.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.splitlines()[-1] == "exit"
    results = parse(done.stdout)
    differences = {}
    for case in cases:
        ours, reference = results[(case.model, 1)], in_process[("2.0", case.model)]
        assert np.array_equal(results[(case.model, 2)], ours), case.model
        differences[case.model] = float(np.max(np.abs(ours - reference) / np.max(np.abs(reference), axis=0)))
    print("win64 under Wine against linux64, largest difference relative to each output's peak:", differences)
    # the plant and the controller use +, -, *, / and exp only: bit for bit; the track's
    # synthesis calls sin, cos, sqrt and log, which the Windows C runtime rounds in its own way
    assert differences["VehiclePlant"] == differences["SkyhookController"] == 0.0, differences
    assert max(differences.values()) <= 1e-12, differences


# --- libcosim on a native .ssp --------------------------------------------------------------------

LIBCOSIM_STEPS = round(0.1 / SSP_STEP_S)        # 0.1 s at the .ssd's step
COMPARED = ["plant.y_c", "plant.a_y_c", "controller.F_front", "plant.v_body_front", "track.y_a_1"]
RELATIVE_TOLERANCE = 1e-12                       # of the series' peak: libcosim's time arithmetic


@pytest.fixture(scope="module")
def native_ssp(native_fmu_dir, fmu_dir, tmp_path_factory) -> tuple[Path, str]:
    """RailVehicle.ssp (the paper scenario) on the native plant and controller, and the native
    track where the build has one; the track's flavour."""
    folder = outside_the_repository(tmp_path_factory.mktemp("native_ssp"))
    for model in MODELS:
        shutil.copyfile(native_fmu_dir / f"{model}.fmu", folder / f"{model}.fmu")
    native_track = native_fmu_dir / "TrackIrregularity.fmu"
    track = native_track if native_track.is_file() else fmu_dir / "TrackIrregularity.fmu"
    shutil.copyfile(track, folder / "TrackIrregularity.fmu")
    return write_system_ssp(folder, folder / "RailVehicle_native.ssp"), \
        "native" if track == native_track else "pythonfmu"


def test_libcosim_runs_the_native_ssp_as_our_master_does(native_ssp):
    ssp, track_flavour = native_ssp
    print(f"\nnative .ssp: native plant and controller, {track_flavour} track")
    names = sorted(set(COMPARED) | set(PLANT_FORCES))
    result, log = run_libcosim_time_series(ssp, LIBCOSIM_STEPS, names, cwd=ssp.parent)
    assert result["ok"] and result["error_code"] == 0, log[-2000:]
    assert result["current_time"] == LIBCOSIM_STEPS * round(SSP_STEP_S * 1e9)
    series = {name: np.array(result["series"][name]["values"]) for name in names}
    assert np.ptp(series["plant.y_c"]) > 1e-6 and np.ptp(series["controller.F_front"]) > 1.0   # an active run
    ours = run(RunConfig(ssp, stop_time=LIBCOSIM_STEPS * SSP_STEP_S, algorithm="jacobi", record=COMPARED,
                         progress=False))
    assert ours.status == "complete", ours.error
    theirs = with_the_points_inputs(series, COMPARED)
    differences = {}
    for name in COMPARED:
        reference = ours.column(name)[1:LIBCOSIM_STEPS]
        differences[name] = float(np.max(np.abs(theirs[name] - reference)) / np.max(np.abs(reference)))
    print("libcosim against our master (Jacobi), largest difference relative to the peak:",
          {name: f"{d:.1e}" for name, d in differences.items()})
    assert max(differences.values()) <= RELATIVE_TOLERANCE, differences
