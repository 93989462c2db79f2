"""The boundary-aware simplification: the final Lloyd polish and the constrained reconstruction."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from conftest import UTM33N, two_squares
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from urbangng import GNG2D, TriangleMesh, datasets, load_buildings, load_parcels, mesh_from, reconstruct, simplify
from urbangng._errors import ParameterError
from urbangng.gng.lloyd import lloyd_polish
from urbangng.metrics import evaluate_meshes, quantization_error
from urbangng.reconstruction import OUTLINE_TOLERANCE


def annulus(n: int = 3000, seed: int = 0) -> np.ndarray:
    """Random points in a ring of radii 200 m and 500 m: one hole, 400 m across."""
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(200.0**2, 500.0**2, n))
    a = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([r * np.cos(a), r * np.sin(a)]) + 500_000.0


def ring_mesh() -> TriangleMesh:
    return mesh_from_points(annulus())


def mesh_from_points(xy: np.ndarray) -> TriangleMesh:
    import geopandas as gpd

    return mesh_from(gpd.GeoDataFrame(geometry=shapely.points(xy), crs=UTM33N))


def centroids(points, owner, weights, m):
    w = np.ones(len(points)) if weights is None else weights
    mass = np.bincount(owner, weights=w, minlength=m)
    return np.column_stack([np.bincount(owner, weights=points[:, k] * w, minlength=m) for k in (0, 1)]) / mass[:, None]


# ---------------------------------------------------------------- Lloyd polish
def test_lloyd_polish_lowers_the_error_to_a_fixed_point():
    pts = annulus(2000, seed=1)
    nodes = pts[np.random.default_rng(0).choice(len(pts), 40, replace=False)].copy()
    errors = [quantization_error(pts, nodes)]
    for _ in range(60):
        lloyd_polish(pts, None, nodes, 1)
        errors.append(quantization_error(pts, nodes))
    assert all(b <= a + 1e-9 for a, b in zip(errors, errors[1:], strict=False))  # never worse
    assert errors[-1] < 0.8 * errors[0]
    # Converged: a further call moves nothing and stops after one pass; each node is the centroid of its points.
    before = nodes.copy()
    assert lloyd_polish(pts, None, nodes, 10) == 1
    assert nodes.tobytes() == before.tobytes()
    owner = ((pts[:, None, :] - nodes[None]) ** 2).sum(axis=2).argmin(axis=1)
    np.testing.assert_allclose(nodes, centroids(pts, owner, None, 40), rtol=0, atol=1e-6)


def test_lloyd_polish_takes_weighted_centroids_and_keeps_weightless_nodes():
    pts = np.array([[0.0, 0], [10, 0], [100, 0], [110, 0], [500, 0]])
    w = np.array([3.0, 1.0, 1.0, 1.0, 0.0])
    nodes = np.array([[1.0, 0], [104.0, 0], [499.0, 0]])
    assert lloyd_polish(pts, w, nodes, 5) == 1  # the second pass moves no point: converged
    np.testing.assert_allclose(nodes, [[2.5, 0], [105, 0], [499, 0]])  # weight 0: the third stays


def test_gng_polish_is_reproducible_and_closes_the_gap_to_kmeans():
    from sklearn.cluster import KMeans

    mesh = mesh_from(load_parcels(datasets.get_path("bubenec"), layer="plots"), points="vertices")
    m = mesh.n_vertices // 20
    plain = GNG2D(m, random_state=0).fit(mesh.points)
    polished = GNG2D(m, random_state=0, lloyd_iter=5).fit(mesh.points)
    again = GNG2D(m, random_state=0, lloyd_iter=5).fit(mesh.points)
    assert polished.nodes_.tobytes() == again.nodes_.tobytes()
    assert plain.n_lloyd_iter_ == 0 and 1 <= polished.n_lloyd_iter_ <= 5
    # The training before the polish is the plain one.
    np.testing.assert_array_equal(polished.local_counter_, plain.local_counter_)
    kmeans = quantization_error(mesh.points, KMeans(m, n_init=1, random_state=0).fit(mesh.points).cluster_centers_)
    assert quantization_error(mesh.points, polished.nodes_) < quantization_error(mesh.points, plain.nodes_)
    assert quantization_error(mesh.points, polished.nodes_) <= 1.05 * kmeans


@pytest.mark.parametrize("bad", [-1, 1.5, True, "5", 10_001])
def test_lloyd_iter_is_checked(bad):
    with pytest.raises(ParameterError, match="lloyd_iter"):
        GNG2D(10, lloyd_iter=bad).fit(np.random.default_rng(0).random((100, 2)))


# ------------------------------------------------------ constrained reconstruction
def test_constrained_mesh_keeps_the_nodes_the_hole_and_the_outline():
    mesh = ring_mesh()
    nodes = GNG2D(60, random_state=0, lloyd_iter=5).fit(mesh.points).nodes_
    rec = reconstruct(mesh, nodes, method="constrained")
    simple = rec.mesh
    assert rec.method == "constrained" and rec.n_nodes == 60
    np.testing.assert_array_equal(simple.points[:60], nodes)  # the nodes did not move
    np.testing.assert_array_equal(rec.association, cKDTree(nodes).query(mesh.points)[1])
    assert simple.weights[:60].sum() == mesh.n_vertices and (simple.weights[60:] == 0).all()
    report = evaluate_meshes(mesh, simple, nodes=nodes, inverted=rec.inverted)
    assert report["overlap_fraction"] == 0.0 and report["n_degenerate"] == 0
    assert report["area_iou"] >= 0.95
    assert report["holes_simplified"] == report["holes_original"] == 1
    assert report["quantization_mse_m2"] == pytest.approx(quantization_error(mesh.points, nodes))
    # Every triangle inside the outline simplified by the documented tolerance.
    tolerance = OUTLINE_TOLERANCE * np.sqrt(mesh.region().area / 60)
    grown = shapely.buffer(mesh.region(), tolerance * 1.001)
    assert shapely.covers(grown, simple.region())


def test_constrained_mesh_does_not_bridge_a_gap_narrower_than_the_node_spacing():
    # Two squares 20 m apart, sampled every few metres: with 30 nodes the spacing is about 45 m.
    mesh = mesh_from_points(two_squares(gap=20.0) + 500_000.0)
    nodes = GNG2D(30, random_state=0, lloyd_iter=5).fit(mesh.points).nodes_
    simple = reconstruct(mesh, nodes, method="constrained").mesh
    report = evaluate_meshes(mesh, simple, nodes=nodes)
    assert report["components_simplified"] == report["components_original"] == 2
    gap = shapely.box(500_201.0, 500_000.0, 500_219.0, 500_100.0)
    assert shapely.intersection(simple.region(), gap).area == 0.0


def test_nodes_off_the_outline_or_repeated_are_isolated_not_lost():
    mesh = ring_mesh()
    nodes = GNG2D(40, random_state=0).fit(mesh.points).nodes_
    nodes = np.concatenate([nodes, [[500_000.0, 500_000.0]], nodes[:1]])  # in the hole; a repeat
    rec = reconstruct(mesh, nodes, method="constrained")
    used = np.isin(np.arange(42), rec.mesh.triangles)
    assert not used[40] and not used[41] and used[:40].sum() >= 38
    assert rec.n_isolated == int((~used).sum())
    assert rec.mesh.n_triangles > 0 and evaluate_meshes(mesh, rec.mesh, nodes=nodes)["overlap_fraction"] == 0


@st.composite
def meshes_with_nodes(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    layout = draw(st.sampled_from(["uniform", "clusters", "ring"]))
    n = draw(st.integers(40, 600))
    if layout == "uniform":
        pts = rng.random((n, 2)) * 1000
    elif layout == "clusters":
        pts = (rng.random((3, 2)) * 1000)[rng.integers(0, 3, n)] + rng.normal(size=(n, 2)) * 30
    else:
        pts = annulus(n, seed=int(rng.integers(1 << 31))) - 500_000.0
    mesh = mesh_from_points(pts + 500_000.0)
    m = draw(st.integers(3, min(60, mesh.n_vertices - 1)))
    nodes = mesh.points[rng.choice(mesh.n_vertices, m, replace=False)] + rng.normal(size=(m, 2))
    return mesh, nodes


@settings(max_examples=60, deadline=None)
@given(meshes_with_nodes())
def test_constrained_reconstruction_invariants(case):
    mesh, nodes = case
    rec = reconstruct(mesh, nodes, method="constrained")
    simple, m = rec.mesh, len(nodes)
    np.testing.assert_array_equal(simple.points[:m], nodes)
    assert len(np.unique(simple.points, axis=0)) >= simple.n_vertices - m  # only node repeats, if any
    assert simple.overlap_area == 0.0
    assert (rec.inverted == 0).all()
    assert simple.weights[:m].sum() == pytest.approx(mesh.n_vertices) and (simple.weights[m:] == 0).all()
    # No triangle reaches beyond the simplified outline, which strays from the original by about the
    # tolerance: GEOS keeps each vertex it drops within the tolerance of the new ring (measured up to
    # 1.15 times it from the original outline).
    tolerance = OUTLINE_TOLERANCE * np.sqrt(mesh.region().area / m)
    outline = shapely.simplify(mesh.region(), tolerance, preserve_topology=True)
    assert shapely.area(shapely.difference(simple.region(), outline)) <= 1e-9 * outline.area
    assert shapely.covers(shapely.buffer(mesh.region(), 1.5 * tolerance + 1e-6), simple.region())


@pytest.mark.parametrize("name", ["bubenec", "helsinki", "catastro-tenerife"])
def test_constrained_simplification_keeps_kmeans_error_and_the_outline(name):
    """The issue's two targets at once on the bundled samples (M = N/20): error within 5% of k-means, IoU >= 0.95."""
    from sklearn.cluster import KMeans

    path = datasets.get_path(name)
    mesh = (mesh_from(load_parcels(path, layer="plots"), points="vertices") if name == "bubenec"
            else mesh_from(load_buildings(path)))
    m = mesh.n_vertices // 20
    result = simplify(mesh, m, random_state=0, reconstruction="constrained", lloyd_iter=5)
    report = result.evaluate()
    kmeans = quantization_error(mesh.points, KMeans(m, n_init=1, random_state=0).fit(mesh.points).cluster_centers_)
    assert report["quantization_mse_m2"] <= 1.05 * kmeans
    assert report["area_iou"] >= 0.95 and report["overlap_fraction"] == 0.0
    assert report["holes_simplified"] == report["holes_original"]
    assert report["n_nodes"] == m == len(result.nodes) == len(result.to_gdfs()["nodes"])


