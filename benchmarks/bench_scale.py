"""Beyond one machine: a batch of synthetic towns on 1 and 2 Dask workers, tiled regions of 5M to 20M points.

Six parts (``--part``), each written to ``benchmarks/results/bench_scale.json``
as soon as it is measured:

``batch``
    ``--towns`` synthetic towns (``bench_wifi_optimum.town``, 2,000 buildings
    each, seeds 0, 1, ...), one GeoPackage each, run as one case file with a
    ``[batch]`` table (density with 20 nodes and Wi-Fi at 100 m) by
    ``run_batch`` on a LocalCluster of 1 and of 2 workers, alternately,
    ``--repeat`` times; the wall time runs from the call to the summary
    written (the cluster's start included). Throughput is cases per second.
``region``
    A synthetic region of ``--points`` weighted points (400 towns of
    lognormal sizes over a 100 km square, a sparse countryside, five lakes).
    GNG2D with ``--nodes`` nodes, once untiled (in one worker process, for
    its peak memory) and once tiled (``tiles="auto"``: one tile per million
    points) on a LocalCluster of 2 workers. Measured: wall time, peak
    resident memory of every worker and of this process, the weighted
    quantization error over every point, the node density at the seams
    against the cells beside them, the node count and duplicates.
``workers``
    Regions of ``--sizes`` points (default 5M, 10M and 20M) of the same kind,
    written as GeoParquet in Hilbert order (row groups of 200,000, the bbox
    covering column), each simplified to ``--nodes`` nodes by
    ``simplify_region`` (``tiles="auto"``) on a LocalCluster of 2 workers,
    read to written (a GeoPackage), in a fresh process: its own peak memory
    (VmHWM), its workers', the time of each stage and each tile. At
    ``--untiled-at`` (default 10M), the same command untiled in a fresh
    process (``read_region``, ``mesh_from``, ``simplify``, ``to_file``): its
    time, its peak, its mesh and error beside the region's.
``quality``
    ``simplify_region`` with 4 tiles on a region of ``--mesh-points`` points
    (default 1M; ``--mesh-nodes`` nodes, default 5,000) against the untiled
    run of the same layer: the area IoU of each against the input mesh, the
    error, the node density at the seams, the same nodes and GeoJSON bytes in
    this process and on 1, 2 and 4 workers.
``rules``
    The seam rule's choices on a region of 300,000 points, 1,000 nodes and 4
    tiles, against the median error of 3 untiled seeds: the nodes shared by
    node mass (cells of 0.25 to 2 spacings) or by raw weight, and 0 to 10
    seam-polish iterations.
``mesh``
    ``--mesh-points`` points of the same kind of region (default one
    million), meshed: the tiled (4 tiles) and untiled simplifications with the
    planar reconstruction, their area IoU against the input mesh, the
    overlap of the tiled mesh's triangles, and the tiled nodes on 0 (this
    process), 1, 2 and 4 workers, compared bit for bit and as GeoJSON files.

Usage::

    python benchmarks/bench_scale.py                        # every part
    python benchmarks/bench_scale.py --part region --points 10000000 --nodes 20000
    python benchmarks/bench_scale.py --part workers --sizes 5000000,10000000,20000000
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import resource
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

RESULTS = Path(__file__).resolve().parent / "results"

BATCH_CASE = """
[study]
name = "Town"
output = "out/town.gpkg"
seed = 0

[inputs.homes]
path = "towns/town_000.gpkg"
kind = "buildings"

[batch]
input = "homes"
glob = "towns/*.gpkg"

[[analyses]]
type = "density"
input = "homes"
n_nodes = 20

[[analyses]]
type = "wifi"
input = "homes"
radius_m = 100
"""


def peak_rss_mb() -> float:
    """The peak resident memory of the process that calls it (MiB): VmHWM of /proc/self/status."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def machine() -> dict:
    load = os.getloadavg()
    return {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "python": platform.python_version(), "load_at_start": round(load[0], 2)}


