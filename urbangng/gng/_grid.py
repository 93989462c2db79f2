"""The cell list over GNG2D's nodes, and the exact search for the three nearest nodes.

The nodes' slots are sorted by cell with a skin, a node refiled only when it
drifts out of it; :class:`SearchGrid` chooses the grid's resolution by a
measured probe among a few sizes: by the search's work while the cell arrays
are small, by its time on the running CPU once they outgrow a core's cache.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
from numba import njit
from numpy.typing import NDArray

log = logging.getLogger(__name__)


#: Cost of sweeping one grid row, in slots examined, in the cost model that
#: chooses the grid resolution. Weights 4, 8 and 12 gave the same throughput
#: within noise (benchmarks/README.md).
ROW_COST = 4


@njit(cache=True, inline="always")
def clamp_floor(f, g):
    """Clamp floor(f) into [0, g - 1]."""
    if f < 0.0:
        return 0
    i = np.int64(f)
    return i if i < g else g - 1


@njit(cache=True)
def fill_grid(nodes, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j):
    """(Re)file every node in the cell that contains it (a counting sort)."""
    m = nodes.shape[0]
    cursor = np.zeros(gx * gy, np.int64)  # counts, then each cell's next free slot
    for k in range(m):
        i = clamp_floor((nodes[k, 0] - x0) * inv_cell, gx)
        j = clamp_floor((nodes[k, 1] - y0) * inv_cell, gy)
        cell_i[k] = i
        cell_j[k] = j
        cursor[j * gx + i] += 1
    total = 0
    for c in range(gx * gy):
        count = cursor[c]
        start[c] = total
        cursor[c] = total
        total += count
    start[gx * gy] = total
    for k in range(m):
        c = cell_j[k] * gx + cell_i[k]
        p = cursor[c]
        cursor[c] = p + 1
        pos[p, 0] = nodes[k, 0]
        pos[p, 1] = nodes[k, 1]
        ids[p] = k
        slot[k] = p


@njit(cache=True, inline="always")
def swap_slots(p, q, pos, ids, slot):
    """Exchange the contents of slots ``p`` and ``q`` and tell both nodes."""
    x = pos[p, 0]
    y = pos[p, 1]
    k = ids[p]
    pos[p, 0] = pos[q, 0]
    pos[p, 1] = pos[q, 1]
    ids[p] = ids[q]
    pos[q, 0] = x
    pos[q, 1] = y
    ids[q] = k
    slot[ids[p]] = p
    slot[k] = q


@njit(cache=True)
def refile(k, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j):
    """File node ``k`` in the cell that now contains it; returns the cells crossed.

    The slots stay sorted by cell: moving up one cell, the node swaps with the
    last slot of its cell and the boundary to the next cell moves down by one,
    so every cell between the old and the new one shifts by one slot and nothing
    else moves.
    """
    p = slot[k]
    i = clamp_floor((pos[p, 0] - x0) * inv_cell, gx)
    j = clamp_floor((pos[p, 1] - y0) * inv_cell, gy)
    old = cell_j[k] * gx + cell_i[k]
    new = j * gx + i
    cell_i[k] = i
    cell_j[k] = j
    for c in range(old, new):  # upwards: leave cell c through its last slot
        q = start[c + 1] - 1
        if q != p:
            swap_slots(p, q, pos, ids, slot)
            p = q
        start[c + 1] = q
    for c in range(old, new, -1):  # downwards: leave cell c through its first slot
        q = start[c]
        if q != p:
            swap_slots(p, q, pos, ids, slot)
            p = q
        start[c] = q + 1
    return abs(new - old)


@njit(cache=True)
def nodes_from_grid(nodes, pos, slot):
    """Copy every node's position from its slot back into ``nodes``."""
    for k in range(nodes.shape[0]):
        p = slot[k]
        nodes[k, 0] = pos[p, 0]
        nodes[k, 1] = pos[p, 1]


