"""Fixtures for the tests of the native (compiled C) FMUs: the FMUs of tests/conftest.py's
`native_fmu_dir` (built once per run from the sources of this checkout, fmus/c)."""
from __future__ import annotations

from pathlib import Path

import pytest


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
