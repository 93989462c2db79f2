"""Delaunay backends side by side, and the neighbour query of clip="auto".

Measures, it asserts nothing. Run from the repository root::

    python benchmarks/bench_mesh.py            # N = 200,000 and 1,000,000, 3 runs each (about 10 minutes)
    python benchmarks/bench_mesh.py --quick    # N = 20,000 and 50,000, a smoke run (results not written)

1. Delaunay triangles of N clustered points (``clustered_points`` of
   bench_gng.py, coincident points merged as ``TriangleMesh.from_points``
   merges them), each backend from the merged points to an (L, 3) int64 index
   array, conversions included: scipy's qhull in the merged points' order (the
   code before Morton order) and in Morton order (``delaunay_simplices``'
   qhull), GEOS (``shapely.delaunay_triangles``, and matching its triangles'
   corners back to indices), CDT (pythoncdt), Shewchuk's Triangle, and where
   installed, for reference only, shull (GPL-3) and, at the smaller N alone,
   startinpy (MIT) and adaptive-triangulation (BSD-3). Each backend runs once on
   2,000 points first (imports, first calls); then the rounds take every
   backend once in turn, so a drift of this shared machine's speed spreads
   over all of them; median of --repeat rounds, wall time and this process's
   CPU time (all threads): on a machine that others share, the CPU time of a
   one-threaded backend is the steadier figure. Each result is compared with
   qhull's as a set of triangles.
2. clip="auto"'s spacing at N = 1,000,000: the distance from every vertex to
   its 8th nearest, by a KD-tree on one core (the code before), on both
   (``workers=-1``), asking for the 8th alone (``k=[9]``), and by a best-first
   walk over the mesh's edges (numba), against the KD-tree's exact answer,
   on the whole Delaunay mesh and on one cut by ``max_edge``.

Results go to benchmarks/results/bench_mesh.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import shapely
from bench_gng import clustered_points
from numba import njit
from scipy.spatial import Delaunay, cKDTree

from urbangng import TriangleMesh
from urbangng._support.points import merge_coincident
from urbangng.mesh.delaunay import delaunay_simplices

RESULTS = Path(__file__).resolve().parent / "results"

#: Backend -> (distribution whose version is recorded, licence as the distribution declares it).
LICENCES = {
    "qhull (input order)": ("scipy", "BSD-3-Clause (scipy), Qhull licence (permissive)"),
    "qhull (Morton order)": ("scipy", "BSD-3-Clause (scipy), Qhull licence (permissive)"),
    "geos": ("shapely", "BSD-3-Clause (shapely), LGPL-2.1 (GEOS)"),
    "cdt": ("pythoncdt", "MPL-2.0 AND BSD-3-Clause AND Apache-2.0 WITH LLVM-exception"),
    "triangle": ("triangle", "LGPL-3.0 (wrapper); Triangle's C code: non-commercial use only"),
    "shull": ("shull", "GPL-3.0"),
    "startinpy": ("startinpy", "MIT"),
    "adaptive-triangulation": ("adaptive-triangulation", "BSD-3-Clause"),
}


def centred(points: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(points - (points.min(axis=0) + points.max(axis=0)) / 2)


def qhull_input_order(points: np.ndarray) -> np.ndarray:
    return Delaunay(centred(points)).simplices.astype(np.int64)


def qhull_morton(points: np.ndarray) -> np.ndarray:
    return delaunay_simplices(points, backend="qhull")


def geos(points: np.ndarray) -> np.ndarray:
    p = centred(points)
    triangles = shapely.get_parts(shapely.delaunay_triangles(shapely.multipoints(p)))
    corners = shapely.get_coordinates(triangles).reshape(-1, 4, 2)[:, :3].reshape(-1, 2)  # rings repeat a corner
    return _index_of(p, corners).reshape(-1, 3)


def _index_of(points: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Row of ``points`` that each row of ``xy`` equals exactly (GEOS returns the input's coordinates)."""
    ux, uy = np.unique(points[:, 0]), np.unique(points[:, 1])
    key = np.searchsorted(ux, points[:, 0]) * len(uy) + np.searchsorted(uy, points[:, 1])
    order = np.argsort(key)
    wanted = np.searchsorted(ux, xy[:, 0]) * len(uy) + np.searchsorted(uy, xy[:, 1])
    return order[np.searchsorted(key[order], wanted)]


def cdt(points: np.ndarray) -> np.ndarray:
    return delaunay_simplices(points, backend="cdt")


def triangle(points: np.ndarray) -> np.ndarray:
    return delaunay_simplices(points, backend="triangle")


def shull(points: np.ndarray) -> np.ndarray:
    import shull

    return shull.Delaunay(centred(points)).simplices.astype(np.int64)


