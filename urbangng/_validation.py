"""Checks shared by every public entry point: parameters, layers, points, weights and counts.

One vocabulary for the parameter checks, so that every message has the same
shape, "``name`` must be ``what``, got ``value``", with the caller's own
parameter name: :func:`check_integer` (a whole number in a range),
:func:`check_number` (a finite number in a range), :func:`check_choice` (one
of a few values), :func:`check_flag` (True or False), :func:`check_seed` (a
random state). :func:`check_layer` refuses anything but a GeoDataFrame with a
geometry, saying how to make one; :func:`weight_spec` and
:func:`weight_values` accept a weight as a column name or as one value per
feature, and :func:`read_weights` is the one reader of weights that every
layer consumer calls (one NaN rule: missing counts as 0, with a warning).
:func:`warn` logs a warning and issues it at the caller's line.
"""

from __future__ import annotations

import contextlib
import contextvars
import difflib
import logging
import numbers
import os
import sys
import warnings
from collections.abc import Hashable, Iterable, Iterator, Mapping, Set
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urbangng._errors import DataError, ParameterError, UrbanGNGWarning

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = [
    "as_points",
    "as_weights",
    "check_choice",
    "check_flag",
    "check_integer",
    "check_layer",
    "checked_weights",
    "check_number",
    "check_seed",
    "column_hint",
    "count_distinct",
    "each_warning_once",
    "has_more_distinct",
    "info_as_debug",
    "merge_coincident",
    "read_weights",
    "warn",
    "weight_spec",
    "weight_values",
]

log = logging.getLogger(__name__)

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep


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


# ------------------------------------------------------------------ parameters
def _fail(name: str, what: str, value: Any, hint: str | None) -> ParameterError:
    got = f"{value:,}" if isinstance(value, numbers.Integral) and not isinstance(value, bool) else repr(value)
    return ParameterError(f"{name} must be {what}, got {got}" + (f": {hint}" if hint else ""))


def check_integer(
    name: str,
    value: Any,
    *,
    low: int | None = None,
    high: int | None = None,
    none: bool = False,
    what: str | None = None,
    hint: str | None = None,
) -> int | None:
    """``value`` as an int, or ParameterError: a whole number (not a bool, not 3.0) in [low, high].

    Parameters
    ----------
    name : str
        The caller's parameter name, as the message shows it.
    value : Any
        The value given.
    low, high : int, optional
        Inclusive bounds.
    none : bool
        Whether None is allowed (it is returned as is).
    what : str, optional
        What the value must be, as the message says it (default: "an integer
        >= low"; above ``high``: "at most high").
    hint : str, optional
        What to do, appended to the message.

    Returns
    -------
    int or None
    """
    if value is None and none:
        return None
    if what is None:
        if low is not None:
            base = f"an integer >= {low:,}"
        elif high is not None:
            base = f"an integer <= {high:,}"
        else:
            base = "an integer"
        kind = base + (" or None" if none else "")
    else:
        kind = what
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise _fail(name, kind, value, hint)
    if low is not None and value < low:
        raise _fail(name, kind, value, hint)
    if high is not None and value > high:
        raise _fail(name, what or f"at most {high:,}", value, hint)
    return int(value)


