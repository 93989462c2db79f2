"""Numba kernels of the GNG2D training phase.

Everything here works on plain arrays. The estimator in :mod:`urbangng.gng.estimator`
owns validation, defaults and the public attributes; this module owns speed.

Four pieces make one signal cheap:

* a xoshiro256** generator whose state lives in four local ``uint64`` variables,
  so drawing a signal costs a few nanoseconds and the stream is the same on every
  machine and numba version (``numpy.random`` inside numba is neither);
* Walker/Vose alias tables, so a weighted draw is O(1) instead of a binary search
  over the cumulative weights; each vertex's keep probability and alias sit side
  by side in one row, so a draw reads one cache line, not two;
* a cell list with a skin over the nodes: the nodes' slots are sorted by cell
  (row-major), so a square of cells is scanned as a few contiguous runs, and a
  node keeps its slot while it stays within ``skin`` cell sides of its cell.
  When it drifts further, only that node is refiled: its slot is carried
  across the cells between its old and its new cell, one swap per cell, so a
  refiling costs O(cells crossed) rather than a sort of the whole grid;
* an exact expanding-square search for the three nearest nodes, started from a
  sticky per-cell radius hint, with the selection of the best three folded
  into the scan. Ties in distance go to the smaller node index, so the result
  never depends on the grid: the grid resolution only changes speed.

Numba passes arrays into a non-inlined call with reference counting that costs
about 150 ns per call here, so the search is inlined into the training loop; only
the rare refiling is an ordinary call.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

_INV_2_53 = 1.0 / 9007199254740992.0
#: Cost of sweeping one grid row, in slots examined, in the cost model that
#: chooses the grid resolution. Weights 4, 8 and 12 gave the same throughput
#: within noise (benchmarks/README.md).
ROW_COST = 4
_U5 = np.uint64(5)
_U9 = np.uint64(9)
_U7 = np.uint64(7)
_U57 = np.uint64(57)
_U17 = np.uint64(17)
_U45 = np.uint64(45)
_U19 = np.uint64(19)
_U11 = np.uint64(11)


# --------------------------------------------------------------------------- RNG
@njit(cache=True, inline="always")
def _xoshiro_next(s0, s1, s2, s3):
    """One step of xoshiro256**: returns (result, new state)."""
    x = s1 * _U5
    result = ((x << _U7) | (x >> _U57)) * _U9
    t = s1 << _U17
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << _U45) | (s3 >> _U19)
    return result, s0, s1, s2, s3


@njit(cache=True, inline="always")
def _to_unit(r):
    """Map a 64-bit integer to a float in [0, 1) with 53 random bits."""
    return np.float64(r >> _U11) * _INV_2_53


@njit(cache=True, inline="always")
def _uniform_index(n, s0, s1, s2, s3):
    """A uniform index in [0, n) from one generator step."""
    r, s0, s1, s2, s3 = _xoshiro_next(s0, s1, s2, s3)
    i = np.int64(_to_unit(r) * n)
    if i >= n:  # guard against rounding up at the very top of [0, 1)
        i = n - 1
    return i, s0, s1, s2, s3


@njit(cache=True, inline="always")
def _draw_index(n, table, s0, s1, s2, s3):
    """Draw a vertex index: uniform when ``table`` is empty, else by the alias table."""
    i, s0, s1, s2, s3 = _uniform_index(n, s0, s1, s2, s3)
    if table.shape[0] > 0:
        r, s0, s1, s2, s3 = _xoshiro_next(s0, s1, s2, s3)
        if _to_unit(r) >= table[i, 0]:
            i = np.int64(table[i, 1])
    return i, s0, s1, s2, s3


@njit(cache=True)
def build_alias_table(weights):
    """Vose's alias method: O(N) tables for O(1) draws proportional to ``weights``.

    Returns ``(prob, alias)``: draw ``i`` uniformly, keep it with probability
    ``prob[i]``, otherwise take ``alias[i]``.
    """
    n = weights.shape[0]
    total = 0.0
    for i in range(n):
        total += weights[i]
    scaled = np.empty(n, np.float64)
    for i in range(n):
        scaled[i] = weights[i] * n / total
    prob = np.ones(n, np.float64)
    alias = np.arange(n).astype(np.int64)
    small = np.empty(n, np.int64)
    large = np.empty(n, np.int64)
    ns = 0
    nl = 0
    for i in range(n):
        if scaled[i] < 1.0:
            small[ns] = i
            ns += 1
        else:
            large[nl] = i
            nl += 1
    while ns > 0 and nl > 0:
        ns -= 1
        lo = small[ns]
        hi = large[nl - 1]
        prob[lo] = scaled[lo]
        alias[lo] = hi
        scaled[hi] = (scaled[hi] + scaled[lo]) - 1.0
        if scaled[hi] < 1.0:
            nl -= 1
            small[ns] = hi
            ns += 1
    # Whatever is left has a scaled weight of 1 up to rounding: keep it always.
    # A zero-weight vertex always ends in `small` with prob 0, so it is never drawn.
    return prob, alias


def draw_table(prob: np.ndarray, alias: np.ndarray) -> np.ndarray:
    """The alias table as the kernels read it: row ``i`` is ``(prob[i], alias[i])``.

    Both go in one float64 row so that a draw reads one cache line; an index
    below 2**53 is exact as a float64. Empty tables (unweighted draws) stay
    empty, of shape (0, 2).
    """
    return np.ascontiguousarray(np.column_stack([prob, alias.astype(np.float64)]), dtype=np.float64)


# -------------------------------------------------------------------------- grid
# The search structure is a cell list with a skin, as in molecular dynamics.
# A uniform grid of gx x gy square cells covers the bounding box of the points.
# The nodes' slots are sorted by cell, row-major (pos[p] is the position and
# ids[p] the node of slot p; start[c] .. start[c + 1] are the slots of cell c),
# so the cells of one grid row form one contiguous run and a square of cells is
# scanned as a few linear sweeps. A node keeps its slot while it moves, as long
# as it stays within `skin` cell sides of the cell it is filed in (cell_i,
# cell_j); the search widens every square by the skin, so it stays exact. A
# node that drifts further is refiled alone (_refile). The whole grid is sorted
# only when it is built and when many dead nodes are relocated at once.
#
# grid = (x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint)


@njit(cache=True, inline="always")
def _clamp_floor(f, g):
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
        i = _clamp_floor((nodes[k, 0] - x0) * inv_cell, gx)
        j = _clamp_floor((nodes[k, 1] - y0) * inv_cell, gy)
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
def _swap_slots(p, q, pos, ids, slot):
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
def _refile(k, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j):
    """File node ``k`` in the cell that now contains it; returns the cells crossed.

    The slots stay sorted by cell: moving up one cell, the node swaps with the
    last slot of its cell and the boundary to the next cell moves down by one,
    so every cell between the old and the new one shifts by one slot and nothing
    else moves.
    """
    p = slot[k]
    i = _clamp_floor((pos[p, 0] - x0) * inv_cell, gx)
    j = _clamp_floor((pos[p, 1] - y0) * inv_cell, gy)
    old = cell_j[k] * gx + cell_i[k]
    new = j * gx + i
    cell_i[k] = i
    cell_j[k] = j
    for c in range(old, new):  # upwards: leave cell c through its last slot
        q = start[c + 1] - 1
        if q != p:
            _swap_slots(p, q, pos, ids, slot)
            p = q
        start[c + 1] = q
    for c in range(old, new, -1):  # downwards: leave cell c through its first slot
        q = start[c]
        if q != p:
            _swap_slots(p, q, pos, ids, slot)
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
def _nearest_three(qx, qy, x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint):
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
    and the squared radius it needed (for :func:`_update_hint`), and ``work`` =
    ``ROW_COST`` x rows swept + slots examined, the cost model by which the grid
    resolution is chosen.
    """
    fqx = (qx - x0) * inv_cell
    fqy = (qy - y0) * inv_cell
    c = _clamp_floor(fqy, gy) * gx + _clamp_floor(fqx, gx)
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
        ilo = _clamp_floor(fa, gx)
        ihi = _clamp_floor(fb, gx) + 1
        jlo = _clamp_floor(fc, gy)
        jhi = _clamp_floor(fd, gy)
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
def _update_hint(hint, c, need):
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
        p1, p2, p3, k1, k2, k3, d1, c, need, work = _nearest_three(
            queries[q, 0], queries[q, 1], x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint)
        _update_hint(hint, c, need)
        total += work
    return total / max(queries.shape[0], 1)


