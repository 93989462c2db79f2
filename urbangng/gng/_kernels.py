"""Numba kernels of the GNG2D training phase.

Everything here works on plain arrays. The estimator in :mod:`urbangng.gng.estimator`
owns validation, defaults and the public attributes; this module owns speed.

Three pieces make one signal cheap:

* a xoshiro256** generator whose state lives in four local ``uint64`` variables,
  so drawing a signal costs a few nanoseconds and the stream is the same on every
  machine and numba version (``numpy.random`` inside numba is neither);
* Walker/Vose alias tables, so a weighted draw is O(1) instead of a binary search
  over the cumulative weights;
* a cell list with a skin over the nodes (contiguous per grid row, refiled only
  when a node drifts out of its cell's skin) and an exact expanding-square
  search for the three nearest nodes, started from a per-cell radius hint.
  Ties in distance go to the smaller node index, so the result never depends on
  the grid: the grid resolution only changes speed.

Numba passes arrays into a non-inlined call with reference counting that costs
about 150 ns per call here, so the search is inlined into the training loop.
"""

from __future__ import annotations

import numpy as np
from numba import njit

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
def _draw_index(n, prob, alias, s0, s1, s2, s3):
    """Draw a vertex index: uniform when ``prob`` is empty, else by the alias table."""
    r, s0, s1, s2, s3 = _xoshiro_next(s0, s1, s2, s3)
    i = np.int64(_to_unit(r) * n)
    if i >= n:  # guard against rounding up at the very top of [0, 1)
        i = n - 1
    if prob.shape[0] > 0:
        r, s0, s1, s2, s3 = _xoshiro_next(s0, s1, s2, s3)
        if _to_unit(r) >= prob[i]:
            i = alias[i]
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


# -------------------------------------------------------------------------- grid
# The search structure is a cell list with a skin, as in molecular dynamics.
# A uniform grid of gx x gy square cells covers the bounding box of the points.
# The nodes are stored sorted by cell in flat arrays (cx, cy, ck: position and
# node id per slot; start[c] .. start[c + 1] are the slots of cell c), so the
# cells of one grid row form one contiguous run and a square of cells is scanned
# as a few linear sweeps. A node keeps its slot while it moves, as long as it
# stays within `skin` cell sides of the cell it was filed in; the search widens
# every square by the skin, so it stays exact. Only when a node drifts further
# (or after dead nodes are relocated) is the list refiled: a counting sort,
# O(M + cells), done in place.
#
# grid = (x0, y0, inv_cell, gx, gy, skin, start, cx, cy, ck, slot, cell_i, cell_j, count)


@njit(cache=True, inline="always")
def _clamp_floor(f, g):
    """Clamp floor(f) into [0, g - 1]."""
    if f < 0.0:
        return 0
    i = np.int64(f)
    return i if i < g else g - 1


@njit(cache=True)
def fill_grid(nodes, x0, y0, inv_cell, gx, gy, start, cx, cy, ck, slot, cell_i, cell_j, count):
    """(Re)file every node in the cell that contains it (counting sort, in place)."""
    m = nodes.shape[0]
    count[:] = 0
    for k in range(m):
        i = _clamp_floor((nodes[k, 0] - x0) * inv_cell, gx)
        j = _clamp_floor((nodes[k, 1] - y0) * inv_cell, gy)
        cell_i[k] = i
        cell_j[k] = j
        count[j * gx + i] += 1
    total = 0
    for c in range(gx * gy):
        start[c] = total
        total += count[c]
    start[gx * gy] = total
    # count[] becomes the fill cursor of each cell.
    for c in range(gx * gy):
        count[c] = start[c]
    for k in range(m):
        c = cell_j[k] * gx + cell_i[k]
        p = count[c]
        count[c] = p + 1
        cx[p] = nodes[k, 0]
        cy[p] = nodes[k, 1]
        ck[p] = k
        slot[k] = p


