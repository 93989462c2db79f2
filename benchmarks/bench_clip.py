"""False bridges and false holes of the mesh clip: the spacing rule, a data-gap rule, and barriers.

Two synthetic towns with known empty ground, and the bundled samples:

- ``synthetic_city(100,000)``: its river (120 m wide) and three parks hold no
  point;
- a street town (4 km x 3 km grid of 120 m blocks, junctions jittered): a
  river band 250 m wide with two bridges, and a park of 840 x 720 m with
  streets only round it.

For each mesh: the area of the known voids (shrunk by 20 m) that the mesh
covers (false bridges) and the area of the ground outside them (grown by
40 m) that a rule removes against the spacing clip alone (false holes), for

- ``clip="auto"`` as it is (longest edge <= 2 x the corners' 8th-neighbour
  spacing);
- a data-gap rule measured here and not adopted: also drop a triangle whose
  centroid or an edge midpoint lies farther than f x that spacing from every
  feature (f = 0.5 ... 0.8);
- ``barriers=`` the voids themselves (for the street town, the river band;
  for Helsinki, ``load_barriers`` of its extract: railways and water).

Then the street town's mesh with the river as a barrier is simplified to 150
nodes by each reconstruction: how much river the simplified mesh covers
again, and its edges longer than 3 local node spacings that stray more than
one spacing from the original's ground (``compare.long_bare_edges``).

    python benchmarks/bench_clip.py

Writes benchmarks/results/bench_clip.json.
"""

from __future__ import annotations

import json
from pathlib import Path

import geopandas as gpd
import numpy as np
import shapely
from scipy.spatial import cKDTree

import urbangng as ug
from urbangng import datasets
from urbangng.datasets import _CENTRE, _HALF_SIZE, _river_y
from urbangng.mesh.layers import AUTO_CLIP_NEIGHBOUR

RESULTS = Path(__file__).resolve().parent / "results"
FACTORS = (0.5, 0.6, 0.7, 0.8)
TOWN_ORIGIN = np.array([440_000.0, 4_470_000.0])


def city_voids(seed: int = 0) -> shapely.Geometry:
    """synthetic_city's river and parks, drawn from its seed exactly as it draws them."""
    rng = np.random.default_rng(seed)
    rng.uniform(-3_800, 3_800, (5, 2))  # the sub-centres and their spreads come first
    rng.uniform(250, 450, 5)
    parks = np.column_stack([rng.uniform(-3_000, 3_000, (3, 2)), rng.uniform(300, 450, 3)])
    x = np.linspace(-_HALF_SIZE, _HALF_SIZE, 2000)
    river = shapely.Polygon(np.r_[np.c_[x, _river_y(x) - 60], np.c_[x[::-1], _river_y(x[::-1]) + 60]])
    shapes = [river] + [shapely.Point(px, py).buffer(r) for px, py, r in parks]
    return shapely.transform(shapely.union_all(shapes), lambda a: a + _CENTRE)


def street_town(block: float = 120.0, seed: int = 0):
    """The street town's streets, its river band and its voids (river and park), in EPSG:25830."""
    river, bridges, park = (1400.0, 1650.0), (1200.0, 2760.0), (2400.0, 400.0, 3240.0, 1120.0)
    rng = np.random.default_rng(seed)
    xs, ys = np.arange(0, 4001, block), np.arange(0, 3001, block)
    jitter = rng.normal(0, 0.08 * block, (len(xs), len(ys), 2))

    def corner(i, j):
        return xs[i] + jitter[i, j, 0], ys[j] + jitter[i, j, 1]

    def open_ground(x, y):
        return river[0] < y < river[1] or (park[0] < x < park[2] and park[1] < y < park[3])

    segments = []
    for i in range(len(xs)):
        for j in range(len(ys)):
            for di, dj in ((1, 0), (0, 1)):
                if i + di < len(xs) and j + dj < len(ys):
                    x2, y2 = xs[i + di], ys[j + dj]
                    if not any(open_ground(x, y) for x, y in ((xs[i], ys[j]), (x2, y2),
                                                                ((xs[i] + x2) / 2, (ys[j] + y2) / 2))):
                        segments.append(shapely.LineString([corner(i, j), corner(i + di, j + dj)]))
    below, above = int(ys[ys <= river[0]].size - 1), int(np.argmax(ys >= river[1]))
    for bx in bridges:
        i = int(np.argmin(np.abs(xs - bx)))
        segments.append(shapely.LineString([corner(i, below), corner(i, above)]))
    shift = lambda a: a + TOWN_ORIGIN  # noqa: E731
    streets = gpd.GeoDataFrame({"highway": ["residential"] * len(segments)},
                               geometry=shapely.transform(np.asarray(segments), shift), crs=25830)
    band = shapely.transform(shapely.box(-1000, river[0], 5000, river[1]), shift)
    voids = shapely.union_all([shapely.buffer(band, -20), shapely.transform(shapely.box(*park), shift).buffer(-20)])
    return streets, band, voids


