"""Partial set cover by local search: the fewest sites that cover a share of the weight, or the most with k.

The problem (the partial set covering, or maximal covering, location problem):
``S`` candidate sites, which are the distinct demand points themselves (a
building's centroid is where an access point can go), each covering the
demand points within ``radius``; choose the fewest sites covering at least a
target weight, or the ``k`` sites covering the most weight. Both are NP-hard;
the exact integer programme is solved in ``benchmarks/bench_wifi_optimum.py``
for comparison.

The heuristic works on a sparse neighbour graph (each site's demand points
within the radius, found with a KD-tree, so the cost grows with the points
times the points per disc, never points × sites) and keeps, for every site,

- ``gain[j]``: the uncovered weight that opening ``j`` would cover, and
- ``loss[j]``: for an open site, the weight that only it covers,

updated incrementally as sites open and close. Its moves:

1. **greedy fill**: open the site of largest gain while the target is not met
   (or while fewer than ``k`` are open);
2. **drop**: close the open site of least loss while the rest still meet the
   target;
3. **swap**: close open ``i`` and open closed ``j`` when that covers more weight.
   The change is ``gain[j] + shared - loss[i]``, where ``shared`` is the weight
   only ``i`` covers that ``j`` covers too: it is gathered from ``i``'s own
   points and their sites (the sites within two radii of ``i``); every other
   ``j`` changes it by ``gain[j] - loss[i]``, so the largest gain anywhere is
   the only other candidate. Passes over the open sites, each taking its best
   improving swap, run until none improves (at most ``max_passes``);
4. **kicks**: around a random demand point, the open sites within two radii
   close, a random site within one radius opens, the rest are refilled
   greedily and swapped locally; a kick that covers less is undone (from a
   journal of its moves);
5. **descent** (fewest sites): while the others still meet the target, the
   site of least loss closes; then one more closes, and swaps around it and
   kicks win the weight back. One budget of kicks serves the whole descent;
   the answer is the fewest sites that met the target.

For a given seed everything is deterministic: ties go to the lowest site
index, and the kicks draw from numba's generator seeded with it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from urbangng._support.progress import staged

if TYPE_CHECKING:
    from numpy.typing import NDArray


__all__ = ["coverage_graph", "fewest_sites", "best_k_sites"]

#: Improvements smaller than this share of the total weight are not moves (rounding, not progress).
_EPS = 1e-12

# The kernels' flags and the "every site" count, typed as NumPy scalars: a plain literal (-1, True) would
# compile a specialisation of its own for each value it takes (measured: 3 of _swaps, 4 of _move).
_ALL = np.int64(-1)
_OPEN, _CLOSE = np.bool_(True), np.bool_(False)
_RECORD, _NO_RECORD = np.bool_(True), np.bool_(False)

Graph = tuple[NDArray[np.int64], NDArray[np.int32]]


@staged("coverage graph")
def coverage_graph(xy: NDArray[np.float64], radius: float) -> Graph:
    """For each point, the points within ``radius`` of it (itself included), as CSR ``(indptr, indices)``.

    The relation is symmetric, so the same arrays give a site's demand points
    and a demand point's sites (sites and demand points are the same points).
    Found on a grid of ``radius`` squares (sorted cell keys, so memory follows
    the points, not the extent): each point looks at its own and the eight
    cells around it.
    """
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    cell = np.floor((xy - xy.min(axis=0)) / radius).astype(np.int64)
    width = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * width + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    return _grid_pairs(xy, float(radius) ** 2, key[order], order, width)


@njit(cache=True, nogil=True)
def _grid_pairs(xy, r2, keys, order, width):
    n = len(xy)
    where = np.empty(n, np.int64)  # position of each point in the sorted order
    where[order] = np.arange(n)
    indptr = np.zeros(n + 1, np.int64)
    for fill in range(2):
        if fill:
            indices = np.empty(indptr[n], np.int32)
            at = indptr[:-1].copy()
        for i in range(n):
            k = keys[where[i]]
            for dk in (-width - 1, -width, -width + 1, -1, 0, 1, width - 1, width, width + 1):
                lo = np.searchsorted(keys, k + dk)
                hi = np.searchsorted(keys, k + dk, side="right")
                for t in range(lo, hi):
                    j = order[t]
                    dx, dy = xy[i, 0] - xy[j, 0], xy[i, 1] - xy[j, 1]
                    if dx * dx + dy * dy <= r2:
                        if fill:
                            indices[at[i]] = j
                            at[i] += 1
                        else:
                            indptr[i + 1] += 1
        if not fill:
            for i in range(n):
                indptr[i + 1] += indptr[i]
    return indptr, indices


# The state of a solution, updated in place by _open and _close:
#   is_open[j]  site j is open        count[p]  open sites covering point p
#   gain[j]     uncovered weight j covers      loss[j]  weight only open j covers
#   state[0]    covered weight                 state[1] open sites
#   opened[:state[1]]  the open sites, in no order; where[j] the position of open j in it


@njit(cache=True, nogil=True)
def _open(j, g, s):
    indptr, indices, w = g
    is_open, count, gain, loss, state, opened, where = s
    is_open[j] = True
    where[j] = int(state[1])
    opened[where[j]] = j
    state[1] += 1
    for t in range(indptr[j], indptr[j + 1]):
        p = indices[t]
        c = count[p]
        if c == 0:
            state[0] += w[p]
            loss[j] += w[p]
            for u in range(indptr[p], indptr[p + 1]):
                gain[indices[u]] -= w[p]
        elif c == 1:
            for u in range(indptr[p], indptr[p + 1]):
                q = indices[u]
                if is_open[q] and q != j:
                    loss[q] -= w[p]
                    break
        count[p] = c + 1


@njit(cache=True, nogil=True)
def _close(j, g, s):
    indptr, indices, w = g
    is_open, count, gain, loss, state, opened, where = s
    is_open[j] = False
    state[1] -= 1
    last = opened[int(state[1])]
    opened[where[j]] = last
    where[last] = where[j]
    for t in range(indptr[j], indptr[j + 1]):
        p = indices[t]
        c = count[p]
        count[p] = c - 1
        if c == 1:
            state[0] -= w[p]
            for u in range(indptr[p], indptr[p + 1]):
                gain[indices[u]] += w[p]
        elif c == 2:
            for u in range(indptr[p], indptr[p + 1]):
                q = indices[u]
                if is_open[q]:
                    loss[q] += w[p]
                    break
    loss[j] = 0.0


@njit(cache=True, nogil=True)
def _new_state(g, start):
    indptr, indices, w = g
    n = len(w)
    s = (np.zeros(n, np.bool_), np.zeros(n, np.int32), np.zeros(n), np.zeros(n), np.zeros(2),
         np.empty(n, np.int64), np.empty(n, np.int64))
    gain = s[2]
    for j in range(n):
        for t in range(indptr[j], indptr[j + 1]):
            gain[j] += w[indices[t]]
    for j in start:
        if not s[0][j]:
            _open(j, g, s)
    return s


@njit(cache=True, nogil=True)
def _best_gain(s, among, n_among):
    """The closed site of largest gain: of ``among[:n_among]``, or of all sites when ``n_among < 0``."""
    is_open, gain = s[0], s[2]
    best, arg = -1.0, -1
    for a in range(len(gain) if n_among < 0 else n_among):
        j = a if n_among < 0 else among[a]
        if not is_open[j] and gain[j] > best:
            best, arg = gain[j], j
    return arg


@njit(cache=True, nogil=True)
def _least_loss(s):
    is_open, loss = s[0], s[3]
    best, arg = np.inf, -1
    for j in range(len(loss)):
        if is_open[j] and loss[j] < best:
            best, arg = loss[j], j
    return arg


@njit(cache=True, nogil=True)
def _near(sites, n_sites, g, mark, out):
    """The sites within two radii of any of ``sites[:n_sites]`` (sharing a demand point), into ``out``."""
    indptr, indices = g[0], g[1]
    n = 0
    for a in range(n_sites):
        i = sites[a]
        for t in range(indptr[i], indptr[i + 1]):
            p = indices[t]
            for u in range(indptr[p], indptr[p + 1]):
                q = indices[u]
                if not mark[q]:
                    mark[q] = True
                    out[n] = q
                    n += 1
    for a in range(n):
        mark[out[a]] = False
    return n


@njit(cache=True, nogil=True)
def _move(j, opening, g, s, journal, n_journal):
    """Open or close ``j`` and write it in the journal (site + 1 opened, -(site + 1) closed)."""
    if opening:
        _open(j, g, s)
        journal[n_journal] = j + 1
    else:
        _close(j, g, s)
        journal[n_journal] = -(j + 1)
    return n_journal + 1


@njit(cache=True, nogil=True)
def _undo(g, s, journal, n_journal):
    for a in range(n_journal - 1, -1, -1):
        j = journal[a]
        if j > 0:
            _close(j - 1, g, s)
        else:
            _open(-j - 1, g, s)


@njit(cache=True, nogil=True, inline="always")
def _best_swap(i, far, g, s, eps, work):
    """The closed site to open in exchange for open ``i`` that gains most (above ``eps``), or -1.

    The candidates are the closed sites sharing a point only ``i`` covers
    (their shared weight gathered from those points) and ``far``, the closed
    site of largest gain anywhere (-1: none).
    """
    indptr, indices, w = g
    is_open, count, gain, loss = s[0], s[1], s[2], s[3]
    mark, acc, touched = work
    n_touched = 0
    for t in range(indptr[i], indptr[i + 1]):
        p = indices[t]
        if count[p] == 1:
            for u in range(indptr[p], indptr[p + 1]):
                q = indices[u]
                if not is_open[q]:
                    if not mark[q]:
                        mark[q] = True
                        touched[n_touched] = q
                        n_touched += 1
                    acc[q] += w[p]
    best, arg = eps, -1
    for b in range(n_touched):
        q = touched[b]
        if gain[q] + acc[q] - loss[i] > best:
            best, arg = gain[q] + acc[q] - loss[i], q
    if far >= 0 and not mark[far] and gain[far] - loss[i] > best:
        arg = far
    for b in range(n_touched):
        mark[touched[b]] = False
        acc[touched[b]] = 0.0
    return arg


@njit(cache=True, nogil=True)
def _swaps(g, s, sites, n_sites, limits, scratch, n_journal, record):
    """Best-improvement swaps of the open sites among ``sites[:n_sites]`` (all when ``n_sites < 0``).

    For open ``i``: ``gain[j] + shared - loss[i]`` over the closed ``j``
    sharing a point only ``i`` covers (``shared``, gathered from those
    points), and ``gain[j] - loss[i]`` for the closed site of largest gain
    anywhere. Passes until none improves by more than ``eps``, at most
    ``max_passes`` (``limits``); with ``record``, moves are journaled (when
    the journal fills, the swaps stop). ``scratch`` is :func:`_workspace`'s.
    """
    eps, max_passes = limits
    work, _, journal = scratch
    w = g[2]
    is_open = s[0]
    local = n_sites >= 0
    for _ in range(max_passes):
        improved = False
        far = -1 if local else _best_gain(s, sites, _ALL)
        for a in range(n_sites if local else len(w)):
            i = a if n_sites < 0 else sites[a]
            if not is_open[i] or (record and n_journal > len(journal) - 2):
                continue
            arg = _best_swap(i, far, g, s, eps, work)
            if arg >= 0:
                if record:
                    n_journal = _move(i, _CLOSE, g, s, journal, n_journal)
                    n_journal = _move(arg, _OPEN, g, s, journal, n_journal)
                else:
                    _close(i, g, s)
                    _open(arg, g, s)
                improved = True
                if not local:
                    far = _best_gain(s, sites, _ALL)
        if not improved:
            break
    return n_journal


@njit(cache=True, nogil=True)
def _kick(c, g, s, limits, scratch):
    """One perturbation around demand point ``c``; kept when it covers no less weight, else undone.

    The open sites within two radii of ``c`` close (or, when none is open
    there, the open site of least loss anywhere); a random site within one
    radius of ``c`` opens; as many as were closed, less one, reopen greedily
    from the sites near the closed ones; then swaps among the open sites
    there. It all happens around ``c``, so a kick costs as much in a region as
    in a town.
    """
    eps = limits[0]
    work, near, journal = scratch
    indptr, indices = g[0], g[1]
    is_open, state = s[0], s[4]
    ring, closed, cands = near
    before = state[0]
    n_ring = _near(np.array([c]), np.int64(1), g, work[0], ring)
    n_closed, n_journal = 0, np.int64(0)
    for a in range(n_ring):
        if is_open[ring[a]]:
            closed[n_closed] = ring[a]
            n_closed += 1
            n_journal = _move(ring[a], _CLOSE, g, s, journal, n_journal)
    if n_closed == 0:  # nothing open near c: the site of least loss of 64 drawn at random moves here
        opened, n_open = s[5], int(state[1])
        j = opened[np.random.randint(n_open)]
        for _ in range(63):
            q = opened[np.random.randint(n_open)]
            if s[3][q] < s[3][j]:
                j = q
        n_journal = _move(j, _CLOSE, g, s, journal, n_journal)
        closed[0] = j
        n_closed = 1
    first = np.int64(indices[indptr[c] + np.random.randint(indptr[c + 1] - indptr[c])])
    n_journal = _move(first, _OPEN, g, s, journal, n_journal)
    closed[n_closed] = first
    n_cands = _near(closed, n_closed + 1, g, work[0], cands)
    for _ in range(n_closed - 1):
        j = _best_gain(s, cands, n_cands)
        if j < 0:  # every site around is open
            break
        n_journal = _move(j, _OPEN, g, s, journal, n_journal)
    n_journal = _swaps(g, s, cands, n_cands, limits, scratch, n_journal, _RECORD)
    if state[0] < before - eps:
        _undo(g, s, journal, n_journal)


@njit(cache=True, nogil=True)
def _workspace(n):
    """The scratch arrays of a search over ``n`` sites: marks and sums, the sites near a point, the journal."""
    work = (np.zeros(n, np.bool_), np.zeros(n), np.empty(n, np.int64))
    # closed (the middle one) holds every site and the one opened: n + 1.
    near = (np.empty(n, np.int64), np.empty(n + 1, np.int64), np.empty(n, np.int64))
    return work, near, np.empty(4 * n + 64, np.int64)  # (work, near, journal)


@njit(cache=True, nogil=True)
def _kicks(g, s, n_kicks, target, limits, scratch, first):
    """Up to ``n_kicks`` kicks until the covered weight reaches ``target``.

    Around random demand points; every other one an uncovered point, when 32 draws find one.
    """
    count, state = s[1], s[4]
    n = len(count)
    for k in range(n_kicks):
        if state[0] >= target:
            return
        c = np.random.randint(n)
        if (first + k) % 2:
            for _ in range(32):  # look for an uncovered point to kick around
                if count[c] == 0:
                    break
                c = np.random.randint(n)
        _kick(c, g, s, limits, scratch)


@njit(cache=True, nogil=True)
def _setup(g, start, seed):
    """The state of ``start`` (sites open), the scratch arrays, numba's generator seeded."""
    np.random.seed(seed)
    s = _new_state(g, start)
    return s, s[4], _workspace(len(g[2]))


