"""Bike networks and Wi-Fi access points: design time, and GNG2D's siting against the optimum.

Measures, asserts nothing. Results in benchmarks/results/bench_bike_wifi.json.

- bike: design_network (all three link rules, routed) on Helsinki and Leeds, and on a
  synthetic street grid of about 100,000 undirected street edges; median of --repeat runs
  after a warm-up; the three designs' metrics side by side.
- wifi: site_access_points(method="gng") with n_aps=None (95% of the weight) on the bundled
  samples (the coverage method against the exact optimum: bench_wifi_optimum.py), then,
  on the same demand and radius, PySAL spopt's maximal covering location problem (MCLP) with
  as many access points (the coverage an optimal siting reaches) and the fewest MCLP access
  points reaching GNG2D's coverage (bisection on p), and the location set covering problem
  (LSCP: access points to cover every inhabited building). Candidate sites: the building
  centroids. Solved with CBC through PuLP (pip install -e ".[optim]").

    python benchmarks/bench_bike_wifi.py [--repeat 3] [--grid 224]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import geopandas as gpd
import numpy as np
import shapely
from _timing import timed

from urbangng import datasets, load_buildings, load_roads
from urbangng.domains import design_network, site_access_points

RESULTS = Path(__file__).resolve().parent / "results"


def street_grid(n: int, step: float = 80.0):
    """N x n junctions, 2 n (n - 1) streets; every 5th row and column primary, the rest residential."""
    i, j = np.meshgrid(np.arange(n), np.arange(n - 1), indexing="ij")
    i, j = i.ravel(), j.ravel()
    ax = np.column_stack([j, i, j + 1, i]) * step  # along x
    ay = np.column_stack([i, j, i, j + 1]) * step  # along y
    ends = np.concatenate([ax, ay]).reshape(-1, 2, 2)
    along = np.r_[i, i]
    highway = np.where(along % 5 == 0, "primary", "residential")
    return gpd.GeoDataFrame({"highway": highway}, geometry=shapely.linestrings(ends), crs="EPSG:25830")


def bike(repeat: int, grid_n: int) -> dict:
    report = {}
    cases = {
        "Helsinki (all streets), 30 key nodes": (load_roads(datasets.get_path("helsinki")), 30),
        "Helsinki (all streets), 60 key nodes": (load_roads(datasets.get_path("helsinki")), 60),
        "Leeds (all streets), 10 key nodes": (load_roads(datasets.get_path("leeds")), 10),
    }
    t = time.perf_counter()
    grid = load_roads(street_grid(grid_n))
    load_s = time.perf_counter() - t
    for k in (100, 300):
        cases[f"synthetic grid {grid_n}x{grid_n}, {k} key nodes"] = (grid, k)
    print(f"{'case':45s} {'edges':>8s} {'design s':>9s}   link                   km  parts  directness  efficiency")
    for name, (roads, k) in cases.items():
        net, med, runs = timed(lambda: design_network(roads, k, random_state=0), repeat)
        edges = roads.graph.number_of_edges() // 2  # directed edges / 2: a two-way street is two
        report[name] = {"undirected_edges": edges, "design_s": med, "runs_s": runs,
                        "comparison": net.comparison.to_dict(orient="index")}
        if "grid" in name:
            report[name]["load_roads_s"] = load_s
        for link, row in net.comparison.iterrows():
            lead = f"{name:45s} {edges:8,d} {med:9.2f}" if link == "mesh" else " " * 64
            print(f"{lead}   {link:20s} {row['length_km']:6.1f} {int(row['n_components']):5d} "
                  f"{row['directness']:11.3f} {row['efficiency']:11.3f}", flush=True)
    return report


def mclp(cost, weights, radius, p):
    import pulp
    from spopt.locate import MCLP

    model = MCLP.from_cost_matrix(cost, weights, service_radius=radius, p_facilities=p)
    model.solve(pulp.PULP_CBC_CMD(msg=False))
    covered = (cost[:, [f for f, clients in enumerate(model.fac2cli) if len(clients)]] <= radius).any(axis=1)
    return float(weights[covered].sum() / weights.sum())


def lscp(cost, radius):
    import pulp
    from spopt.locate import LSCP

    model = LSCP.from_cost_matrix(cost, service_radius=radius)
    model.solve(pulp.PULP_CBC_CMD(msg=False))
    return int(sum(1 for clients in model.fac2cli if len(clients)))


def wifi() -> dict:
    from scipy.spatial.distance import cdist

    get = datasets.get_path
    cases = [("Catastro (dwellings)", load_buildings(get("catastro-tenerife")), "dwellings", 100.0),
             ("Catastro (dwellings)", load_buildings(get("catastro-tenerife")), "dwellings", 150.0),
             ("Helsinki (floor area)", load_buildings(get("helsinki")), "floor_area_m2", 100.0),
             ("Leeds (buildings)", load_buildings(get("leeds")), None, 100.0)]
    report = {}
    print(f"\n{'case':28s} {'r m':>5s} {'GNG APs':>7s} {'GNG cover':>9s} {'s':>5s} {'MCLP same p':>11s} "
          f"{'MCLP p for GNG cover':>20s} {'LSCP APs':>8s}")
    for name, layer, weight, radius in cases:
        t = time.perf_counter()
        result = site_access_points(layer, radius_m=radius, weight=weight, method="gng", random_state=0)
        gng_s = time.perf_counter() - t
        n, cover = result.metrics["n_aps"], result.metrics["weight_covered"]
        b = result.buildings
        w = np.ones(len(b)) if weight is None else np.nan_to_num(b[weight].to_numpy(dtype=float))
        xy = shapely.get_coordinates(b.centroid)
        demand = w > 0
        cost = cdist(xy[demand], xy[demand])  # candidates = the inhabited buildings' centroids
        same_p = mclp(cost, w[demand], radius, n)
        low, high = 0, n  # fewest MCLP access points reaching GNG2D's coverage
        while high - low > 1:
            mid = (low + high) // 2
            low, high = (low, mid) if mclp(cost, w[demand], radius, mid) >= cover else (mid, high)
        full = lscp(cost, radius)
        key = f"{name}, r = {radius:.0f} m"
        report[key] = {"gng_aps": n, "gng_coverage": cover, "gng_s": gng_s, "mclp_coverage_same_p": same_p,
                       "mclp_p_for_gng_coverage": high, "lscp_aps_full_cover": full, "search": result.search}
        print(f"{name:28s} {radius:5.0f} {n:7d} {cover:9.3f} {gng_s:5.1f} {same_p:11.3f} {high:20d} {full:8d}",
              flush=True)
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--grid", type=int, default=224, help="junctions per side of the synthetic grid (224: "
                        "99,904 two-way streets)")
    parser.add_argument("--skip-wifi", action="store_true")
    args = parser.parse_args()
    report = {"machine": f"{platform.processor() or platform.machine()}, python {platform.python_version()}",
              "bike": bike(args.repeat, args.grid)}
    if not args.skip_wifi:
        report["wifi"] = wifi()
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_bike_wifi.json").write_text(json.dumps(report, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
