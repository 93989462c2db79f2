"""The report's maps at every scale: the bundled studies and a synthetic city of tens of thousands of buildings.

Renders each analysis's map exactly as the case-study report draws it (:func:`urbangng.faces.report.figure_png`) to
PNG files, for a person to look at: that the coverage and the buildings out of reach stay visible under 500 or
5,000 access points, that markers do not blanket the map, that the map fills its figure with no blank bands,
and that the colour bar and the scale bar sit where they hide nothing.

    python benchmarks/map_scale.py --out maps/ [--buildings 50000]

Writes ``<study>_<analysis>.png`` into ``--out`` and prints how long each took.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def synthetic_buildings(n: int, seed: int = 0):
    """``n`` square footprints (6-18 m) around the points of :func:`urbangng.datasets.synthetic_city`.

    Each has a type (houses at the edge, flats in the centres) and storeys, as ``load_buildings`` expects:
    its dwellings are estimated by their use and floor area, as for an OSM extract.
    """
    import geopandas as gpd
    import shapely

    from urbangng import datasets, load_buildings

    city = datasets.synthetic_city(n, seed=seed)
    rng = np.random.default_rng(seed)
    xy = city.get_coordinates().to_numpy()
    dense = city["floor_area_m2"].to_numpy() > np.median(city["floor_area_m2"])
    half = np.where(dense, rng.uniform(5, 9, n), rng.uniform(3, 6, n))
    boxes = shapely.box(*(xy - half[:, None]).T, *(xy + half[:, None]).T)
    kinds = np.where(dense, "apartments", rng.choice(["house", "yes", "garage", "commercial"], n,
                                                     p=[0.7, 0.15, 0.1, 0.05]))
    levels = np.where(dense, rng.integers(3, 9, n), rng.integers(1, 3, n)).astype(float)
    layer = gpd.GeoDataFrame({"building": kinds, "building:levels": levels}, geometry=boxes, crs=city.crs)
    return load_buildings(layer)


def render(out: Path, name: str, run) -> None:
    from urbangng.faces.report import figure_png

    start = time.perf_counter()
    (out / f"{name}_{run.analysis.name}.png").write_bytes(figure_png(run))
    print(f"  {name}_{run.analysis.name}.png  {time.perf_counter() - start:5.1f} s to draw")


def main() -> None:
    import dataclasses

    from urbangng.analyses.registry import run_analysis
    from urbangng.faces.casestudy import example, load_case, run_case

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="maps", type=Path, help="folder for the PNG files (default maps/)")
    parser.add_argument("--buildings", type=int, default=50_000, help="the synthetic city's buildings")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for study in ("helsinki", "tenerife", "bubenec"):
        case = dataclasses.replace(load_case(example(study)), output=(args.out / f"{study}.gpkg").resolve())
        done = run_case(case, overwrite=True)
        print(f"{study}: {len(done.results)} analyses")
        for _, run in done.results:
            render(args.out, study, run)
    start = time.perf_counter()
    city = synthetic_buildings(args.buildings)
    print(f"synthetic city: {len(city):,} buildings ({time.perf_counter() - start:.1f} s)")
    for name, params in (("density", {"n_nodes": 40}), ("hotspots", {"n_points": 12}),
                         ("wifi", {"radius_m": 60.0}), ("wifi", {"radius_m": 150.0})):
        start = time.perf_counter()
        run = run_analysis(name, city, kind="buildings", random_state=0, **params)
        print(f"  {name} {params}: {time.perf_counter() - start:.1f} s")
        label = f"city{args.buildings // 1000}k" + (f"_r{int(params['radius_m'])}" if "radius_m" in params else "")
        render(args.out, label, run)


if __name__ == "__main__":
    main()
