"""The optional final polish of GNG2D's nodes: exact Lloyd (k-means) iterations.

GNG2D's online steps leave every node a little off the centroid of the points
it wins: with constant steps a node keeps jittering around it, and the moves of
the second and third nearest nodes pull nodes towards their neighbours' cells.
A Lloyd iteration moves each node to the exact (weighted) centroid of the
points nearest to it, which can only lower the quantization error; from
GNG2D's nodes a few iterations close most of the gap to full k-means
(docs/quality.md has the figures).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from urbangng._support.signals import query_on_every_core

__all__ = ["lloyd_polish"]


def lloyd_polish(
    points: NDArray[np.float64],
    weights: NDArray[np.float64] | None,
    nodes: NDArray[np.float64],
    max_iter: int,
) -> int:
    """Move ``nodes`` (in place) by up to ``max_iter`` exact Lloyd iterations; return the number run.

    One iteration assigns every point to its nearest node (KD-tree) and moves
    each node to the weighted centroid of its points. A node with no point of
    positive weight stays where it is. The iterations stop early when an
    assignment is the one before it: the nodes are then a fixed point of
    Lloyd's map, and that last assignment (which moves nothing) is not
    counted. So nodes that are already a fixed point take one iteration.

    Parameters
    ----------
    points : ndarray of shape (N, 2)
    weights : ndarray of shape (N,) or None
        Non-negative point weights; None weighs every point alike.
    nodes : ndarray of shape (M, 2)
        Moved in place.
    max_iter : int
        At most this many iterations, >= 0.

    Returns
    -------
    int
        Iterations run, fewer than ``max_iter`` when converged (the repeated last assignment not counted).
    """
    m = len(nodes)
    previous = None
    for done in range(max_iter):
        # Every point's nearest node: the query threads over the points, and
        # each point's answer does not depend on the threads, so the result
        # is the same bit for bit on any machine with the same build.
        _, owner = query_on_every_core(cKDTree(nodes), points)
        if previous is not None and np.array_equal(owner, previous):
            return done
        mass = np.bincount(owner, weights=weights, minlength=m)
        has = mass > 0
        for axis in (0, 1):
            moment = np.bincount(owner, weights=points[:, axis] if weights is None else points[:, axis] * weights,
                                 minlength=m)
            nodes[has, axis] = moment[has] / mass[has]
        previous = owner
    return max_iter
