"""Builds made once per pytest run and shared by its xdist workers (tests/conftest.py's FMU
fixtures)."""
from __future__ import annotations

import fcntl
import os
import shutil
from pathlib import Path


def built_once(tmp_path_factory, name: str, build) -> Path:
    """A folder that `build(folder)` fills from this checkout's sources, built once per pytest
    run and copied into this session's own temporary folder (`name` under its basetemp).

    Under pytest-xdist each worker process is a session of its own, and a build that test files
    on both workers need was made once on each. The workers of one run share their basetemp's
    parent (removed when the next run starts): the first worker to get there builds into it
    under a file lock, the others wait and copy. Each session gets a copy, not the shared
    folder: tests write into their FMU folders (a system file beside the FMUs). Without xdist,
    the session builds into its own folder as before."""
    own = tmp_path_factory.mktemp(name)
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        build(own)
        return own
    shared_root = tmp_path_factory.getbasetemp().parent / "built_once"
    shared_root.mkdir(exist_ok=True)
    shared, complete = shared_root / name, shared_root / f"{name}.complete"
    with open(shared_root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)              # released when the file closes
        if not complete.is_file():                    # a worker that failed left no marker
            shutil.rmtree(shared, ignore_errors=True)
            shared.mkdir()
            build(shared)
            complete.touch()
    shutil.copytree(shared, own, dirs_exist_ok=True)
    return own