@njit(cache=True)
def nearest_three_many(queries, grid):
    """The three nearest nodes (ids, in order) of every query, by the training's own search."""
    x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint = grid
    out = np.empty((queries.shape[0], 3), np.int64)
    for q in range(queries.shape[0]):
        p1, p2, p3, k1, k2, k3, d1, c, need, work = _nearest_three(
            queries[q, 0], queries[q, 1], x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint)
        _update_hint(hint, c, need)
        out[q, 0] = k1
        out[q, 1] = k2
        out[q, 2] = k3
    return out


# ---------------------------------------------------------------------- training
#: Signals drawn and gathered ahead of processing. The draws do not depend on the
#: training state, so gathering them in a tight loop lets the memory system fetch
#: many random points at once instead of stalling on each in turn.
_BATCH = 256


@njit(cache=True, inline="always")
def _gather(points, table, qbuf, nbatch, s0, s1, s2, s3):
    """Draw ``nbatch`` signals into ``qbuf``; the weighted test sits outside the loop."""
    n = points.shape[0]
    if table.shape[0] > 0:
        for b in range(nbatch):
            i, s0, s1, s2, s3 = _uniform_index(n, s0, s1, s2, s3)
            r, s0, s1, s2, s3 = _xoshiro_next(s0, s1, s2, s3)
            if _to_unit(r) >= table[i, 0]:
                i = np.int64(table[i, 1])
            qbuf[b, 0] = points[i, 0]
            qbuf[b, 1] = points[i, 1]
    else:
        for b in range(nbatch):
            i, s0, s1, s2, s3 = _uniform_index(n, s0, s1, s2, s3)
            qbuf[b, 0] = points[i, 0]
            qbuf[b, 1] = points[i, 1]
    return s0, s1, s2, s3