@njit(cache=True, nogil=True)
def _fewest(g, start, target, limits, kicks, seed):
    """The fewest sites found covering ``target``; ``kicks`` is (per site of the first solution, at least)."""
    s, state, scratch = _setup(g, start, seed)
    work, near, _ = scratch
    while state[0] < target:
        j = _best_gain(s, near[0], _ALL)
        if j < 0:  # every site open (a target at the total, short by rounding)
            break
        _open(j, g, s)
    _swaps(g, s, near[0], _ALL, limits, scratch, np.int64(0), _NO_RECORD)
    best, n_best = s[0].copy(), state[1]
    # One budget of kicks for the whole descent, so the work grows with the sites, not their square.
    budget = max(kicks[0] * int(state[1]), kicks[1])
    for kick in range(budget + 1):
        if state[0] >= target:
            while state[1] > 1:  # drops, free while the others still meet the target
                j = _least_loss(s)
                if state[0] - s[3][j] < target:
                    break
                _close(j, g, s)
            if state[1] < n_best:
                best[:], n_best = s[0], state[1]
            if state[1] <= 1:
                break
            # One fewer than feasible: swaps around the closed site; kicks then win the weight back.
            j = _least_loss(s)
            _close(j, g, s)
            n_cands = _near(np.array([j]), np.int64(1), g, work[0], near[2])
            _swaps(g, s, near[2], n_cands, limits, scratch, np.int64(0), _NO_RECORD)
            continue
        _kicks(g, s, np.int64(1), target, limits, scratch, kick)
    if state[0] >= target and state[1] < n_best:
        best[:] = s[0]
    return best


