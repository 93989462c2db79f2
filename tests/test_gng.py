"""GNG2D training: exact semantics, reproducibility, behaviour on known distributions, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import two_squares
from reference_gng import reference_fit

from urbangng import GNG2D, DataError, NotFittedError, ParameterError, UrbanGNGError

CASES = {
    "uniform-sample": dict(n_nodes=25, eps_winner=0.05, eps_neighbor=0.005, epoch_length=400, n_iter=3000),
    # Uniform initial positions over two far-apart clusters: nodes in the gap die
    # and are relocated at epoch ends.
    "uniform-init": dict(n_nodes=30, eps_winner=0.1, eps_neighbor=0.01, epoch_length=300, n_iter=2500,
                         init="uniform"),
    "decay": dict(n_nodes=20, eps_winner=0.2, eps_neighbor=0.02, epoch_length=1000, n_iter=4000,
                  final_step_ratio=0.05),
    # Start nodes drawn in proportion to the signal density (the default spreads them).
    "sample-init": dict(n_nodes=25, eps_winner=0.05, eps_neighbor=0.005, epoch_length=400, n_iter=3000,
                        init="sample"),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("weighted", [False, True])
def test_matches_plain_python_reference_bit_for_bit(case, weighted):
    params = dict(CASES[case])
    rng = np.random.default_rng(11)
    points = two_squares(600, 200) if case == "uniform-init" else rng.random((800, 2)) * 500.0
    weights = rng.gamma(2.0, size=len(points)) if weighted else None
    ratio = params.pop("final_step_ratio", 1.0)
    ref = reference_fit(points, weights, final_step_ratio=ratio, random_state=5, **params)
    schedule = "constant" if ratio == 1.0 else "exponential"
    ours = GNG2D(params.pop("n_nodes"), schedule=schedule, final_step_ratio=ratio, random_state=5,
                 **params).fit(points, sample_weight=weights)
    np.testing.assert_array_equal(ours.nodes_, ref["nodes"])
    np.testing.assert_array_equal(ours.local_counter_, ref["local_counter"])
    np.testing.assert_array_equal(ours.n_relocated_, ref["n_relocated"])
    np.testing.assert_array_equal(ours.history_, ref["history"])
    if case == "uniform-init":
        assert ours.n_relocated_[0] > 0  # the case really exercises relocation


def test_exact_ties_go_to_the_smaller_node_id():
    # Integer lattice: nodes start on lattice points and many signals are exactly
    # equidistant from several nodes, so any tie-breaking slip would show.
    xs, ys = np.meshgrid(np.arange(30.0), np.arange(30.0))
    points = np.column_stack([xs.ravel(), ys.ravel()])
    params = dict(n_nodes=40, eps_winner=0.5, eps_neighbor=0.25, epoch_length=500, n_iter=2000)
    ref = reference_fit(points, None, random_state=2, **params)
    ours = GNG2D(params.pop("n_nodes"), random_state=2, **params).fit(points)
    np.testing.assert_array_equal(ours.nodes_, ref["nodes"])


def test_same_seed_same_nodes_different_seed_different_nodes():
    points = np.random.default_rng(0).normal(size=(5000, 2)) * 100
    a = GNG2D(100, random_state=42).fit(points).nodes_
    b = GNG2D(100, random_state=42).fit(points).nodes_
    c = GNG2D(100, random_state=43).fit(points).nodes_
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_progress_bar_does_not_change_the_result(capsys):
    points = np.random.default_rng(0).random((3000, 2))
    quiet = GNG2D(50, random_state=1, n_iter=70_000).fit(points).nodes_
    shown = GNG2D(50, random_state=1, n_iter=70_000, progress=True).fit(points).nodes_
    assert np.array_equal(quiet, shown)


def test_two_clusters_get_nodes_in_proportion_and_none_in_the_gap():
    # Equal point density, 4x the points (and area) in one square: an optimal
    # quantizer puts 4x the nodes there.
    points = two_squares(4000, 1000)
    gng = GNG2D(50, random_state=0).fit(points)
    big = (gng.nodes_[:, 0] <= 200.0).sum()
    small = (gng.nodes_[:, 0] >= 1200.0).sum()
    assert big + small == 50, "no node may stay in the empty gap"
    assert 37 <= big <= 43


def test_uniform_init_recovers_from_nodes_in_the_gap():
    points = two_squares(4000, 1000)
    gng = GNG2D(50, init="uniform", random_state=0).fit(points)
    assert gng.n_relocated_[0] > 0
    in_gap = (gng.nodes_[:, 0] > 210.0) & (gng.nodes_[:, 0] < 1190.0)
    assert not in_gap.any()


def test_weights_pull_nodes_where_the_weight_is():
    rng = np.random.default_rng(1)
    points = rng.random((6000, 2)) * [2000.0, 1000.0]
    weights = np.where(points[:, 0] < 1000.0, 9.0, 1.0)
    gng = GNG2D(100, random_state=0).fit(points, sample_weight=weights)
    left = (gng.nodes_[:, 0] < 1000.0).sum()
    # Node density follows weight density to the power 1/2 in the plane: 3:1.
    assert left >= 65


@pytest.mark.parametrize("init", ["spread", "sample"])
def test_training_lowers_the_quantization_error(init):
    points = np.random.default_rng(2).normal(size=(20_000, 2)) * [300.0, 100.0]
    gng = GNG2D(200, random_state=0, init=init).fit(points)
    assert gng.history_[-1] < gng.history_[0]
    start = GNG2D(200, random_state=0, n_iter=1, init=init).fit(points)
    assert gng.quantization_error(points) < 0.6 * start.quantization_error(points)


def test_spread_start_ends_with_less_error_than_a_density_sample():
    # Dense core, sparse outskirts: a density-proportional start puts too many
    # nodes in the core, and local training does not move them out.
    rng = np.random.default_rng(5)
    points = np.concatenate([rng.normal(size=(15_000, 2)) * 50, rng.random((5_000, 2)) * 2000 - 1000])
    qe = {init: GNG2D(300, random_state=1, init=init).fit(points).quantization_error(points)
          for init in ("spread", "sample")}
    assert qe["spread"] < 0.85 * qe["sample"]


def test_fitted_attributes_and_budget_units():
    points = np.random.default_rng(3).random((2000, 2))
    gng = GNG2D(20, n_iter=5000, epoch_length=1000, random_state=0).fit(points)
    assert gng.nodes_.shape == (20, 2)
    assert gng.n_iter_ == 5000 and gng.epoch_length_ == 1000 and gng.n_epochs_ == 5
    assert gng.history_.shape == (5,)
    assert gng.n_relocated_.shape == (4,)  # no relocation after the last epoch
    assert gng.local_counter_.sum() == 1000  # wins of the last epoch only
    assert gng.n_dead_ == int((gng.local_counter_ == 0).sum())
    defaults = GNG2D(20, random_state=0).fit(points)
    assert defaults.n_iter_ == 60_000 and defaults.epoch_length_ == 2000


def test_predict_is_the_nearest_node():
    points = np.random.default_rng(4).random((3000, 2)) * 100
    gng = GNG2D(30, random_state=0).fit(points)
    query = np.random.default_rng(5).random((500, 2)) * 100
    d = ((query[:, None, :] - gng.nodes_[None, :, :]) ** 2).sum(axis=2)
    assert np.array_equal(gng.predict(query), d.argmin(axis=1))


def test_matches_reference_with_many_nodes_on_clustered_points():
    # Enough nodes and signals for the search grid to be rebuilt and refiled many
    # times over a strongly clustered city: the result must still be exact.
    rng = np.random.default_rng(6)
    centres = rng.random((15, 2)) * 10_000
    spread = rng.uniform(20, 600, 15)
    k = rng.integers(0, 15, 20_000)
    points = centres[k] + rng.normal(size=(20_000, 2)) * spread[k, None]
    params = dict(n_nodes=1500, eps_winner=0.05, eps_neighbor=0.005, epoch_length=6000, n_iter=15_000)
    ref = reference_fit(points, None, random_state=9, **params)
    ours = GNG2D(params.pop("n_nodes"), random_state=9, **params).fit(points)
    assert ours.n_grid_refills_ > 0
    np.testing.assert_array_equal(ours.nodes_, ref["nodes"])


@pytest.mark.parametrize(
    ("params", "match"),
    [
        (dict(n_nodes=2), "n_nodes must be an integer >= 3"),
        (dict(n_nodes=3.5), "n_nodes must be an integer"),
        (dict(n_nodes=True), "n_nodes must be an integer"),
        (dict(n_nodes=10, eps_winner=0.0), "eps_winner must be a number in \\(0, 1\\]"),
        (dict(n_nodes=10, eps_winner=1.5), "eps_winner"),
        (dict(n_nodes=10, eps_neighbor=-0.1), "eps_neighbor"),
        (dict(n_nodes=10, eps_winner=0.01, eps_neighbor=0.1), "must not exceed eps_winner"),
        (dict(n_nodes=10, n_iter=0), "n_iter must be a positive integer"),
        (dict(n_nodes=10, epoch_length=-5), "epoch_length must be a positive integer"),
        (dict(n_nodes=10, init="grid"), "init must be 'sample', 'spread' or 'uniform'"),
        (dict(n_nodes=10, schedule="linear"), "schedule must be"),
        (dict(n_nodes=10, final_step_ratio=0.0), "final_step_ratio"),
        (dict(n_nodes=10, n_iter=10**12, epoch_length=1), "more than 1,000,000"),
        (dict(n_nodes=10, n_iter=2**64), "up to 2\\*\\*62"),
        (dict(n_nodes=10, random_state=-1), "random_state must be a non-negative integer"),
        (dict(n_nodes=2**26), "n_nodes must be at most"),
    ],
)
def test_bad_parameters_are_named(params, match):
    points = np.random.default_rng(0).random((100, 2))
    with pytest.raises(ParameterError, match=match):
        GNG2D(**params).fit(points)


def test_too_many_nodes_for_the_distinct_points():
    points = np.repeat(np.random.default_rng(0).random((10, 2)), 5, axis=0)  # 50 points, 10 distinct
    with pytest.raises(ParameterError, match=r"smaller than the number of distinct points \(10\), got 10"):
        GNG2D(10).fit(points)
    GNG2D(9, n_iter=100).fit(points)


def test_too_few_positive_weights():
    points = np.random.default_rng(0).random((100, 2))
    weights = np.zeros(100)
    weights[:5] = 1.0
    with pytest.raises(ParameterError, match="positive weight"):
        GNG2D(5).fit(points, sample_weight=weights)


@pytest.mark.parametrize(
    ("points", "weights", "match"),
    [
        (np.array([[0.0, 0.0], [1.0, np.nan], [2.0, 1.0], [3.0, 3.0]]), None, "NaN or infinite"),
        (np.array([[0.0, 0.0], [1.0, np.inf], [2.0, 1.0], [3.0, 3.0]]), None, "NaN or infinite"),
        (np.zeros((4, 3)), None, "shape \\(N, 2\\)"),
        (np.zeros((2, 2)), None, "at least 3 points"),
        (np.random.default_rng(0).random((50, 2)), -np.ones(50), "non-negative"),
        (np.random.default_rng(0).random((50, 2)), np.zeros(50), "all weights are zero"),
        (np.random.default_rng(0).random((50, 2)), np.ones(49), "one value per point"),
        (np.random.default_rng(0).random((50, 2)), np.r_[np.ones(49), np.nan], "NaN or infinite"),
    ],
)
def test_bad_data_is_refused(points, weights, match):
    with pytest.raises(DataError, match=match):
        GNG2D(3).fit(points, sample_weight=weights)


def test_errors_are_one_family():
    assert issubclass(ParameterError, UrbanGNGError) and issubclass(DataError, ValueError)


@pytest.mark.parametrize("method", ["predict", "quantization_error"])
def test_methods_that_need_nodes_refuse_before_fit(method):
    with pytest.raises(NotFittedError, match=f"not fitted yet: call fit\\(X\\) before {method}"):
        getattr(GNG2D(3), method)(np.zeros((3, 2)))
