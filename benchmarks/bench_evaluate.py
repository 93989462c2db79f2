"""Time of the quality measures, :func:`urbangng.metrics.evaluate`, at 100,000 and 1,000,000 points.

Measures, it asserts nothing. Run from the repository root::

    python benchmarks/bench_evaluate.py              # N = 100,000 and 1,000,000 (about 3 minutes)
    python benchmarks/bench_evaluate.py --sizes 100000

Each case is bench_gng.py's clustered city of N points, Delaunay-meshed and
simplified to M = 10,000 nodes (seed 0), as ``urbangng simplify`` does before it
prints the measures. Each run evaluates fresh copies of the two meshes, so it
pays for their covered regions as the command line does (a mesh keeps its
region once computed); the copies are made before the clock starts. One
warm-up run (numba's cache, imports), then the median of ``--repeat`` runs.
Each run is also split into its two parts: the covered regions
(:meth:`TriangleMesh.region <urbangng.TriangleMesh.region>`, computed in
:mod:`urbangng.mesh.triangles`) and the measures on meshes whose regions are known.

The machine may be shared: the load average before and after each case is
recorded beside the times, and so is the CPU time of each evaluate (all its
threads), which another process's load disturbs less than the wall time.
Results go to benchmarks/results/bench_evaluate.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numba
import numpy as np
import scipy
import shapely
from bench_gng import clustered_points

from urbangng import Simplification, TriangleMesh, simplify
from urbangng.metrics import evaluate

RESULTS = Path(__file__).resolve().parent / "results"
N_NODES = 10_000


def machine() -> dict:
    """CPU, cores, memory and the versions of the libraries the measures run on."""
    cpu = platform.processor() or "unknown"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        cpu = next((line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
                    if line.startswith("model name")), cpu)
    return {
        "cpu": cpu, "cores": os.cpu_count(),
        "memory_gib": round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 1),
        "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
        "shapely": shapely.__version__, "geos": shapely.geos_version_string, "numba": numba.__version__,
    }


def fresh(result: Simplification) -> Simplification:
    """The same simplification over new meshes, whose covered regions are not yet computed."""
    def copy(mesh: TriangleMesh) -> TriangleMesh:
        return TriangleMesh(mesh.points, mesh.triangles, mesh.crs, mesh.weights, mesh.input_vertex)

    return dataclasses.replace(result, original=copy(result.original), simplified=copy(result.simplified))


def one_run(result: Simplification) -> dict:
    """Time evaluate on fresh meshes, and the same run split into the regions and the measures."""
    whole = fresh(result)
    start, cpu = time.perf_counter(), time.process_time()
    report = evaluate(whole)
    evaluate_s, cpu_s = time.perf_counter() - start, time.process_time() - cpu
    parts = fresh(result)
    start = time.perf_counter()
    parts.original.region()
    parts.simplified.region()
    regions_s = time.perf_counter() - start
    start = time.perf_counter()
    evaluate(parts)
    measures_s = time.perf_counter() - start
    return {"evaluate_s": evaluate_s, "evaluate_cpu_s": cpu_s, "regions_s": regions_s, "measures_s": measures_s,
            "report": report}


def case(n: int, repeat: int) -> dict:
    start = time.perf_counter()
    mesh = TriangleMesh.from_points(clustered_points(n), crs=32633)
    result = simplify(mesh, N_NODES, random_state=0)
    build_s = time.perf_counter() - start
    load_before = os.getloadavg()
    one_run(result)  # warm-up
    runs = [one_run(result) for _ in range(repeat)]
    load_after = os.getloadavg()
    times = {key: [r[key] for r in runs] for key in ("evaluate_s", "evaluate_cpu_s", "regions_s", "measures_s")}
    return {
        "n_points": n, "n_nodes": N_NODES, "triangles_original": mesh.n_triangles,
        "triangles_simplified": result.simplified.n_triangles, "build_s": build_s,
        "median": {key: statistics.median(values) for key, values in times.items()},
        "runs": times,
        "load_average_1min": {"before": load_before[0], "after": load_after[0]},
        # The figures of the last run; every run gives the same.
        "report": runs[-1]["report"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    report: dict = {"date": time.strftime("%Y-%m-%d"), "machine": machine(), "repeat": args.repeat, "cases": {}}
    for n in args.sizes:
        result = case(n, args.repeat)
        report["cases"][f"N={n}"] = result
        m = result["median"]
        print(f"evaluate N={n:,} -> M={N_NODES:,}: {m['evaluate_s']:.2f} s, CPU {m['evaluate_cpu_s']:.2f} s "
              f"(regions {m['regions_s']:.2f} s, measures {m['measures_s']:.2f} s; "
              f"runs {', '.join(f'{t:.2f}' for t in result['runs']['evaluate_s'])}; "
              f"load {result['load_average_1min']['before']:.1f} -> {result['load_average_1min']['after']:.1f})",
              flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_evaluate.json").write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
