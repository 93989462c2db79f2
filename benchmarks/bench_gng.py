"""GNG2D speed and memory: training throughput and the end-to-end pipeline.

Measures, it asserts nothing. Run from the repository root::

    python benchmarks/bench_gng.py            # full: N = 1,000,000
    python benchmarks/bench_gng.py --quick    # N = 100,000, for a smoke run

1. Training throughput (signals/s) for M in {100, 1,000, 10,000, 100,000} on N
   synthetic clustered points (and, for reference, uniform points), serial,
   median of --repeat runs.
2. The two-core batch-synchronous mode (n_jobs=2) against serial training at
   the default budget and start: signals/s and the final quantization error.
3. The start: a fit's fixed costs (checks, spread start, search grid) against
   a default fit at M = 1,000.
4. Compilation: the first fit in a fresh process with an empty numba cache
   (cold) against the same with the cache written (warm).
5. End to end, N -> M = 10,000 with GNG2D's default budget: Delaunay mesh,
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import machine  # noqa: E402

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


def parallel_against_serial(points: np.ndarray, m: int, repeat: int) -> dict:
    """Default budget and start, seeds 0..repeat-1: wall signals/s and final QE, n_jobs=1 and 2."""
    from urbangng import GNG2D

    out = {}
    for n_jobs in (1, 2):
        GNG2D(10, n_iter=10_000, random_state=0, n_jobs=n_jobs).fit(points[:1000])  # compile / load the cache
        rates, errors = [], []
        for r in range(repeat):
            start = time.perf_counter()
            gng = GNG2D(m, random_state=r, n_jobs=n_jobs).fit(points)
            rates.append(gng.n_iter_ / (time.perf_counter() - start))
            errors.append(gng.quantization_error(points))
        out[f"n_jobs={n_jobs}"] = {"median_signals_per_s": statistics.median(rates), "runs": rates,
                                   "quantization_error": errors}
    serial, batched = out["n_jobs=1"]["quantization_error"], out["n_jobs=2"]["quantization_error"]
    out["qe_change_percent"] = [100 * (b / s - 1) for s, b in zip(serial, batched, strict=True)]
    return out


def start_cost(points: np.ndarray, m: int, repeat: int) -> dict:
    """A fit's fixed costs (n_iter=1) with each start, against a default fit."""
    from urbangng import GNG2D

    GNG2D(10, n_iter=10_000, random_state=0).fit(points[:1000])
    out = {}
    for init in ("spread", "sample"):
        times = []
        for r in range(repeat):
            start = time.perf_counter()
            GNG2D(m, n_iter=1, init=init, random_state=r).fit(points)
            times.append(time.perf_counter() - start)
        out[f"start_{init}_s"] = statistics.median(times)
    times = []
    for r in range(repeat):
        start = time.perf_counter()
        GNG2D(m, random_state=r).fit(points)
        times.append(time.perf_counter() - start)
    out["default_fit_s"] = statistics.median(times)
    out["start_share_of_fit"] = out["start_spread_s"] / out["default_fit_s"]
    return out


def compile_cost(repeat: int) -> dict:
    """First fit (serial, weighted, spread) in a fresh process: empty numba cache, then warm."""
    child = ("import time, numpy as np; t = time.perf_counter(); from urbangng import GNG2D; "
             "p = np.random.default_rng(0).random((5000, 2)); "
             "GNG2D(50, n_iter=50_000, random_state=0).fit(p, sample_weight=np.ones(5000)); "
             "print(time.perf_counter() - t)")
    runs: dict[str, list[float]] = {"cold_s": [], "warm_s": []}
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            for key in ("cold_s", "warm_s"):
                out = subprocess.run([sys.executable, "-c", child], env=env, capture_output=True, text=True,
                                     check=True)
                runs[key].append(float(out.stdout.strip().splitlines()[-1]))
    return {key: statistics.median(values) for key, values in runs.items()} | {"runs": runs}


#: The end-to-end modes: the paper's, and the boundary-aware one (polished nodes, constrained mesh).
#: simplify()'s defaults (the paper's mode), the command line's (constrained, polished, the budget by
#: convergence), and the command line's with the fixed budget it had before (n_iter=None: 3000 x M).
MODES = {"paper": {}, "constrained": {"reconstruction": "constrained", "lloyd_iter": 5},
         "constrained-fixed": {"reconstruction": "constrained", "lloyd_iter": 5, "n_iter": None}}


