"""GNG2D against the usual ways of simplifying a planar mesh, at the same number of nodes.

For each input mesh and each M (N/20 and N/100), every method below gives M
points (or a mesh of about M vertices), and urbangng.metrics.evaluate_meshes
measures the result against the original:

- gng-paper, gng-planar: GNG2D (defaults) and both reconstructions;
  gng-paper-1000: a third of the default budget (n_iter = 1000 * M), for
  the time at the error MiniBatchKMeans reaches;
- gng-paper-lloyd: GNG2D with the final Lloyd polish (lloyd_iter=5), the
  paper's reconstruction; gng-constrained: the same nodes, triangulated
  inside the simplified outline (reconstruction="constrained");
- gng-paper-lloyd-auto, gng-constrained-auto: the same two with the budget
  by convergence (n_iter="auto", the command line's default) instead of the
  fixed 3000 * M;
- kmeans-paper/-planar/-constrained: full k-means (scikit-learn KMeans, k-means++, one
  start) centres through the same reconstructions; skipped when N * M > 2e9
  (one Lloyd pass then costs more than the whole GNG2D run);
- minibatch-paper/-planar: MiniBatchKMeans centres (batch 4096, one start);
  skipped when N * M > 1e10 (its k-means++ start alone is O(3 M^2));
- grid-paper/-planar/-constrained: uniform-grid vertex clustering, the cell size chosen
  by bisection so that at most M cells, as close to M as the grid allows,
  are occupied; each cell's centroid is a node (n_nodes in the CSV says how
  many);
- random-paper/-planar: M vertices drawn at random;
- quadric: quadric edge collapse (pyfqmr, z = 0, borders preserved) to 2M
  triangles; on a flat mesh every interior collapse costs nothing, so it
  keeps the outline and thins the interior arbitrarily.

The meshes are unweighted, so every method optimises the same thing, but
for one weighted synthetic city (floor area): there GNG2D draws its signals
by weight, k-means and MiniBatchKMeans take the weights as sample_weight,
grid cells take weighted centroids, and the table's error is the weighted
one. The rows also count the simplified edges longer than 3 times the local
node spacing (the distance from either end to its nearest other node) that
stray more than that spacing from the ground the original covers
(long_bare_edges), and the constrained mesh's outline vertices
(n_vertices - n_nodes). Each method
runs in a fresh process on the saved mesh, after its imports and JIT
warm-up, and reports its wall time (training or clustering plus
reconstruction) and its peak resident memory: of the whole process (Python,
libraries and the mesh included) and above the process's size when the method
started. Competitors whose package is missing (the ``bench`` extra) are
skipped with a message. Every method runs with one thread (OMP_NUM_THREADS=1
in its process), as GNG2D does.

    python benchmarks/compare.py                  # everything, up to N = 1,000,000
    python benchmarks/compare.py --max-n 100000
    python benchmarks/compare.py --report                      # table + figure from the CSV

Writes benchmarks/results/compare.csv and compare.png.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import urbangng as ug
from urbangng import datasets
from urbangng.metrics import covered_region, evaluate_meshes

RESULTS = Path(__file__).resolve().parent / "results"
CSV = RESULTS / "compare.csv"
PNG = RESULTS / "compare.png"
SEED = 0
KMEANS_MAX_WORK = 2e9  # N * M
MINIBATCH_MAX_WORK = 1e10  # N * M: k-means++ on 3M points and M-wide batches beyond that take too long


def inputs(max_n: int) -> dict[str, ug.TriangleMesh]:
    """The bundled samples, meshed as the loaders benchmark does, unweighted; synthetic cities."""
    get = datasets.get_path
    cases = {
        "helsinki roads": lambda: ug.mesh_from(ug.load_roads(get("helsinki"))),
        "helsinki buildings": lambda: ug.mesh_from(ug.load_buildings(get("helsinki"))),
        "leeds roads (25 m)": lambda: ug.mesh_from(ug.load_roads(get("leeds"), network_type="drive"), densify=25.0),
        "bubenec plots": lambda: ug.mesh_from(ug.load_parcels(get("bubenec"), layer="plots"), points="vertices"),
        "catastro buildings": lambda: ug.mesh_from(ug.load_buildings(get("catastro-tenerife"))),
    }
    for n in (10_000, 100_000, 1_000_000):
        if n <= max_n:
            cases[f"synthetic {n:,}"] = lambda n=n: ug.mesh_from(datasets.synthetic_city(n, seed=0))
    cases["synthetic 100,000 weighted"] = lambda: ug.mesh_from(datasets.synthetic_city(100_000, seed=0),
                                                               weight="floor_area_m2")
    return cases


# ------------------------------------------------------------------ methods
def _reconstructed(mesh, centres, method):
    rec = ug.reconstruct(mesh, centres, method=method)
    return rec.mesh, rec.inverted, rec.n_nodes


def run_gng(mesh, m, method):
    result = ug.simplify(mesh, m, random_state=SEED, reconstruction=method)
    return result.simplified, result.inverted, len(result.nodes)


def run_gng_short(mesh, m, method):
    result = ug.simplify(mesh, m, random_state=SEED, reconstruction=method, n_iter=1000 * m)
    return result.simplified, result.inverted, len(result.nodes)


def run_gng_lloyd(mesh, m, method):
    # The fixed default budget, as the recorded rows were measured (simplify() now stops by convergence
    # before a polish: benchmarks/bench_budget.py compares the two).
    result = ug.simplify(mesh, m, random_state=SEED, reconstruction=method, lloyd_iter=5, n_iter=None)
    return result.simplified, result.inverted, len(result.nodes)


def run_gng_lloyd_auto(mesh, m, method):
    # The command line's defaults: the budget by convergence, then the polish.
    result = ug.simplify(mesh, m, random_state=SEED, reconstruction=method, lloyd_iter=5, n_iter="auto")
    return result.simplified, result.inverted, len(result.nodes)


def run_kmeans(mesh, m, method):
    from sklearn.cluster import KMeans

    centres = KMeans(m, n_init=1, random_state=SEED).fit(mesh.points, sample_weight=mesh.weights).cluster_centers_
    return _reconstructed(mesh, centres, method)


def run_minibatch(mesh, m, method):
    from sklearn.cluster import MiniBatchKMeans

    model = MiniBatchKMeans(m, n_init=1, batch_size=4096, random_state=SEED)
    return _reconstructed(mesh, model.fit(mesh.points, sample_weight=mesh.weights).cluster_centers_, method)


def grid_centres(points: np.ndarray, m: int, weights: np.ndarray | None = None) -> np.ndarray:
    """(Weighted) centroids of the vertices in each cell of the square grid with about ``m`` occupied cells."""
    lo = points.min(axis=0)
    extent = float(np.ptp(points, axis=0).max())

    def cells(side):
        ij = np.floor((points - lo) / side).astype(np.int64)
        return np.unique(ij[:, 0] * (int(extent / side) + 2) + ij[:, 1], return_inverse=True)

    small, large = extent / (4 * math.sqrt(m)) / 100, extent  # many cells .. one cell
    for _ in range(60):  # bisection on the cell side (occupied cells fall as it grows)
        side = math.sqrt(small * large)
        if len(cells(side)[0]) > m:
            small = side
        else:
            large = side
    keys, inverse = cells(large)
    inverse = inverse.ravel()
    w = np.ones(len(points)) if weights is None else weights
    mass = np.bincount(inverse, weights=w)
    # A cell whose vertices all weigh nothing keeps its plain centroid.
    w = np.where(mass[inverse] > 0, w, 1.0)
    mass = np.bincount(inverse, weights=w)
    return np.column_stack([np.bincount(inverse, weights=points[:, k] * w) / mass for k in (0, 1)])


def run_grid(mesh, m, method):
    return _reconstructed(mesh, grid_centres(mesh.points, m, mesh.weights), method)


def run_random(mesh, m, method):
    pick = np.random.default_rng(SEED).choice(mesh.n_vertices, m, replace=False)
    return _reconstructed(mesh, mesh.points[pick], method)


def run_quadric(mesh, m, method):
    import pyfqmr

    simplifier = pyfqmr.Simplify()
    simplifier.setMesh(np.column_stack([mesh.points, np.zeros(mesh.n_vertices)]), mesh.triangles.astype(np.int32))
    simplifier.simplify_mesh(target_count=2 * m, aggressiveness=7, preserve_border=True, verbose=False)
    verts, faces, _ = simplifier.getMesh()
    xy = np.ascontiguousarray(verts[:, :2], dtype=np.float64)
    faces = faces.astype(np.int64)
    a, b, c = xy[faces[:, 0]], xy[faces[:, 1]], xy[faces[:, 2]]
    signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    # collapsed past a neighbour: folded; every vertex counts as a node
    return ug.TriangleMesh(xy, faces, mesh.crs), signed < 0, len(xy)


METHODS = {
    "gng-paper": (run_gng, "paper", None),
    "gng-planar": (run_gng, "planar", None),
    "gng-paper-1000": (run_gng_short, "paper", None),
    "gng-paper-lloyd": (run_gng_lloyd, "paper", None),
    "gng-constrained": (run_gng_lloyd, "constrained", None),
    "gng-paper-lloyd-auto": (run_gng_lloyd_auto, "paper", None),
    "gng-constrained-auto": (run_gng_lloyd_auto, "constrained", None),
    "kmeans-paper": (run_kmeans, "paper", "sklearn"),
    "kmeans-planar": (run_kmeans, "planar", "sklearn"),
    "kmeans-constrained": (run_kmeans, "constrained", "sklearn"),
    "minibatch-paper": (run_minibatch, "paper", "sklearn"),
    "minibatch-planar": (run_minibatch, "planar", "sklearn"),
    "grid-paper": (run_grid, "paper", None),
    "grid-planar": (run_grid, "planar", None),
    "grid-constrained": (run_grid, "constrained", None),
    "random-paper": (run_random, "paper", None),
    "random-planar": (run_random, "planar", None),
    "quadric": (run_quadric, None, "pyfqmr"),
}


# ----------------------------------------------------------------- harness
def _status_mb(field: str) -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024  # kB
    raise RuntimeError(f"no {field} in /proc/self/status")


def child_main(name: str, m: int, mesh_file: str, out_file: str) -> None:
    """Run one method in this fresh process on a mesh saved by the parent; save its result."""
    data = np.load(mesh_file)
    weights = data["weights"] if data["weights"].size else None
    mesh = ug.TriangleMesh(data["points"], data["triangles"], str(data["crs"]), weights)
    _warm_up(name)
    func, method, _ = METHODS[name]
    start_mb = _status_mb("VmRSS")
    start = time.perf_counter()
    simplified, inverted, n_nodes = func(mesh, m, method)
    seconds = time.perf_counter() - start
    np.savez(out_file, points=simplified.points, triangles=simplified.triangles, inverted=inverted,
             n_nodes=n_nodes, seconds=seconds, peak_mb=_status_mb("VmHWM"), start_mb=start_mb)


def _warm_up(name: str) -> None:
    """Compile (or load) GNG2D's kernels and import the competitor before the clock starts."""
    if name.startswith("gng"):
        pts = np.random.default_rng(0).random((500, 2)) * 1000
        ug.simplify(ug.TriangleMesh.from_points(pts, crs=32633), 20, random_state=0)
    mod = METHODS[name][2]
    if mod:
        importlib.import_module({"sklearn": "sklearn.cluster"}.get(mod, mod))