def _interval(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if low is not None and high is not None:
        return f"a number in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        if low == 0:
            return "a positive number" if low_open else "a number >= 0"
        return f"a number {'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f"a number {'<' if high_open else '<='} {high:g}"
    return "a finite number"


def check_number(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    none: bool = False,
    what: str | None = None,
    hint: str | None = None,
) -> float | None:
    """``value`` as a float, or ParameterError: a finite real number (not a bool) in the range.

    ``low_open`` / ``high_open`` exclude the bound itself; ``what`` says
    what the value must be (default: the interval, e.g. "a number in (0, 1]").
    """
    if value is None and none:
        return None
    kind = what or _interval(low, high, low_open, high_open)
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(float(value)):
        raise _fail(name, kind, value, hint)
    v = float(value)
    if low is not None and (v < low or (low_open and v == low)):
        raise _fail(name, kind, value, hint)
    if high is not None and (v > high or (high_open and v == high)):
        raise _fail(name, kind, value, hint)
    return v


def _alternatives(choices: Iterable[Any]) -> str:
    shown = [repr(c) for c in choices]
    return shown[0] if len(shown) == 1 else f"{', '.join(shown[:-1])} or {shown[-1]}"


def check_choice(
    name: str,
    value: Any,
    choices: Iterable[Any],
    *,
    none: bool = False,
    what: str | None = None,
    hint: str | None = None,
) -> Any:
    """``value`` if it is one of ``choices`` (or None when ``none``), else ParameterError.

    The message lists the choices: "init must be 'sample', 'spread' or
    'uniform', got 'grid'" (``what`` replaces the list).
    """
    choices = tuple(choices)
    if value is None and none:
        return None
    if isinstance(value, Hashable) and not isinstance(value, np.ndarray):
        try:
            if value in choices:
                return value
        except (TypeError, ValueError):
            pass
    kind = what or (_alternatives(choices) + (" or None" if none else ""))
    raise _fail(name, kind, value if isinstance(value, Hashable) else type(value).__name__, hint)


def check_flag(name: str, value: Any, *, none: bool = False) -> bool | None:
    """``value`` as a bool (True, False, numpy bools; None when ``none``), else ParameterError."""
    if value is None and none:
        return None
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise _fail(name, "True, False or None" if none else "True or False", value, None)


def check_seed(name: str, value: Any, *, none: bool = True) -> None:
    """A random state: a non-negative integer, a numpy Generator (or None when ``none``), else ParameterError."""
    if value is None and none:
        return
    if isinstance(value, np.random.Generator):
        return
    if isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 0:
        return
    what = ("a non-negative integer, a numpy Generator or None" if none
            else "a non-negative integer or a Generator")
    raise _fail(name, what, value, None)


# ---------------------------------------------------------------------- layers
_XY_PAIRS = (("x", "y"), ("lon", "lat"), ("lng", "lat"), ("longitude", "latitude"), ("easting", "northing"))


def env_seconds(name: str, default: float, *, high: float, zero: bool = False) -> float:
    """Seconds from the environment variable ``name``, or ``default`` when it is unset.

    The value must be a number above 0 (from 0 with ``zero``) up to ``high``;
    anything else is a :class:`ParameterError` naming the variable.
    """
    text = os.environ.get(name)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not ((0 <= value if zero else 0 < value) and value <= high):  # NaN fails both
        raise ParameterError(f"{name} must be a number of seconds from 0 to {high:,.0f}, got {text!r}")
    return value


def _geometry_hint(df: Any) -> str:
    """How to make a GeoDataFrame of a plain DataFrame: which column holds geometries, or the x/y columns."""
    import geopandas as gpd
    import shapely

    for column in df.columns:
        series = df[column]
        if isinstance(series.dtype, gpd.array.GeometryDtype):
            found = True
        elif series.dtype == object:
            first = next((v for v in series.array if v is not None), None)  # stops at the first value
            found = isinstance(first, shapely.Geometry)
        else:
            found = False
        if found:
            return f"build one with geopandas.GeoDataFrame(df, geometry={column!r}, crs=...)"
    lower = {str(c).lower(): c for c in df.columns}
    for x, y in _XY_PAIRS:
        if x in lower and y in lower:
            return (f"build one with geopandas.GeoDataFrame(df, geometry=geopandas.points_from_xy("
                    f"df.{lower[x]}, df.{lower[y]}), crs=...)")
    return ("build one with geopandas.GeoDataFrame(df, geometry=..., crs=...), e.g. geometry="
            "geopandas.points_from_xy(df.x, df.y)")


def check_layer(layer: Any, name: str, *, wanted: str = "a GeoDataFrame",
                loader: str = "urbangng.read_layer") -> gpd.GeoDataFrame:
    """``layer`` if it is a GeoDataFrame with an active geometry column, else a DataError saying how to make one.

    Parameters
    ----------
    layer : Any
        What the caller passed.
    name : str
        The caller's parameter name (``"layer"``, ``"buildings"``, ...).
    wanted : str
        What ``name`` must be, starting with "a GeoDataFrame".
    loader : str
        The function that reads such a layer from a file, for the message.
    """
    import geopandas as gpd
    import pandas as pd

    if not isinstance(layer, gpd.GeoDataFrame):
        got = type(layer).__name__
        if isinstance(layer, gpd.GeoSeries):
            hint = "make it a frame with geopandas.GeoDataFrame(geometry=series)"
        elif isinstance(layer, pd.DataFrame):
            hint = _geometry_hint(layer)
        elif isinstance(layer, (str, os.PathLike)):
            hint = f"read the file first, e.g. {loader}({os.fspath(layer)!r})"
        else:
            hint = f"pass a geopandas.GeoDataFrame, e.g. from {loader}(path)"
        raise DataError(f"{name} must be {wanted}, got {got}: {hint}")
    active = getattr(layer, "active_geometry_name", None)
    if active is None or active not in layer.columns:
        candidates = [c for c in layer.columns if isinstance(layer[c].dtype, gpd.array.GeometryDtype)]
        how = (f"set one with .set_geometry({candidates[0]!r})" if candidates else
               "set one with .set_geometry(...), or build the layer with geopandas.GeoDataFrame(df, geometry=..., "
               "crs=...)")
        raise DataError(f"{name} has no active geometry column: {how}")
    return layer


# --------------------------------------------------------------------- weights
def _is_array_like(value: Any) -> bool:
    if isinstance(value, (str, bytes, Mapping, Set)):
        return False
    return isinstance(value, (np.ndarray, list, tuple)) or hasattr(value, "__array__")


def weight_spec(name: str, value: Any, *, arrays: bool = True, what: str | None = None,
                hint: str | None = None) -> None:
    """Check a weight given without the data: None, a column name or (``arrays``) one value per feature.

    ``what`` replaces "a column name or None" in the message when arrays are
    not accepted; ``hint`` says what to do.
    """
    if value is None or isinstance(value, str):
        return
    if arrays and _is_array_like(value):
        shape = np.shape(value)
        if len(shape) != 1:
            raise ParameterError(f"{name} must have one value per feature, got an array of shape {shape}")
        return
    if arrays:
        kind = ("a column name, an array-like of one value per feature (a numpy array, or a pandas Series "
                "aligned to the layer's index) or None")
    else:
        kind = what or "a column name or None"
    raise ParameterError(f"{name} must be {kind}, got {type(value).__name__}" + (f": {hint}" if hint else ""))


#: Columns a layer's weight most often is (made by :func:`urbangng.load_buildings` and
#: :func:`urbangng.load_parcels`): named first when the weight column asked for is missing.
LIKELY_WEIGHTS = ("floor_area_m2", "dwellings", "area_m2")


#: A message lists a layer's columns only up to this many (a national layer has dozens).
LISTED_COLUMNS = 12


def column_hint(name: str, columns: Iterable[Any]) -> str:
    """What to say of a column ``name`` a layer lacks: the column it differs from only in case, or close names.

    Returns ``"; did you mean 'NB_LOGTS'?"`` when one is close (case aside
    first), else the layer's columns (the first :data:`LISTED_COLUMNS` of a
    long list).

    Examples
    --------
    >>> column_hint("nb_logts", ["ID", "NB_LOGTS", "HAUTEUR"])
    "; did you mean 'NB_LOGTS'?"
    """
    columns = [str(c) for c in columns]
    same = [c for c in columns if c.casefold() == name.casefold()]
    by_fold = {c.casefold(): c for c in columns}
    close = same or [by_fold[c] for c in difflib.get_close_matches(name.casefold(), list(by_fold), n=3, cutoff=0.6)]
    if close:
        return f"; did you mean {' or '.join(map(repr, close))}?"
    shown = ", ".join(columns[:LISTED_COLUMNS])
    more = f", ... ({len(columns):,} in all)" if len(columns) > LISTED_COLUMNS else ""
    return f"; its columns are: {shown}{more}"


def _missing_column(role: str, weight: str, columns: Iterable[Any], suggest: Iterable[str]) -> ParameterError:
    """The error for a weight column the layer lacks: a near name first, else the likely weights and the columns."""
    columns = [str(c) for c in columns]
    hint = column_hint(weight, columns)
    close = "did you mean" in hint
    text = f"{role} column {weight!r} not in the layer" + (hint if close else "")
    likely = list(dict.fromkeys([*suggest, *(c for c in LIKELY_WEIGHTS if c in columns)]))
    use = " Or use " if close else "; use "
    if likely:
        text += f"{use}{', '.join(map(repr, likely))} or None ('none' on the command line: every feature alike)"
    else:
        text += (f"{use}None ('none' on the command line: every feature alike), or load the layer with "
                 "load_buildings (--kind buildings), which adds floor_area_m2, dwellings and area_m2")
    return ParameterError(text + ("" if close else hint))


def weight_values(layer: gpd.GeoDataFrame, weight: Any, *, role: str = "weight",
                  suggest: Iterable[str] = ()) -> tuple[NDArray[np.float64], str]:
    """The raw values of a weight, one per feature of ``layer``, and how to name them in messages.

    ``weight`` is a column name, a pandas Series (aligned to ``layer.index``
    by label) or an array-like of ``len(layer)`` values in the layer's order.
    NaN is kept (see :func:`read_weights` for the rule that reads it). A
    missing column is a ParameterError that names close column names, then
    ``suggest`` (weights that are not columns, e.g. ``"road_class"``) and the
    :data:`LIKELY_WEIGHTS` the layer has, before its columns.
    """
    import pandas as pd

    n = len(layer)
    if isinstance(weight, str):
        if weight not in layer.columns:
            raise _missing_column(role, weight, layer.columns, suggest)
        series, label = layer[weight], f"{role} column {weight!r}"
    elif isinstance(weight, pd.Series):
        label = role
        if weight.index.equals(layer.index):
            series = weight
        elif weight.index.is_unique and layer.index.is_unique:
            series = weight.reindex(layer.index)
            missing = int((~layer.index.isin(weight.index)).sum())
            if missing:
                raise ParameterError(
                    f"{role} is a Series whose index misses {missing} of the layer's {n} features: align it "
                    f"(series.reindex(layer.index)), or pass series.to_numpy() for one value per feature in order"
                )
        else:
            raise ParameterError(f"{role} is a Series whose index is not the layer's and has duplicated labels: "
                                 "pass series.to_numpy() for one value per feature in order")
    else:
        weight_spec(role, weight)
        values = np.asarray(weight)
        if values.shape != (n,):
            got = f"an array of shape {values.shape}" if values.ndim != 1 else str(len(values))
            raise ParameterError(f"{role} must have one value per feature ({n}), got {got}")
        series, label = pd.Series(values, index=layer.index, copy=False), role
    try:
        return series.to_numpy(dtype=np.float64, na_value=np.nan), label
    except (TypeError, ValueError):
        raise DataError(f"{label} is not numeric") from None


def read_weights(
    layer: gpd.GeoDataFrame,
    weight: Any,
    *,
    role: str = "weight",
    rows: NDArray[np.bool_] | None = None,
    suggest: Iterable[str] = (),
    logger: logging.Logger | None = None,
) -> NDArray[np.float64] | None:
    """The weight of each feature of ``layer``: the one reader of weight columns and values.

    Parameters
    ----------
    layer : GeoDataFrame
        The features (a DataFrame of street edges works too).
    weight : str, pandas Series, array-like or None
        A numeric column, or one value per feature (see :func:`weight_values`).
    role : str, default "weight"
        How messages name the weight (``"value"``, ``"weight of a road network"``).
    rows : bool array, optional
        Only these features (e.g. those with a geometry); counts in messages
        are over them.
    suggest : names, optional
        Weights that are not columns (``"road_class"``), named first when
        ``weight`` is a column the layer lacks.
    logger : logging.Logger, optional
        Where the missing-value warning is logged.

    Returns
    -------
    ndarray of float or None
        None when ``weight`` is None; else finite, non-negative values with a
        positive sum.

    Notes
    -----
    The NaN rule: a missing value (NaN, None, ``pd.NA``) counts as 0, and
    one warning (:func:`warn`: logged and issued as an
    :class:`~urbangng.UrbanGNGWarning` at the caller's line) names the
    weight, how many values of how many are missing and how to fill them.
    Infinite or negative values, and weights that are 0 everywhere once the
    missing ones count as 0, are a DataError.

    Raises
    ------
    ParameterError
        A column the layer lacks (likely columns named first), or values that
        do not fit the layer.
    DataError
        Values that are not numeric, infinite, negative or all 0.
    """
    if weight is None:
        return None
    values, label = weight_values(layer, weight, role=role, suggest=suggest)
    if rows is not None:
        values = values[rows]
    if isinstance(weight, str):
        fill = f" (in Python: layer[{weight!r}].fillna(...))"
    else:
        fill = " (in Python: Series.fillna(...) or numpy.nan_to_num)"
    return checked_weights(values, label, fill_hint=fill, logger=logger)


def checked_weights(values: NDArray[np.float64], label: str, *, fill_hint: str = "",
                    logger: logging.Logger | None = None) -> NDArray[np.float64]:
    """Non-negative finite weights with a positive sum; NaN counts as 0, with a warning naming ``label``.

    The NaN rule of :func:`read_weights`, which calls this; ``fill_hint``
    (e.g. ``" (in Python: layer['w'].fillna(...))"``) ends the warning.
    """
    if np.isinf(values).any():
        raise DataError(f"{label} has infinite values: give finite numbers")
    missing = np.isnan(values)
    if missing.any():
        warn(f"{label}: {int(missing.sum()):,} of {len(values):,} values are missing (NaN) and count as 0; "
             f"if 0 is not what they mean, fill them in the data or drop those features{fill_hint}",
             logger=logger)
        values = np.where(missing, 0.0, values)
    if (values < 0).any():
        raise DataError(f"{label} has negative values (e.g. {values[values < 0][0]!r})")
    if not (values > 0).any():
        raise DataError(f"{label} is zero everywhere: nothing to weigh by")
    return values


# ---------------------------------------------------------------------- points
def as_points(points: ArrayLike, *, min_points: int = 3) -> NDArray[np.float64]:
    """Return ``points`` as a C-contiguous (N, 2) float64 array, or raise DataError."""
    try:
        pts = np.ascontiguousarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"points must be numeric (N, 2) coordinates: {exc}") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise DataError(f"points must have shape (N, 2), got {pts.shape}")
    if len(pts) < min_points:
        raise DataError(f"need at least {min_points} points, got {len(pts)}")
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise DataError(
            f"{int(bad.sum())} point(s) have NaN or infinite coordinates "
            f"(first at row {first}: {pts[first].tolist()}); drop or repair them first"
        )
    return pts


