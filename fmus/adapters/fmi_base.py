"""What every FMU of this project shares, on top of pythonfmu's Fmi2Slave.

- Real variables live in one numpy array, so get/set of many variables is one vectorized
  operation, not a Python loop per variable (pythonfmu's default).
- Every Real variable has a unit; the model description gets UnitDefinitions, true output
  dependencies, InitialUnknowns, the declared ranges (min/max) and a DefaultExperiment
  (pythonfmu writes none of these).
- Outputs are computed lazily, at the first get after an input or the state changed, so an
  output with direct feedthrough sees the inputs set at the same communication point.
- The FMI 2.0 co-simulation state machine is enforced (FMI 2.0.4, section 4.2.4), from one
  table of which call is allowed in which state and one rule of which variable may be set in
  which state (`fmi_rules`: the engine checks a host's start values with the same rule): a call
  in a state that does not allow it, a variable that cannot be set then, a step that does not
  start at the current communication point or that would end past the stop time the host set,
  a step size that is not finite and > 0, an unknown value reference, a value of the wrong type,
  a non-finite input: each raises `FmiCallError` (a ValueError), which the FMU's binary reports
  as fmi2Error with the message logged, and the instance goes to the error state.
- Bad parameters are refused at fmi2ExitInitializationMode (or at the first get of
  initialization mode, which computes the outputs from them), with an exception whose
  message names the variable, its value and what is allowed.
- The FMU state saved by fmi2GetFMUstate is the complete internal state, not just the
  registered variables; serialized it is data only (a JSON header naming the FMU and the
  version of its interface, then float64 arrays: :func:`encode_state`). A blob of another FMU,
  of another version, of another model (`model_structure`: the plant's DOF count) or whose time
  lies outside its own start and stop time is refused, with the reason.
- A subclass that sets ``can_interpolate_inputs`` accepts first derivatives of its inputs
  (fmi2SetRealInputDerivatives, order 1) and declares canInterpolateInputs; the derivatives
  hold for the next fmi2DoStep only (see ``input_derivatives``).

This file is bundled into each FMU beside the libraries it adapts and `fmi_rules` (the
project's `cosim/fmi_rules.py`); inside an FMU it imports nothing from the installed project.
"""
from __future__ import annotations

import hashlib
import json
import math
import numbers
import struct
from functools import cached_property
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu import DefaultExperiment

# FMI's rules, bundled beside this file in every FMU (fmus/build.py); in this process the same
# sibling name is the project's cosim/fmi_rules.py (fmus/adapters/__init__.py).
from .fmi_rules import (ALLOWED, ERROR, INITIALIZATION_MODE, INSTANTIATED, STATES, STEP_COMPLETE, TERMINATED,
                        allowed_in, settable)

# SI base-unit exponents of every unit string the project uses.
UNITS: dict[str, dict[str, int]] = {
    "1": {}, "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "s": {"s": 1}, "Hz": {"s": -1}, "kg": {"kg": 1}, "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2}, "N/m": {"kg": 1, "s": -2}, "N.s/m": {"kg": 1, "s": -1},
    "W": {"kg": 1, "m": 2, "s": -3}, "m.rad": {"m": 1, "rad": 1},
}

#: fmi2Integer is a 32-bit int (fmi2TypesPlatform.h).
INT32_MIN, INT32_MAX = -2**31, 2**31 - 1

#: The run every FMU of the project is designed for, unless a host says otherwise: the study's
#: default (10 s at the 1 ms macro step at which its figures are converged, docs/convergence.md).
DEFAULT_EXPERIMENT = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=1e-3)

# The hot paths' rows of the table (fmi_rules.ALLOWED), looked up once.
_GET_REAL, _SET_REAL, _DO_STEP = ALLOWED["fmi2GetReal"], ALLOWED["fmi2SetReal"], ALLOWED["fmi2DoStep"]
#: The states in which a variable may be set (fmi_rules.settable tells which variables).
SET_STATES = tuple(s for s in STATES if s in _SET_REAL)
#: How far a step may end past the stop time, relative to the step: the host's and the FMU's
#: time arithmetic (k*h against a running sum) differ by rounding, not more.
TIME_TOLERANCE = 1e-6

#: Serialized FMU state: magic, format version, header length, then the header (UTF-8 JSON)
#: and the arrays (float64, little-endian) it lists.
STATE_MAGIC = b"RCFS"
STATE_FORMAT = 1
_STATE_PREFIX = struct.Struct("<4sII")
#: A header longer than this is not one of ours (ours are a few hundred bytes).
MAX_STATE_HEADER_BYTES = 1 << 20