def gap_ratio(mesh: ug.TriangleMesh, features: np.ndarray) -> np.ndarray:
    """Per triangle: the farthest of its centroid and edge midpoints from every feature, over its spacing."""
    p = mesh.points[mesh.triangles]
    samples = np.concatenate([p.mean(axis=1)[:, None], (p + np.roll(p, -1, axis=1)) / 2], axis=1).reshape(-1, 2)
    _, d = shapely.STRtree(features).query_nearest(shapely.points(samples), return_distance=True, all_matches=False)
    spacing = cKDTree(mesh.points).query(mesh.points, k=[AUTO_CLIP_NEIGHBOUR + 1], workers=-1)[0][:, 0]
    return d.reshape(-1, 4).max(axis=1) / spacing[mesh.triangles].max(axis=1)


def measure(mesh: ug.TriangleMesh, voids: shapely.Geometry | None, drop: np.ndarray | None = None) -> dict:
    tri = shapely.polygons(mesh.points[mesh.triangles])
    kept = shapely.union_all(tri if drop is None else tri[~drop])
    out = {"triangles": int(len(tri) if drop is None else (~drop).sum()), "area_km2": kept.area / 1e6}
    if voids is not None:
        out["void_covered_km2"] = shapely.intersection(kept, shapely.buffer(voids, -20)).area / 1e6
        if drop is not None:
            lost = shapely.difference(shapely.union_all(tri), kept)
            out["land_lost_km2"] = shapely.difference(lost, shapely.buffer(voids, 40)).area / 1e6
    return out


def study(name: str, layer, features: np.ndarray, voids: shapely.Geometry | None, barriers=None, **kw) -> dict:
    mesh = ug.mesh_from(layer, **kw)
    row = {"auto": measure(mesh, voids)}
    ratio = gap_ratio(mesh, features)
    for f in FACTORS:
        row[f"gap {f}"] = measure(mesh, voids, ratio > f)
    if barriers is not None:
        row["barriers"] = measure(ug.mesh_from(layer, barriers=barriers, **kw), voids)
    for rule, figures in row.items():
        print(f"{name:20s} {rule:9s} " + ", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                                                 for k, v in figures.items()), flush=True)
    return row


def simplified_over_the_river(roads, band: shapely.Geometry, m: int = 150) -> dict:
    from compare import long_bare_edges

    mesh = ug.mesh_from(roads, barriers=gpd.GeoSeries([band], crs=25830))
    water = shapely.buffer(band, -20)
    out = {}
    for name, kw in (("paper", {}), ("planar", {"reconstruction": "planar"}),
                     ("constrained", {"reconstruction": "constrained", "lloyd_iter": 5})):
        result = ug.simplify(mesh, m, random_state=0, **kw)
        report = result.evaluate()
        out[name] = {"river_covered_km2": shapely.intersection(result.simplified.region(), water).area / 1e6,
                     "long_bare_edges": long_bare_edges(mesh, result.simplified, result.nodes),
                     "area_iou": report["area_iou"], "quantization_mse_m2": report["quantization_mse_m2"],
                     "components": report["components_simplified"]}
        print(f"street town, {m} nodes, {name:11s} " + ", ".join(f"{k} {v:.4g}" for k, v in out[name].items()),
              flush=True)
    print(f"  (the original mesh covers {shapely.intersection(mesh.region(), water).area / 1e6:.4f} km2 of river)")
    return out


def main() -> None:
    report = {}
    city = datasets.synthetic_city(100_000, seed=0)
    voids = city_voids()
    report["synthetic 100,000"] = study("synthetic 100,000", city, np.asarray(city.geometry.values), voids,
                                        barriers=gpd.GeoSeries([voids], crs=city.crs))
    streets, band, town_voids = street_town()
    roads = ug.load_roads(streets)
    report["street town"] = study("street town", roads, np.asarray(roads.streets.geometry.values), town_voids,
                                  barriers=gpd.GeoSeries([band], crs=25830))
    extract = datasets.get_path("helsinki")
    corridors = ug.load_barriers(extract)  # its railways and water
    helsinki = ug.load_roads(extract)
    report["helsinki roads"] = study("helsinki roads", helsinki, np.asarray(helsinki.streets.geometry.values), None,
                                     barriers=corridors)
    buildings = ug.load_buildings(extract)
    report["helsinki buildings"] = study("helsinki buildings", buildings,
                                         np.asarray(ug.to_metric(buildings).geometry.values), None,
                                         barriers=corridors)
    report["street town simplified"] = simplified_over_the_river(roads, band)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_clip.json").write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