@njit(cache=True)
def _relocate_dead(points, table, local_counter, grid, rng):
    """Move every node with no win to a vertex drawn like a signal; reset the counters.

    ``rng`` is the relocation generator's state, advanced in place. Returns the
    number of nodes moved and the number of refilings (one per node, or one for
    a sort of the whole grid). When refiling the nodes one by one would cross
    more cells than sorting the whole grid costs, the grid is sorted instead:
    the slot order never changes a result, only the speed.
    """
    x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint = grid
    n = points.shape[0]
    m = local_counter.shape[0]
    b0 = rng[0]
    b1 = rng[1]
    b2 = rng[2]
    b3 = rng[3]
    moved = np.empty(m, np.int64)
    dead = 0
    crossing = 0
    for k in range(m):
        if local_counter[k] == 0:
            j, b0, b1, b2, b3 = _draw_index(n, table, b0, b1, b2, b3)
            p = slot[k]
            pos[p, 0] = points[j, 0]
            pos[p, 1] = points[j, 1]
            ci = _clamp_floor((points[j, 0] - x0) * inv_cell, gx)
            cj = _clamp_floor((points[j, 1] - y0) * inv_cell, gy)
            crossing += abs((cj - cell_j[k]) * gx + (ci - cell_i[k]))
            moved[dead] = k
            dead += 1
        local_counter[k] = 0
    rng[0] = b0
    rng[1] = b1
    rng[2] = b2
    rng[3] = b3
    if dead == 0:
        return 0, 0
    if crossing > m + gx * gy:
        nodes = np.empty((m, 2), np.float64)
        nodes_from_grid(nodes, pos, slot)
        fill_grid(nodes, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
        return dead, 1
    for t in range(dead):
        _refile(moved[t], x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
    return dead, dead


@njit(cache=True, inline="always")
def _move_three(qx, qy, p1, p2, p3, w1, w2, w3, ew, en,
                x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j):
    """The paper's update: the winner moves by ``ew``, the other two by ``en``.

    All three move before any is refiled, because a refiling moves other
    nodes' slots. Returns the number of nodes refiled.
    """
    x = pos[p1, 0]
    y = pos[p1, 1]
    x1 = x + ew * (qx - x)
    y1 = y + ew * (qy - y)
    pos[p1, 0] = x1
    pos[p1, 1] = y1
    x = pos[p2, 0]
    y = pos[p2, 1]
    x2 = x + en * (qx - x)
    y2 = y + en * (qy - y)
    pos[p2, 0] = x2
    pos[p2, 1] = y2
    x = pos[p3, 0]
    y = pos[p3, 1]
    x3 = x + en * (qx - x)
    y3 = y + en * (qy - y)
    pos[p3, 0] = x3
    pos[p3, 1] = y3
    lo = -skin
    hi = 1.0 + skin
    refills = 0
    f = (x1 - x0) * inv_cell - cell_i[w1]
    g = (y1 - y0) * inv_cell - cell_j[w1]
    if f < lo or f > hi or g < lo or g > hi:
        _refile(w1, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
        refills += 1
    f = (x2 - x0) * inv_cell - cell_i[w2]
    g = (y2 - y0) * inv_cell - cell_j[w2]
    if f < lo or f > hi or g < lo or g > hi:
        _refile(w2, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
        refills += 1
    f = (x3 - x0) * inv_cell - cell_i[w3]
    g = (y3 - y0) * inv_cell - cell_j[w3]
    if f < lo or f > hi or g < lo or g > hi:
        _refile(w3, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
        refills += 1
    return refills


@njit(cache=True, inline="always")
def _steps(t, n_iter, eps_winner, eps_neighbor, final_step_ratio):
    """Step sizes at signal ``t`` (a multiple of 1024 under a decaying schedule)."""
    factor = final_step_ratio ** (np.float64(t) / n_iter) if final_step_ratio != 1.0 else 1.0
    return eps_winner * factor, eps_neighbor * factor


@njit(cache=True)
def _segment_start(t_start, n_iter, epoch_length, eps_winner, eps_neighbor, final_step_ratio, qe_sum):
    """A segment's step sizes, epoch, signals left in the epoch and the epoch's error so far.

    The epoch's error is summed in a local and stored at the epoch's end, in
    the same order as one running sum: an epoch split across segments adds up
    bit for bit the same.
    """
    ew, en = _steps(t_start - (t_start % 1024), n_iter, eps_winner, eps_neighbor, final_step_ratio)
    epoch = t_start // epoch_length
    until_epoch_end = epoch_length - (t_start % epoch_length)
    qe = qe_sum[epoch] if epoch < qe_sum.shape[0] else 0.0
    return ew, en, epoch, until_epoch_end, qe


@njit(cache=True)
def _end_epoch(points, table, local_counter, grid, relocation_rng, qe_sum, n_relocated, epoch, qe, t, n_iter):
    """Store epoch ``epoch``'s error and, unless signal ``t`` ends training, relocate the dead.

    Returns the number of refilings.
    """
    qe_sum[epoch] = qe
    if t + 1 >= n_iter:
        return 0
    dead, moves = _relocate_dead(points, table, local_counter, grid, relocation_rng)
    n_relocated[epoch] = dead
    return moves


@njit(cache=True)
def _end_segment(nodes, grid, qe_sum, epoch, qe, n_refills, refills, signal_rng, a0, a1, a2, a3):
    """Store what a segment leaves: the open epoch's error, the nodes, the counts, the generator."""
    if epoch < qe_sum.shape[0]:
        qe_sum[epoch] = qe
    nodes_from_grid(nodes, grid[7], grid[9])
    n_refills[0] += refills
    signal_rng[0] = a0
    signal_rng[1] = a1
    signal_rng[2] = a2
    signal_rng[3] = a3


@njit(cache=True)
def train_segment(
    points,
    table,
    nodes,
    local_counter,
    grid,
    signal_rng,
    relocation_rng,
    t_start,
    t_stop,
    n_iter,
    epoch_length,
    eps_winner,
    eps_neighbor,
    final_step_ratio,
    qe_sum,
    n_relocated,
    n_refills,
):
    """Run signals ``t_start .. t_stop - 1`` of the GNG2D training phase in place.

    One signal is one step of the paper's loop: draw a vertex (uniformly, or by the
    alias table when ``table`` is not empty), find the three nearest nodes, count a
    win for the first, move the first by ``eps_winner`` and the other two by
    ``eps_neighbor`` towards the signal. After every ``epoch_length``-th signal
    (except the very last, which ends training) every node with no win in the epoch
    is moved to a vertex drawn like a signal, and all counters restart at zero.

    The grid must hold ``nodes`` on entry (:func:`fill_grid`); during the segment
    the positions live in the grid's slots, and ``nodes`` receives them at the end.

    Signals come from the generator state ``signal_rng`` and relocations from
    ``relocation_rng``; each is consumed in order, so splitting a run into
    segments or batches never changes the result. The step sizes at signal ``t``
    are the base steps times ``final_step_ratio ** (t_block / n_iter)`` with
    ``t_block`` = ``t`` rounded down to a multiple of 1024; a ratio of 1 is the
    paper's constant schedule.

    ``qe_sum[e]`` accumulates, for epoch ``e``, the squared distance from each
    signal to its winner before the winner moves; ``n_relocated[e]`` receives the
    number of dead nodes relocated at the end of epoch ``e``; ``n_refills[0]``
    counts refilings (a node carried to another cell's slots, or the whole grid
    sorted after relocations).
    """
    x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint = grid
    lo = -skin
    hi = 1.0 + skin
    a0, a1, a2, a3 = signal_rng[0], signal_rng[1], signal_rng[2], signal_rng[3]
    decay = final_step_ratio != 1.0
    ew, en, epoch, until_epoch_end, qe = _segment_start(
        t_start, n_iter, epoch_length, eps_winner, eps_neighbor, final_step_ratio, qe_sum)
    qbuf = np.empty((_BATCH, 2), np.float64)
    refills = 0
    t = t_start
    while t < t_stop:
        nbatch = min(_BATCH, t_stop - t)
        a0, a1, a2, a3 = _gather(points, table, qbuf, nbatch, a0, a1, a2, a3)
        for b in range(nbatch):
            if decay and (t & 1023) == 0:
                ew, en = _steps(t, n_iter, eps_winner, eps_neighbor, final_step_ratio)
            qx = qbuf[b, 0]
            qy = qbuf[b, 1]
            p1, p2, p3, w1, w2, w3, d1, c, need, _ = _nearest_three(
                qx, qy, x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint)
            _update_hint(hint, c, need)
            qe += d1
            local_counter[w1] += 1
            # _move_three, written out: IR inlining of the helper here measured
            # 10% slower in training at 1,000 nodes.
            x = pos[p1, 0]
            y = pos[p1, 1]
            x1 = x + ew * (qx - x)
            y1 = y + ew * (qy - y)
            pos[p1, 0] = x1
            pos[p1, 1] = y1
            x = pos[p2, 0]
            y = pos[p2, 1]
            x2 = x + en * (qx - x)
            y2 = y + en * (qy - y)
            pos[p2, 0] = x2
            pos[p2, 1] = y2
            x = pos[p3, 0]
            y = pos[p3, 1]
            x3 = x + en * (qx - x)
            y3 = y + en * (qy - y)
            pos[p3, 0] = x3
            pos[p3, 1] = y3
            f = (x1 - x0) * inv_cell - cell_i[w1]
            g = (y1 - y0) * inv_cell - cell_j[w1]
            if f < lo or f > hi or g < lo or g > hi:
                _refile(w1, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
                refills += 1
            f = (x2 - x0) * inv_cell - cell_i[w2]
            g = (y2 - y0) * inv_cell - cell_j[w2]
            if f < lo or f > hi or g < lo or g > hi:
                _refile(w2, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
                refills += 1
            f = (x3 - x0) * inv_cell - cell_i[w3]
            g = (y3 - y0) * inv_cell - cell_j[w3]
            if f < lo or f > hi or g < lo or g > hi:
                _refile(w3, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
                refills += 1
            until_epoch_end -= 1
            if until_epoch_end == 0:
                refills += _end_epoch(points, table, local_counter, grid, relocation_rng, qe_sum, n_relocated,
                                      epoch, qe, t, n_iter)
                qe = 0.0
                epoch += 1
                until_epoch_end = epoch_length
            t += 1
    _end_segment(nodes, grid, qe_sum, epoch, qe, n_refills, refills, signal_rng, a0, a1, a2, a3)


@njit(cache=True, parallel=True)
def train_segment_batched(
    points,
    table,
    nodes,
    local_counter,
    grid,
    signal_rng,
    relocation_rng,
    t_start,
    t_stop,
    n_iter,
    epoch_length,
    eps_winner,
    eps_neighbor,
    final_step_ratio,
    qe_sum,
    n_relocated,
    n_refills,
    batch,
):
    """:func:`train_segment` in the batch-synchronous mode (``GNG2D(n_jobs > 1)``).

    The signals are the same, drawn in the same order. They are taken ``batch``
    at a time (a batch never spans an epoch's end): the three nearest nodes of
    every signal of a batch are found in parallel against the node positions
    as they were when the batch began, and then the moves are applied one
    signal after another, in order, to the nodes' current positions. The
    search is a pure function of the frozen nodes, so the result is the same
    for any number of threads; it is not the serial result, because within a
    batch a signal does not see the moves of the signals before it. The
    error added to ``qe_sum`` is the squared distance to the winner's frozen
    position.
    """
    x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint = grid
    n = points.shape[0]
    a0, a1, a2, a3 = signal_rng[0], signal_rng[1], signal_rng[2], signal_rng[3]
    decay = final_step_ratio != 1.0
    ew, en, epoch, until_epoch_end, qe = _segment_start(
        t_start, n_iter, epoch_length, eps_winner, eps_neighbor, final_step_ratio, qe_sum)
    drawn = np.empty(batch, np.int64)
    found = np.empty((batch, 3), np.int64)
    dist = np.empty(batch, np.float64)
    cell = np.empty(batch, np.int64)
    need = np.empty(batch, np.float64)
    refills = 0
    t = t_start
    while t < t_stop:
        nbatch = min(batch, t_stop - t, until_epoch_end)
        if table.shape[0] > 0:
            for b in range(nbatch):
                drawn[b], a0, a1, a2, a3 = _draw_index(n, table, a0, a1, a2, a3)
        else:
            for b in range(nbatch):
                drawn[b], a0, a1, a2, a3 = _uniform_index(n, a0, a1, a2, a3)
        for b in prange(nbatch):
            i = drawn[b]
            p1, p2, p3, k1, k2, k3, d1, c, r2, work = _nearest_three(
                points[i, 0], points[i, 1], x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint)
            found[b, 0] = k1
            found[b, 1] = k2
            found[b, 2] = k3
            dist[b] = d1
            cell[b] = c
            need[b] = r2
        for b in range(nbatch):
            if decay and (t & 1023) == 0:
                ew, en = _steps(t, n_iter, eps_winner, eps_neighbor, final_step_ratio)
            _update_hint(hint, cell[b], need[b])
            i = drawn[b]
            w1 = found[b, 0]
            w2 = found[b, 1]
            w3 = found[b, 2]
            qe += dist[b]
            local_counter[w1] += 1
            refills += _move_three(points[i, 0], points[i, 1], slot[w1], slot[w2], slot[w3], w1, w2, w3, ew, en,
                                   x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j)
            until_epoch_end -= 1
            if until_epoch_end == 0:
                refills += _end_epoch(points, table, local_counter, grid, relocation_rng, qe_sum, n_relocated,
                                      epoch, qe, t, n_iter)
                qe = 0.0
                epoch += 1
                until_epoch_end = epoch_length
            t += 1
    _end_segment(nodes, grid, qe_sum, epoch, qe, n_refills, refills, signal_rng, a0, a1, a2, a3)
