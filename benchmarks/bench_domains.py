"""Density nodes and acupuncture hot points: time, figures, and how stable the hot points are.

Measures, asserts nothing. Three parts, results in benchmarks/results/bench_domains.json:

- time: concentration_nodes (M = N/100, at least 10) and hotspots (K = 10; 20 on the
  synthetic cities) on each bundled sample and on synthetic_city footprints (10 m squares
  around its points) of 10,000 and 100,000 buildings; median of --repeat runs after a warm-up;
- figures: each run's metrics (load balance against the even grid; Gi* agreement);
- stability: hotspot_stability over 10 seeds, as it is and with 5% of the features dropped
  at random per run, top 3 of 8 hot points.

    python benchmarks/bench_domains.py [--repeat 3] [--largest 100000]
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import geopandas as gpd
import shapely
from _timing import timed

from urbangng import datasets, load_buildings, load_parcels
from urbangng.domains import concentration_nodes, hotspot_stability, hotspots

RESULTS = Path(__file__).resolve().parent / "results"


def footprints(n: int) -> gpd.GeoDataFrame:
    """synthetic_city's points as 10 m square buildings (they overlap in the dense centre)."""
    city = datasets.synthetic_city(n, seed=0)
    xy = city.get_coordinates().to_numpy()
    return gpd.GeoDataFrame({"floor_area_m2": city.floor_area_m2.to_numpy()},
                            geometry=shapely.box(*(xy - 5).T, *(xy + 5).T), crs=city.crs)


def samples() -> dict[str, tuple[gpd.GeoDataFrame, str | None]]:
    """Name -> (layer, value), the layers the tests use."""
    get = datasets.get_path
    return {
        "Helsinki buildings (floor area)": (load_buildings(get("helsinki")), "floor_area_m2"),
        "Bubeneč buildings (floor area)": (load_buildings(get("bubenec"), layer="buildings"), "floor_area_m2"),
        "Bubeneč plots (count)": (load_parcels(get("bubenec"), layer="plots"), None),
        "Catastro Tenerife (dwellings)": (load_buildings(get("catastro-tenerife")), "dwellings"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--largest", type=int, default=100_000, help="largest synthetic city (buildings)")
    args = parser.parse_args()
    cases = samples()
    for n in (10_000, 100_000, 1_000_000):
        if n <= args.largest:
            cases[f"synthetic_city {n:,} footprints (floor area)"] = (footprints(n), "floor_area_m2")
    report: dict = {"machine": f"{platform.processor() or platform.machine()}, python {platform.python_version()}",
                    "time": {}, "stability": {}}
    print(f"{'case':48s} {'N':>8s} {'M':>5s} {'density s':>9s} {'K':>3s} {'hotspots s':>10s}  "
          "load CV (even)   top-3 share  Gi* hot cells  top 3 in Gi*")
    for name, (layer, value) in cases.items():
        n = len(layer)
        m = max(10, n // 100)
        k = 20 if n >= 10_000 else 10
        dens, d_med, d_runs = timed(lambda: concentration_nodes(layer, m, weight=value, random_state=0),
                                    args.repeat)
        hot, h_med, h_runs = timed(lambda: hotspots(layer, k, value=value, random_state=0), args.repeat)
        dm, hm = dens.metrics, hot.metrics
        report["time"][name] = {"n": n, "m": m, "k": k, "density_s": d_med, "density_runs_s": d_runs,
                                "hotspots_s": h_med, "hotspots_runs_s": h_runs, "density": dm, "hotspots": hm}
        print(f"{name:48s} {n:8,d} {m:5d} {d_med:9.2f} {k:3d} {h_med:10.2f}  "
              f"{dm['load_cv']:.2f} ({dm['baseline_load_cv']:.2f})      {hm['top3_share']:.2f}"
              f"         {hm['gi_hot_cells']:>4d}/{hm['gi_cells']:<5d}    {hm['gi_hot_share_top3']:.2f}", flush=True)
    print(f"\n{'stability, top 3 of 8 over 10 seeds':48s} {'drop':>5s} {'same set':>8s} {'Jaccard':>8s} "
          f"{'min':>5s} {'median m':>9s} {'max m':>7s} {'match m':>8s}")
    for name, (layer, value) in samples().items():
        for drop in (0.0, 0.05):
            s = hotspot_stability(layer, 8, top_k=3, runs=10, drop=drop, value=value, random_state=0)
            report["stability"][f"{name}, drop {drop}"] = s.summary()
            print(f"{name:48s} {drop:5.2f} {s.same_set:8.2f} {s.feature_jaccard_mean:8.2f} "
                  f"{s.feature_jaccard_min:5.2f} {s.match_distance_median_m:9.0f} {s.match_distance_max_m:7.0f} "
                  f"{s.match_m:8.0f}", flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_domains.json").write_text(json.dumps(report, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
