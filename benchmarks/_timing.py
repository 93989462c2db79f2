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


def machine() -> dict[str, object]:
    """What a benchmark record says of the machine: the CPU and its caches as ``lscpu`` prints them, the load.

    The figures depend on the CPU's caches more than on its clock (the search grid and the batches are sized
    from them), so every record carries them.
    """
    import os
    import platform
    import shutil
    import subprocess

    import numba
    import numpy

    out: dict[str, object] = {"machine": platform.machine(), "cores": os.cpu_count(),
                              "python": platform.python_version(), "numpy": numpy.__version__,
                              "numba": numba.__version__, "load_average": [round(x, 2) for x in os.getloadavg()]}
    if shutil.which("lscpu"):
        wanted = ("Model name", "CPU(s)", "Thread(s) per core", "L1d cache", "L2 cache", "L3 cache")
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=False).stdout
        for line in text.splitlines():
            key, _, value = line.partition(":")
            if key.strip() in wanted:
                out[key.strip()] = value.strip()
    return out
