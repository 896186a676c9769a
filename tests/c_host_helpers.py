"""The project's C host (tests/interop/c_host.c) for the tests: compiling it, the spec of one
FMU's run, running it and reading its output. The host and its spec format are described in
c_host.c; tests/test_interop_c_host.py compares its numbers with fmpy's."""
from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmus.crosscheck import exercise_inputs
from fmus.pythonfmu_binary.build import fmi_headers_dir

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
STEPS, H = 500, 1e-3
RUNS = 2

# Non-default parameters, so that the host's fmi2SetInteger/fmi2SetReal are seen to work.
PARAMETERS = {
    "VehiclePlant": {"preset": 0, "dof": 17, "V": 70.0, "c2y": 4.0e4},   # 17 DOF: every output moves
    "SkyhookController": {"law": 4, "C_front": 8.0e4, "C_rear": 9.0e4, "tau_s": 0.01, "highpass_hz": 0.5},
    "TrackIrregularity": {"spectrum": 2, "seed": 7, "V": 70.0},
}


def compile_c_host(dest: Path, cc: str | None = None) -> Path:
    """tests/interop/c_host.c compiled with gcc (or cc; or the compiler `cc`, e.g. mingw-w64's
    for a Windows host) and fmpy's FMI 2.0 headers into `dest`; None without a C compiler. Its
    warnings fail: the host is an example for users."""
    cc = cc or shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        return None
    windows = "mingw" in Path(cc).name
    done = subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Wextra", f"-I{fmi_headers_dir()}",
                           str(HERE / "interop" / "c_host.c"), "-o", str(dest), *([] if windows else ["-ldl"])],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "warning" not in done.stderr, done.stderr
    return dest


#: The linux binaries/ folder of each FMI version (FMI 3.0 names it by architecture and OS).
LINUX_BINARIES = {"2.0": "linux64", "3.0": "x86_64-linux"}
#: The FMI types of a Real and an Integer variable, by version.
REAL_TYPES, INTEGER_TYPES = ("Real", "Float64"), ("Integer", "Int32")


class Case:
    """One FMU (FMI 2.0 or 3.0): its fresh extraction, the chosen parameters and inputs, the
    spec for c_host (an FMI 2.0 host) and for FMPY_HOST (either version, told by the binary's
    folder)."""

    def __init__(self, fmu: Path, work: Path):
        self.md = read_model_description(str(fmu))
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self.model = self.md.coSimulation.modelIdentifier
        self.unzip = work / self.model
        with zipfile.ZipFile(fmu) as archive:       # fresh: no __pycache__ yet
            archive.extractall(self.unzip)
        self.so = self.unzip / "binaries" / LINUX_BINARIES[self.md.fmiVersion] / f"{self.model}.so"
        self.so.chmod(0o755)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.parameters = PARAMETERS[self.model]
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        time = np.arange(STEPS) * H                  # the same doubles as (double)k * h in C
        values = exercise_inputs(self.md, time)
        self.inputs = list(values)
        self.data = np.column_stack([values[n] for n in self.inputs]) if self.inputs else np.zeros((STEPS, 0))

    def vr(self, name):
        return self.variables[name].valueReference

    def write_spec(self, path: Path, so: str | None = None) -> Path:
        """The spec file for c_host; `so`: another binary to load (default: the linux one)."""
        integers = [(self.vr(n), v) for n, v in self.parameters.items() if self.variables[n].type in INTEGER_TYPES]
        reals = [(self.vr(n), v) for n, v in self.parameters.items() if self.variables[n].type in REAL_TYPES]
        lines = [f"model {self.model}", f"so {so or self.so}", f"uri {(self.unzip / 'resources').as_uri()}",
                 f"guid {self.md.guid}", f"runs {RUNS}", f"steps {STEPS} {H!r}",
                 f"integers {len(integers)} " + " ".join(f"{vr} {int(v)}" for vr, v in integers),
                 f"reals {len(reals)} " + " ".join(f"{vr} {float(v)!r}" for vr, v in reals),
                 f"inputs {len(self.inputs)} " + " ".join(str(self.vr(n)) for n in self.inputs),
                 f"outputs {len(self.outputs)} " + " ".join(str(self.vr(n)) for n in self.outputs),
                 "data"]
        lines += [" ".join(repr(float(x)) for x in row) for row in self.data]   # repr round-trips
        lines.append("end")
        path.write_text("\n".join(lines) + "\n")
        return path

    def run_with_fmpy(self, parameters: dict | None = None) -> np.ndarray:
        """The same calls as c_host, through fmpy's FMU2Slave, on a copy of the extraction
        (parameters None: the chosen ones)."""
        parameters = self.parameters if parameters is None else parameters
        slave_dir = Path(str(self.unzip) + "_fmpy")
        shutil.copytree(self.unzip, slave_dir)
        kind = FMU3Slave if self.fmi3 else FMU2Slave
        slave = kind(guid=self.md.guid, unzipDirectory=str(slave_dir), modelIdentifier=self.model,
                     instanceName=self.model)
        set_real = slave.setFloat64 if self.fmi3 else slave.setReal
        get_real = slave.getFloat64 if self.fmi3 else slave.getReal
        try:
            slave.instantiate()
            if not self.fmi3:
                slave.setupExperiment(startTime=0.0, stopTime=STEPS * H)
            for name, value in parameters.items():
                if self.variables[name].type in INTEGER_TYPES:
                    (slave.setInt32 if self.fmi3 else slave.setInteger)([self.vr(name)], [value])
                else:
                    set_real([self.vr(name)], [value])
            if self.fmi3:
                slave.enterInitializationMode(startTime=0.0, stopTime=STEPS * H)
            else:
                slave.enterInitializationMode()
            slave.exitInitializationMode()
            out_vrs = [self.vr(n) for n in self.outputs]
            in_vrs = [self.vr(n) for n in self.inputs]
            rows = []
            for k in range(STEPS):
                if in_vrs:
                    set_real(in_vrs, list(self.data[k]))
                rows.append(get_real(out_vrs))
                slave.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            rows.append(get_real(out_vrs))
            slave.terminate()
            slave.freeInstance()         # fmpy unloads the library here too
            slave = None
        finally:
            if slave is not None:
                slave.freeLibrary()
            shutil.rmtree(slave_dir, ignore_errors=True)
        return np.array(rows)


