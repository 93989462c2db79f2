"""Quality measures on cases with known answers, and the planar reconstruction's guarantees."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from conftest import UTM33N
from scipy.spatial import Delaunay

from urbangng import (
    CRSError,
    DataError,
    ParameterError,
    TriangleMesh,
    datasets,
    mesh_from,
    metrics,
    reconstruct,
    simplify,
)
from urbangng.mesh.triangles import boundary_edges, unique_edges
from urbangng.metrics import (
    area_iou,
    covered_region,
    density_fidelity,
    evaluate,
    evaluate_meshes,
    hausdorff_distance,
    overlap_fraction,
    quantization_error,
    topology,
)


def grid_mesh(x0, y0, x1, y1, step=1.0, hole=None):
    """Delaunay mesh of a lattice; ``hole=(x0, y0, x1, y1)`` removes the triangles inside it."""
    xs, ys = np.meshgrid(np.arange(x0, x1 + step / 2, step), np.arange(y0, y1 + step / 2, step))
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    # A tiny shear keeps the lattice's Delaunay unique (no four cocircular points).
    pts = pts + np.column_stack([pts[:, 1] * 1e-9, np.zeros(len(pts))])
    tri = Delaunay(pts).simplices
    if hole is not None:
        c = pts[tri].mean(axis=1)
        inside = (c[:, 0] > hole[0]) & (c[:, 0] < hole[2]) & (c[:, 1] > hole[1]) & (c[:, 1] < hole[3])
        tri = tri[~inside]
    return TriangleMesh(pts, tri, UTM33N)


@pytest.fixture(scope="module")
def city():
    return mesh_from(datasets.synthetic_city(20_000, seed=0))


# The plain computations the fast paths of urbangng.metrics must agree with, figure for figure.
def plain_hausdorff(a, b):
    """Every vertex, edge midpoint and centroid of each mesh, tested against the other region by GEOS."""
    def samples(mesh):
        e = unique_edges(mesh.triangles)
        return np.concatenate([mesh.points[np.unique(mesh.triangles)],
                               0.5 * (mesh.points[e[:, 0]] + mesh.points[e[:, 1]]),
                               mesh.points[mesh.triangles].mean(axis=1)])

    def directed(xy, region):
        outside = ~shapely.contains_xy(region, xy[:, 0], xy[:, 1])
        return float(shapely.distance(shapely.points(xy[outside]), region).max()) if outside.any() else 0.0

    return max(directed(samples(a), b.region()), directed(samples(b), a.region()))


def plain_density(original, nodes, nodes_per_cell=metrics.NODES_PER_CELL):
    """Density fidelity with the occupied cells found by np.unique."""
    from scipy.stats import spearmanr

    side = np.sqrt(original.region().area * nodes_per_cell / len(nodes))
    origin = np.minimum(original.points.min(axis=0), nodes.min(axis=0))
    n_rows = int(np.floor((np.maximum(original.points.max(axis=0), nodes.max(axis=0))[1] - origin[1]) / side)) + 1

    def keys(xy):
        ij = np.floor((xy - origin) / side).astype(np.int64)
        return ij[:, 0] * n_rows + ij[:, 1]

    w = original.weights if original.weights is not None else np.ones(original.n_vertices)
    v_cell, n_cell = keys(original.points), keys(nodes)
    cells, inverse = np.unique(np.concatenate([v_cell, n_cell]), return_inverse=True)
    weight = np.bincount(inverse[: len(v_cell)], weights=w, minlength=len(cells))
    count = np.bincount(inverse[len(v_cell):], minlength=len(cells)).astype(float)
    both = (weight > 0) & (count > 0)
    return {"density_spearman": float(spearmanr(weight, count).statistic),
            "density_exponent": float(np.polyfit(np.log(weight[both]), np.log(count[both]), 1)[0]),
            "density_cells": len(cells)}


def plain_evaluate(original, simplified, inverted):
    """evaluate_meshes the plain way: one measure after another, every sample through GEOS."""
    from scipy.spatial import cKDTree

    d2 = cKDTree(simplified.points).query(original.points)[0] ** 2
    region_o, region_s = original.region(), simplified.region()
    return {
        "n_vertices": original.n_vertices, "n_nodes": simplified.n_vertices, "n_triangles": simplified.n_triangles,
        "quantization_mse_m2": float(d2.mean()), "quantization_rms_m": float(np.sqrt(d2.mean())),
        "quantization_rms_weighted_m": float(np.sqrt(np.average(d2, weights=original.weights))),
        "area_original_m2": region_o.area, "area_simplified_m2": region_s.area,
        "area_iou": shapely.intersection(region_o, region_s).area / shapely.union(region_o, region_s).area,
        "area_bridged_m2": region_s.area - shapely.intersection(region_o, region_s).area,
        "area_missed_m2": region_o.area - shapely.intersection(region_o, region_s).area,
        "hausdorff_m": plain_hausdorff(original, simplified),
        "components_original": topology(region_o)[0], "holes_original": topology(region_o)[1],
        "components_simplified": topology(region_s)[0], "holes_simplified": topology(region_s)[1],
        **plain_density(original, simplified.points),
        "n_degenerate": 0, "overlap_fraction": overlap_fraction(simplified), "n_inverted": int(inverted.sum()),
    }


def districts(seed=3, max_edge=15.0, offset=(500_000.0, 4_000_000.0)):
    """Two clustered districts at UTM-sized coordinates, cut by max_edge into several parts with holes."""
    rng = np.random.default_rng(seed)
    pts = np.concatenate([rng.normal(size=(400, 2)) * 30, rng.normal(size=(300, 2)) * 20 + [300, 0]]) + offset
    return TriangleMesh.from_points(pts, crs=UTM33N, weights=rng.random(len(pts)), max_edge=max_edge)


@pytest.fixture(scope="module")
def district_cases():
    """Pairs of meshes with holes, several parts, folds, shared outlines and off-grid samples."""
    mesh = districts()
    paper = simplify(mesh, 60, random_state=0)  # folds, and parts the original does not have
    planar = simplify(mesh, 60, random_state=0, reconstruction="planar")
    shifted = TriangleMesh(mesh.points + [0.3, -0.2], mesh.triangles, UTM33N)
    # A degenerate triangle and a vertex in no triangle count among the samples as before.
    odd = TriangleMesh(np.concatenate([mesh.points, [[500_050.0, 4_000_050.0], [500_000.0, 4_000_000.0]]]),
                       np.concatenate([mesh.triangles, [[0, 1, 0]]]), UTM33N)
    return {"paper": (mesh, paper.simplified), "planar": (mesh, planar.simplified), "itself": (mesh, mesh),
            "shifted": (mesh, shifted), "odd": (odd, planar.simplified),
            "annulus": (grid_mesh(0, 0, 30, 30, hole=(10, 10, 20, 20)), grid_mesh(0, 0, 30, 30))}


def test_quantization_error_is_the_mean_squared_nearest_distance():
    rng = np.random.default_rng(0)
    pts, nodes, w = rng.random((500, 2)) * 100, rng.random((20, 2)) * 100, rng.random(500)
    d2 = ((pts[:, None, :] - nodes[None, :, :]) ** 2).sum(axis=2).min(axis=1)  # brute force, small
    assert quantization_error(pts, nodes) == pytest.approx(d2.mean())
    assert quantization_error(pts, nodes, w) == pytest.approx(np.average(d2, weights=w))


def test_area_iou_of_shifted_squares():
    a, b = shapely.box(0, 0, 2, 2), shapely.box(1, 0, 3, 2)
    assert area_iou(a, a) == 1.0
    assert area_iou(a, b) == pytest.approx(2 / 6)
    assert area_iou(a, shapely.box(5, 5, 6, 6)) == 0.0


def test_hausdorff_of_a_longer_rectangle_and_of_a_filled_hole():
    assert hausdorff_distance(grid_mesh(0, 0, 10, 10), grid_mesh(0, 0, 12, 10)) == pytest.approx(2.0)
    annulus = grid_mesh(0, 0, 30, 30, hole=(10, 10, 20, 20))
    filled = grid_mesh(0, 0, 30, 30)
    # The filled hole's centre (15, 15) is 5 m from the annulus; the other way round adds
    # nothing, since the annulus lies inside the filled square.
    assert hausdorff_distance(annulus, filled) == pytest.approx(5.0)
    assert hausdorff_distance(filled, annulus) == pytest.approx(5.0)


@pytest.mark.parametrize("case", ["paper", "planar", "itself", "shifted", "odd", "annulus"])
@pytest.mark.parametrize("fine", [False, True])
def test_hausdorff_is_the_plain_computations_to_the_bit(district_cases, case, fine, monkeypatch):
    if fine:
        # A grid finer than the triangles, so most of them cross cells, and the KD-tree bound on
        # the distances even for a handful of samples outside.
        monkeypatch.setattr(metrics, "TRIANGLES_PER_CELL", 0.5)
        monkeypatch.setattr(metrics, "EXACT_DISTANCES", 0)
    a, b = district_cases[case]
    assert hausdorff_distance(a, b) == plain_hausdorff(a, b)


def test_evaluate_meshes_gives_the_plain_computations_figures(district_cases):
    original, simplified = district_cases["paper"]
    inverted = np.zeros(simplified.n_triangles, bool)
    inverted[::7] = True
    assert evaluate_meshes(original, simplified, inverted=inverted) == plain_evaluate(original, simplified, inverted)
    # Fresh meshes, whose regions are computed inside (in threads), give the same figures.
    again = [TriangleMesh(m.points, m.triangles, UTM33N, m.weights) for m in (original, simplified)]
    assert evaluate_meshes(*again, inverted=inverted) == plain_evaluate(original, simplified, inverted)


def test_the_hausdorff_grid_leaves_geos_only_the_samples_near_the_outline():
    mesh = grid_mesh(0, 0, 100, 100)
    inner = grid_mesh(2, 2, 98, 98)
    samples = metrics._unsure_samples(mesh, inner.region())
    # 7 samples per triangle; those within a cell of the outline or outside it remain.
    assert 0 < len(samples) < 0.3 * 7 * mesh.n_triangles
    inside = shapely.contains_xy(inner.region(), *mesh.points.T)
    assert hausdorff_distance(mesh, inner) == pytest.approx(2 * np.sqrt(2)) and not inside.all()


def test_topology_counts_parts_and_holes():
    assert topology(covered_region(grid_mesh(0, 0, 30, 30, hole=(10, 10, 20, 20)))) == (1, 1)
    two = shapely.union(covered_region(grid_mesh(0, 0, 5, 5)), covered_region(grid_mesh(10, 0, 15, 5)))
    assert topology(two) == (2, 0)


def test_covered_region_of_a_delaunay_mesh_is_exact(city):
    region = covered_region(city)
    assert region.area == pytest.approx(city.area, rel=1e-9)
    assert overlap_fraction(city) == 0.0


def test_overlap_of_folded_triangles_is_measured():
    pts = np.array([[0, 0], [4, 0], [0, 4], [1, 1]], float)
    mesh = TriangleMesh(pts, [[0, 1, 2], [0, 1, 3]], UTM33N)  # the second lies inside the first
    assert overlap_fraction(mesh) == pytest.approx(2.0 / 8.0)  # 2 m² twice over 8 m² covered


def test_overlap_between_two_stacked_sheets_is_found():
    # Every edge of each sheet is clean inside it; the overlap starts at the sheets' outlines.
    a = grid_mesh(0, 0, 10, 10)
    b = grid_mesh(5.5, 5.5, 15.5, 15.5)
    both = TriangleMesh(np.concatenate([a.points, b.points]),
                        np.concatenate([a.triangles, b.triangles + a.n_vertices]), UTM33N)
    covered = 100 + 100 - 4.5 * 4.5
    assert overlap_fraction(both) == pytest.approx(4.5 * 4.5 / covered)


def test_a_vertex_on_another_triangles_edge_is_covered_exactly():
    # Below the edge (0,0)-(4,0) one triangle; above it two, meeting at (2,0) on that edge.
    pts = np.array([[0, 0], [4, 0], [2, -2], [2, 0], [2, 2]], float)
    mesh = TriangleMesh(pts, [[0, 2, 1], [0, 3, 4], [3, 1, 4]], UTM33N)
    region = covered_region(mesh)
    assert region.is_valid and region.area == pytest.approx(8.0)
    assert topology(region) == (1, 0) and overlap_fraction(mesh) == 0.0


def test_density_fidelity_sees_density_following_nodes():
    rng = np.random.default_rng(1)
    dense = rng.normal(size=(8000, 2)) * 50 + 500
    sparse = rng.random((2000, 2)) * 1000
    mesh = TriangleMesh.from_points(np.concatenate([dense, sparse]), crs=UTM33N)
    following = mesh.points[rng.choice(mesh.n_vertices, 300, replace=False)]
    xs, ys = np.meshgrid(np.linspace(0, 1000, 18), np.linspace(0, 1000, 17))
    uniform = np.column_stack([xs.ravel(), ys.ravel()])
    follows = density_fidelity(mesh, following)
    ignores = density_fidelity(mesh, uniform)
    assert follows["density_spearman"] > 0.6
    assert follows["density_exponent"] == pytest.approx(1.0, abs=0.25)  # a density-proportional sample
    assert abs(ignores["density_exponent"]) < 0.25
    with pytest.raises(ParameterError, match="nodes_per_cell"):
        density_fidelity(mesh, following, nodes_per_cell=0)


def test_density_fidelity_is_the_plain_computations_to_the_bit(district_cases, city):
    mesh, simplified = district_cases["paper"]
    assert density_fidelity(mesh, simplified.points) == plain_density(mesh, simplified.points)
    nodes = city.points[::40]
    assert density_fidelity(city, nodes) == plain_density(city, nodes)
    # A thin diagonal strip: its bounding box holds far more cells than points, so the occupied
    # cells are sorted out rather than counted over the whole grid; the figures are the same.
    t = np.random.default_rng(2).random(3000)
    strip = TriangleMesh.from_points(np.column_stack([t * 1000, t * 1000 + (t * 7919 % 1)]), crs=UTM33N)
    nodes = strip.points[::5]
    assert density_fidelity(strip, nodes) == plain_density(strip, nodes)


def test_a_fold_of_the_paper_reconstruction_is_flagged():
    # A flat triangle whose third vertex's node lies on the far side of the other two.
    mesh = TriangleMesh(np.array([[0, 0], [10, 0], [5, 1]], float), [[0, 1, 2]], UTM33N)
    rec = reconstruct(mesh, [[0, 0], [10, 0], [5, -0.5]])
    assert rec.inverted.tolist() == [True]
    assert evaluate_meshes(mesh, rec.mesh, inverted=rec.inverted)["n_inverted"] == 1


def test_evaluate_reports_every_measure(city):
    result = simplify(city, 1000, random_state=0)
    report = evaluate(result)
    assert report == result.evaluate()
    assert report["n_nodes"] == 1000 and report["n_vertices"] == city.n_vertices
    assert report["quantization_rms_m"] == pytest.approx(np.sqrt(quantization_error(city.points, result.nodes)))
    assert 0.85 < report["area_iou"] <= 1.0
    assert report["components_original"] == report["components_simplified"] == 1
    assert report["density_spearman"] > 0.5
    assert report["n_inverted"] == int(result.inverted.sum())
    assert report["area_original_m2"] == pytest.approx(city.area)


def test_planar_reconstruction_is_valid_and_keeps_the_outline(city):
    paper = simplify(city, 1000, random_state=0)
    planar = reconstruct(city, paper.model.nodes_, method="planar")
    report = evaluate_meshes(city, planar.mesh, inverted=planar.inverted)
    assert report["overlap_fraction"] == 0.0 and report["n_inverted"] == 0 and report["n_degenerate"] == 0
    assert report["area_iou"] >= 0.95  # the target; vertex clustering alone loses the outline's rim
    assert report["area_iou"] > evaluate(paper)["area_iou"]
    # Boundary nodes sit on original boundary vertices; the others stay where training put them.
    outline = city.points[np.unique(boundary_edges(city.triangles))]
    moved = np.any(planar.mesh.points != paper.model.nodes_, axis=1)
    assert moved.any()
    on_outline = {tuple(p) for p in outline}
    assert all(tuple(p) in on_outline for p in planar.mesh.points[moved])
    # Every vertex is associated with its nearest node, at the node's final position.
    d_assoc = np.hypot(*(city.points - planar.mesh.points[planar.association]).T)
    assert quantization_error(city.points, planar.mesh.points) == pytest.approx((d_assoc**2).mean())


def test_planar_reconstruction_keeps_a_hole_open():
    annulus = grid_mesh(0, 0, 60, 60, hole=(20, 20, 40, 40))
    result = simplify(annulus, 200, random_state=0, reconstruction="planar")
    assert result.reconstruction == "planar"
    assert topology(covered_region(result.simplified)) == (1, 1)
    assert evaluate(result)["area_iou"] > 0.95


def test_planar_reconstruction_keeps_parts_apart_across_a_narrow_gap():
    # Two districts 12 m apart, narrower than the node spacing (about 25 m).
    pts = np.concatenate([grid_mesh(0, 0, 300, 300, step=5).points, grid_mesh(312, 0, 612, 300, step=5).points])
    mesh = TriangleMesh.from_points(pts, crs=UTM33N, max_edge=8)
    assert topology(covered_region(mesh)) == (2, 0)
    result = simplify(mesh, 300, random_state=0, reconstruction="planar")
    assert topology(covered_region(result.simplified)) == (2, 0)
    assert evaluate(result)["area_iou"] > 0.95


def test_planar_reconstruction_with_too_few_nodes_per_part_says_so(caplog):
    # Two separate squares, two nodes in one and one in the other: the only
    # triangle of the nodes would join the parts.
    pts = np.concatenate([grid_mesh(0, 0, 10, 10).points, grid_mesh(100, 0, 110, 10).points])
    mesh = TriangleMesh.from_points(pts, crs=UTM33N, max_edge=5)
    rec = reconstruct(mesh, [[2, 3], [8, 6], [105, 2]], method="planar")
    assert rec.mesh.n_triangles == 0 and rec.n_isolated == 3
    assert "kept no triangle" in caplog.text
    with pytest.raises(DataError, match="no triangles"):
        evaluate_meshes(mesh, rec.mesh)


def test_same_seed_same_planar_mesh(city):
    a = simplify(city, 300, random_state=4, reconstruction="planar")
    b = simplify(city, 300, random_state=4, reconstruction="planar")
    np.testing.assert_array_equal(a.simplified.points, b.simplified.points)
    np.testing.assert_array_equal(a.simplified.triangles, b.simplified.triangles)


def test_bad_input_is_refused(city):
    square = grid_mesh(0, 0, 10, 10)
    with pytest.raises(DataError, match="no triangles"):
        evaluate_meshes(square, TriangleMesh(square.points, np.empty((0, 3), int), UTM33N))
    with pytest.raises(CRSError, match="different CRSs"):
        evaluate_meshes(square, TriangleMesh(square.points, square.triangles, 32634))
    with pytest.raises(DataError, match="do not overlap"):
        evaluate_meshes(square, grid_mesh(100, 100, 110, 110))
    with pytest.raises(DataError, match="Simplification"):
        evaluate(square)
    flat = TriangleMesh(np.array([[0, 0], [1, 1], [2, 2], [5, 0]], float), [[0, 1, 2]], UTM33N)
    with pytest.raises(DataError, match="cover no area"):
        evaluate_meshes(flat, square)
    with pytest.raises(DataError, match="cover no area"):
        evaluate_meshes(square, flat)
    with pytest.raises(DataError, match="one flag per"):
        evaluate_meshes(square, square, inverted=[True])
    with pytest.raises(ParameterError, match="method must be one of paper, planar"):
        reconstruct(square, square.points[:5], method="fancy")
    with pytest.raises(ParameterError, match="reconstruction must be one of"):
        simplify(city, 10, reconstruction="fancy")
