"""Stopping cleanly on SIGINT (Ctrl-C), SIGTERM and SIGHUP.

    with stop_signals() as stop:
        result = run(config)      # a signal ends the run at the next point observed
    if stop.signal: ...           # which one came, e.g. to exit with 128 + its number

Python's default for SIGINT raises KeyboardInterrupt wherever the program happens to be (in
an FMU's Python code, half-way through a write), and SIGTERM and SIGHUP end the process with
no clean-up at all (work folders stay behind, nothing is written). Inside ``stop_signals``
the first of these signals raises nothing: it only sets ``requested``, which the
`InterruptWatch` every run has turns into a KeyboardInterrupt at the next communication
point the observers see (the compiled loop hands them a block of points at once), where the
loop ends the run "partial" with every point observed so far; writing the results, freeing
the FMUs and removing work folders then run to their end. A second signal
raises KeyboardInterrupt at once, for a run stuck inside an FMU, unless the stop has been taken
up already (`acknowledge`: a run ended at its communication point, a study cancelled its
pending runs): then the program is writing what it kept, and a signal that cut that short
would leave a work folder or a half-written table behind, so it is only noted on stderr (SIGKILL
still ends the process at once).

A host's own handler (a test runner's, an application's) is handed the signal when the block
ends, so that the host stops too: a Python function that was the signal's handler before the
block is called with it then.
"""
from __future__ import annotations

import signal
import sys
import threading
from contextlib import contextmanager

#: The signals handled, by name.
SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

#: The signal that asked to stop (None: none so far).
requested: int | None = None
#: The stop was taken up: what is kept is being written (a further signal is only noted).
stopping: bool = False


def signal_name(signum: int | None = None) -> str:
    """'SIGTERM', or 'Ctrl-C' for SIGINT, for messages."""
    signum = requested if signum is None else signum
    if signum is None:
        return "the user"
    return "Ctrl-C (SIGINT)" if signum == signal.SIGINT else signal.Signals(signum).name


def _handler(signum, frame):
    global requested
    if requested is None:
        requested = signum
        return
    if stopping:
        try:
            sys.stderr.write(f"cosim: {signal_name(signum)} again: stopping already, writing what was kept "
                             "(SIGKILL ends at once, leaving temporary files)\n")
        except OSError:   # a hang-up closed the terminal
            pass
        return
    raise KeyboardInterrupt(signal_name(signum))


def acknowledge() -> None:
    """The stop request is taken up: from now on a signal does not cut short the writing of what
    was kept (see the module)."""
    global stopping
    if requested is not None:
        stopping = True


def check() -> None:
    """Raise KeyboardInterrupt (and `acknowledge`) if a stop was requested: for loops that wait
    for work done elsewhere (a study's cluster), between their waits."""
    if requested is not None:
        acknowledge()
        raise KeyboardInterrupt(signal_name())


class StopRequest:
    """What `stop_signals` yields: ``signal``, the signal that asked to stop (None: none)."""

    def __init__(self):
        self._signal = None
        self.active = True

    @property
    def signal(self) -> int | None:
        return requested if self.active else self._signal


@contextmanager
def stop_signals():
    """Handle SIGINT, SIGTERM and SIGHUP as a request to stop (see the module) and yield a
    `StopRequest`; outside the main thread, where Python cannot install handlers, nothing
    changes."""
    global requested, stopping
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        request.active = False
        yield request
        return
    requested, stopping = None, False
    previous = {s: signal.signal(s, _handler) for s in SIGNALS}
    try:
        yield request
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        request._signal, request.active, requested, stopping = requested, False, None, False
        host = previous.get(request._signal)
        if callable(host) and host is not signal.default_int_handler:
            host(request._signal, None)   # the host's own handler: it stops too


@contextmanager
def signals_blocked():
    """Hold these signals back (delivered when the block ends) where an interruption would
    leave two files out of step, such as the renames that put a result's CSV and JSON in place."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
