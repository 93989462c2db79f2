"""GNG2D's budget by convergence (``n_iter="auto"``): train until the nodes have settled, then stop.

The rule, checked at the end of every epoch (``epoch_length`` signals):

* the quantization error is measured on a fixed sample of the points
  (:data:`SAMPLE_SIZE` of them, drawn once from the fit's generator after
  every other draw, in proportion to the weights when there are any), so
  the measure moves only when the nodes do;
* training stops at the first epoch end, at least :func:`floor_signals` into
  the training, where that error has improved by less than
  :data:`TOLERANCE` (relative) over the last :data:`WINDOW` epochs (it is
  measured from :data:`WINDOW` epochs before the floor on);
* and at :data:`CEILING_PER_NODE` signals per node at the latest: today's
  fixed default, so ``"auto"`` never trains longer than ``n_iter=None``.

An auto run that stops after ``K`` signals is, bit for bit, the fixed run
``n_iter=K``: the signals, the relocations and the grid's rebuilds are the
same; only the last epoch's relocation is left out, as the paper's loop
leaves it out at its end. docs/parameters.md gives the measurements behind
the constants.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from urbangng._support.signals import query_on_every_core

__all__ = ["CEILING_PER_NODE", "SAMPLE_SIZE", "TOLERANCE", "WINDOW", "ConvergenceWatch", "floor_signals"]

#: The most signals per node an auto budget trains: today's fixed default (``n_iter=None``).
CEILING_PER_NODE = 3000
#: The fewest signals per node before the rule may stop, with the polish (``lloyd_iter > 0``). Without the
#: polish the floor is the ceiling: no earlier stop measured kept today's error (docs/parameters.md).
FLOOR_PER_NODE = 2500
#: Epochs over which the error must improve by at least :data:`TOLERANCE`.
WINDOW = 4
#: Least relative improvement of the sample's error over :data:`WINDOW` epochs that keeps training going.
TOLERANCE = 0.002
#: Points in the fixed sample the error is measured on (all points when there are fewer).
SAMPLE_SIZE = 50_000


def floor_signals(n_nodes: int, lloyd_iter: int) -> int:
    """The fewest signals an auto budget trains for ``n_nodes`` nodes (fewer with a polish after it)."""
    return (FLOOR_PER_NODE if lloyd_iter > 0 else CEILING_PER_NODE) * n_nodes


class ConvergenceWatch:
    """The error of the nodes on a fixed sample, epoch after epoch, and whether it has stopped improving.

    Parameters
    ----------
    points, weights
        The fit's points and (normalised) weights, or None.
    floor : int
        No stop before this many signals.
    rng : numpy.random.Generator
        Draws the sample (after every other draw of the fit, so the signals do not change).
    epoch_length : int
        Signals per epoch: the error is measured from :data:`WINDOW` epochs before the floor on (earlier
        measures could decide nothing).
    """

    def __init__(self, points: NDArray[np.float64], weights: NDArray[np.float64] | None, floor: int,
                 rng: np.random.Generator, epoch_length: int = 1) -> None:
        n = len(points)
        if weights is not None:
            pick = rng.choice(n, size=SAMPLE_SIZE, replace=True, p=weights / weights.sum())
        elif n > SAMPLE_SIZE:
            pick = rng.choice(n, size=SAMPLE_SIZE, replace=False)
        else:
            pick = np.arange(n)
        self.sample = np.ascontiguousarray(points[np.sort(pick)])
        self.floor = floor
        self.first = floor - WINDOW * epoch_length
        self.errors: list[float] = []

    def settled(self, nodes: NDArray[np.float64], signals: int) -> bool:
        """Record the sample's error for ``nodes`` after ``signals`` signals; True once the rule says stop."""
        if signals < self.first:
            return False
        d, _ = query_on_every_core(cKDTree(nodes), self.sample)
        self.errors.append(float(np.mean(d * d)))
        if signals < self.floor or len(self.errors) <= WINDOW:
            return False
        before = self.errors[-1 - WINDOW]
        return before - self.errors[-1] < TOLERANCE * before