def test_evaluate_reports_the_ground_bridged_and_missed():
    mesh = mesh_from_points(two_squares(gap=300.0) + 500_000.0)
    nodes = GNG2D(20, random_state=0).fit(mesh.points).nodes_
    paper = reconstruct(mesh, nodes).mesh
    r = evaluate_meshes(mesh, paper, nodes=nodes)
    shared = shapely.intersection(mesh.region(), paper.region()).area
    assert r["area_bridged_m2"] == pytest.approx(paper.region().area - shared, abs=1e-6)
    assert r["area_missed_m2"] == pytest.approx(mesh.region().area - shared, abs=1e-6)
    assert r["area_missed_m2"] > 0  # vertex clustering pulls the outline in


def test_constrained_layers_are_written_and_read_back(tmp_path):
    from urbangng.faces.cli import main
    from urbangng.mesh.stored import read_simplification

    out = tmp_path / "constrained.gpkg"
    code = main(["simplify", str(datasets.get_path("bubenec")), "--layer", "plots", "--kind", "geometries",
                 "-n", "150", "--reconstruction", "constrained", "--lloyd-iter", "5", "--seed", "0",
                 "--with-mesh", "-o", str(out)])
    assert code == 0
    import pyogrio

    names = [n for n, _ in pyogrio.list_layers(out)]
    assert "outline_vertices" in names
    original, simplified, _, n_nodes = read_simplification(out)
    assert n_nodes == 150 and simplified.n_vertices > 150
    assert simplified.points[150:].tolist() == shapely.get_coordinates(
        pyogrio.read_dataframe(out, layer="outline_vertices").geometry).tolist()
    r = evaluate_meshes(original, simplified, nodes=simplified.points[:n_nodes])
    assert r["overlap_fraction"] == 0.0 and r["area_iou"] >= 0.95


