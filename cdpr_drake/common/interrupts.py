"""Ctrl-C, SIGTERM and SIGHUP handled alike: stop the work, keep what was computed, say so.

:func:`install` turns each of the three signals into a ``KeyboardInterrupt``
(which the simulation loop catches: it stops and keeps its logs) and records
which one came, so the command can exit with 128 + its number (130 for Ctrl-C,
143 for SIGTERM, 129 for SIGHUP). While outputs are written, :func:`deferred`
holds a first signal back until the set is complete, so no output folder is
left half-written with a marker that says otherwise; a second signal stops at
once.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

_received: list[int] = []


def _raise(signum, frame) -> None:  # noqa: ARG001 - the signal module's signature
    _received.append(signum)
    raise KeyboardInterrupt


def install() -> None:
    """Makes SIGINT, SIGTERM and SIGHUP raise KeyboardInterrupt, remembering which came (main thread only)."""
    _received.clear()
    if threading.current_thread() is threading.main_thread():
        for s in SIGNALS:
            signal.signal(s, _raise)


def _exit_now(signum, frame) -> None:  # noqa: ARG001
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(128 + signum)


def exit_on_signal() -> None:
    """Makes the three signals end the process at once with 128 + N (no traceback): for the last moments of a
    command whose work is done, where a KeyboardInterrupt would surface in the interpreter's shutdown."""
    if threading.current_thread() is threading.main_thread():
        for s in SIGNALS:
            signal.signal(s, _exit_now)


def forget() -> None:
    """Forgets the signals received (a command that restores the handlers it found leaves no record)."""
    _received.clear()


def received() -> int | None:
    """The first signal received since :func:`install`, or None (a plain KeyboardInterrupt counts as SIGINT)."""
    return _received[0] if _received else None


def raise_if_received() -> None:
    """Raises KeyboardInterrupt when a signal has come since :func:`install`.

    The handler raises it where the signal lands, but compiled code can swallow it (numba's ctypes callbacks
    do), so the loops that run long work check here between their pieces (a simulation's chunks, a sweep's
    runs): a signal is never lost, only acted on at the next boundary.
    """
    if _received:
        raise KeyboardInterrupt


def caused(error: BaseException) -> bool:
    """True when ``error`` is a signal's doing: a KeyboardInterrupt, or any error raised after a signal came.

    A signal that arrives while pybind11 converts an argument for Drake makes
    the conversion fail, and Drake's binding reports that as a TypeError
    ("incompatible function arguments"), not as the KeyboardInterrupt it was.
    """
    return isinstance(error, KeyboardInterrupt) or (bool(_received) and isinstance(error, Exception))


def note_keyboard_interrupt() -> None:
    """Records a KeyboardInterrupt that came without a handler of ours (Python's own Ctrl-C)."""
    if not _received:
        _received.append(int(signal.SIGINT))


def exit_code() -> int:
    """128 + the signal's number (130 when no handler recorded one)."""
    return 128 + (received() or int(signal.SIGINT))


@contextmanager
def deferred() -> Iterator[None]:
    """Holds back a first signal while the block runs (it is recorded); a second one interrupts."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum, frame) -> None:  # noqa: ARG001
        if held:
            _raise(signum, frame)
        held.append(signum)
        _received.append(signum)

    previous = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, hold)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
