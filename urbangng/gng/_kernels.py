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

from urbangng.gng._grid import clamp_floor, fill_grid, nearest_three, nodes_from_grid, refile, update_hint
from urbangng.gng._sampling import draw_index, to_unit, uniform_index, xoshiro_next

# -------------------------------------------------------------------------- grid
# The search structure is a cell list with a skin, as in molecular dynamics.
# A uniform grid of gx x gy square cells covers the bounding box of the points.
# The nodes' slots are sorted by cell, row-major (pos[p] is the position and
# ids[p] the node of slot p; start[c] .. start[c + 1] are the slots of cell c),
# so the cells of one grid row form one contiguous run and a square of cells is
# scanned as a few linear sweeps. A node keeps its slot while it moves, as long
# as it stays within `skin` cell sides of the cell it is filed in (cell_i,
# cell_j); the search widens every square by the skin, so it stays exact. A
# node that drifts further is refiled alone (refile). The whole grid is sorted
# only when it is built and when many dead nodes are relocated at once.
#
# grid = (x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint)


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
            i, s0, s1, s2, s3 = uniform_index(n, s0, s1, s2, s3)
            r, s0, s1, s2, s3 = xoshiro_next(s0, s1, s2, s3)
            if to_unit(r) >= table[i, 0]:
                i = np.int64(table[i, 1])
            qbuf[b, 0] = points[i, 0]
            qbuf[b, 1] = points[i, 1]
    else:
        for b in range(nbatch):
            i, s0, s1, s2, s3 = uniform_index(n, s0, s1, s2, s3)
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
            j, b0, b1, b2, b3 = draw_index(n, table, b0, b1, b2, b3)
            p = slot[k]
            pos[p, 0] = points[j, 0]
            pos[p, 1] = points[j, 1]
            ci = clamp_floor((points[j, 0] - x0) * inv_cell, gx)
            cj = clamp_floor((points[j, 1] - y0) * inv_cell, gy)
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
        refile(moved[t], x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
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
        refile(w1, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
        refills += 1
    f = (x2 - x0) * inv_cell - cell_i[w2]
    g = (y2 - y0) * inv_cell - cell_j[w2]
    if f < lo or f > hi or g < lo or g > hi:
        refile(w2, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
        refills += 1
    f = (x3 - x0) * inv_cell - cell_i[w3]
    g = (y3 - y0) * inv_cell - cell_j[w3]
    if f < lo or f > hi or g < lo or g > hi:
        refile(w3, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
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
def relocate_at_epoch_end(points, table, local_counter, grid, relocation_rng, nodes, n_relocated, n_refills, epoch):
    """The dead-node relocation ending epoch ``epoch``, for a budget decided epoch by epoch (``n_iter="auto"``).

    The training ran that epoch as its last (no relocation); once the budget
    goes on, this does what :func:`_end_epoch` would have done, with the same
    generator, and copies the grid's positions into ``nodes``.
    """
    dead, moves = _relocate_dead(points, table, local_counter, grid, relocation_rng)
    n_relocated[epoch] = dead
    n_refills[0] += moves
    nodes_from_grid(nodes, grid[7], grid[9])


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
            p1, p2, p3, w1, w2, w3, d1, c, need, _ = nearest_three(
                qx, qy, x0, y0, inv_cell, gx, gy, skin, start, pos, ids, hint)
            update_hint(hint, c, need)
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
                refile(w1, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
                refills += 1
            f = (x2 - x0) * inv_cell - cell_i[w2]
            g = (y2 - y0) * inv_cell - cell_j[w2]
            if f < lo or f > hi or g < lo or g > hi:
                refile(w2, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
                refills += 1
            f = (x3 - x0) * inv_cell - cell_i[w3]
            g = (y3 - y0) * inv_cell - cell_j[w3]
            if f < lo or f > hi or g < lo or g > hi:
                refile(w3, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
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
                drawn[b], a0, a1, a2, a3 = draw_index(n, table, a0, a1, a2, a3)
        else:
            for b in range(nbatch):
                drawn[b], a0, a1, a2, a3 = uniform_index(n, a0, a1, a2, a3)
        for b in prange(nbatch):
            i = drawn[b]
            p1, p2, p3, k1, k2, k3, d1, c, r2, work = nearest_three(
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
            update_hint(hint, cell[b], need[b])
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


def cache_folder() -> str:
    """The folder numba's cache of this module's kernels is in (beside the module, or under NUMBA_CACHE_DIR)."""
    return train_segment._cache._cache_path
