"""How a region is cut into tiles, from its footer and the workers' counts per cell (:mod:`urbangng.regions`, 1-2)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urbangng._errors import ParameterError
from urbangng._support.cluster import TaskRunner
from urbangng.gng.tiling import (
    HALO_SPACINGS,
    MASS_CELL,
    POINTS_PER_TILE,
    Grid,
    TileCells,
    largest_remainders,
)
from urbangng.loaders.conversion import hilbert_index
from urbangng.loaders.region import RegionInfo, read_groups, region_info

__all__ = ["MAX_POINTS_PER_TILE", "NODES_PER_TILE", "PLAN_LEVEL", "RegionPlan", "auto_tiles", "cell_weights",
           "plan_region"]


#: The plan's grid: ``2**PLAN_LEVEL`` cells a side over the region's extent, the conversion's own.
PLAN_LEVEL = 10
_SIDE = 1 << PLAN_LEVEL


#: ``tiles="auto"`` on a region: tiles of at least this many nodes, where there are enough points ...
NODES_PER_TILE = 4_000
#: ... and of at most this many features.
MAX_POINTS_PER_TILE = 4 * POINTS_PER_TILE


def auto_tiles(n_features: int, n_nodes: int) -> int:
    """``tiles="auto"``: one tile per million features, fewer where a tile would get under 4,000 nodes.

    The halo is three node spacings wide whatever the tile, so a tile of few
    nodes trains on many points that are not its own: at 2,000 nodes a tile
    read 66% more points than its own (10M points, 20,000 nodes, 10 tiles),
    at 4,000 a third more. Never more than 4M features a tile, so that a
    worker's memory stays bounded. From four tiles on, a multiple of four,
    so that 1, 2 or 4 workers share them evenly. From the data alone: the
    same tiles, so the same bytes, on any cluster.
    """
    by_memory = math.ceil(n_features / MAX_POINTS_PER_TILE)
    k = max(1, by_memory, min(math.ceil(n_features / POINTS_PER_TILE), n_nodes // NODES_PER_TILE))
    return k if k < 4 else max(4 * math.ceil(by_memory / 4), 4 * (k // 4))


# ------------------------------------------------------------------ the plan
@dataclass(frozen=True)
class RegionPlan(TileCells):
    """How a region is cut, from its footer and the workers' counts: nothing in it grows with the points.

    ``tile_of_cell`` is the tile of each of the grid's cells; ``mass_factor``
    the node mass of a unit of weight in each cell (rule 3: one over the
    square root of its block's weight); ``planned_points`` the features each
    tile owns by the counts (by box centre: a tile's own points are counted
    again on its worker, by centroid).
    """

    info: RegionInfo
    grid: Grid
    tile_of_cell: NDArray[np.int32]
    mass_factor: NDArray[np.float64]
    n_nodes: NDArray[np.int64]
    planned_points: NDArray[np.int64]
    halo_cells: int
    spacing: float
    weight: str | None

    def window(self, t: int) -> tuple[NDArray[np.bool_], tuple[float, float, float, float]]:
        """Tile ``t``'s cells and halo (a mask over the grid) and the box they cover."""
        from scipy.ndimage import binary_dilation

        ext = binary_dilation(self.tile_of_cell == t, np.ones((3, 3), bool), iterations=self.halo_cells)
        rows, cols = np.flatnonzero(ext.any(axis=1)), np.flatnonzero(ext.any(axis=0))
        cell = self.grid.span / self.grid.side
        lo = self.grid.lo + np.array([rows[0], cols[0]]) * cell
        hi = self.grid.lo + np.array([rows[-1] + 1, cols[-1] + 1]) * cell
        return ext, (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


def cell_weights(info: RegionInfo, groups: list[int], grid: Grid,
                 weight: str | None) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
    """A worker's count (a task): the occupied cells of its row groups' box centres, their weight and features."""
    table = read_groups(info, groups, [info.bbox_column] + ([weight] if weight else []))
    box = table[info.bbox_column].combine_chunks()
    x0, y0, x1, y1 = (box.field(name).to_numpy() for name in ("xmin", "ymin", "xmax", "ymax"))
    i, j = grid.cells(np.column_stack([(x0 + x1) / 2, (y0 + y1) / 2]))
    w = np.ones(len(i)) if not weight else np.nan_to_num(table[weight].to_numpy(zero_copy_only=False)
                                                         .astype(np.float64), nan=0.0)
    cells, inverse = np.unique(i * _SIDE + j, return_inverse=True)
    return cells, np.bincount(inverse, w), np.bincount(inverse)


def plan_region(region: str | RegionInfo, n_nodes: int, tiles: int, runner: TaskRunner, *,
                weight: str | None = None) -> RegionPlan:
    """Cut ``region`` into ``tiles`` tiles (rules 1-4) from its footer and the workers' counts per cell."""
    info = region if isinstance(region, RegionInfo) else region_info(region)
    lo = np.array(info.bounds[:2], np.float64)
    span = np.maximum(np.array(info.bounds[2:]) - lo, 1e-9 * max(1.0, float(np.abs(lo).max())))
    full = np.flatnonzero(info.groups[:, 0] > 0)
    runs = [list(map(int, run)) for run in np.array_split(full, min(len(full), max(2 * tiles, 8))) if len(run)]
    shared = runner.share(info)
    grid = Grid(lo, span, PLAN_LEVEL)
    counted = runner.map(cell_weights, [(shared, run, grid, weight) for run in runs])
    cell_w = np.zeros(_SIDE * _SIDE)
    cell_n = np.zeros(_SIDE * _SIDE, np.int64)
    for cells, w, n in counted:  # in the order of the row groups: the same sums whatever ran where
        cell_w[cells] += w
        cell_n[cells] += n
    cell_w, cell_n = cell_w.reshape(_SIDE, _SIDE), cell_n.reshape(_SIDE, _SIDE)
    cell = float((span / grid.side).max())
    occupied = np.count_nonzero(_blocks(cell_n, 4)) * 16 * float(np.prod(span / grid.side))
    spacing = math.sqrt(occupied / n_nodes)
    halo_cells = max(1, math.ceil(HALO_SPACINGS * spacing / cell))
    b = max(1, round(MASS_CELL * spacing / cell))
    block_w = np.repeat(np.repeat(_blocks(cell_w, b), b, axis=0), b, axis=1)[:_SIDE, :_SIDE]
    with np.errstate(divide="ignore"):
        mass_factor = np.where(block_w > 0, 1 / np.sqrt(block_w), 0.0)
    i, j = np.meshgrid(np.arange(_SIDE), np.arange(_SIDE), indexing="ij")
    keys = hilbert_index(i.ravel(), j.ravel(), PLAN_LEVEL)
    order = np.argsort(keys, kind="stable")
    counts = cell_n.ravel()[order].cumsum()
    n = int(counts[-1])
    if tiles > np.count_nonzero(cell_n):
        raise ParameterError(f"tiles={tiles} is more than the {np.count_nonzero(cell_n):,} occupied cells of "
                             f"{str(info.path)!r}: use fewer tiles")
    # Each cut at the first cell past an equal share of the features: a cell is never split.
    cut_at = np.searchsorted(counts, np.arange(1, tiles) * n / tiles, "right")
    tile_sorted = np.zeros(len(keys), np.int32)
    np.add.at(tile_sorted, cut_at[cut_at < len(keys)], 1)
    tile_of_cell = np.empty(len(keys), np.int32)
    tile_of_cell[order] = np.cumsum(tile_sorted)
    tile_of_cell = tile_of_cell.reshape(_SIDE, _SIDE)
    planned = np.bincount(tile_of_cell.ravel(), cell_n.ravel(), tiles).astype(np.int64)
    if planned.min() == 0:
        raise ParameterError(f"tiles={tiles} leaves a tile without features (a few cells hold most of the {n:,}): "
                             "use fewer tiles")
    own_mass = np.bincount(tile_of_cell.ravel(), (cell_w * mass_factor).ravel(), tiles)
    shares = own_mass if own_mass.sum() > 0 else planned.astype(np.float64)
    counts_t = largest_remainders(n_nodes, shares)
    if counts_t.min() < 3:
        t = int(np.argmin(counts_t))
        raise ParameterError(f"tiles={tiles}: tile {t} would get {counts_t[t]} of the {n_nodes:,} nodes, and a "
                             "tile trains at least 3: use fewer tiles, or more nodes")
    return RegionPlan(info, grid, tile_of_cell, mass_factor, counts_t, planned, halo_cells,
                      spacing, weight)


def _blocks(a: NDArray[Any], b: int) -> NDArray[Any]:
    """The sums of ``a`` over blocks of ``b x b`` cells (the last blocks padded)."""
    pad = (-len(a)) % b
    a = np.pad(a, ((0, pad), (0, pad)))
    k = len(a) // b
    return a.reshape(k, b, k, b).sum(axis=(1, 3))
