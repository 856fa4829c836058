"""Ctrl-C and SIGTERM, remembered until the command stops.

A signal's handler raises ``KeyboardInterrupt`` wherever the main thread is. CPython lets C code that
calls back into Python clear an exception it did not expect (an optional import inside a library's
initialisation, an attribute lookup), and a ``KeyboardInterrupt`` raised there is lost: the command
would run on as if nothing had been pressed. So the handler also records the signal, and
:func:`check_stop` (called at every progress step of a long loop) raises it again.

Where the interrupt lands in code whose exceptions cannot propagate (a weakref callback inside the
import machinery, a ``__del__``), CPython prints it as "Exception ignored in ..." with a traceback.
That stop is not lost either (it was recorded), so while the command runs such reports of its own
stop are not printed; every other unraisable exception is reported as usual.

Where the interrupt lands inside ``exec`` or ``eval`` of source text (``dataclasses`` and
``collections.namedtuple`` build code that way), CPython also sets a process-wide flag, "a
KeyboardInterrupt went unhandled", that no later ``except`` clears; run as ``python -m``, the
interpreter then kills itself with SIGINT at exit, so the parent process sees it killed by signal 2
rather than exiting with the command's code 130. :func:`forget_unhandled_interrupt`
clears that flag once the command has handled its stop.

The other way round, some steps must not be split by a stop at all (a pair of renames that swaps a
finished directory in, a library's loading): :func:`signals_deferred` holds Ctrl-C and SIGTERM back
for such a block and delivers them right after it.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

HELD = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the command stops cleanly, keeping what can be resumed."""


class StopHandler:
    """A signal handler that records the signal and raises ``KeyboardInterrupt`` (SIGTERM:
    :class:`Terminated`)."""

    def __init__(self) -> None:
        self.received: int | None = None

    def stop(self) -> KeyboardInterrupt:
        """The exception that stops the command."""
        return Terminated() if self.received == signal.SIGTERM else KeyboardInterrupt()

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        """Record ``signum`` and stop."""
        self.received = signum
        raise self.stop()


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """While the block runs (in the main thread): Ctrl-C (unless it is ignored, as in a background job)
    and SIGTERM stop the command, even where a library swallowed the first ``KeyboardInterrupt``.
    Signals a parent left blocked are unblocked for the block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handler = StopHandler()
    previous = {}
    for signum in HELD:
        if signal.getsignal(signum) is not signal.SIG_IGN or signum == signal.SIGTERM:
            previous[signum] = signal.signal(signum, handler)
    mask = signal.pthread_sigmask(signal.SIG_UNBLOCK, HELD)
    default_hook = sys.unraisablehook

    def quiet_about_the_stop(report: sys.UnraisableHookArgs) -> None:
        if handler.received is not None and isinstance(report.exc_value, KeyboardInterrupt):
            return  # the recorded stop; check_stop raises it at the next step
        default_hook(report)

    sys.unraisablehook = quiet_about_the_stop
    try:
        yield
    finally:
        sys.unraisablehook = default_hook
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for signum, old in previous.items():
            signal.signal(signum, old)


def check_stop() -> None:
    """Raise the stop a Ctrl-C or SIGTERM asked for, if one was received (and perhaps swallowed)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in HELD:
        handler = signal.getsignal(signum)
        if isinstance(handler, StopHandler) and handler.received is not None:
            raise handler.stop()


def forget_unhandled_interrupt() -> None:
    """Clear CPython's "a KeyboardInterrupt went unhandled" flag, once the command has handled its stop.

    CPython resets the flag at the start of every ``exec`` of source text and sets it again only if
    that evaluation ends in a ``KeyboardInterrupt``, so executing ``pass`` clears it (CPython 3.8 to
    3.13; elsewhere it is a no-op).
    """
    exec("pass")  # a constant statement, evaluated for its side effect on the flag


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM back for the block (they are delivered right after it), so that a pair
    of renames is never split by an interrupt.

    Blocking them in this thread is not enough: the kernel hands a signal to any thread that does not
    block it (a progress bar's monitor, a queue's feeder, torch's workers), and CPython then runs the
    Python handler in this thread all the same. So the handlers also only note the signal while the
    block runs, and each noted signal is raised again, once, after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = (signal.SIGINT, signal.SIGTERM)
    noted: list[int] = []
    handlers = {}
    for signum in held:
        if callable(signal.getsignal(signum)):  # a Python handler; the OS defaults only need the mask
            handlers[signum] = signal.signal(signum, lambda received, frame: noted.append(received))
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)  # what the mask held goes to the handlers
        for signum in dict.fromkeys(noted):
            signal.raise_signal(signum)
