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
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.stats import spearmanr

from urbangng._errors import CRSError, DataError
from urbangng._validation import as_points, as_weights, check_integer
from urbangng.mesh import TriangleMesh, non_degenerate

if TYPE_CHECKING:
    from urbangng.simplification import Simplification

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
    dist, _ = cKDTree(node_xy).query(pts)
    return float(np.average(dist * dist, weights=w))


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
    union = shapely.union(a, b).area
    return float(shapely.intersection(a, b).area / union) if union > 0 else 0.0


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
    origin = np.minimum(original.points.min(axis=0), node_xy.min(axis=0))
    top = np.maximum(original.points.max(axis=0), node_xy.max(axis=0))
    n_rows = int(np.floor((top[1] - origin[1]) / side)) + 1
    w = original.weights if original.weights is not None else np.ones(original.n_vertices)
    v_cell = _cell_keys(original.points, origin, side, n_rows)
    n_cell = _cell_keys(node_xy, origin, side, n_rows)
    keys, inverse = np.unique(np.concatenate([v_cell, n_cell]), return_inverse=True)
    inverse = inverse.ravel()
    weight = np.bincount(inverse[: len(v_cell)], weights=w, minlength=len(keys))
    count = np.bincount(inverse[len(v_cell):], minlength=len(keys)).astype(float)
    rho = spearmanr(weight, count).statistic if len(keys) > 2 else np.nan
    both = (weight > 0) & (count > 0)
    exponent = np.nan
    if both.sum() > 2 and np.ptp(np.log(weight[both])) > 0:
        exponent = float(np.polyfit(np.log(weight[both]), np.log(count[both]), 1)[0])
    return {"density_spearman": float(rho), "density_exponent": exponent, "density_cells": int(len(keys))}


# --------------------------------------------------------------- everything
def evaluate(simplification: Simplification) -> dict[str, Any]:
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
    from urbangng.simplification import Simplification

    if not isinstance(simplification, Simplification):
        raise DataError(
            f"evaluate needs a Simplification (from urbangng.simplification), got {type(simplification).__name__}; "
            "for two meshes use evaluate_meshes(original, simplified)"
        )
    report = evaluate_meshes(
        simplification.original,
        simplification.simplified,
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
        ``area_simplified_m2``, ``area_iou``, ``hausdorff_m``;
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
    _check_pair(original, simplified)
    node_xy = simplified.points if nodes is None else as_points(nodes, min_points=1)
    report: dict[str, Any] = {
        "n_vertices": original.n_vertices,
        "n_nodes": len(node_xy),
        "n_triangles": simplified.n_triangles,
    }
    mse = quantization_error(original.points, node_xy)
    report["quantization_mse_m2"] = mse
    report["quantization_rms_m"] = float(np.sqrt(mse))
    if original.weights is not None:
        report["quantization_rms_weighted_m"] = float(
            np.sqrt(quantization_error(original.points, node_xy, original.weights))
        )
    region_o = original.region()
    region_s = simplified.region()
    report["area_original_m2"] = float(region_o.area)
    report["area_simplified_m2"] = float(region_s.area)
    report["area_iou"] = area_iou(region_o, region_s)
    report["hausdorff_m"] = _hausdorff(original, simplified, region_o, region_s)
    report["components_original"], report["holes_original"] = topology(region_o)
    report["components_simplified"], report["holes_simplified"] = topology(region_s)
    report.update(density_fidelity(original, node_xy))
    report["n_degenerate"] = int((~non_degenerate(simplified.points, simplified.triangles)).sum())
    report["overlap_fraction"] = overlap_fraction(simplified)
    if inverted is None:
        report["n_inverted"] = None
    else:
        flags = np.asarray(inverted, dtype=bool)
        if flags.shape != (simplified.n_triangles,):
            raise DataError(
                f"inverted has {flags.size} flags for {simplified.n_triangles} triangles; "
                "pass one flag per simplified triangle"
            )
        report["n_inverted"] = int(flags.sum())
    return report


# ----------------------------------------------------------------- internals
def _check_pair(original: Any, simplified: Any) -> None:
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
    for name, mesh in (("original", original), ("simplified", simplified)):
        if not mesh.region().area > 0:
            raise DataError(
                f"the {name} mesh's triangles cover no area (every one is degenerate): there is no region "
                "to compare"
            )
    lo_a, hi_a = original.points.min(axis=0), original.points.max(axis=0)
    lo_b, hi_b = simplified.points.min(axis=0), simplified.points.max(axis=0)
    if (hi_a < lo_b).any() or (hi_b < lo_a).any():
        raise DataError(
            "the meshes do not overlap at all: the simplified mesh must be of the same place as the original"
        )


def _sample_points(mesh: TriangleMesh) -> NDArray[np.float64]:
    """Vertices, edge midpoints and triangle centroids of a mesh's triangles."""
    used = np.unique(mesh.triangles)
    e = mesh.edges
    return np.concatenate(
        [
            mesh.points[used],
            0.5 * (mesh.points[e[:, 0]] + mesh.points[e[:, 1]]),
            mesh.points[mesh.triangles].mean(axis=1),
        ]
    )


def _directed_hausdorff(samples: NDArray[np.float64], region: shapely.Geometry) -> float:
    shapely.prepare(region)
    outside = ~shapely.contains_xy(region, samples[:, 0], samples[:, 1])
    if not outside.any():
        return 0.0
    return float(shapely.distance(shapely.points(samples[outside]), region).max())


def _hausdorff(a: TriangleMesh, b: TriangleMesh, region_a: shapely.Geometry, region_b: shapely.Geometry) -> float:
    return max(
        _directed_hausdorff(_sample_points(a), region_b),
        _directed_hausdorff(_sample_points(b), region_a),
    )


def _cell_keys(xy: NDArray[np.float64], origin: NDArray[np.float64], side: float, n_rows: int) -> NDArray[np.int64]:
    ij = np.floor((xy - origin) / side).astype(np.int64)
    return ij[:, 0] * n_rows + ij[:, 1]
