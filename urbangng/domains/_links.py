"""Which key nodes to join: the simplified mesh's edges, a minimum spanning tree, a greedy triangulation.

The two baselines are those of Szell et al., "Growing urban bicycle networks"
(Sci. Rep. 12, 2022): the Euclidean minimum spanning tree of the key nodes,
and their greedy triangulation (every pair in order of straight-line
distance, kept unless it crosses a pair kept before).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree
from scipy.spatial import Delaunay, QhullError

__all__ = ["mesh_links", "mst_links", "greedy_triangulation_links"]


def _pairs(pairs: NDArray[np.int64]) -> NDArray[np.int64]:
    """Unique unordered pairs (smaller index first), self-pairs dropped, sorted."""
    pairs = np.sort(np.asarray(pairs, dtype=np.int64).reshape(-1, 2), axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs, axis=0) if len(pairs) else pairs


def _same_group(pairs: NDArray[np.int64], group: NDArray[np.int64] | None) -> NDArray[np.int64]:
    return pairs if group is None else pairs[group[pairs[:, 0]] == group[pairs[:, 1]]]


def mesh_links(edges: NDArray[np.int64], key_of: NDArray[np.int64], xy: NDArray[np.float64],
               group: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
    """The simplified mesh's edges between key nodes of one group, joined into one piece per group.

    ``key_of`` maps a mesh node to its key node, ``xy`` are the key nodes and
    ``group`` the part of the street graph each lies in (pairs across parts
    have no street path, so they are left out). Where the simplified mesh
    falls apart (it follows the street mesh, whose clipping can leave gaps),
    the shortest edges of the key nodes' minimum spanning tree that join two
    of its parts are added (Kruskal's rule), so the links connect every key
    node of a group.
    """
    pairs = _same_group(_pairs(key_of[np.asarray(edges, dtype=np.int64)]), group)
    n = len(xy)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    n_parts, part = connected_components(graph, directed=False)
    if n_parts == 1:
        return pairs
    tree = mst_links(xy, group)
    order = np.argsort(np.hypot(*(xy[tree[:, 0]] - xy[tree[:, 1]]).T), kind="stable")
    parent = np.arange(n_parts)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    extra = []
    for a, b in tree[order]:
        ra, rb = root(part[a]), root(part[b])
        if ra != rb:
            parent[ra] = rb
            extra.append((a, b))
    return _pairs(np.concatenate([pairs, np.array(extra, dtype=np.int64).reshape(-1, 2)]))


def _candidate_pairs(xy: NDArray[np.float64]) -> NDArray[np.int64]:
    """The Delaunay edges of ``xy`` (they contain the Euclidean MST), or every pair if degenerate."""
    try:
        simplices = Delaunay(xy - xy.mean(axis=0)).simplices
        return _pairs(np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [0, 2]]]))
    except QhullError:  # collinear key nodes
        i, j = np.triu_indices(len(xy), k=1)
        return np.column_stack([i, j])


def mst_links(xy: NDArray[np.float64], group: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
    """The Euclidean minimum spanning tree of the points (a forest: one tree per group)."""
    if group is not None and len(np.unique(group)) > 1:
        trees = []
        for g in np.unique(group):
            members = np.flatnonzero(group == g)
            if len(members) > 1:
                trees.append(members[mst_links(xy[members])])
        return _pairs(np.concatenate(trees)) if trees else np.zeros((0, 2), np.int64)
    if len(xy) < 2:
        return np.zeros((0, 2), np.int64)
    if len(xy) == 2:
        return np.array([[0, 1]], np.int64)
    pairs = _candidate_pairs(xy)
    length = np.hypot(*(xy[pairs[:, 0]] - xy[pairs[:, 1]]).T)
    n = len(xy)
    tree = minimum_spanning_tree(coo_matrix((length + 1e-9, (pairs[:, 0], pairs[:, 1])), shape=(n, n)))
    tree = tree.tocoo()
    return _pairs(np.column_stack([tree.row, tree.col]))


def greedy_triangulation_links(xy: NDArray[np.float64], max_length: float | None = None,
                               group: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
    """The greedy triangulation: pairs by increasing distance, each kept unless it crosses one kept before.

    Pairs sharing an end point do not cross unless they overlap on one line.
    (A pair passing exactly through a third key node that has no link yet is
    not caught.) With ``max_length`` only pairs
    at most that far apart are considered; with ``group`` only pairs within a
    group. Ties in distance go by pair order.
    """
    i, j = np.triu_indices(len(xy), k=1)
    if group is not None:
        i, j = _same_group(np.column_stack([i, j]), group).T
    length = np.hypot(*(xy[i] - xy[j]).T)
    if max_length is not None:
        keep = length <= max_length
        i, j, length = i[keep], j[keep], length[keep]
    order = np.argsort(length, kind="stable")
    # A planar straight-line graph on n points has at most 3n - 6 edges.
    kept = _greedy(xy - xy.mean(axis=0), i[order], j[order], max(3 * len(xy) - 6, 1))
    return _pairs(np.column_stack([i[order][kept], j[order][kept]]))


@njit(cache=True)
def _orient(ax, ay, bx, by, cx, cy):
    d = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return 0 if d == 0.0 else (1 if d > 0.0 else -1)


@njit(cache=True)
def _greedy(xy, a, b, most):
    """Indices of the candidates kept, in order; brute force against the kept ones (with a box test)."""
    n = len(a)
    kept = np.empty(min(n, most), np.int64)
    lo = np.empty((min(n, most), 2))
    hi = np.empty((min(n, most), 2))
    k = 0
    for c in range(n):
        if k >= most:
            break
        p, q = a[c], b[c]
        px, py, qx, qy = xy[p, 0], xy[p, 1], xy[q, 0], xy[q, 1]
        clo_x, clo_y, chi_x, chi_y = min(px, qx), min(py, qy), max(px, qx), max(py, qy)
        crosses = False
        for e in range(k):
            if lo[e, 0] > chi_x or hi[e, 0] < clo_x or lo[e, 1] > chi_y or hi[e, 1] < clo_y:
                continue
            r, s = a[kept[e]], b[kept[e]]
            rx, ry, sx, sy = xy[r, 0], xy[r, 1], xy[s, 0], xy[s, 1]
            if r == p or r == q or s == p or s == q:
                # A shared end point c is no crossing, unless the two pairs run along one line
                # from c the same way (one overlaps the other).
                sh = r if (r == p or r == q) else s
                o = s if sh == r else r
                m = q if sh == p else p
                cx, cy = xy[sh, 0], xy[sh, 1]
                if o != m and _orient(cx, cy, xy[m, 0], xy[m, 1], xy[o, 0], xy[o, 1]) == 0 and \
                        (xy[m, 0] - cx) * (xy[o, 0] - cx) + (xy[m, 1] - cy) * (xy[o, 1] - cy) > 0:
                    crosses = True
                    break
                continue
            o1 = _orient(px, py, qx, qy, rx, ry)
            o2 = _orient(px, py, qx, qy, sx, sy)
            o3 = _orient(rx, ry, sx, sy, px, py)
            o4 = _orient(rx, ry, sx, sy, qx, qy)
            if o1 * o2 <= 0 and o3 * o4 <= 0:
                crosses = True  # crossing, or touching/overlapping on a line: both block
                break
        if not crosses:
            kept[k] = c
            lo[k, 0], lo[k, 1], hi[k, 0], hi[k, 1] = clo_x, clo_y, chi_x, chi_y
            k += 1
    return kept[:k]
