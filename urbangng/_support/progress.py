"""Progress a program can follow: a run's stages as events, to whoever listens (a JSON stream, a profile).

The pipeline says where it is with :func:`stage` (a block of work, optionally
counted: ``advance(n)`` inside it) and nothing more; it costs nothing when no
one listens. :func:`listening` attaches a listener for a block of code:
:func:`json_lines` writes one JSON object per event (``urbangng --progress
json``, which the QGIS plugin maps onto its progress bar), :class:`Profile`
times each stage and reads the process's peak memory at its end (``urbangng
--profile``).

An event is ``{"stage": name, "event": "start" | "step" | "end", "done": k,
"total": n, "depth": d}``: ``done`` 0 when the stage starts, ``done == total``
when it ends (``total`` 1 for a stage that is not counted), and in between
as a counted stage advances. Stages nest (a
training inside an analysis inside a case study); ``depth`` says how deep.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import json
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import IO, Any, TypeVar

__all__ = ["Event", "Profile", "json_lines", "listening", "stage", "staged"]

F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class Event:
    """Where a run is: ``done`` of ``total`` steps of the stage ``stage``, ``depth`` stages deep.

    ``event`` is ``"start"``, ``"step"`` (a counted stage advanced) or ``"end"``.
    """

    stage: str
    done: int
    total: int
    depth: int = 0
    event: str = "step"


#: The listeners of the current context (none: the pipeline's stages cost a context-variable read).
_LISTENERS: contextvars.ContextVar[tuple[Callable[[Event], None], ...]] = contextvars.ContextVar(
    "urbangng_progress_listeners", default=())
#: How many stages deep the current code is.
_DEPTH: contextvars.ContextVar[int] = contextvars.ContextVar("urbangng_progress_depth", default=0)


def _tell(event: Event) -> None:
    for listener in _LISTENERS.get():
        listener(event)


@contextlib.contextmanager
def stage(name: str, total: int | None = None) -> Iterator[Callable[[int], None]]:
    """A stage of work: events at its start and its end; ``advance(n)`` inside it counts ``n`` of ``total`` done.

    A stage that raises ends with no end event: a listener sees where the run stopped.
    """
    if not _LISTENERS.get():
        yield _ignore
        return
    steps = max(int(total or 1), 1)
    depth = _DEPTH.get()
    done = 0

    def advance(n: int) -> None:
        nonlocal done
        done = min(steps, done + int(n))
        _tell(Event(name, done, steps, depth))

    _tell(Event(name, 0, steps, depth, "start"))
    token = _DEPTH.set(depth + 1)
    try:
        yield advance
    finally:
        _DEPTH.reset(token)
    _tell(Event(name, steps, steps, depth, "end"))


def staged(name: str) -> Callable[[F], F]:
    """A function whose every call is the stage ``name`` (its signature and attributes kept)."""
    def decorate(function: F) -> F:
        @functools.wraps(function)
        def run(*args: Any, **kwargs: Any) -> Any:
            with stage(name):
                return function(*args, **kwargs)

        return run  # type: ignore[return-value]

    return decorate


def _ignore(n: int) -> None:
    """What ``advance`` is when no one listens."""


@contextlib.contextmanager
def listening(listener: Callable[[Event], None]) -> Iterator[None]:
    """Inside the block, ``listener`` receives every stage's events (with any listener already attached)."""
    token = _LISTENERS.set((*_LISTENERS.get(), listener))
    try:
        yield
    finally:
        _LISTENERS.reset(token)


def json_lines(stream: IO[str] | None = None) -> Callable[[Event], None]:
    """A listener that writes each event as one line of JSON to ``stream`` (default: standard error), flushed.

    A counted stage's events are thinned to at most one per percent, so a long training writes about a
    hundred lines, not one per segment.
    """
    last: dict[tuple[str, int], int] = {}

    def write(event: Event) -> None:
        key = (event.stage, event.depth)
        percent = 100 * event.done // event.total
        if event.event == "step" and last.get(key) == percent:
            return
        last[key] = percent
        out = stream if stream is not None else sys.stderr
        out.write(json.dumps({"stage": event.stage, "event": event.event, "done": event.done,
                              "total": event.total, "depth": event.depth}) + "\n")
        out.flush()

    return write


@dataclass
class Profile:
    """A listener that times every stage and reads the peak memory of the process at each one's end.

    ``rows`` holds ``[depth, stage, seconds, peak MB]`` in the order the stages started; :meth:`lines` gives
    them as a table, nested stages indented under the ones they ran in.
    """

    rows: list[list[Any]] = field(default_factory=list)
    #: The open stages, innermost last: (row, start time). Stages are blocks, so the innermost ends first.
    _open: list[tuple[int, float]] = field(default_factory=list)

    def __call__(self, event: Event) -> None:
        if event.event == "start":
            self._open.append((len(self.rows), time.perf_counter()))
            self.rows.append([event.depth, event.stage, float("nan"), float("nan")])
        elif event.event == "end":
            # The innermost open stage of this name and depth: a stage inside it that raised (and was caught)
            # never ended, and stays without a time.
            while self._open:
                row, started = self._open.pop()
                if self.rows[row][:2] == [event.depth, event.stage]:
                    self.rows[row][2:] = [time.perf_counter() - started, peak_memory_mb()]
                    break

    def lines(self) -> list[str]:
        """The profile as lines: each stage's wall time and the process's peak memory when it ended."""
        out = [f"{'stage':34s} {'seconds':>9s} {'peak MB':>9s}"]
        for depth, name, seconds, peak in self.rows:
            out.append(f"{'  ' * depth + name:34s} {seconds:9.2f} {peak:9.0f}")
        return out


def peak_memory_mb() -> float:
    """The peak resident memory of this process so far, in MB (NaN where the platform does not say)."""
    try:
        import resource
    except ImportError:  # Windows
        return float("nan")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024  # bytes on macOS, KiB elsewhere

