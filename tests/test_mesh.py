"""TriangleMesh: Delaunay construction, merging, clipping, conversion, bad input."""

from __future__ import annotations

import sys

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
    from urbangng._support.points import merge_coincident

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


# ----------------------------------------------------- Delaunay construction: order and backends
def _triangle_set(tri):
    """Triangles as a sorted array of sorted vertex triples: equal for the same triangles in any order."""
    t = np.sort(np.asarray(tri, dtype=np.int64), axis=1)
    return t[np.lexsort(t.T[::-1])]


def _general_position(n=3000, seed=5, offset=(500_000.0, 4_500_000.0)):
    """Random float points at UTM-sized coordinates: no four are cocircular (almost surely)."""
    rng = np.random.default_rng(seed)
    return rng.random((n, 2)) * [2000.0, 1500.0] + offset


def test_morton_order_follows_the_z_curve_on_a_4x4_grid():
    from urbangng.mesh.delaunay import morton_order

    xs, ys = np.meshgrid(np.arange(4.0), np.arange(4.0))
    grid = np.column_stack([xs.ravel(), ys.ravel()])
    shuffled = grid[np.random.default_rng(0).permutation(16)]
    z = shuffled[morton_order(shuffled)]
    # x takes the low bit: (0,0) (1,0) (0,1) (1,1), then the next 2x2 block to the right, ...
    expected = [(0, 0), (1, 0), (0, 1), (1, 1), (2, 0), (3, 0), (2, 1), (3, 1),
                (0, 2), (1, 2), (0, 3), (1, 3), (2, 2), (3, 2), (2, 3), (3, 3)]
    np.testing.assert_array_equal(z, np.array(expected, float))


def test_morton_order_is_a_permutation_and_keeps_ties_in_input_order():
    from urbangng.mesh.delaunay import morton_order

    pts = np.array([[0.0, 0.0], [1e-9, 0.0], [1.0, 1.0], [0.0, 0.0]])  # one cell holds rows 0, 1 and 3
    order = morton_order(pts)
    assert order.dtype == np.int64
    np.testing.assert_array_equal(order, [0, 1, 3, 2])


def test_qhull_in_morton_order_gives_the_same_mesh_as_qhull_in_input_order():
    from scipy.spatial import Delaunay

    from urbangng._support.points import merge_coincident

    pts = _general_position()
    mesh = TriangleMesh.from_points(pts, crs=UTM33N, backend="qhull")
    unique, _ = merge_coincident(pts)
    np.testing.assert_array_equal(mesh.points, unique)  # the vertex order is the merged points' order
    centred = unique - (unique.min(axis=0) + unique.max(axis=0)) / 2
    np.testing.assert_array_equal(_triangle_set(mesh.triangles), _triangle_set(Delaunay(centred).simplices))


def test_a_cocircular_grid_keeps_its_vertices_count_and_area_under_every_backend():
    from urbangng.mesh.delaunay import available_delaunay_backends

    xs, ys = np.meshgrid(np.arange(11.0), np.arange(11.0))
    grid = np.column_stack([xs.ravel(), ys.ravel()]) * 10 + [400_000.0, 5_000_000.0]
    for backend in available_delaunay_backends():
        mesh = TriangleMesh.from_points(grid, crs=UTM33N, backend=backend)
        # Which diagonal splits each square is not unique; how many triangles and what they cover is.
        assert (mesh.n_vertices, mesh.n_triangles) == (121, 200), backend
        assert mesh.area == pytest.approx(10_000.0), backend
        assert mesh.overlap_area == 0.0, backend


@pytest.mark.parametrize("backend", ["fastest", "Qhull", 3, None, ["qhull"]])
def test_backend_must_be_one_of_the_named_choices(backend):
    from urbangng.mesh.delaunay import delaunay_simplices

    pts = _general_position(50)
    with pytest.raises(ParameterError, match=r"backend must be 'auto', 'qhull', 'cdt' or 'triangle'"):
        delaunay_simplices(pts, backend=backend)
    with pytest.raises(ParameterError, match="backend"):
        TriangleMesh.from_points(pts, crs=UTM33N, backend=backend)


def test_from_geometries_passes_the_backend_on():
    squares = gpd.GeoDataFrame(geometry=[shapely.box(0, 0, 10, 10), shapely.box(20, 0, 30, 10)], crs=UTM33N)
    assert TriangleMesh.from_geometries(squares, backend="qhull").n_vertices == 8
    with pytest.raises(ParameterError, match="backend must be"):
        TriangleMesh.from_geometries(squares, backend="spade")


def test_auto_is_licence_clean_cdt_when_installed_else_qhull_and_never_triangle(monkeypatch):
    from urbangng.mesh.delaunay import delaunay_backend

    try:
        import pythoncdt  # noqa: F401
        fastest = "cdt"
    except ImportError:
        fastest = "qhull"
    assert delaunay_backend("auto") == fastest
    monkeypatch.setitem(sys.modules, "pythoncdt", None)  # as if not installed
    assert delaunay_backend("auto") == "qhull"
    assert delaunay_backend("qhull") == "qhull"


