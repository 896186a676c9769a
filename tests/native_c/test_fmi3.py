"""The FMI 3.0 variants of the native FMUs (fmus/native/fmi3/): they validate (fmpy's
validation, the FMI 3.0 schemas for modelDescription.xml and sources/buildDescription.xml),
declare the FMI 2.0 FMU's interface in FMI 3.0's words, run through fmpy's FMI 3.0 support to
the FMI 2.0 native FMU's numbers bit for bit (the same physics, inputs held over each step),
keep the FMI 3.0 state machine (a call out of order is fmi3Error with the reason logged) and
round-trip their states bit for bit. Their binaries' exports, needs and strings are tested
with the FMI 2.0 ones (test_build.py)."""
from __future__ import annotations

import ctypes
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from lxml import etree

from c_host_helpers import Case
from fmus.c import build

from .test_build import fmi3_functions

MODELS = tuple(m.model_identifier for m in build.NATIVE_MODELS)
SCHEMA = Path(build.fmi_headers_dir()).parent / "schema" / "fmi3"


@pytest.mark.parametrize("model", MODELS)
def test_the_fmi3_fmu_validates(native_fmi3_dir, model):
    assert validate_fmu(str(native_fmi3_dir / f"{model}.fmu")) == []


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("member, schema", [("modelDescription.xml", "fmi3ModelDescription.xsd"),
                                            ("sources/buildDescription.xml", "fmi3BuildDescription.xsd")])
def test_the_xml_files_follow_the_fmi3_schema(native_fmi3_dir, model, member, schema):
    xsd = etree.XMLSchema(etree.parse(str(SCHEMA / schema)))
    with zipfile.ZipFile(native_fmi3_dir / f"{model}.fmu") as archive:
        document = etree.fromstring(archive.read(member))
    assert xsd.validate(document), xsd.error_log


#: The strict compiles' objects (`build.compile_c`): a file the three FMUs hold alike (the runtime,
#: the shim) is compiled once.
STRICT_OBJECTS: dict = {}


@pytest.mark.parametrize("model", MODELS)
def test_the_build_description_lists_the_sources_that_compile(native_fmi3_dir, model, tmp_path):
    """buildDescription.xml names every C file of sources/, and those compile on their own with
    every warning an error, into a library that exports what fmi3Functions.h declares."""
    with zipfile.ZipFile(native_fmi3_dir / f"{model}.fmu") as archive:
        archive.extractall(tmp_path, [n for n in archive.namelist() if n.startswith("sources/")])
    sources = tmp_path / "sources"
    listed = [f.get("name") for f in etree.parse(str(sources / "buildDescription.xml")).iter("SourceFile")]
    assert sorted(listed) == sorted(p.name for p in sources.glob("*.c"))
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    done = build.compile_c(cc, ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC", "-shared",
                                "-fvisibility=hidden"], sources, listed, tmp_path / "out.so", ["-lm"], STRICT_OBJECTS)
    assert done.returncode == 0, done.output[-3000:]
    library = ctypes.CDLL(str(tmp_path / "out.so"))
    declared = fmi3_functions()
    missing = sorted(name for name in declared if not hasattr(library, name))
    assert declared and not missing, missing


