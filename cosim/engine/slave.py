"""Slaves: what a coupling algorithm drives. One FMU wrapper for every host in the project.

A slave is one instance of a co-simulation model with an FMI 2.0 view of it: a model
description (fmpy's ``ModelDescription``: variables, value references, declared direct
dependencies), a life cycle (instantiate, set up, set start values, initialize, step,
terminate, free) and, for the hot loop, *bound* exchange calls made once per run:

- ``reader(vrs, signals, index)`` returns ``read(t)``, which fetches the Real values of
  ``vrs`` into ``signals[index]``;
- ``writer(vrs, signals, index)`` returns ``write(t)``, which sends ``signals[index]`` to the
  inputs ``vrs``;
- ``stepper()`` returns ``step(t, h)``;
- ``derivative_writer(vrs, values, index)`` returns ``write(t)``, which sends ``values[index]``
  as the first time derivatives of the inputs ``vrs`` (fmi2SetRealInputDerivatives, order 1),
  for a model that can interpolate its inputs (``can_interpolate_inputs()``).

Each raises :class:`CosimError` (component, FMI function, time, the model's own messages)
when the model refuses. Two kinds exist:

- :class:`FmuSlave`: an FMU file through fmpy's ``FMU2Slave``, the exchange calls going
  straight to the loaded library with preallocated ctypes arrays. This is the one wrapper of
  FMUs in the project: the master, the tests and the pythonfmu-binary tools all use it.
- :class:`InProcessSlave`: a pythonfmu slave object (an adapter of ``fmus/adapters``) called
  directly in this process, no FMI binary in between. The monolithic reference is the same
  coupling algorithm driving these.

Messages: fmpy's ``addLoggerProxy`` keeps one logger for the whole process (it formats the
printf arguments ctypes cannot pass, then calls the last logger registered). Every FmuSlave
therefore registers the same module-level logger, and gives its FMU a componentEnvironment of
its own, by which that logger hands each message to the instance that sent it.
"""
from __future__ import annotations

import ctypes
import itertools
import shutil
import tempfile
import threading
from pathlib import Path
from typing import Callable

import numpy as np

FMI2_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
FMI2_WARNING = 1
FMI2_ERROR = 3
#: How many of a slave's last messages an error quotes.
QUOTED_MESSAGES = 5

ReadCall = Callable[[float], None]
WriteCall = Callable[[float], None]
StepCall = Callable[[float, float], None]


class CosimError(RuntimeError):
    """A slave failed: names the component, the FMI function, the time and the model's messages."""

    def __init__(self, component: str, function: str, time_s: float | None, status: int,
                 messages: list[str], detail: str | None = None):
        self.component, self.function, self.time_s, self.status = component, function, time_s, status
        self.messages = list(messages)
        when = "" if time_s is None else f" at t = {time_s:.9g} s"
        label = FMI2_STATUS[status] if 0 <= status < len(FMI2_STATUS) else str(status)
        said = [m for m in self.messages[-QUOTED_MESSAGES:]] + ([detail] if detail else [])
        text = ("; FMU said: " + " | ".join(said)) if said else ""
        super().__init__(f"component {component!r}: {function}{when} returned fmi2{label.capitalize()}{text}")


def variable_unit(variable) -> str:
    """The unit of an fmpy ScalarVariable (its own, else its declared type's; "" if none)."""
    if getattr(variable, "unit", None):
        return variable.unit
    declared = getattr(variable, "declaredType", None)
    return (declared.unit or "") if declared is not None else ""


