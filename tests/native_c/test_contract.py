"""The FMI contract of the native FMUs in C: a C host (contract_host.c) compiled with each FMU's
own sources/ folder (so the folder is seen to be complete), run under AddressSanitizer and
UndefinedBehaviorSanitizer (with the leak check), under valgrind's memcheck, and for 3000
instantiate/free cycles with the resident memory measured; two instances in one process
independent, in C and through fmpy; a step past the stop time refused."""
from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus.c import build

HERE = Path(__file__).resolve().parent
MODELS = ("VehiclePlant", "SkyhookController", "TrackIrregularity")
#: The memory growth test's cycles: a leak of one allocation a cycle (32 B at least, glibc's
#: smallest chunk) grows the resident set by 19 pages over the 2400 cycles after the settle, an
#: amortized growth of 7 B a cycle by 4 pages (see the test).
CYCLES = 3000


def _cc():
    cc = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    return cc


#: The hosts' objects (`build.compile_c`): a file the three FMUs hold alike (the runtime, the shim,
#: the host itself) is compiled once per set of flags.
HOST_OBJECTS: dict = {}


def build_host(fmu: Path, folder: Path, flags: list[str]) -> Path:
    """contract_host linked with the FMU's sources/ (extracted from the FMU; the host is
    compiled beside them)."""
    sources = folder / "sources"
    with zipfile.ZipFile(fmu) as archive:
        for name in archive.namelist():
            if name.startswith("sources/"):
                archive.extract(name, folder)
    c_files = sorted(p.name for p in sources.glob("*.c"))
    shutil.copyfile(HERE / "contract_host.c", sources / "contract_host.c")
    exe = folder / "contract_host"
    done = build.compile_c(_cc(), ["-std=c99", "-Wall", "-Wextra", *flags], sources, ["contract_host.c", *c_files],
                           exe, ["-lm"], HOST_OBJECTS)
    assert done.returncode == 0, done.output
    assert "warning" not in done.output, done.output
    return exe


@pytest.fixture(scope="module", params=MODELS)
def sanitized_host(request, native_fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"sanitized_{request.param}")
    return build_host(native_fmu_dir / f"{request.param}.fmu", folder,
                      ["-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                       "-fno-omit-frame-pointer"])


@pytest.fixture(scope="module", params=MODELS)
def optimized_host(request, native_fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"optimized_{request.param}")
    return build_host(native_fmu_dir / f"{request.param}.fmu", folder, ["-O2"])


SANITIZER_ENV = {"PATH": "/usr/bin:/bin", "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0",
                 "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}


@pytest.mark.parametrize("mode", ["scenario", "independent", "cycles"])
def test_the_contract_holds_under_address_and_undefined_behaviour_sanitizers(sanitized_host, mode):
    """The life cycle, refused calls (a wrong GUID, out of order, NaN input, another time, past
    stopTime), states (in place, serialized, a short buffer, half a blob), reset after an error,
    two independent instances, 200 cycles: no sanitizer report, no leak."""
    args = ["cycles", "200"] if mode == "cycles" else [mode]
    done = subprocess.run([str(sanitized_host), *args], env=SANITIZER_ENV, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-4000:]
    assert "Sanitizer" not in done.stderr and "runtime error" not in done.stderr, done.stderr[-4000:]
    if mode != "cycles":
        assert done.stdout.strip() == "ok"


def test_valgrind_finds_no_leak_and_no_invalid_access(optimized_host):
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed")
    done = subprocess.run([valgrind, "--leak-check=full", "--show-leak-kinds=all", "--errors-for-leak-kinds=all",
                           "--error-exitcode=9", str(optimized_host), "cycles", "50"],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-4000:]
    assert "All heap blocks were freed -- no leaks are possible" in done.stderr, done.stderr[-2000:]
    assert "ERROR SUMMARY: 0 errors" in done.stderr


def test_no_memory_growth_over_three_thousand_instantiate_free_cycles(optimized_host):
    """The resident set after CYCLES cycles is the one after a fifth of them (what the allocator
    and the host's stdio take once is in place by the second reading: every reading from there
    on was the same, at 2000 to 10^4 cycles) within 4 pages: a growth of 7 bytes a cycle on
    average would show. A leaked allocation a cycle shows three times over: a host that leaked
    malloc(1) a cycle (a 32 B chunk), before or after the FMU's own frees, grew by 73 728 to
    77 824 B over the 2400 cycles after the settle with each FMU (measured 2026-12-25; over the
    10^4 cycles run until then, by 254 kB to 258 kB), where the FMUs themselves grow by 0 B.
    The figures are printed."""
    done = subprocess.run([str(optimized_host), "cycles", str(CYCLES)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    rss = {int(c): int(b) for c, b in re.findall(r"rss (\d+) (\d+)", done.stdout)}
    assert sorted(rss) == [CYCLES // 10 * i for i in range(1, 11)]
    settled = rss[2 * CYCLES // 10]
    growth = rss[CYCLES] - settled
    print(f"\n{optimized_host.parent.name}: resident {rss}; after {2 * CYCLES // 10} cycles {settled} B, "
          f"after {CYCLES} {rss[CYCLES]} B: growth {growth} B")
    assert growth <= 4 * 4096, rss


def test_two_instances_in_one_process_are_independent_through_fmpy(native_plant, open_fmu):
    """Two instances of one loaded binary with other parameters, stepped in turn, each equal bit
    for bit to the same instance run alone."""
    def make(name, reals):
        f = open_fmu(native_plant, instance_name=name)
        f.init(reals=reals, integers={"dof": 17}, stop_time=1.0)
        return f

    def step(f, k):
        f.slave.setReal([f.vr("F_front"), f.vr("y_a_1")], [2e3 * math.sin(5 * k * 1e-3), 1e-3 * math.cos(3 * k * 1e-3)])
        f.slave.doStep(k * 1e-3, 1e-3)
        return f.slave.getReal([f.vr("y_c"), f.vr("a_psi_bf"), f.vr("psi_w1")])

    alone = {}
    for name, reals in (("a", {}), ("b", {"m_c": 25000.0, "V": 50.0})):
        f = make(name, reals)
        alone[name] = [step(f, k) for k in range(300)]
        f.close()
    a, b = make("a2", {}), make("b2", {"m_c": 25000.0, "V": 50.0})
    mixed = {"a": [], "b": []}
    for k in range(300):
        mixed["a"].append(step(a, k))
        mixed["b"].append(step(b, k))
    assert mixed == alone and alone["a"] != alone["b"]


def test_a_step_past_the_stop_time_is_refused(native_fmu_dir, open_fmu):
    for name in MODELS:
        f = open_fmu(native_fmu_dir / f"{name}.fmu")
        f.init(stop_time=0.01)
        for k in range(10):   # up to the stop time, with the host's rounding of k*h
            f.slave.doStep(k * 1e-3, 1e-3)
        with pytest.raises(Exception) as err:
            f.slave.doStep(0.01, 1e-3)
        assert err.value.status == 3
        assert ("fmi2DoStep: a step of 0.001 s from t = 0.01 s ends past stopTime = 0.01 s, the end of the "
                "experiment given to fmi2SetupExperiment") in f.log_text()
