"""Point arrays: checked coordinates and weights, and coincident points merged or counted."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urbangng._errors import DataError

__all__ = [
    "as_points",
    "as_weights",
    "count_distinct",
    "has_more_distinct",
    "merge_coincident",
]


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
    finite = np.isfinite(pts)
    # One pass over the flat array first: a reduction along each row's two values is ten times slower.
    if not finite.all():
        bad = ~finite.all(axis=1)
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