def measure(mesh: ug.TriangleMesh, mesh_file: Path, m: int, name: str) -> dict:
    """One method in a fresh process (so its peak memory is its own), measured here."""
    out_file = mesh_file.with_name(f"{name}.npz")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # one thread, as GNG2D trains
    subprocess.run([sys.executable, __file__, "--child", name, str(m), str(mesh_file), str(out_file)],
                   check=True, env=env)
    res = np.load(out_file)
    simplified = ug.TriangleMesh(res["points"], res["triangles"], mesh.crs)
    nodes = res["points"][: int(res["n_nodes"])]
    row = evaluate_meshes(mesh, simplified, nodes=nodes, inverted=res["inverted"])
    row.setdefault("quantization_rms_weighted_m", float("nan"))
    row["long_bare_edges"] = long_bare_edges(mesh, simplified, nodes)
    row["outline_vertices"] = simplified.n_vertices - len(nodes)
    return {"seconds": float(res["seconds"]), "peak_mb": float(res["peak_mb"]),
            "peak_above_start_mb": float(res["peak_mb"] - res["start_mb"]), **row}


def long_bare_edges(original: ug.TriangleMesh, simplified: ug.TriangleMesh, nodes: np.ndarray) -> int:
    """Simplified edges longer than 3 local node spacings that stray more than one spacing from the original.

    The local node spacing of an edge is the larger, at its two ends, of the
    distance to the nearest other node (for an outline vertex, to the second
    nearest node); an edge strays over ground without data when a point of it
    (17 evenly spaced, the ends included) lies farther than that spacing from
    the ground the original mesh covers.
    """
    import shapely
    from scipy.spatial import cKDTree

    edges = simplified.edges
    gap = cKDTree(nodes).query(simplified.points, k=2)[0][:, 1]
    spacing = gap[edges].max(axis=1)
    long = simplified.edge_lengths > 3 * spacing
    if not long.any():
        return 0
    a, b = simplified.points[edges[long, 0]], simplified.points[edges[long, 1]]
    t = np.linspace(0.0, 1.0, 17)
    samples = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
    region = original.region()
    shapely.prepare(region)
    stray = shapely.distance(region, shapely.points(samples.reshape(-1, 2))).reshape(len(a), -1).max(axis=1)
    return int((stray > spacing[long]).sum())


