"""Interrupts (Ctrl-C, SIGTERM) that end a run cleanly, whatever they interrupt.

Two halves of one concern. Compiled calls hold SIGINT and SIGTERM back while they load and run
(:func:`uninterrupted`; for every caller, the Python API too). The command line's handlers (:func:`handled`) turn both
into :class:`Terminated`, deferred while numba's own Python code runs, and say whether an error was the interrupt's
doing (:func:`caused_by_interrupt`).
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["Terminated", "uninterrupted", "handled", "caused_by_interrupt"]

_RETRY_S = 0.01
_PENDING = []  # an interrupt that arrived while compiled code was loading, delivered once it has loaded


class Terminated(BaseException):
    """SIGINT or SIGTERM during a run. Not a KeyboardInterrupt: once one has passed through an interpreter-level
    evaluation that a library runs (numba's loading of cached code, a module imported mid-run), CPython ends the
    process through SIGINT (-2) even after insthermal has handled it and returned 130."""


@contextlib.contextmanager
def uninterrupted():
    """SIGINT and SIGTERM held back while a compiled call loads and runs, delivered after it: a Python handler that
    raises inside numba's dispatcher (its first call loads the cached code) left it half-initialised — a crash
    (SIGSEGV) or an exit through SIGINT after insthermal had already reported the interrupt. A block of epochs is a
    fraction of a second, so Ctrl-C still ends the run at once, between blocks."""
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = mask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        mask(signal.SIG_SETMASK, old)


def caused_by_interrupt(e):
    """Whether an error was caused by an interrupt (a C extension being imported when it came fails with an
    ImportError whose context is the interrupt)."""
    while e is not None:
        if isinstance(e, KeyboardInterrupt | Terminated):
            return True
        e = e.__context__
    return False


def _in_numba(frame):
    """Whether the interrupted Python code is numba's own (a dispatcher loading cached machine code)."""
    while frame is not None:
        if str(frame.f_globals.get("__name__", "")).startswith("numba"):
            return True
        frame = frame.f_back
    return False


def _on_interrupt(signum, frame):
    """SIGINT and SIGTERM (kill, a batch system's time limit) end the run, staged outputs removed. Not inside numba:
    an exception raised while a dispatcher loads its cached code leaves it half-initialised (a crash, SIGSEGV, or an
    exit through SIGINT after insthermal had reported the interrupt); there the interrupt is kept and retried every
    10 ms (SIGALRM) until the loading is done — for every compiled entry point, not only the epoch loop."""
    if signum == getattr(signal, "SIGALRM", None):
        if not _PENDING:
            return
        signum = _PENDING[-1]
    if hasattr(signal, "setitimer") and _in_numba(frame):
        _PENDING.append(signum)
        signal.setitimer(signal.ITIMER_REAL, _RETRY_S)
        return
    _PENDING.clear()
    raise Terminated


@contextlib.contextmanager
def handled():
    """The command line's SIGINT/SIGTERM handlers (and SIGALRM for the deferred retry) for the duration of a command,
    the previous ones restored after it; outside the main thread (an embedding application) its handlers are left
    alone."""
    try:
        old = {sig: signal.signal(sig, _on_interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
        if hasattr(signal, "setitimer"):
            old[signal.SIGALRM] = signal.signal(signal.SIGALRM, _on_interrupt)
    except ValueError:
        old = {}
    try:
        yield
    finally:
        if hasattr(signal, "setitimer") and old:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
        for sig, h in old.items():
            signal.signal(sig, h)
        _PENDING.clear()