def test_an_outline_layer_left_by_an_earlier_run_is_not_read(tmp_path):
    from urbangng.faces.cli import main
    from urbangng.mesh.stored import read_simplification

    out = tmp_path / "study.gpkg"
    common = ["simplify", str(datasets.get_path("bubenec")), "--layer", "plots", "--kind", "geometries",
              "--seed", "0", "--with-mesh", "-o", str(out), "-q"]
    assert main([*common, "-n", "150"]) == 0  # constrained: writes outline_vertices
    for n in ("150", "120"):  # the paper's mesh over it, with as many nodes and with fewer
        assert main([*common, "-n", n, "--reconstruction", "paper", "--lloyd-iter", "0", "--overwrite"]) == 0
        original, simplified, _, n_nodes = read_simplification(out)
        assert n_nodes == simplified.n_vertices == int(n)


def test_the_command_line_polishes_only_the_constrained_mesh(tmp_path):
    import geopandas as gpd

    from urbangng.faces.cli import main

    source = str(datasets.get_path("bubenec"))
    mesh = mesh_from(load_parcels(source, layer="plots"), points="vertices", clip=None)
    paper = simplify(mesh, 80, random_state=0)  # simplify()'s defaults: the paper's nodes
    out = tmp_path / "paper.gpkg"
    assert main(["simplify", source, "--layer", "plots", "--kind", "parcels", "--points", "vertices",
                 "--clip", "none", "-n", "80", "--reconstruction", "paper", "--seed", "0", "-o", str(out),
                 "-q"]) == 0
    nodes = shapely.get_coordinates(gpd.read_file(out, layer="nodes").sort_values("node_id").geometry)
    np.testing.assert_allclose(nodes, paper.nodes, rtol=0, atol=1e-6)


def test_a_mesh_without_area_is_refused_by_the_constrained_reconstruction():
    from urbangng._errors import DataError

    flat = TriangleMesh(np.array([[0.0, 0], [1, 0], [2, 0], [3, 1]]), [[0, 1, 2]], UTM33N)
    with pytest.raises(DataError, match="covers no area"):
        reconstruct(flat, flat.points[:3], method="constrained")
