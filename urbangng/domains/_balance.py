"""Nodes moved until each serves about the same weight: a capacity-constrained Voronoi refinement.

GNG2D puts nodes where the weight is (their density grows with about the
square root of the weight's), which is the least-error placement, not the
best-balanced one: with few nodes, or on even ground, the weight each
node's catchment holds can vary more than under points spread evenly.
:func:`balance_loads` refines the nodes after training, in the manner of a
capacity-constrained Voronoi tessellation (Balzer, Schlömer and Deussen,
2009) on the weighted features:

1. each feature goes to the node of least *power distance*
   ``|x - node|² - offset[node]`` among its ``k`` nearest nodes on its own
   side of the barriers (all nodes when no side is given, or when its side
   has none);
2. each offset moves towards the load it lacks:
   ``offset += step * spacing² * (mean load - load) / mean load``, so a
   heavy node's cell shrinks and a light one's grows;
3. each node moves to the weighted centroid of the features it was given,
   unless that centroid lies on another side of a barrier (it then stays).

The service that counts stays the nearest node on the feature's side (the
catchments are Voronoi cells, cut by the barriers), so after every iteration
the loads of that assignment are measured, and the positions whose loads
have the least coefficient of variation are returned: never worse than the
start. Equal-weight cells mean node density proportional to the weight's
density, so the nodes still follow density, more closely than GNG2D's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from urbangng._support.signals import query_on_every_core

if TYPE_CHECKING:

    pass

__all__ = ["balance_loads", "nearest_on_side", "BALANCE_ITER"]

#: Iterations of the refinement; the loads settle within a few dozen on every sample.
BALANCE_ITER = 60
#: Candidate nodes per feature for the power assignment.
_NEAREST = 8
#: Step of the offsets, as a share of the squared node spacing.
_STEP = 0.5


def nearest_on_side(
    xy: NDArray[np.float64], nodes: NDArray[np.float64], k: int = 1,
    side_of_feature: NDArray[np.int64] | None = None, side_of_node: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The ``k`` nearest nodes of each point on its own side (distances, node indices; (F, k) each).

    Without sides, the ``k`` nearest nodes. A side with fewer than ``k``
    nodes repeats its farthest one; a side with none is served by all the
    nodes, as :func:`urbangng.domains._catchments.served_within_parts` serves it.
    """
    k = min(k, len(nodes))
    if side_of_feature is None or side_of_node is None:
        d, idx = query_on_every_core(cKDTree(nodes), xy, k=k)
        return d.reshape(len(xy), k), idx.reshape(len(xy), k)
    d = np.empty((len(xy), k))
    idx = np.empty((len(xy), k), np.int64)
    for side in np.unique(side_of_feature):
        mine = np.flatnonzero(side_of_feature == side)
        members = np.flatnonzero(side_of_node == side)
        if len(members) == 0:
            members = np.arange(len(nodes))
        kk = min(k, len(members))
        dd, jj = query_on_every_core(cKDTree(nodes[members]), xy[mine], k=kk)
        dd, jj = dd.reshape(len(mine), kk), jj.reshape(len(mine), kk)
        d[mine] = np.concatenate([dd, np.repeat(dd[:, -1:], k - kk, axis=1)], axis=1)
        idx[mine] = members[np.concatenate([jj, np.repeat(jj[:, -1:], k - kk, axis=1)], axis=1)]
    return d, idx


def balance_loads(
    xy: NDArray[np.float64],
    weights: NDArray[np.float64],
    nodes: NDArray[np.float64],
    *,
    n_iter: int = BALANCE_ITER,
    side_of_feature: NDArray[np.int64] | None = None,
    side_of: Callable[[NDArray[np.float64]], NDArray[np.int64]] | None = None,
) -> NDArray[np.float64]:
    """Node positions whose nearest-node loads are the most even found, starting from ``nodes``.

    Parameters
    ----------
    xy, weights : ndarray
        The features' points (F, 2) and weights (F,).
    nodes : ndarray (M, 2)
        The start (GNG2D's nodes), distinct.
    n_iter : int
        Iterations of offsets and moves.
    side_of_feature : ndarray, optional
        The piece of ground between the barriers each feature lies in.
    side_of : callable, optional
        The piece each of an (N, 2) array of points lies in (with
        ``side_of_feature``): a feature is then served only from its side,
        and a node never moves to another side.

    Returns
    -------
    ndarray (M, 2)
        Distinct positions, in node order; ``nodes`` itself when no
        iteration balances better.
    """
    m = len(nodes)
    w = np.asarray(weights, dtype=np.float64)
    if m < 2 or w.sum() <= 0:
        return nodes
    sided = side_of_feature is not None and side_of is not None
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    spacing2 = float(np.prod(np.maximum(hi - lo, 1.0))) / m  # the squared spacing of m nodes over the extent
    mean = w.sum() / m
    offset = np.zeros(m)
    current = np.asarray(nodes, dtype=np.float64).copy()
    side_of_node = side_of(current) if sided else None
    best, best_cv = current.copy(), np.inf
    rows = np.arange(len(xy))
    for _ in range(n_iter + 1):
        d, idx = nearest_on_side(xy, current, _NEAREST, side_of_feature if sided else None, side_of_node)
        spread = cv(np.bincount(idx[:, 0], weights=w, minlength=m))
        if spread < best_cv:
            best, best_cv = current.copy(), spread
        given = idx[rows, np.argmin(d**2 - offset[idx], axis=1)]
        load = np.bincount(given, weights=w, minlength=m)
        offset += _STEP * spacing2 * (mean - load) / mean
        moved = current.copy()
        has = load > 0
        for axis in (0, 1):
            moved[has, axis] = np.bincount(given, weights=w * xy[:, axis], minlength=m)[has] / load[has]
        if sided:
            crossed = side_of(moved) != side_of_node
            moved[crossed] = current[crossed]  # a centroid across a barrier: the node stays on its side
        if len(np.unique(moved, axis=0)) < m:  # two nodes on one point: no Voronoi cell between them
            break
        current = moved
    return best


def gini(values: NDArray[np.float64]) -> float:
    """Gini coefficient of non-negative values: 0 all equal, towards 1 all in one."""
    v = np.sort(np.asarray(values, dtype=np.float64))
    n, total = len(v), v.sum()
    if n == 0 or total <= 0:
        return 0.0
    return float((2 * np.arange(1, n + 1) - n - 1) @ v / (n * total))


def cv(values: NDArray[np.float64]) -> float:
    """Coefficient of variation (standard deviation over mean)."""
    v = np.asarray(values, dtype=np.float64)
    return float(v.std() / v.mean()) if len(v) and v.mean() > 0 else 0.0