def run(max_n: int, only: list[str] | None) -> None:
    """Measure every method (or those in ``only``, replacing their rows of an existing CSV)."""
    missing = {mod for _, _, mod in METHODS.values() if mod and importlib.util.find_spec(mod) is None}
    for mod in sorted(missing):
        print(f"skipping the competitors that need {mod!r}: install it (pip install -e '.[bench]')", flush=True)
    if only and CSV.exists():  # keep the other methods' rows
        import pandas as pd

        kept = pd.read_csv(CSV)
        kept[~kept.method.isin(only)].to_csv(CSV, index=False)
        rows = [None]  # append below, after the kept rows
    else:
        rows = []
    tmp = Path(tempfile.mkdtemp(prefix="urbangng-compare-"))
    for label, build in inputs(max_n).items():
        mesh = build()
        covered_region(mesh)  # cached for every method's evaluation
        mesh_file = tmp / "mesh.npz"
        np.savez(mesh_file, points=mesh.points, triangles=mesh.triangles, crs=mesh.crs.to_wkt(),
                 weights=np.empty(0) if mesh.weights is None else mesh.weights)
        for divisor in (20, 100):
            m = mesh.n_vertices // divisor
            if m < 10:
                print(f"{label} M=N/{divisor}: skipped (M = {m} < 10 nodes)", flush=True)
                continue
            for name, (_, _, mod) in METHODS.items():
                if mod in missing or (only and name not in only):
                    continue
                cap = {"kmeans": KMEANS_MAX_WORK, "minibatch": MINIBATCH_MAX_WORK}.get(name.split("-")[0])
                if cap is not None and mesh.n_vertices * m > cap:
                    print(f"{label} M=N/{divisor}: {name} skipped (N*M > {cap:.0e})", flush=True)
                    continue
                row = {"input": label, "n": mesh.n_vertices, "divisor": divisor, "m": m, "method": name,
                       **measure(mesh, mesh_file, m, name)}
                _append(row, first=not rows)  # (a kept CSV counts as written)
                rows.append(row)
                print(f"{label} M=N/{divisor} {name}: QE {row['quantization_mse_m2']:.4g} m², "
                      f"IoU {row['area_iou']:.3f}, Hausdorff {row['hausdorff_m']:.1f} m, "
                      f"{row['seconds']:.2f} s, peak {row['peak_mb']:.0f} MB "
                      f"(+{row['peak_above_start_mb']:.0f})", flush=True)
    shutil.rmtree(tmp, ignore_errors=True)
    report()