@pytest.mark.parametrize("model", MODELS)
def test_the_fmi3_interface_is_the_fmi2_ones(native_fmu_dir, native_fmi3_dir, model):
    """Read by fmpy from both files: every variable with the same value reference, name,
    causality, variability, unit, range, start and description, the outputs' dependencies the
    same variables, the same default experiment and capability flags; plus `time`."""
    two = read_model_description(str(native_fmu_dir / f"{model}.fmu"))
    three = read_model_description(str(native_fmi3_dir / f"{model}.fmu"))
    types = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    by_vr = {v.valueReference: v for v in three.modelVariables}
    assert len(by_vr) == len(two.modelVariables) + 1
    for v in two.modelVariables:
        w = by_vr[v.valueReference]
        assert (w.name, w.causality, w.variability, w.type, w.unit, w.min, w.max, w.description) == \
            (v.name, v.causality, v.variability, types[v.type], v.unit, v.min, v.max, v.description), v.name
        assert (w.start is None) == (v.start is None) and (v.start is None or
                                                           type(v.start)(w.start) == type(v.start)(v.start)), v.name
    (time,) = [v for v in three.modelVariables if v.causality == "independent"]
    assert (time.name, time.valueReference, time.unit) == ("time", len(two.modelVariables), "s")
    assert [(u.variable.name, sorted(d.name for d in u.dependencies)) for u in three.outputs] == \
        [(u.variable.name, sorted(d.name for d in u.dependencies)) for u in two.outputs]
    assert three.guid != two.guid   # its own instantiation token
    for attribute in ("startTime", "stopTime", "stepSize"):
        assert getattr(three.defaultExperiment, attribute) == getattr(two.defaultExperiment, attribute)
    co2, co3 = two.coSimulation, three.coSimulation
    assert (co3.canGetAndSetFMUstate, co3.canSerializeFMUstate, co3.canHandleVariableCommunicationStepSize,
            co3.needsExecutionTool) == (True, True, co2.canHandleVariableCommunicationStepSize, False)


@pytest.mark.parametrize("model", MODELS)
def test_an_fmi3_run_through_fmpy_equals_the_fmi2_native_fmu_bit_for_bit(native_fmu_dir, native_fmi3_dir, model,
                                                                          tmp_path):
    """The same parameters (non-default: the plant at 17 DOF, the controller's hybrid law with
    the actuator lag and the high-pass) and inputs, 500 steps of 1 ms, inputs held: FMI 3.0
    and FMI 2.0 give the same doubles at every point."""
    two = Case(native_fmu_dir / f"{model}.fmu", tmp_path / "fmi2").run_with_fmpy()
    three = Case(native_fmi3_dir / f"{model}.fmu", tmp_path / "fmi3").run_with_fmpy()
    assert np.ptp(two, axis=0).max() > 0 and np.isfinite(two).all()
    assert np.array_equal(three, two)


# --- the instance through fmpy's FMU3Slave -----------------------------------------------------

class Instance:
    """One FMI 3.0 instance with its log (status, category, message)."""

    def __init__(self, fmu: Path, work: Path, name: str = "fmi3"):
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        folder = work / name
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(folder)
        self.log: list[tuple[int, str, str]] = []
        self.slave = FMU3Slave(guid=self.md.guid, unzipDirectory=str(folder),
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate(logMessage=lambda env, status, category, message: self.log.append(
            (status, category.decode(), message.decode())))

    def errors(self) -> list[str]:
        return [m for status, category, m in self.log if status == 3 and category == "logStatusError"]

    def initialize(self, stop_time=None, **parameters):
        for name, value in parameters.items():
            setter = self.slave.setInt32 if isinstance(value, int) else self.slave.setFloat64
            setter([self.vr[name]], [value])
        self.slave.enterInitializationMode(startTime=0.0, stopTime=stop_time)
        self.slave.exitInitializationMode()
        return self

    def outputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "output"]

    def close(self):
        self.slave.freeInstance()   # and unloads the library


@pytest.fixture
def open_instance(tmp_path):
    opened = []

    def open_(fmu, name="fmi3"):
        opened.append(Instance(fmu, tmp_path, name))
        return opened[-1]
    yield open_
    for instance in opened:
        instance.close()


