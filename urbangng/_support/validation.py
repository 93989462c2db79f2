"""Checks shared by every public entry point: parameters and layers.

One vocabulary for the parameter checks, so that every message has the same
shape, "``name`` must be ``what``, got ``value``", with the caller's own
parameter name: :func:`check_integer` (a whole number in a range),
:func:`check_number` (a finite number in a range), :func:`check_choice` (one
of a few values), :func:`check_flag` (True or False), :func:`check_seed` (a
random state). :func:`check_layer` refuses anything but a GeoDataFrame with a
geometry, saying how to make one. Weights are read by
:mod:`urbangng._support.weights`, point arrays checked by
:mod:`urbangng._support.points`, warnings given by :mod:`urbangng._support.feedback`.
"""

from __future__ import annotations

import logging
import numbers
import os
from collections.abc import Hashable, Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from urbangng._errors import DataError, ParameterError

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = [
    "check_choice",
    "check_flag",
    "check_integer",
    "check_layer",
    "check_number",
    "check_seed",
]

log = logging.getLogger(__name__)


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