@njit(cache=True, nogil=True)
def _best_k(g, start, k, limits, kicks, seed):
    """``k`` sites covering the most weight found; ``kicks`` as in :func:`_fewest`."""
    s, state, scratch = _setup(g, start, seed)
    near = scratch[1]
    while state[1] > k:
        _close(_least_loss(s), g, s)
    while state[1] < k:
        _open(_best_gain(s, near[0], _ALL), g, s)
    if k < len(s[0]):  # with every site open there is nothing to swap
        _swaps(g, s, near[0], _ALL, limits, scratch, np.int64(0), _NO_RECORD)
        _kicks(g, s, np.int64(max(kicks[0] * k, kicks[1])), np.inf, limits, scratch, np.int64(0))
    return s[0]


@staged("covering search")
def fewest_sites(graph: Graph, weights: NDArray[np.float64], target: float, *, start: NDArray[np.int64] | None = None,
                 kicks_per_site: int = 10, min_kicks: int = 5000, max_passes: int = 50,
                 seed: int = 0) -> NDArray[np.int64]:
    """The fewest sites found whose discs cover at least ``target`` weight (site indices, ascending).

    ``start`` is the first solution (completed greedily when it falls
    short; default: the greedy one). The descent has a budget of
    ``kicks_per_site`` kicks per site of the first solution, at least
    ``min_kicks`` (cheap on small instances, where one site is a large share). ``target`` must not exceed the
    total weight. The same arguments give the same sites.
    """
    g = (graph[0], graph[1], np.ascontiguousarray(weights, dtype=np.float64))
    first = np.empty(0, np.int64) if start is None else np.asarray(start, np.int64)
    eps = _EPS * float(g[2].sum())
    # The target lowered by eps: a target equal to the total is met when every point is covered.
    return np.flatnonzero(_fewest(g, first, float(target) - eps, (eps, int(max_passes)),
                                  (int(kicks_per_site), int(min_kicks)), seed))