def test_a_call_out_of_order_is_fmi3error_with_the_reason(native_fmi3_dir, open_instance):
    f = open_instance(native_fmi3_dir / "SkyhookController.fmu")
    with pytest.raises(FMICallException):
        f.slave.doStep(0.0, 1e-3)
    assert f.errors() == ["fmi3DoStep is not allowed in state 'instantiated' (allowed in: step mode)"]
    with pytest.raises(FMICallException):
        f.slave.exitInitializationMode()   # in the error state now
    assert f.errors()[-1] == ("fmi3ExitInitializationMode is not allowed in state 'error' "
                              "(allowed in: initialization mode)")
    f.slave.reset()                        # back to instantiated
    f.initialize(C_front=1e5)
    with pytest.raises(FMICallException):
        f.slave.setFloat64([f.vr["C_front"]], [2e5])
    assert f.errors()[-1] == ("fmi3SetFloat64: variable(s) ['C_front'] cannot be set after initialization "
                              "(only inputs can)")
    f.slave.reset()
    f.initialize()
    with pytest.raises(FMICallException):
        f.slave.setInt32([f.vr["law"]], [1])
    assert f.errors()[-1] == "fmi3SetInt32: variable(s) ['law'] cannot be set after initialization (only inputs can)"


def test_what_the_fmu_does_not_have_is_refused_with_the_reason(native_fmi3_dir, open_instance):
    f = open_instance(native_fmi3_dir / "SkyhookController.fmu").initialize()
    with pytest.raises(FMICallException):
        f.slave.enterEventMode()
    assert f.errors()[-1] == "fmi3EnterEventMode is not supported: the FMU has no event mode (hasEventMode = false)"
    f.slave.reset()
    f.initialize()
    with pytest.raises(FMICallException):
        f.slave.getInt8([f.vr["law"]])
    assert f.errors()[-1] == "fmi3GetInt8: value reference 0 is not an Int8 variable of SkyhookController: it has none"
    f.slave.reset()
    f.initialize()
    with pytest.raises(FMICallException):
        f.slave.getFloat64([f.vr["law"]])
    assert f.errors()[-1] == "fmi3GetFloat64: value reference(s) [0] are not Float64 variables of SkyhookController"
    f.slave.reset()
    f.initialize()
    assert f.slave.getInt32([f.vr["law"]]) == [3]
    with pytest.raises(FMICallException):
        f.slave.setFloat64([f.vr["time"]], [1.0])
    assert f.errors()[-1].startswith("fmi3SetFloat64: time (value reference 13) cannot be set")


def test_the_experiment_comes_with_initialization_mode(native_fmi3_dir, open_instance):
    """fmi3EnterInitializationMode's start and stop time: `time` reads the communication point,
    a step past the stop time is refused naming where the stop time came from."""
    f = open_instance(native_fmi3_dir / "SkyhookController.fmu")
    f.slave.enterInitializationMode(startTime=2.0, stopTime=2.0025)
    f.slave.exitInitializationMode()
    assert f.slave.getFloat64([f.vr["time"]]) == [2.0]
    f.slave.doStep(2.0, 1e-3)
    f.slave.doStep(2.001, 1e-3)
    assert f.slave.getFloat64([f.vr["time"], f.vr["F_front"]])[0] == 2.0 + 1e-3 + 1e-3
    with pytest.raises(FMICallException):
        f.slave.doStep(2.002, 1e-3)
    assert f.errors()[-1] == ("fmi3DoStep: a step of 0.001 s from t = 2.002 s ends past stopTime = 2.0025 s, the end "
                              "of the experiment given to fmi3EnterInitializationMode")


def test_an_instantiation_token_of_another_build_is_refused(native_fmu_dir, native_fmi3_dir, tmp_path):
    md = read_model_description(str(native_fmi3_dir / "SkyhookController.fmu"))
    other = read_model_description(str(native_fmu_dir / "SkyhookController.fmu")).guid   # the FMI 2.0 build's
    with zipfile.ZipFile(native_fmi3_dir / "SkyhookController.fmu") as archive:
        archive.extractall(tmp_path)
    slave = FMU3Slave(guid=other, unzipDirectory=str(tmp_path), modelIdentifier="SkyhookController")
    log = []
    try:
        with pytest.raises(Exception):
            slave.instantiate(logMessage=lambda env, status, category, message: log.append(message.decode()))
    finally:
        slave.freeLibrary()
    assert log == [f"fmi3InstantiateCoSimulation: the instantiationToken {other} is not this FMU's "
                   f"(SkyhookController {md.guid}): the model description and the binary are of different builds"]


