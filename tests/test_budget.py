"""GNG2D's budget by convergence (``n_iter="auto"``): where it stops, that it is a fixed run cut short, its faces."""

from __future__ import annotations

import re
import subprocess
import sys

import geopandas as gpd
import numpy as np
import pytest

from urbangng import GNG2D, ParameterError, TriangleMesh, simplify
from urbangng.gng import _budget
from urbangng.gng._budget import CEILING_PER_NODE, FLOOR_PER_NODE, ConvergenceWatch


def _clustered(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0, 5000, (12, 2))
    k = rng.integers(0, 12, n)
    return centres[k] + rng.normal(size=(n, 2)) * rng.uniform(40, 400, 12)[k, None]


POINTS = _clustered(20_000)


@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("n_jobs", [1, 2])
def test_an_auto_run_is_the_fixed_run_of_the_signals_it_trained(weighted, n_jobs):
    w = np.random.default_rng(1).gamma(2.0, size=len(POINTS)) if weighted else None
    auto = GNG2D(200, random_state=4, n_iter="auto", lloyd_iter=3, n_jobs=n_jobs).fit(POINTS, sample_weight=w)
    fixed = GNG2D(200, random_state=4, n_iter=auto.n_iter_, lloyd_iter=3, n_jobs=n_jobs).fit(POINTS, sample_weight=w)
    np.testing.assert_array_equal(auto.nodes_, fixed.nodes_)
    np.testing.assert_array_equal(auto.local_counter_, fixed.local_counter_)
    np.testing.assert_array_equal(auto.n_relocated_, fixed.n_relocated_)
    np.testing.assert_array_equal(auto.history_, fixed.history_)
    assert auto.n_grid_refills_ == fixed.n_grid_refills_


def test_auto_stops_at_an_epoch_end_between_its_floor_and_its_ceiling():
    m = 200
    model = GNG2D(m, random_state=0, n_iter="auto", lloyd_iter=5).fit(POINTS)
    assert FLOOR_PER_NODE * m <= model.n_iter_ <= CEILING_PER_NODE * m
    assert model.n_iter_ % model.epoch_length_ == 0
    assert model.n_epochs_ == model.n_iter_ // model.epoch_length_ == len(model.history_)
    # Measured from WINDOW epochs before the floor on, once per epoch.
    first = FLOOR_PER_NODE * m // model.epoch_length_ - _budget.WINDOW  # the epoch count of the first measure
    assert len(model.sample_error_) == model.n_epochs_ - first + 1
    assert len(model.n_relocated_) == model.n_epochs_ - 1
    assert model.converged_ == (model.n_iter_ < CEILING_PER_NODE * m)
    # The stop read the sample's error: the last epoch improved on the one WINDOW before it by less than TOLERANCE,
    # or the ceiling was reached.
    e = model.sample_error_
    if model.converged_:
        assert e[-1 - _budget.WINDOW] - e[-1] < _budget.TOLERANCE * e[-1 - _budget.WINDOW]


def test_auto_without_a_polish_or_under_a_decay_is_the_fixed_default():
    for params in ({"lloyd_iter": 0}, {"lloyd_iter": 2, "schedule": "exponential"}):
        auto = GNG2D(100, random_state=2, n_iter="auto", **params).fit(POINTS)
        fixed = GNG2D(100, random_state=2, **params).fit(POINTS)
        np.testing.assert_array_equal(auto.nodes_, fixed.nodes_)
        assert auto.n_iter_ == fixed.n_iter_ == CEILING_PER_NODE * 100
        assert len(auto.sample_error_) == 0 and not auto.converged_


def test_auto_keeps_the_error_of_the_fixed_default_with_the_polish():
    # The measured promise (docs/parameters.md): within about half a percent of the fixed default after the polish.
    auto = GNG2D(300, random_state=0, n_iter="auto", lloyd_iter=5).fit(POINTS)
    fixed = GNG2D(300, random_state=0, lloyd_iter=5).fit(POINTS)
    assert auto.quantization_error(POINTS) <= 1.01 * fixed.quantization_error(POINTS)