def end_to_end_once(n: int, m: int, mode: str = "paper") -> dict:
    """One pipeline run in this process (called in a child process)."""
    from urbangng import TriangleMesh, simplify

    points = clustered_points(n)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        mesh = TriangleMesh.from_points(points, crs=32633)
        t1 = time.perf_counter()
        result = simplify(mesh, m, random_state=0, **MODES[mode])
        t2 = time.perf_counter()
        result.to_file(Path(tmp) / "out.gpkg")
        t3 = time.perf_counter()
    from scipy.spatial import Delaunay, cKDTree

    # ru_maxrss is in KiB on Linux: the whole process, numba and GDAL included (read before the yardstick's run).
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t4 = time.perf_counter()
    Delaunay(points)  # the yardstick: one qhull Delaunay of the same points, in the same run
    qhull = time.perf_counter() - t4
    d, _ = cKDTree(result.nodes).query(points, workers=-1)
    return {
        "mesh_s": t1 - t0,
        "gng_and_reconstruction_s": t2 - t1,
        "write_s": t3 - t2,
        "total_s": t3 - t0,
        "qhull_delaunay_s": qhull,
        "total_over_qhull": (t3 - t0) / qhull,
        "quantization_error_m2": float((d * d).mean()),
        "signals": result.model.n_iter_,
        "triangles_in": mesh.n_triangles,
        "triangles_out": result.simplified.n_triangles,
        "peak_rss_mb": peak,
    }


def end_to_end(n: int, m: int, repeat: int, mode: str = "paper") -> list[dict]:
    runs = []
    for _ in range(repeat):
        out = subprocess.run(
            [sys.executable, __file__, "--child", str(n), str(m), mode], capture_output=True, text=True, check=True
        )
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="N = 100,000 and fewer signals")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--end-to-end-only", action="store_true",
                        help="rerun only the end-to-end part; keep the throughput figures of the last run")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(end_to_end_once(int(args.child[0]), int(args.child[1]), args.child[2])))
        return

    n = 100_000 if args.quick else 1_000_000
    signals = 2_000_000 if args.quick else 20_000_000
    report = {
        "machine": {
            "cpu": _cpu_name(), "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "lscpu": machine(),
        },
        "n_points": n, "signals_per_run": signals, "repeat": args.repeat,
        "throughput": {}, "parallel": {}, "start": {}, "compile": {}, "end_to_end": {},
    }
    name = "bench_gng_quick.json" if args.quick else "bench_gng.json"
    if args.end_to_end_only:
        earlier = json.loads((RESULTS / name).read_text())
        for key in ("throughput", "parallel", "start", "compile"):
            report[key] = earlier.get(key, {})
    layouts = () if args.end_to_end_only else (("clustered", clustered_points), ("uniform", uniform_points))
    sizes = (100, 1_000, 10_000) if args.quick else (100, 1_000, 10_000, 100_000)
    for layout, make in layouts:
        points = make(n)
        for m in sizes:
            rates = throughput(points, m, signals, args.repeat)
            report["throughput"][f"{layout}/M={m}"] = {"median_signals_per_s": statistics.median(rates),
                                                       "runs": rates}
            print(f"training {layout:9s} N={n:,} M={m:>6,}: {statistics.median(rates) / 1e6:5.2f} M signals/s "
                  f"(runs: {', '.join(f'{r / 1e6:.2f}' for r in rates)})", flush=True)
    if not args.end_to_end_only:
        points = clustered_points(n)
        for m in (1_000, 10_000):
            par = parallel_against_serial(points, m, args.repeat)
            report["parallel"][f"clustered/M={m}"] = par
            print(f"n_jobs=2 against serial, M={m:,}, default budget: "
                  f"{par['n_jobs=1']['median_signals_per_s'] / 1e6:.2f} -> "
                  f"{par['n_jobs=2']['median_signals_per_s'] / 1e6:.2f} M signals/s; QE change "
                  f"{', '.join(f'{q:+.2f}%' for q in par['qe_change_percent'])}", flush=True)
        report["start"] = start_cost(points, 1_000, args.repeat)
        st = report["start"]
        print(f"start at M=1,000: spread {st['start_spread_s']:.3f} s, sample {st['start_sample_s']:.3f} s; "
              f"default fit {st['default_fit_s']:.2f} s (spread start = {100 * st['start_share_of_fit']:.0f}%)",
              flush=True)
        report["compile"] = compile_cost(args.repeat)
        print(f"first fit in a fresh process: cold cache {report['compile']['cold_s']:.1f} s, "
              f"warm {report['compile']['warm_s']:.1f} s", flush=True)
    for mode in MODES:
        runs = end_to_end(n, 10_000, args.repeat, mode)
        summary = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
        report["end_to_end" if mode == "paper" else f"end_to_end_{mode}"] = {"median": summary, "runs": runs}
        print(f"end to end N={n:,} -> M=10,000 ({mode}): {summary['total_s']:.1f} s wall "
              f"(mesh {summary['mesh_s']:.1f}, GNG2D + reconstruction {summary['gng_and_reconstruction_s']:.1f}, "
              f"write {summary['write_s']:.1f}; one qhull Delaunay {summary['qhull_delaunay_s']:.1f}, ratio "
              f"{summary['total_over_qhull']:.2f}), QE {summary['quantization_error_m2']:.1f} m², "
              f"{summary['signals']:,} signals, peak RSS {summary['peak_rss_mb']:.0f} MB", flush=True)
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