def _plant_steps(f: Instance, k0: int, n: int, h: float = 5e-4) -> np.ndarray:
    """n steps from step k0 with the crosscheck's inputs held over each step; the outputs after each."""
    from fmus.crosscheck import exercise_inputs
    inputs = exercise_inputs(f.md, np.arange(k0, k0 + n) * h)
    in_vrs, out_vrs = [f.vr[name] for name in inputs], [f.vr[name] for name in f.outputs()]
    rows = []
    for j in range(n):
        f.slave.setFloat64(in_vrs, [float(inputs[name][j]) for name in inputs])
        f.slave.doStep((k0 + j) * h, h)
        rows.append(f.slave.getFloat64(out_vrs))
    return np.array(rows)


def test_states_round_trip_bit_for_bit(native_fmi3_dir, open_instance):
    """get/set in place, and serialized into a fresh instance: the continuation is the same."""
    plant = native_fmi3_dir / "VehiclePlant.fmu"
    f = open_instance(plant, "a").initialize(dof=17)
    _plant_steps(f, 0, 40)
    state = f.slave.getFMUState()
    blob = f.slave.serializeFMUState(state)
    reference = _plant_steps(f, 40, 40)
    assert np.ptp(reference, axis=0).max() > 0
    f.slave.setFMUState(state)
    assert np.array_equal(_plant_steps(f, 40, 40), reference)
    f.slave.freeFMUState(state)
    g = open_instance(plant, "b")
    g.slave.setFMUState(g.slave.deserializeFMUState(blob))   # restores into an instantiated instance
    assert np.array_equal(_plant_steps(g, 40, 40), reference)
    assert blob[:4] == b"RCNS"


def test_a_state_of_the_fmi2_variant_is_refused_with_the_reason(native_fmu_dir, native_fmi3_dir, open_instance,
                                                                open_fmu):
    """Another build (another GUID): an FMI 2.0 native state into the FMI 3.0 FMU."""
    two = open_fmu(native_fmu_dir / "SkyhookController.fmu")
    two.init()
    blob = two.slave.serializeFMUstate(two.slave.getFMUstate())
    f = open_instance(native_fmi3_dir / "SkyhookController.fmu").initialize()
    with pytest.raises(FMICallException):
        f.slave.deserializeFMUState(blob)
    assert "another version" in f.errors()[-1] and two.md.guid in f.errors()[-1], f.errors()


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_builds_the_binary_from_the_build_description(native_fmu_dir, native_fmi3_dir, model, tmp_path,
                                                            monkeypatch):
    """A tool that compiles FMI 3.0 source FMUs (fmpy.build, with CMake, from
    sources/buildDescription.xml alone) makes a binary that gives the shipped one's numbers."""
    import os
    import sys
    from fmpy.build import build_platform_binary
    cmake = shutil.which("cmake") or shutil.which("cmake", path=str(Path(sys.executable).parent))
    if cmake is None:
        pytest.skip("CMake is not installed (fmpy's dependency `cmake` provides it)")
    monkeypatch.setenv("PATH", f"{Path(cmake).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    fmu = tmp_path / f"{model}.fmu"
    with zipfile.ZipFile(native_fmi3_dir / f"{model}.fmu") as shipped, zipfile.ZipFile(fmu, "w") as source_only:
        for name in shipped.namelist():
            if not name.startswith("binaries/"):
                source_only.writestr(name, shipped.read(name))
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(unzipped)
    build_platform_binary(str(unzipped))
    built = unzipped / "binaries" / "x86_64-linux" / f"{model}.so"
    assert built.is_file()
    with zipfile.ZipFile(fmu, "a") as archive:
        archive.write(built, f"binaries/x86_64-linux/{model}.so")
    ours = Case(fmu, tmp_path / "built").run_with_fmpy()
    assert np.array_equal(ours, Case(native_fmu_dir / f"{model}.fmu", tmp_path / "fmi2").run_with_fmpy())
