"""How much memory a step may use, and a clear refusal before one would use more.

A parameter whose value scales a large allocation (``densify``,
``gi_permutations``, the number of training epochs, the number of key nodes of
a bike network, ...) is checked *before* the allocation: the step's estimated
size, from the parameter and the size of the input, is compared with the
memory the machine has free, and a step that would not fit is refused with a
:class:`~urbangng.ParameterError` that names the parameter, its value, the
estimate, the memory available and the value that would fit.

The estimates are per-item constants (bytes per densified street point, per
permutation, ...) measured on the real code paths, rounded up; every check
costs O(1) or O(N) and allocates nothing of the size it guards.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable

from urbangng._errors import ParameterError

__all__ = [
    "available_memory",
    "memory_budget",
    "format_bytes",
    "format_count",
    "require_memory",
    "round_up",
    "MEMORY_SHARE",
    "FALLBACK_AVAILABLE",
    "DENSIFY_BYTES_PER_POINT",
    "DENSIFY_MIN_M",
    "GI_BYTES_PER_PERMUTATION",
    "EPOCH_BYTES",
    "NETWORK_BYTES_PER_PAIR",
    "COVER_BYTES_PER_CELL",
    "STABILITY_BYTES_PER_FEATURE",
    "STABILITY_BYTES_PER_DISTANCE",
]

log = logging.getLogger(__name__)

#: Share of the available memory one step may plan to use: the rest is for the
#: data already loaded, the temporaries the estimates leave out, and the system.
MEMORY_SHARE = 0.8
#: Assumed available memory when the system cannot tell (2 GiB: a small laptop's free memory).
FALLBACK_AVAILABLE = 2 * 2**30
#: Where Linux reports the memory available to new allocations.
MEMINFO = "/proc/meminfo"
#: Container limits (cgroup v2, then v1): a file with the limit, a file with the current usage.
CGROUP_LIMITS: tuple[tuple[str, str], ...] = (
    ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),
    ("/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes"),
)
#: A cgroup "limit" at or above this is no limit (v1 writes 2**63 rounded to a page).
_NO_LIMIT = 2**60

#: ``mesh_from(roads, densify=...)``: peak bytes per mesh point (the interpolated
#: shapely points, their coordinates, the Delaunay triangulation and the
#: ``clip="auto"`` neighbour query). Measured 900-940 bytes on the Leeds sample
#: at 0.02-0.05 m spacing (220,000-550,000 points).
DENSIFY_BYTES_PER_POINT = 1024
#: The finest ``densify`` spacing (m): OSM stores coordinates to about 1 cm and
#: draws streets to about a metre, so points closer than this add nothing but
#: work (and 1e-6 m over a city asks for terabytes).
DENSIFY_MIN_M = 0.1
#: Gi* with permutations (esda ``G_Local``, ``keep_simulations=False``): esda keeps a
#: (permutations x 8) int64 table of neighbour draws and, per cell, two copies of it
#: gathered and the permuted statistics. Measured 195-210 bytes per permutation.
GI_BYTES_PER_PERMUTATION = 256
#: GNG2D keeps five float64/int64 values per epoch (error sums, relocations,
#: their buffer, the epoch lengths, the history).
EPOCH_BYTES = 40
#: ``design_network``: the greedy triangulation considers every pair of key nodes,
#: and the efficiency metric holds key-by-key distance matrices; measured 58 bytes
#: per (key node)^2 at 1,500 key nodes (Helsinki).
NETWORK_BYTES_PER_PAIR = 64
#: ``design_network``'s coverage raster: the distance transform's feature
#: transform, distances and masks; measured 33 bytes per cell.
COVER_BYTES_PER_CELL = 48
#: ``hotspot_stability``: the feature ids each run keeps (Python sets).
STABILITY_BYTES_PER_FEATURE = 64
#: ``hotspot_stability``: each pairwise matching distance it keeps (a Python list).
STABILITY_BYTES_PER_DISTANCE = 40


def _meminfo_available() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (Linux 3.14+), or None."""
    try:
        with open(MEMINFO, encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    value, *unit = line.split(":", 1)[1].split()
                    return int(value) * (1024 if unit and unit[0].lower() == "kb" else 1)
    except (OSError, ValueError, IndexError):
        return None
    return None


def _sysconf_available() -> int | None:
    """Free physical pages times the page size (POSIX systems that report it), or None."""
    try:
        pages, size = os.sysconf("SC_AVPHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None
    if pages <= 0 or size <= 0:
        return None
    return int(pages) * int(size)


def _cgroup_room() -> int | None:
    """Memory left under the first container (cgroup) limit that is set, or None."""
    for limit_path, usage_path in CGROUP_LIMITS:
        try:
            with open(limit_path, encoding="ascii") as f:
                text = f.read().strip()
            if text == "max":
                continue
            limit = int(text)
            if limit >= _NO_LIMIT:
                continue
            with open(usage_path, encoding="ascii") as f:
                usage = int(f.read().strip())
        except (OSError, ValueError):
            continue
        return max(limit - usage, 0)
    return None


def available_memory() -> int:
    """Bytes of memory available to this process for new allocations.

    Linux's ``MemAvailable`` (free memory plus the caches it can reclaim), else
    the free physical pages of ``os.sysconf``, else :data:`FALLBACK_AVAILABLE`
    (2 GiB); lowered to the room left under a container's memory limit
    (cgroup v2 or v1) when one is set.

    Returns
    -------
    int
        Bytes.
    """
    found = _meminfo_available()
    if found is None:
        found = _sysconf_available()
    if found is None:
        found = FALLBACK_AVAILABLE
        log.debug("cannot read the available memory: assuming %s", format_bytes(found))
    room = _cgroup_room()
    return found if room is None else min(found, room)


def memory_budget() -> int:
    """Bytes one step may plan to use: :data:`MEMORY_SHARE` of :func:`available_memory`."""
    return int(MEMORY_SHARE * available_memory())


def format_bytes(n_bytes: float) -> str:
    """A byte count as people write it: ``512 bytes``, ``3.0 MiB``, ``81.7 GiB``."""
    if not math.isfinite(n_bytes):
        return "more than any machine has"
    if n_bytes < 1024:
        return f"{int(n_bytes)} bytes"
    for unit in ("KiB", "MiB", "GiB", "TiB", "PiB"):
        n_bytes /= 1024
        if n_bytes < 1024 or unit == "PiB":
            return f"{n_bytes:.1f} {unit}"
    raise AssertionError("unreachable")


def format_count(n: float) -> str:
    """A count as people write it: ``12,345``, ``10.2 million``, ``3.4 billion``, ``2.0e+16``."""
    if not math.isfinite(n):
        return "infinitely many"
    if n < 1e6:
        return f"{int(round(n)):,}"
    for scale, word in ((1e15, None), (1e12, "trillion"), (1e9, "billion"), (1e6, "million")):
        if n >= scale:
            return f"{n:.1e}" if word is None else f"{n / scale:.1f} {word}"
    raise AssertionError("unreachable")


def require_memory(need: float, *, subject: str, fix: str, error: type[Exception] = ParameterError) -> None:
    """Raise ParameterError when a step needs more than :func:`memory_budget`.

    Parameters
    ----------
    need : float
        The step's estimated peak, in bytes.
    subject : str
        What the parameter does, e.g. ``"densify=1e-06 would put 10.6 billion
        points on 10.6 km of streets"``; the message goes on with the
        estimate and the memory available.
    fix : str
        What to do instead, e.g. ``"use a spacing of at least 1.7 m"``.
    error : exception class
        :class:`~urbangng.ParameterError` (the default) when a parameter asks
        for too much, :class:`~urbangng.DataError` when the data alone does.

    Raises
    ------
    ParameterError or ``error``
        When ``need`` exceeds the budget.
    """
    available = available_memory()
    budget = MEMORY_SHARE * available
    if need <= budget:
        return
    raise error(
        f"{subject} (about {format_bytes(need)}, more than the {format_bytes(budget)} one step may use: "
        f"{MEMORY_SHARE:.0%} of the {format_bytes(available)} of memory available): {fix}"
    )


def most_that_fit(need: Callable[[int], float], high: int) -> int:
    """The largest ``n`` from 1 to ``high`` whose ``need(n)`` (bytes, growing with ``n``) fits the memory budget.

    1 when even one does not fit: the caller's message then says what else to change.
    """
    budget = memory_budget()
    low = 1
    while high - low > 1:  # bisection on an increasing cost
        mid = (low + high) // 2
        low, high = (mid, high) if need(mid) <= budget else (low, mid)
    return high if need(high) <= budget else low


def round_up(value: float, digits: int = 2) -> float:
    """``value`` rounded up to ``digits`` significant digits (a limit to advise that is safe to use)."""
    if value <= 0 or not math.isfinite(value):
        return value
    scale = 10 ** (math.floor(math.log10(value)) - digits + 1)
    return math.ceil(value / scale) * scale