def cases_and_specs(fmu_dir: Path, work: Path, models=tuple(PARAMETERS)) -> tuple[list[Case], list[str]]:
    """A Case for each FMU of `models` (default: every one of PARAMETERS) in `fmu_dir` (fresh
    extractions under `work`) and the path of its spec file."""
    cases = [Case(fmu_dir / f"{model}.fmu", work) for model in models]
    return cases, [str(case.write_spec(work / f"{case.model}.spec")) for case in cases]


def run_host(c_host: Path, specs: list[str], env: dict) -> subprocess.CompletedProcess:
    assert not any(k.startswith("PYTHON") or k == "LD_PRELOAD" for k in env)
    return subprocess.run([str(c_host), *specs], env=env, capture_output=True, text=True, timeout=120,
                          cwd=Path(specs[0]).parent)


def parse(stdout: str) -> dict[tuple[str, int], np.ndarray]:
    rows: dict[tuple[str, int], list] = {}
    for line in stdout.splitlines():
        if line == "exit":
            continue
        model, run, k, *values = line.split()
        key = (model, int(run.removeprefix("run=")))
        rows.setdefault(key, [])
        assert int(k.removeprefix("k=")) == len(rows[key])
        rows[key].append([float(v) for v in values])
    return {key: np.array(value) for key, value in rows.items()}




#: The C host's runs through fmpy, for an interpreter other than the tests' own: reads the same
#: spec files, makes the same calls in the same order and prints the same lines (repr of each
#: double, which round-trips as %.17g does). Needs only fmpy in that interpreter. An FMU whose
#: binary is in binaries/x86_64-linux is an FMI 3.0 one: the same calls in FMI 3.0.
FMPY_HOST = '''
import sys
from pathlib import Path
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.fmi3 import FMU3Slave

for spec_path in sys.argv[1:]:
    t = Path(spec_path).read_text().split()
    take = lambda key: t[t.index(key) + 1]
    def pairs(key, cast):
        i = t.index(key); n = int(t[i + 1])
        return [(int(t[i + 2 + 2 * j]), cast(t[i + 3 + 2 * j])) for j in range(n)]
    def refs(key):
        i = t.index(key); n = int(t[i + 1])
        return [int(v) for v in t[i + 2:i + 2 + n]]
    model, so, guid = take("model"), Path(take("so")), take("guid")
    runs, steps, h = int(take("runs")), int(take("steps")), float(t[t.index("steps") + 2])
    integers, reals, inputs, outputs = pairs("integers", int), pairs("reals", float), refs("inputs"), refs("outputs")
    data = [float(v) for v in t[t.index("data") + 1:t.index("end")]]
    fmi3 = so.parent.name == "x86_64-linux"
    for run in range(1, runs + 1):
        # a slave per run: fmpy's freeInstance unloads the library (the C host's dlclose)
        slave = (FMU3Slave if fmi3 else FMU2Slave)(guid=guid, unzipDirectory=str(so.parent.parent.parent),
                                                   modelIdentifier=model, instanceName=model)
        set_real = slave.setFloat64 if fmi3 else slave.setReal
        get_real = slave.getFloat64 if fmi3 else slave.getReal
        slave.instantiate()
        if not fmi3:
            slave.setupExperiment(startTime=0.0, stopTime=steps * h)
        if integers:
            (slave.setInt32 if fmi3 else slave.setInteger)([vr for vr, _ in integers], [v for _, v in integers])
        if reals:
            set_real([vr for vr, _ in reals], [v for _, v in reals])
        if fmi3:
            slave.enterInitializationMode(startTime=0.0, stopTime=steps * h)
        else:
            slave.enterInitializationMode()
        slave.exitInitializationMode()
        m = len(inputs)
        for k in range(steps + 1):
            if k < steps and m:
                set_real(inputs, data[k * m:(k + 1) * m])
            print(model, f"run={run}", f"k={k}", *(repr(v) for v in get_real(outputs)))
            if k < steps:
                slave.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
        slave.terminate()
        slave.freeInstance()
print("exit")
'''


