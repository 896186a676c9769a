"""What every coupling algorithm is built on: the exchange operations of a plan, the coupling
(slaves, sources, the signal buffer), the algorithm's interface and the registry of algorithms by
name (see the package's docstring)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np


@dataclass(frozen=True)
class Read:
    """Read ``outputs`` of ``component`` into the signal buffer."""
    component: str
    outputs: tuple[str, ...]


@dataclass(frozen=True)
class Write:
    """Set every connected input of ``component`` from the signal buffer."""
    component: str


@dataclass(frozen=True)
class WriteDerivatives:
    """Set the first time derivative of every connected input of ``component``: the backward
    difference of its source's value between the previous communication point and this one
    (0 at the first point)."""
    component: str


Operation = Read | Write | WriteDerivatives

#: The kinds of a bound operation (the compiled loop's too).
READ, WRITE, WRITE_DERIVATIVES = 0, 1, 2


@dataclass
class BoundOperation:
    """One operation of a plan bound to its slave: ``call(t)`` makes it; ``vrs`` are the value
    references and ``index`` the signal slots it reads into (READ) or sets from; a READ's
    ``overrides`` are the manipulators applied after it; a WRITE_DERIVATIVES keeps its state in
    ``previous`` and ``last_time`` (see `_backward_difference_writer`)."""
    kind: int
    slave: object
    vrs: list[int]
    index: np.ndarray
    call: object
    overrides: list = field(default_factory=list)
    previous: np.ndarray | None = None
    last_time: np.ndarray | None = None


class Coupling:
    """The system an algorithm works on: slaves, who drives which input, the signal buffer.

    ``slaves`` in coupling order (name -> slave); ``sources`` maps (component, input) to the
    (component, output) driving it. ``signals`` is the signal buffer: every Real output of every
    slave, in coupling order; ``slot[(component, output)]`` is its index, ``names[i]`` and
    ``units[i]`` its "component.variable" name and unit.
    """

    def __init__(self, slaves: dict, sources: dict[tuple[str, str], tuple[str, str]]):
        from ..slave import variable_unit
        self.slaves = dict(slaves)
        self.order = list(self.slaves)
        self.sources = dict(sources)
        self.slot: dict[tuple[str, str], int] = {}
        self.names: list[str] = []
        self.units: list[str] = []
        for c, slave in self.slaves.items():
            for out in slave.real_outputs():
                self.slot[(c, out)] = len(self.names)
                self.names.append(f"{c}.{out}")
                self.units.append(variable_unit(slave.variables[out]) or "1")
        self.signals = np.zeros(len(self.names))
        self.direct_inputs = {c: s.direct_inputs() for c, s in self.slaves.items()}

    def feedthrough_outputs(self, component: str) -> tuple[str, ...]:
        """The outputs of ``component`` that depend directly on a connected input (or that the
        model does not say about), in value-reference order; () when nothing drives an input."""
        driven = {var for var, _ in self.connected_inputs(component)}
        if not driven:
            return ()
        outputs = [o for o, deps in self.direct_inputs[component].items() if deps is None or deps & driven]
        return self.by_value_reference(component, outputs)

    def connected_inputs(self, component: str) -> list[tuple[str, tuple[str, str]]]:
        """[(input, its source)] of one component in value-reference order (one set call)."""
        slave = self.slaves[component]
        return sorted(((var, src) for (comp, var), src in self.sources.items() if comp == component),
                      key=lambda pair: slave.variables[pair[0]].valueReference)

    def by_value_reference(self, component: str, outputs) -> tuple[str, ...]:
        slave = self.slaves[component]
        return tuple(sorted(outputs, key=lambda o: slave.variables[o].valueReference))


class CouplingAlgorithm:
    """The interface every coupling algorithm implements (see the package's docstring).

    Life, as libcosim's algorithms have it: ``setup(start_time, stop_time, step_size)`` once,
    ``plan(coupling)`` (pure), ``bind(coupling, manipulators)`` once after the slaves are
    initialized, then per communication point ``exchange(t)`` and, between points, ``step(t)``,
    which advances every slave from t and returns the step it took [s]: the algorithm owns the
    time advance (this base class takes its fixed ``step_size`` every time; an adaptive or
    iterating algorithm overrides ``step`` and keeps ``step_size`` at the step it means to take
    next). ``broken_loops`` lists the components whose algebraic loop the plan broke.
    """

    name: ClassVar[str] = "?"

    def __init__(self):
        self.broken_loops: list[str] = []
        self.bound: list[BoundOperation] = []
        self._operations: list = []
        self._steppers: list = []
        self.start_time, self.stop_time, self.step_size = 0.0, None, None

    def setup(self, start_time: float, stop_time: float | None, step_size: float) -> None:
        """The experiment [s]: where time starts and ends, and the (first) macro step."""
        self.start_time, self.stop_time, self.step_size = start_time, stop_time, step_size

    def plan(self, coupling: Coupling) -> list[Operation]:
        raise NotImplementedError

    @property
    def fixed_plan(self) -> bool:
        """The algorithm's step and exchange are this class's: its plan says all it does (the
        compiled loop, `cosim.engine.compiled`, can then make the same calls)."""
        cls = type(self)
        return cls.step is CouplingAlgorithm.step and cls.exchange is CouplingAlgorithm.exchange \
            and cls.bind is CouplingAlgorithm.bind

    def bind(self, coupling: Coupling, manipulators=()) -> None:
        """Turn the plan into bound calls on the slaves' hot paths (``bound``, in plan order)."""
        signals = coupling.signals
        bound = []
        for op in self.plan(coupling):
            slave = coupling.slaves[op.component]
            if isinstance(op, Read):
                index = np.array([coupling.slot[(op.component, o)] for o in op.outputs], dtype=np.intp)
                vrs = slave.vrs(op.outputs)
                read = slave.reader(vrs, signals, index)
                overrides = [m for m in manipulators if m.applies_to(index)]
                bound.append(BoundOperation(READ, slave, vrs, index,
                                            _with_overrides(read, overrides, signals) if overrides else read,
                                            overrides))
            else:
                inputs = coupling.connected_inputs(op.component)
                if inputs:
                    index = np.array([coupling.slot[src] for _, src in inputs], dtype=np.intp)
                    vrs = slave.vrs([i for i, _ in inputs])
                    if isinstance(op, WriteDerivatives):
                        previous, last_time = np.zeros(index.size), np.full(1, np.nan)
                        bound.append(BoundOperation(WRITE_DERIVATIVES, slave, vrs, index,
                                                    _backward_difference_writer(slave, vrs, signals, index,
                                                                                previous, last_time),
                                                    previous=previous, last_time=last_time))
                    else:
                        bound.append(BoundOperation(WRITE, slave, vrs, index, slave.writer(vrs, signals, index)))
        self.bound = bound
        self._operations = [b.call for b in bound]
        self._steppers = [s.stepper() for s in coupling.slaves.values()]

    def exchange(self, t: float) -> None:
        """Bring the signal buffer and every input to communication point t [s]."""
        for operation in self._operations:
            operation(t)

    def step(self, t: float) -> float:
        """Advance every slave from t by the step size; returns the step taken [s]."""
        h = self.step_size
        for step in self._steppers:
            step(t, h)
        return h


def _with_overrides(read, overrides, signals):
    def operation(t):
        read(t)
        for manipulator in overrides:
            manipulator.apply(t, signals)
    return operation


def _backward_difference_writer(slave, vrs, signals, index, previous, last_time):
    """write(t): the first derivatives of the inputs ``vrs`` from their sources ``signals[index]``,
    (value now - value at the previous point) / (time between them); 0 at the first point and
    when the time did not advance. ``previous`` (the sources' values) and ``last_time[0]`` (that
    point's time [s], NaN before the first) are the state, kept in arrays that the compiled
    loop goes on from."""
    slope = np.zeros(index.size)
    write = slave.derivative_writer(vrs, slope, np.arange(index.size, dtype=np.intp))

    def operation(t: float) -> None:
        current = signals[index]
        if t > last_time[0]:   # false at the first point (NaN)
            np.divide(current - previous, t - last_time[0], out=slope)
        else:
            slope[:] = 0.0
        previous[:] = current
        last_time[0] = t
        write(t)
    return operation


#: The algorithms selectable by name (`cosim run --algorithm NAME`), filled by `register`.
ALGORITHMS: dict[str, type[CouplingAlgorithm]] = {}


def register(cls: type[CouplingAlgorithm]) -> type[CouplingAlgorithm]:
    """Class decorator: make an algorithm selectable by its ``name``."""
    if cls.name in ALGORITHMS:
        raise ValueError(f"algorithm name {cls.name!r} is taken by {ALGORITHMS[cls.name].__name__}")
    ALGORITHMS[cls.name] = cls
    return cls


def make_algorithm(name: str) -> CouplingAlgorithm:
    """A fresh algorithm by name; ValueError listing the names otherwise."""
    if name not in ALGORITHMS:
        raise ValueError(f"algorithm = {name!r} is not allowed: must be one of {tuple(ALGORITHMS)}")
    return ALGORITHMS[name]()
