"""Random signals for GNG2D: a xoshiro256** stream, and alias tables for weighted draws.

The generator's state lives in four local ``uint64`` variables, so a draw
costs a few nanoseconds and the stream is the same on every machine and numba
version; Walker/Vose alias tables make a weighted draw O(1).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_INV_2_53 = 1.0 / 9007199254740992.0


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
def xoshiro_next(s0, s1, s2, s3):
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
def to_unit(r):
    """Map a 64-bit integer to a float in [0, 1) with 53 random bits."""
    return np.float64(r >> _U11) * _INV_2_53


@njit(cache=True, inline="always")
def uniform_index(n, s0, s1, s2, s3):
    """A uniform index in [0, n) from one generator step."""
    r, s0, s1, s2, s3 = xoshiro_next(s0, s1, s2, s3)
    i = np.int64(to_unit(r) * n)
    if i >= n:  # guard against rounding up at the very top of [0, 1)
        i = n - 1
    return i, s0, s1, s2, s3


@njit(cache=True, inline="always")
def draw_index(n, table, s0, s1, s2, s3):
    """Draw a vertex index: uniform when ``table`` is empty, else by the alias table."""
    i, s0, s1, s2, s3 = uniform_index(n, s0, s1, s2, s3)
    if table.shape[0] > 0:
        r, s0, s1, s2, s3 = xoshiro_next(s0, s1, s2, s3)
        if to_unit(r) >= table[i, 0]:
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
