"""Getis-Ord Gi* over a square grid of the study area: where the hot points are significant, and the grid's limits.

The statistic and its false-discovery-rate correction are esda's; this module
chooses the grid, checks its size and draws the permutations from the run's seed.
"""

from __future__ import annotations

import logging
import warnings
from typing import Any

import numpy as np
import shapely

from urbangng._errors import ParameterError, missing_extra
from urbangng.domains._catchments import Service
from urbangng.domains._cells import square_grid

__all__ = ["GI_ALPHA", "GI_MAX_CELLS", "GI_MAX_PERMUTATIONS", "check_gi_cells", "gi_available", "gi_seed",
           "gi_star_grid", "inside_study_area"]

log = logging.getLogger(__name__)

#: Significance of a Gi* hot cluster, after the false discovery rate correction.
GI_ALPHA = 0.05


#: Most grid cells Gi* may work on (a small ``gi_cell_m`` over a city would exhaust memory).
GI_MAX_CELLS = 250_000


#: Most Gi* permutations: pseudo p-values then resolve to 1e-5, far finer than
#: any false-discovery-rate threshold needs (999 is usual). esda draws 4-14
#: million cell permutations a second (measured), so the default grid's 2,500
#: cells take 20-60 s at the cap; its table of draws takes about 256 bytes per
#: permutation (:data:`urbangng._support.resources.GI_BYTES_PER_PERMUTATION`).
GI_MAX_PERMUTATIONS = 100_000


def check_gi_cells(bounds: Any, cell_m: float) -> None:
    """Refuse a Gi* cell side that makes more than :data:`GI_MAX_CELLS` cells over the bounds."""
    lo_x, lo_y, hi_x, hi_y = (float(b) for b in bounds)
    if (hi_x - lo_x) * (hi_y - lo_y) / cell_m**2 > GI_MAX_CELLS:
        smallest = np.sqrt((hi_x - lo_x) * (hi_y - lo_y) / GI_MAX_CELLS)
        raise ParameterError(f"gi_cell_m={cell_m!r} makes more than {GI_MAX_CELLS:,} Gi* cells over the study "
                             f"area: give at least {np.ceil(smallest):.0f} m")


def gi_available(gi_star: bool | None) -> bool:
    if gi_star is False:
        return False
    try:
        import esda  # noqa: F401
        import libpysal  # noqa: F401
    except ImportError:
        if gi_star:
            raise missing_extra("gi_star=True", "stats", "esda and libpysal") from None
        log.info("Gi* validation skipped: esda is not installed (pip install 'urbangng[stats]')")
        return False
    return True


def gi_seed(random_state: Any) -> int | None:
    """An integer seed for esda's permutations, from the same ``random_state``."""
    if random_state is None:
        return None
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(2**31 - 1))
    return int(np.random.SeedSequence(int(random_state)).generate_state(1)[0] % (2**31 - 1))


def inside_study_area(s: Service) -> np.ndarray:
    """Where each hot point is shown: its node, or the nearest centroid of a feature it serves.

    The latter for a node that training left outside the study area (in a
    gap between districts); one that serves none goes to the nearest point of
    its area.
    """
    xy = s.nodes.copy()
    out = np.flatnonzero(~shapely.intersects_xy(s.area, xy[:, 0], xy[:, 1]))
    for i in out:
        mine = np.flatnonzero(s.node == i)
        mine = mine[shapely.intersects_xy(s.area, s.centroids[mine, 0], s.centroids[mine, 1])]
        if len(mine):
            xy[i] = s.centroids[mine[np.argmin(np.hypot(*(s.centroids[mine] - xy[i]).T))]]
        else:
            target = s.cells[i] if not shapely.is_empty(s.cells[i]) else s.area
            xy[i] = shapely.get_coordinates(shapely.shortest_line(target, shapely.Point(xy[i])))[0]
    if len(out):
        log.info("%d hot point(s) trained outside the study area (between districts) are shown at the nearest "
                 "feature they serve", len(out))
    return xy


def gi_star_grid(s: Service, xy: np.ndarray, cell_m: float | None, permutations: int, random_state: Any):
    """Gi* of the value summed over square cells; the cells, the values at the points ``xy``, the metrics."""
    import geopandas as gpd
    from esda import fdr
    from esda.getisord import G_Local
    from libpysal.weights import W

    k = len(s.nodes)
    if cell_m is None:
        grid = square_grid(s.area, n_cells=int(np.clip(25 * k, 100, 2500)))
    else:
        check_gi_cells(s.area.bounds, cell_m)  # checked before training too; the area's own bounds here
        grid = square_grid(s.area, side=cell_m)
    n = len(grid.cells)
    cell = grid.locate(s.centroids)
    inside = cell >= 0  # a centroid can fall just outside the area (an L-shaped footprint's)
    y = np.bincount(cell[inside], weights=s.values[inside], minlength=n)
    z, p = np.zeros(n), np.ones(n)
    if n >= 3 and y.std() > 0:
        w = W(grid.queen_neighbours(), silence_warnings=True)
        with warnings.catch_warnings():
            # esda 2.x warns that its permutation p-values will turn two-sided in 3.0; we double the
            # directed ones ourselves (and require esda < 3).
            warnings.simplefilter("ignore", DeprecationWarning)
            g = G_Local(y, w, transform="B", star=True, permutations=permutations, seed=gi_seed(random_state),
                        n_jobs=1, keep_simulations=False)
        z = np.nan_to_num(np.asarray(g.Zs, dtype=np.float64))
        p = np.minimum(2 * np.asarray(g.p_sim if permutations else g.p_norm, dtype=np.float64), 1.0)
    threshold = float(fdr(p, GI_ALPHA))
    hot = (z > 0) & (p <= threshold)
    cells = gpd.GeoDataFrame({"cell_id": np.arange(n), "weight": y, "gi_z": z, "gi_p": p, "gi_hot": hot},
                             geometry=grid.cells, crs=s.layer.crs)
    at = grid.locate(xy)
    lost = np.flatnonzero(at < 0)  # on the area's very edge, outside every kept cell: the nearest cell's
    if len(lost):
        at[lost] = shapely.STRtree(grid.cells).query_nearest(shapely.points(xy[lost]), all_matches=False)[1]
    at_points = {"gi_z": z[at], "gi_p": p[at], "gi_hot": hot[at]}
    metrics = {"gi_cell_m": float(grid.side), "gi_cells": n, "gi_permutations": int(permutations),
               "gi_hot_cells": int(hot.sum()), "gi_fdr_p": threshold}
    return cells, at_points, metrics
