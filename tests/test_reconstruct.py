"""Reconstruction invariants (property-based) and the isolated-node step."""

from __future__ import annotations

import numpy as np
import shapely
from conftest import UTM33N
from hypothesis import given, settings
from hypothesis import strategies as st

from urbangng import TriangleMesh, reconstruct
from urbangng.mesh.triangles import boundary_edges
from urbangng.metrics import covered_region, overlap_fraction


@st.composite
def mesh_and_nodes(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(10, 400))
    rng = np.random.default_rng(seed)
    layout = draw(st.sampled_from(["uniform", "clusters", "lattice"]))
    if layout == "uniform":
        pts = rng.random((n, 2)) * 1000
    elif layout == "clusters":
        centres = rng.random((3, 2)) * 1000
        pts = centres[rng.integers(0, 3, n)] + rng.normal(size=(n, 2)) * 30
    else:
        side = max(4, int(np.sqrt(n)))
        xs, ys = np.meshgrid(np.arange(side), np.arange(side))
        pts = np.column_stack([xs.ravel(), ys.ravel()]) * 10.0
    mesh = TriangleMesh.from_points(pts, crs=UTM33N)
    m = draw(st.integers(3, max(3, mesh.n_vertices - 1)))
    # Nodes anywhere in the box: some may own no vertex at all.
    where = draw(st.sampled_from(["vertices", "anywhere"]))
    if where == "vertices":
        nodes = mesh.points[rng.choice(mesh.n_vertices, m, replace=False)] + rng.normal(size=(m, 2))
    else:
        lo, hi = mesh.points.min(axis=0), mesh.points.max(axis=0)
        nodes = lo + rng.random((m, 2)) * (hi - lo)
    return mesh, nodes


@settings(max_examples=150, deadline=None)
@given(mesh_and_nodes())
def test_reconstruction_invariants(case):
    mesh, nodes = case
    rec = reconstruct(mesh, nodes)
    tri = rec.mesh.triangles
    m = len(nodes)
    # Three distinct valid node ids per triangle.
    assert tri.min() >= 0 and tri.max() < m
    assert (tri[:, 0] != tri[:, 1]).all() and (tri[:, 1] != tri[:, 2]).all() and (tri[:, 0] != tri[:, 2]).all()
    # No triangle twice.
    assert len(np.unique(np.sort(tri, axis=1), axis=0)) == len(tri)
    # Every node in some triangle.
    assert np.isin(np.arange(m), tri).all()
    # The association is the true nearest node (ties may pick either).
    d = ((mesh.points[:, None, :] - nodes[None, :, :]) ** 2).sum(axis=2)
    chosen = d[np.arange(mesh.n_vertices), rec.association]
    np.testing.assert_array_equal(chosen, d.min(axis=1))
    # Weights are conserved: every vertex counts once.
    assert rec.mesh.weights.sum() == mesh.n_vertices


@settings(max_examples=100, deadline=None)
@given(mesh_and_nodes())
def test_planar_reconstruction_invariants(case):
    mesh, nodes = case
    rec = reconstruct(mesh, nodes, method="planar")
    assert rec.method == "planar" and not rec.inverted.any()
    if rec.mesh.n_triangles:
        assert overlap_fraction(rec.mesh) == 0.0
    # Every triangle's centroid lies in the region the original covers.
    region = covered_region(mesh)
    c = rec.mesh.points[rec.mesh.triangles].mean(axis=1)
    assert shapely.contains_xy(region, c[:, 0], c[:, 1]).all()
    # Nodes that moved went onto original vertices of the outline.
    moved = np.any(rec.mesh.points != nodes, axis=1)
    outline = {tuple(p) for p in mesh.points[np.unique(boundary_edges(mesh.triangles))]}
    assert all(tuple(p) in outline for p in rec.mesh.points[moved])
    # Association: nearest node at its final position; isolated = in no triangle.
    d = ((mesh.points[:, None, :] - rec.mesh.points[None, :, :]) ** 2).sum(axis=2)
    np.testing.assert_array_equal(d[np.arange(mesh.n_vertices), rec.association], d.min(axis=1))
    assert rec.n_isolated == len(nodes) - len(np.unique(rec.mesh.triangles))


def test_paper_rule_keeps_each_distinct_triple_once():
    # A 3x3 lattice mesh whose left and right columns map to two nodes and the
    # middle column to a third: many original triangles, one simplified triangle.
    xs, ys = np.meshgrid([0.0, 10.0, 20.0], [0.0, 10.0, 20.0])
    mesh = TriangleMesh.from_points(np.column_stack([xs.ravel(), ys.ravel()]), crs=UTM33N)
    nodes = np.array([[0.0, 10.0], [10.0, 10.0], [20.0, 10.0]])
    rec = reconstruct(mesh, nodes)
    # Original triangles span at most two adjacent columns: none has three
    # distinct nodes, so all three nodes are isolated and step 4 joins them.
    assert rec.n_isolated == 3
    assert rec.mesh.n_triangles == 1
    np.testing.assert_array_equal(np.sort(rec.mesh.triangles[0]), [0, 1, 2])


def test_isolated_node_without_vertices_is_joined_to_its_nearest_nodes():
    rng = np.random.default_rng(0)
    pts = rng.random((400, 2)) * 100
    mesh = TriangleMesh.from_points(pts, crs=UTM33N)
    nodes = np.array([[25, 25], [75, 25], [25, 75], [75, 75], [50, 50], [300, 280.0]])
    rec = reconstruct(mesh, nodes)
    # The far node owns no vertex: it is joined with its two nearest nodes
    # (off the diagonal, so that they are not collinear with it).
    far = rec.mesh.triangles[(rec.mesh.triangles == 5).any(axis=1)]
    assert len(far) == 1
    assert set(far[0]) == {5, 3, 4}
    assert rec.n_isolated == 1


def test_isolated_node_joins_make_no_degenerate_triangle():
    # Two nodes on the same spot: one owns every vertex near it, its twin none.
    # A twin joined to itself-in-all-but-id would make a zero-area triangle.
    rng = np.random.default_rng(1)
    mesh = TriangleMesh.from_points(rng.random((500, 2)) * 100, crs=UTM33N)
    nodes = np.array([[20, 20], [80, 20], [20, 80], [80, 80], [50, 50], [50, 50.0]])
    rec = reconstruct(mesh, nodes)
    assert rec.n_isolated == 1
    assert (rec.mesh.triangle_areas > 0).all()
    # Nodes along a straight street: the isolated end must not be joined in a
    # line. (The paper's steps 2-3 may still keep collinear triples of mapped
    # triangles; only the triangle step 4 adds is at stake here.)
    nodes = np.array([[10, 10], [30, 10], [50, 10], [70, 10], [90, 10], [50, 90], [200, 10.0]])
    rec = reconstruct(mesh, nodes)
    joined = (rec.mesh.triangles == 6).any(axis=1)
    assert joined.sum() == 1 and rec.mesh.triangle_areas[joined][0] > 0