def startinpy(points: np.ndarray) -> np.ndarray:
    import startinpy

    p = centred(points)
    dt = startinpy.DT()
    dt.snap_tolerance = 1e-9  # its default (1 mm) would merge distinct points
    dt.insert(np.column_stack([p, np.zeros(len(p))]), insertionstrategy="BBox")
    return dt.triangles.astype(np.int64) - 1  # vertex 0 is its point at infinity


def adaptive_triangulation(points: np.ndarray) -> np.ndarray:
    import adaptive_triangulation

    simplices = adaptive_triangulation.Triangulation(centred(points)).simplices
    return np.array([sorted(s) for s in simplices], dtype=np.int64)


BACKENDS: dict[str, tuple[Callable[[np.ndarray], np.ndarray], str | None]] = {
    # name: (function, module it needs)
    "qhull (input order)": (qhull_input_order, None),
    "qhull (Morton order)": (qhull_morton, None),
    "geos": (geos, None),
    "cdt": (cdt, "pythoncdt"),
    "triangle": (triangle, "triangle"),
    "shull": (shull, "shull"),
    "startinpy": (startinpy, "startinpy"),
    "adaptive-triangulation": (adaptive_triangulation, "adaptive_triangulation"),
}
# Minutes at a million points (startinpy: 119 s measured; adaptive-triangulation: 11 s already at 200,000).
SMALL_ONLY = {"startinpy", "adaptive-triangulation"}


def triangle_set(tri: np.ndarray) -> np.ndarray:
    t = np.sort(tri, axis=1)
    return t[np.lexsort(t.T[::-1])]


def installed(module: str | None) -> bool:
    if module is None:
        return True
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def bench_backends(n: int, repeat: int, small: bool) -> dict:
    points, _ = merge_coincident(clustered_points(n))
    warm, _ = merge_coincident(clustered_points(2_000, seed=2))
    names = [name for name, (_, module) in BACKENDS.items()
             if installed(module) and (small or name not in SMALL_ONLY)]
    for name in names:
        BACKENDS[name][0](warm)
    runs: dict[str, list[float]] = {name: [] for name in names}
    cpu: dict[str, list[float]] = {name: [] for name in names}
    results: dict[str, np.ndarray] = {}
    for _ in range(repeat):
        for name in names:
            start, start_cpu = time.perf_counter(), time.process_time()
            tri = BACKENDS[name][0](points)
            runs[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
            results[name] = tri
            del tri
    reference = triangle_set(results["qhull (input order)"])
    out = {"n_points": n, "n_distinct": len(points), "backends": {}}
    for name in names:
        same = results[name].shape == reference.shape and np.array_equal(triangle_set(results[name]), reference)
        out["backends"][name] = {
            "median_s": statistics.median(runs[name]), "runs_s": runs[name],
            "median_cpu_s": statistics.median(cpu[name]), "cpu_s": cpu[name], "triangles": len(results[name]),
            "same_triangles_as_qhull": bool(same),
        }
        wall, busy = statistics.median(runs[name]), statistics.median(cpu[name])
        print(f"N={n:>9,} {name:24s} {wall:7.3f} s  (CPU {busy:7.3f} s)  same={same}", flush=True)
    return out


@njit(cache=True)
def graph_kth_neighbour(points, tri, k):
    """Distance from each vertex to its k-th nearest, by best-first walks over the triangles' edges.

    Exact on a whole Delaunay triangulation: the i-th nearest neighbour of p
    shares a Delaunay edge with p or with one of its i - 1 nearer ones. The
    largest distance among the k vertices reached (inf when fewer are reached).
    The frontier is a few dozen vertices: a linear scan for its nearest beats
    a heap's calls.
    """
    n = len(points)
    start = np.zeros(n + 1, np.int64)
    for t in range(len(tri)):
        for j in range(3):
            start[tri[t, j] + 1] += 2
    for i in range(n):
        start[i + 1] += start[i]
    fill = start[:-1].copy()
    adj = np.empty(start[n], np.int64)
    for t in range(len(tri)):
        for j in range(3):
            a, b = tri[t, j], tri[t, (j + 1) % 3]
            adj[fill[a]] = b
            fill[a] += 1
            adj[fill[b]] = a
            fill[b] += 1
    seen = np.full(n, -1, np.int64)
    out = np.full(n, np.inf)
    fd = np.empty(256)
    fv = np.empty(256, np.int64)
    for p in range(n):
        seen[p] = p
        px, py = points[p, 0], points[p, 1]
        size = 0
        reached = 0
        worst = 0.0
        v = p
        while True:
            for e in range(start[v], start[v + 1]):
                w = adj[e]
                if seen[w] != p:
                    seen[w] = p
                    if size == len(fd):
                        fd = np.concatenate((fd, np.empty(len(fd))))
                        fv = np.concatenate((fv, np.empty(len(fv), np.int64)))
                    dx = points[w, 0] - px
                    dy = points[w, 1] - py
                    fd[size] = np.sqrt(dx * dx + dy * dy)
                    fv[size] = w
                    size += 1
            if size == 0:
                break
            best = 0
            for i in range(1, size):
                if fd[i] < fd[best]:
                    best = i
            worst = max(worst, fd[best])
            v = fv[best]
            size -= 1
            fd[best], fv[best] = fd[size], fv[size]
            reached += 1
            if reached == k:
                out[p] = worst
                break
    return out


def clip_keep(mesh: TriangleMesh, spacing: np.ndarray) -> np.ndarray:
    """clip="auto"'s rule (urbangng.mesh.layers) for a given per-vertex spacing."""
    from urbangng.mesh.layers import AUTO_CLIP_FACTOR

    tri = mesh.triangles
    p = mesh.points[tri]
    edges = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]], axis=1)
    return np.sqrt((edges * edges).sum(axis=2)).max(axis=1) <= AUTO_CLIP_FACTOR * spacing[tri].max(axis=1)


