"""TriangleMesh: Delaunay construction, merging, clipping, conversion, bad input."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
import shapely
from conftest import UTM33N

from urbangng import CRSError, DataError, ParameterError, TriangleMesh


def test_delaunay_of_a_square_grid_is_counter_clockwise_and_covers_the_hull():
    xs, ys = np.meshgrid(np.arange(11.0), np.arange(11.0))
    mesh = TriangleMesh.from_points(np.column_stack([xs.ravel(), ys.ravel()]) * 10, crs=UTM33N)
    assert mesh.n_vertices == 121
    assert mesh.n_triangles == 200
    assert (mesh.triangle_areas > 0).all()
    assert mesh.area == pytest.approx(100.0 * 100.0)
    assert mesh.region().area == pytest.approx(10_000.0)
    # Euler: E = V + F - 1 for a triangulated disc.
    assert len(mesh.edges) == 121 + 200 - 1


def test_coincident_points_merge_and_weights_add_up():
    pts = np.array([[0, 0], [10, 0], [0, 10], [10, 10], [10, 0], [0, 0]], float)
    w = np.array([1, 2, 3, 4, 5, 6], float)
    mesh = TriangleMesh.from_points(pts, crs=UTM33N, weights=w)
    assert mesh.n_vertices == 4
    assert mesh.weights.sum() == pytest.approx(21.0)
    np.testing.assert_array_equal(mesh.points[mesh.input_vertex], pts)
    assert mesh.weights[mesh.input_vertex[0]] == pytest.approx(7.0)  # 1 + 6


def test_degenerate_triangles_are_dropped():
    # Three collinear points on the bottom edge: Delaunay's sliver across them must go.
    pts = np.array([[0, 0], [5, 0], [10, 0], [5, 5]], float)
    mesh = TriangleMesh.from_points(pts, crs=UTM33N)
    assert mesh.n_triangles == 2
    assert (mesh.triangle_areas > 0).all()


def test_max_edge_keeps_a_hole():
    # Points on an annulus (a park in the middle): the convex hull would fill it.
    rng = np.random.default_rng(0)
    r = np.sqrt(rng.uniform(200**2, 500**2, 4000))
    a = rng.uniform(0, 2 * np.pi, 4000)
    pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
    full = TriangleMesh.from_points(pts, crs=UTM33N)
    holed = TriangleMesh.from_points(pts, crs=UTM33N, max_edge=60.0)
    assert full.region().contains(shapely.Point(0, 0))
    region = holed.region()
    assert not region.contains(shapely.Point(0, 0))
    assert len(region.interiors) == 1
    assert holed.area == pytest.approx(np.pi * (500**2 - 200**2), rel=0.05)


def test_to_gdfs_layers_columns_and_crs(uniform_mesh):
    layers = uniform_mesh.to_gdfs()
    assert set(layers) == {"vertices", "edges", "triangles"}
    for gdf in layers.values():
        assert gdf.crs.to_epsg() == UTM33N
    tri = layers["triangles"]
    assert list(tri.columns[:4]) == ["a", "b", "c", "area_m2"]
    np.testing.assert_allclose(tri.geometry.area, tri["area_m2"])
    edges = layers["edges"]
    np.testing.assert_allclose(edges.geometry.length, edges["length_m"])
    assert (layers["vertices"]["weight"] == 1.0).all()


def test_from_geometries_takes_every_vertex_and_column_weights():
    squares = gpd.GeoDataFrame(
        {"floors": [2.0, 5.0]},
        geometry=[shapely.box(0, 0, 10, 10), shapely.box(20, 0, 30, 10)],
        crs=UTM33N,
    )
    mesh = TriangleMesh.from_geometries(squares, weight="floors")
    assert mesh.n_vertices == 8  # closing vertices of the rings merge with the first
    left = mesh.points[:, 0] < 15
    # A ring has 5 coordinates (the first repeated to close it): each carries the
    # feature's value, and the repeated one merges into its twin.
    assert mesh.weights[left].sum() == pytest.approx(2.0 * 5)
    assert mesh.weights[~left].sum() == pytest.approx(5.0 * 5)
    with pytest.raises(ParameterError, match="weight column 'nope'"):
        TriangleMesh.from_geometries(squares, weight="nope")


@pytest.mark.parametrize(
    ("pts", "match"),
    [
        (np.array([[0, 0], [1, 1], [2, 2], [3, 3.0]]), "collinear"),
        (np.array([[0, 0], [0, 0], [1, 1.0]]), "at least 3 distinct points"),
        (np.array([[0, 0], [np.nan, 0], [1, 1], [2, 0.0]]), "NaN"),
        (np.empty((0, 2)), "at least 3 points"),
    ],
)
def test_bad_points(pts, match):
    with pytest.raises(DataError, match=match):
        TriangleMesh.from_points(pts, crs=UTM33N)


def test_max_edge_too_small_and_invalid():
    pts = np.random.default_rng(0).random((50, 2)) * 1000
    with pytest.raises(DataError, match="max_edge"):
        TriangleMesh.from_points(pts, crs=UTM33N, max_edge=0.001)
    with pytest.raises(ParameterError, match="max_edge"):
        TriangleMesh.from_points(pts, crs=UTM33N, max_edge=-1)


@pytest.mark.parametrize("crs", [4326, 3857, None, "EPSG:2227"])
def test_only_metric_projected_crs(crs):
    pts = np.random.default_rng(0).random((20, 2))
    with pytest.raises(CRSError):
        TriangleMesh.from_points(pts, crs=crs)


def test_unknown_crs_is_named():
    with pytest.raises(CRSError, match="unknown CRS 'EPSG:999999'"):
        TriangleMesh.from_points(np.random.default_rng(0).random((20, 2)), crs="EPSG:999999")


def test_arrays_are_read_only(uniform_mesh):
    with pytest.raises(ValueError):
        uniform_mesh.points[0, 0] = 1.0


def test_merge_coincident_matches_numpy_unique():
    from urbangng._validation import merge_coincident

    rng = np.random.default_rng(1)
    pts = rng.integers(0, 20, (3000, 2)).astype(float)  # many exact duplicates
    unique, inverse = merge_coincident(pts)
    ref_unique, ref_inverse = np.unique(pts, axis=0, return_inverse=True)
    np.testing.assert_array_equal(unique, ref_unique)
    np.testing.assert_array_equal(inverse, ref_inverse.reshape(-1))


def test_from_geometries_weights_follow_positions_not_a_repeated_index():
    import pandas as pd

    a = gpd.GeoDataFrame({"w": [1.0, 2.0]}, geometry=[shapely.box(0, 0, 1, 1), shapely.box(5, 0, 6, 1)], crs=UTM33N)
    b = gpd.GeoDataFrame({"w": [3.0]}, geometry=[shapely.box(10, 0, 11, 1)], crs=UTM33N)
    layer = pd.concat([a, b])  # index 0, 1, 0
    mesh = TriangleMesh.from_geometries(layer, weight="w")
    third = mesh.points[:, 0] >= 10
    assert mesh.weights[third].sum() == pytest.approx(3.0 * 5)
