"""How good a simplification is: error, shape, density and validity, in numbers.

Every measure compares an *original* mesh with a *simplified* one (any mesh
over fewer points: GNG2D's, or a competitor's in the benchmarks).
:func:`evaluate` computes them all for a :class:`~urbangng.Simplification`,
:func:`evaluate_meshes` for any pair; the single measures are functions of
their own. Distances are in metres and areas in m², in the meshes' CRS.

- **Quantization error**: mean squared distance from each original vertex to
  its nearest node (KD-tree), and its square root (RMS).
- **Shape**: the *covered region* of a mesh is the union of its triangles.
  Area IoU (intersection over union) and the symmetric Hausdorff distance
  between the two covered regions; connected components and holes of each.
- **Density fidelity**: whether nodes are denser where the original vertices
  (or weights) are, from counts on a grid of cells (see
  :func:`density_fidelity`).
- **Validity**: degenerate triangles, the overlapping area as a fraction of the
  covered area, and inverted (folded) triangles.

The figures are the plain computation's to the bit (``tests/test_metrics.py``
compares them), and none is estimated from a random sample; only the way to
them is shorter. The KD-tree query runs on every core, in a thread beside the
covered regions. Of the Hausdorff samples, GEOS sees only those that a grid of
cells proven inside the other region cannot place there, and measures the
distance of only those that a KD-tree bound leaves as candidates for the
farthest. The density cells are counted with ``bincount`` over the grid, not
sorted out with ``np.unique``. At a million vertices most of the time of
:func:`evaluate` goes to the two covered regions
(:meth:`TriangleMesh.region <urbangng.TriangleMesh.region>`), which
:mod:`urbangng.mesh.triangles` computes (``benchmarks/bench_evaluate.py``).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any, Protocol

import numpy as np
import shapely
from numba import njit
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.stats import spearmanr

from urbangng._errors import CRSError, DataError
from urbangng._support.points import as_points, as_weights
from urbangng._support.signals import query_on_every_core
from urbangng._support.validation import check_integer
from urbangng.mesh.triangles import TriangleMesh, non_degenerate

__all__ = [
    "area_iou",
    "covered_region",
    "density_fidelity",
    "evaluate",
    "evaluate_meshes",
    "hausdorff_distance",
    "overlap_fraction",
    "quantization_error",
    "topology",
]

#: Cells of :func:`density_fidelity` hold this many nodes on average.
NODES_PER_CELL = 16

#: The Hausdorff distance's grid of cells proven inside a region (see
#: :func:`_interior_cells`): about this many of the mesh's triangles per cell,
#: and at most ``GRID_CELLS`` cells along the region's longer side. Only speed
#: depends on them, never a figure.
TRIANGLES_PER_CELL = 16
GRID_CELLS = 128

#: Up to this many samples outside a region, GEOS measures each one's distance
#: to it; above, only those a KD-tree bound leaves (see :func:`_farthest`).
EXACT_DISTANCES = 256


# ------------------------------------------------------------------ measures
def quantization_error(points: ArrayLike, nodes: ArrayLike, weights: ArrayLike | None = None) -> float:
    """Mean squared distance (m²) from each point to its nearest node.

    With ``weights``, the weighted mean: the error GNG2D minimises when its
    signals are drawn in proportion to the weights. Take the square root for
    the RMS distance in metres.
    """
    pts = as_points(points, min_points=1)
    node_xy = as_points(nodes, min_points=1)
    w = as_weights(weights, len(pts))
    return float(np.average(_squared_nearest(pts, node_xy), weights=w))


def covered_region(mesh: TriangleMesh) -> shapely.Geometry:
    """The region the mesh's triangles cover: one (Multi)Polygon, holes included.

    The mesh's own :meth:`TriangleMesh.region <urbangng.TriangleMesh.region>`
    (computed once per mesh), as a function for the measures below.
    """
    return mesh.region()


def overlap_fraction(mesh: TriangleMesh) -> float:
    """Area covered more than once, as a fraction of the covered area.

    Precisely ``(sum of triangle areas - covered area) / covered area``: a
    point under ``k`` triangles counts ``k - 1`` times. Zero for a valid planar
    mesh (every Delaunay mesh); positive where triangles fold over each other.
    """
    area = mesh.region().area
    return mesh.overlap_area / area if area > 0 else 0.0


def area_iou(a: shapely.Geometry, b: shapely.Geometry) -> float:
    """Area of the intersection of two regions over the area of their union."""
    intersection, union = _shared_areas(a, b)
    return intersection / union if union > 0 else 0.0


def _shared_areas(a: shapely.Geometry, b: shapely.Geometry) -> tuple[float, float]:
    """The areas of the intersection and of the union of two regions."""
    return float(shapely.intersection(a, b).area), float(shapely.union(a, b).area)


def hausdorff_distance(a: TriangleMesh, b: TriangleMesh) -> float:
    """Symmetric Hausdorff distance (m) between the regions two meshes cover.

    The farthest any point of one region lies from the other region (zero for
    points inside it), in either direction. It is taken over each mesh's
    vertices, edge midpoints and triangle centroids, with exact distances to
    the other region; it can fall short of the true value by at most half the
    longest triangle edge. Unlike a distance between outlines, a hole filled in
    one region counts only as far as its filling reaches from the other region.
    """
    _check_pair(a, b)
    return _hausdorff(a, b, covered_region(a), covered_region(b))


def topology(region: shapely.Geometry) -> tuple[int, int]:
    """Connected components and holes of a region, as ``(components, holes)``."""
    parts = shapely.get_parts(region)
    parts = parts[~shapely.is_empty(parts)]
    return int(len(parts)), int(shapely.get_num_interior_rings(parts).sum())


def density_fidelity(
    original: TriangleMesh, nodes: ArrayLike, *, nodes_per_cell: int = NODES_PER_CELL
) -> dict[str, float]:
    """Whether nodes are denser where the original vertices are.

    The original mesh's bounding box is cut into square cells of side
    ``sqrt(covered area * nodes_per_cell / M)``, so that a cell holds
    ``nodes_per_cell`` nodes on average. In each cell that holds a vertex or a
    node, count the nodes and sum the vertex weights (the vertices when the
    mesh is unweighted). Returns:

    ``density_spearman``
        Spearman rank correlation between the two per cell: 1 when more
        vertex weight always means more nodes.
    ``density_exponent``
        Least-squares slope of log(nodes) on log(weight) over the cells with
        both: node density grows as weight density to this power. A
        quantizer that minimises mean squared error in 2-D tends to 1/2 (node
        density proportional to the square root of point density), a uniform
        grid to 0.
    ``density_cells``
        The number of cells used.
    """
    node_xy = as_points(nodes, min_points=1)
    check_integer("nodes_per_cell", nodes_per_cell, low=1)
    covered = original.region().area
    if not covered > 0:
        raise DataError("the original mesh's triangles cover no area: there is no density to compare")
    side = np.sqrt(covered * nodes_per_cell / len(node_xy))
    # One grid for both: nodes can sit just outside the vertices' bounding box.
    (lo_v, hi_v), (lo_n, hi_n) = _bounds(original.points), _bounds(node_xy)
    origin, top = np.minimum(lo_v, lo_n), np.maximum(hi_v, hi_n)
    n_cols, n_rows = (np.floor((top - origin) / side)).astype(np.int64) + 1
    w = original.weights if original.weights is not None else np.ones(original.n_vertices)
    v_cell = _cell_keys(original.points, origin, side, n_rows)
    n_cell = _cell_keys(node_xy, origin, side, n_rows)
    weight, count = _cell_sums(v_cell, n_cell, w, int(n_cols * n_rows))
    rho = spearmanr(weight, count).statistic if len(weight) > 2 else np.nan
    both = (weight > 0) & (count > 0)
    exponent = np.nan
    if both.sum() > 2 and np.ptp(np.log(weight[both])) > 0:
        exponent = float(np.polyfit(np.log(weight[both]), np.log(count[both]), 1)[0])
    return {"density_spearman": float(rho), "density_exponent": exponent, "density_cells": int(len(weight))}


# --------------------------------------------------------------- everything
class Simplified(Protocol):
    """What :func:`evaluate` reads of a simplification (a :class:`urbangng.Simplification`), duck-typed."""

    original: TriangleMesh
    simplified: TriangleMesh
    nodes: NDArray[np.float64]
    inverted: NDArray[np.bool_] | None
    n_isolated: int


#: The attributes :func:`evaluate` needs.
SIMPLIFICATION_PARTS = ("original", "simplified", "nodes", "inverted", "n_isolated")


def evaluate(simplification: Simplified) -> dict[str, Any]:
    """Every quality measure of a GNG2D simplification, as a flat dict.

    See :func:`evaluate_meshes` for the keys; ``n_isolated`` is added.

    Examples
    --------
    >>> import numpy as np
    >>> from urbangng import TriangleMesh, simplify
    >>> from urbangng.metrics import evaluate
    >>> pts = np.random.default_rng(0).random((2000, 2)) * 1000
    >>> result = simplify(TriangleMesh.from_points(pts, crs=32633), 100, random_state=0)
    >>> report = evaluate(result)
    >>> 0.8 < report["area_iou"] <= 1.0  # the paper's reconstruction; reconstruction="planar" gives 0.996
    True
    """
    if not all(hasattr(simplification, name) for name in SIMPLIFICATION_PARTS):
        raise DataError(
            f"evaluate needs a Simplification (from urbangng.simplification), got {type(simplification).__name__}; "
            "for two meshes use evaluate_meshes(original, simplified)"
        )
    report = evaluate_meshes(
        simplification.original,
        simplification.simplified,
        nodes=simplification.nodes,  # not the outline vertices of reconstruction="constrained"
        inverted=simplification.inverted,
    )
    report["n_isolated"] = simplification.n_isolated
    return report


def evaluate_meshes(
    original: TriangleMesh,
    simplified: TriangleMesh,
    *,
    nodes: ArrayLike | None = None,
    inverted: ArrayLike | None = None,
) -> dict[str, Any]:
    """Every quality measure of ``simplified`` against ``original``.

    Parameters
    ----------
    original, simplified : TriangleMesh
        The two meshes, in the same CRS.
    nodes : array-like of shape (M, 2), optional
        The points the quantization error is measured to (default: the
        simplified mesh's vertices).
    inverted : array-like of bool, optional
        Per simplified triangle, whether the simplification turned it over
        (see :attr:`urbangng.Reconstruction.inverted`); ``n_inverted`` is None
        when not given, since a mesh alone cannot tell.

    Returns
    -------
    dict
        ``n_vertices``, ``n_nodes``, ``n_triangles``; ``quantization_mse_m2``,
        ``quantization_rms_m`` (per vertex) and, for a weighted original,
        ``quantization_rms_weighted_m``; ``area_original_m2``,
        ``area_simplified_m2``, ``area_iou``, ``area_bridged_m2`` (covered by
        the simplified mesh only: gaps it bridges), ``area_missed_m2``
        (covered by the original only: false holes), ``hausdorff_m``;
        ``components_original``, ``components_simplified``,
        ``holes_original``, ``holes_simplified``; ``density_spearman``,
        ``density_exponent``, ``density_cells``; ``n_degenerate``,
        ``overlap_fraction``, ``n_inverted``.

    Raises
    ------
    DataError
        A mesh without triangles, or meshes that do not overlap at all.
    CRSError
        Meshes in different CRSs.
    """
    _check_meshes(original, simplified)
    node_xy = simplified.points if nodes is None else as_points(nodes, min_points=1)
    flags = None
    if inverted is not None:
        # Checked before the measures: a wrong length should not cost seconds of work first.
        flags = np.asarray(inverted, dtype=bool)
        if flags.shape != (simplified.n_triangles,):
            raise DataError(
                f"inverted has {flags.size} flags for {simplified.n_triangles} triangles; "
                "pass one flag per simplified triangle"
            )
    with ThreadPoolExecutor(max_workers=2) as pool:
        # The KD-tree query and GEOS's union of the simplified triangles release the GIL, so they
        # run beside the original's region, the longest piece at a million vertices. The two regions
        # take turns all the same where the mesh's cache holds one lock for every mesh (Python 3.11's
        # functools.cached_property does).
        nearest = pool.submit(_squared_nearest, original.points, node_xy)
        # One mesh given twice is not built twice at once.
        simplified_region = pool.submit(simplified.region) if simplified is not original else None
        region_o = original.region()
        region_s = region_o if simplified_region is None else simplified_region.result()
        _check_regions(original, simplified, region_o, region_s)
        hausdorff = _hausdorff(original, simplified, region_o, region_s)
        density = density_fidelity(original, node_xy)
        d2 = nearest.result()  # one query serves the plain and the weighted error
    mse = float(np.average(d2))
    report: dict[str, Any] = {
        "n_vertices": original.n_vertices,
        "n_nodes": len(node_xy),
        "n_triangles": simplified.n_triangles,
        "quantization_mse_m2": mse,
        "quantization_rms_m": float(np.sqrt(mse)),
    }
    if original.weights is not None:
        report["quantization_rms_weighted_m"] = float(np.sqrt(np.average(d2, weights=original.weights)))
    report["area_original_m2"] = float(region_o.area)
    report["area_simplified_m2"] = float(region_s.area)
    shared, union = _shared_areas(region_o, region_s)
    report["area_iou"] = shared / union if union > 0 else 0.0
    # Where the two disagree: ground the simplified mesh covers outside the original (a corridor,
    # hole or bay it bridges) and ground of the original it leaves out (a false hole).
    report["area_bridged_m2"] = max(float(region_s.area) - shared, 0.0)
    report["area_missed_m2"] = max(float(region_o.area) - shared, 0.0)
    report["hausdorff_m"] = hausdorff
    report["components_original"], report["holes_original"] = topology(region_o)
    report["components_simplified"], report["holes_simplified"] = topology(region_s)
    report.update(density)
    report["n_degenerate"] = int((~non_degenerate(simplified.points, simplified.triangles)).sum())
    report["overlap_fraction"] = overlap_fraction(simplified)
    report["n_inverted"] = None if flags is None else int(flags.sum())
    return report


# ----------------------------------------------------------------- internals
def _check_pair(original: Any, simplified: Any) -> None:
    _check_meshes(original, simplified)
    _check_regions(original, simplified, original.region(), simplified.region())


def _check_meshes(original: Any, simplified: Any) -> None:
    """The checks that need no covered region: types, triangles, CRSs."""
    for name, mesh in (("original", original), ("simplified", simplified)):
        if not isinstance(mesh, TriangleMesh):
            raise DataError(f"the {name} mesh must be a TriangleMesh, got {type(mesh).__name__}")
        if mesh.n_triangles == 0:
            raise DataError(f"the {name} mesh has no triangles: there is no covered region to compare")
    if original.crs != simplified.crs:
        raise CRSError(
            f"the meshes are in different CRSs ({original.crs.to_string()} and "
            f"{simplified.crs.to_string()}); build both in one CRS"
        )


def _check_regions(
    original: TriangleMesh, simplified: TriangleMesh, region_o: shapely.Geometry, region_s: shapely.Geometry
) -> None:
    """The checks on the covered regions: each covers an area, and the meshes overlap."""
    for name, region in (("original", region_o), ("simplified", region_s)):
        if not region.area > 0:
            raise DataError(
                f"the {name} mesh's triangles cover no area (every one is degenerate): there is no region "
                "to compare"
            )
    (lo_a, hi_a), (lo_b, hi_b) = _bounds(original.points), _bounds(simplified.points)
    if (hi_a < lo_b).any() or (hi_b < lo_a).any():
        raise DataError(
            "the meshes do not overlap at all: the simplified mesh must be of the same place as the original"
        )


def _bounds(xy: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Smallest and largest x and y: column by column, several times faster than ``min(axis=0)`` on (N, 2)."""
    x, y = xy[:, 0], xy[:, 1]
    return np.array([x.min(), y.min()]), np.array([x.max(), y.max()])


def _squared_nearest(points: NDArray[np.float64], nodes: NDArray[np.float64]) -> NDArray[np.float64]:
    """Squared distance from each point to its nearest node."""
    # Each point's query is independent, so every core gives the same answer sooner.
    dist, _ = query_on_every_core(cKDTree(nodes), points)
    return dist * dist


def _hausdorff(a: TriangleMesh, b: TriangleMesh, region_a: shapely.Geometry, region_b: shapely.Geometry) -> float:
    return max(_directed_hausdorff(a, region_b), _directed_hausdorff(b, region_a))


def _directed_hausdorff(mesh: TriangleMesh, region: shapely.Geometry) -> float:
    """Farthest any vertex, edge midpoint or triangle centroid of ``mesh`` lies from ``region``.

    Only the samples a grid cannot place inside ``region`` (:func:`_unsure_samples`)
    reach GEOS; the others are inside, at distance zero, and GEOS would say so too.
    So the result is the one of testing every sample, at a fraction of the cost:
    at a million vertices the samples are six million, the unsure ones a few thousand.
    """
    samples = _unsure_samples(mesh, region)
    if len(samples) == 0:
        return 0.0
    shapely.prepare(region)
    outside = ~shapely.contains_xy(region, samples[:, 0], samples[:, 1])
    if not outside.any():
        return 0.0
    return _farthest(samples[outside], region)


def _farthest(xy: NDArray[np.float64], region: shapely.Geometry) -> float:
    """The largest GEOS distance from points outside ``region`` to it, measured for few of the points.

    GEOS measures a point's distance against every segment of the region's
    outline: a quarter of a million points outside a region of 600 vertices
    took 2.7 s. So the outline is first cut into pieces of at most ``h`` and
    a KD-tree gives each point's distance ``k`` to the nearest piece end.
    The true distance ``d`` of a point outside lies between ``k - h/2`` and
    ``k``, so only the points with ``k`` within ``h/2`` of the largest ``k``
    can be the farthest; GEOS measures those, and their largest distance is
    the largest of all.
    """
    outline = shapely.boundary(region) if len(xy) > EXACT_DISTANCES else None
    if outline is None or outline.is_empty:
        return float(shapely.distance(shapely.points(xy), region).max())
    scale = float(np.abs(region.bounds).max())
    # A piece length far above the rounding of the coordinates, so that 2% of it covers that rounding.
    h = max(outline.length / 65536, 1e4 * float(np.spacing(scale)))
    ends = shapely.get_coordinates(shapely.segmentize(outline, h))
    k, _ = query_on_every_core(cKDTree(ends), xy)
    near_farthest = k >= k.max() - 0.51 * h
    return float(shapely.distance(shapely.points(xy[near_farthest]), region).max())


def _unsure_samples(mesh: TriangleMesh, region: shapely.Geometry) -> NDArray[np.float64]:
    """The vertices, edge midpoints and centroids of ``mesh``'s triangles that may lie outside ``region``.

    Each triangle gives its three vertices, its three edge midpoints and its
    centroid (a vertex or an edge shared by several triangles comes out several
    times, which changes no maximum). A triangle is left out whole when the
    cells of :func:`_interior_cells` its vertices fall in, and the cells
    between them (at most two by two), are all interior: the triangle lies in
    its vertices' bounding box, so in those cells, and so does every sample of
    it. Of the other triangles, each sample that falls in an interior cell is
    left out. For most triangles only their vertices' cells are read, not
    their coordinates: the pass over the two million triangles of a million
    vertices takes about a tenth of a second.
    """
    origin, inv_side, interior = _interior_cells(region, mesh.n_triangles)
    cell = _vertex_cells(mesh.points, origin[0], origin[1], inv_side, interior.shape[0], interior.shape[1])
    return _samples_outside_cells(mesh.points, mesh.triangles, cell, origin[0], origin[1], inv_side, interior)


def _interior_cells(region: shapely.Geometry, n_triangles: int) -> tuple[NDArray[np.float64], float, NDArray[np.bool_]]:
    """A grid of square cells over ``region``'s bounds, and which cells lie in its interior.

    Returns the grid's origin, the inverse of the cell side and an (nx, ny)
    array, True for a cell whose square, grown by a margin far above the
    rounding of computing a point's cell, lies inside the region without
    touching its boundary (``contains_properly``). Any point that falls in
    such a cell is inside the region. About :data:`TRIANGLES_PER_CELL`
    triangles per cell, at least 8 and at most :data:`GRID_CELLS` cells along
    the longer side: one box test per cell is then cheap beside the samples
    it saves (on bench_evaluate.py's million vertices, 16,000 box tests in a
    few hundredths of a second leave about 3,000 of the 14 million samples,
    seven per triangle, to GEOS).
    """
    x0, y0, x1, y1 = region.bounds
    n = int(np.clip(np.sqrt(n_triangles / TRIANGLES_PER_CELL), 8, GRID_CELLS))
    side = max(x1 - x0, y1 - y0) / n
    nx = max(1, int(np.ceil((x1 - x0) / side)))
    ny = max(1, int(np.ceil((y1 - y0) / side)))
    # A point's cell comes from (x - x0) / side, rounded twice; the margin covers that many times over.
    margin = 1e-3 * side + 16 * float(np.spacing(max(abs(x0), abs(y0), abs(x1), abs(y1))))
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    lo_x, lo_y = x0 + i.ravel() * side, y0 + j.ravel() * side
    boxes = shapely.box(lo_x - margin, lo_y - margin, lo_x + side + margin, lo_y + side + margin)
    shapely.prepare(region)
    interior = shapely.contains_properly(region, boxes).reshape(nx, ny)
    return np.array([x0, y0]), 1.0 / side, interior


@njit(cache=True, nogil=True, inline="always")
def _cell_of(x: float, y: float, x0: float, y0: float, inv_side: float, nx: int, ny: int) -> int:
    """The cell (row-major index) of the grid that holds (x, y), or -1 off the grid."""
    fi = (x - x0) * inv_side
    fj = (y - y0) * inv_side
    # Compared as floats first, so a point far off the grid cannot overflow the cast.
    if fi >= 0.0 and fj >= 0.0 and fi < nx and fj < ny:
        return int(fi) * ny + int(fj)
    return -1


@njit(cache=True, nogil=True)
def _vertex_cells(
    points: NDArray[np.float64], x0: float, y0: float, inv_side: float, nx: int, ny: int
) -> NDArray[np.int64]:
    cell = np.empty(len(points), np.int64)
    for v in range(len(points)):
        cell[v] = _cell_of(points[v, 0], points[v, 1], x0, y0, inv_side, nx, ny)
    return cell


@njit(cache=True, nogil=True, inline="always")
def _inside_cells(ca: int, cb: int, cc: int, interior: NDArray[np.bool_]) -> bool:
    """Whether the cells of a triangle's vertices, and those between them, are all interior (at most 2 x 2)."""
    if ca < 0 or cb < 0 or cc < 0:
        return False
    ny = interior.shape[1]
    if ca == cb and cb == cc:  # most triangles: no division
        return interior[ca // ny, ca % ny]
    ia, ib, ic = ca // ny, cb // ny, cc // ny
    ja, jb, jc = ca % ny, cb % ny, cc % ny
    i0, i1 = min(ia, min(ib, ic)), max(ia, max(ib, ic))
    j0, j1 = min(ja, min(jb, jc)), max(ja, max(jb, jc))
    if i1 - i0 > 1 or j1 - j0 > 1:
        return False
    return interior[i0, j0] and interior[i1, j0] and interior[i0, j1] and interior[i1, j1]


@njit(cache=True, nogil=True, inline="always")
def _sample(
    k: int, ax: float, ay: float, bx: float, by: float, cx: float, cy: float
) -> tuple[float, float]:
    """Sample ``k`` of a triangle: 0-2 its vertices, 3-5 its edge midpoints, 6 its centroid.

    The same floating-point operations as NumPy's ``0.5 * (p + q)`` and
    ``points[tri].mean(axis=1)``, so the samples are the plain formulas' to the bit.
    """
    if k == 0:
        return ax, ay
    if k == 1:
        return bx, by
    if k == 2:
        return cx, cy
    if k == 3:
        return 0.5 * (ax + bx), 0.5 * (ay + by)
    if k == 4:
        return 0.5 * (bx + cx), 0.5 * (by + cy)
    if k == 5:
        return 0.5 * (cx + ax), 0.5 * (cy + ay)
    return (ax + bx + cx) / 3.0, (ay + by + cy) / 3.0


@njit(cache=True, nogil=True)
def _samples_outside_cells(
    points: NDArray[np.float64],
    triangles: NDArray[np.int64],
    cell: NDArray[np.int64],
    x0: float,
    y0: float,
    inv_side: float,
    interior: NDArray[np.bool_],
) -> NDArray[np.float64]:
    nx, ny = interior.shape
    # First pass: the triangles left to test, and per triangle a bit per sample; second pass: those samples.
    keep = np.zeros(len(triangles), np.uint8)
    total = 0
    for t in range(len(triangles)):
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        if _inside_cells(cell[a], cell[b], cell[c], interior):
            continue
        ax, ay, bx, by, cx, cy = points[a, 0], points[a, 1], points[b, 0], points[b, 1], points[c, 0], points[c, 1]
        bits = 0
        for k in range(7):
            x, y = _sample(k, ax, ay, bx, by, cx, cy)
            here = _cell_of(x, y, x0, y0, inv_side, nx, ny)
            if here < 0 or not interior[here // ny, here % ny]:
                bits |= 1 << k
                total += 1
        keep[t] = bits
    out = np.empty((total, 2))
    n = 0
    for t in np.flatnonzero(keep):
        bits = keep[t]
        a, b, c = triangles[t, 0], triangles[t, 1], triangles[t, 2]
        ax, ay, bx, by, cx, cy = points[a, 0], points[a, 1], points[b, 0], points[b, 1], points[c, 0], points[c, 1]
        for k in range(7):
            if bits & (1 << k):
                out[n, 0], out[n, 1] = _sample(k, ax, ay, bx, by, cx, cy)
                n += 1
    return out


def _cell_keys(xy: NDArray[np.float64], origin: NDArray[np.float64], side: float, n_rows: int) -> NDArray[np.int64]:
    ij = np.floor((xy - origin) / side).astype(np.int64)
    return ij[:, 0] * n_rows + ij[:, 1]


def _cell_sums(
    v_cell: NDArray[np.int64], n_cell: NDArray[np.int64], w: NDArray[np.float64], n_keys: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Vertex weight and node count per cell that holds a vertex or a node, in increasing cell order."""
    if n_keys <= 4 * (len(v_cell) + len(n_cell)):
        # bincount over every cell of the grid, then the occupied ones: no sort of a million keys.
        # bincount adds each cell's weights in input order, as the sort-based path does, so the
        # sums are the same to the bit.
        weight = np.bincount(v_cell, weights=w, minlength=n_keys)
        count = np.bincount(n_cell, minlength=n_keys)
        used = (np.bincount(v_cell, minlength=n_keys) > 0) | (count > 0)
        return weight[used], count[used].astype(float)
    # A grid much larger than the points (a long, thin region): sort the occupied cells instead.
    keys, inverse = np.unique(np.concatenate([v_cell, n_cell]), return_inverse=True)
    inverse = inverse.ravel()
    weight = np.bincount(inverse[: len(v_cell)], weights=w, minlength=len(keys))
    count = np.bincount(inverse[len(v_cell):], minlength=len(keys)).astype(float)
    return weight, count
