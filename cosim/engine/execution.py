"""The execution: slaves, one coupling algorithm, observers and manipulators, advanced in time.

    execution = Execution(slaves, sources, make_algorithm("gauss-seidel"), observers=[recorder])
    outcome = execution.run(start_time=0.0, stop_time=10.0, step_size=1e-3, n_steps=10_000, values=start_values)

or, a step at a time, as libcosim's execution offers it:

    execution.initialize(0.0, 10.0, 1e-3, start_values)    # observers started, point 0 observed
    execution.step()                                        # one macro step; returns the step taken [s]
    execution.simulate_until(5.0)                           # steps until t = 5 s
    outcome = execution.finish()                            # slaves freed, observers told

``initialize`` starts the observers, initializes every slave with its start values, sets the algorithm up and binds
it, and hands the first communication point to the observers. ``step`` lets the algorithm
advance every slave (the algorithm chooses the step and returns it: a fixed-step algorithm its
step size, an adaptive one the step it took), then exchange values at the new time and hand that
point to every observer. The time is the start time plus the exact sum of the steps taken,
rounded once (`Clock`): k equal steps h give start + k*h, the grid's own times, with no drift
however long the run; a step of another size that ends within rounding of the target of
``simulate_until`` ends on it. ``run`` is initialize, simulate_until(stop) and finish, and never raises
for what a slave does: an FMU failure or Ctrl-C ends the run with what was observed so far
(``Outcome.status`` "partial", the reason in ``error``), and the slaves are freed in every case.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from . import compiled, interrupts
from .algorithms import Coupling, CouplingAlgorithm
from .observers import Diverged, DivergenceWatch, Observer, Outcome, RunInfo, sees_blocks
from .slave import CosimError

#: How the fixed steps are made: "auto", in C when the compiled loop can serve the run
#: (`cosim.engine.compiled`), else in Python; "python", always in Python.
EXCHANGE_LOOPS = ("auto", "python")


def check_exchange_loop(exchange_loop: str) -> None:
    """ValueError unless ``exchange_loop`` is one of EXCHANGE_LOOPS."""
    if exchange_loop not in EXCHANGE_LOOPS:
        raise ValueError(f"exchange_loop = {exchange_loop!r} is not allowed: must be one of {EXCHANGE_LOOPS}")

__all__ = ["Clock", "Diverged", "EXCHANGE_LOOPS", "Execution", "check_exchange_loop", "interrupted_error"]


def interrupted_error(t: float) -> str:
    """The error of a run ended by Ctrl-C (or SIGTERM, SIGHUP under `interrupts.stop_signals`) at time t [s]."""
    return f"interrupted by {interrupts.signal_name()} at t = {t:g} s"


class Clock:
    """A run's time: the start plus the exact sum of the steps taken, rounded once [s].

    While every step equals the first, the time is start + k*h (the product rounded once, then
    the sum): the communication points of a fixed grid, exactly. Steps of other sizes (an
    adaptive algorithm) are summed exactly as fractions, so that no step is lost to rounding."""

    __slots__ = ("start", "base", "count", "other", "now")

    def __init__(self, start: float):
        self.start, self.base, self.count, self.other, self.now = start, None, 0, None, start

    def advance(self, h: float) -> float:
        """The time after a step of h [s] (also kept as ``now``)."""
        if h == self.base:
            self.count += 1
        elif self.base is None:
            self.base, self.count = h, 1
        else:
            self.other = Fraction(h) + (self.other or 0)
        if self.other is None:
            self.now = self.start + self.count * self.base
        else:
            self.now = self.start + float(Fraction(self.base) * self.count + self.other)
        return self.now

    def land(self, target: float) -> float:
        """End exactly on ``target`` [s] when the time is there to rounding (4 units in the last
        place): an algorithm that clips its last step to the time left computes that step from
        the rounded time, and the exact sum would then miss the target in the last place."""
        if self.now != target and abs(target - self.now) <= 4 * math.ulp(target):
            self.other = Fraction(target) - Fraction(self.start) - Fraction(self.base) * self.count
            self.now = target
        return self.now


class Execution:
    """Runs ``slaves`` (name -> slave, in coupling order) wired by ``sources`` ((component,
    input) -> (component, output)) with ``algorithm``, handing each point to ``observers``."""

    def __init__(self, slaves: dict, sources: dict, algorithm: CouplingAlgorithm,
                 observers: list[Observer] = (), manipulators=(), exchange_loop: str = "auto"):
        check_exchange_loop(exchange_loop)
        self.exchange_loop = exchange_loop
        self.loop: compiled.FixedStepLoop | None = None   # the compiled loop, once initialized
        self.coupling = Coupling(slaves, sources)
        self.algorithm = algorithm
        self.observers = list(observers)
        self.manipulators = list(manipulators)
        names = tuple(self.coupling.names)
        for m in self.manipulators:
            m.resolve(names)
        self.time: float | None = None      # the current communication point [s]
        self.points = 0                     # communication points observed
        self.slaves_initialized = False     # every slave initialized (else a failure is a refusal)
        self._clock: Clock | None = None

    def info(self, start_time: float, stop_time: float, step_size: float, n_steps: int) -> RunInfo:
        return RunInfo(start_time, stop_time, step_size, n_steps,
                       tuple(self.coupling.names), tuple(self.coupling.units))

    def initialize(self, start_time: float, stop_time: float, step_size: float, values: dict[str, dict],
                   n_steps: int | None = None) -> None:
        """Start the observers (``n_steps``: the macro steps the run is expected to take, by
        default (stop - start)/step), initialize every slave with its start values, set the
        algorithm up and bind it, and observe the first communication point."""
        n = round((stop_time - start_time) / step_size) if n_steps is None else n_steps
        info = self.info(start_time, stop_time, step_size, n)
        for observer in self.observers:   # before anything is instantiated: bad record names fail here
            observer.start(info)
        self.time, self.points, self.slaves_initialized = start_time, 0, False
        for name, slave in self.coupling.slaves.items():
            slave.initialize(start_time, stop_time, values.get(name, {}))
        self.slaves_initialized = True
        self.algorithm.setup(start_time, stop_time, step_size)
        self.algorithm.bind(self.coupling, self.manipulators)
        self.loop = None
        if self.exchange_loop == "auto":
            self.loop = compiled.fixed_step_loop(self.coupling, self.algorithm, self._divergence_bounds())
        self._clock = Clock(start_time)
        self._observe()

    def _divergence_bounds(self):
        """(lo, hi) of the signals that every divergence watch of the run allows, or None."""
        watches = [o.bounds() for o in self.observers if isinstance(o, DivergenceWatch)]
        if not watches:
            return None
        lo, hi = watches[0]
        for other_lo, other_hi in watches[1:]:
            lo, hi = np.maximum(lo, other_lo), np.minimum(hi, other_hi)
        return lo, hi

    def _observe(self) -> None:
        self.algorithm.exchange(self.time)
        for observer in self.observers:
            observer.observe(self.points, self.time, self.coupling.signals)
        self.points += 1

    def step(self) -> float:
        """One macro step from the current point: the algorithm advances the slaves, values are
        exchanged at the new point and the observers see it. Returns the step taken [s]."""
        h = self.algorithm.step(self.time)
        self.time = self._clock.advance(h)
        self._observe()
        return h

    def simulate_until(self, target: float) -> None:
        """Step until the current point is ``target`` [s]: until less than half the algorithm's
        step remains, so that a fixed grid ends on its last point exactly."""
        # The loop of `step`, with its names bound once and the clock's fixed-step case inline:
        # this is the hot path. The clock, the time and the count are put back however it ends.
        algorithm, observers, signals, clock = self.algorithm, self.observers, self.coupling.signals, self._clock
        step, exchange, t, k = algorithm.step, algorithm.exchange, self.time, self.points
        start, base, count = clock.start, clock.base, clock.count
        try:
            while target - t >= 0.5 * algorithm.step_size:
                # a fixed step: the points left are known, t = start + count * base exactly
                fixed = clock.other is None and algorithm.step_size == base
                if fixed and self.loop is not None:
                    # the fixed steps in C, a block at a time
                    left = max(1, round((target - t) / base))
                    while left:
                        rows, ending = self.loop.run(start, base, count, left)
                        if rows:
                            self._at = rows - 1
                            try:
                                self._observe_block(k, self.loop.times[:rows], self.loop.table[:rows])
                                self._at = rows
                            finally:
                                # where the Python loop would be: after the points every observer
                                # saw, or at the point an observer raised at (it ends the run there)
                                last = min(self._at, rows - 1)
                                t, count, k = float(self.loop.times[last]), count + last + 1, k + self._at
                        left -= rows
                        if ending.kind == compiled.FAILED_STEP:
                            t = ending.time
                        elif ending.kind == compiled.FAILED_EXCHANGE:
                            t, count = ending.time, count + 1
                        if ending.interrupted:
                            raise KeyboardInterrupt
                        if ending.kind in (compiled.FAILED_STEP, compiled.FAILED_EXCHANGE):
                            raise self.loop.error(ending)
                    continue
                if fixed:
                    for _ in range(max(1, round((target - t) / base))):
                        h = step(t)
                        if h != base:   # the algorithm took another step after all
                            clock.count = count
                            clock.advance(h)
                            t = clock.land(target)
                            break
                        count += 1
                        t = start + count * base
                        exchange(t)
                        for observer in observers:
                            observer.observe(k, t, signals)
                        k += 1
                    else:
                        continue
                else:
                    clock.count = count
                    clock.advance(step(t))
                    t = clock.land(target)
                base, count = clock.base, clock.count
                exchange(t)
                for observer in observers:
                    observer.observe(k, t, signals)
                k += 1
        finally:
            clock.count, clock.now, self.time, self.points = count, t, t, k

    def _observe_block(self, k: int, times, table) -> None:
        """Hand points k, k+1, ... (``times`` [s], ``table``) to the observers: block by block
        when every one takes blocks (one that raises does so at the block's last point), else
        point by point, every observer at each point, ``_at`` the point being observed."""
        observers = self.observers
        if all(sees_blocks(o) for o in observers):
            for observer in observers:
                observer.observe_block(k, times, table)
            return
        for i in range(times.size):
            self._at = i
            t, signals = float(times[i]), table[i]
            for observer in observers:
                observer.observe(k + i, t, signals)

    def free(self) -> tuple[bool, str | None]:
        """Free every slave; (interrupted, why) if Ctrl-C came inside a slave's call meanwhile."""
        interrupted, why = False, None
        for slave in self.coupling.slaves.values():
            try:
                slave.free()
            except KeyboardInterrupt:
                # Ctrl-C inside a slave's call is handed back after it: it must not cut the
                # clean-up short or lose the results.
                interrupted, why = True, interrupted_error(self.time if self.time is not None else math.nan)
            except Exception:
                pass
        return interrupted, why

    def finish(self, status: str = "complete", error: str | None = None, interrupted: bool = False,
               refused: bool = False) -> Outcome:
        """Free the slaves and tell every observer how the run ended; returns the Outcome."""
        freed_interrupted, why = self.free()
        if freed_interrupted:
            status, error, interrupted = "partial", error or why, True
        outcome = Outcome(status, error, self.points, self.time if self.points else None, interrupted,
                          list(self.algorithm.broken_loops), refused)
        for observer in self.observers:
            observer.finish(outcome)
        return outcome

    def run(self, start_time: float, stop_time: float, step_size: float, n_steps: int,
            values: dict[str, dict]) -> Outcome:
        """Initialize, simulate until ``stop_time``, finish; see the module."""
        signals = self.coupling.signals
        error, status, interrupted, refused = None, "complete", False, False
        self.time, self.slaves_initialized = start_time, False
        try:
            try:
                self.initialize(start_time, stop_time, step_size, values, n_steps)
                self.simulate_until(stop_time)
            except CosimError as err:
                status, error = "partial", str(err)
                if interrupts.requested is not None:
                    # Ctrl-C that landed in an FMU's Python code: the FMU answered fmi2Error and
                    # its binary handed the interrupt back, here as a request to stop.
                    status, error, interrupted = "partial", interrupted_error(self.time), True
                elif not self.slaves_initialized:
                    # An FMU that fails in fmi2SetupExperiment, fmi2Set* or fmi2Enter/Exit-
                    # InitializationMode refused its start values: bad input, nothing ran.
                    refused = err.function != "fmi2Instantiate"
                elif (culprit := next((n for n, v in zip(self.coupling.names, signals.tolist())
                                       if not math.isfinite(v)), None)) is not None:
                    # a non-finite output, refused by the input it drives
                    status = "diverged"
                    error = f"{culprit} is not finite at t = {self.time:g} s: the response diverged ({err})"
            except Diverged as err:
                status, error = "diverged", str(err)
        except KeyboardInterrupt:   # also when it comes while a CosimError is handled
            status, error, interrupted = "partial", interrupted_error(self.time), True
        except BaseException:
            self.free()   # bad input found by an observer's start, or anything unforeseen: free, then raise
            raise
        return self.finish(status, error, interrupted, refused)
