"""simplify(): the pipeline's one call, its result object and its reproducibility."""

from __future__ import annotations

import numpy as np
import pytest

from urbangng import DataError, ParameterError, Simplification, TriangleMesh, simplify


def test_result_holds_everything_a_planner_needs(uniform_mesh):
    res = simplify(uniform_mesh, 80, random_state=3)
    assert isinstance(res, Simplification)
    assert res.nodes.shape == (80, 2)
    assert res.simplified.crs == uniform_mesh.crs
    assert res.association.shape == (uniform_mesh.n_vertices,)
    stats = res.node_stats
    assert list(stats.columns) == ["n_vertices", "weight", "local_counter"]
    assert stats["n_vertices"].sum() == uniform_mesh.n_vertices
    assert (stats["weight"] == stats["n_vertices"]).all()  # unweighted: weight counts vertices
    assert set(res.to_gdfs()) == {"nodes", "edges", "triangles"}
    # Nodes are cluster centres, so the simplified outline runs about half a node
    # spacing (~55 m here) inside the original one: ~20% less area, no more.
    assert 0.7 * uniform_mesh.region().area < res.simplified.region().area < uniform_mesh.region().area


def test_weighted_mesh_node_weights_add_up():
    rng = np.random.default_rng(0)
    pts = rng.random((3000, 2)) * 1000
    w = rng.gamma(2.0, size=3000)
    mesh = TriangleMesh.from_points(pts, crs=32633, weights=w)
    res = simplify(mesh, 50, random_state=0)
    assert res.node_stats["weight"].sum() == pytest.approx(w.sum())
    assert res.simplified.weights.sum() == pytest.approx(w.sum())


def test_same_seed_bit_identical_layers(uniform_mesh):
    a = simplify(uniform_mesh, 40, random_state=9).to_gdfs()
    b = simplify(uniform_mesh, 40, random_state=9).to_gdfs()
    for name in a:
        assert a[name].geometry.geom_equals_exact(b[name].geometry, tolerance=0).all()
        assert a[name].drop(columns="geometry").equals(b[name].drop(columns="geometry"))


def test_bad_input(uniform_mesh):
    with pytest.raises(DataError, match="needs a TriangleMesh"):
        simplify(np.zeros((10, 2)), 5)
    with pytest.raises(ParameterError, match="n_nodes must be smaller"):
        simplify(uniform_mesh, uniform_mesh.n_vertices)
    with pytest.raises(ParameterError, match="unknown GNG2D parameter 'eps'"):
        simplify(uniform_mesh, 10, eps=0.1)