def run_fmpy_host(python: Path | str, specs: list[str], env: dict) -> subprocess.CompletedProcess:
    """FMPY_HOST on `specs` in the interpreter `python`, isolated (-I: no PYTHON* variables, no
    user site, not the current folder) with `env` as its whole environment."""
    return subprocess.run([str(python), "-I", "-c", FMPY_HOST, *specs], env=env, capture_output=True,
                          text=True, timeout=300, cwd=Path(specs[0]).parent)


def cached_venv(label: str, base: str, pins: list[str]) -> Path:
    """The python of a venv made from the interpreter `base` with exactly `pins` installed (pip
    from the package index, wheels only), made once under build/ (ignored by git) and reused
    while its recipe is the same: recipe.json, written last, marks a complete venv.

    The venv has no pip of its own: this session's pip installs into it (`--python`), and
    compiles no bytecode (`--no-compile`; the venv's Python compiles what it imports, when it
    imports it): ensurepip and compiling every module of scipy were 6 of the 10 s it took."""
    def install(python: Path) -> None:
        done = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet",
                               "--disable-pip-version-check", "--only-binary=:all:", "--no-compile", *pins],
                              capture_output=True, text=True, timeout=1200)
        assert done.returncode == 0, f"pip could not install {pins}:\n{done.stderr[-3000:]}"
    return _venv_once(label + "-" + "-".join(p.replace("==", "") for p in pins), base,
                      json.dumps({"base": base, "pins": pins}), install)


def _venv_once(name: str, base: str, recipe: str, fill) -> Path:
    """The python of the venv build/fmu-python-venvs/`name` (no pip of its own) made from the
    interpreter `base` and filled by `fill(its python)`, once: recipe.json, written last, marks a
    complete venv of `recipe`; another recipe, or none, and it is made again."""
    folder = ROOT / "build" / "fmu-python-venvs" / name
    python, marker = folder / "bin" / "python", folder / "recipe.json"
    if marker.is_file() and marker.read_text() == recipe:
        return python
    shutil.rmtree(folder, ignore_errors=True)      # a venv's scripts name its folder: made in place
    subprocess.run([base, "-m", "venv", "--without-pip", str(folder)], check=True, capture_output=True, timeout=300)
    fill(python)
    partial = marker.with_suffix(".partial")
    partial.write_text(recipe)
    os.replace(partial, marker)
    return python


def requirement_closure(names: list[str]) -> dict[str, importlib.metadata.Distribution]:
    """The distributions `names` and everything they require (no extras), as installed in this
    environment, by canonical name."""
    from packaging.requirements import Requirement
    from packaging.utils import canonicalize_name
    found: dict[str, importlib.metadata.Distribution] = {}
    todo = list(names)
    while todo:
        name = canonicalize_name(todo.pop())
        if name in found:
            continue
        found[name] = importlib.metadata.distribution(name)
        for line in found[name].requires or []:
            requirement = Requirement(line)
            if requirement.marker is None or requirement.marker.evaluate({"extra": ""}):
                todo.append(requirement.name)
    return found


def venv_of_installed(label: str, names: list[str]) -> Path:
    """The python of a venv (no pip) from this interpreter's base installation that holds the
    distributions `names` and their requirements, copied from this environment's site-packages
    (the same versions and files the tests run, without pip and the package index; hard links
    where the file system allows), and nothing else; made once under build/ and reused while
    the versions are the same. A file a distribution installed outside site-packages (a console
    script) is not copied."""
    closure = requirement_closure(names)
    base = str(Path(sys.base_prefix) / "bin" / f"python{sys.version_info[0]}.{sys.version_info[1]}")

    def copy(python: Path) -> None:
        site = Path(subprocess.run([str(python), "-I", "-c",
                                    "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                   check=True, capture_output=True, text=True).stdout.strip())
        for dist in closure.values():
            origin = Path(dist.locate_file("")).resolve()
            for file in dist.files or []:
                source = Path(dist.locate_file(file)).resolve()
                if origin not in source.parents or not source.is_file():
                    continue
                target = site / source.relative_to(origin)
                target.parent.mkdir(parents=True, exist_ok=True)
                try:
                    os.link(source, target)           # a hard link where the file system allows: instant
                except OSError:
                    shutil.copy2(source, target)
    return _venv_once(label + "-" + "-".join(f"{name}{closure[name].version}" for name in names), base,
                      json.dumps({"base": base, "copied": {name: d.version for name, d in sorted(closure.items())}}),
                      copy)
