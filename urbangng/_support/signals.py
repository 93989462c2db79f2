"""Signals that end a process turned into exceptions, or held back while a step must not be cut short."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = [
    "Terminated",
    "deferred_signals",
    "signals_as_exceptions",
    "query_on_every_core",
]


#: The signals a terminal or a scheduler sends to end a process.
ENDING_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class Terminated(SystemExit):
    """SIGTERM or SIGHUP arrived: the process ends with status 128 + the signal's number.

    A ``SystemExit``, so nothing that catches ``Exception`` swallows it, while
    ``finally`` blocks and context managers still clean up.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(128 + signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"terminated by {signal.Signals(self.signum).name}"


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


#: Packages whose Python code holds native state that an exception must not cut through: numba's compiler
#: builds LLVM modules (llvmlite) as it goes, and one left half-built can crash the process later.
NATIVE_STATE = ("numba.", "llvmlite.")


#: Seconds after which a signal that arrived inside :data:`NATIVE_STATE` code is delivered again.
REDELIVER_S = 0.05


def _inside_native_state(frame: Any) -> bool:
    """Whether the interrupted ``frame``, or any frame that called it, runs code of :data:`NATIVE_STATE`."""
    while frame is not None:
        if frame.f_globals.get("__name__", "").startswith(NATIVE_STATE):
            return True
        frame = frame.f_back
    return False


def _redeliver(signum: int) -> None:
    """Send ``signum`` to this process again shortly, from a timer thread (its handler runs in the main one)."""
    timer = threading.Timer(REDELIVER_S, os.kill, (os.getpid(), signum))
    timer.daemon = True
    timer.start()


@contextlib.contextmanager
def signals_as_exceptions(arrived: list[int] | None = None) -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise :class:`Terminated` instead of killing the process.

    Only signals whose handler is the default one are taken over (a program that
    handles them itself keeps its handler), and only in the main thread, where
    Python runs signal handlers. SIGINT still raises ``KeyboardInterrupt``.
    Each signal that arrives is appended to ``arrived``: one that lands inside a
    library's module initialisation comes out as another error (``ImportError:
    initialization failed``), and the caller can still tell it was the signal.
    A signal that lands inside numba's compiler (:data:`NATIVE_STATE`) is not
    raised there: it is delivered again every :data:`REDELIVER_S` seconds
    until it lands outside, so the exception never leaves a half-built LLVM
    module behind (which could crash the process on its way out).
    """
    if not _in_main_thread():
        yield
        return
    previous = {}
    record = arrived if arrived is not None else []

    def raise_terminated(signum, frame):
        if _inside_native_state(frame):
            return _redeliver(signum)
        record.append(signum)
        raise Terminated(signum)

    def raise_interrupt(signum, frame):
        if _inside_native_state(frame):
            return _redeliver(signum)
        record.append(signum)
        raise KeyboardInterrupt

    for name in ("SIGTERM", "SIGHUP"):
        signum = getattr(signal, name, None)
        if signum is not None and signal.getsignal(signum) is signal.SIG_DFL:
            previous[signum] = signal.signal(signum, raise_terminated)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, raise_interrupt)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP back until the block ends, then deliver them.

    For the few steps that must not stop halfway (a commit and the renames that
    go with it). A signal that arrives meanwhile is recorded and raised again
    once the block is done, so the process still ends, with everything in place.
    Python handlers only ever run in the main thread, so elsewhere nothing needs
    holding back.
    """
    if not _in_main_thread():
        yield
        return
    arrived: list[int] = []
    previous = {}
    for signum in ENDING_SIGNALS:
        handler = signal.getsignal(signum)
        if handler is signal.SIG_IGN or handler is None:
            continue  # ignored stays ignored; None: set from C, leave it be
        previous[signum] = signal.signal(signum, lambda s, f: arrived.append(s))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(arrived):
            signal.raise_signal(signum)


def query_on_every_core(tree: Any, points: Any, **kwargs: Any) -> Any:
    """``tree.query(points, workers=-1, **kwargs)``: a scipy KD-tree query on every core, never cut short.

    scipy runs the query's workers as Python threads over the call's own
    buffers, and waits for them in Python code, where a signal handler runs. A
    signal raised there (SIGTERM as :class:`Terminated`, Ctrl-C) would end the
    call while its threads still write into buffers being freed: a
    segmentation fault. So the signals are held back until the query returns
    (:func:`deferred_signals`; a query takes milliseconds to seconds).
    """
    with deferred_signals():
        return tree.query(points, workers=-1, **kwargs)