@njit(cache=True, inline="always")
def nearest_three(qx, qy, x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint):
    """Three nearest nodes of (qx, qy), in order; exact, ties to the smaller node id.

    Scans the slots of every cell meeting the square of half-side R + skin around
    the query (cell units). Every node within Chebyshev distance R has then been
    seen, because a node is never more than ``skin`` outside the cell it is filed
    in. R starts at the query cell's hint, so one pass almost always suffices and
    R follows the local node density; when the third node is not inside R, R
    grows and the square is scanned again.

    The best three are kept in order during the scan, by (squared distance, node
    id): one comparison rejects almost every slot, so the selection costs next
    to nothing beyond the distances, and it is exact (no packing of ids into
    distance bits).

    Returns ``(p1, p2, p3, k1, k2, k3, d1, c, need, work)``: the slots and node
    ids of the three, the exact squared distance to the first, the query's cell
    and the squared radius it needed (for :func:`update_hint`), and ``work`` =
    ``ROW_COST`` x rows swept + slots examined, the cost model by which the grid
    resolution is chosen.
    """
    fqx = (qx - x0) * inv_cell
    fqy = (qy - y0) * inv_cell
    c = clamp_floor(fqy, gy) * gx + clamp_floor(fqx, gx)
    widen = skin + 1e-9  # the slack covers rounding in the cell coordinates
    scale = inv_cell * inv_cell * (1.0 + 1e-9)
    rr = np.float64(hint[c])
    need = 1.0
    work = 0
    while True:
        fa = fqx - rr - widen
        fb = fqx + rr + widen
        fc = fqy - rr - widen
        fd = fqy + rr + widen
        ilo = clamp_floor(fa, gx)
        ihi = clamp_floor(fb, gx) + 1
        jlo = clamp_floor(fc, gy)
        jhi = clamp_floor(fd, gy)
        d1 = np.inf
        d2 = np.inf
        d3 = np.inf
        k1 = -1
        k2 = -1
        k3 = -1
        p1 = -1
        p2 = -1
        p3 = -1
        for j in range(jlo, jhi + 1):
            row = j * gx
            a = start[row + ilo]
            b = start[row + ihi]
            work += ROW_COST + (b - a)
            for p in range(a, b):
                dx = pos[p, 0] - qx
                dy = pos[p, 1] - qy
                d = dx * dx + dy * dy
                if d <= d3:
                    k = ids[p]
                    if d < d3 or k < k3:
                        if d < d2 or (d == d2 and k < k2):
                            d3 = d2
                            k3 = k2
                            p3 = p2
                            if d < d1 or (d == d1 and k < k1):
                                d2 = d1
                                k2 = k1
                                p2 = p1
                                d1 = d
                                k1 = k
                                p1 = p
                            else:
                                d2 = d
                                k2 = k
                                p2 = p
                        else:
                            d3 = d
                            k3 = k
                            p3 = p
        if k3 >= 0:
            # d3 in cell units squared, with a margin for rounding: no unseen node
            # (all are farther than rr) can then be closer than the third or tie it.
            need = d3 * scale
            guaranteed = rr * (1.0 - 1e-9)
            # The scanned square is closed, so "<=" is exact; it also ends the
            # search when several nodes sit exactly on the signal (need == 0).
            if need <= guaranteed * guaranteed:
                break
        if fa <= 0.0 and fc <= 0.0 and fb >= gx and fd >= gy:
            break  # the square covers the whole grid: every node has been seen
        if k3 >= 0:
            rr = max(np.sqrt(need) * (1.0 + 1e-6), 1.25 * rr)
        else:
            rr = 2.0 * rr + 0.5
    return p1, p2, p3, k1, k2, k3, d1, c, need, work


@njit(cache=True, inline="always")
def update_hint(hint, c, need):
    """Make cell ``c``'s start radius sticky.

    It shrinks by at most 2% per query and grows at once to 1.1 times the
    radius a query needed, so it tracks the largest recent need and few
    searches scan twice.
    """
    hint[c] = max(0.98 * hint[c], 1.1 * np.sqrt(need))


def new_grid(m, x0, y0, cell, gx, gy, skin):
    """Allocate an empty grid tuple for ``m`` nodes (filled by :func:`fill_grid`).

    ``grid = (x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i,
    cell_j, hint)``; ``hint`` starts at one cell side.
    """
    # 32-bit cell starts, ids and hints: half the cache footprint of the parts
    # read at random, which is what limits the search at 100,000 nodes.
    return (
        float(x0), float(y0), 1.0 / cell, int(gx), int(gy), float(skin),
        np.zeros(gx * gy + 1, np.int32),
        np.zeros((m, 2), np.float64), np.zeros(m, np.int32), np.zeros(m, np.int32),
        np.zeros(m, np.int32), np.zeros(m, np.int32),
        np.ones(gx * gy, np.float32),
    )


