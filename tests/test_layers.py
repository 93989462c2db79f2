"""mesh_from: meshes of point and polygon layers, weighted and clipped."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
import shapely

from urbangng import DataError, ParameterError, datasets, load_buildings, mesh_from


@pytest.fixture(scope="module")
def city():
    return datasets.synthetic_city(40_000, seed=3)


def test_auto_clip_keeps_the_river_open(city):
    mesh = mesh_from(city, weight="floor_area_m2")
    region = mesh.region()
    river = datasets._CENTRE + [0.0, datasets._river_y(np.array([0.0]))[0]]
    assert not region.contains(shapely.Point(*river))
    unclipped = mesh_from(city, clip=None).region()
    assert unclipped.contains(shapely.Point(*river))
    # The clipped mesh still covers most of the city.
    assert region.area > 0.6 * unclipped.area
    assert mesh.weights.sum() == pytest.approx(city["floor_area_m2"].sum())


def test_auto_clip_keeps_a_known_hole():
    rng = np.random.default_rng(0)
    r = np.sqrt(rng.uniform(200**2, 500**2, 3000))
    a = rng.uniform(0, 2 * np.pi, 3000)
    ring = gpd.GeoDataFrame(geometry=shapely.points(np.column_stack([r * np.cos(a), r * np.sin(a)])), crs=32633)
    region = mesh_from(ring).region()
    # One piece with exactly one hole (the true one), covering nearly all the ring.
    assert region.geom_type == "Polygon" and len(region.interiors) == 1
    assert not region.contains(shapely.Point(0, 0))
    assert region.area > 0.95 * np.pi * (500**2 - 200**2)


def test_vertices_share_their_feature_weight():
    squares = gpd.GeoDataFrame(
        {"dwellings": [4.0, 10.0, 6.0]},
        geometry=[shapely.box(0, 0, 10, 10), shapely.box(20, 0, 30, 10), shapely.box(0, 20, 10, 30)],
        crs=32633,
    )
    mesh = mesh_from(squares, points="vertices", weight="dwellings", clip=None)
    assert mesh.weights.sum() == pytest.approx(20.0)
    centroids = mesh_from(squares, weight="dwellings", clip=None)
    assert centroids.n_vertices == 3 and sorted(centroids.weights) == [4.0, 6.0, 10.0]


def test_clip_to_a_study_area_polygon(city):
    xmin, ymin, xmax, ymax = city.total_bounds
    half = shapely.box(xmin, ymin, (xmin + xmax) / 2, ymax)
    mesh = mesh_from(city, clip=half)
    centres = mesh.points[mesh.triangles].mean(axis=1)
    assert (centres[:, 0] <= (xmin + xmax) / 2).all()
    with pytest.raises(DataError, match="clipping removed every triangle"):
        mesh_from(city, clip=shapely.box(0, 0, 1, 1))


def test_real_building_parts_by_dwellings():
    parts = load_buildings(datasets.get_path("catastro-tenerife"))
    mesh = mesh_from(parts, weight="dwellings")
    assert mesh.crs.to_epsg() == 32628
    assert mesh.weights.sum() == pytest.approx(parts["dwellings"].fillna(0).sum())


def test_geographic_layer_is_projected():
    pts = gpd.GeoDataFrame(geometry=shapely.points(np.random.default_rng(1).random((200, 2)) * 0.01 + [14.4, 50.1]),
                           crs=4326)
    assert mesh_from(pts).crs.to_epsg() == 32633


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (dict(weight="nope"), ParameterError, "weight column 'nope' not in the layer"),
        (dict(weight="label"), DataError, "weight column 'label' is not numeric"),
        (dict(weight="negative"), DataError, "negative values"),
        (dict(weight="zero"), DataError, "zero everywhere"),
        (dict(points="nodes"), ParameterError, "points must be 'centroid' or 'vertices'"),
        (dict(clip="hull"), ParameterError, "clip must be 'auto'"),
        (dict(clip=shapely.Point(0, 0)), ParameterError, "clip must be 'auto', a shapely"),
    ],
)
def test_bad_arguments(kwargs, error, match):
    n = 50
    layer = gpd.GeoDataFrame(
        {"label": ["a"] * n, "negative": -np.ones(n), "zero": np.zeros(n)},
        geometry=shapely.points(np.random.default_rng(2).random((n, 2)) * 100),
        crs=32633,
    )
    with pytest.raises(error, match=match):
        mesh_from(layer, **kwargs)


def test_road_mesh_weights_junctions_and_main_roads():
    from urbangng import load_roads
    from urbangng.mesh.layers import ROAD_CLASS_WEIGHTS

    roads = load_roads(datasets.get_path("leeds"))
    plain = mesh_from(roads)
    assert plain.n_vertices == roads.graph.number_of_nodes() and plain.weights is None
    weighted = mesh_from(roads, weight="road_class")
    import osmnx as ox

    undirected = ox.convert.to_undirected(roads.graph)
    edges = ox.graph_to_gdfs(undirected, nodes=False)
    classes = [max(ROAD_CLASS_WEIGHTS.get(str(c).removesuffix("_link"), 1.0) for c in (h if isinstance(h, list)
               else [h])) for h in edges["highway"]]
    # Every street's weight is shared by its two ends: the total is conserved.
    assert weighted.weights.sum() == pytest.approx(sum(classes))
    dense = mesh_from(roads, weight="road_class", densify=20.0)
    assert dense.n_vertices > 2 * plain.n_vertices
    assert dense.weights.sum() > weighted.weights.sum()
    with pytest.raises(ParameterError, match="points must be 'nodes'"):
        mesh_from(roads, points="centroid")
    with pytest.raises(ParameterError, match="densify must be a positive"):
        mesh_from(roads, densify=-5)
    with pytest.raises(ParameterError, match="densify applies to road networks only"):
        mesh_from(datasets.synthetic_city(100, seed=0), densify=10)


def test_road_mesh_weighs_list_valued_highway_text_by_its_classes():
    from urbangng import load_roads

    # A GeoPackage export of an osmnx graph writes a merged street's classes as text.
    lines = gpd.GeoDataFrame(
        {"highway": ["['primary', 'residential']", "footway"]},
        geometry=[shapely.LineString([(0, 0), (100, 0)]), shapely.LineString([(100, 0), (100, 100)])], crs=32633)
    mesh = mesh_from(load_roads(lines), weight="road_class", clip=None)
    assert mesh.weights.sum() == pytest.approx(4.0 + 0.5)  # the highest class of the merged street, a footway


def test_the_weight_reader_counts_missing_values_as_zero_with_one_warning():
    from urbangng import UrbanGNGWarning
    from urbangng._support.weights import read_weights

    layer = gpd.GeoDataFrame({"w": [1.0, np.nan, 3.0, np.nan]}, geometry=shapely.points(np.eye(4)[:, :2]),
                             crs=32633)
    with pytest.warns(UrbanGNGWarning, match=r"weight column 'w': 2 of 4 values are missing \(NaN\) and count as 0"
                      ) as record:
        values = read_weights(layer, "w")
    assert values.tolist() == [1.0, 0.0, 3.0, 0.0] and len(record) == 1
    with pytest.warns(UrbanGNGWarning, match="value: 1 of 2 values are missing"):
        read_weights(layer, layer["w"], role="value", rows=np.array([True, True, False, False]))
    assert read_weights(layer, None) is None
    with pytest.raises(DataError, match="zero everywhere"), pytest.warns(UrbanGNGWarning):
        read_weights(layer.assign(w=[0.0, np.nan, 0.0, 0.0]), "w")
    with pytest.raises(ParameterError, match="not in the layer; use 'road_class' or None"):
        read_weights(layer, "class", suggest=("road_class",))

