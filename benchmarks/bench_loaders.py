"""Load + mesh time for each bundled sample and for synthetic_city(1,000,000).

Measures, asserts nothing. Median of --repeat runs (default 3), after one warm-up
run of each case (imports, numba cache). Results: benchmarks/results/bench_loaders.json.

    python benchmarks/bench_loaders.py
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import urbangng as ug
from urbangng import datasets

RESULTS = Path(__file__).resolve().parent / "results"


def cases(n_synthetic: int):
    get = datasets.get_path
    return {
        "helsinki roads (PBF, all) -> nodes, road_class": lambda: ug.mesh_from(
            ug.load_roads(get("helsinki")), weight="road_class"),
        "helsinki buildings (PBF) -> centroids, floor area": lambda: ug.mesh_from(
            ug.load_buildings(get("helsinki")), weight="floor_area_m2"),
        "leeds roads (PBF, drive) -> nodes, densify 25 m": lambda: ug.mesh_from(
            ug.load_roads(get("leeds"), network_type="drive"), weight="road_class", densify=25.0),
        "west-oakland roads (XML.bz2) -> nodes": lambda: ug.mesh_from(ug.load_roads(get("west-oakland"))),
        "bubenec plots (GPKG, Web Mercator) -> vertices": lambda: ug.mesh_from(
            ug.load_parcels(get("bubenec"), layer="plots"), points="vertices"),
        "catastro cons.shp -> centroids, dwellings": lambda: ug.mesh_from(
            ug.load_buildings(get("catastro-tenerife")), weight="dwellings"),
        f"synthetic_city({n_synthetic:,}) -> points, floor area": lambda: ug.mesh_from(
            datasets.synthetic_city(n_synthetic, seed=0), weight="floor_area_m2"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--synthetic", type=int, default=1_000_000)
    args = parser.parse_args()
    report = {}
    for name, job in cases(args.synthetic).items():
        mesh = job()  # warm-up
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            mesh = job()
            times.append(time.perf_counter() - start)
        report[name] = {"median_s": statistics.median(times), "runs_s": times,
                        "vertices": mesh.n_vertices, "triangles": mesh.n_triangles}
        print(f"{name:55s} {statistics.median(times):7.2f} s   {mesh.n_vertices:>9,} vertices "
              f"{mesh.n_triangles:>10,} triangles", flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_loaders.json").write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