@njit(cache=True)
def probe_cost(queries, nodes, grid):
    """File ``nodes`` in ``grid``; mean search work at ``queries`` (0 when there are none)."""
    x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint = grid
    fill_grid(nodes, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
    total = 0
    for q in range(queries.shape[0]):
        p1, p2, p3, k1, k2, k3, d1, c, need, work = nearest_three(
            queries[q, 0], queries[q, 1], x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint)
        update_hint(hint, c, need)
        total += work
    return total / max(queries.shape[0], 1)


@njit(cache=True)
def nearest_three_many(queries, grid):
    """The three nearest nodes (ids, in order) of every query, by the training's own search."""
    x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint = grid
    out = np.empty((queries.shape[0], 3), np.int64)
    for q in range(queries.shape[0]):
        p1, p2, p3, k1, k2, k3, d1, c, need, work = nearest_three(
            queries[q, 0], queries[q, 1], x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint)
        update_hint(hint, c, need)
        out[q, 0] = k1
        out[q, 1] = k2
        out[q, 2] = k3
    return out


#: Grid sizes tried when the search grid is (re)built, in cells per node.
_CELLS_PER_NODE = (0.5, 1.0, 2.0, 4.0, 8.0)


#: While every candidate grid has at most this many cells (8 bytes a cell of
#: starts and hints, read at random: 1 MiB), the probe's count of rows swept
#: and slots examined chooses. Beyond it, what a cell costs depends on the CPU's
#: caches more than on the count: at 100,000 nodes the count chose 8 cells per
#: node, which trained at half the speed of 1 cell per node on a Xeon with 2 MiB
#: of L2 per core, while on an AMD EPYC with 512 KiB of L2 and 32 MiB of L3, 4
#: cells per node was 17% faster than 1 (benchmarks/README.md). So the
#: candidates are then timed on the running CPU, and the fastest is taken.
_CACHE_CELLS = 1 << 17


#: How far (in cell sides) a node may drift outside its cell before it is
#: refiled. Refiling one node costs O(cells crossed), so a thin skin, which
#: keeps the searched squares small, pays (benchmarks/README.md).
_SKIN = 0.1


#: Upper bound on grid cells (start, count and hint arrays: 96 MiB at this size).
_MAX_CELLS = 1 << 22


#: Signals used to measure the cost of a candidate grid.
_PROBE_QUERIES = 2048


class SearchGrid:
    """The cell list of the three-nearest search, resized to the nodes it holds.

    The resolution is chosen by measurement: for each candidate size the search is
    run on a fixed sample of signals and the cheapest grid wins: the fewest rows
    swept and slots examined while every candidate's cell arrays are small
    (``_CACHE_CELLS``), the least time on this CPU beyond. Clustered cities get
    the resolution their dense centre needs without a hand-tuned constant. The
    grid never changes which nodes are found, only how fast (and how often a node
    is refiled: ``n_grid_refills_``, a diagnostic, can differ from run to run
    when the grids are timed).
    """

    def __init__(self, points: NDArray[np.float64], prob: NDArray, alias: NDArray) -> None:
        # Column by column: a reduction along axis 0 of an (N, 2) array is
        # several times slower than two over contiguous columns' strides.
        lo = np.array([points[:, 0].min(), points[:, 1].min()])
        hi = np.array([points[:, 0].max(), points[:, 1].max()])
        span = np.maximum(hi - lo, 1e-9 * max(1.0, float(np.abs(np.concatenate([lo, hi])).max())))
        margin = 1e-6 * span
        self._lo = lo - margin
        self._span = span + 2 * margin
        # Fixed probe signals (seeded apart from the user's stream: the grid only
        # affects speed, never results).
        probe_rng = np.random.default_rng(0x5EED)
        idx = probe_rng.integers(0, len(points), _PROBE_QUERIES)
        if prob.shape[0]:  # weighted: the same alias draw as the signals
            coin = probe_rng.random(_PROBE_QUERIES)
            idx = np.where(coin < prob[idx], idx, alias[idx])
        self._probe = np.ascontiguousarray(points[idx])

    def _geometry(self, n_cells: float) -> tuple[float, int, int]:
        w, h = float(self._span[0]), float(self._span[1])
        cell = math.sqrt(w * h / max(n_cells, 1.0))
        cell = max(cell, w / 4096.0, h / 4096.0)  # keep each side <= 4096 cells
        gx = max(1, math.ceil(w / cell))
        gy = max(1, math.ceil(h / cell))
        return cell, gx, gy

    def rebuild(self, nodes: NDArray[np.float64]) -> None:
        """Choose the cheapest grid for the current nodes and file them in it."""
        m = nodes.shape[0]
        timed = _CELLS_PER_NODE[-1] * m > _CACHE_CELLS
        best = None
        for per_node in _CELLS_PER_NODE:
            cell, gx, gy = self._geometry(min(per_node * m, _MAX_CELLS))
            grid = new_grid(m, self._lo[0], self._lo[1], cell, gx, gy, _SKIN)
            if timed:  # filed, then timed: the count of rows and slots is not what decides here
                probe_cost(self._probe[:0], nodes, grid)
                cost = self._seconds(grid)
            else:
                cost = probe_cost(self._probe, nodes, grid)
            if best is None or cost < best[0]:
                best = (cost, grid)
        self.tuple = best[1]
        probe_cost(self._probe[:0], nodes, self.tuple)  # refile in the chosen grid
        log.debug("search grid %d x %d cells, probe cost %.3g%s", self.tuple[3], self.tuple[4], best[0],
                  " s" if timed else "")

    def _seconds(self, grid: tuple) -> float:
        """Time of the training's search at the probe's signals in ``grid`` (filed), the better of two runs."""
        runs = []
        for _ in range(2):
            began = time.perf_counter()
            nearest_three_many(self._probe, grid)
            runs.append(time.perf_counter() - began)
        return min(runs)
