"""The fixed-step loop in C: the macro steps and the exchange plan of a block of points with no
Python call between them (`c/fixed_step_loop.c`), for runs whose every slave is an FMU.

    loop = fixed_step_loop(coupling, algorithm, bounds)      # None: the run takes the Python loop
    rows, ending = loop.run(start, base, count, steps)       # loop.times[:rows], loop.table[:rows]

The execution (`cosim.engine.execution`) hands each block's table to the observers
(`Observer.observe_block`) and raises for the call that failed (`FixedStepLoop.error`). The C
makes the calls of the algorithm's bound plan on the same buffers, in the same order and with
the same arithmetic as the Python loop, which it equals bit for bit
(tests/native_c/test_compiled_loop.py).

It serves a run when the algorithm's step and exchange are the base class's (the plan says it
all: every fixed-step algorithm of `cosim.engine.algorithms`), every slave is an FMU loaded by
fmpy (`FmuSlave`, also lent by a pool) and no manipulator overrides a signal (a Python
function of time). The library is compiled on first use with the system's C compiler ($CC,
gcc or cc) into the user's cache folder (``$XDG_CACHE_HOME/railcosim``, else
``~/.cache/railcosim``), named by the hash of its source and flags; without a compiler every run
takes the Python loop (`unavailable_reason` says why).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import numpy as np

from .algorithms.base import READ, WRITE, WRITE_DERIVATIVES
from .slave import CosimError

__all__ = ["BLOCK_STEPS", "FixedStepLoop", "fixed_step_loop", "library", "unavailable_reason"]

#: Points per block. The rule: the Python work of a block (the observers on its table, about
#: 30 us) is under 1 % of the block's time at the native FMUs' ~3 us a step, and a stop request
#: (Ctrl-C), which the observers see between blocks, is seen within a few milliseconds (native)
#: or about 0.05 s (pythonfmu FMUs, ~50 us a step). The table is BLOCK_STEPS x signals doubles.
BLOCK_STEPS = 1024

SOURCE = Path(__file__).with_name("c") / "fixed_step_loop.c"
#: -ffp-contract=off: no fused multiply-add, so that t = start + count * base and the inputs'
#: backward differences round as in Python.
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-shared", "-fPIC", "-fvisibility=hidden", "-Wall")

COMPLETE, FAILED_STEP, FAILED_EXCHANGE, OUT_OF_RANGE = 0, 1, 2, 3
FUNCTIONS = {READ: "fmi2GetReal", WRITE: "fmi2SetReal", WRITE_DERIVATIVES: "fmi2SetRealInputDerivatives"}


class _Operation(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("function", ctypes.c_void_p), ("instance", ctypes.c_void_p),
                ("n", ctypes.c_size_t), ("vr", ctypes.c_void_p), ("slot", ctypes.c_void_p),
                ("values", ctypes.c_void_p), ("order", ctypes.c_void_p), ("previous", ctypes.c_void_p),
                ("last_time", ctypes.c_void_p)]


class _Stepper(ctypes.Structure):
    _fields_ = [("function", ctypes.c_void_p), ("instance", ctypes.c_void_p)]


class _Plan(ctypes.Structure):
    _fields_ = [("n_operations", ctypes.c_size_t), ("operations", ctypes.c_void_p),
                ("n_steppers", ctypes.c_size_t), ("steppers", ctypes.c_void_p),
                ("n_signals", ctypes.c_size_t), ("signals", ctypes.c_void_p),
                ("lo", ctypes.c_void_p), ("hi", ctypes.c_void_p)]


class Ending(ctypes.Structure):
    """Why a block ended: ``kind`` (COMPLETE, FAILED_STEP, FAILED_EXCHANGE, OUT_OF_RANGE),
    ``which`` (the stepper, the operation or the signal), the call's FMI ``status`` and ``time``
    [s]; ``rows`` written; ``interrupted``: a KeyboardInterrupt came on the way back (see `run`)."""
    _fields_ = [("kind", ctypes.c_int), ("which", ctypes.c_int), ("status", ctypes.c_int),
                ("time", ctypes.c_double), ("rows", ctypes.c_longlong)]
    interrupted = False


_LOCK = threading.Lock()
_LIBRARY: ctypes.CDLL | None = None
_REASON: str | None = None


def _compiler() -> str | None:
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return name
    return None


def _cache_folder() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "railcosim"


def _compile(cc: str) -> Path:
    """The library in the cache folder, compiled there first if it is not (atomically: a
    temporary name, then a rename, so that processes compiling at once each see a whole file)."""
    source = SOURCE.read_bytes()
    # a home folder shared by machines of other kinds keeps one library per kind
    machine = f"{platform.system()}-{platform.machine()}".lower()
    key = hashlib.sha256(b"\0".join([source, cc.encode(), machine.encode(), *(f.encode() for f in FLAGS)]))
    for folder in (_cache_folder(), Path(tempfile.gettempdir()) / f"railcosim-{os.getuid()}"):
        target = folder / f"fixed_step_loop-{machine}-{key.hexdigest()[:16]}.so"
        if target.is_file():
            return target
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd, partial = tempfile.mkstemp(prefix=".fixed_step_loop-", suffix=".so", dir=folder)
        except OSError:
            continue   # not writable: the next folder
        os.close(fd)
        try:
            done = subprocess.run([cc, *FLAGS, str(SOURCE), "-o", partial], capture_output=True, text=True)
            if done.returncode != 0:
                raise RuntimeError(f"{cc} failed on {SOURCE.name}: {done.stderr.strip()[-400:]}")
            os.replace(partial, target)
        finally:
            Path(partial).unlink(missing_ok=True)
        return target
    raise RuntimeError(f"no writable folder for the compiled loop ({_cache_folder()}, the temporary folder)")


def library() -> ctypes.CDLL | None:
    """The compiled loop's library (compiled on first use), or None: see `unavailable_reason`."""
    global _LIBRARY, _REASON
    with _LOCK:
        if _LIBRARY is None and _REASON is None:
            cc = _compiler()
            if cc is None:
                _REASON = "no C compiler ($CC, gcc, cc) for the compiled loop"
            else:
                try:
                    lib = ctypes.CDLL(str(_compile(cc)))
                    lib.cosim_fixed_steps.restype = ctypes.c_longlong
                    lib.cosim_fixed_steps.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                                      ctypes.c_longlong, ctypes.c_longlong, ctypes.c_void_p,
                                                      ctypes.c_void_p, ctypes.POINTER(Ending)]
                    _LIBRARY = lib
                except (OSError, RuntimeError) as err:
                    _REASON = str(err)
        return _LIBRARY