def bench_clip(n: int, repeat: int) -> dict:
    from urbangng.mesh.layers import AUTO_CLIP_NEIGHBOUR as k

    points = clustered_points(n)
    mesh = TriangleMesh.from_points(points, crs=32633)
    cut = TriangleMesh.from_points(points, crs=32633, max_edge=20.0)
    pts = mesh.points
    small = TriangleMesh.from_points(points[:1000], crs=32633)
    graph_kth_neighbour(small.points, small.triangles, k)  # compile, for these (read-only) array types
    variants = {
        "kdtree, 1 core, k=9 (before)": lambda: cKDTree(pts).query(pts, k=k + 1)[0][:, k],
        "kdtree, workers=-1, k=9": lambda: cKDTree(pts).query(pts, k=k + 1, workers=-1)[0][:, k],
        "kdtree, workers=-1, k=[9] (now)": lambda: cKDTree(pts).query(pts, k=[k + 1], workers=-1)[0][:, 0],
        "mesh edges, best-first walk (numba)": lambda: graph_kth_neighbour(pts, mesh.triangles, k),
    }
    runs: dict[str, list[float]] = {name: [] for name in variants}
    cpu: dict[str, list[float]] = {name: [] for name in variants}
    spacing: dict[str, np.ndarray] = {}
    for _ in range(repeat):
        for name, job in variants.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            spacing[name] = job()
            runs[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
    exact = spacing["kdtree, 1 core, k=9 (before)"]
    keep = clip_keep(mesh, exact)
    out = {"n_points": n, "n_vertices": mesh.n_vertices, "n_triangles": mesh.n_triangles, "variants": {}}
    for name in variants:
        out["variants"][name] = {
            "median_s": statistics.median(runs[name]), "runs_s": runs[name],
            "median_cpu_s": statistics.median(cpu[name]), "cpu_s": cpu[name],
            "vertices_whose_spacing_differs": int((spacing[name] != exact).sum()),
            "triangles_whose_clip_differs": int((clip_keep(mesh, spacing[name]) != keep).sum()),
        }
        print(f"clip N={n:,} {name:40s} {statistics.median(runs[name]):6.3f} s  "
              f"differs at {out['variants'][name]['vertices_whose_spacing_differs']} vertices", flush=True)
    on_cut = graph_kth_neighbour(cut.points, cut.triangles, k)
    out["mesh edges after max_edge=20 m"] = {
        "triangles": cut.n_triangles,
        "vertices_whose_spacing_differs": int((on_cut != exact).sum()),
        "triangles_whose_clip_differs": int((clip_keep(cut, on_cut) != clip_keep(cut, exact)).sum()),
    }
    print("clip: mesh edges after max_edge=20 m:", out["mesh edges after max_edge=20 m"], flush=True)
    return out


def machine() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    versions = {}
    for dist in ("numpy", "scipy", "shapely", "numba", "pythoncdt", "triangle", "shull", "startinpy",
                 "adaptive-triangulation"):
        try:
            versions[dist] = version(dist)
        except PackageNotFoundError:
            versions[dist] = None
    versions["geos"] = shapely.geos_version_string
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": round(os.sysconf("SC_PAGE_SIZE")
            * os.sysconf("SC_PHYS_PAGES") / 2**30, 1), "python": platform.python_version(), "versions": versions}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="N = 20,000 and 50,000; nothing written")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    sizes = (20_000, 50_000) if args.quick else (200_000, 1_000_000)
    report = {
        "date": time.strftime("%Y-%m-%d"), "machine": machine(), "repeat": args.repeat,
        "load_average_at_start": os.getloadavg(), "licences": LICENCES,
        "delaunay": [bench_backends(n, args.repeat, small=(n == sizes[0])) for n in sizes],
        "clip_spacing": bench_clip(sizes[-1], args.repeat),
        "load_average_at_end": os.getloadavg(),
    }
    if not args.quick:
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / "bench_mesh.json").write_text(json.dumps(report, indent=2) + "\n")
    else:
        print(json.dumps(report["machine"], indent=2))


if __name__ == "__main__":
    main()
