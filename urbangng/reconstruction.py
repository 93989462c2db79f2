"""GNG2D phase 2: rebuild a triangle mesh over the trained nodes.

This is vertex clustering with learned cluster centres, exactly as the paper
describes it:

1. every original vertex is associated with its nearest node (KD-tree);
2. every original triangle is mapped to the triple of nodes of its vertices;
3. a triple of three distinct nodes is a triangle of the simplified mesh; several
   original triangles can map to the same triple, which is kept once;
4. a node that ends in no triangle (isolated) is joined to two other nodes in
   one new triangle: its two nearest *adjacent* nodes (nodes owning a vertex
   that shares an original edge with one of its vertices), completed by its
   nearest nodes when it has fewer than two adjacent ones.

The simplified mesh follows the holes, concavities and dense districts of the
original; its triangles can fold over each other (``method="paper"``, kept
exactly as the paper has it, folds flagged in :attr:`Reconstruction.inverted`).

``method="planar"`` gives a valid planar mesh instead, for planners who need
polygons that do not overlap:

1. every node that owns original *boundary* vertices (on the outline of the
   mesh or of a hole) moves onto the nearest of them, so the outline is not
   pulled inwards by half a node spacing, as vertex clustering does;
2. the nodes are Delaunay-triangulated, and a triangle is kept when its
   centroid lies in the region the original triangles cover and its three
   nodes stand for the same connected part of the original (most of their
   vertices are in it). So holes and concavities wider than the node spacing
   stay open, and separate parts stay separate, however narrow the gap;
3. vertices are associated with the nearest node at its final position.

Nodes in no kept triangle (in a strip narrower than the node spacing) stay
isolated and are counted, not joined: joining them could fold the mesh.

``method="constrained"`` keeps the nodes where training put them (so they keep
their quantization error) and makes the mesh follow the city's outline instead:

1. the region the original triangles cover is simplified (Douglas-Peucker,
   topology kept: no ring is dropped and none crosses another) with a
   tolerance of :data:`OUTLINE_TOLERANCE` times the node spacing
   ``sqrt(area / M)``;
2. the nodes and the vertices of the simplified outline are triangulated by a
   constrained Delaunay triangulation (CDT) with the outline's rings as
   constraint edges, and the triangles outside the outline or in its holes are
   removed (even-odd depth from the constraints);
3. vertices are associated with their nearest node (the nodes did not move).

The mesh's vertices are the ``M`` nodes, in node order, followed by the
outline vertices that are no node (weight 0). Every triangle lies inside the
simplified outline and none overlaps another, every hole and separate part of
the original keeps at least its simplified ring, and a node outside the
simplified outline (the centroid of a curved row of buildings can lie off it)
is in no triangle: it is counted as isolated.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import QhullError, cKDTree

from urbangng._errors import DataError, ParameterError
from urbangng._support.feedback import warn
from urbangng._support.points import as_points
from urbangng._support.progress import staged
from urbangng.mesh.delaunay import delaunay_simplices
from urbangng.mesh.triangles import (
    DEGENERATE_RELATIVE_AREA,
    TriangleMesh,
    boundary_edges,
    doubled_signed_areas,
    drop_degenerate,
    unique_pairs,
)

__all__ = ["Reconstruction", "node_pairs", "paper_mesh", "reconstruct", "triangle_votes"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Reconstruction:
    """Result of :func:`reconstruct`.

    Attributes
    ----------
    mesh : TriangleMesh
        The simplified mesh; its vertices are the nodes, in node order, weighted
        by the summed weight of their associated vertices (their number when the
        original mesh is unweighted). With ``method="planar"``, boundary nodes
        sit on the original outline. With ``method="constrained"``, the
        vertices of the simplified outline follow the nodes (weight 0).
    association : ndarray of shape (N,)
        The node of each original vertex.
    n_isolated : int
        ``paper``: nodes that ended in no mapped triangle and were joined by
        step 4. ``planar`` and ``constrained``: nodes left in no triangle.
    inverted : ndarray of bool, shape (L,)
        Per simplified triangle: the mapping turned it over (a fold). A
        triangle is inverted when most of the original triangles mapped onto
        it, taken in their own counter-clockwise vertex order, run clockwise
        through its nodes. Always False for ``planar``, ``constrained`` and
        step-4 triangles.
    method : str
        ``"paper"``, ``"planar"`` or ``"constrained"``.
    n_nodes : int
        The number of nodes: the first ``n_nodes`` vertices of :attr:`mesh`
        (all of them but for ``constrained``).
    """

    mesh: TriangleMesh
    association: NDArray[np.int64]
    n_isolated: int
    inverted: NDArray[np.bool_]
    method: str = "paper"
    n_nodes: int = -1

    def __post_init__(self) -> None:
        if self.n_nodes < 0:  # every vertex is a node
            object.__setattr__(self, "n_nodes", self.mesh.n_vertices)


#: The reconstruction methods.
METHODS = ("paper", "planar", "constrained")

#: method="constrained" simplifies the covered region's outline with a
#: Douglas-Peucker tolerance of OUTLINE_TOLERANCE times the node spacing
#: sqrt(area / M). Measured on the bundled samples and synthetic cities at
#: M = N/20 and N/100 (benchmarks/README.md): 0.1 keeps the area IoU at 0.96
#: or more but on a 3-node mesh, with about as many outline vertices as
#: nodes on the small samples, whose outlines have detail finer than the
#: node spacing, and a few percent of them on the cities; 0.25 drops the IoU
#: to 0.86-0.99, and 0.5 to 0.69-0.99. No ring is dropped: every hole and
#: separate part keeps at least a triangle of outline.
OUTLINE_TOLERANCE = 0.1


@staged("reconstruction")
def reconstruct(mesh: TriangleMesh, nodes: ArrayLike, *, method: str = "paper") -> Reconstruction:
    """Triangulation phase of GNG2D: the simplified mesh over ``nodes``.

    Parameters
    ----------
    mesh : TriangleMesh
        The original mesh.
    nodes : array-like of shape (M, 2)
        Trained node positions, in the mesh's CRS; at least 3.
    method : {"paper", "planar", "constrained"}
        ``paper``: the paper's four steps, folds and all. ``planar``: a valid,
        non-overlapping triangulation of the nodes over the original's covered
        region, boundary nodes moved onto its outline. ``constrained``: the
        nodes where they are, triangulated with the simplified outline and
        holes as constraints (see the module's documentation).

    Returns
    -------
    Reconstruction
        Simplified mesh, vertex -> node association, isolated-node count and
        inverted-triangle flags.
    """
    if not isinstance(mesh, TriangleMesh):
        raise DataError(f"reconstruct needs a TriangleMesh, got {type(mesh).__name__}")
    if method not in METHODS:
        raise ParameterError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    node_xy = as_points(nodes)
    if method == "planar":
        return _planar(mesh, node_xy)
    if method == "constrained":
        return _constrained(mesh, node_xy)
    _, assoc = cKDTree(node_xy).query(mesh.points, workers=-1)
    assoc = assoc.astype(np.int64)
    triples, votes, sources = triangle_votes(assoc[mesh.triangles], node_xy)
    weights = _node_weights(mesh, assoc, len(node_xy))
    simplified, n_isolated, inverted = paper_mesh(node_xy, triples, votes > sources / 2, node_pairs(assoc, mesh.edges),
                                                  weights, mesh.crs)
    return Reconstruction(simplified, assoc, n_isolated, inverted, "paper")


def paper_mesh(node_xy: NDArray[np.float64], triples: NDArray[np.int64], inverted: NDArray[np.bool_],
               pairs: NDArray[np.int64], node_weights: NDArray[np.float64],
               crs: Any) -> tuple[TriangleMesh, int, NDArray[np.bool_]]:
    """Step 4 and the mesh: the mapped ``triples`` (sorted, distinct), a triangle added for each isolated node.

    ``pairs`` are the adjacent nodes (:func:`node_pairs`); returns the
    simplified mesh, the number of isolated nodes joined and the fold flag
    of each of its triangles. The pieces can come from many tiles
    (:mod:`urbangng.regions`): the mesh depends only on them.
    """
    m = len(node_xy)
    in_triangle = np.zeros(m, bool)
    in_triangle[triples.ravel()] = True
    isolated = np.flatnonzero(~in_triangle)
    if len(isolated):
        extra = _canonical_unique(_join_isolated(isolated, pairs, node_xy, cKDTree(node_xy)))
        # A step-4 triangle can repeat a mapped one; keep the mapped one (and its flag).
        new = ~_rows_in(extra, triples)
        triples = np.concatenate([triples, extra[new]])
        inverted = np.concatenate([inverted, np.zeros(int(new.sum()), bool)])
        order = np.lexsort(triples.T[::-1])  # the sorted order of the triples alone
        triples, inverted = triples[order], inverted[order]
    return TriangleMesh(node_xy, triples, crs, node_weights), int(len(isolated)), inverted


def _node_weights(mesh: TriangleMesh, assoc: NDArray[np.int64], m: int) -> NDArray[np.float64]:
    w = mesh.weights if mesh.weights is not None else np.ones(mesh.n_vertices)
    # Positive in total: a mesh's weights never all vanish (as_weights refuses that).
    return np.bincount(assoc, weights=w, minlength=m)


def _planar(mesh: TriangleMesh, node_xy: NDArray[np.float64]) -> Reconstruction:
    m = len(node_xy)
    _, owner = cKDTree(node_xy).query(mesh.points, workers=-1)
    # 1. Boundary nodes onto their nearest own boundary vertex.
    on_outline = np.unique(boundary_edges(mesh.triangles))
    own = owner[on_outline]
    gap = ((mesh.points[on_outline] - node_xy[own]) ** 2).sum(axis=1)
    order = np.lexsort((on_outline, gap, own))  # by node, nearest first
    first = order[_group_starts(own[order])]
    positions = node_xy.copy()
    positions[own[first]] = mesh.points[on_outline[first]]
    # 2. Delaunay of the nodes, restricted to the original's covered region.
    try:
        tri = drop_degenerate(positions, delaunay_simplices(positions))
    except QhullError:  # the nodes, moved onto the outline, are collinear: no triangle
        tri = np.empty((0, 3), np.int64)
    region = mesh.region()
    shapely.prepare(region)
    centroid = positions[tri].mean(axis=1)
    inside = shapely.contains_xy(region, centroid[:, 0], centroid[:, 1])
    # A triangle across a gap narrower than the node spacing can have its
    # centroid on one side: keep only triangles whose nodes stand for the same
    # connected part of the original.
    part = _node_parts(mesh, owner, m)
    same_part = (part[tri[:, 0]] == part[tri[:, 1]]) & (part[tri[:, 1]] == part[tri[:, 2]])
    tri = tri[inside & same_part]
    if len(tri) == 0:
        warn(
            f"the planar reconstruction kept no triangle: the {m} nodes are too sparse for the region the "
            "mesh covers; use more nodes, or method='paper'", logger=log,
        )
    # 3. Association with the final positions.
    _, assoc = cKDTree(positions).query(mesh.points, workers=-1)
    assoc = assoc.astype(np.int64)
    in_triangle = np.zeros(m, bool)
    in_triangle[tri.ravel()] = True
    simplified = TriangleMesh(positions, tri, mesh.crs, _node_weights(mesh, assoc, m))
    return Reconstruction(simplified, assoc, int((~in_triangle).sum()), np.zeros(len(tri), bool), "planar")


def _constrained(mesh: TriangleMesh, node_xy: NDArray[np.float64]) -> Reconstruction:
    m = len(node_xy)
    _, assoc = cKDTree(node_xy).query(mesh.points, workers=-1)
    assoc = assoc.astype(np.int64)
    region = mesh.region()
    if region.is_empty:
        raise DataError("the mesh covers no area (no triangle with an area): method='constrained' triangulates "
                        "inside the region its triangles cover; use method='paper', or mesh the points first")
    outline = shapely.simplify(region, OUTLINE_TOLERANCE * math.sqrt(region.area / m), preserve_topology=True)
    ring_xy, ring_edges = _ring_edges(outline)
    every = np.concatenate([node_xy, ring_xy])
    # CDT takes each point once: a node repeated, or an outline vertex on a
    # node, is given once (the node first), and the edges follow the survivor.
    _, first, inverse = np.unique(every, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    kept = np.sort(first)  # the points given to CDT, in node-then-outline order
    rank = np.empty(len(every), np.int64)
    rank[kept] = np.arange(len(kept))
    of_point = rank[first[inverse]]  # each point's CDT vertex
    edges = of_point[m + ring_edges]
    edges = edges[edges[:, 0] != edges[:, 1]]
    tri, cdt_xy = _cdt_inside(every[kept], edges)
    # Final vertices: the nodes in node order, then the outline's own vertices
    # (and any point CDT added where two rings touched).
    outline_kept = kept[kept >= m]
    final = np.empty(len(cdt_xy), np.int64)
    final[: len(kept)] = np.where(kept < m, kept, m + np.searchsorted(outline_kept, kept))
    final[len(kept):] = m + len(outline_kept) + np.arange(len(cdt_xy) - len(kept))
    points = np.concatenate([node_xy, every[outline_kept], cdt_xy[len(kept):]])
    tri = drop_degenerate(points, final[tri])
    in_triangle = np.zeros(len(points), bool)
    in_triangle[tri.ravel()] = True
    n_isolated = int((~in_triangle[:m]).sum())
    if n_isolated:
        log.info("constrained reconstruction: %d of %d nodes lie off the simplified outline (or on another node) "
                 "and are in no triangle", n_isolated, m)
    weights = np.concatenate([_node_weights(mesh, assoc, m), np.zeros(len(points) - m)])
    simplified = TriangleMesh(points, tri, mesh.crs, weights)
    return Reconstruction(simplified, assoc, n_isolated, np.zeros(len(tri), bool), "constrained", m)


def _ring_edges(outline: shapely.Geometry) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The vertices of every ring of a (Multi)Polygon, once each, and the ring edges between them (indices)."""
    rings = shapely.get_rings(shapely.get_parts(outline))
    xy, ring = shapely.get_coordinates(rings, return_index=True)
    closing = np.r_[ring[1:] != ring[:-1], True]  # a ring's last point repeats its first
    xy, ring = xy[~closing], ring[~closing]
    idx = np.arange(len(xy))
    starts = np.r_[True, ring[1:] != ring[:-1]]
    first = np.maximum.accumulate(np.where(starts, idx, 0))  # each vertex's ring start
    last_of_ring = np.r_[ring[1:] != ring[:-1], True]
    nxt = np.where(last_of_ring, first, idx + 1)
    return xy, np.column_stack([idx, nxt])


def _cdt_inside(points: NDArray[np.float64], edges: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """CDT of ``points`` with constraint ``edges``, the triangles outside or in holes removed (even-odd).

    Returns the triangles and every vertex of the triangulation: ``points``
    first, then any point CDT added where two constraint edges crossed.
    """
    import pythoncdt

    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    cdt = pythoncdt.Triangulation(
        pythoncdt.VertexInsertionOrder.AUTO, pythoncdt.IntersectingConstraintEdges.TRY_RESOLVE, 0.0
    )
    cdt.insert_vertices(np.ascontiguousarray(points - centre))
    cdt.insert_edges(np.ascontiguousarray(edges, dtype=np.uint32))
    cdt.erase_outer_triangles_and_holes()
    tri = cdt.triangles_array(copy=True)["vertices"].astype(np.int64)
    vertices = cdt.vertices_array(copy=True)  # a record array of x and y
    xy = np.column_stack([vertices["x"], vertices["y"]]) + centre
    return tri, xy


def _node_parts(mesh: TriangleMesh, owner: NDArray[np.int64], m: int) -> NDArray[np.int64]:
    """The connected part of the original mesh (by shared edges) most of each node's vertices are in.

    Vertices in no triangle, and nodes owning only such vertices, get a part of
    their own (-1 - node id), so no triangle joins them to anything.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = mesh.n_vertices
    e = mesh.edges
    graph = coo_matrix((np.ones(len(e), np.int8), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    used = np.zeros(n, bool)
    used[mesh.triangles.ravel()] = True
    part = -1 - np.arange(m, dtype=np.int64)
    if used.any():
        n_labels = int(label.max()) + 1
        keys, counts = np.unique(owner[used].astype(np.int64) * n_labels + label[used], return_counts=True)
        node, lab = keys // n_labels, keys % n_labels
        best = np.lexsort((-counts, node))  # per node, the most vertices first
        first = best[_group_starts(node[best])]
        part[node[first]] = lab[first]
    return part


def _group_starts(sorted_keys: NDArray[np.int64]) -> NDArray[np.bool_]:
    """True where a run of equal keys begins (the first row of each group)."""
    return np.r_[True, sorted_keys[1:] != sorted_keys[:-1]] if len(sorted_keys) else np.zeros(0, bool)


def _canonical_unique(triples: NDArray[np.int64]) -> NDArray[np.int64]:
    """Unique triangles as sorted node triples (orientation is set by TriangleMesh)."""
    if len(triples) == 0:
        return np.empty((0, 3), np.int64)
    return np.unique(np.sort(triples, axis=1), axis=0)


def _rows_in(rows: NDArray[np.int64], table: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Whether each row of ``rows`` is a row of ``table`` (both (n, 3) sorted triples)."""
    if len(rows) == 0 or len(table) == 0:
        return np.zeros(len(rows), bool)
    both = np.concatenate([table, rows])
    _, inverse = np.unique(both, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    return np.isin(inverse[len(table):], inverse[: len(table)])


def triangle_votes(
    mapped: NDArray[np.int64], node_xy: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
    """Steps 2-3: mapped triangles with three distinct nodes, each once (sorted), and their fold votes.

    ``mapped`` keeps each original triangle's counter-clockwise vertex order,
    so a negative signed area over the nodes means the mapping turned it over.
    Returns the triples, how many of the triangles mapped to each were turned
    over, and how many there were: a triple is a fold when most were.
    """
    distinct = (mapped[:, 0] != mapped[:, 1]) & (mapped[:, 1] != mapped[:, 2]) & (mapped[:, 0] != mapped[:, 2])
    mapped = mapped[distinct]
    if len(mapped) == 0:
        return np.empty((0, 3), np.int64), np.empty(0), np.empty(0, np.int64)
    flipped = doubled_signed_areas(node_xy, mapped) < 0
    triples, inverse = np.unique(np.sort(mapped, axis=1), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    votes = np.bincount(inverse, weights=flipped, minlength=len(triples))
    return triples, votes, np.bincount(inverse, minlength=len(triples))


def node_pairs(assoc: NDArray[np.int64], edges: NDArray[np.int64]) -> NDArray[np.int64]:
    """The adjacent nodes, (P, 2) distinct rows both ways: nodes owning the two ends of an original edge."""
    a, b = assoc[edges[:, 0]], assoc[edges[:, 1]]
    cross = a != b
    return unique_pairs(np.stack([np.concatenate([a[cross], b[cross]]), np.concatenate([b[cross], a[cross]])], axis=1))


def _join_isolated(
    isolated: NDArray[np.int64],
    pairs: NDArray[np.int64],
    node_xy: NDArray[np.float64],
    tree: cKDTree,
) -> NDArray[np.int64]:
    """Step 4: one triangle per isolated node with its two nearest adjacent nodes.

    Adjacent nodes come from the original edges whose ends belong to different
    nodes; when a node has fewer than two, its nearest other nodes fill in.
    Candidates that would make a degenerate triangle (a partner on the node
    itself, or both partners collinear with it) are passed over for the next
    one; only when none is left is a degenerate triangle kept.
    """
    m = len(node_xy)
    adjacent = _nearest_adjacent(isolated, pairs, node_xy, per_node=4)
    _, near = tree.query(node_xy[isolated], k=min(m, 8))
    cand = np.column_stack([adjacent, np.atleast_2d(near)])  # in order of preference
    own = isolated[:, None]
    usable = (cand >= 0) & (cand != own)
    for col in range(1, cand.shape[1]):  # a candidate listed twice counts once
        usable[:, col] &= ~(cand[:, :col] == cand[:, [col]]).any(axis=1)
    rows = np.arange(len(isolated))
    origin = node_xy[isolated][:, None, :]
    offset = node_xy[np.where(cand >= 0, cand, 0)] - origin
    extent = float(np.ptp(node_xy, axis=0).max())
    tiny = DEGENERATE_RELATIVE_AREA * extent * extent

    first_ok = usable & (np.abs(offset).sum(axis=2) > 0)  # not on the node itself
    first = _first_true(first_ok, fallback=usable)
    u = offset[rows, first][:, None, :]
    doubled_area = np.abs(u[..., 0] * offset[..., 1] - u[..., 1] * offset[..., 0])
    second_usable = usable.copy()
    second_usable[rows, first] = False
    second = _first_true(second_usable & (doubled_area > tiny), fallback=second_usable)
    return np.column_stack([isolated, cand[rows, first], cand[rows, second]])


def _first_true(mask: NDArray[np.bool_], *, fallback: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Column of the first True of each row of ``mask``, else of ``fallback``."""
    pick = np.where(mask.any(axis=1), np.argmax(mask, axis=1), np.argmax(fallback, axis=1))
    return pick.astype(np.int64)


def _nearest_adjacent(
    isolated: NDArray[np.int64],
    pairs: NDArray[np.int64],
    node_xy: NDArray[np.float64],
    *,
    per_node: int,
) -> NDArray[np.int64]:
    """For each isolated node, up to ``per_node`` adjacent nodes, nearest first (-1 pads)."""
    m = len(node_xy)
    is_isolated = np.zeros(m, bool)
    is_isolated[isolated] = True
    src, dst = pairs[is_isolated[pairs[:, 0]]].T  # (isolated node, adjacent node)
    dist = np.hypot(*(node_xy[dst] - node_xy[src]).T)
    order = np.lexsort((dst, dist, src))  # by node, then distance, then id
    src, dst = src[order], dst[order]
    # Rank of each pair within its isolated node.
    first = np.r_[0, np.flatnonzero(src[1:] != src[:-1]) + 1] if len(src) else np.empty(0, np.int64)
    rank = np.arange(len(src)) - np.repeat(first, np.diff(np.r_[first, len(src)]))
    table = np.full((m, per_node), -1, np.int64)
    sel = rank < per_node
    table[src[sel], rank[sel]] = dst[sel]
    return table[isolated]