def _append(row: dict, *, first: bool) -> None:
    """Write each row as it comes, so that a long run keeps what it measured."""
    RESULTS.mkdir(exist_ok=True)
    if first:
        fields = list(row)
    else:  # the header's order: a weighted input's rows hold their keys in another order
        with CSV.open(newline="") as fh:
            fields = next(csv.reader(fh))
    with CSV.open("w" if first else "a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        if first:
            writer.writeheader()
        writer.writerow(row)


# ------------------------------------------------------------------ report
def report() -> None:
    """Markdown table (stdout) and figure from compare.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    df = pd.read_csv(CSV)
    order = {name: i for i, name in enumerate(dict.fromkeys(df.input))}
    df = df.assign(_i=df.input.map(order), _m=df.method.map({m: i for i, m in enumerate(METHODS)}))
    df = df.sort_values(["_i", "divisor", "_m"]).drop(columns=["_i", "_m"]).reset_index(drop=True)
    # A weighted input is judged by the weighted error (the one every method there optimises).
    weighted = df.input.str.contains("weighted")
    df["qe"] = np.where(weighted, df.quantization_rms_weighted_m ** 2, df.quantization_mse_m2)
    ref = df[df.method == "kmeans-paper"].set_index(["input", "divisor"])["qe"]
    grid_ref = df[df.method == "grid-paper"].set_index(["input", "divisor"])["qe"]
    key = list(zip(df.input, df.divisor, strict=True))
    df["qe_vs_kmeans"] = [df.qe.iloc[i] / ref.get(k, np.nan) for i, k in enumerate(key)]
    df["qe_vs_grid"] = [df.qe.iloc[i] / grid_ref.get(k, np.nan) for i, k in enumerate(key)]
    shown = ["gng-paper", "gng-paper-lloyd", "gng-paper-lloyd-auto", "gng-constrained", "gng-constrained-auto",
             "gng-planar", "kmeans-paper", "kmeans-planar",
             "kmeans-constrained", "minibatch-paper", "grid-paper", "grid-planar", "grid-constrained",
             "random-planar", "quadric"]
    shown = [m for m in shown if m in set(df.method)]
    tables = [
        ("quantization error / k-means centres' (paper reconstruction)", "qe_vs_kmeans", "{:.3f}"),
        ("quantization error / grid clustering's", "qe_vs_grid", "{:.3f}"),
        ("area IoU", "area_iou", "{:.3f}"),
        ("Hausdorff distance, m", "hausdorff_m", "{:.0f}"),
        ("holes kept (simplified / original)", "holes", "{}"),
        ("connected parts (simplified / original)", "parts", "{}"),
        ("overlap, % of the covered area", "overlap_pct", "{:.2f}"),
        ("ground bridged outside the original, % of its area", "bridged_pct", "{:.2f}"),
        ("long bare edges (longer than 3 node spacings, over more than one of bare ground)", "long_bare_edges",
         "{:.0f}"),
        ("vertices beyond the nodes (the constrained mesh's outline; quadric's extra vertices)", "extra_vertices",
         "{:.0f}"),
        ("wall time, s", "seconds", "{:.2f}"),
        ("peak resident memory of the process, MB", "peak_mb", "{:.0f}"),
        ("peak memory above the process's size at the start of the method, MB", "peak_above_start_mb", "{:.0f}"),
    ]
    df["holes"] = [f"{a}/{b}" for a, b in zip(df.holes_simplified, df.holes_original, strict=True)]
    df["parts"] = [f"{a}/{b}" for a, b in zip(df.components_simplified, df.components_original, strict=True)]
    df["overlap_pct"] = 100 * df.overlap_fraction
    df["bridged_pct"] = 100 * df.area_bridged_m2 / df.area_original_m2
    df["extra_vertices"] = np.where(df.method == "quadric", df.n_nodes - df.m, df.get("outline_vertices", np.nan))
    for divisor in sorted(set(df.divisor)):
        sub = df[df.divisor == divisor]
        for title, col, fmt in tables:
            print(f"\n**M = N/{divisor}: {title}**\n")
            print("| input (N) | " + " | ".join(shown) + " |")
            print("|---|" + "---|" * len(shown))
            for name in dict.fromkeys(sub.input):
                part = sub[sub.input == name].set_index("method")
                cells = []
                for m in shown:
                    v = part[col].get(m) if m in part.index else None
                    cells.append("" if v is None or (isinstance(v, float) and np.isnan(v)) else fmt.format(v))
                print(f"| {name} ({int(part.n.iloc[0]):,}) | " + " | ".join(cells) + " |")
    inputs_ = list(dict.fromkeys(df.input))
    methods = list(dict.fromkeys(df.method))
    fig, axes = plt.subplots(1, 3, figsize=(17, 6), sharey=True)
    colours = plt.cm.tab20(np.linspace(0, 1, len(methods)))
    sub = df[df.divisor == 20]
    ypos = {name: i for i, name in enumerate(inputs_)}
    for j, method in enumerate(methods):
        part = sub[sub.method == method]
        y = [ypos[i] + (j - len(methods) / 2) * 0.07 for i in part.input]
        for ax, col in zip(axes, ["qe_vs_grid", "area_iou", "seconds"], strict=True):
            ax.scatter(part[col], y, color=colours[j], s=28, label=method if col == "qe_vs_grid" else None,
                       marker="o" if method.startswith("gng") else "x")
    axes[0].set_yticks(range(len(inputs_)), inputs_)
    axes[0].set_xlabel("quantization error / grid clustering's (lower is better)")
    axes[0].axvline(1.0, color="grey", lw=0.5)
    axes[1].set_xlabel("area IoU with the original (higher is better)")
    axes[2].set_xlabel("wall time, s (log)")
    axes[2].set_xscale("log")
    fig.legend(fontsize=8, loc="center right")
    fig.suptitle("GNG2D against competitors at M = N/20 (benchmarks/compare.py)")
    fig.tight_layout(rect=(0, 0, 0.88, 1))
    fig.savefig(PNG, dpi=110)
    print(f"figure: {PNG}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--max-n", type=int, default=1_000_000, help="largest synthetic city")
    p.add_argument("--only", nargs="*", help="methods to run (default all)")
    p.add_argument("--report", action="store_true", help="only rebuild the table and figure from the CSV")
    p.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        name, m, mesh_file, out_file = args.child
        child_main(name, int(m), mesh_file, out_file)
    elif args.report:
        report()
    else:
        run(args.max_n, args.only)


if __name__ == "__main__":
    sys.exit(main())
