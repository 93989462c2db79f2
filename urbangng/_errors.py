"""The one exception family of urbangng.

Every error a user can cause is an :class:`UrbanGNGError` (a ``ValueError``), so
``except urbangng.UrbanGNGError`` catches all of them and nothing else. The
message always names the offending value and says what to do about it; the
command line prints it as a single line.
"""

from __future__ import annotations

__all__ = [
    "UrbanGNGError",
    "ParameterError",
    "MissingExtraError",
    "missing_extra",
    "require_extra",
    "DataError",
    "CRSError",
    "InputFileError",
    "OutputExistsError",
    "OutputBusyError",
    "ClusterError",
    "AnalysisFailedError",
    "NotFittedError",
    "UrbanGNGWarning",
    "failure_text",
]


class UrbanGNGError(ValueError):
    """Base class of every error urbangng raises on bad input."""


class ParameterError(UrbanGNGError):
    """A parameter is out of its allowed range or of the wrong type."""


class DataError(UrbanGNGError):
    """The data cannot be used: empty, non-finite, too few or degenerate points, bad weights."""


class CRSError(UrbanGNGError):
    """The coordinate reference system is missing or unsuitable."""


class InputFileError(UrbanGNGError):
    """An input file is missing, unreadable, corrupt, or lacks the requested layer."""


class OutputExistsError(UrbanGNGError):
    """An output file or layer exists already and overwriting was not asked for."""


class OutputBusyError(UrbanGNGError):
    """Another program holds the output file locked for longer than urbangng waits; nothing was written."""


class ClusterError(UrbanGNGError):
    """The Dask cluster cannot be reached or started (a scheduler that does not answer)."""


class AnalysisFailedError(UrbanGNGError):
    """An analysis of a study stopped on an error of urbangng's own or of a library (not on bad input).

    The message names the study, the analysis and the cause in one line; the
    original exception is its ``__cause__`` (the command line shows its
    traceback with ``-v``).
    """


def failure_text(exc: BaseException) -> str:
    """An unexpected exception in one line: its type and the first line of its message.

    What an :class:`AnalysisFailedError` says of its cause.
    """
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__


class NotFittedError(UrbanGNGError, AttributeError):
    """A fitted attribute or method of an estimator was used before its ``fit``.

    Also an ``AttributeError``, as scikit-learn's ``NotFittedError`` is, so that
    ``hasattr(gng, "nodes_")`` is False before fit and scikit-learn's checks
    read the estimator as unfitted.
    """


class MissingExtraError(ParameterError, ImportError):
    """What was asked for needs an optional dependency that is not installed; the message names the extra.

    Also an ``ImportError`` (a caller may catch it as one) and a
    :class:`ParameterError` (the command line says it in one line).
    """


def missing_extra(what: str, extra: str, packages: str, detail: str = "") -> MissingExtraError:
    """The error for ``what`` needing ``packages``, installed by ``pip install "urbangng[extra]"``."""
    said = f" ({detail})" if detail else ""
    return MissingExtraError(f"{what} needs {packages}: install it with pip install \"urbangng[{extra}]\"{said}")


def require_extra(module: str, what: str, extra: str, packages: str) -> None:
    """Raise :func:`missing_extra`'s error unless ``module`` (installed by ``urbangng[extra]``) imports."""
    import importlib

    try:
        importlib.import_module(module)
    except ImportError as exc:
        raise missing_extra(what, extra, packages, str(exc)) from None


class UrbanGNGWarning(UserWarning):
    """The result may not be what was meant (e.g. missing weights counted as 0); the message says what to do."""