#: What a call the FMI 2.0 standard, or this FMU's variables, do not allow raises. A builtin on
#: purpose: the binary names a builtin exception unqualified ("ValueError: fmi2DoStep: ..."), a
#: class of ours by its bundled module path, which says nothing to the user.
FmiCallError = ValueError


class UnitReal(Real):
    """A pythonfmu Real variable that writes its unit, and its range if it has one, into the
    model description."""

    def __init__(self, name: str, unit: str, min: float | None = None, max: float | None = None, **kwargs):
        if unit not in UNITS:
            raise ValueError(f"unit {unit!r} of {name} is not defined in fmi_base.UNITS")
        super().__init__(name, **kwargs)
        self.unit, self.min, self.max = unit, min, max

    def to_xml(self) -> Element:
        node = super().to_xml()
        node.find("Real").set("unit", self.unit)
        return _with_range(node, "Real", self.min, self.max, lambda v: repr(float(v)))


class BoundedInteger(Integer):
    """A pythonfmu Integer variable that writes its range (min, max) into the model description."""

    def __init__(self, name: str, min: int | None = None, max: int | None = None, **kwargs):
        super().__init__(name, **kwargs)
        self.min, self.max = min, max

    def to_xml(self) -> Element:
        return _with_range(super().to_xml(), "Integer", self.min, self.max, lambda v: str(int(v)))


def _with_range(node: Element, kind: str, low, high, literal) -> Element:
    """A variable's XML with the declared range (min, max; None: no bound) on its ``kind`` element."""
    element = node.find(kind)
    for attribute, value in (("min", low), ("max", high)):
        if value is not None:
            element.set(attribute, literal(value))
    return node


