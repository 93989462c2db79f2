"""Weights given as a column name or as one value per feature, and the one reader of them.

:func:`weight_spec` and :func:`weight_values` accept a weight either way, and
:func:`read_weights` is the reader every layer consumer calls, with one NaN rule:
missing counts as 0, with a warning.
"""

from __future__ import annotations

import difflib
import logging
from collections.abc import Iterable, Mapping, Set
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urbangng._errors import DataError, ParameterError
from urbangng._support.feedback import warn

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = [
    "checked_weights",
    "column_hint",
    "read_weights",
    "weight_spec",
    "weight_values",
]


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