class _SlaveBase:
    """What both kinds share: names, variables, the message list, start values by name."""

    kind = "?"

    def __init__(self, name: str, model_description):
        self.name = name
        self.md = model_description
        self.variables = {v.name: v for v in model_description.modelVariables}
        self.messages: list[str] = []
        self.instantiated = False
        self.initialized = False

    def vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise ValueError(f"component {self.name!r} has no variable {name!r}") from None

    def vrs(self, names) -> list[int]:
        """The value references of ``names``, in that order."""
        return [self.vr(n) for n in names]

    def log_text(self) -> str:
        """Every message the model logged, one per line."""
        return "\n".join(self.messages)

    def real_outputs(self) -> list[str]:
        """The Real outputs, in value-reference order."""
        return [v.name for v in sorted(self.md.modelVariables, key=lambda v: v.valueReference)
                if v.causality == "output" and v.type == "Real"]

    def can_interpolate_inputs(self) -> bool:
        """True when the model description declares canInterpolateInputs (FMI 2.0 co-simulation)."""
        co_simulation = getattr(self.md, "coSimulation", None)
        return bool(co_simulation is not None and co_simulation.canInterpolateInputs)

    def direct_inputs(self) -> dict[str, set[str] | None]:
        """Output name -> the inputs it depends on directly (None: the model does not say, so all)."""
        deps = {}
        for unknown in self.md.outputs:
            if unknown.dependencies is None:
                deps[unknown.variable.name] = None
            else:
                deps[unknown.variable.name] = {d.name for d in unknown.dependencies if d.causality == "input"}
        return deps

    def initialize(self, start_time: float, stop_time: float | None, values: dict) -> None:
        """Instantiate (unless instantiated already, e.g. reset after a run), set up the
        experiment, apply start values by name and initialize."""
        if not self.instantiated:
            self.instantiate()
        self.setup_experiment(start_time, stop_time)
        self.set_values(values)
        self.enter_initialization()
        self.exit_initialization()

    def _grouped(self, values: dict) -> dict[str, tuple[list[int], list]]:
        """Start values by FMI type: {type: ([vr], [value])}."""
        groups: dict[str, tuple[list[int], list]] = {}
        for name, value in values.items():
            v = self.variables.get(name)
            if v is None:
                raise ValueError(f"component {self.name!r} has no variable {name!r}")
            kind = "Integer" if v.type == "Enumeration" else v.type
            groups.setdefault(kind, ([], []))
            groups[kind][0].append(v.valueReference)
            groups[kind][1].append(value)
        return groups

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.free()


# --- FMUs -----------------------------------------------------------------------------------

_SINKS: dict[int, "FmuSlave"] = {}   # componentEnvironment -> the slave whose FMU it is
_SINK_IDS = itertools.count(1)
_SINK_LOCK = threading.Lock()
# fmpy loads an FMU's binary from inside its binaries folder: it changes the process's working
# directory there and back. Two threads loading at once can each record the other's folder as
# the one to return to, and leave the process in a folder that is removed later (every
# os.getcwd() after that fails). One load at a time keeps the working directory the caller's.
_LOAD_LOCK = threading.Lock()


def _route_message(env, instance_name, status, category, message):
    """The one logger every FmuSlave registers: hands a message to the slave that sent it."""
    slave = _SINKS.get(int(env or 0))
    if slave is not None:
        slave.log.append((int(status), category.decode("utf-8", "replace") if category else "",
                          message.decode("utf-8", "replace") if message else ""))
        slave.messages.append(slave.log[-1][2])


_LOGGER = None   # the CFUNCTYPE object of _route_message, made on first use (fmpy imported late)


