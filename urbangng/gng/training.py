"""How a GNG2D fit runs its kernels: in segments, on how many threads, from which generator states.

The estimator (:mod:`urbangng.gng.estimator`) owns the parameters and the
learned attributes; this module owns the loop around the compiled training
(:mod:`urbangng.gng._kernels`): segments between grid rebuilds, progress and
an auto budget's epoch ends, the thread count of the batch-synchronous mode,
the xoshiro generator states, and where the compiled kernels are cached.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from urbangng._support.progress import stage

__all__ = ["BATCH_SIGNALS", "SEGMENT", "in_segments", "kernel_cache_folder", "progress_bar", "threads_for",
           "xoshiro_state"]

#: Signals per training segment handed to the kernel between progress updates.
SEGMENT = 1 << 20
#: Largest batch of the batch-synchronous mode (``n_jobs > 1``); a batch is
#: ``min(n_nodes, this)`` signals, so a batch never holds more signals than
#: there are nodes to share them.
BATCH_SIGNALS = 1024


def threads_for(n_jobs: int | None) -> int | None:
    """Threads of the batch-synchronous mode for ``n_jobs``, or None for serial training.

    The mode follows ``n_jobs`` alone; the thread count (at most numba's, the
    machine's cores by default) only sets the speed, never the result.
    """
    if n_jobs is None or n_jobs == 1:
        return None
    most = numba.config.NUMBA_NUM_THREADS
    return most if n_jobs == -1 else min(int(n_jobs), most)


def in_segments(train: Any, n_iter: int, first_rebuild: int, rebuild: Any, progress: bool,
                 epoch_end: tuple[int, Any] | None = None) -> int:
    """``train(t_start, t_stop, horizon)`` over up to ``n_iter`` signals in segments; return the signals trained.

    The grid is rebuilt (``rebuild()``) at geometrically spaced signal counts
    from ``first_rebuild`` on: the node distribution changes fastest at the
    start. With ``epoch_end = (epoch_length, settled)`` (a budget by
    convergence) every epoch is trained as if it were the last
    (``horizon`` its end) and ``settled(t)`` decides at its end whether
    training stops there; otherwise the horizon is ``n_iter``. A progress
    bar is shown when asked for.
    """
    bar = progress_bar(n_iter, progress)
    t = 0
    next_rebuild = first_rebuild
    with contextlib.ExitStack() as stack:
        advance = stack.enter_context(stage("training", n_iter))
        if bar is not None:
            stack.callback(bar.close)
        while t < n_iter:
            if t >= next_rebuild:
                rebuild()
                next_rebuild = 2 * next_rebuild
            horizon = n_iter if epoch_end is None else min(n_iter, (t // epoch_end[0] + 1) * epoch_end[0])
            stop = min(horizon, t + SEGMENT, next_rebuild)
            train(t, stop, horizon)
            if bar is not None:
                bar.update(stop - t)
            advance(stop - t)
            t = stop
            if epoch_end is not None and t == horizon and epoch_end[1](t):
                break
    return t


def xoshiro_state(rng: np.random.Generator) -> NDArray[np.uint64]:
    """A fresh xoshiro256** state drawn from ``rng`` (never the all-zero state)."""
    state = rng.integers(0, np.iinfo(np.uint64).max, size=4, dtype=np.uint64, endpoint=True)
    if not state.any():
        state[0] = 1
    return state


def progress_bar(total: int, enabled: bool) -> Any:
    """A tqdm bar over ``total`` signals, or None when not ``enabled``."""
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="GNG2D training", unit="signal", unit_scale=True)


def kernel_cache_folder() -> Path:
    """Where numba keeps the compiled training kernels (the other kernels' caches sit beside their modules)."""
    from urbangng.gng import _kernels

    return Path(_kernels.cache_folder())
