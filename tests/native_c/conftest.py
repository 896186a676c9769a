"""Fixtures for the tests of the native (compiled C) FMUs: built once per session from the
sources of this checkout (fmus/c), into a folder of their own, once per run (tests/conftest.py,
`built_once`)."""
from __future__ import annotations

from pathlib import Path

import pytest

from built_once import built_once


@pytest.fixture(scope="session")
def native_fmu_dir(tmp_path_factory) -> Path:
    from fmus.c.build import build_native_fmus
    return built_once(tmp_path_factory, "native_c_fmus", build_native_fmus)


@pytest.fixture(scope="session")
def native_plant(native_fmu_dir) -> Path:
    return native_fmu_dir / "VehiclePlant.fmu"


@pytest.fixture(scope="session")
def native_controller(native_fmu_dir) -> Path:
    return native_fmu_dir / "SkyhookController.fmu"


@pytest.fixture(scope="session")
def native_fmi3_dir(native_fmu_dir) -> Path:
    """The FMI 3.0 variants of the native FMUs (built with the FMI 2.0 ones)."""
    return native_fmu_dir / "fmi3"
