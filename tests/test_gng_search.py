"""GNG2D's search grid and training modes.

The exact three-nearest search, training bit-identical to the plain reference
and to the previous kernel, and the batch-synchronous mode of ``n_jobs > 1``.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from reference_gng import reference_fit

from urbangng import GNG2D, ParameterError
from urbangng._support.points import has_more_distinct
from urbangng.gng import _grid, _kernels, training


def clustered(n: int, seed: int) -> np.ndarray:
    """A small clustered 'city': 12 Gaussian districts of 20-400 m spread over 5 km."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0, 5000, (12, 2))
    k = rng.integers(0, 12, n)
    return centres[k] + rng.normal(size=(n, 2)) * rng.uniform(20, 400, 12)[k, None]


def brute_three(queries: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """The three nearest nodes of each query by distance, ties to the smaller id."""
    out = np.empty((len(queries), 3), np.int64)
    ids = np.arange(len(nodes))
    for q, (x, y) in enumerate(queries):
        dx = nodes[:, 0] - x
        dy = nodes[:, 1] - y
        out[q] = np.lexsort((ids, dx * dx + dy * dy))[:3]
    return out


def filed_grid(points: np.ndarray, nodes: np.ndarray) -> tuple:
    """The training's own grid, chosen for ``nodes`` and filed with them."""
    grid = _grid.SearchGrid(points, np.empty(0), np.empty(0, np.int64))
    grid.rebuild(nodes)
    return grid.tuple


@pytest.mark.parametrize("m", [3, 40, 2500])
def test_search_is_the_brute_force_top_three_with_duplicates_and_queries_on_nodes(m):
    rng = np.random.default_rng(m)
    points = clustered(20_000, seed=m)
    nodes = points[rng.choice(len(points), m, replace=False)].copy()
    # Duplicated nodes (exact ties in distance) and queries exactly on a node,
    # on a duplicated node, on cell corners, and outside the points' bounding box.
    nodes[m // 2] = nodes[0]
    nodes[-1] = nodes[0]
    grid = filed_grid(points, nodes)
    x0, y0, inv_cell = grid[0], grid[1], grid[2]
    corners = np.column_stack([x0 + rng.integers(0, grid[3], 50) / inv_cell,
                               y0 + rng.integers(0, grid[4], 50) / inv_cell])
    queries = np.concatenate([
        points[rng.integers(0, len(points), 3000)],
        nodes[rng.integers(0, m, 200)],
        nodes[[0, 0, m // 2, -1]],
        corners,
        np.array([[-1e5, -1e5], [1e5, 1e5], [x0, y0]]),
    ])
    np.testing.assert_array_equal(_grid.nearest_three_many(queries, grid), brute_three(queries, nodes))


def test_search_on_a_lattice_where_every_query_has_ties():
    xs, ys = np.meshgrid(np.arange(40.0), np.arange(40.0))
    points = np.column_stack([xs.ravel(), ys.ravel()])
    nodes = points[::7].copy()
    queries = np.concatenate([points, points + 0.5])
    grid = filed_grid(points, nodes)
    np.testing.assert_array_equal(_grid.nearest_three_many(queries, grid), brute_three(queries, nodes))


def test_refiling_one_node_keeps_every_cell_sorted():
    # Carry nodes across many cells, up and down, and check the grid's invariants.
    rng = np.random.default_rng(1)
    points = rng.random((5000, 2)) * 1000
    nodes = points[:300].copy()
    grid = filed_grid(points, nodes)
    x0, y0, inv_cell, gx, gy, skin, start, pos, ids, slot, cell_i, cell_j, hint = grid
    for k in rng.integers(0, 300, 400):
        pos[slot[k]] = rng.random(2) * 1000
        _grid.refile(k, x0, y0, inv_cell, gx, gy, start, pos, ids, slot, cell_i, cell_j)
    assert np.array_equal(ids[slot], np.arange(300))
    assert np.array_equal(np.sort(ids), np.arange(300))
    cells = np.repeat(np.arange(gx * gy), np.diff(start))
    ci = np.clip(((pos[:, 0] - x0) * inv_cell).astype(int), 0, gx - 1)
    cj = np.clip(((pos[:, 1] - y0) * inv_cell).astype(int), 0, gy - 1)
    assert np.array_equal(cells, cj * gx + ci)
    queries = points[rng.integers(0, 5000, 500)]
    moved = np.empty((300, 2))
    _grid.nodes_from_grid(moved, pos, slot)
    np.testing.assert_array_equal(_grid.nearest_three_many(queries, grid), brute_three(queries, moved))


@pytest.mark.parametrize("weighted", [False, True])
def test_a_grid_chosen_by_time_gives_the_nodes_of_a_grid_chosen_by_count(monkeypatch, weighted):
    # Large node counts have their search grid timed on the running CPU; the grid sets only the speed.
    rng = np.random.default_rng(9)
    points = clustered(20_000, seed=9)
    weights = rng.gamma(2.0, size=len(points)) if weighted else None
    params = dict(n_iter=60_000, epoch_length=15_000, random_state=5)
    by_count = GNG2D(300, **params).fit(points, sample_weight=weights)
    monkeypatch.setattr(_grid, "_CACHE_CELLS", 0)  # every rebuild times its candidates
    by_time = GNG2D(300, **params).fit(points, sample_weight=weights)
    # And with whatever the clock says: here a different candidate wins each time.
    timed = []
    monkeypatch.setattr(_grid.SearchGrid, "_seconds", lambda self, grid: timed.append(grid) or len(timed) % 3)
    by_any = GNG2D(300, **params).fit(points, sample_weight=weights)
    assert len(timed) >= 5 * 3  # five candidates at each of at least three builds
    for other in (by_time, by_any):
        np.testing.assert_array_equal(other.nodes_, by_count.nodes_)
        np.testing.assert_array_equal(other.history_, by_count.history_)
        np.testing.assert_array_equal(other.n_relocated_, by_count.n_relocated_)


@pytest.mark.parametrize("weighted", [False, True])
def test_spread_start_on_a_subsample_matches_the_reference(weighted):
    # More than 32 points per node: the spread start measures the density on a
    # uniform subsample of them.
    rng = np.random.default_rng(4)
    points = clustered(3000, seed=4)
    weights = rng.gamma(2.0, size=len(points)) * (rng.random(len(points)) > 0.2) if weighted else None
    params = dict(n_nodes=30, eps_winner=0.1, eps_neighbor=0.001, epoch_length=900, n_iter=4000)
    ref = reference_fit(points, weights, random_state=8, **params)
    ours = GNG2D(params.pop("n_nodes"), random_state=8, **params).fit(points, sample_weight=weights)
    np.testing.assert_array_equal(ours.nodes_, ref["nodes"])
    np.testing.assert_array_equal(ours.history_, ref["history"])


@pytest.mark.slow
def test_matches_reference_at_one_hundred_thousand_nodes():
    # A short run (two epochs; most nodes die and are relocated at the first end,
    # which sorts the whole grid) on a large grid: the search at this size is exact.
    points = clustered(120_000, seed=2)
    params = dict(n_nodes=100_000, eps_winner=0.1, eps_neighbor=0.01, epoch_length=600, n_iter=1200,
                  init="sample")
    ref = reference_fit(points, None, random_state=1, **params)
    ours = GNG2D(params.pop("n_nodes"), random_state=1, **params).fit(points)
    np.testing.assert_array_equal(ours.nodes_, ref["nodes"])
    np.testing.assert_array_equal(ours.n_relocated_, ref["n_relocated"])
    np.testing.assert_array_equal(ours.history_, ref["history"])


#: SHA-256 (first 16 hex digits) of nodes_ and history_ as the kernel before the
#: single-node refiling gave them: the rewrite changed speed, not one bit.
PREVIOUS_KERNEL = {
    "sample": ("cda7d44d1848a15e", "b80eb215cd9a4a6a", dict(n_nodes=500, n_iter=300_000, init="sample")),
    "sample-weighted": ("5dccf10ec3ccee44", "daa285843bfab7cb",
                        dict(n_nodes=500, n_iter=300_000, init="sample", weighted=True)),
    "uniform-decay": ("5aeeccb4c83402f3", "b2422c35c8fa7693",
                      dict(n_nodes=300, n_iter=200_000, init="uniform", schedule="exponential",
                           epoch_length=20_000)),
    "many-nodes": ("9e6ca2a686c6f0af", "3431445bcfcb21dd",
                   dict(n_nodes=4000, n_iter=400_000, init="sample", epoch_length=50_000)),
}


@pytest.mark.parametrize("case", sorted(PREVIOUS_KERNEL))
def test_nodes_are_bit_identical_to_the_previous_kernel(case):
    nodes_hash, history_hash, params = PREVIOUS_KERNEL[case]
    rng = np.random.default_rng(7)
    centres = rng.uniform(0, 5000, (12, 2))
    k = rng.integers(0, 12, 20_000)
    points = centres[k] + rng.normal(size=(20_000, 2)) * rng.uniform(20, 400, 12)[k, None]
    weights = rng.gamma(1.5, size=len(points))
    params = dict(params)
    weighted = params.pop("weighted", False)
    gng = GNG2D(params.pop("n_nodes"), random_state=3, **params).fit(
        points, sample_weight=weights if weighted else None)
    assert hashlib.sha256(gng.nodes_.tobytes()).hexdigest()[:16] == nodes_hash
    assert hashlib.sha256(gng.history_.tobytes()).hexdigest()[:16] == history_hash


def test_batched_mode_is_the_same_for_any_thread_count(monkeypatch):
    points = clustered(20_000, seed=5)
    params = dict(n_iter=30_000, epoch_length=10_000, random_state=2, init="sample")
    two = GNG2D(200, n_jobs=2, **params).fit(points)
    monkeypatch.setattr(training, "threads_for", lambda n_jobs: 1)  # the batched mode on one thread
    one = GNG2D(200, n_jobs=2, **params).fit(points)
    np.testing.assert_array_equal(one.nodes_, two.nodes_)
    np.testing.assert_array_equal(one.history_, two.history_)
    assert one.n_relocated_.shape == (2,)
    every = GNG2D(200, n_jobs=-1, **params).fit(points)
    np.testing.assert_array_equal(every.nodes_, two.nodes_)


def test_batched_mode_is_not_serial_but_as_good():
    points = clustered(20_000, seed=6)
    serial = GNG2D(200, n_iter=200_000, random_state=0).fit(points)
    batched = GNG2D(200, n_iter=200_000, random_state=0, n_jobs=2).fit(points)
    assert not np.array_equal(serial.nodes_, batched.nodes_)
    qe_serial = serial.quantization_error(points)
    assert abs(batched.quantization_error(points) - qe_serial) < 0.02 * qe_serial
    assert batched.n_iter_ == serial.n_iter_ and batched.history_.shape == serial.history_.shape


@pytest.mark.parametrize("n_jobs", [0, -2, 1.5, "2", True])
def test_bad_n_jobs_is_named(n_jobs):
    with pytest.raises(ParameterError, match="n_jobs must be"):
        GNG2D(5, n_jobs=n_jobs).fit(np.random.default_rng(0).random((100, 2)))


def test_the_progress_bar_starts_after_the_kernel_is_compiled(monkeypatch):
    calls = []
    serial = _kernels.train_segment

    def counting(*args):
        calls.append(args[8] - args[7])  # signals in the segment
        return serial(*args)

    monkeypatch.setattr(_kernels, "train_segment", counting)
    seen_at_bar = []
    monkeypatch.setattr(training, "progress_bar", lambda total, enabled: seen_at_bar.append(list(calls)))
    GNG2D(10, n_iter=5000, random_state=0, progress=True).fit(np.random.default_rng(0).random((500, 2)))
    assert seen_at_bar == [[0]]  # one empty segment (the compilation) before the bar, no signal
    assert sum(calls) == 5000


def test_more_distinct_looks_past_a_repetitive_head():
    points = np.concatenate([np.zeros((500, 2)), np.random.default_rng(0).random((100, 2))])
    assert has_more_distinct(points, 50)
    assert not has_more_distinct(points, 101)
    assert has_more_distinct(points, 100)
    assert not has_more_distinct(np.zeros((10, 2)), 1)
