"""Density nodes against their own baseline: load CV at every node count from 5 to 100, seeds 0-4.

Measures, asserts nothing. Results in benchmarks/results/bench_density_balance.json.

For each bundled sample with buildings and each synthetic town (``town`` of
bench_wifi_optimum.py: 2,000 and 10,000 buildings, floor area), and each node count
from 5 to 100 (below the distinct weighted centroids), ``concentration_nodes`` runs
with seeds 0-4. Recorded per run: ``load_cv`` (the balanced nodes, the default),
``gng_load_cv`` (GNG2D's nodes before the balancing) and ``baseline_load_cv`` (as many
points spread evenly); per city, the runs where each loses to the baseline and the
worst margin.

    python benchmarks/bench_density_balance.py [--counts 5 100] [--seeds 5] [--step 1]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import warnings
from pathlib import Path

import numpy as np
import shapely
from bench_wifi_optimum import town

from urbangng import datasets, load_buildings
from urbangng.domains import concentration_nodes

RESULTS = Path(__file__).resolve().parent / "results"


def cities() -> dict:
    get = datasets.get_path
    return {
        "Catastro Tenerife (dwellings)": (load_buildings(get("catastro-tenerife")), "dwellings"),
        "Helsinki (floor area)": (load_buildings(get("helsinki")), "floor_area_m2"),
        "Leeds (buildings alike)": (load_buildings(get("leeds")), None),
        "Bubeneč (buildings alike)": (load_buildings(get("bubenec"), layer="buildings"), None),
        "town of 2,000 (floor area)": (town(2_000), "floor_area_m2"),
        "town of 10,000 (floor area)": (town(10_000), "floor_area_m2"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--counts", type=int, nargs=2, default=[5, 100], metavar=("FIRST", "LAST"))
    parser.add_argument("--step", type=int, default=1)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    report: dict = {"machine": f"{platform.processor() or platform.machine()}, python {platform.python_version()}",
                    "cities": {}}
    print(f"{'city':32s} {'runs':>5s} {'lose':>5s} {'gng lose':>8s} {'worst margin':>12s} "
          f"{'median CV':>9s} {'gng':>6s} {'even':>6s} {'s/run':>6s}")
    for name, (layer, weight) in cities().items():
        w = np.ones(len(layer)) if weight is None else np.nan_to_num(layer[weight].to_numpy(dtype=float))
        xy = shapely.get_coordinates(shapely.centroid(np.asarray(layer.geometry.values)))
        distinct = len(np.unique(xy[w > 0], axis=0))
        rows = []
        t = time.perf_counter()
        for n in range(args.counts[0], min(args.counts[1], distinct - 1) + 1, args.step):
            for seed in range(args.seeds):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # missing weights, merged nodes: reported once per city below
                    m = concentration_nodes(layer, n, weight=weight, random_state=seed).metrics
                rows.append({"n_nodes": n, "seed": seed, "nodes": m["n_nodes"], "load_cv": m["load_cv"],
                             "gng_load_cv": m["gng_load_cv"], "baseline_load_cv": m["baseline_load_cv"]})
        seconds = (time.perf_counter() - t) / max(len(rows), 1)
        ours = np.array([r["load_cv"] for r in rows])
        gng = np.array([r["gng_load_cv"] for r in rows])
        even = np.array([r["baseline_load_cv"] for r in rows])
        lose, gng_lose = int((ours > even).sum()), int((gng > even).sum())
        worst = float((ours - even).max())
        report["cities"][name] = {"runs": rows, "lose": lose, "gng_lose": gng_lose, "worst_margin": worst,
                                  "seconds_per_run": seconds}
        print(f"{name:32s} {len(rows):5d} {lose:5d} {gng_lose:8d} {worst:12.3f} {np.median(ours):9.3f} "
              f"{np.median(gng):6.3f} {np.median(even):6.3f} {seconds:6.2f}", flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_density_balance.json").write_text(json.dumps(report, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