class FmuAdapter(Fmi2Slave):
    """Base of the project's slaves. A subclass declares its variables in __init__ with
    `real_parameter`, `integer_parameter`, `string_parameter`, `real_input`, `real_output`, and
    implements:

    - `build()`: read the parameters and create the library objects (may raise ValueError);
    - `compute_outputs(inputs, outputs)`: fill the output array from the inputs and state;
    - `advance(t, h)`: move the internal state over [t, t+h] [s];
    - `internal_state()` / `restore_internal_state(array)`: the library objects' state as one
      1-D float array (None before `build`).
    `output_dependencies()` tells which inputs each output depends on directly. The current
    communication point is `self.time` [s]; the experiment's `self.start_time` and
    `self.stop_time` (None: not given) are set by fmi2SetupExperiment.
    """

    default_experiment = DEFAULT_EXPERIMENT
    #: FMI 2.0 canInterpolateInputs: True in a subclass whose `advance` uses `input_derivatives()`.
    can_interpolate_inputs = False

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._vr_of: dict[str, int] = {}
        self._reals: dict[int, int] = {}       # value reference -> index into the value array
        self._values = np.zeros(0)
        self._rebuild_index()
        self.explicitly_set: set[str] = set()  # parameters the host set (they override a preset)
        self._state = INSTANTIATED
        self._describing = False   # to_xml reads the start values through the getters
        self._built = False        # build() ran with the parameters now set
        self._built_key = None
        self._outputs_dirty = True
        self.start_time, self.stop_time = 0.0, None
        self.time = 0.0
        self._stop_limit = math.inf
        self._input_derivatives = np.zeros(0)   # per input, in declaration order; NaN = not set

    # ---- declaration -------------------------------------------------------------------
    def _register_real(self, name, unit, description, causality, variability, start, min=None, max=None):
        vr = len(self.vars)
        idx = self._values.size
        self._values = np.append(self._values, 0.0 if start is None else float(start))
        self._vr_of[name] = vr
        self._reals[vr] = idx
        var = UnitReal(name, unit, min=min, max=max, causality=causality, variability=variability,
                       description=description, start=start,
                       getter=lambda i=idx: float(self._values[i]),
                       setter=lambda v, i=idx: self._values.__setitem__(i, v))
        self.register_variable(var, nested=False)
        self._rebuild_index()
        return vr

    def real_parameter(self, name: str, unit: str, description: str, start: float,
                       min: float | None = None, max: float | None = None) -> None:
        """A Real parameter; ``min``/``max`` [unit] are the declared range (inclusive)."""
        self._register_real(name, unit, description, Fmi2Causality.parameter, Fmi2Variability.fixed, start, min, max)

    def real_input(self, name: str, unit: str, description: str, start: float = 0.0) -> None:
        self._register_real(name, unit, description, Fmi2Causality.input, Fmi2Variability.continuous, start)

    def real_output(self, name: str, unit: str, description: str,
                    min: float | None = None, max: float | None = None) -> None:
        """A Real output; ``min``/``max`` [unit]: the range the model is designed to operate in."""
        self._register_real(name, unit, description, Fmi2Causality.output, Fmi2Variability.continuous, None, min, max)

    def integer_parameter(self, name: str, description: str, start: int,
                          min: int | None = None, max: int | None = None) -> None:
        """An Integer parameter; ``min``/``max`` the declared range (inclusive)."""
        setattr(self, name, int(start))
        self._vr_of[name] = len(self.vars)
        self.register_variable(BoundedInteger(name, min=min, max=max, causality=Fmi2Causality.parameter,
                                              variability=Fmi2Variability.fixed, description=description,
                                              start=int(start), setter=lambda v, n=name: self._set_param_attr(n, int(v))),
                               nested=False)

    def string_parameter(self, name: str, description: str, start: str) -> None:
        setattr(self, name, str(start))
        self._vr_of[name] = len(self.vars)
        self.register_variable(String(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                      description=description, start=str(start),
                                      setter=lambda v, n=name: self._set_param_attr(n, str(v))),
                               nested=False)

    def _set_param_attr(self, name, value):
        setattr(self, name, value)
        self.explicitly_set.add(name)
        self._built = False

    def _rebuild_index(self):
        """What each Real value is, from its variable: its causality (one array, which every
        index below is read from) and, per state, whether a host may set it (fmi_rules.settable)."""
        variables = [self.vars[vr] for vr in self._reals]   # in value order (values are appended)
        self._causality = np.array([v.causality.name for v in variables], dtype=object)
        self._settable = {state: np.array([settable(v.causality.name, v.variability.name, state) for v in variables],
                                          dtype=bool) for state in SET_STATES}
        self._vr_to_idx = np.full(len(self.vars) + 1, -1, dtype=int)
        for vr, idx in self._reals.items():
            self._vr_to_idx[vr] = idx
        self._inputs, self._outputs, self._parameters = (np.flatnonzero(self._causality == c)
                                                         for c in ("input", "output", "parameter"))
        self._input_position = np.full(self._values.size, -1, dtype=int)   # value index -> input number
        self._input_position[self._inputs] = np.arange(self._inputs.size)
        self._input_derivatives = np.full(self._inputs.size, np.nan)
        self._index_cache = {}
        # One writer for the life of the value array, not a new object per output computation.
        self._output_writer = _OutputWriter(self._values, self._outputs)

    # ---- the state machine -------------------------------------------------------------
    def _require(self, function: str) -> None:
        """FmiCallError (and the error state) unless the table allows ``function`` in this state."""
        if self._state not in ALLOWED[function]:
            current = self._state
            self._state = ERROR
            raise FmiCallError(f"{function} is not allowed in state '{current}' (allowed in: {allowed_in(function)})")

    def _failed(self, err: BaseException):
        """An exception that ends an FMI call: the instance goes to the error state."""
        if isinstance(err, Exception):
            self._state = ERROR
        return err

    def _ensure_built(self) -> None:
        if not self._built:
            self.build()
            self._built = True
            self._built_key = self._configuration()
            self._outputs_dirty = True

    def _configuration(self) -> tuple:
        """Everything build() reads: the parameters' values, which of them the host set."""
        attrs = tuple((n, getattr(self, n)) for n, vr in self._vr_of.items() if vr not in self._reals)
        return self._values[self._parameters].tobytes(), attrs, tuple(sorted(self.explicitly_set))

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None):
        self._require("fmi2SetupExperiment")
        if not math.isfinite(start_time):
            raise self._failed(FmiCallError(f"fmi2SetupExperiment: startTime = {start_time!r} s is not allowed: "
                                            "must be finite"))
        if stop_time is not None and not (math.isfinite(stop_time) and stop_time >= start_time):
            raise self._failed(FmiCallError(f"fmi2SetupExperiment: stopTime = {stop_time!r} s is not allowed: "
                                            f"must be finite and >= startTime = {start_time!r} s"))
        self.start_time, self.stop_time = float(start_time), None if stop_time is None else float(stop_time)
        self.time = self.start_time
        self._set_stop_limit()

    def _set_stop_limit(self) -> None:
        """The latest end of a step [s] but for TIME_TOLERANCE of the step: the stop time to
        rounding (inf without a stop time)."""
        stop = self.stop_time
        self._stop_limit = math.inf if stop is None else stop + 8 * math.ulp(stop)

    def enter_initialization_mode(self):
        self._require("fmi2EnterInitializationMode")
        self._state = INITIALIZATION_MODE

    def exit_initialization_mode(self):
        self._require("fmi2ExitInitializationMode")
        try:
            self._ensure_built()
        except Exception as err:
            raise self._failed(err)
        self._state = STEP_COMPLETE
        self._outputs_dirty = True

    def terminate(self):
        self._require("fmi2Terminate")
        self._state = TERMINATED

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._state not in _DO_STEP:
            self._require("fmi2DoStep")
        if not (step_size > 0.0 and math.isfinite(step_size)):
            raise self._failed(FmiCallError(f"fmi2DoStep: communicationStepSize = {step_size!r} s is not allowed: "
                                            "must be finite and > 0"))
        # The host's time and ours may differ by rounding (k*h against a running sum), not more.
        if not abs(current_time - self.time) <= TIME_TOLERANCE * step_size + 8 * math.ulp(self.time):
            raise self._failed(FmiCallError(
                f"fmi2DoStep: currentCommunicationPoint = {current_time!r} s is not allowed: the FMU is at "
                f"t = {self.time!r} s, and a step starts where the last one ended"))
        # FMI 2.0: with a stop time defined in fmi2SetupExperiment, computing past it is an error.
        if current_time + step_size > self._stop_limit + TIME_TOLERANCE * step_size:
            raise self._failed(FmiCallError(
                f"fmi2DoStep: communicationStepSize = {step_size!r} s is not allowed at t = {current_time!r} s: "
                f"the step would end at t = {current_time + step_size!r} s, past the stop time "
                f"{self.stop_time!r} s set in fmi2SetupExperiment"))
        try:
            self.advance(current_time, step_size)
        except Exception as err:
            raise self._failed(err)
        self.time = current_time + step_size
        self._input_derivatives[:] = np.nan   # they held for this step only
        self._outputs_dirty = True
        return True

    # ---- values ------------------------------------------------------------------------
    def real(self, name: str) -> float:
        """The current value of a Real variable by name."""
        return float(self._values[self._reals[self._vr_of[name]]])

    def set_real_value(self, name: str, value: float) -> None:
        """Store the value of a Real variable by name (e.g. a parameter's value in effect)."""
        self._values[self._reals[self._vr_of[name]]] = value

    def input_values(self) -> np.ndarray:
        """The current inputs, in declaration order (a copy)."""
        return self._values[self._inputs]

    def _lookup(self, vrs) -> tuple[np.ndarray, frozenset, bool]:
        """(indices into the value array, the states in which all of them may be set, any a
        parameter) of a list of value references. Cached per list: a host asks for the same few
        lists every step, and converting and checking a list costs more than the get or set."""
        key = tuple(vrs)
        hit = self._index_cache.get(key)
        if hit is None:
            refs = np.asarray(key, dtype=np.int64).reshape(-1)
            inside = (refs >= 0) & (refs < self._vr_to_idx.size)
            idx = np.full(refs.size, -1, dtype=int)
            idx[inside] = self._vr_to_idx[refs[inside]]
            if (idx < 0).any():
                bad = [int(vr) for vr, i in zip(refs, idx) if i < 0]
                raise FmiCallError(f"value reference(s) {bad} are not Real variables of {self.modelName}")
            idx.flags.writeable = False   # shared by every later call with this list
            hit = (idx, frozenset(s for s, mask in self._settable.items() if mask[idx].all()),
                   bool((self._causality[idx] == "parameter").any()))
            if len(self._index_cache) >= 64:   # a host that asks for ever new lists: stay small
                self._index_cache.clear()
            self._index_cache[key] = hit
        return hit

    def get_real(self, vrs):
        if self._state not in _GET_REAL and not self._describing:
            self._require("fmi2GetReal")
        try:
            idx = self._lookup(vrs)[0]
            if self._outputs_dirty:
                self._refresh_outputs()
        except Exception as err:
            raise self._failed(err)
        return self._values[idx].tolist()

    def _refresh_outputs(self) -> None:
        if self._state is INITIALIZATION_MODE:
            # FMI: outputs are available in initialization mode, computed from the parameters
            # and inputs set so far; build() sees them (and refuses bad ones) here already.
            self._ensure_built()
        elif not self._built:
            return   # the error state before a successful build: the values as they are
        self.compute_outputs(self._values[self._inputs], self._output_writer)
        self._outputs_dirty = False

    def set_real(self, vrs, values):
        state = self._state
        if state not in _SET_REAL:
            self._require("fmi2SetReal")
        try:
            idx, settable_in, any_parameter = self._lookup(vrs)
            if state not in settable_in:
                self._refuse_set(vrs, idx, state)
            # A finite sum means finite values; only a non-finite one (or an overflow) needs the
            # element-wise test.
            if not math.isfinite(sum(values)):
                self._check_inputs_finite(vrs, values, idx)
            self._values[idx] = values
        except Exception as err:
            raise self._failed(err)
        if state is not STEP_COMPLETE:
            self.explicitly_set.update(self.vars[vr].name for vr in vrs)
            if any_parameter:
                self._built = False
        self._outputs_dirty = True

    def set_real_input_derivatives(self, vrs, orders, values):
        """fmi2SetRealInputDerivatives: first time derivatives [unit/s] of Real inputs, for the
        next step only. Refused (fmi2Error) for an FMU that does not interpolate its inputs, a
        variable that is not an input, an order other than 1 or a value that is not finite."""
        function = "fmi2SetRealInputDerivatives"
        self._require(function)
        try:
            if not self.can_interpolate_inputs:
                raise FmiCallError(f"{function} is not supported: this FMU does not interpolate its inputs "
                                   "(canInterpolateInputs = false)")
            if not len(vrs) == len(orders) == len(values):
                raise FmiCallError(f"{function}: {len(vrs)} value references, {len(orders)} orders, "
                                   f"{len(values)} values")
            position = self._input_position[self._lookup(vrs)[0]]
            # This runs at every step of a ramped coupling: three whole-list tests first, the
            # element-wise one (which names the offending variable) only when one of them fails.
            all_inputs = position.size == 0 or position.min() >= 0
            all_first_order = isinstance(orders, (list, tuple)) and orders.count(1) == len(orders)
            if all_inputs and all_first_order and math.isfinite(sum(values)):
                self._input_derivatives[position] = values
                return
            for vr, pos, order, value in zip(vrs, position, orders, values):
                name = self.vars[vr].name
                if pos < 0:
                    raise FmiCallError(f"{function}: derivative of {name} is not allowed: {name} is not an input")
                if int(order) != 1:
                    raise FmiCallError(f"{function}: derivative order = {order} of {name} is not allowed: must be 1 "
                                       "(this FMU ramps its inputs linearly over a step)")
                if not math.isfinite(value):
                    raise FmiCallError(f"{function}: derivative of {name} = {value!r} is not allowed: must be finite")
            self._input_derivatives[position] = values
        except Exception as err:
            raise self._failed(err)

    def input_derivatives(self) -> np.ndarray | None:
        """The first derivatives of the inputs set for this step, in declaration order (NaN for an
        input that has none), or None when none was set."""
        d = self._input_derivatives
        return None if np.isnan(d).all() else d.copy()

    def _refuse_set(self, vrs, idx, state):
        names = [self.vars[vr].name for vr, ok in zip(vrs, self._settable[state][idx]) if not ok]
        raise FmiCallError(f"fmi2SetReal: variable(s) {names} cannot be set {_when(state)}")

    def _check_inputs_finite(self, vrs, values, idx):
        for vr, value, i in zip(vrs, values, idx):
            if self._input_position[i] >= 0 and not math.isfinite(value):
                raise FmiCallError(f"fmi2SetReal: input {self.vars[vr].name} = {value!r} at t = {self.time!r} s "
                                   "is not allowed: inputs must be finite")

    def _typed_variable(self, function: str, vr, kind):
        var = self.vars.get(int(vr)) if isinstance(vr, numbers.Integral) else None
        if var is None or not isinstance(var, kind):
            article = "an" if kind.__name__[0] in "AEIOU" else "a"
            raise FmiCallError(f"{function}: value reference {vr!r} is not {article} {kind.__name__} variable of "
                               f"{self.modelName}")
        return var

    def _get_typed(self, function: str, kind, vrs, convert):
        if self._state not in ALLOWED[function] and not self._describing:
            self._require(function)
        try:
            return [convert(self._typed_variable(function, vr, kind).getter()) for vr in vrs]
        except Exception as err:
            raise self._failed(err)

    def _set_typed(self, function: str, kind, vrs, values, convert):
        self._require(function)
        try:
            if len(vrs) != len(values):
                raise FmiCallError(f"{function}: {len(values)} values for {len(vrs)} value references")
            for vr, value in zip(vrs, values):
                var = self._typed_variable(function, vr, kind)
                if not settable(var.causality.name, var.variability.name, self._state) or var.setter is None:
                    raise FmiCallError(f"{function}: variable(s) {[var.name]} cannot be set {_when(self._state)}")
                var.setter(convert(var.name, value))
        except Exception as err:
            raise self._failed(err)

    def get_integer(self, vrs):
        return self._get_typed("fmi2GetInteger", Integer, vrs, int)

    def get_boolean(self, vrs):
        return self._get_typed("fmi2GetBoolean", Boolean, vrs, bool)

    def get_string(self, vrs):
        return self._get_typed("fmi2GetString", String, vrs, str)

    def set_integer(self, vrs, values):
        self._set_typed("fmi2SetInteger", Integer, vrs, values, _int32)

    def set_boolean(self, vrs, values):
        self._set_typed("fmi2SetBoolean", Boolean, vrs, values, lambda name, v: bool(v))

    def set_string(self, vrs, values):
        self._set_typed("fmi2SetString", String, vrs, values, _text)

    @property
    def initialized(self) -> bool:
        """True after fmi2ExitInitializationMode succeeded (the library objects exist)."""
        return self._state in (STEP_COMPLETE, TERMINATED)

    @property
    def outputs_current(self) -> bool:
        """True when the last `compute_outputs` saw the current inputs and state (nothing was
        set or stepped since): `advance` may then skip handing the inputs to the library again."""
        return not self._outputs_dirty

    # ---- FMU state ---------------------------------------------------------------------
    @cached_property
    def interface_version(self) -> str:
        """A digest of this FMU's variables (name, causality, variability, type, unit) and of
        the state format: two FMUs that agree on it can exchange FMU states."""
        described = [(v.name, v.causality.name, v.variability.name, type(v).__name__, getattr(v, "unit", ""))
                     for v in self.vars.values()]
        text = json.dumps([self.modelName, STATE_FORMAT, described])
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]

    def _get_fmu_state(self) -> dict:
        internal = self.internal_state() if self._built else None
        header = {"fmu": self.modelName, "interface": self.interface_version, "model": self.model_structure(),
                  "state": self._state,
                  "time": self.time, "start_time": self.start_time, "stop_time": self.stop_time,
                  "integers": {n: getattr(self, n) for n, vr in self._vr_of.items()
                               if isinstance(self.vars[vr], Integer)},
                  "strings": {n: getattr(self, n) for n, vr in self._vr_of.items()
                              if isinstance(self.vars[vr], String)},
                  "explicit": sorted(self.explicitly_set),
                  # JSON has no NaN: an input without a derivative is null
                  "input_derivatives": [None if math.isnan(d) else float(d) for d in self._input_derivatives]}
        return {"header": header, "values": self._values.copy(),
                "internal": None if internal is None else np.array(internal, dtype=np.float64).reshape(-1)}

    def _set_fmu_state(self, state: dict):
        try:
            self._check_saved_state(state)
            header = state["header"]
            self._values[:] = state["values"]
            for name, value in {**header["integers"], **header["strings"]}.items():
                setattr(self, name, value)
            self.explicitly_set = set(header["explicit"])
            self.start_time, self.stop_time, self.time = header["start_time"], header["stop_time"], header["time"]
            self._set_stop_limit()
            self._input_derivatives[:] = [np.nan if d is None else d for d in header["input_derivatives"]]
            self._state = header["state"]
            if state["internal"] is None:
                self._built = False   # saved before the library objects existed: built at initialization
            else:
                if not self._built or self._built_key != self._configuration():
                    self._built = False
                    self._ensure_built()
                current = np.asarray(self.internal_state(), dtype=np.float64).reshape(-1)
                if current.size != state["internal"].size:
                    raise FmiCallError(f"fmi2SetFMUstate: the state holds {state['internal'].size} internal values, "
                                       f"the model built from its parameters has {current.size}")
                self.restore_internal_state(state["internal"].copy())
            self._outputs_dirty = True
        except Exception as err:
            raise self._failed(err)

    def _check_saved_state(self, state) -> None:
        """FmiCallError unless ``state`` is a state of this FMU, of this interface version, whose
        every entry has the type and size this instance needs."""
        def bad(what):
            return FmiCallError(f"not an FMU state of this FMU: {what}")
        if not isinstance(state, dict) or set(state) != {"header", "values", "internal"}:
            raise bad("wrong layout")
        header = state["header"]
        if not isinstance(header, dict):
            raise bad("no header")
        if header.get("fmu") != self.modelName:
            raise bad(f"it is a state of {header.get('fmu')!r}, not of {self.modelName!r}")
        if header.get("interface") != self.interface_version:
            raise bad(f"it is a state of another version of {self.modelName} (interface {header.get('interface')!r}, "
                      f"this FMU's is {self.interface_version!r})")
        if header.get("state") not in STATES:
            raise bad(f"state {header.get('state')!r} is not an FMI 2.0 state")
        if header.get("model") != self.model_structure():
            raise bad(f"it is a state of a {self.modelName} with {_described(header.get('model'))}; this instance is "
                      f"one with {_described(self.model_structure())} (a state restores the model it was "
                      "saved from: set the parameters that choose the model first)")
        for key in ("time", "start_time"):
            if not _is_finite_number(header.get(key)):
                raise bad(f"{key} = {header.get(key)!r} is not a finite number")
        if header.get("stop_time") is not None and not _is_finite_number(header["stop_time"]):
            raise bad(f"stop_time = {header['stop_time']!r} is not a finite number")
        time, start, stop = header["time"], header["start_time"], header["stop_time"]
        if time < start - _time_slack(start):
            raise bad(f"its time = {time!r} s is not allowed: before its start time {start!r} s")
        if stop is not None and time > stop + _time_slack(stop):
            raise bad(f"its time = {time!r} s is not allowed: after its stop time {stop!r} s")
        for kind, check in (("integers", lambda v: isinstance(v, int) and not isinstance(v, bool)
                             and INT32_MIN <= v <= INT32_MAX), ("strings", lambda v: isinstance(v, str))):
            ours = {n for n, vr in self._vr_of.items() if isinstance(self.vars[vr], Integer if kind == "integers" else String)}
            given = header.get(kind)
            if not isinstance(given, dict) or set(given) != ours or not all(check(v) for v in given.values()):
                raise bad(f"its {kind} are not this FMU's {sorted(ours)}")
        derivatives = header.get("input_derivatives")
        if not isinstance(derivatives, list) or len(derivatives) != self._input_derivatives.size or not all(
                d is None or _is_finite_number(d) for d in derivatives):
            raise bad(f"its input derivatives are not {self._input_derivatives.size} finite numbers or nulls")
        explicit = header.get("explicit")
        if not isinstance(explicit, list) or not set(explicit) <= set(self._vr_of):
            raise bad("its explicitly set parameters are not variables of this FMU")
        values = state["values"]
        if not isinstance(values, np.ndarray) or values.shape != self._values.shape or not np.isfinite(values).all():
            raise bad(f"it does not hold {self._values.size} finite values")
        internal = state["internal"]
        if internal is None:
            if header["state"] in (STEP_COMPLETE, TERMINATED):
                raise bad(f"a state in '{header['state']}' must hold the model's internal state")
        elif not isinstance(internal, np.ndarray) or internal.ndim != 1 or not np.isfinite(internal).all():
            raise bad("its internal state is not a finite 1-D array")

    def _fmu_state_to_bytes(self, state: dict) -> bytes:
        return encode_state(state)

    def _fmu_state_from_bytes(self, data: bytes) -> dict:
        try:
            state = decode_state(data)
            self._check_saved_state(state)
        except Exception as err:
            raise self._failed(err)
        return state

    # ---- what a subclass provides ------------------------------------------------------
    def build(self) -> None:
        raise NotImplementedError

    def compute_outputs(self, inputs: np.ndarray, outputs: "_OutputWriter") -> None:
        raise NotImplementedError

    def advance(self, t: float, h: float) -> None:
        raise NotImplementedError

    def internal_state(self):
        return np.zeros(0)

    def restore_internal_state(self, state: np.ndarray) -> None:
        pass

    def output_dependencies(self) -> dict[str, list[str]]:
        """Output name -> names of the inputs it depends on directly (default: none)."""
        return {}

    def model_structure(self) -> dict:
        """What the parameters set now make of the model's structure, as a saved state records
        it: a state is only restored into an instance whose structure is the same (default:
        nothing varies; the plant: its number of degrees of freedom)."""
        return {}

    # ---- model description -------------------------------------------------------------
    def to_xml(self, model_options=dict()) -> Element:
        self._describing = True   # pythonfmu reads every start value through the getters
        try:
            root = super().to_xml(model_options)
        finally:
            self._describing = False
        root.find("CoSimulation").set("canInterpolateInputs", str(bool(self.can_interpolate_inputs)).lower())
        units = SubElement(root, "UnitDefinitions")
        used = sorted({v.unit for v in self.vars.values() if isinstance(v, UnitReal)})
        for unit in used:
            u = SubElement(units, "Unit", name=unit)
            if UNITS[unit]:
                SubElement(u, "BaseUnit", {k: str(e) for k, e in UNITS[unit].items()})
        # UnitDefinitions goes right after CoSimulation (schema order).
        root.remove(units)
        root.insert(list(root).index(root.find("CoSimulation")) + 1, units)

        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}
        deps = self.output_dependencies()
        exact = [index[v.name] for v in self.vars.values() if v.causality == Fmi2Causality.parameter]
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for v in self.vars.values():
            if v.causality != Fmi2Causality.output:
                continue
            on_inputs = sorted(index[n] for n in deps.get(v.name, []))
            SubElement(outputs, "Unknown", index=str(index[v.name]),
                       dependencies=" ".join(map(str, on_inputs)))
            SubElement(initial, "Unknown", index=str(index[v.name]),
                       dependencies=" ".join(map(str, sorted(on_inputs + exact))))
        if not len(outputs):
            structure.remove(outputs)
            structure.remove(initial)
        return root