def save(results: dict, out: Path) -> None:
    out.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")


# ------------------------------------------------------------------ batch
def write_towns(folder: Path, n_towns: int, buildings: int) -> None:
    from bench_wifi_optimum import town

    (folder / "towns").mkdir(parents=True)
    (folder / "out").mkdir()
    for seed in range(n_towns):
        town(buildings, seed=seed).to_file(folder / "towns" / f"town_{seed:03d}.gpkg", engine="pyogrio")
    (folder / "case.toml").write_text(BATCH_CASE, encoding="utf-8")


def bench_batch(n_towns: int, buildings: int, repeat: int) -> dict:
    from urbangng.faces.batch import run_batch

    root = Path(tempfile.mkdtemp(prefix="bench_scale_batch_"))
    try:
        folders = {}
        for workers in (1, 2):
            folders[workers] = root / f"w{workers}"
            write_towns(folders[workers], n_towns, buildings)
        run_batch([folders[1] / "case.toml"], workers=1, summary=root / "warm.gpkg", force=True)  # numba cache
        times: dict[int, list[float]] = {1: [], 2: []}
        per_case: dict[int, list[float]] = {1: [], 2: []}
        for _ in range(repeat):
            for workers in (1, 2):
                start = time.perf_counter()
                run = run_batch([folders[workers] / "case.toml"], workers=workers,
                                summary=folders[workers] / "summary.gpkg", force=True, overwrite=True)
                times[workers].append(time.perf_counter() - start)
                assert not run.failed, [o.error for o in run.failed]
                per_case[workers].append(statistics.median(o.seconds for o in run.outcomes))
                print(f"batch: {n_towns} towns on {workers} worker(s): {times[workers][-1]:.1f} s", flush=True)
        med = {w: statistics.median(t) for w, t in times.items()}
        return {"towns": n_towns, "buildings_per_town": buildings, "repeat": repeat,
                "seconds": {str(w): t for w, t in times.items()},
                "median_s": {str(w): m for w, m in med.items()},
                "cases_per_s": {str(w): n_towns / m for w, m in med.items()},
                "median_case_s": {str(w): statistics.median(v) for w, v in per_case.items()},
                "speed_up_2_over_1": med[1] / med[2]}
    finally:
        shutil.rmtree(root, ignore_errors=True)