@njit(cache=True, inline="always")
def _place_node(k, tx, ty, nodes, x0, y0, inv_cell, skin, cx, cy, slot, cell_i, cell_j):
    """Put node ``k`` at (tx, ty); returns True when it left its cell's skin."""
    nodes[k, 0] = tx
    nodes[k, 1] = ty
    p = slot[k]
    cx[p] = tx
    cy[p] = ty
    fx = (tx - x0) * inv_cell - cell_i[k]
    fy = (ty - y0) * inv_cell - cell_j[k]
    return fx < -skin or fx > 1.0 + skin or fy < -skin or fy > 1.0 + skin


@njit(cache=True, inline="always")
def nearest_three(qx, qy, nodes, x0, y0, inv_cell, gx, gy, skin, start, cx, cy, ck, hint, bufd, bufi, id_bits):
    """Three nearest nodes of (qx, qy), in order; exact, ties to the smaller node id.

    Scans the slots of every cell meeting the square of half-side R + skin around
    the query (cell units). Every node within Chebyshev distance R has then been
    seen, because a node is never more than ``skin`` outside the cell it is filed
    in. R starts at the radius the last search from the query's cell needed
    (``hint``), so one pass almost always suffices and R follows the local node
    density; when the third node is not inside R, R grows and the square is
    scanned again.

    The best three are picked without branches: each squared distance's lowest
    ``id_bits`` mantissa bits are replaced by the node id and the resulting
    int64 keys (ordered like the distances, as IEEE doubles >= 0 are) pass a
    min/max insertion network. Distances equal to 1 part in 2**(52 - id_bits)
    (1e-9 or finer for up to a million nodes) thus count as ties and go to the
    smaller id; the answer is then confirmed with exact distances.

    Returns ``(s1, s2, s3, d1, work)``: ``d1`` is the exact squared distance to
    the winner and ``work`` = 4 x rows swept + slots examined, the cost model by
    which the grid resolution is chosen.
    """
    fqx = (qx - x0) * inv_cell
    fqy = (qy - y0) * inv_cell
    c = _clamp_floor(fqy, gy) * gx + _clamp_floor(fqx, gx)
    widen = skin + 1e-9  # the slack covers rounding in the cell coordinates
    id_mask = (np.int64(1) << id_bits) - 1
    big = np.int64(0x7FFFFFFFFFFFFFFF)
    rr = hint[c]
    need = 1.0
    work = 0
    while True:
        fa = fqx - rr - widen
        fb = fqx + rr + widen
        fc = fqy - rr - widen
        fd = fqy + rr + widen
        ilo = _clamp_floor(fa, gx)
        ihi = _clamp_floor(fb, gx)
        jlo = _clamp_floor(fc, gy)
        jhi = _clamp_floor(fd, gy)
        nb = 0
        for j in range(jlo, jhi + 1):
            a = start[j * gx + ilo]
            b = start[j * gx + ihi + 1]
            for p in range(a, b):
                dx = cx[p] - qx
                dy = cy[p] - qy
                slot = nb + p - a
                bufd[slot] = dx * dx + dy * dy
                bufi[slot] = (bufi[slot] & ~id_mask) | ck[p]
            nb += b - a
            work += ROW_COST + (b - a)
        k1 = big
        k2 = big
        k3 = big
        for t in range(nb):
            x = bufi[t]
            lo = min(x, k1)
            x = max(x, k1)
            k1 = lo
            lo = min(x, k2)
            x = max(x, k2)
            k2 = lo
            k3 = min(x, k3)
        if k3 != big:
            s3 = k3 & id_mask
            ex = nodes[s3, 0] - qx
            ey = nodes[s3, 1] - qy
            # Exact squared distance of the third node, in cell units squared; the
            # factor covers the key resolution, so no unseen node can tie with it.
            need = (ex * ex + ey * ey) * inv_cell * inv_cell * (1.0 + 1e-8)
            guaranteed = rr * (1.0 - 1e-9)
            # The scanned square is closed, so "<=" is exact; it also ends the
            # search when several nodes sit exactly on the signal (need == 0).
            if need <= guaranteed * guaranteed:
                break
        if fa <= 0.0 and fc <= 0.0 and fb >= gx and fd >= gy:
            break  # the square covers the whole grid: every node has been seen
        if k3 != big:
            rr = max(np.sqrt(need) * (1.0 + 1e-6), 1.25 * rr)
        else:
            rr = 2.0 * rr + 0.5
    hint[c] = 1.1 * np.sqrt(need)
    s1 = k1 & id_mask
    ex = nodes[s1, 0] - qx
    ey = nodes[s1, 1] - qy
    return s1, k2 & id_mask, k3 & id_mask, ex * ex + ey * ey, work