@staged("covering search")
def best_k_sites(graph: Graph, weights: NDArray[np.float64], k: int, *, start: NDArray[np.int64] | None = None,
                 kicks_per_site: int = 10, min_kicks: int = 5000, max_passes: int = 50,
                 seed: int = 0) -> NDArray[np.int64]:
    """``k`` sites covering the most weight found (site indices, ascending), from ``start`` (default: greedy)."""
    g = (graph[0], graph[1], np.ascontiguousarray(weights, dtype=np.float64))
    first = np.empty(0, np.int64) if start is None else np.asarray(start, np.int64)
    eps = _EPS * float(g[2].sum())
    return np.flatnonzero(_best_k(g, first, int(k), (eps, int(max_passes)), (int(kicks_per_site), int(min_kicks)),
                                  seed))


@staged("loads")
def assign_loads(xy, values, aps, radius_m, capacity):
    """Each point's share served within capacity (min-cost assignment) and the load on each access point.

    A linear programme over the (point, access point) pairs within range:
    maximise the weight served, the distance breaking ties (each unit of
    weight costs 1e-3 of itself per radius travelled), with every access
    point's load at most ``capacity``. Returns the share of each point
    served within capacity, the load on each access point, and for each
    point the access point serving most of it (-1 for none).
    """
    from scipy import sparse
    from scipy.optimize import linprog
    from scipy.spatial import cKDTree

    pairs = cKDTree(xy).sparse_distance_matrix(cKDTree(aps), radius_m, output_type="ndarray")
    pairs = pairs[values[pairs["i"]] > 0]
    p, a, d = pairs["i"], pairs["j"], pairs["v"]
    served = np.zeros(len(xy))
    load = np.zeros(len(aps))
    main = np.full(len(xy), -1, np.int64)
    if len(pairs) == 0:
        return served, load, main
    w = values[p]
    cost = -w * (1 - 1e-3 * d / radius_m)
    e = np.arange(len(pairs))
    a_ub = sparse.vstack([sparse.csr_matrix((np.ones(len(e)), (p, e)), shape=(len(xy), len(e))),
                          sparse.csr_matrix((w, (a, e)), shape=(len(aps), len(e)))]).tocsr()
    b_ub = np.r_[np.ones(len(xy)), np.full(len(aps), float(capacity))]
    x = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=(0, 1), method="highs").x
    served = np.minimum(np.bincount(p, weights=x, minlength=len(xy)), 1.0)
    load = np.bincount(a, weights=w * x, minlength=len(aps))
    order = np.lexsort((-x, p))  # for each point, its pair of largest share first
    first = order[np.r_[True, p[order][1:] != p[order][:-1]]]
    main[p[first]] = np.where(x[first] > 0, a[first], -1)
    return served, load, main


def coverage_of(xy: NDArray[np.float64], values: NDArray[np.float64], aps: NDArray[np.float64],
              node: NDArray[np.int64], distance: NDArray[np.float64], radius_m: float,
              capacity: float | None) -> dict[str, Any]:
    """Who is covered, each access point's load, and each building's access point (``node``).

    Without a capacity a covered building's weight loads its nearest access
    point. With one, the min-cost assignment (:func:`assign_loads`) decides, and
    the weight it cannot hold loads the nearest access point all the same.
    """
    covered = distance <= radius_m
    total = values.sum()
    if capacity is None:
        load = np.bincount(node[covered], weights=values[covered], minlength=len(aps))
        return {"covered": covered, "load": load, "weight_covered": float(values[covered].sum() / total),
                "max_load": float(load.max()), "node": node}
    served, load, main = assign_loads(xy, values, aps, radius_m, capacity)
    over = covered * values * (1 - served)  # covered, but beyond every capacity in range
    load = load + np.bincount(node, weights=over, minlength=len(aps))
    return {"covered": covered, "load": load, "weight_covered": float(values[covered].sum() / total),
            "max_load": float(load.max()), "node": np.where(main >= 0, main, node),
            "weight_within_capacity": float(values @ served / total)}
