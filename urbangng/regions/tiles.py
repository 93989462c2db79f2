"""A tile on its worker: read, meshed, trained and rebuilt where it lies (:mod:`urbangng.regions`, rules 3-5)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urbangng._errors import DataError, InputFileError, ParameterError
from urbangng.gng.tiling import nearest_sums, train_tile
from urbangng.loaders.region import read_region
from urbangng.mesh.triangles import doubled_signed_areas
from urbangng.reconstruction import node_pairs, triangle_votes
from urbangng.regions.plan import RegionPlan

if TYPE_CHECKING:
    from urbangng.mesh.triangles import TriangleMesh

__all__ = ["RegionTile", "load_tile", "mesh_shortfall", "seam_sums", "tile_counts", "tile_pieces", "train_region_tile"]

log = logging.getLogger(__name__)


@dataclass
class RegionTile:
    """A tile's points and triangles, held on the worker that read them.

    ``own`` marks the points in the tile's own cells, ``zone`` those of them whose
    nearest node can be a seam node (cells within two halos of a seam),
    ``triangles`` (vertex indices into ``points``) the tile's share of the
    region's mesh: those whose centroid lies in its own cells; ``seconds``
    the time its worker took to read and mesh it; ``unshown`` how many of
    its triangles :func:`mesh_shortfall` could not show to be the whole
    layer's.
    """

    t: int
    points: NDArray[np.float64]
    weights: NDArray[np.float64] | None
    own: NDArray[np.bool_]
    zone: NDArray[np.bool_]
    mass: NDArray[np.float64]
    triangles: NDArray[np.int64]
    seconds: float = 0.0
    unshown: int = 0


def load_tile(plan: RegionPlan, t: int, clip: Any, max_edge: float | None) -> RegionTile:
    """Read and mesh tile ``t`` and its halo (a task on a worker; rules 3 and 4).

    The tile's share of the mesh is checked to be the whole layer's there
    (:func:`mesh_shortfall`); the triangles it cannot show to be are
    counted (``unshown``) and logged.
    """
    import shapely

    from urbangng._support.weights import read_weights
    from urbangng.mesh.layers import centroids, clip_mask
    from urbangng.mesh.triangles import TriangleMesh

    start = time.perf_counter()
    ext, box = plan.window(t)
    try:
        layer = read_region(plan.info, box, columns=[plan.weight] if plan.weight else [])
    except Exception as exc:
        if isinstance(exc, (InputFileError, ParameterError)):
            raise
        raise InputFileError(f"{str(plan.info.path)!r}: tile {t}'s window {box} cannot be read ({exc}); convert "
                             "the source again (urbangng convert)") from None
    geoms = np.asarray(layer.geometry.values)
    present = ~(shapely.is_missing(geoms) | shapely.is_empty(geoms))
    xy = centroids(geoms[present])
    w = None if plan.weight is None else read_weights(layer, plan.weight, rows=present, logger=log)
    read = ext[plan.grid.cells(xy)]
    if not read.any():
        raise DataError(f"tile {t} of {plan.n_tiles} holds no feature of {str(plan.info.path)!r}: use fewer tiles")
    mesh = TriangleMesh.from_points(xy[read], crs=plan.info.crs, weights=None if w is None else w[read],
                                    max_edge=max_edge)
    keep, spacing = clip_mask(mesh, clip)
    own_cells = plan.tile_of_cell == t
    mine = keep & own_cells[plan.grid.cells(mesh.points[mesh.triangles].mean(axis=1))]
    unshown = int(np.count_nonzero(mesh_shortfall(plan, mesh, mesh.triangles[mine], spacing, ext) >= 0))
    if unshown:  # sound but not sharp: such a triangle is the whole layer's unless a point is in its circle
        log.info("tile %d: %d of its %d triangles have a circle that reaches past its halo, so are not shown to be "
                 "the whole layer's", t, unshown, int(mine.sum()))
    at = plan.grid.cells(mesh.points)
    own = plan.tile_of_cell[at] == t
    mass = (np.ones(mesh.n_vertices) if mesh.weights is None else mesh.weights) * plan.mass_factor[at]
    return RegionTile(t, mesh.points, mesh.weights, own, own & plan.polish_cells[at], mass, mesh.triangles[mine],
                      time.perf_counter() - start, unshown)


def mesh_shortfall(plan: RegionPlan, mesh: TriangleMesh, kept: NDArray[np.int64], spacing: NDArray[np.float64] | None,
               meshed: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Per kept triangle, how much wider the ``meshed`` cells would have to be to show it is the whole layer's.

    Each kept triangle's circumcircle must lie inside the meshed cells (then
    no point of the region is in it, and it is a Delaunay triangle of the
    whole layer), and with ``clip="auto"`` so must each corner's circle of
    its local spacing (then its 8th neighbour is the whole layer's, and so is
    the clip). Conversely every triangle the whole layer's mesh keeps there
    is in this one: fewer points keep every empty circle empty and only
    widen the clip. The distance to the cells outside is bounded below by
    the distance transform of the cell centres, less a cell's diagonal.
    Returns the shortfall of each triangle in metres: negative where it is
    shown, infinite for three points on a line.
    """
    from scipy.ndimage import distance_transform_edt

    cell = plan.grid.span / plan.grid.side
    room = distance_transform_edt(np.pad(meshed, 1, constant_values=True), sampling=cell)[1:-1, 1:-1]
    room -= float(np.hypot(*cell))
    p = mesh.points
    a, b, c = p[kept[:, 0]], p[kept[:, 1]], p[kept[:, 2]]
    ab, ac = b - a, c - a
    d = 2 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (ac[:, 1] * (ab ** 2).sum(axis=1) - ab[:, 1] * (ac ** 2).sum(axis=1)) / d
        uy = (ab[:, 0] * (ac ** 2).sum(axis=1) - ac[:, 0] * (ab ** 2).sum(axis=1)) / d
    centre = a + np.column_stack([ux, uy])
    flat = ~np.isfinite(centre).all(axis=1)  # three points on a line: no circle, nothing shown
    centre[flat] = a[flat]
    # A circle whose centre is off the grid (a thin triangle on the region's edge): the part of it on the grid,
    # where the points are, lies in the circle about the nearest point of the grid, of radius sqrt(r^2 - d^2).
    on_grid = np.clip(centre, plan.grid.lo, plan.grid.lo + plan.grid.span)
    r2 = ux * ux + uy * uy - ((centre - on_grid) ** 2).sum(axis=1)
    short = np.where(flat, np.inf, np.sqrt(np.maximum(r2, 0.0)) - room[plan.grid.cells(on_grid)])
    if spacing is not None:  # a triangle is shown only if its three corners are too
        short = np.maximum(short, (spacing - room[plan.grid.cells(p)])[kept].max(axis=1))
    return short


