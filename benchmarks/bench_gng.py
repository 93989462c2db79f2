"""GNG2D speed and memory: training throughput and the end-to-end pipeline.

Measures, it asserts nothing. Run from the repository root::

    python benchmarks/bench_gng.py            # full: N = 1,000,000
    python benchmarks/bench_gng.py --quick    # N = 100,000, for a smoke run

1. Training throughput (signals/s) for M in {100, 1,000, 10,000} on N synthetic
   clustered points (and, for reference, uniform points), median of --repeat runs.
2. End to end, N -> M = 10,000 with GNG2D's default budget: Delaunay mesh,
   training, reconstruction, GeoPackage write; each run in a fresh process so
   its peak resident memory is its own. Median wall time and peak RSS.

Results go to benchmarks/results/bench_gng.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def clustered_points(n: int, seed: int = 1) -> np.ndarray:
    """A strongly clustered 10 km x 10 km 'city': 30 Gaussian districts of 50-800 m spread.

    Local density spans about four orders of magnitude, much more than a real
    city, so it is a hard case for any spatial index.
    """
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0, 10_000, (30, 2))
    spread = rng.uniform(50, 800, 30)
    k = rng.integers(0, 30, n)
    return centres[k] + rng.normal(size=(n, 2)) * spread[k, None]


def uniform_points(n: int, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0, 10_000, (n, 2))


def throughput(points: np.ndarray, m: int, signals: int, repeat: int) -> list[float]:
    from urbangng import GNG2D

    GNG2D(10, n_iter=10_000, random_state=0).fit(points[:1000])  # compile / load the cache
    rates = []
    for r in range(repeat):
        start = time.perf_counter()
        # The density-proportional start: this measures the training loop, not the start.
        GNG2D(m, n_iter=signals, init="sample", random_state=r).fit(points)
        rates.append(signals / (time.perf_counter() - start))
    return rates


def end_to_end_once(n: int, m: int) -> dict:
    """One pipeline run in this process (called in a child process)."""
    from urbangng import TriangleMesh, simplify

    points = clustered_points(n)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        mesh = TriangleMesh.from_points(points, crs=32633)
        t1 = time.perf_counter()
        result = simplify(mesh, m, random_state=0)
        t2 = time.perf_counter()
        result.to_file(Path(tmp) / "out.gpkg")
        t3 = time.perf_counter()
    return {
        "mesh_s": t1 - t0,
        "gng_and_reconstruction_s": t2 - t1,
        "write_s": t3 - t2,
        "total_s": t3 - t0,
        "signals": result.model.n_iter_,
        "triangles_in": mesh.n_triangles,
        "triangles_out": result.simplified.n_triangles,
        # ru_maxrss is in KiB on Linux: the whole process, numba and GDAL included.
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def end_to_end(n: int, m: int, repeat: int) -> list[dict]:
    runs = []
    for _ in range(repeat):
        out = subprocess.run(
            [sys.executable, __file__, "--child", str(n), str(m)], capture_output=True, text=True, check=True
        )
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="N = 100,000 and fewer signals")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--end-to-end-only", action="store_true",
                        help="rerun only the end-to-end part; keep the throughput figures of the last run")
    parser.add_argument("--child", nargs=2, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(end_to_end_once(*args.child)))
        return

    n = 100_000 if args.quick else 1_000_000
    signals = 2_000_000 if args.quick else 20_000_000
    report = {
        "machine": {
            "cpu": _cpu_name(), "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__,
        },
        "n_points": n, "signals_per_run": signals, "repeat": args.repeat,
        "throughput": {}, "end_to_end": {},
    }
    name = "bench_gng_quick.json" if args.quick else "bench_gng.json"
    if args.end_to_end_only:
        report["throughput"] = json.loads((RESULTS / name).read_text())["throughput"]
    layouts = () if args.end_to_end_only else (("clustered", clustered_points), ("uniform", uniform_points))
    for layout, make in layouts:
        points = make(n)
        for m in (100, 1_000, 10_000):
            rates = throughput(points, m, signals, args.repeat)
            report["throughput"][f"{layout}/M={m}"] = {"median_signals_per_s": statistics.median(rates),
                                                       "runs": rates}
            print(f"training {layout:9s} N={n:,} M={m:>6,}: {statistics.median(rates) / 1e6:5.2f} M signals/s "
                  f"(runs: {', '.join(f'{r / 1e6:.2f}' for r in rates)})", flush=True)
    runs = end_to_end(n, 10_000, args.repeat)
    summary = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
    report["end_to_end"] = {"median": summary, "runs": runs}
    print(f"end to end N={n:,} -> M=10,000: {summary['total_s']:.1f} s wall "
          f"(mesh {summary['mesh_s']:.1f}, GNG2D + reconstruction {summary['gng_and_reconstruction_s']:.1f}, "
          f"write {summary['write_s']:.1f}), peak RSS {summary['peak_rss_mb']:.0f} MB")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / name).write_text(json.dumps(report, indent=2) + "\n")


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


if __name__ == "__main__":
    main()