def as_weights(weights: ArrayLike | None, n: int) -> NDArray[np.float64] | None:
    """Return ``weights`` as a finite, non-negative (n,) float64 array with a positive sum."""
    if weights is None:
        return None
    try:
        w = np.ascontiguousarray(weights, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"weights must be numeric: {exc}") from None
    if w.shape != (n,):
        raise DataError(f"weights must have one value per point ({n}), got shape {w.shape}")
    if not np.isfinite(w).all():
        raise DataError(f"{int((~np.isfinite(w)).sum())} weight(s) are NaN or infinite; fill or drop them")
    if (w < 0).any():
        first = int(np.flatnonzero(w < 0)[0])
        raise DataError(
            f"weights must be non-negative, found {int((w < 0).sum())} negative "
            f"(first at row {first}: {w[first]!r})"
        )
    if not (w > 0).any():
        raise DataError("all weights are zero: at least one point must have a positive weight")
    return w


def _first_of_each_distinct(points: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Lexicographic order of the rows and, in that order, which row starts a new value."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    s = points[order]
    new = np.empty(len(s), bool)
    new[:1] = True
    np.any(s[1:] != s[:-1], axis=1, out=new[1:])
    return order, new


def merge_coincident(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Distinct rows of ``points`` (sorted by x, then y) and each row's index among them.

    Same result as ``np.unique(points, axis=0, return_inverse=True)``, about three
    times faster on a million points (a lexsort instead of a sort of a void view).
    """
    order, new = _first_of_each_distinct(points)
    inverse = np.empty(len(points), np.int64)
    inverse[order] = np.cumsum(new) - 1
    return points[order[new]], inverse


def count_distinct(points: NDArray[np.float64]) -> int:
    """Number of distinct rows of an (N, 2) float array (exact comparison)."""
    if len(points) == 0:
        return 0
    return int(_first_of_each_distinct(points)[1].sum())


def has_more_distinct(points: NDArray[np.float64], k: int) -> bool:
    """Whether an (N, 2) float array has more than ``k`` distinct rows.

    Answers from the first ``4 * k + 16`` rows when they already hold more than
    ``k`` distinct ones (almost always, for a node count far below the number
    of points), so the usual case costs O(k log k), not a sort of all N rows.
    """
    head = points[: 4 * k + 16]
    if len(head) < len(points) and count_distinct(head) > k:
        return True
    return count_distinct(points) > k