def tile_counts(tile: RegionTile) -> dict[str, float]:
    """What a tile holds: its own and halo points, triangles, node mass, points of positive weight, area, times."""
    drawn = len(tile.points) if tile.weights is None else int(np.count_nonzero(tile.weights > 0))
    return {"points": int(tile.own.sum()), "halo_points": int((~tile.own).sum()), "triangles": len(tile.triangles),
            "mass_own": float(tile.mass[tile.own].sum()), "mass_ext": float(tile.mass.sum()), "drawn": drawn,
            "area_m2": float(np.abs(doubled_signed_areas(tile.points, tile.triangles)).sum() / 2),
            "unshown_triangles": tile.unshown, "read_s": tile.seconds}


def train_region_tile(tile: RegionTile, n_nodes: int, m: int, seed: Any, params: dict[str, Any],
           plan: RegionPlan) -> dict[str, Any]:
    """Tile ``t``'s GNG2D (a task, on the worker that holds it, as soon as it is read): rules 4 and 5."""
    start = time.perf_counter()
    counts = tile_counts(tile)
    k = plan.n_tiles
    # The same nodes per unit of node mass over the halo as over its own cells (rule 4); one tile: M exactly.
    n_train = n_nodes if k == 1 else round(n_nodes * counts["mass_ext"] / max(counts["mass_own"], 1e-300))
    if n_train >= counts["drawn"]:
        raise DataError(f"tile {tile.t} of {k} has {counts['drawn']:,} points of positive weight (its own and its "
                        f"halo's) for {n_train:,} nodes: use fewer tiles, or fewer nodes")
    params = dict(params)
    if params.get("n_iter") not in (None, "auto"):  # a fixed budget, shared by the nodes trained
        params["n_iter"] = max(n_train, round(params["n_iter"] * n_train / m))
    out = train_tile(tile.points, tile.weights, n_train, seed, params, plan.grid, plan.tile_of_cell, tile.t)
    counts.update(nodes=n_nodes, trained=n_train, kept=len(out["nodes"]), train_s=time.perf_counter() - start)
    return {**out, "counts": counts}


def seam_sums(tile: RegionTile, nodes: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`~urbangng.gng.tiling.nearest_sums` over the tile's own points near a seam (rule 7)."""
    zone = tile.zone
    return nearest_sums(tile.points[zone], None if tile.weights is None else tile.weights[zone], nodes)


def tile_pieces(tile: RegionTile, nodes: NDArray[np.float64]) -> dict[str, NDArray[Any]]:
    """Tile ``t``'s share of the reconstruction (rule 5): its triples and their votes, node pairs, node sums, error."""
    from scipy.spatial import cKDTree

    d, assoc = cKDTree(nodes).query(tile.points)
    assoc = assoc.astype(np.int64)
    triples, votes, sources = triangle_votes(assoc[tile.triangles], nodes)
    m = len(nodes)
    w = np.ones(len(assoc)) if tile.weights is None else tile.weights
    return {"triples": triples, "votes": votes, "sources": sources,
            "pairs": node_pairs(assoc, tile.triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)),
            "weight": np.bincount(assoc[tile.own], w[tile.own], m),
            "n_vertices": np.bincount(assoc[tile.own], minlength=m),
            # The error of rule 7, in the same pass: each point's weighted squared distance to its nearest node.
            "error": np.array([w[tile.own].sum(), (w[tile.own] * d[tile.own] ** 2).sum()])}
