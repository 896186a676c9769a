"""Observers receive every communication point; manipulators override signals before they
are passed on. Both are plugged into an :class:`~cosim.engine.execution.Execution`.

The recorders, observers that keep what a run records, are in `cosim.engine.recorders`. An
observer implements ``start(info)`` (once, before the first point), ``observe(k, t,
signals)`` (at point k, time t [s], with the signal buffer: every Real output, see
``RunInfo.names``) and ``finish(outcome)`` (once, also after a failure or an interrupt).
``observe`` runs inside the hot loop: keep it to a copy or a comparison.

The compiled loop (`cosim.engine.compiled`) hands over the points of a block at once:
``observe_block(k, times, table)`` sees points k, k+1, ... at ``times`` [s], row i of ``table``
being the signal buffer at point k+i. The base class's calls ``observe`` for each row. An
observer that overrides it sees each block whole; when every observer of a run does, the
execution calls them block by block, else point by point, every observer at each point as
the Python loop does (so that an observer that raises at a point ends the run there). A block
ends at a point that leaves a divergence watch's range, so that the watch raises at its last
row and every observer has seen what it would have seen point by point.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import interrupts


class Diverged(Exception):
    """Raised by an observer that finds the response growing without bound (status "diverged")."""


@dataclass(frozen=True)
class RunInfo:
    """What an observer is told before the first point: the time grid and the signals."""
    start_time: float
    stop_time: float
    step_size: float
    n_steps: int                  # macro steps; there are n_steps + 1 communication points
    names: tuple[str, ...]        # "component.variable" of each slot of the signal buffer
    units: tuple[str, ...]

    def index(self, names: list[str] | None) -> np.ndarray:
        """Slots of ``names`` (None: all); ValueError naming the unknown ones and the known ones."""
        if names is None:
            return np.arange(len(self.names), dtype=np.intp)
        position = {n: i for i, n in enumerate(self.names)}
        unknown = [n for n in names if n not in position]
        if unknown:
            raise ValueError(f"record: unknown output(s) {unknown}; outputs: {list(self.names)}")
        return np.array([position[n] for n in names], dtype=np.intp)


@dataclass
class Outcome:
    """How a run ended: ``status`` "complete", "partial" (an FMU failed, or interrupted) or
    "diverged"; ``error`` says why; ``points`` communication points were observed."""
    status: str
    error: str | None
    points: int
    last_time: float | None
    interrupted: bool = False
    broken_loops: list[str] = field(default_factory=list)
    refused: bool = False     # an FMU refused its start values before the first point (bad input)


class Observer:
    """Base class: does nothing; override what you need."""

    def start(self, info: RunInfo) -> None:
        pass

    def observe(self, k: int, t: float, signals: np.ndarray) -> None:
        pass

    def observe_block(self, k: int, times: np.ndarray, table: np.ndarray) -> None:
        for i in range(times.size):
            self.observe(k + i, float(times[i]), table[i])

    def finish(self, outcome: Outcome) -> None:
        pass


def sees_blocks(observer: Observer) -> bool:
    """The observer takes a block whole (it overrides `Observer.observe_block`)."""
    return type(observer).observe_block is not Observer.observe_block


class DivergenceWatch(Observer):
    """Ends a run with status "diverged" (raises :class:`Diverged`) at the first communication
    point where a signal is not finite, or is outside the range its FMU declares for it.

    The rule: an FMU's min/max of an output are, in FMI 2.0's words, the region in which the
    FMU is designed to operate; a response that leaves it has left the model (the plant
    declares +-1 m and +-1 rad on its displacements, a hundred times the track's input).
    ``ranges`` maps "component.variable" to (min, max), None for no bound on that side.
    """

    def __init__(self, ranges: dict[str, tuple[float | None, float | None]] | None = None):
        self.ranges = dict(ranges or {})

    def start(self, info: RunInfo) -> None:
        self._names, self._units = info.names, info.units
        big = np.finfo(float).max   # an unbounded side still refuses inf and nan
        self._lo = np.full(len(info.names), -big)
        self._hi = np.full(len(info.names), big)
        for name, (lo, hi) in self.ranges.items():
            if name in info.names:
                i = info.names.index(name)
                self._lo[i] = -big if lo is None else lo
                self._hi[i] = big if hi is None else hi
        # The screen every point passes through (see `observe`): q = (signals - centre) * scale,
        # with the centre and 1/half-width of each range bounded on both sides, both times
        # 2**-500, so that sum(q**2) <= 2**-1000 says every |q| <= 2**-500 and no square
        # overflows before a signal is 1e304 times its range's width out (numpy would warn of it
        # there, on the way to "diverged"); for the signals with no range, centre 0 and
        # scale 2**-1050, so that the square of a finite value is about 0 and an inf or nan
        # stays one (a scale of 0 would make nan of inf, with numpy's "invalid" warning).
        # Signals bounded on one side only (or with min = max) take the exact test at every point.
        both = (self._lo > -big) & (self._hi < big) & (self._hi > self._lo)
        self._centre, self._scale = np.zeros(len(info.names)), np.full(len(info.names), 2.0**-1050)
        self._centre[both] = 0.5 * (self._lo[both] + self._hi[both])
        self._scale[both] = 2.0**-499 / (self._hi[both] - self._lo[both])
        self._centred = bool(self._centre.any())
        self._exact = np.flatnonzero(~both & ((self._lo > -big) | (self._hi < big)))
        self._q = np.empty(len(info.names))

    def observe(self, k: int, t: float, signals: np.ndarray) -> None:
        # A screen of one or two numpy calls and a dot product instead of the four of the exact
        # test (this runs at every point): sum(q**2) <= 2**-1000 means every signal inside its
        # range (the terms are not negative: none exceeds the sum), and every one finite (a nan
        # or inf makes the sum nan or inf). Only a point that fails the screen, or a run with
        # signals bounded on one side, takes the exact test.
        q = self._q
        if self._centred:
            np.subtract(signals, self._centre, out=q)
            np.multiply(q, self._scale, out=q)
        else:
            np.multiply(signals, self._scale, out=q)
        if np.dot(q, q) <= 2.0**-1000 and not self._exact.size:
            return
        if not ((self._lo <= signals) & (signals <= self._hi)).all():
            self._diverged(t, signals)

    def observe_block(self, k: int, times: np.ndarray, table: np.ndarray) -> None:
        # the exact test on the whole table: a few numpy calls a block
        inside = ((self._lo <= table) & (table <= self._hi)).all(axis=1)
        if not inside.all():
            i = int(np.argmin(inside))
            self._diverged(float(times[i]), table[i])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of every signal (after `start`): a point is inside when lo <= v <= hi."""
        return self._lo, self._hi

    def _diverged(self, t: float, signals: np.ndarray):
        i = int(np.argmin((self._lo <= signals) & (signals <= self._hi)))
        value, unit = float(signals[i]), self._units[i]
        big = np.finfo(float).max
        lo, hi = self._lo[i], self._hi[i]
        if not np.isfinite(value):
            why = "is not finite"
        else:
            allowed = (f"[{lo:g}, {hi:g}]" if -big < lo and hi < big
                       else f">= {lo:g}" if -big < lo else f"<= {hi:g}")
            why = f"is outside {allowed} {unit}, the range its FMU is designed to operate in"
        raise Diverged(f"{self._names[i]} = {value:g} {unit} at t = {t:g} s {why}: the response diverged")


class InterruptWatch(Observer):
    """Ends the run at the next communication point once SIGINT, SIGTERM or SIGHUP arrived under
    `cosim.engine.interrupts.stop_signals` (raises KeyboardInterrupt there, status "partial"); in
    the compiled loop at the end of the block, at most `cosim.engine.compiled.BLOCK_STEPS` later."""

    def observe(self, k: int, t: float, signals: np.ndarray) -> None:
        interrupts.check()   # the run ends here, partial; what follows writes it

    def observe_block(self, k: int, times: np.ndarray, table: np.ndarray) -> None:
        interrupts.check()   # at the block's last point


class ProgressBar(Observer):
    """A tqdm bar on a terminal, updated every ``every`` points; off for short runs."""

    def __init__(self, enabled: bool | None = None, every: int = 500, min_steps: int = 2000):
        self.enabled, self.every, self.min_steps = enabled, every, min_steps
        self._bar = None

    def start(self, info: RunInfo) -> None:
        self._bar = None
        if self.enabled is False or (self.enabled is None and info.n_steps < self.min_steps):
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        self._n = info.n_steps
        self._bar = tqdm(total=info.n_steps, unit="step", leave=False,
                         disable=None if self.enabled is None else False)

    def observe(self, k: int, t: float, signals: np.ndarray) -> None:
        if self._bar is not None and k % self.every == 0 and k:
            self._bar.update(min(self.every, self._n - self._bar.n))

    def observe_block(self, k: int, times: np.ndarray, table: np.ndarray) -> None:
        if self._bar is not None:   # an update at each point of the block that `observe` updates at
            for _ in range(-(-max(k, 1) // self.every) * self.every, k + times.size, self.every):
                self._bar.update(min(self.every, self._n - self._bar.n))

    def finish(self, outcome: Outcome) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class SignalOverride:
    """A manipulator: replaces the value of one output after it is read, before any input that
    it drives is set (and before observers see it). ``value`` is a number or a function of
    time t [s]."""

    def __init__(self, name: str, value):
        self.name = name
        self._value = value if callable(value) else (lambda t, v=float(value): v)
        self._slot = None

    def resolve(self, names: tuple[str, ...]) -> None:
        if self.name not in names:
            raise ValueError(f"override of {self.name!r}: no such output; outputs: {list(names)}")
        self._slot = names.index(self.name)

    def applies_to(self, slots: np.ndarray) -> bool:
        return self._slot in set(slots.tolist())

    def apply(self, t: float, signals: np.ndarray) -> None:
        signals[self._slot] = self._value(t)