def new_grid(m, x0, y0, cell, gx, gy, skin):
    """Allocate an empty grid tuple for ``m`` nodes (filled by :func:`fill_grid`).

    ``grid = (x0, y0, inv_cell, gx, gy, skin, start, cx, cy, ck, slot, cell_i,
    cell_j, count, hint, bufd, id_bits)``; ``hint`` starts at one cell side and
    ``bufd`` is the search's scratch buffer.
    """
    return (
        float(x0), float(y0), 1.0 / cell, int(gx), int(gy), float(skin),
        np.zeros(gx * gy + 1, np.int64),
        np.zeros(m, np.float64), np.zeros(m, np.float64), np.zeros(m, np.int64),
        np.zeros(m, np.int64), np.zeros(m, np.int64), np.zeros(m, np.int64),
        np.zeros(gx * gy, np.int64),
        np.ones(gx * gy, np.float64),
        np.zeros(m, np.float64),
        max(1, int(m - 1).bit_length()),
    )


@njit(cache=True)
def probe_cost(queries, nodes, grid):
    """File ``nodes`` in ``grid``; mean search work at ``queries`` (0 when there are none)."""
    x0, y0, inv_cell, gx, gy, skin, start, cx, cy, ck, slot, cell_i, cell_j, count, hint, bufd, id_bits = grid
    fill_grid(nodes, x0, y0, inv_cell, gx, gy, start, cx, cy, ck, slot, cell_i, cell_j, count)
    bufi = bufd.view(np.int64)
    total = 0
    for q in range(queries.shape[0]):
        s1, s2, s3, d1, work = nearest_three(
            queries[q, 0], queries[q, 1], nodes, x0, y0, inv_cell, gx, gy, skin,
            start, cx, cy, ck, hint, bufd, bufi, id_bits,
        )
        total += work
    return total / max(queries.shape[0], 1)


# ---------------------------------------------------------------------- training
#: Signals drawn and gathered ahead of processing. The draws do not depend on the
#: training state, so gathering them in a tight loop lets the memory system fetch
#: many random points at once instead of stalling on each in turn.
_BATCH = 256