def unavailable_reason() -> str | None:
    """Why there is no compiled loop on this machine (None: there is one)."""
    library()
    return _REASON


def _address(array: np.ndarray) -> int:
    return array.ctypes.data


class FixedStepLoop:
    """The compiled loop of one run: its plan (the algorithm's bound operations, the steppers,
    the signal buffer, the divergence bounds) as C structures, and the block's table."""

    def __init__(self, lib: ctypes.CDLL, coupling, bound: list, bounds: tuple[np.ndarray, np.ndarray] | None,
                 block_steps: int = BLOCK_STEPS):
        self._fn = lib.cosim_fixed_steps
        self.slaves = list(coupling.slaves.values())
        self.bound = bound
        keep = []   # every array the C points into lives as long as the loop
        operations = (_Operation * max(1, len(bound)))()
        for op, b in zip(operations, bound):
            slave = b.slave
            vr = np.array(b.vrs, dtype=np.uint32)
            slot = np.ascontiguousarray(b.index, dtype=np.intp)
            values = np.zeros(len(b.vrs))
            keep += [vr, slot, values]
            op.kind, op.n = b.kind, len(b.vrs)
            op.function, op.instance = slave.fmi_address(FUNCTIONS[b.kind]), slave.instance_address()
            op.vr, op.slot, op.values = _address(vr), _address(slot), _address(values)
            if b.kind == WRITE_DERIVATIVES:
                order = np.ones(len(b.vrs), dtype=np.int32)
                keep.append(order)
                op.order, op.previous, op.last_time = _address(order), _address(b.previous), _address(b.last_time)
        steppers = (_Stepper * len(self.slaves))()
        for s, slave in zip(steppers, self.slaves):
            s.function, s.instance = slave.fmi_address("fmi2DoStep"), slave.instance_address()
        signals = coupling.signals
        self.plan = _Plan(len(bound), ctypes.addressof(operations), len(self.slaves), ctypes.addressof(steppers),
                          signals.size, _address(signals))
        if bounds is not None:
            lo, hi = (np.ascontiguousarray(b, dtype=float) for b in bounds)
            keep += [lo, hi]
            self.plan.lo, self.plan.hi = _address(lo), _address(hi)
        self._keep = (keep, operations, steppers, signals)
        self.block_steps = int(block_steps)
        self.times = np.empty(self.block_steps)
        self.table = np.empty((self.block_steps, signals.size))
        self.ending = Ending()
        self._plan_ref = ctypes.byref(self.plan)
        self._ending_ref = ctypes.byref(self.ending)

    def run(self, start: float, base: float, count: int, steps: int) -> tuple[int, Ending]:
        """Up to ``steps`` (at most `block_steps`) macro steps of ``base`` [s] from the point
        start + count * base [s]; returns (rows of `times` and `table` written, the ending).

        A SIGINT that came during the block (or that an FMU handed back to the interpreter, as
        a pythonfmu FMU does with a KeyboardInterrupt in its Python code) raises
        KeyboardInterrupt as the call returns: it is kept as ``ending.interrupted``, for the
        caller to raise once the block's rows are observed, where the Python loop raises it."""
        ending = self.ending
        ending.interrupted = False
        try:
            self._fn(self._plan_ref, start, base, count, min(steps, self.block_steps),
                     self.times.ctypes.data, self.table.ctypes.data, self._ending_ref)
        except KeyboardInterrupt:
            ending.interrupted = True
        return ending.rows, ending

    def error(self, ending: Ending) -> CosimError:
        """The CosimError the Python loop raises for the call that ended the block."""
        if ending.kind == FAILED_STEP:
            slave, function = self.slaves[ending.which], "fmi2DoStep"
        else:
            b = self.bound[ending.which]
            slave, function = b.slave, FUNCTIONS[b.kind]
        return CosimError(slave.name, function, ending.time, ending.status, slave.messages)


def fixed_step_loop(coupling, algorithm, bounds: tuple[np.ndarray, np.ndarray] | None) -> FixedStepLoop | None:
    """The compiled loop of a bound algorithm, or None when it cannot serve the run (see the
    module; `why_not` says which condition failed). ``bounds``: (lo, hi) of every signal, the
    divergence watch's, or None."""
    if why_not(coupling, algorithm) is not None:
        return None
    return FixedStepLoop(library(), coupling, algorithm.bound, bounds)


def why_not(coupling, algorithm) -> str | None:
    """Why the compiled loop cannot serve this bound algorithm on this coupling (None: it can)."""
    if not algorithm.fixed_plan:
        return f"the algorithm {algorithm.name!r} steps or exchanges in a way of its own"
    if any(b.overrides for b in algorithm.bound):
        return "a manipulator overrides a signal"
    others = [name for name, s in coupling.slaves.items() if getattr(s, "fmi_address", None) is None]
    if others:
        return f"not every slave is an FMU ({', '.join(others)})"
    if library() is None:
        return _REASON
    return None