class FmuSlave(_SlaveBase):
    """One instance of an FMI 2.0 co-simulation FMU, on fmpy's FMU2Slave.

    ``work_dir`` is where the FMU is extracted (``work_dir/name``); None: a temporary folder
    that ``free()`` removes. ``unzip_dir`` instead uses an FMU extracted already. ``guid``
    overrides the model description's (to test an FMU's GUID check). Raises
    ValueError/FileNotFoundError for a file that is not an FMI 2.0 co-simulation FMU, before
    anything is loaded. ``messages`` holds the text of every message the FMU logged, ``log``
    the (status, category, text) of each.
    """

    kind = "fmi"

    def __init__(self, name: str, fmu_path: Path | None = None, work_dir: Path | None = None, *,
                 unzip_dir: Path | None = None, guid: str | None = None, model_description=None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        from .interface import load_model_description
        if unzip_dir is not None:
            md = model_description or read_model_description(str(Path(unzip_dir) / "modelDescription.xml"))
        else:
            md = model_description or load_model_description(Path(fmu_path), f"component {name!r}")
        super().__init__(name, md)
        self.log: list[tuple[int, str, str]] = []
        self.fmu_path = None if fmu_path is None else Path(fmu_path)
        self._own_dir = unzip_dir is None and work_dir is None
        if unzip_dir is not None:
            self.unzip_dir = Path(unzip_dir)
        else:
            self.unzip_dir = Path(tempfile.mkdtemp(prefix="cosim_fmu_")) if work_dir is None else Path(work_dir) / name
            extract(str(self.fmu_path), str(self.unzip_dir))
        self._env = None
        self._loaded = False
        with _LOAD_LOCK:
            self.fmu = FMU2Slave(guid=md.guid if guid is None else guid, unzipDirectory=str(self.unzip_dir),
                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self._loaded = True
        dll = self.fmu.dll

    # ---- life cycle ----------------------------------------------------------------------
    def _callbacks(self):
        global _LOGGER
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy
        if _LOGGER is None:
            _LOGGER = fmi2CallbackLoggerTYPE(_route_message)
        with _SINK_LOCK:
            self._env = next(_SINK_IDS)
            _SINKS[self._env] = self
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = _LOGGER
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        callbacks.componentEnvironment = ctypes.c_void_p(self._env)
        addLoggerProxy(ctypes.byref(callbacks))
        return callbacks

    def instantiate(self, logging_on: bool = True) -> None:
        self.callbacks = self._callbacks()   # referenced for the instance's lifetime
        try:
            self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging_on)
        except Exception:
            raise CosimError(self.name, "fmi2Instantiate", None, FMI2_ERROR, self.messages) from None
        self.instantiated = True

    def _call(self, function: str, method: str, *args, time_s: float | None = None):
        try:
            return getattr(self.fmu, method)(*args)
        except Exception as err:
            raise CosimError(self.name, function, time_s, getattr(err, "status", FMI2_ERROR),
                             self.messages) from None

    def setup_experiment(self, start_time: float, stop_time: float | None = None, tolerance: float | None = None):
        self._call("fmi2SetupExperiment", "setupExperiment", tolerance, start_time, stop_time)

    def set_values(self, values: dict) -> None:
        """Set start values (parameters, inputs) by name; each FMI type in one call."""
        setters = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean", "String": "setString"}
        for kind, (vrs, vals) in self._grouped(values).items():
            self._call(f"fmi2{setters[kind][0].upper()}{setters[kind][1:]}", setters[kind], vrs, vals)

    def get_values(self, names: list[str]) -> list:
        """Current values by name (any FMI type), in the order of ``names``."""
        getters = {"Real": "getReal", "Integer": "getInteger", "Enumeration": "getInteger",
                   "Boolean": "getBoolean", "String": "getString"}
        out = []
        for name in names:
            v = self.variables[name]
            method = getters[v.type]
            out.append(self._call(f"fmi2{method[0].upper()}{method[1:]}", method, [v.valueReference])[0])
        return out

    def enter_initialization(self) -> None:
        self._call("fmi2EnterInitializationMode", "enterInitializationMode")

    def exit_initialization(self) -> None:
        self._call("fmi2ExitInitializationMode", "exitInitializationMode")
        self.initialized = True

    def do_step(self, t: float, h: float) -> None:
        status = self.fmu.dll.fmi2DoStep(self.fmu.component, t, h, 1)   # fmpy's argtypes convert t and h
        if status > FMI2_WARNING:
            raise CosimError(self.name, "fmi2DoStep", t, status, self.messages)

    def reset(self) -> None:
        """fmi2Reset: back to the state after fmi2Instantiate (start values, no experiment)."""
        self._call("fmi2Reset", "reset")
        self.initialized = False

    def terminate(self) -> None:
        if self.initialized:
            self._call("fmi2Terminate", "terminate")
            self.initialized = False

    def free(self) -> None:
        """Terminate (if initialized), free the instance, unload the library, remove a temporary
        folder. Idempotent; a failing terminate does not stop the rest."""
        try:
            if self.instantiated:
                try:
                    self.terminate()
                except CosimError:
                    pass
                self.instantiated = False
                self._loaded = False
                self.fmu.freeInstance()   # fmi2FreeInstance, then unloads the library
            elif self._loaded:
                self._loaded = False
                self.fmu.freeLibrary()
        finally:
            with _SINK_LOCK:
                _SINKS.pop(self._env, None)
            if self._own_dir:
                shutil.rmtree(self.unzip_dir, ignore_errors=True)

    # ---- the hot loop --------------------------------------------------------------------
    # The exchange calls go to the library's functions without ctypes argtypes, with their
    # arguments made once as ctypes objects (the instance pointer, the arrays, the sizes; the
    # step's times are c_double values set in place), which ctypes passes as they are. fmpy
    # declares argtypes on its functions, and checking four arguments against them costs more
    # than a native FMU's call itself (about 0.7 of 1.2 us per fmi2GetReal, `make bench`).
    def _bare(self, function: str):
        """``function`` of the loaded library as a new ctypes function object with no argtypes
        (the dll's own, with fmpy's argtypes, stays as it is for fmpy's calls)."""
        return self.fmu.dll[function]

    def _arrays(self, vrs: list[int]):
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference
        n = len(vrs)
        vr_array = (fmi2ValueReference * n)(*vrs)
        values = (fmi2Real * n)()
        view = np.ctypeslib.as_array(values) if n else np.zeros(0)
        return ctypes.c_size_t(n), vr_array, values, view

    def reader(self, vrs: list[int], signals: np.ndarray, index: np.ndarray) -> ReadCall:
        n, vr_array, values, view = self._arrays(vrs)
        get, component, name, messages = self._bare("fmi2GetReal"), self._instance(), self.name, self.messages

        def read(t: float) -> None:
            status = get(component, vr_array, n, values)
            if status > FMI2_WARNING:
                raise CosimError(name, "fmi2GetReal", t, status, messages)
            signals[index] = view
        return read

    def writer(self, vrs: list[int], signals: np.ndarray, index: np.ndarray) -> WriteCall:
        n, vr_array, values, view = self._arrays(vrs)
        set_, component, name, messages = self._bare("fmi2SetReal"), self._instance(), self.name, self.messages

        def write(t: float) -> None:
            view[:] = signals[index]
            status = set_(component, vr_array, n, values)
            if status > FMI2_WARNING:
                raise CosimError(name, "fmi2SetReal", t, status, messages)
        return write

    def derivative_writer(self, vrs: list[int], values: np.ndarray, index: np.ndarray) -> WriteCall:
        from fmpy.fmi2 import fmi2Integer
        n, vr_array, buffer, view = self._arrays(vrs)
        order = (fmi2Integer * n.value)(*([1] * n.value))
        set_derivatives, component = self._bare("fmi2SetRealInputDerivatives"), self._instance()
        name, messages = self.name, self.messages

        def write(t: float) -> None:
            view[:] = values[index]
            status = set_derivatives(component, vr_array, n, order, buffer)
            if status > FMI2_WARNING:
                raise CosimError(name, "fmi2SetRealInputDerivatives", t, status, messages)
        return write

    def _instance(self) -> ctypes.c_void_p:
        return ctypes.c_void_p(self.fmu.component)

    def fmi_address(self, function: str) -> int:
        """The address of the FMI function ``function`` (e.g. "fmi2DoStep") in the loaded
        library, for a loop in C that calls it (`cosim.engine.compiled`)."""
        return ctypes.cast(self._bare(function), ctypes.c_void_p).value

    def instance_address(self) -> int:
        """The fmi2Component of the instantiated FMU, for a loop in C."""
        return int(self.fmu.component)

    def raw_call(self, kind: str, vrs: list[int]) -> tuple:
        """(ctypes function, instance, vr array, n, value array) of the bare fmi2GetReal ("get")
        or fmi2SetReal ("set") the hot loop makes, for benchmarks that time the FMI calls alone:
        call as ``fn(instance, vrs, n, values)``; no status check."""
        n, vr_array, values, _ = self._arrays(vrs)
        return self._bare("fmi2GetReal" if kind == "get" else "fmi2SetReal"), self._instance(), vr_array, n, values

    def raw_step(self) -> tuple:
        """(fmi2DoStep, instance, t, h) as the hot loop calls it, for benchmarks: set ``t.value``
        and ``h.value`` [s], then call ``fn(instance, t, h, 1)``."""
        return self._bare("fmi2DoStep"), self._instance(), ctypes.c_double(), ctypes.c_double()

    def stepper(self) -> StepCall:
        do_step, component, name, messages = self._bare("fmi2DoStep"), self._instance(), self.name, self.messages
        t_arg, h_arg = ctypes.c_double(), ctypes.c_double()

        def step(t: float, h: float) -> None:
            t_arg.value, h_arg.value = t, h
            status = do_step(component, t_arg, h_arg, 1)
            if status > FMI2_WARNING:
                raise CosimError(name, "fmi2DoStep", t, status, messages)
        return step


# --- in-process slaves ----------------------------------------------------------------------

class InProcessSlave(_SlaveBase):
    """A pythonfmu slave object driven directly in this process (no FMI binary, no ctypes).

    ``factory(instance_name=..., resources=...)`` creates the slave object (an adapter class);
    ``model_description`` is the fmpy ModelDescription of the FMU it stands for, so the
    algorithm plans the same exchange as for the FMU. The slave's log messages and any
    exception it raises become this slave's messages and a CosimError, as with an FMU.
    """

    kind = "in-process"

    def __init__(self, name: str, factory: Callable, model_description, resources: str | None = None):
        super().__init__(name, model_description)
        self._factory = factory
        self._resources = resources
        self.obj = None

    def _guard(self, function: str, call, *args, time_s: float | None = None):
        try:
            result = call(*args)
        except Exception as err:
            self._drain()
            raise CosimError(self.name, function, time_s, FMI2_ERROR, self.messages,
                             detail=f"{type(err).__name__}: {err}") from None
        self._drain()
        return result

    def _drain(self) -> None:
        if self.obj is not None and self.obj.log_queue:
            self.messages.extend(str(m.msg) for m in self.obj.log_queue)
            self.obj.log_queue.clear()

    def instantiate(self, logging_on: bool = True) -> None:
        self.obj = self._guard("fmi2Instantiate", self._create)
        self.instantiated = True

    def _create(self):
        return self._factory(instance_name=self.name, resources=self._resources)

    def setup_experiment(self, start_time: float, stop_time: float | None = None, tolerance: float | None = None):
        self._guard("fmi2SetupExperiment", self.obj.setup_experiment, start_time, stop_time, tolerance)

    def set_values(self, values: dict) -> None:
        setters = {"Real": self.obj.set_real, "Integer": self.obj.set_integer,
                   "Boolean": self.obj.set_boolean, "String": self.obj.set_string}
        for kind, (vrs, vals) in self._grouped(values).items():
            self._guard(f"fmi2Set{kind}", setters[kind], vrs, vals)

    def get_values(self, names: list[str]) -> list:
        getters = {"Real": self.obj.get_real, "Integer": self.obj.get_integer, "Enumeration": self.obj.get_integer,
                   "Boolean": self.obj.get_boolean, "String": self.obj.get_string}
        return [self._guard(f"fmi2Get{self.variables[n].type}", getters[self.variables[n].type],
                            [self.variables[n].valueReference])[0] for n in names]

    def enter_initialization(self) -> None:
        self._guard("fmi2EnterInitializationMode", self.obj.enter_initialization_mode)

    def exit_initialization(self) -> None:
        self._guard("fmi2ExitInitializationMode", self.obj.exit_initialization_mode)
        self.initialized = True

    def do_step(self, t: float, h: float) -> None:
        self.stepper()(t, h)

    def reset(self) -> None:
        self._drain()
        self.obj = self._guard("fmi2Reset", self._create)
        self.initialized = False

    def terminate(self) -> None:
        if self.initialized:
            self._guard("fmi2Terminate", self.obj.terminate)
            self.initialized = False

    def free(self) -> None:
        if self.instantiated:
            try:
                self.terminate()
            except CosimError:
                pass
            self.obj = None
            self.instantiated = False

    def reader(self, vrs: list[int], signals: np.ndarray, index: np.ndarray) -> ReadCall:
        vr_list, guard = list(vrs), self._guard

        def read(t: float) -> None:
            signals[index] = guard("fmi2GetReal", self.obj.get_real, vr_list, time_s=t)
        return read

    def writer(self, vrs: list[int], signals: np.ndarray, index: np.ndarray) -> WriteCall:
        vr_list, guard = list(vrs), self._guard

        def write(t: float) -> None:
            guard("fmi2SetReal", self.obj.set_real, vr_list, signals[index].tolist(), time_s=t)
        return write

    def derivative_writer(self, vrs: list[int], values: np.ndarray, index: np.ndarray) -> WriteCall:
        vr_list, orders, guard = list(vrs), [1] * len(vrs), self._guard

        def write(t: float) -> None:
            guard("fmi2SetRealInputDerivatives", self.obj.set_real_input_derivatives, vr_list, orders,
                  values[index].tolist(), time_s=t)
        return write

    def stepper(self) -> StepCall:
        guard, name, messages = self._guard, self.name, self.messages

        def step(t: float, h: float) -> None:
            if not guard("fmi2DoStep", self.obj.do_step, t, h, time_s=t):
                raise CosimError(name, "fmi2DoStep", t, 2, messages, detail="do_step returned a false value")
        return step