def _when(state: str) -> str:
    """Why a variable cannot be set in ``state``, for messages."""
    return "after initialization (only inputs can)" if state == STEP_COMPLETE else "(outputs are computed)"


def _int32(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise FmiCallError(f"fmi2SetInteger: {name} = {value!r} is not allowed: must be an integer")
    if not INT32_MIN <= int(value) <= INT32_MAX:
        raise FmiCallError(f"fmi2SetInteger: {name} = {value!r} is not allowed: an fmi2Integer is in "
                           f"[{INT32_MIN}, {INT32_MAX}]")
    return int(value)


def _text(name: str, value) -> str:
    if not isinstance(value, str):
        raise FmiCallError(f"fmi2SetString: {name} = {value!r} is not allowed: must be a string")
    return value


def _described(structure) -> str:
    """'dof = 17' of a model structure, for messages."""
    if not isinstance(structure, dict):
        return f"no model structure ({structure!r})"
    return ", ".join(f"{k} = {v!r}" for k, v in structure.items()) or "the one structure"


def _time_slack(t: float) -> float:
    """How far a saved time may lie outside its experiment by rounding [s]."""
    return 1e-9 * max(1.0, abs(t))


def _is_finite_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def encode_state(state: dict) -> bytes:
    """The bytes of an FMU state: magic, format, header length, the JSON header (which also
    says how many float64 values each array holds), then the arrays, little-endian."""
    arrays = {"values": state["values"], "internal": state["internal"]}
    header = dict(state["header"], arrays={k: None if a is None else int(a.size) for k, a in arrays.items()})
    text = json.dumps(header, allow_nan=False).encode("utf-8")
    payload = b"".join(np.ascontiguousarray(a, dtype="<f8").tobytes() for a in arrays.values() if a is not None)
    return _STATE_PREFIX.pack(STATE_MAGIC, STATE_FORMAT, len(text)) + text + payload


def decode_state(data: bytes) -> dict:
    """The FMU state of :func:`encode_state`'s bytes; FmiCallError for anything else. Reads
    only a JSON header and float64 arrays: no code can run from a state blob."""
    data = bytes(data)
    if len(data) < _STATE_PREFIX.size:
        raise FmiCallError(f"fmi2DeSerializeFMUstate: {len(data)} bytes are not an FMU state of this project")
    magic, version, length = _STATE_PREFIX.unpack_from(data)
    if magic != STATE_MAGIC:
        raise FmiCallError("fmi2DeSerializeFMUstate: not an FMU state of this project (wrong magic bytes)")
    if version != STATE_FORMAT:
        raise FmiCallError(f"fmi2DeSerializeFMUstate: state format {version} is not supported (this FMU reads "
                           f"format {STATE_FORMAT})")
    if length > MAX_STATE_HEADER_BYTES or _STATE_PREFIX.size + length > len(data):
        raise FmiCallError(f"fmi2DeSerializeFMUstate: a header of {length} bytes does not fit the "
                           f"{len(data)}-byte state")
    try:
        header = json.loads(data[_STATE_PREFIX.size:_STATE_PREFIX.size + length].decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise FmiCallError("fmi2DeSerializeFMUstate: the state's header is not JSON") from None
    sizes = header.pop("arrays", None) if isinstance(header, dict) else None
    if not isinstance(sizes, dict) or set(sizes) != {"values", "internal"} or not all(
            n is None or (isinstance(n, int) and not isinstance(n, bool) and n >= 0) for n in sizes.values()):
        raise FmiCallError("fmi2DeSerializeFMUstate: the state's header does not list its arrays")
    payload = data[_STATE_PREFIX.size + length:]
    expected = 8 * sum(n or 0 for n in sizes.values())
    if len(payload) != expected:
        raise FmiCallError(f"fmi2DeSerializeFMUstate: the header lists {expected} bytes of arrays, the state "
                           f"holds {len(payload)}")
    arrays, offset = {}, 0
    for key in ("values", "internal"):
        n = sizes[key]
        if n is None:
            arrays[key] = None
            continue
        arrays[key] = np.frombuffer(payload, dtype="<f8", count=n, offset=offset).astype(np.float64)
        offset += 8 * n
    return {"header": header, **arrays}


class _OutputWriter:
    """Writes a subclass's output vector into the shared value array in one assignment."""
    __slots__ = ("_values", "_idx")

    def __init__(self, values, idx):
        self._values, self._idx = values, idx

    def __setitem__(self, key, value):
        if key != slice(None):
            raise IndexError("write all outputs at once: outputs[:] = vector")
        self._values[self._idx] = value
