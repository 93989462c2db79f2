"""A plain-Python GNG2D training phase: the executable statement of its semantics.

Slow (brute-force nearest three, Python loop), obviously correct, and written
independently of the numba kernels, against which the tests compare it bit for
bit. It shares only the random streams: xoshiro256** re-implemented here on
Python integers, seeded exactly as GNG2D.fit seeds the kernel.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from urbangng.gng import _sampling
from urbangng.gng.training import xoshiro_state

_MASK = (1 << 64) - 1


class Xoshiro256:
    """xoshiro256** on Python integers."""

    def __init__(self, state: np.ndarray) -> None:
        self.s = [int(v) for v in state]

    @staticmethod
    def _rotl(x: int, k: int) -> int:
        return ((x << k) | (x >> (64 - k))) & _MASK

    def next(self) -> int:
        s0, s1, s2, s3 = self.s
        result = (self._rotl((s1 * 5) & _MASK, 7) * 9) & _MASK
        t = (s1 << 17) & _MASK
        s2 ^= s0
        s3 ^= s1
        s1 ^= s2
        s0 ^= s3
        s2 ^= t
        s3 = self._rotl(s3, 45)
        self.s = [s0, s1, s2, s3]
        return result

    def unit(self) -> float:
        return (self.next() >> 11) * (1.0 / 9007199254740992.0)

    def index(self, n: int, prob: np.ndarray, alias: np.ndarray) -> int:
        i = min(int(self.unit() * n), n - 1)
        if len(prob) and self.unit() >= prob[i]:
            i = int(alias[i])
        return i


def reference_fit(points, weights, *, n_nodes, eps_winner, eps_neighbor, epoch_length, n_iter,
                  init="spread", final_step_ratio=1.0, random_state=0):
    """Train like GNG2D(...).fit(points, weights); returns a dict of its outputs."""
    pts = np.asarray(points, dtype=np.float64)
    n, m = len(pts), n_nodes
    rng = np.random.default_rng(random_state)
    if weights is None:
        prob, alias = np.empty(0), np.empty(0, np.int64)
    else:
        w = np.asarray(weights, dtype=np.float64)
        prob, alias = _sampling.build_alias_table(w)
    if init == "sample":
        p = None if weights is None else w / w.sum()
        nodes = pts[rng.choice(n, size=m, replace=False, p=p)].copy()
    elif init == "spread":
        # Distance to the 8th nearest other point, times sqrt(weight), measured
        # in a uniform subsample of 32 points per node (of those with positive
        # weight) when there are more points than that.
        sample = np.arange(n)
        pool = sample if weights is None else np.flatnonzero(w > 0)
        if len(pool) > 32 * m:
            sample = np.sort(rng.choice(pool, size=32 * m, replace=False))
        sub = pts[sample]
        r = cKDTree(sub).query(sub, k=9)[0][:, -1]
        r = np.where(r > 0, r, r[r > 0].min())
        score = r if weights is None else r * np.sqrt(w[sample] / w.max())
        nodes = pts[sample[rng.choice(len(sample), size=m, replace=False, p=score / score.sum())]].copy()
    else:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        nodes = lo + rng.random((m, 2)) * (hi - lo)
    signals = Xoshiro256(xoshiro_state(rng))
    relocations = Xoshiro256(xoshiro_state(rng))

    counter = np.zeros(m, np.int64)
    n_epochs = -(-n_iter // epoch_length)
    qe_sum = np.zeros(n_epochs)
    relocated = []
    for t in range(n_iter):
        factor = 1.0
        if final_step_ratio != 1.0:
            factor = final_step_ratio ** (float(t - t % 1024) / n_iter)
        ew, en = eps_winner * factor, eps_neighbor * factor
        qx, qy = pts[signals.index(n, prob, alias)]
        dx = nodes[:, 0] - qx
        dy = nodes[:, 1] - qy
        d = dx * dx + dy * dy
        # By distance, ties to the smaller id: every node within the third
        # smallest distance is a candidate, and the candidates are sorted.
        near = np.flatnonzero(d <= np.partition(d, 2)[2])
        s1, s2, s3 = near[np.lexsort((near, d[near]))][:3]
        qe_sum[t // epoch_length] += d[s1]
        counter[s1] += 1
        for k, eps in ((s1, ew), (s2, en), (s3, en)):
            nodes[k, 0] = nodes[k, 0] + eps * (qx - nodes[k, 0])
            nodes[k, 1] = nodes[k, 1] + eps * (qy - nodes[k, 1])
        if (t + 1) % epoch_length == 0 and t + 1 < n_iter:
            dead = np.flatnonzero(counter == 0)
            for k in dead:
                nodes[k] = pts[relocations.index(n, prob, alias)]
            relocated.append(len(dead))
            counter[:] = 0
    counts = np.full(n_epochs, float(epoch_length))
    counts[-1] = n_iter - (n_epochs - 1) * epoch_length
    return {
        "nodes": nodes,
        "local_counter": counter,
        "n_relocated": np.array(relocated, np.int64),
        "history": qe_sum / counts,
    }
