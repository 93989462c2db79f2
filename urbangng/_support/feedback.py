"""Feedback a planner sees: warnings logged and issued at the caller's line, once per study, and quieter logs.

:func:`warn` logs a warning and issues it at the caller's line;
:func:`each_warning_once` gives each message once in a block;
:func:`info_as_debug` turns a repeated pipeline's progress lines down to DEBUG.
"""

from __future__ import annotations

import contextlib
import contextvars
import logging
import os
import sys
import warnings
from collections.abc import Iterator

from urbangng._errors import UrbanGNGWarning

log = logging.getLogger(__name__)

__all__ = [
    "each_warning_once",
    "info_as_debug",
    "warn",
]


# The package folder (this module is in urbangng/_support/): frames under it are urbangng's own.
_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep


def _caller_stacklevel() -> int:
    """The ``stacklevel`` of the first frame outside urbangng, seen from :func:`warn`."""
    frame = sys._getframe(2)  # the caller of warn
    level = 2
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(_PACKAGE_DIR):
        frame = frame.f_back
        level += 1
    return level


#: The warnings given so far in the current :func:`each_warning_once` block (None outside one).
_WARNED: contextvars.ContextVar[set[str] | None] = contextvars.ContextVar("urbangng_warned", default=None)


@contextlib.contextmanager
def each_warning_once() -> Iterator[None]:
    """Inside the block, :func:`warn` gives each message once: a study's analyses share one input's faults.

    A block inside another shares the outer one's memory.
    """
    if _WARNED.get() is not None:
        yield
        return
    token = _WARNED.set(set())
    try:
        yield
    finally:
        _WARNED.reset(token)


def warn(message: str, *, logger: logging.Logger | None = None, category: type[Warning] = UrbanGNGWarning) -> None:
    """Log ``message`` as a warning and issue it as a Python warning at the caller's line.

    The caller is the first frame outside the urbangng package, however deep
    the call: a script sees the warning at its own line, and ``-q`` (log level
    WARNING) still shows the log record. Inside :func:`each_warning_once`, a
    message given already is not given again.
    """
    seen = _WARNED.get()
    if seen is not None:
        if message in seen:
            return
        seen.add(message)
    (logger or log).warning("%s", message)
    warnings.warn(message, category, stacklevel=_caller_stacklevel())


def _info_to_debug(record: logging.LogRecord) -> bool:
    if record.levelno == logging.INFO:
        record.levelno, record.levelname = logging.DEBUG, logging.getLevelName(logging.DEBUG)
    return True


@contextlib.contextmanager
def info_as_debug(name: str = "urbangng") -> Iterator[None]:
    """Inside the block, the INFO records of logger ``name`` and its children count as DEBUG.

    For a study that repeats a whole pipeline (:func:`urbangng.domains.hotspot_stability`):
    each run would log its CRS choice, mesh and training at INFO, so the study
    logs one summary at INFO and the runs' lines only where DEBUG is shown.
    Warnings pass unchanged. Logging levels are process-wide: records of
    other threads logging through ``name`` during the block count as DEBUG too.
    """
    package = logging.getLogger(name)
    if not package.isEnabledFor(logging.INFO):  # nothing at INFO is shown anyway
        yield
        return
    if not package.isEnabledFor(logging.DEBUG):
        # Drop INFO as DEBUG is dropped; the level also covers loggers created in the block.
        level = package.level
        package.setLevel(logging.WARNING)
        try:
            yield
        finally:
            package.setLevel(level)
        return
    # DEBUG is shown: keep the records, labelled DEBUG (handlers set to INFO then drop them).
    loggers = [package] + [
        child for child_name, child in logging.root.manager.loggerDict.items()
        if child_name.startswith(name + ".") and isinstance(child, logging.Logger)
    ]
    for logger in loggers:
        logger.addFilter(_info_to_debug)
    try:
        yield
    finally:
        for logger in loggers:
            logger.removeFilter(_info_to_debug)
