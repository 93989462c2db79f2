"""Cells of a study area: Voronoi catchments, square grids, evenly spread points, and ground cut by cells."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from urbangng._support.progress import staged
from urbangng._support.signals import query_on_every_core

if TYPE_CHECKING:

    pass


@dataclass(frozen=True, eq=False)
class Cut:
    """Polygons cut by cells: ``pieces[i]`` is polygon ``geom[i]`` inside cell ``cell[i]`` (sorted by cell)."""

    cell: NDArray[np.int64]
    geom: NDArray[np.int64]
    pieces: NDArray[np.object_]
    n_cells: int

    def split(self, values: NDArray[np.float64], geoms: NDArray[np.object_]) -> NDArray[np.float64]:
        """Each polygon's value shared among the cells by the part of its area in each."""
        with np.errstate(divide="ignore", invalid="ignore"):
            part = np.nan_to_num(shapely.area(self.pieces) / shapely.area(geoms[self.geom]))
        return np.bincount(self.cell, weights=values[self.geom] * part, minlength=self.n_cells)


@staged("cells cut")
def cut_by_cells(cells: NDArray[np.object_], geoms: NDArray[np.object_]) -> Cut:
    """Cut each polygon by the cells it meets (a spatial index finds them)."""
    cell, geom = shapely.STRtree(geoms).query(cells, predicate="intersects")
    return Cut(cell, geom, shapely.intersection(geoms[geom], cells[cell]), len(cells))


def ground_in(cut: Cut, geoms: NDArray[np.object_]) -> NDArray[np.float64]:
    """Area of the ground the polygons cover inside each cell, where they overlap counted once.

    Only the polygons that overlap another are dissolved, cell by cell, so the
    cost stays near linear in the number of polygons.
    """
    a, b = shapely.STRtree(geoms).query(geoms, predicate="intersects")
    pair = a != b
    a, b = a[pair], b[pair]
    overlapping = np.zeros(len(geoms), bool)
    overlapping[a[~shapely.touches(geoms[a], geoms[b])]] = True  # sharing a wall is not overlapping
    plain = ~overlapping[cut.geom]
    ground = np.bincount(cut.cell[plain], weights=shapely.area(cut.pieces[plain]), minlength=cut.n_cells)
    cell, pieces = cut.cell[~plain], cut.pieces[~plain]  # still sorted by cell
    if len(cell):
        starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
        for c, group in zip(cell[starts], np.split(pieces, starts[1:]), strict=True):
            ground[c] += shapely.area(shapely.union_all(group))
    return ground


@staged("catchments")
def voronoi_catchments(nodes: NDArray[np.float64], area: shapely.Geometry) -> NDArray[np.object_]:
    """Each node's Voronoi cell clipped to ``area``, in node order: they tile ``area``.

    The nodes must be distinct (:func:`serve` merges coincident ones).
    """
    cells = shapely.get_parts(
        shapely.voronoi_polygons(shapely.multipoints(nodes), extend_to=area, ordered=True)
    )
    return shapely.intersection(cells, area)


@dataclass(frozen=True, eq=False)
class SquareGrid:
    """Square cells of side ``side`` over an area, clipped to it (empty ones dropped)."""

    origin: tuple[float, float]
    side: float
    shape: tuple[int, int]  # rows, columns of the full grid
    row: NDArray[np.int64]
    col: NDArray[np.int64]
    cells: NDArray[np.object_]

    def locate(self, xy: NDArray[np.float64]) -> NDArray[np.int64]:
        """Index of the kept cell holding each point, -1 outside them."""
        r = np.floor((xy[:, 1] - self.origin[1]) / self.side).astype(np.int64)
        c = np.floor((xy[:, 0] - self.origin[0]) / self.side).astype(np.int64)
        lookup = np.full(self.shape, -1, np.int64)
        lookup[self.row, self.col] = np.arange(len(self.cells))
        ok = (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])
        out = np.full(len(xy), -1, np.int64)
        out[ok] = lookup[r[ok], c[ok]]
        return out

    def queen_neighbours(self) -> dict[int, list[int]]:
        """The kept cells sharing an edge or a corner with each kept cell."""
        lookup = np.full((self.shape[0] + 2, self.shape[1] + 2), -1, np.int64)
        lookup[self.row + 1, self.col + 1] = np.arange(len(self.cells))
        around = np.stack([lookup[self.row + 1 + dr, self.col + 1 + dc]
                           for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc], axis=1)
        return {i: [int(j) for j in a if j >= 0] for i, a in enumerate(around)}


def square_grid(area: shapely.Geometry, *, n_cells: int | None = None, side: float | None = None) -> SquareGrid:
    """A grid of about ``n_cells`` equal squares (or of the given ``side``) over ``area``."""
    lo_x, lo_y, hi_x, hi_y = area.bounds
    if side is None:
        side = float(np.sqrt(area.area / max(n_cells or 1, 1)))
    n_rows = max(int(np.ceil((hi_y - lo_y) / side)), 1)
    n_cols = max(int(np.ceil((hi_x - lo_x) / side)), 1)
    row, col = (a.ravel() for a in np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij"))
    x0, y0 = lo_x + col * side, lo_y + row * side
    cells = shapely.intersection(shapely.box(x0, y0, x0 + side, y0 + side), area)
    keep = ~shapely.is_empty(cells) & (shapely.area(cells) > 0)
    return SquareGrid((lo_x, lo_y), side, (n_rows, n_cols), row[keep], col[keep], cells[keep])


def even_points(
    area: shapely.Geometry, n: int, *, samples_per_point: int = 30, n_iter: int = 30
) -> NDArray[np.float64]:
    """``n`` points spread evenly over ``area``: a centroidal Voronoi tessellation of it.

    Lloyd's algorithm on ``samples_per_point * n`` uniform random points of
    ``area`` (a fixed seed, so the result is reproducible): each point moves
    to the centroid of the samples nearest to it, ``n_iter`` times. Every
    point then serves about the same area, whatever the area's shape.
    """
    rng = np.random.default_rng(0)
    shapely.prepare(area)
    lo_x, lo_y, hi_x, hi_y = area.bounds
    want = samples_per_point * n
    batches, found = [], 0
    while found < want:
        xy = rng.uniform((lo_x, lo_y), (hi_x, hi_y), (2 * (want - found) + 64, 2))
        xy = xy[shapely.contains_xy(area, xy[:, 0], xy[:, 1])]
        batches.append(xy)
        found += len(xy)
    samples = np.concatenate(batches)[:want]
    points = samples[:n].copy()
    for _ in range(n_iter):
        owner = query_on_every_core(cKDTree(points), samples)[1]
        count = np.bincount(owner, minlength=n)
        used = count > 0  # a point no sample is nearest to stays put
        for axis in (0, 1):
            points[used, axis] = np.bincount(owner, weights=samples[:, axis], minlength=n)[used] / count[used]
    return points
