"""Checks shared by every public entry point: points, weights and counts."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from urbangng._errors import DataError

__all__ = ["as_points", "as_weights", "count_distinct"]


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


def count_distinct(points: NDArray[np.float64]) -> int:
    """Number of distinct rows of an (N, 2) float array (exact comparison)."""
    if len(points) == 0:
        return 0
    # One lexsort over both columns beats np.unique(axis=0), which copies to a void view.
    order = np.lexsort((points[:, 1], points[:, 0]))
    s = points[order]
    return int(1 + np.count_nonzero(np.any(s[1:] != s[:-1], axis=1)))
