"""Build the native FMUs: `python -m fmus.c.build --dest fmus/native` (`make fmus`).

Two dimensions, each a table: the FMI version (`FMI_VERSIONS`: FMI 2.0 into `fmus/native/`,
FMI 3.0 into `fmus/native/fmi3/`) and the platform (`PLATFORMS`: linux64 with the system C
compiler, win64 cross-compiled with mingw-w64 when it is installed). Every native model is
built for every FMI version, with a binary for every platform whose compiler is present.

Each FMI 2.0 native FMU is a co-simulation FMU whose model description is the pythonfmu
adapter's own (`FmuAdapter.to_xml`: the same variables, value references, units, ranges,
dependencies, DefaultExperiment and capability flags), with its own GUID and generation tool,
needsExecutionTool = false, and `<SourceFiles>`: the FMU is also an FMI 2.0 source FMU, its
`sources/` folder holding everything another platform needs to compile it (the runtime, the
numerics it uses, the generated model code, its model file, the FMI headers, `fmu_guid.h`).

The linux64 binary is compiled from exactly that `sources/` folder with the system C compiler:
optimized, `-fvisibility=hidden` so that only the FMI functions are exported, linked to the C
library and libm only, no build path inside (the compiler runs in the folder on relative names).
A C file the FMUs hold alike (the runtime, a version's shim, a model's numerics in both FMI
versions) is compiled once per `build_native_fmus` (`compile_c`: the objects linked are the
bytes one compiler call on all the files makes).

The FMI 3.0 variant is the same model over the same core with the FMI 3.0 shim
(`runtime/fmi3Functions.c`): its model description is the FMI 2.0 one translated element for
element (`fmi3_model_description`: Float64 for Real, Int32 for Integer, value references in the
ModelStructure, the instantiationToken for the GUID, the independent variable `time`), and
`sources/buildDescription.xml` says how to compile it.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
RUNTIME = HERE / "runtime"
NUMERICS = HERE / "numerics"
GENERATED = HERE / "generated"
MODELS = HERE / "models"
#: The FMI 2.0 headers (fmpy's copy of the standard's).
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: The FMI 3.0 headers (fmpy's copy of the standard's).
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
GENERATION_TOOL = "railcosim native C (fmus/c), the model generated from the Python library"
#: Namespace of the GUIDs: a GUID is derived from the FMU's model description and sources, so
#: the same sources give the same GUID, and any change of either gives another.
GUID_NAMESPACE = uuid.UUID("6c1a2b57-5a0e-4f0e-9d43-6f7e0c3a9b21")
#: The fixed time stamp of the archive's entries (reproducible archives).
ZIP_DATE = (2024, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class NativeModel:
    """A native FMU: its model identifier (the adapter's), the stem of its generated and model
    files (generated/<stem>_*.[ch], models/<stem>.c), the numerics modules it compiles with, and
    any other files of fmus/c it needs (a library of its own, e.g. "track/track_lib.c")."""
    model_identifier: str
    stem: str
    numerics: tuple[str, ...] = ()
    extra: tuple[str, ...] = ()


#: The project's native FMUs. Adding one is a model file fmus/c/models/<stem>.c over its
#: generated code (a fmus/c/codegen module) and one entry here.
NATIVE_MODELS = (
    NativeModel("VehiclePlant", "vehicle_plant", ("linalg", "expm", "discretize")),
    NativeModel("SkyhookController", "skyhook_controller"),
    NativeModel("TrackIrregularity", "track_irregularity", ("philox", "fft"),
                ("generated/track_generated.h", "generated/track_generated.c", "track/track_lib.h",
                 "track/track_lib.c", "track/track_internal.h", "track/track_csv.c", "track/track_text.h",
                 "track/track_text.c")),
)


@dataclass(frozen=True)
class Platform:
    """How to compile the binary of one platform from an FMU's `sources/`."""
    name: str                    # the binaries/ folder of FMI 2.0, e.g. "linux64"
    suffix: str                  # ".so", ".dll"
    compiler: tuple[str, ...]    # candidates, the first found is used ($CC first for the native one)
    flags: tuple[str, ...]
    libraries: tuple[str, ...]
    fmi3_name: str = ""          # the binaries/ folder of FMI 3.0, e.g. "x86_64-linux"
    cross: bool = False          # a cross compiler: $CC is not it, and a missing one skips the platform
    install_hint: str = ""       # how to get the compiler, for the skip message


#: Optimized; only the FMI functions exported; no build path inside (relative names, -s).
COMMON_FLAGS = ("-std=c99", "-O2", "-shared",
                # the same arithmetic on every machine: no fused multiply-add contracted behind our back
                "-ffp-contract=off", "-Wall", "-Wextra", "-Wl,--no-undefined", "-s")
LINUX64 = Platform(
    "linux64", ".so", ("gcc", "cc"),
    (*COMMON_FLAGS, "-fPIC", "-fvisibility=hidden", "-Wl,--as-needed"),
    ("-lm",), fmi3_name="x86_64-linux")
#: The DLL exports what the FMI headers mark __declspec(dllexport) and nothing else; libgcc is
#: linked statically, so it imports from KERNEL32.dll and the C runtime (msvcrt.dll) only; no
#: time stamp in its headers and a fixed image base (not one hashed from the output path), so
#: that the same sources give the same DLL.
WIN64 = Platform(
    "win64", ".dll", ("x86_64-w64-mingw32-gcc",),
    (*COMMON_FLAGS, "-static-libgcc", "-Wl,--no-insert-timestamp", "-Wl,--disable-auto-image-base"),
    ("-lm",), fmi3_name="x86_64-windows", cross=True,
    install_hint="apt-get install gcc-mingw-w64-x86-64")
PLATFORMS = (LINUX64, WIN64)


@dataclass(frozen=True)
class FmiVersion:
    """One FMI version the native FMUs are built for: its shim over the core (runtime/), the
    standard's headers, the sub-folder of the destination its FMUs go to, and its binaries/
    folder names."""
    version: str                 # "2.0"
    shim: str                    # "fmi2Functions.c"
    headers: tuple[str, ...]
    subfolder: str               # "" or "fmi3"

    def binaries_folder(self, platform: Platform) -> str:
        return platform.name if self.version == "2.0" else platform.fmi3_name


FMI2 = FmiVersion("2.0", "fmi2Functions.c", FMI2_HEADERS, "")
FMI3 = FmiVersion("3.0", "fmi3Functions.c", FMI3_HEADERS, "fmi3")
FMI_VERSIONS = (FMI2, FMI3)
#: The shims of every version: a version's sources/ holds its own only.
SHIMS = {fmi.shim for fmi in FMI_VERSIONS}


def fmi_headers_dir() -> Path:
    """fmpy's copy of the FMI headers (fmpy/c-code)."""
    import fmpy

    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise RuntimeError(f"fmi2Functions.h not found in {folder}")
    return folder


def native_model(model_identifier: str) -> NativeModel:
    for model in NATIVE_MODELS:
        if model.model_identifier == model_identifier:
            return model
    raise ValueError(f"no native FMU {model_identifier!r}; the native FMUs are "
                     f"{[m.model_identifier for m in NATIVE_MODELS]}")


def source_files(model: NativeModel, fmi: FmiVersion = FMI2) -> list[Path]:
    """Every file of the FMU's sources/ (but fmu_guid.h, which the build writes)."""
    files = sorted(p for p in RUNTIME.glob("*.[ch]") if p.name not in SHIMS or p.name == fmi.shim)
    for name in model.numerics:
        files += [NUMERICS / f"{name}.h", NUMERICS / f"{name}.c"]
    files += sorted(GENERATED.glob(f"{model.stem}_*.[ch]"))
    files += [HERE / name for name in model.extra]
    files.append(MODELS / f"{model.stem}.c")
    files += [fmi_headers_dir() / name for name in fmi.headers]
    names = [f.name for f in files]
    clashes = sorted({n for n in names if names.count(n) > 1})
    if clashes:
        raise ValueError(f"{model.model_identifier}: sources/ is flat, and these names occur twice: {clashes}")
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise FileNotFoundError(f"sources of {model.model_identifier} missing: {missing} "
                                "(run `python -m fmus.c.codegen` for the generated ones)")
    return files


def guid_header(guid: str) -> str:
    return f'/* The GUID of this FMU\'s modelDescription.xml (fmus/c/build.py). */\n#define FMU_GUID "{guid}"\n'


def stage_sources(model: NativeModel, folder: Path, guid: str, fmi: FmiVersion = FMI2) -> list[str]:
    """Copy the FMU's sources into `folder` (flat) with its fmu_guid.h; their names."""
    folder.mkdir(parents=True, exist_ok=True)
    names = []
    for path in source_files(model, fmi):
        shutil.copyfile(path, folder / path.name)
        names.append(path.name)
    (folder / "fmu_guid.h").write_text(guid_header(guid))
    return sorted(names + ["fmu_guid.h"])


def find_compiler(platform: Platform) -> str | None:
    """The compiler of `platform` on this machine ($CC first for the native one), or None."""
    for name in ((None if platform.cross else os.environ.get("CC")), *platform.compiler):
        if name and shutil.which(name):
            return name
    return None


def _compiler(platform: Platform) -> str:
    name = find_compiler(platform)
    if name is None:
        tried = ", ".join(platform.compiler) if platform.cross else f"$CC, {', '.join(platform.compiler)}"
        raise RuntimeError(f"no C compiler for {platform.name} found (tried {tried})")
    return name


def skip_message(platform: Platform) -> str:
    """Why the binary of `platform` is not built here."""
    return (f"no {platform.name} binary: its cross compiler {' or '.join(platform.compiler)} is not installed"
            + (f" ({platform.install_hint})" if platform.install_hint else ""))


def available_platforms() -> list[Platform]:
    """The platforms built on this machine: the native one always (a missing compiler is an
    error), a cross one when its compiler is present."""
    return [p for p in PLATFORMS if not p.cross or find_compiler(p) is not None]


def compile_binary(sources: Path, dest: Path, platform: Platform = LINUX64, extra_flags: tuple[str, ...] = (),
                   objects: dict | None = None) -> Path:
    """Compile the .c files of `sources` into the shared library `dest` (run in `sources`, on
    relative names, so no path of this machine gets into the binary). `objects`: see
    `compile_c` (`build_native_fmus` keeps one over its FMUs: the runtime, a version's shim and
    a model's numerics are compiled once for all the FMUs that hold them)."""
    c_files = sorted(p.name for p in sources.glob("*.c"))
    done = compile_c(_compiler(platform), [*platform.flags, *extra_flags], sources, c_files, dest,
                     platform.libraries, objects)
    if done.returncode != 0:
        raise RuntimeError(f"compiling {dest.name} failed (exit {done.returncode}):\n$ {done.command}\n{done.output}")
    return dest


@dataclass
class Compiled:
    """What `compile_c` did: the exit status (0: `output` is made), the diagnostics of every
    compiler call (those of the objects taken from `objects` included) and the failed command."""
    returncode: int
    output: str
    command: str = ""


def compile_c(compiler: str, flags: list[str], folder: Path, c_files: list[str], output: Path,
              libraries: tuple[str, ...] | list[str] = (), objects: dict | None = None) -> Compiled:
    """Compile the C files `c_files` of `folder` (names in it; the compiler runs there, with
    `-I.`) with `flags` and link them with `libraries` into `output`.

    Each file is compiled on its own (`-c`) and the objects are linked in the order given: what
    the compiler driver does with all the files on one command line, the same bytes. `objects`
    (a dict the caller keeps over several builds) holds the objects compiled so far, with their
    diagnostics, by what makes them (the compiler, the flags, the file's name and bytes and
    those of every header of `folder` it includes, by the compiler's own list, `-MM`): a file
    that several builds share is compiled once. (With `-g`, the debug information of such an
    object names the folder it was first compiled in: a file of the same bytes.)"""
    objects = {} if objects is None else objects
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    diagnostics = []

    def run(command: list[str]) -> subprocess.CompletedProcess:
        proc = subprocess.run(command, cwd=folder, capture_output=True, text=True)
        diagnostics.append(proc.stdout + proc.stderr if proc.returncode else proc.stderr)
        return proc

    def failed(proc, command) -> Compiled:
        return Compiled(proc.returncode, "".join(diagnostics), " ".join(command))

    command = [compiler, *flags, "-I.", "-MM", *c_files]
    rules = run(command)
    if rules.returncode != 0:
        return failed(rules, command)
    diagnostics.pop()   # the dependency listing's: the compiles below give them again
    keys = _object_keys(compiler, flags, folder, c_files, rules.stdout)
    with tempfile.TemporaryDirectory(prefix="objects_") as tmp:
        object_files = []
        for name, key in zip(c_files, keys):
            path = Path(tmp) / f"{len(object_files)}_{Path(name).stem}.o"
            if key not in objects:
                command = [compiler, *flags, "-I.", "-c", name, "-o", str(path)]
                proc = run(command)
                if proc.returncode != 0:
                    return failed(proc, command)
                objects[key] = (path.read_bytes(), diagnostics[-1])
            else:
                path.write_bytes(objects[key][0])
                diagnostics.append(objects[key][1])
            object_files.append(str(path))
        command = [compiler, *flags, *object_files, "-o", str(output.resolve()), *libraries]
        proc = run(command)
        if proc.returncode != 0:
            return failed(proc, command)
    return Compiled(0, "".join(diagnostics))


def _object_keys(compiler: str, flags: list[str], folder: Path, c_files: list[str], rules: str) -> list[str]:
    """Per C file, a digest of what its object is made of (`compile_c`), from the compiler's
    `-MM` rules `rules` (`name.o: name.c header.h ...`, one per file, in order)."""
    dependencies = [line.split(":", 1)[1].split() for line in rules.replace("\\\n", " ").splitlines() if ":" in line]
    if [deps[0] if deps else None for deps in dependencies] != list(c_files):
        raise RuntimeError(f"{compiler} -MM listed the dependencies of {[d[:1] for d in dependencies]}, not of {c_files}")
    keys = []
    for deps in dependencies:
        digest = hashlib.sha256("\0".join([compiler, *flags]).encode() + b"\0\0")
        for dep in deps:
            digest.update(dep.encode() + b"\0" + (folder / dep).read_bytes() + b"\0")
        keys.append(digest.hexdigest())
    return keys


def model_description(model: NativeModel, guid: str | None, source_names: list[str]) -> ET.Element:
    """The adapter's model description, as the native FMU declares it."""
    from fmus.adapters import adapter_class
    from fmus.build import MODEL_OPTIONS

    slave = adapter_class(model.model_identifier)(instance_name="native-build")
    root = slave.to_xml({**MODEL_OPTIONS, "needsExecutionTool": False})
    root.set("guid", guid or "")
    root.set("generationTool", GENERATION_TOOL)
    root.attrib.pop("generationDateAndTime", None)   # the same sources, the same FMU
    co_simulation = root.find("CoSimulation")
    files = ET.SubElement(co_simulation, "SourceFiles")
    for name in source_names:
        if name.endswith(".c"):
            ET.SubElement(files, "File", name=name)
    return root


def _xml_bytes(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def fmu_guid(model: NativeModel, fmi: FmiVersion = FMI2) -> str:
    """The GUID (FMI 3.0: instantiation token) of the FMU: a digest of its model description
    (without GUID) and sources."""
    digest = hashlib.sha256()
    names = sorted([p.name for p in source_files(model, fmi)] + ["fmu_guid.h"])
    digest.update(_xml_bytes(model_description_of(fmi, model, None, names)))
    for path in source_files(model, fmi):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return str(uuid.uuid5(GUID_NAMESPACE, digest.hexdigest()))


def _write_entry(archive: zipfile.ZipFile, name: str, data: bytes, executable: bool = False) -> None:
    info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = (0o755 if executable else 0o644) << 16
    archive.writestr(info, data)


#: FMI 2.0 CoSimulation attributes and what FMI 3.0 calls them (None: FMI 3.0 has no such flag).
FMI3_COSIMULATION_ATTRIBUTES = {
    "modelIdentifier": "modelIdentifier",
    "needsExecutionTool": "needsExecutionTool",
    "canHandleVariableCommunicationStepSize": "canHandleVariableCommunicationStepSize",
    "canBeInstantiatedOnlyOncePerProcess": "canBeInstantiatedOnlyOncePerProcess",
    "canGetAndSetFMUstate": "canGetAndSetFMUState",
    "canSerializeFMUstate": "canSerializeFMUState",
    "providesDirectionalDerivative": "providesDirectionalDerivatives",
    "maxOutputDerivativeOrder": "maxOutputDerivativeOrder",
    # FMI 3.0 has no input derivatives (an FMI 3.0 host holds the inputs over a step), no
    # memory callbacks and no asynchronous steps.
    "canInterpolateInputs": None,
    "canNotUseMemoryManagementFunctions": None,
    "canRunAsynchronuously": None,
}
#: FMI 2.0 types and their FMI 3.0 elements.
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
#: The independent variable FMI 3.0 requires; its value reference is the one after the model's
#: last (runtime/fmi3Functions.c answers fmi3GetFloat64 there with the communication point).
TIME_VARIABLE = "time"


def fmi3_model_description(fmi2: ET.Element, token: str | None) -> ET.Element:
    """The FMI 3.0 model description of the same interface as the FMI 2.0 one `fmi2` (the
    adapter's, as `model_description` gives it): the same variables, value references,
    causalities, variabilities, units, ranges, start values, dependencies, default experiment,
    log categories and capability flags, in FMI 3.0's words."""
    root = ET.Element("fmiModelDescription", {"fmiVersion": "3.0"})
    for name, value in fmi2.attrib.items():
        if name == "guid":
            root.set("instantiationToken", token or "")
        elif name not in ("fmiVersion", "numberOfEventIndicators"):
            root.set(name, value)
    co2 = fmi2.find("CoSimulation")
    co = ET.SubElement(root, "CoSimulation")
    for name, value in co2.attrib.items():
        if name not in FMI3_COSIMULATION_ATTRIBUTES:
            raise ValueError(f"CoSimulation attribute {name!r} of the FMI 2.0 model description has no FMI 3.0 "
                             "translation in FMI3_COSIMULATION_ATTRIBUTES")
        if FMI3_COSIMULATION_ATTRIBUTES[name]:
            co.set(FMI3_COSIMULATION_ATTRIBUTES[name], value)
    co.set("hasEventMode", "false")
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        element = fmi2.find(tag)
        if element is not None:
            copy = ET.fromstring(ET.tostring(element))
            for category in copy.iter("Category"):
                category.set("description", category.get("description", "").replace("fmi2", "fmi3"))
            root.append(copy)

    units = root.find("UnitDefinitions")
    if units is None:
        units = ET.Element("UnitDefinitions")
        root.insert(list(root).index(co) + 1, units)
    if not any(u.get("name") == "s" for u in units):   # the unit of `time`
        second = ET.Element("Unit", name="s")
        ET.SubElement(second, "BaseUnit", s="1")
        names = [u.get("name") for u in units]
        units.insert(sum(n < "s" for n in names), second)

    variables = ET.SubElement(root, "ModelVariables")
    scalars = fmi2.find("ModelVariables").findall("ScalarVariable")
    vrs = [int(v.get("valueReference")) for v in scalars]
    if sorted(vrs) != list(range(len(vrs))):
        raise ValueError("the value references of the FMI 2.0 model description are not 0 .. n-1")
    ET.SubElement(variables, "Float64", name=TIME_VARIABLE, valueReference=str(len(vrs)),
                  description="simulation time", causality="independent", variability="continuous", unit="s")
    if any(v.get("name") == TIME_VARIABLE for v in scalars):
        raise ValueError(f"the FMU has a variable named {TIME_VARIABLE!r}, the name of FMI 3.0's independent variable")
    for scalar in scalars:
        typed = scalar[0]
        element = ET.SubElement(variables, FMI3_TYPES[typed.tag], {**scalar.attrib})
        for name, value in typed.attrib.items():
            if typed.tag == "String" and name == "start":
                ET.SubElement(element, "Start", value=value)
            else:
                element.set(name, value)

    structure = ET.SubElement(root, "ModelStructure")
    structure2 = fmi2.find("ModelStructure")

    def references(indices: str | None) -> str:   # FMI 2.0's 1-based indices -> value references
        return " ".join(str(vrs[int(i) - 1]) for i in (indices or "").split())

    for group, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        for unknown in structure2.findall(f"{group}/Unknown"):
            attributes = {"valueReference": str(vrs[int(unknown.get("index")) - 1])}
            if unknown.get("dependencies") is not None:
                attributes["dependencies"] = references(unknown.get("dependencies"))
            ET.SubElement(structure, tag, attributes)
    return root


def arithmetic_flags(platform: Platform = LINUX64) -> list[str]:
    """The compiler options of `platform` that fix the binaries' arithmetic (language, optimization,
    floating-point contraction): what another build of the same C must use to compute the same."""
    return [f for f in platform.flags if f.startswith(("-std", "-O", "-ffp"))]


def build_description(model: NativeModel, source_names: list[str], platform: Platform = LINUX64) -> ET.Element:
    """sources/buildDescription.xml of the FMI 3.0 variant: the C files, the language and the
    options the binaries are compiled with, the math library."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model.model_identifier,
                                  description="compile every C file of sources/ into one shared library; "
                                              "the headers are in sources/ too")
    options = " ".join(arithmetic_flags(platform))
    files = ET.SubElement(configuration, "SourceFileSet", language="C99", compilerOptions=options)
    for name in source_names:
        if name.endswith(".c"):
            ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(configuration, "Library", name="m", external="true",
                  description="the C math library (libm; part of the C runtime on Windows)")
    return root


def model_description_of(fmi: FmiVersion, model: NativeModel, guid: str | None, source_names: list[str]) -> ET.Element:
    """The model description of `model` in the FMI version `fmi`."""
    fmi2 = model_description(model, guid, source_names)
    return fmi2 if fmi is FMI2 else fmi3_model_description(fmi2, guid)


def build_native_fmu(model: NativeModel, dest: Path, fmi: FmiVersion = FMI2, objects: dict | None = None) -> Path:
    """Build one native FMU of FMI version `fmi` into `dest` (written atomically); its path.
    The binary of each platform whose compiler is present (`available_platforms`); `objects`
    the objects compiled for other FMUs of the same build (`compile_binary`)."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    guid = fmu_guid(model, fmi)
    target = dest / f"{model.model_identifier}.fmu"
    with tempfile.TemporaryDirectory(prefix=f"native_{model.model_identifier}_") as tmp:
        sources = Path(tmp) / "sources"
        names = stage_sources(model, sources, guid, fmi)
        extra = {}
        if fmi is FMI3:
            extra["sources/buildDescription.xml"] = _xml_bytes(build_description(model, names))
        binaries = {}
        for platform in available_platforms():
            so = compile_binary(sources, Path(tmp) / platform.name / f"{model.model_identifier}{platform.suffix}",
                                platform, objects=objects)
            binaries[f"binaries/{fmi.binaries_folder(platform)}/{model.model_identifier}{platform.suffix}"] = \
                so.read_bytes()
        xml = _xml_bytes(model_description_of(fmi, model, guid, names))
        fd, partial = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".partial", dir=dest)
        os.close(fd)
        try:
            with zipfile.ZipFile(partial, "w") as archive:
                _write_entry(archive, "modelDescription.xml", xml)
                for name, data in binaries.items():
                    _write_entry(archive, name, data, executable=True)
                for name in names:
                    _write_entry(archive, f"sources/{name}", (sources / name).read_bytes())
                for name, data in extra.items():
                    _write_entry(archive, name, data)
            os.chmod(partial, 0o644)
            os.replace(partial, target)
        finally:
            if os.path.exists(partial):
                os.unlink(partial)
    return target


def build_native_fmus(dest: Path) -> list[Path]:
    """Build every native FMU of the project for every FMI version into `dest` (FMI 2.0) and
    its sub-folders (`dest/fmi3` for FMI 3.0); their paths."""
    objects: dict = {}   # what the FMUs share (the runtime, ...) compiled once (`compile_c`)
    return [build_native_fmu(model, Path(dest) / fmi.subfolder, fmi, objects)
            for fmi in FMI_VERSIONS for model in NATIVE_MODELS]


def _build_reporting_skips(dest: Path) -> list[Path]:
    """`build_native_fmus`, saying first which platforms' binaries cannot be built here."""
    for platform in PLATFORMS:
        if platform not in available_platforms():
            print(f"skipped: {skip_message(platform)}", file=sys.stderr)
    return build_native_fmus(dest)


def build_command(argv=None, prog: str = "python -m fmus.c.build") -> Path:
    """The command line that builds every native FMU into ``--dest`` (printing each); returns
    the folder (exits with the reason when a build fails)."""
    from fmus.build import build_command as fmu_build_command
    return fmu_build_command(argv, prog, __doc__.splitlines()[0], build=_build_reporting_skips,
                             default_dest=ROOT / "fmus" / "native")


def main(argv=None) -> int:
    build_command(argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