# ----------------------------------------------------------------- region
def region(n: int, seed: int = 0, side: float = 100_000.0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` weighted points: towns of lognormal size (400 over 100 km), a countryside, five lakes."""
    rng = np.random.default_rng(seed)
    k = max(10, round(400 * (side / 100_000.0) ** 2))  # 4 towns per 100 km², whatever the region's size
    towns = rng.random((k, 2)) * side
    size = np.exp(rng.normal(np.log(600), 0.6, k))
    people = rng.pareto(1.2, k) + 1
    urban = int(0.85 * n)
    which = rng.choice(k, urban, p=people / people.sum())
    xy = np.concatenate([towns[which] + rng.normal(0, 1, (urban, 2)) * size[which, None],
                         rng.random((n - urban, 2)) * side])
    lakes, radii = rng.random((5, 2)) * side, rng.uniform(0.02, 0.05, 5) * side
    dry = np.ones(len(xy), bool)
    for centre, radius in zip(lakes, radii, strict=True):
        dry &= np.hypot(*(xy - centre).T) > radius
    xy = np.clip(xy[dry], 0, side)
    return xy, np.exp(rng.normal(4.5, 0.8, len(xy)))  # floor areas, m²


def weighted_qe(xy: np.ndarray, w: np.ndarray, nodes: np.ndarray, chunk: int = 2_000_000) -> float:
    from urbangng.gng.tiling import nearest_sums

    total = np.zeros(4)
    for start in range(0, len(xy), chunk):
        total += nearest_sums(xy[start:start + chunk], w[start:start + chunk], nodes).sum(axis=1)
    return float(total[3] / total[0])


def seam_density(plan, xy: np.ndarray, w: np.ndarray, nodes: np.ndarray, reference: np.ndarray) -> dict:
    """Per tile: its nodes in its seam band against the untiled run's there, over the same in the band beside it.

    Nodes per unit weight vary with the density itself (as its square root),
    so a band is compared through the untiled run's nodes in it: 1 means the
    tiled density at the seam is the untiled one, relative to the cells beside
    the seam (up to two halos further in).
    """
    from scipy.ndimage import binary_dilation

    band_cells = plan.seam_cells
    beside_cells = binary_dilation(band_cells, np.ones((3, 3), bool), iterations=2 * plan.halo_cells) & ~band_cells
    ratios = []
    for t in range(plan.n_tiles):
        rate = []
        for cells in (band_cells, beside_cells):
            counts = []
            for at in (nodes, reference):
                i, j = plan.grid.cells(at)
                counts.append(((plan.tile_of_cell[i, j] == t) & cells[i, j]).sum())
            rate.append(counts[0] / counts[1] if counts[1] else np.nan)
        if rate[0] == rate[0] and rate[1] == rate[1] and rate[1] > 0:
            ratios.append(rate[0] / rate[1])
    ratios = np.array(ratios)
    if not len(ratios):
        return {"band_over_beside": [], "max_deviation": None, "median_deviation": None}
    return {"band_over_beside": [round(float(r), 4) for r in ratios],
            "max_deviation": float(np.abs(ratios - 1).max()), "median_deviation": float(np.median(np.abs(ratios - 1)))}


def _untiled_task(xy: np.ndarray, w: np.ndarray, m: int, seed: int) -> tuple[np.ndarray, float, float]:
    from urbangng import GNG2D

    start = time.perf_counter()
    nodes = GNG2D(m, random_state=seed).fit(xy, sample_weight=w).nodes_
    return nodes, time.perf_counter() - start, peak_rss_mb()


def bench_region(n: int, m: int, seed: int, tiles: str | int = "auto") -> dict:
    from distributed import Client, LocalCluster

    from urbangng.gng.tiling import plan_tiles, train_tiled

    start = time.perf_counter()
    xy, w = region(n, seed)
    made = time.perf_counter() - start
    print(f"region: {len(xy):,} points in {made:.1f} s", flush=True)
    out: dict = {"points": len(xy), "nodes": m, "generate_s": made}
    # Untiled: one GNG2D run, in one worker process so that its peak memory is its own.
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        start = time.perf_counter()
        f_xy, f_w = client.scatter(xy, direct=True), client.scatter(w, direct=True)
        nodes_1, fit_s, rss = client.submit(_untiled_task, f_xy, f_w, m, seed).result()
        out["untiled"] = {"wall_s": time.perf_counter() - start, "fit_s": fit_s, "worker_peak_rss_mb": rss}
        # The same run with another seed: how far two untiled runs differ by chance, at the seams too.
        nodes_2 = client.submit(_untiled_task, f_xy, f_w, m, seed + 1).result()[0]
    print(f"untiled: {out['untiled']}", flush=True)
    # Tiled on two workers.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        start = time.perf_counter()
        tiled = train_tiled(xy, w, m, tiles=tiles, random_state=seed)
        wall = time.perf_counter() - start
        rss = client.run(peak_rss_mb)
    out["tiled"] = {"wall_s": wall, "phases_s": tiled.seconds, "tiles": tiled.plan.n_tiles, "halo_m": tiled.plan.halo_m,
                    "grid_level": tiled.plan.grid.level, "seam_nodes": int(tiled.seam.sum()),
                    "per_tile": tiled.per_tile, "worker_peak_rss_mb": sorted(rss.values()),
                    "client_peak_rss_mb": peak_rss_mb()}
    print(f"tiled: wall {wall:.1f} s, workers {sorted(rss.values())} MiB", flush=True)
    qe_1, qe_t = weighted_qe(xy, w, nodes_1), tiled.qe
    plan = plan_tiles(xy, w, m, tiled.plan.n_tiles)
    out["quality"] = {
        "qe_untiled_m2": qe_1, "qe_tiled_m2": qe_t, "qe_ratio": qe_t / qe_1,
        "n_nodes_tiled": len(tiled.nodes), "duplicate_nodes": len(tiled.nodes) - len(np.unique(tiled.nodes, axis=0)),
        "seam_density": seam_density(plan, xy, w, tiled.nodes, nodes_1),
        "seam_density_other_seed": seam_density(plan, xy, w, nodes_2, nodes_1),
        "qe_untiled_other_seed_m2": weighted_qe(xy, w, nodes_2),
        "seam_nodes_tiled": int(plan.seam_cells[plan.grid.cells(tiled.nodes)].sum()),
        "seam_nodes_untiled": int(plan.seam_cells[plan.grid.cells(nodes_1)].sum()),
    }
    print(f"quality: {out['quality']['qe_ratio']:.4f} QE ratio", flush=True)
    return out


# ------------------------------------------------------------------- mesh
def bench_mesh(n: int, m: int, seed: int) -> dict:
    import shapely
    from distributed import Client, LocalCluster

    from urbangng import TriangleMesh, simplify, write_layers
    from urbangng.gng.tiling import train_tiled

    xy, w = region(n, seed, side=100_000.0 * np.sqrt(n / 10_000_000))
    start = time.perf_counter()
    mesh = TriangleMesh.from_points(xy, crs=32633, weights=w)
    out: dict = {"points": len(xy), "nodes": m, "mesh_s": time.perf_counter() - start}
    runs = {}
    for name, tiles in (("untiled", None), ("tiled", 4)):
        start = time.perf_counter()
        runs[name] = simplify(mesh, m, random_state=seed, reconstruction="planar", tiles=tiles, workers=0)
        out[f"{name}_s"] = time.perf_counter() - start
        quality = runs[name].evaluate()
        out[name] = {k: quality[k] for k in ("area_iou", "quantization_rms_weighted_m", "hausdorff_m")}
        print(f"mesh {name}: {out[name]}", flush=True)
    tri = shapely.polygons(runs["tiled"].simplified.points[runs["tiled"].simplified.triangles])
    union = shapely.union_all(tri)
    out["tiled_overlap_m2"] = float(shapely.area(tri).sum() - union.area)
    out["tiled_area_m2"] = float(union.area)
    out["iou_difference"] = out["tiled"]["area_iou"] - out["untiled"]["area_iou"]
    # The same nodes, and the same file, whatever ran the tiles.
    digests, nodes = {}, {}
    folder = Path(tempfile.mkdtemp(prefix="bench_scale_same_"))
    try:
        for workers in (0, 1, 2, 4):
            if workers == 0:
                nodes[workers] = train_tiled(mesh.points, mesh.weights, m, tiles=4, random_state=seed,
                                             workers=0).nodes
            else:
                with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, Client(cluster):
                    nodes[workers] = train_tiled(mesh.points, mesh.weights, m, tiles=4, random_state=seed).nodes
            (folder / str(workers)).mkdir()
            layer = TriangleMesh.from_points(nodes[workers], crs=32633).to_gdfs()["vertices"]
            path = write_layers({"nodes": layer}, folder / str(workers) / "tiled.geojson")[0]
            digests[workers] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    out["same_bits_on_0_1_2_4_workers"] = all(np.array_equal(nodes[0], v) for v in nodes.values())
    out["geojson_sha256"] = digests
    return out


# ------------------------------------------------------------------ rules
def bench_rules(n: int, m: int, tiles: int, seed: int) -> dict:
    """The seam rule's choices on one region: the nodes' shares (node mass or raw weight), its cell, the polish."""
    import urbangng.gng.tiling as tiling
    from urbangng import GNG2D

    xy, w = region(n, seed)
    untiled = [weighted_qe(xy, w, GNG2D(m, random_state=s).fit(xy, sample_weight=w).nodes_) for s in range(3)]
    base = statistics.median(untiled)
    out: dict = {"points": len(xy), "nodes": m, "tiles": tiles, "qe_untiled_m2_seeds_0_1_2": untiled}
    defaults = tiling.MASS_CELL, tiling.SEAM_ITER, tiling.node_mass

    def run(**change) -> dict:
        tiling.MASS_CELL = change.get("mass_cell", defaults[0])
        tiling.SEAM_ITER = change.get("seam_iter", defaults[1])
        tiling.node_mass = change.get("node_mass", defaults[2])
        try:
            tr = tiling.train_tiled(xy, w, m, tiles=tiles, random_state=seed, workers=0)
        finally:
            tiling.MASS_CELL, tiling.SEAM_ITER, tiling.node_mass = defaults
        kept = [p["kept"] / p["nodes"] - 1 for p in tr.per_tile]
        return {"qe_ratio": tr.qe / base, "kept_over_share_minus_1": [round(k, 3) for k in kept]}

    out["mass_cell"] = {str(c): run(mass_cell=c) for c in (0.25, 0.5, 1.0, 2.0)}
    out["shares_by_raw_weight"] = run(node_mass=lambda xy, w, spacing: w)
    out["seam_iter"] = {str(i): run(seam_iter=i) for i in (0, 2, 3, 5, 10)}
    return out


# ---------------------------------------------------------------- workers
def write_region(path: Path, n: int, seed: int, rows_per_group: int = 200_000) -> int:
    """The synthetic region as a GeoParquet file ``urbangng convert`` would write: Hilbert-ordered row groups."""
    import geopandas as gpd
    import shapely

    from urbangng.gng.tiling import Grid
    from urbangng.loaders.conversion import hilbert_index

    xy, w = region(n, seed)
    xy = xy + np.array([400_000.0, 5_500_000.0])  # UTM 33N, as a national layer would be
    lo = xy.min(axis=0)
    i, j = Grid(lo, xy.max(axis=0) - lo, 10).cells(xy)
    order = np.argsort(hilbert_index(i, j, 10), kind="stable")
    gdf = gpd.GeoDataFrame({"floor_area_m2": w[order]}, geometry=shapely.points(xy[order]), crs="EPSG:32633")
    gdf.to_parquet(path, write_covering_bbox=True, row_group_size=rows_per_group)
    return len(gdf)


def bench_region_quality(n: int, m: int, seed: int) -> dict:
    """``simplify_region`` (4 tiles) against the untiled run on a region small enough to measure whole.

    The area IoU of each simplified mesh against the input mesh, the error,
    the node density at the seams, and the same nodes and GeoJSON bytes in
    this process and on 1, 2 and 4 workers.
    """
    from distributed import Client, LocalCluster

    from urbangng import evaluate_meshes, mesh_from, read_region, simplify, simplify_region, write_layers
    from urbangng.gng.tiling import nearest_sums

    root = Path(tempfile.mkdtemp(prefix="bench_scale_quality_"))
    try:
        path = root / "region.parquet"
        write_region(path, n, seed)
        mesh = mesh_from(read_region(path), weight="floor_area_m2")
        untiled = simplify(mesh, m, random_state=seed)
        runs, digests = {}, {}
        for workers in (0, 1, 2, 4):
            if workers == 0:
                runs[0] = simplify_region(path, m, tiles=4, weight="floor_area_m2", random_state=seed, workers=0)
            else:
                with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, Client(cluster):
                    runs[workers] = simplify_region(path, m, tiles=4, weight="floor_area_m2", random_state=seed)
            (root / str(workers)).mkdir()
            files = write_layers(runs[workers].to_gdfs(), root / str(workers) / "region.geojson")
            digests[workers] = hashlib.sha256(b"".join(Path(f).read_bytes() for f in sorted(files))).hexdigest()
        tiled = runs[0]

        def qe(nodes: np.ndarray) -> float:
            s = nearest_sums(mesh.points, mesh.weights, nodes)
            return float(s[3].sum() / s[0].sum())

        iou_t = evaluate_meshes(mesh, tiled.simplified)["area_iou"]
        iou_u = evaluate_meshes(mesh, untiled.simplified)["area_iou"]
        return {"points": mesh.n_vertices, "nodes": m, "tiles": tiled.plan.n_tiles,
                "area_iou_tiled": iou_t, "area_iou_untiled": iou_u, "iou_difference": iou_t - iou_u,
                "qe_ratio": qe(tiled.nodes) / qe(untiled.nodes),
                "seam_density": seam_density(tiled.plan, mesh.points, mesh.weights, tiled.nodes, untiled.nodes),
                "same_bits_on_0_1_2_4_workers": all(
                    np.array_equal(r.nodes, tiled.nodes) and np.array_equal(r.simplified.triangles,
                                                                            tiled.simplified.triangles)
                    for r in runs.values()),
                "geojson_sha256": digests}
    finally:
        shutil.rmtree(root, ignore_errors=True)


def _region_run(path: str, m: int, seed: int, workers: int, queue) -> None:
    """A child process: ``simplify_region`` read to written, its own peak memory and its workers'."""
    from distributed import Client, LocalCluster

    from urbangng import simplify_region

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        start = time.perf_counter()
        result = simplify_region(path, m, weight="floor_area_m2", random_state=seed)
        result.to_file(Path(path).with_name("region_out.gpkg"), overwrite=True)
        wall = time.perf_counter() - start
        workers_rss = sorted(client.run(peak_rss_mb).values())
    training = result.model.tiles_
    queue.put({"wall_s": wall, "phases_s": training.seconds, "tiles": result.plan.n_tiles,
               "halo_m": result.plan.halo_m, "seam_nodes": int(training.seam.sum()), "per_tile": training.per_tile,
               "caller_peak_rss_mb": peak_rss_mb(), "worker_peak_rss_mb": workers_rss, "qe_m2": training.qe,
               "nodes": result.nodes.tolist(), "distinct_nodes": len(np.unique(result.nodes, axis=0)),
               "triangles": result.simplified.n_triangles, "mesh": result.original})


def _untiled_run(path: str, m: int, seed: int, queue) -> None:
    """A child process: the same command untiled, read to written: read, mesh, simplify, write."""
    from urbangng import mesh_from, read_region, simplify
    from urbangng.gng.tiling import nearest_sums
    from urbangng.mesh.triangles import doubled_signed_areas

    start = time.perf_counter()
    mesh = mesh_from(read_region(path), weight="floor_area_m2")
    result = simplify(mesh, m, random_state=seed)
    result.to_file(Path(path).with_name("untiled_out.gpkg"), overwrite=True)
    wall = time.perf_counter() - start
    s = nearest_sums(mesh.points, mesh.weights, result.nodes)
    queue.put({"wall_s": wall, "peak_rss_mb": peak_rss_mb(), "qe_m2": float(s[3].sum() / s[0].sum()),
               "nodes": result.nodes.tolist(), "triangles": result.simplified.n_triangles,
               "mesh_triangles": mesh.n_triangles,
               "mesh_area_m2": float(np.abs(doubled_signed_areas(mesh.points, mesh.triangles)).sum() / 2)})


def _in_child(target, *args) -> dict:
    import multiprocessing

    context = multiprocessing.get_context("spawn")  # a fresh process: its peak is its own
    queue = context.Queue()
    child = context.Process(target=target, args=(*args, queue))
    child.start()
    out = queue.get()
    child.join()
    return out


def bench_workers(sizes: list[int], m: int, seed: int, untiled_at: list[int], workers: int = 2) -> dict:
    """Regions on the workers: caller memory at each size; at ``untiled_at``, the untiled run beside it."""
    from scipy.spatial import cKDTree

    from urbangng.mesh.delaunay import delaunay_backend

    root = Path(tempfile.mkdtemp(prefix="bench_scale_workers_"))
    out: dict = {"nodes": m, "workers": workers, "delaunay": delaunay_backend(), "runs": {}}
    try:
        for n in sizes:
            path = root / f"region_{n}.parquet"
            start = time.perf_counter()
            points = write_region(path, n, seed)
            run: dict = {"points": points, "write_s": time.perf_counter() - start}
            run["region"] = _in_child(_region_run, str(path), m, seed, workers)
            print(f"workers: {points:,} points: {run['region']['wall_s']:.1f} s, caller "
                  f"{run['region']['caller_peak_rss_mb']:.0f} MiB, workers {run['region']['worker_peak_rss_mb']}",
                  flush=True)
            if n in untiled_at:
                run["untiled"] = _in_child(_untiled_run, str(path), m, seed)
                tiled_nodes, untiled_nodes = np.array(run["region"]["nodes"]), np.array(run["untiled"]["nodes"])
                run["compare"] = {
                    "wall_ratio": run["region"]["wall_s"] / run["untiled"]["wall_s"],
                    "qe_ratio": run["region"]["qe_m2"] / run["untiled"]["qe_m2"],
                    "mesh_triangles_equal": run["region"]["mesh"]["triangles"] == run["untiled"]["mesh_triangles"],
                    "mesh_area_ratio": run["region"]["mesh"]["area_m2"] / run["untiled"]["mesh_area_m2"],
                    "median_node_shift_m": float(np.median(cKDTree(untiled_nodes).query(tiled_nodes)[0])),
                }
                print(f"untiled: {run['untiled']['wall_s']:.1f} s, {run['untiled']['peak_rss_mb']:.0f} MiB; "
                      f"{run['compare']}", flush=True)
            for part in ("region", "untiled"):
                run.get(part, {}).pop("nodes", None)
            out["runs"][str(n)] = run
            path.unlink()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=["batch", "region", "workers", "quality", "mesh", "rules", "all"],
                        default="all")
    parser.add_argument("--sizes", default="5000000,10000000,20000000", help="workers: the region sizes")
    parser.add_argument("--untiled-at", default="10000000", help="workers: the sizes also run untiled")
    parser.add_argument("--towns", type=int, default=50)
    parser.add_argument("--buildings", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--points", type=int, default=10_000_000)
    parser.add_argument("--nodes", type=int, default=20_000)
    parser.add_argument("--tiles", default="auto", help="tiles of the region (default auto: one per million points)")
    parser.add_argument("--mesh-points", type=int, default=1_000_000)
    parser.add_argument("--mesh-nodes", type=int, default=5_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="bench_scale.json")
    args = parser.parse_args()
    out = RESULTS / args.out
    results = json.loads(out.read_text(encoding="utf-8")) if out.exists() else {}
    results["machine"] = machine()
    if args.part in ("batch", "all"):
        results["batch"] = bench_batch(args.towns, args.buildings, args.repeat)
        save(results, out)
    if args.part in ("region", "all"):
        tiles = args.tiles if args.tiles == "auto" else int(args.tiles)
        results["region"] = bench_region(args.points, args.nodes, args.seed, tiles)
        save(results, out)
    if args.part in ("workers", "all"):
        results["workers"] = bench_workers([int(v) for v in args.sizes.split(",")], args.nodes, args.seed,
                                           [int(v) for v in args.untiled_at.split(",") if v])
        save(results, out)
    if args.part in ("quality", "all"):
        results["region_quality"] = bench_region_quality(args.mesh_points, args.mesh_nodes, args.seed)
        save(results, out)
    if args.part in ("mesh", "all"):
        results["mesh"] = bench_mesh(args.mesh_points, args.mesh_nodes, args.seed)
        save(results, out)
    if args.part in ("rules", "all"):
        results["rules"] = bench_rules(300_000, 1000, 4, args.seed)
        save(results, out)
    print(json.dumps({k: v for k, v in results.items() if k != "machine"}, indent=1)[:4000])


if __name__ == "__main__":
    main()
