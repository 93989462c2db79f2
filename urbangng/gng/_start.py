"""GNG2D's spread start: the nodes begin spread over the points, as far apart as a sample of them allows."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from urbangng._support.signals import query_on_every_core

#: Neighbours counted for the local point density of ``init="spread"``.
_SPREAD_NEIGHBOURS = 8


#: Points per node of the subsample on which ``init="spread"`` estimates the
#: local density (all points when there are fewer).
_SPREAD_SAMPLE_PER_NODE = 32


def spread_start(
    pts: NDArray[np.float64], w: NDArray[np.float64] | None, m: int, rng: np.random.Generator
) -> NDArray[np.int64]:
    """Indices of ``m`` distinct start points whose density is ~ sqrt(signal density).

    The local density of points near point i is about k / (pi r_i^2), with r_i
    the distance to its k-th nearest neighbour. Drawing i with probability
    proportional to r_i * sqrt(w_i) therefore places start nodes with density
    proportional to the square root of the signal density: the density of a
    quantizer with the least mean squared error in the plane (Zador/Gersho).
    Online training moves nodes only locally, so starting there rather than at
    density-proportional samples avoids a local optimum with too many nodes in
    the dense districts.

    With more than ``32 * m`` points (with positive weight), r_i is measured in
    a uniform subsample of ``32 * m`` of them, drawn from ``rng``, and the start
    points are drawn from that subsample. A uniform subsample thins the density
    everywhere by the same factor, so r_i grows by the same factor everywhere
    and the drawing probabilities keep their proportions; the density is then
    resolved at about a thirtieth of a node's share of the points, finer than
    the start needs, and the start costs O(m log m) instead of a neighbour
    query over every point.
    """
    eligible = len(pts) if w is None else int(np.count_nonzero(w > 0))
    size = _SPREAD_SAMPLE_PER_NODE * m
    if eligible > size:
        pool = len(pts) if w is None else np.flatnonzero(w > 0)  # choice(n) draws as choice(arange(n))
        sample = np.sort(rng.choice(pool, size=size, replace=False))
    else:
        sample = np.arange(len(pts))
    sub = pts[sample]
    k = min(_SPREAD_NEIGHBOURS, len(sub) - 1)
    tree = cKDTree(sub)
    # Asked in the tree's own order, neighbouring queries walk the same leaves (20% faster); only the
    # (k + 1)-th distance (the point itself is the first) is kept.
    order = tree.indices
    r = np.empty(len(sub))
    r[order] = query_on_every_core(tree, sub[order], k=[k + 1])[0][:, 0]
    r = np.where(r > 0, r, r[r > 0].min() if (r > 0).any() else 1.0)
    score = r if w is None else r * np.sqrt(w[sample])
    return sample[rng.choice(len(sample), size=m, replace=False, p=score / score.sum())]
