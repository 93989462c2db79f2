"""Where a whole study's time goes: the four planning uses with their defaults on synthetic cities.

Each city is ``datasets.synthetic_city(N)`` (its points as square footprints of half their floor area,
6-20 m a side, with the floor area) and a street grid over
it (a street every 100 m each way, cut by the river and the parks as the buildings are), loaded as a line
layer. The uses run as a case study would run them, through the registry, with the demo's node counts
scaled to the city (density N/1000 nodes, hot points N/2000, a bike network of N/1000 key nodes, Wi-Fi at
a 100 m radius), the density with its 400 m walking share along the streets. Each use's stages are timed
with the progress profile (``urbangng --profile``). Warm: a first run of the smallest city compiles or
loads every kernel. Measures, asserts nothing.

    python benchmarks/bench_study.py                    # 10,000 and 100,000 buildings
    python benchmarks/bench_study.py --sizes 1000000

Writes benchmarks/results/bench_study.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import machine  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def street_grid(city) -> object:
    """A street every 100 m each way over the city's extent, without the segments over the river or a park."""
    import geopandas as gpd
    import shapely

    from urbangng import load_roads

    x0, y0, x1, y1 = city.total_bounds
    xs, ys = np.arange(x0, x1 + 100, 100.0), np.arange(y0, y1 + 100, 100.0)
    gx, gy = np.meshgrid(xs, ys)
    right = np.stack([gx[:, :-1], gy[:, :-1], gx[:, 1:], gy[:, 1:]], axis=-1).reshape(-1, 4)
    up = np.stack([gx[:-1, :], gy[:-1, :], gx[1:, :], gy[1:, :]], axis=-1).reshape(-1, 4)
    ends = np.concatenate([right, up])
    lines = shapely.linestrings(ends.reshape(-1, 2, 2))
    # A street runs where buildings can be: within 150 m of one (so the river and the parks stay open).
    tree = shapely.STRtree(city.geometry.values)
    near = np.unique(tree.query(shapely.centroid(lines), predicate="dwithin", distance=150.0)[0])
    streets = gpd.GeoDataFrame({"highway": np.full(len(near), "residential")}, geometry=lines[near], crs=city.crs)
    return load_roads(streets)


def study(n: int) -> dict:
    import shapely

    from urbangng import datasets
    from urbangng._support.progress import Profile, listening
    from urbangng.analyses.registry import run_analysis

    city = datasets.synthetic_city(n, seed=0)
    # Footprints: a square of a storey's share of the floor area (two storeys), 6-20 m a side.
    side = np.clip(np.sqrt(city["floor_area_m2"].to_numpy() / 2), 6.0, 20.0)
    city = city.set_geometry(shapely.buffer(city.geometry.values, side / 2, cap_style="square"))
    t = time.perf_counter()
    streets = street_grid(city)
    out = {"buildings": n, "street_segments": streets.graph.number_of_edges() // 2,
           "street_grid_s": round(time.perf_counter() - t, 2), "uses": {}}
    runs = {
        "density": (city, {"n_nodes": max(10, n // 1000), "streets": streets, "weight": "floor_area_m2"}),
        "hotspots": (city, {"n_points": max(5, n // 2000), "value": "floor_area_m2"}),
        "bikepaths": (streets, {"n_nodes": max(10, n // 1000), "buildings": city}),
        "wifi": (city, {"radius_m": 100, "weight": "floor_area_m2"}),
    }
    for name, (data, params) in runs.items():
        profile = Profile()
        start = time.perf_counter()
        with listening(profile), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = run_analysis(name, data, kind="roads" if name == "bikepaths" else "buildings", random_state=0,
                               **params)
            run.summary()
        seconds = time.perf_counter() - start
        stages: dict[str, float] = {}
        for depth, stage, sec, _ in profile.rows:
            if depth == 1:
                stages[stage] = round(stages.get(stage, 0.0) + sec, 3)
        out["uses"][name] = {"seconds": round(seconds, 2), "stages": stages,
                             "slowest_stage": max(stages, key=stages.get) if stages else None}
        print(f"N={n:>9,} {name:10s} {seconds:7.2f} s  " + ", ".join(f"{k} {v:.2f}" for k, v in stages.items()),
              flush=True)
    out["total_s"] = round(sum(u["seconds"] for u in out["uses"].values()), 2)
    print(f"N={n:>9,} the four uses: {out['total_s']:.1f} s", flush=True)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="*", default=[10_000, 100_000])
    args = p.parse_args()
    study(2_000)  # warm: every kernel compiled or loaded from the cache
    report = {"machine": machine(), "studies": [study(n) for n in args.sizes]}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_study.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
