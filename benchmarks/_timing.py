"""The one timing rule of the domain benchmarks: a warm-up run, then the median of ``repeat`` runs."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def timed(job: Callable[[], T], repeat: int) -> tuple[T, float, list[float]]:
    """Run ``job`` once to warm up (imports, numba cache), then ``repeat`` times; (last result, median s, runs)."""
    job()
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = job()
        times.append(time.perf_counter() - start)
    return result, statistics.median(times), times
