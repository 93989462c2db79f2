"""``urbangng warm``: every compiled kernel of the pipeline compiled once, ahead of the first real run.

urbangng's hot loops are numba kernels, compiled on their first call and
kept in numba's on-disk cache (beside the installed modules, in their
``__pycache__`` folders; ``NUMBA_CACHE_DIR`` moves it). A fresh install, or
an upgrade of urbangng or numba, starts with an empty cache, and the first
run then spends most of its time compiling. :func:`warm` runs each planning
use, each reconstruction and each training mode once on the bundled Helsinki
sample, so that every kernel a run can meet is compiled with the types a real
run gives it, and writes a stamp: :func:`warm` with ``if_needed=True`` returns
at once while the stamp matches this urbangng and numba. Every process of
the install reads the same cache: a later command, the QGIS plugin's runs,
and the Dask workers of a LocalCluster.
"""

from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path

__all__ = ["is_warm", "warm"]

#: The stamp's name, in the cache folder of the training kernels.
STAMP = "urbangng-warm.txt"


def _stamp_text() -> str:
    """The stamp of the running urbangng, numba and urbangng's source files (numba's cache follows their dates)."""
    import hashlib

    import numba

    from urbangng._support.metadata import __version__

    package = Path(__file__).resolve().parents[1]  # the urbangng folder
    files = sorted(package.rglob("*.py"))
    state = hashlib.sha256("".join(f"{f.relative_to(package)} {f.stat().st_size} {f.stat().st_mtime_ns}\n"
                                   for f in files).encode()).hexdigest()[:16]
    return f"urbangng {__version__}, numba {numba.__version__}, sources {state}\n"


def is_warm() -> bool:
    """Whether :func:`warm` ran for this urbangng and numba, into the cache this process reads."""
    from urbangng.gng.training import kernel_cache_folder

    stamp = kernel_cache_folder() / STAMP
    return stamp.is_file() and stamp.read_text() == _stamp_text()


def warm(*, if_needed: bool = False) -> float:
    """Compile every kernel of the pipeline (or load it from the cache); return the seconds it took.

    With ``if_needed``, nothing is done when the cache is already warm for this urbangng and numba.
    """
    if if_needed and is_warm():
        return 0.0
    start = time.perf_counter()
    logger = logging.getLogger("urbangng")
    level = logger.level
    logger.setLevel(logging.ERROR)  # the runs' own lines and warnings are no news here
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _run_everything()
    finally:
        logger.setLevel(level)
    from urbangng.gng.training import kernel_cache_folder

    folder = kernel_cache_folder()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / STAMP).write_text(_stamp_text())
    except OSError:  # a read-only install: numba caches elsewhere, and the stamp is only a shortcut
        pass
    return time.perf_counter() - start


def _run_everything() -> None:
    """Each use, reconstruction and training mode once, on the bundled sample (a second or two once compiled)."""
    import numpy as np

    from urbangng import datasets
    from urbangng._support.progress import stage
    from urbangng.analyses.inputs import load_input
    from urbangng.analyses.registry import run_analysis
    from urbangng.gng import GNG2D

    path = datasets.get_path("helsinki")
    with stage("read"):
        buildings, streets = load_input("buildings", path), load_input("roads", path)
        corridors = load_input("barriers", path)
    runs = [
        *(("simplify", buildings, "buildings", {"n_nodes": 40, "reconstruction": r})
          for r in ("paper", "planar", "constrained")),
        ("density", buildings, "buildings", {"n_nodes": 10, "barriers": corridors, "streets": streets}),
        ("hotspots", buildings, "buildings", {"n_points": 5, "value": "floor_area_m2"}),
        ("bikepaths", streets, "roads", {"n_nodes": 12, "buildings": buildings}),
        ("wifi", buildings, "buildings", {"radius_m": 100, "weight": "floor_area_m2"}),
        ("wifi", buildings, "buildings", {"radius_m": 100, "n_aps": 5}),
    ]
    for name, data, kind, params in runs:
        run_analysis(name, data, kind=kind, random_state=0, **params).summary()
    # The training modes no use above takes by default: batch-synchronous, weighted, a decaying schedule.
    points = np.random.default_rng(0).random((2000, 2)) * 1000
    weights = np.random.default_rng(1).random(2000)
    for params in ({"n_jobs": 2}, {"n_jobs": 2, "n_iter": "auto", "lloyd_iter": 1}, {"schedule": "exponential"}):
        for w in (None, weights):
            GNG2D(20, random_state=0, **params).fit(points, sample_weight=w)