def test_the_rule_stops_once_the_error_stops_falling_and_not_before_the_floor():
    rng = np.random.default_rng(0)
    points = rng.random((5000, 2)) * 100
    nodes = rng.random((50, 2)) * 100
    watch = ConvergenceWatch(points, None, floor=10, rng=np.random.default_rng(1))
    # Falling by a tenth each epoch: never settled, before the floor or after it.
    centre = points.mean(axis=0)
    spread = [centre + (nodes - centre) * (1.0 + 0.1 * (20 - k)) for k in range(12)]
    assert not any(watch.settled(n, signals=5 * k) for k, n in enumerate(spread))
    # Flat: settled once WINDOW flat epochs follow, not before the floor.
    flat = ConvergenceWatch(points, None, floor=10, rng=np.random.default_rng(1))
    said = [flat.settled(nodes, signals=k) for k in range(1, 16)]
    assert said.index(True) == 9  # signals 10: the floor, with more than WINDOW errors recorded
    # Measured only from WINDOW epochs before the floor on.
    late = ConvergenceWatch(points, None, floor=100, rng=np.random.default_rng(1), epoch_length=10)
    assert not any(late.settled(nodes, signals=10 * k) for k in range(1, 6)) and late.errors == []
    assert [late.settled(nodes, signals=10 * k) for k in range(6, 11)] == [False] * 4 + [True]
    # The sample is fixed: the same nodes give the same error every epoch.
    assert len(set(flat.errors)) == 1


def test_a_weighted_sample_follows_the_weights():
    points = np.array([[0.0, 0.0]] * 10 + [[100.0, 0.0]] * 10)
    weights = np.r_[np.zeros(10), np.ones(10)]
    watch = ConvergenceWatch(points, weights, floor=0, rng=np.random.default_rng(0))
    assert (watch.sample[:, 0] == 100.0).all()


def test_a_bad_budget_word_is_named():
    with pytest.raises(ParameterError, match="n_iter.*'auto'"):
        GNG2D(10, n_iter="often").fit(POINTS)


def test_simplify_trains_by_convergence_unless_told_a_number():
    mesh = TriangleMesh.from_points(POINTS[:5000], crs=32633)
    polished = simplify(mesh, 60, random_state=0, lloyd_iter=3)
    same = GNG2D(60, random_state=0, n_iter="auto", lloyd_iter=3).fit(mesh.points)
    np.testing.assert_array_equal(polished.nodes, same.nodes_)
    fixed = simplify(mesh, 60, random_state=0, lloyd_iter=3, n_iter=6000)
    assert fixed.model.n_iter_ == 6000 and len(fixed.model.sample_error_) == 0


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "urbangng.faces.cli", *args], capture_output=True, text=True)


def test_the_command_line_takes_auto_or_a_number_and_refuses_a_word(tmp_path):
    src = tmp_path / "points.gpkg"
    gpd.GeoDataFrame(geometry=gpd.points_from_xy(*POINTS[:3000].T), crs=32633).to_file(src)
    ok = _cli("simplify", str(src), "-n", "40", "--n-iter", "auto", "--seed", "0", "-o", str(tmp_path / "a.gpkg"))
    assert ok.returncode == 0, ok.stderr
    # The command line's default polishes the nodes, so auto stops between its floor and its ceiling.
    signals = int(re.search(r"training:\s+([\d,]+) signals", ok.stdout).group(1).replace(",", ""))
    assert FLOOR_PER_NODE * 40 <= signals <= CEILING_PER_NODE * 40 and "Lloyd iterations after it" in ok.stdout
    assert ("stopped once the nodes had settled" in ok.stdout) == (signals < CEILING_PER_NODE * 40)
    bad = _cli("simplify", str(src), "-n", "40", "--n-iter", "lots", "-o", str(tmp_path / "b.gpkg"))
    assert bad.returncode != 0
    assert bad.stderr.count("\n") == 1 and "lots" in bad.stderr and "auto" in bad.stderr