@pytest.mark.parametrize(("backend", "module", "extra"), [("cdt", "pythoncdt", "fast"),
                                                           ("triangle", "triangle", "triangle")])
def test_a_backend_asked_for_but_not_installed_names_its_extra(monkeypatch, backend, module, extra):
    from urbangng.mesh.delaunay import delaunay_backend, delaunay_simplices

    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(ParameterError, match=rf"backend='{backend}' needs {module}: pip install 'urbangng\[{extra}\]'"):
        delaunay_backend(backend)
    with pytest.raises(ParameterError, match=rf"urbangng\[{extra}\]"):
        delaunay_simplices(_general_position(50), backend=backend)


OPTIONAL_BACKENDS = [pytest.param("cdt", "pythoncdt", id="cdt"), pytest.param("triangle", "triangle", id="triangle")]


@pytest.mark.parametrize(("backend", "module"), OPTIONAL_BACKENDS)
@pytest.mark.parametrize("seed", [5, 6])
def test_an_optional_backend_gives_the_qhull_triangles_up_to_order(backend, module, seed):
    pytest.importorskip(module)
    from urbangng.mesh.delaunay import delaunay_simplices

    pts = _general_position(seed=seed)
    reference = _triangle_set(delaunay_simplices(pts, backend="qhull"))
    np.testing.assert_array_equal(_triangle_set(delaunay_simplices(pts, backend=backend)), reference)
    a = TriangleMesh.from_points(pts, crs=UTM33N, backend="qhull")
    b = TriangleMesh.from_points(pts, crs=UTM33N, backend=backend)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(_triangle_set(a.triangles), _triangle_set(b.triangles))


@pytest.mark.parametrize(("backend", "module"), OPTIONAL_BACKENDS)
def test_an_optional_backend_keeps_the_thin_triangles_of_a_nearly_straight_hull(backend, module):
    # Points along a slightly bowed bottom edge: their hull triangles have huge circumcircles,
    # which a triangulation seeded with a finite "super triangle" can miss.
    pytest.importorskip(module)
    from urbangng.mesh.delaunay import delaunay_simplices

    x = np.linspace(0.0, 1000.0, 41)
    bottom = np.column_stack([x, 4e-6 * (x - 500.0) ** 2 - 1.0])  # 1 m of sag over 1 km: all on the hull
    above = np.random.default_rng(2).random((400, 2)) * [1000.0, 300.0] + [0.0, 5.0]
    pts = np.concatenate([bottom, above]) + [500_000.0, 4_500_000.0]
    reference = _triangle_set(delaunay_simplices(pts, backend="qhull"))
    np.testing.assert_array_equal(_triangle_set(delaunay_simplices(pts, backend=backend)), reference)


@pytest.mark.parametrize("backend", ["qhull", "cdt", "triangle"])
def test_every_backend_refuses_collinear_points_and_drops_slivers_alike(backend):
    from scipy.spatial import QhullError

    from urbangng.mesh.delaunay import delaunay_simplices

    pytest.importorskip({"qhull": "scipy", "cdt": "pythoncdt", "triangle": "triangle"}[backend])
    line = np.array([[0, 0], [1, 1], [2, 2], [3, 3.0]])
    with pytest.raises(QhullError):  # the contract of delaunay_simplices, whatever the backend
        delaunay_simplices(line, backend=backend)
    with pytest.raises(DataError, match="collinear"):
        TriangleMesh.from_points(line, crs=UTM33N, backend=backend)
    with pytest.raises(DataError, match="at least 3 distinct points"):
        TriangleMesh.from_points(np.array([[0, 0], [0, 0], [1, 1.0]]), crs=UTM33N, backend=backend)
    three_on_a_line = np.array([[0, 0], [5, 0], [10, 0], [5, 5.0]])
    assert TriangleMesh.from_points(three_on_a_line, crs=UTM33N, backend=backend).n_triangles == 2


@pytest.mark.parametrize("backend", ["qhull", "cdt", "triangle"])
def test_every_backend_triangulates_points_given_twice_as_if_given_once(backend):
    # delaunay_simplices wants distinct points (from_points merges them first); given a
    # duplicate, each backend leaves one copy out (cdt refuses it, and qhull takes over).
    pytest.importorskip({"qhull": "scipy", "cdt": "pythoncdt", "triangle": "triangle"}[backend])
    from urbangng.mesh.delaunay import delaunay_simplices

    pts = _general_position(200)
    tri = delaunay_simplices(np.concatenate([pts, pts[:1]]), backend=backend)
    assert tri.dtype == np.int64
    np.testing.assert_array_equal(_triangle_set(np.where(tri == 200, 0, tri)),
                                  _triangle_set(delaunay_simplices(pts, backend="qhull")))
