"""The native FMUs as built (FMI 2.0 and FMI 3.0): the generated C is current, the linux64
binary needs only libc and libm and exports only the FMI functions, the win64 DLL (when
mingw-w64 is installed) exports only the FMI functions and imports only KERNEL32.dll and the C
runtime, no path of the build machine is in any archive, `sources/` compiles on its own, the model description is the pythonfmu FMU's (its own GUID and tool,
no execution tool, source files), the same sources give the same FMU, a GUID mismatch is
refused at instantiation."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest
from fmpy.validation import validate_fmu

from cosim.engine.slave import CosimError, FmuSlave
from fmus.c import build
from fmus.c.codegen.__main__ import GENERATED, generate_all

MODELS = ("VehiclePlant", "SkyhookController", "TrackIrregularity")
#: The functions of FMI 2.0 that a co-simulation FMU exports (common and co-simulation ones).
FMI2_FUNCTIONS = set("""fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset fmi2GetReal
fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2GetFMUstate
fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep
fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus""".split())


def fmi3_functions() -> set[str]:
    """Every function the standard's fmi3Functions.h (fmpy's copy) declares exported: an FMI 3.0
    FMU exports them all (fmpy loads every one)."""
    header = (build.fmi_headers_dir() / "fmi3Functions.h").read_text()
    return set(re.findall(r"^FMI3_Export\s+\w+TYPE\s+(fmi3\w+);", header, re.M))


#: What each FMI version's binaries export.
EXPORTS = {"2.0": lambda: FMI2_FUNCTIONS, "3.0": fmi3_functions}
VERSIONS = {fmi.version: fmi for fmi in build.FMI_VERSIONS}
#: Every native FMU: (FMI version, model).
FMUS = [(version, model) for version in VERSIONS for model in MODELS]
#: What a win64 DLL may import: the Windows kernel and the C runtime mingw-w64 links by default.
WIN64_IMPORTS = {"KERNEL32.dll", "msvcrt.dll"}


def fmu_path(native_fmu_dir: Path, version: str, model: str) -> Path:
    return native_fmu_dir / VERSIONS[version].subfolder / f"{model}.fmu"


def test_the_generated_code_is_current(tmp_path):
    """fmus/c/generated is what the generator writes from this checkout's libraries (run
    `python -m fmus.c.codegen`, or `make fmus`, after changing plant/, controller/ or an adapter)."""
    written = generate_all(tmp_path)
    assert sorted(p.name for p in written) == sorted(p.name for p in GENERATED.glob("*.[ch]"))
    stale = [p.name for p in written if p.read_bytes() != (GENERATED / p.name).read_bytes()]
    assert not stale, f"stale generated C (regenerate with `python -m fmus.c.codegen`): {stale}"


def _extract_binaries(native_fmu_dir: Path, folder: Path, platform: build.Platform) -> dict[tuple[str, str], Path]:
    out = {}
    for version, model in FMUS:
        member = f"binaries/{VERSIONS[version].binaries_folder(platform)}/{model}{platform.suffix}"
        with zipfile.ZipFile(fmu_path(native_fmu_dir, version, model)) as archive:
            out[(version, model)] = Path(archive.extract(member, folder / version))
    return out


@pytest.fixture(scope="module")
def binaries(native_fmu_dir, tmp_path_factory) -> dict[tuple[str, str], Path]:
    """The linux64 (FMI 3.0: x86_64-linux) binary of every native FMU, by (version, model)."""
    return _extract_binaries(native_fmu_dir, tmp_path_factory.mktemp("native_binaries"), build.LINUX64)


@pytest.fixture(scope="module")
def dlls(native_fmu_dir, tmp_path_factory) -> dict[tuple[str, str], Path]:
    """The win64 (FMI 3.0: x86_64-windows) DLL of every native FMU; skipped with the reason
    where mingw-w64 is not installed (the build then makes none)."""
    if build.find_compiler(build.WIN64) is None:
        pytest.skip(build.skip_message(build.WIN64))
    return _extract_binaries(native_fmu_dir, tmp_path_factory.mktemp("native_dlls"), build.WIN64)


def _tool(name):
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} is not installed")
    return path


@pytest.mark.parametrize("version, model", FMUS)
def test_the_binary_needs_only_the_c_library_and_libm(binaries, version, model):
    dynamic = subprocess.run([_tool("readelf"), "-d", str(binaries[(version, model)])], capture_output=True,
                             text=True).stdout
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[(.+?)\]", dynamic))
    print(f"\nFMI {version} {model}.so NEEDED: {sorted(needed)}")
    assert "libc.so.6" in needed and needed <= {"libc.so.6", "libm.so.6"}, needed
    assert "RPATH" not in dynamic and "RUNPATH" not in dynamic


@pytest.mark.parametrize("version, model", FMUS)
def test_only_the_fmi_functions_are_exported(binaries, version, model):
    listing = subprocess.run([_tool("nm"), "-D", "--defined-only", str(binaries[(version, model)])],
                             capture_output=True, text=True).stdout
    exported = {line.split()[-1] for line in listing.splitlines() if line.split()[1] in "TDBRW"}
    expected = EXPORTS[version]()
    assert exported == expected, sorted(exported ^ expected)


def test_the_binaries_are_optimized(native_fmu_dir, tmp_path):
    """Built with -O2: the same sources at -O0 give a larger and other binary (the build's flags
    are in `build.COMMON_FLAGS`; -s leaves no record of them in the binary itself)."""
    assert "-O2" in build.LINUX64.flags and "-O2" in build.WIN64.flags
    model = build.native_model("SkyhookController")
    sources = tmp_path / "sources"
    build.stage_sources(model, sources, build.fmu_guid(model))
    unoptimized = build.compile_binary(sources, tmp_path / "O0.so", build.LINUX64, ("-O0",))
    with zipfile.ZipFile(native_fmu_dir / "SkyhookController.fmu") as archive:
        shipped = archive.read("binaries/linux64/SkyhookController.so")
    assert len(shipped) < unoptimized.stat().st_size


def _objdump() -> str:
    return shutil.which("x86_64-w64-mingw32-objdump") or _tool("objdump")


def _pe_tables(dll: Path) -> tuple[str, set[str], set[str]]:
    """(the file format, the exported names, the imported DLLs) as `objdump -p` reads them."""
    text = subprocess.run([_objdump(), "-p", str(dll)], capture_output=True, text=True, check=True).stdout
    file_format = re.search(r"file format (\S+)", text).group(1)
    table = text.split("[Ordinal/Name Pointer] Table", 1)
    exported = set(re.findall(r"^\s+\[\s*\d+\]\s+(\S+)$", table[1], re.M)) if len(table) == 2 else set()
    imported = set(re.findall(r"DLL Name: (\S+)", text))
    return file_format, exported, imported


@pytest.mark.parametrize("version, model", FMUS)
def test_the_win64_dll_exports_only_the_fmi_functions_and_imports_only_the_c_runtime(dlls, version, model):
    file_format, exported, imported = _pe_tables(dlls[(version, model)])
    print(f"\nFMI {version} {model}.dll ({file_format}) imports: {sorted(imported)}")
    assert file_format == "pei-x86-64"
    expected = EXPORTS[version]()
    assert exported == expected, sorted(exported ^ expected)
    assert imported <= WIN64_IMPORTS and "KERNEL32.dll" in imported, imported


def test_the_win64_dll_is_in_the_fmu_exactly_when_mingw_is_installed(native_fmu_dir):
    present = build.find_compiler(build.WIN64) is not None
    for version, model in FMUS:
        with zipfile.ZipFile(fmu_path(native_fmu_dir, version, model)) as archive:
            dll = f"binaries/{VERSIONS[version].binaries_folder(build.WIN64)}/{model}.dll"
            assert (dll in archive.namelist()) == present, (version, model)


def _printable_strings(data: bytes, shortest: int = 4) -> list[str]:
    return [m.decode() for m in re.findall(rb"[\x20-\x7e]{%d,}" % shortest, data)]


def _machine_paths() -> set[str]:
    import fmpy
    paths = {str(build.ROOT), str(Path(sys.prefix)), str(Path(fmpy.__file__).parent), tempfile.gettempdir(),
             os.path.realpath(tempfile.gettempdir()), "/usr/lib/gcc", "/usr/include", "/work/"}
    if str(Path.home()) != "/":
        paths.add(str(Path.home()))
    return paths


@pytest.mark.parametrize("version, model", FMUS)
def test_no_path_of_the_build_machine_is_in_the_archive(native_fmu_dir, version, model):
    """Every entry of the FMU, the binaries included, as `strings` reads it."""
    found = []
    with zipfile.ZipFile(fmu_path(native_fmu_dir, version, model)) as archive:
        for name in archive.namelist():
            for text in _printable_strings(archive.read(name)):
                found += [(name, text) for path in _machine_paths() if path in text]
    assert not found, found[:10]


def _strings_show_no_path(files: dict) -> None:
    """The `strings` tool on the binaries: no absolute path at all (Unix, or a drive's). A Unix
    path has two components at least (`/dir/file`): one slash and a few letters also occur in
    machine code by chance (`/trHc` in the track's win64 DLL)."""
    for key, path in files.items():
        out = subprocess.run([_tool("strings"), "-a", str(path)], capture_output=True, text=True).stdout
        paths = [line for line in out.splitlines()
                 if re.search(r"(^|[\s\"'])(/[A-Za-z][\w.+-]*/[\w.+-]|[A-Za-z]:[\\/])", line)]
        assert not paths, (key, paths[:10])


def test_strings_of_the_binary_show_no_path(binaries):
    _strings_show_no_path(binaries)


def test_strings_of_the_win64_dll_show_no_path(dlls):
    _strings_show_no_path(dlls)


#: The strict compiles' objects (`build.compile_c`): a file the three FMUs hold alike (the runtime,
#: the shim) is compiled once.
STRICT_OBJECTS: dict = {}


@pytest.mark.parametrize("model", MODELS)
def test_the_sources_compile_on_their_own_with_strict_warnings(native_fmu_dir, model, tmp_path):
    """sources/ (an FMI 2.0 source FMU) is all a compiler needs: C99, every warning an error."""
    with zipfile.ZipFile(native_fmu_dir / f"{model}.fmu") as archive:
        names = [n for n in archive.namelist() if n.startswith("sources/")]
        archive.extractall(tmp_path, names)
        md = ET.fromstring(archive.read("modelDescription.xml"))
    sources = tmp_path / "sources"
    listed = [f.get("name") for f in md.find("CoSimulation/SourceFiles")]
    assert sorted(listed) == sorted(p.name for p in sources.glob("*.c"))
    cc = shutil.which("gcc") or _tool("cc")
    done = build.compile_c(cc, ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC", "-shared"],
                           sources, listed, tmp_path / "out.so", ["-lm"], STRICT_OBJECTS)
    assert done.returncode == 0, done.output[-3000:]


def _normalized(xml: bytes) -> ET.Element:
    root = ET.fromstring(xml)
    for attribute in ("guid", "generationTool", "generationDateAndTime"):
        root.attrib.pop(attribute, None)
    co = root.find("CoSimulation")
    co.attrib.pop("needsExecutionTool", None)
    if co.find("SourceFiles") is not None:
        co.remove(co.find("SourceFiles"))
    for element in root.iter():
        element.text = element.tail = None
    return root


@pytest.mark.parametrize("model", MODELS)
def test_the_model_description_is_the_pythonfmu_fmus(fmu_dir, native_fmu_dir, model):
    """Variable for variable: names, value references, causality, variability, types, units,
    min/max, start values, dependencies, DefaultExperiment, capability flags, log categories.
    Only the GUID, the generation tool and date, needsExecutionTool and SourceFiles differ."""
    with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as archive:
        python = archive.read("modelDescription.xml")
    with zipfile.ZipFile(native_fmu_dir / f"{model}.fmu") as archive:
        native = archive.read("modelDescription.xml")
    assert ET.tostring(_normalized(native)) == ET.tostring(_normalized(python))
    root = ET.fromstring(native)
    co = root.find("CoSimulation")
    assert root.get("generationTool") == build.GENERATION_TOOL and root.get("guid") != ET.fromstring(python).get("guid")
    assert co.get("needsExecutionTool") == "false"
    assert co.get("canGetAndSetFMUstate") == co.get("canSerializeFMUstate") == "true"
    assert co.get("canInterpolateInputs") == ("true" if model == "VehiclePlant" else "false")
    assert validate_fmu(str(native_fmu_dir / f"{model}.fmu")) == []


#: Where `make fmus` builds the native FMUs.
MADE_NATIVE_FMUS = build.ROOT / "fmus" / "native"


def test_the_same_sources_give_the_same_fmu(native_fmu_dir, tmp_path):
    """Two builds of the same sources give the same bytes, every FMU. The second build is the
    one `make fmus` made in fmus/native (another process, another temporary folder, another
    time) where its FMUs are this session's byte for byte: an FMU holds its sources/, so equal
    FMUs are builds of the same sources, and `make test` builds them just before. Otherwise
    (not built, or built from other sources) the FMUs are built here once more and compared."""
    names = [Path(fmi.subfolder) / f"{m.model_identifier}.fmu"
             for fmi in build.FMI_VERSIONS for m in build.NATIVE_MODELS]
    assert len(names) == len(FMUS)
    second = MADE_NATIVE_FMUS
    if not all((second / name).is_file() and (second / name).read_bytes() == (native_fmu_dir / name).read_bytes()
               for name in names):
        again = build.build_native_fmus(tmp_path)
        assert sorted(p.relative_to(tmp_path) for p in again) == sorted(names)
        second = tmp_path
    print(f"\nthe second build: {second}")
    for name in names:
        assert (second / name).read_bytes() == (native_fmu_dir / name).read_bytes(), name


def test_a_guid_mismatch_is_refused_at_instantiation(native_plant):
    slave = FmuSlave("plant", native_plant, guid="00000000-0000-0000-0000-000000000000")
    try:
        with pytest.raises(CosimError):
            slave.instantiate()
        assert "fmi2Instantiate: the GUID 00000000-0000-0000-0000-000000000000 is not this FMU's" in slave.log_text()
    finally:
        slave.free()