@njit(cache=True)
def train_segment(
    points,
    prob,
    alias,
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
    alias table when ``prob`` is not empty), find the three nearest nodes, count a
    win for the first, move the first by ``eps_winner`` and the other two by
    ``eps_neighbor`` towards the signal. After every ``epoch_length``-th signal
    (except the very last, which ends training) every node with no win in the epoch
    is moved to a vertex drawn like a signal, and all counters restart at zero.

    Signals come from the generator state ``signal_rng`` and relocations from
    ``relocation_rng``; each is consumed in order, so splitting a run into
    segments or batches never changes the result. The step sizes at signal ``t``
    are the base steps times ``final_step_ratio ** (t_block / n_iter)`` with
    ``t_block`` = ``t`` rounded down to a multiple of 1024; a ratio of 1 is the
    paper's constant schedule.

    ``qe_sum[e]`` accumulates, for epoch ``e``, the squared distance from each
    signal to its winner before the winner moves; ``n_relocated[e]`` receives the
    number of dead nodes relocated at the end of epoch ``e``; ``n_refills[0]``
    counts grid refilings.
    """
    x0, y0, inv_cell, gx, gy, skin, start, cx, cy, ck, slot, cell_i, cell_j, count, hint, bufd, id_bits = grid
    bufi = bufd.view(np.int64)
    n = points.shape[0]
    m = nodes.shape[0]
    a0 = signal_rng[0]
    a1 = signal_rng[1]
    a2 = signal_rng[2]
    a3 = signal_rng[3]
    b0 = relocation_rng[0]
    b1 = relocation_rng[1]
    b2 = relocation_rng[2]
    b3 = relocation_rng[3]
    decay = final_step_ratio != 1.0
    factor = 1.0
    if decay:
        factor = final_step_ratio ** (np.float64(t_start - (t_start % 1024)) / n_iter)
    ew = eps_winner * factor
    en = eps_neighbor * factor
    epoch = t_start // epoch_length
    until_epoch_end = epoch_length - (t_start % epoch_length)
    qbuf = np.empty((_BATCH, 2), np.float64)
    t = t_start
    while t < t_stop:
        nbatch = min(_BATCH, t_stop - t)
        for b in range(nbatch):
            i, a0, a1, a2, a3 = _draw_index(n, prob, alias, a0, a1, a2, a3)
            qbuf[b, 0] = points[i, 0]
            qbuf[b, 1] = points[i, 1]
        for b in range(nbatch):
            if decay and (t & 1023) == 0:
                factor = final_step_ratio ** (np.float64(t) / n_iter)
                ew = eps_winner * factor
                en = eps_neighbor * factor
            qx = qbuf[b, 0]
            qy = qbuf[b, 1]
            w1, w2, w3, d1, _ = nearest_three(
                qx, qy, nodes, x0, y0, inv_cell, gx, gy, skin, start, cx, cy, ck, hint, bufd, bufi, id_bits
            )
            qe_sum[epoch] += d1
            local_counter[w1] += 1
            out = _place_node(
                w1, nodes[w1, 0] + ew * (qx - nodes[w1, 0]), nodes[w1, 1] + ew * (qy - nodes[w1, 1]),
                nodes, x0, y0, inv_cell, skin, cx, cy, slot, cell_i, cell_j,
            )
            out |= _place_node(
                w2, nodes[w2, 0] + en * (qx - nodes[w2, 0]), nodes[w2, 1] + en * (qy - nodes[w2, 1]),
                nodes, x0, y0, inv_cell, skin, cx, cy, slot, cell_i, cell_j,
            )
            out |= _place_node(
                w3, nodes[w3, 0] + en * (qx - nodes[w3, 0]), nodes[w3, 1] + en * (qy - nodes[w3, 1]),
                nodes, x0, y0, inv_cell, skin, cx, cy, slot, cell_i, cell_j,
            )
            if out:
                fill_grid(nodes, x0, y0, inv_cell, gx, gy, start, cx, cy, ck, slot, cell_i, cell_j, count)
                n_refills[0] += 1
            until_epoch_end -= 1
            if until_epoch_end == 0:
                if t + 1 < n_iter:
                    dead = 0
                    for k in range(m):
                        if local_counter[k] == 0:
                            j, b0, b1, b2, b3 = _draw_index(n, prob, alias, b0, b1, b2, b3)
                            nodes[k, 0] = points[j, 0]
                            nodes[k, 1] = points[j, 1]
                            dead += 1
                        local_counter[k] = 0
                    n_relocated[epoch] = dead
                    if dead:
                        fill_grid(nodes, x0, y0, inv_cell, gx, gy, start, cx, cy, ck, slot, cell_i, cell_j, count)
                        n_refills[0] += 1
                epoch += 1
                until_epoch_end = epoch_length
            t += 1
    signal_rng[0] = a0
    signal_rng[1] = a1
    signal_rng[2] = a2
    signal_rng[3] = a3
    relocation_rng[0] = b0
    relocation_rng[1] = b1
    relocation_rng[2] = b2
    relocation_rng[3] = b3
