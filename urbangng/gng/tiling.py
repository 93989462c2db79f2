"""Region-sized GNG2D: the points cut into spatial tiles, trained in parallel on Dask, stitched into one set of nodes.

A region of millions of points (a national building layer) is more than one
GNG2D run should hold. ``simplify(..., tiles=N)`` and
``concentration_nodes(..., tiles=N)`` train on tiles instead, and this module
holds the whole rule, so that it is exact and the same everywhere.

The seam rule
-------------
1. **Cells.** The points' bounding box is cut into a grid of ``2**L`` by
   ``2**L`` cells: a point ``(x, y)`` is in cell
   ``(floor((x - x0) * S / w), floor((y - y0) * S / h))``, clipped to
   ``[0, S]``, where ``S = 2**L - 1`` and ``w``, ``h`` are the box's sides
   (dask-geopandas' discretisation, whose Hilbert curve orders the cells).
   ``L`` makes a cell at most half the halo wide (below) and the grid at
   least ``8 * sqrt(N)`` cells a side, within 3 and 10.
2. **Tiles.** The points in the Hilbert order of their cells are cut into
   ``N`` runs of about equal numbers of points, each cut moved to the start of
   a cell, so that no cell is split: a tile is a run of cells along the
   Hilbert curve, compact in space. Every cell, empty or not, belongs to
   exactly one tile.
3. **Nodes per tile.** Tile ``t`` gets ``M_t`` of the ``M`` nodes in
   proportion to its points' weight as GNG2D spreads nodes over it, its
   *node mass* (largest remainders, ties to the lower tile). GNG2D, like
   every quantizer of least squared error in the plane, puts nodes with a
   density that grows as the square root of the points' weight density
   (Zador; Gersho 1979), not in proportion to it: a cell of weight ``W``,
   :data:`MASS_CELL` node spacings wide, has node mass ``sqrt(W)``, shared
   among its points by weight (:func:`node_mass`). Shares in proportion to
   the raw weight kept 53% more nodes than its share in one tile and 23%
   fewer in another, and gave a quantization error 8% above the untiled
   run's (node mass: within 9%, and 3% below; benchmarks/README.md).
4. **Halo.** Tile ``t`` trains on its own points and on the points of every
   cell within ``r`` cells of one of its own (``r`` cells being at least
   :data:`HALO_SPACINGS` node spacings, the spacing ``sqrt(A / M)`` over the
   occupied area ``A``), with ``M_t * S_ext / S_own`` nodes, ``S`` the node
   mass of its points with and without the halo: the same nodes per unit of
   mass as its own share, so the density does not drop at its edge. Its
   seed is ``SeedSequence(seed, spawn_key=(t,))``: the same for a
   tile whatever worker runs it.
5. **Ownership.** A tile keeps the nodes that lie in its own cells (the same
   cell formula, clipped to the grid). Every node lies in one cell and every
   cell in one tile, so no node is kept twice and none is lost at a seam: the
   halo nodes were shared, and each is kept by the tile that owns its cell.
6. **Count.** The kept nodes can number a few more or fewer than ``M``. The
   surplus is taken from the *seam nodes* (those in a cell within ``r`` cells
   of another tile's cell): the one serving the least weight goes first; a
   shortfall is made up by splitting the seam node of the largest weighted
   squared error, the new node a tenth of a spacing east of it.
7. **Seam polish.** :data:`SEAM_ITER` Lloyd iterations move the seam nodes
   (and the nodes rule 6 added) only, each to the weighted centroid of the
   points nearest to it, so that the two sides of a seam settle against each
   other and not against the halo's guesses. The points counted are those in
   cells within ``2 r`` cells of a seam; the interior nodes stay exactly as
   GNG2D trained them. Each tile sums its own points' share; the sums are
   added in tile order, so the result does not depend on which worker ran
   which tile.
8. **One mesh.** The reconstruction runs once, over all the stitched nodes
   (:func:`urbangng.reconstruction.reconstruct`), so one triangulation
   crosses the seams.

Same seed, same nodes, bit for bit, on any number of workers (or in this
process, ``workers=0``; and inside a Dask task, such as a case of
``urbangng batch``, the tiles run in that task's process). One tile is the
untiled run exactly. Every tile trains at least 3 nodes and holds at least
one point: more tiles than that allows are refused.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from urbangng._errors import DataError, ParameterError
from urbangng._support.cluster import TaskRunner, where_to_run
from urbangng._support.validation import check_integer

__all__ = ["HALO_SPACINGS", "MASS_CELL", "POINTS_PER_TILE", "SEAM_ITER", "TileCells", "TilePlan", "TiledTraining",
           "check_tiles", "fitted_model", "largest_remainders", "n_tiles", "node_mass", "plan_tiles", "seam_cells",
           "stitch", "tile_seeds", "train_tiled"]

log = logging.getLogger(__name__)

#: ``tiles="auto"``: one tile per this many points (a tile's training stays well within a worker's memory).
POINTS_PER_TILE = 1_000_000
#: The halo's width, in node spacings.
HALO_SPACINGS = 3.0
#: Lloyd iterations of the seam nodes after the stitch (0: +1.3% error, 2: -2.7%, 3: -2.9%, 10: -3.4% against
#: the untiled run on the benchmark's region of 300,000 points, 4 tiles; benchmarks/README.md).
SEAM_ITER = 3
#: The grid's levels (``2**L`` cells a side).
MIN_LEVEL, MAX_LEVEL = 3, 10


def check_tiles(tiles: Any, *, scheduler: Any = None, workers: Any = None) -> None:
    """Check ``tiles`` (None, ``"auto"`` or a whole number >= 1), ``scheduler`` (an address) and ``workers`` (>= 0)."""
    if tiles is not None and tiles != "auto":
        check_integer("tiles", tiles, low=1, what='a whole number of at least 1, or "auto"')
    if tiles is not None and tiles != 1:
        from urbangng._support.cluster import require_dask

        require_dask("a tiled run")  # said before any data is read
    if workers is not None:
        check_integer("workers", workers, low=0, what="a whole number of at least 0 (0: in this process)")
    if scheduler is not None and not isinstance(scheduler, str):
        raise ParameterError(f"scheduler must be a Dask scheduler's address (tcp://host:8786), got {scheduler!r}")
    if scheduler is not None and workers is not None:
        raise ParameterError(f"workers={workers} starts a LocalCluster, and scheduler={scheduler!r} names a running "
                             "one: give one of them")
    if tiles is None and (scheduler is not None or workers is not None):
        given = "scheduler" if scheduler is not None else "workers"
        raise ParameterError(f"{given} applies to a tiled run only (tiles=N or 'auto'; --tiles on the command "
                             f"line), and none was asked for: drop {given}, or give tiles")


def n_tiles(tiles: int | str, n_points: int) -> int:
    """The number of tiles: ``tiles``, or for ``"auto"`` one per :data:`POINTS_PER_TILE` points (from the data only)."""
    return max(1, math.ceil(n_points / POINTS_PER_TILE)) if tiles == "auto" else int(tiles)


# ------------------------------------------------------------------ the plan
@dataclass(frozen=True)
class Grid:
    """The cells of the seam rule: ``2**level`` a side over the box ``lo`` + ``span``."""

    lo: NDArray[np.float64]
    span: NDArray[np.float64]
    level: int

    @property
    def side(self) -> int:
        """The largest cell index, ``2**level - 1``."""
        return (1 << self.level) - 1

    def cells(self, xy: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The cell ``(i, j)`` of each point (rule 1)."""
        res = (xy - self.lo) * (self.side / self.span)
        np.clip(res, 0, self.side, out=res)
        return res[:, 0].astype(np.int64), res[:, 1].astype(np.int64)


@functools.lru_cache(maxsize=4)
def hilbert_keys(level: int) -> NDArray[np.int64]:
    """The Hilbert distance of every cell of a ``2**level`` grid, ``keys[i, j]`` (dask-geopandas' curve)."""
    import dask_geopandas
    import geopandas as gpd
    import shapely

    side = (1 << level) - 1
    i, j = np.meshgrid(np.arange(side + 1), np.arange(side + 1), indexing="ij")
    corners = gpd.GeoSeries(shapely.points(i.ravel().astype(float), j.ravel().astype(float)))
    parts = dask_geopandas.from_geopandas(corners, npartitions=max(1, len(corners) // 250_000))
    keys = parts.hilbert_distance(total_bounds=(0, 0, side, side), level=level).compute(scheduler="sync")
    return np.asarray(keys, np.int64).reshape(side + 1, side + 1)


class TileCells:
    """What a cut into tiles answers from its ``grid``, ``tile_of_cell``, ``halo_cells`` and ``n_nodes``."""

    grid: Grid
    tile_of_cell: NDArray[np.int32]
    halo_cells: int
    n_nodes: NDArray[np.int64]

    @property
    def n_tiles(self) -> int:
        """The number of tiles."""
        return len(self.n_nodes)

    @property
    def halo_m(self) -> float:
        """The halo's width in metres (CRS units)."""
        return float(self.halo_cells * (self.grid.span / self.grid.side).max())

    @functools.cached_property
    def seam_cells(self) -> NDArray[np.bool_]:
        """Cells within ``halo_cells`` of a cell of another tile (rule 6)."""
        return seam_cells(self.tile_of_cell, self.halo_cells)

    @functools.cached_property
    def polish_cells(self) -> NDArray[np.bool_]:
        """Cells within two halos of a seam: their points' nearest node can be a seam node (rule 7)."""
        from scipy.ndimage import binary_dilation

        return binary_dilation(self.seam_cells, np.ones((3, 3), bool), iterations=self.halo_cells)


@dataclass(frozen=True)
class TilePlan(TileCells):
    """How a region is cut (rules 1-4): the grid, each cell's tile, the points in tile order, nodes per tile."""

    grid: Grid
    tile_of_cell: NDArray[np.int32]
    order: NDArray[np.int64]
    sorted_keys: NDArray[np.int64]
    starts: NDArray[np.int64]
    n_nodes: NDArray[np.int64]
    halo_cells: int
    spacing: float
    mass: NDArray[np.float64]

    def tile_of(self, xy: NDArray[np.float64]) -> NDArray[np.int32]:
        """The tile that owns each point's cell (rule 5)."""
        i, j = self.grid.cells(xy)
        return self.tile_of_cell[i, j]

    def own(self, t: int) -> NDArray[np.int64]:
        """Tile ``t``'s own points (indices, in Hilbert order)."""
        return self.order[self.starts[t]:self.starts[t + 1]]

    def halo(self, t: int) -> NDArray[np.int64]:
        """The points of tile ``t``'s halo (indices, ascending): rule 4."""
        from scipy.ndimage import binary_dilation

        mine = self.tile_of_cell == t
        rows, cols = np.flatnonzero(mine.any(axis=1)), np.flatnonzero(mine.any(axis=0))
        r = self.halo_cells
        r0, r1 = max(rows[0] - r, 0), min(rows[-1] + r + 1, len(mine))
        c0, c1 = max(cols[0] - r, 0), min(cols[-1] + r + 1, len(mine))
        window = mine[r0:r1, c0:c1]
        ring = binary_dilation(window, structure=np.ones((3, 3), bool), iterations=r) & ~window
        keys = np.sort(hilbert_keys(self.grid.level)[r0:r1, c0:c1][ring])
        first = np.searchsorted(self.sorted_keys, keys, "left")
        last = np.searchsorted(self.sorted_keys, keys, "right")
        return np.sort(self.order[_ranges(first, last)])


def seam_cells(tile_of_cell: NDArray[np.int32], halo_cells: int) -> NDArray[np.bool_]:
    """The cells within ``halo_cells`` cells of a cell of another tile (rule 6)."""
    from scipy.ndimage import maximum_filter, minimum_filter

    size = 2 * halo_cells + 1
    return maximum_filter(tile_of_cell, size=size, mode="nearest") != minimum_filter(
        tile_of_cell, size=size, mode="nearest")


def _ranges(first: NDArray[np.int64], last: NDArray[np.int64]) -> NDArray[np.int64]:
    """Concatenated ``arange(first[k], last[k])``."""
    lengths = last - first
    if lengths.sum() == 0:
        return np.empty(0, np.int64)
    offsets = np.repeat(first - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths)
    return np.arange(lengths.sum()) + offsets


def largest_remainders(total: int, shares: NDArray[np.float64]) -> NDArray[np.int64]:
    """``total`` shared in proportion to ``shares`` in whole numbers, the largest remainders first (ties: the lower)."""
    quota = total * shares / shares.sum()
    counts = np.floor(quota).astype(np.int64)
    extra = np.argsort(-(quota - counts), kind="stable")[: total - counts.sum()]
    counts[extra] += 1
    return counts


#: The cells of the node mass (rule 3), in node spacings.
MASS_CELL = 0.5


def node_mass(xy: NDArray[np.float64], w: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """Each point's share of the nodes GNG2D gives its neighbourhood: ``w / sqrt(W)``, ``W`` its cell's weight.

    GNG2D, like every quantizer of least squared error in the plane, puts
    nodes with a density that grows as the square root of the points'
    density (Zador; Gersho 1979), not in proportion to it: a cell of weight
    ``W`` gets nodes in proportion to ``sqrt(W)``, shared among its points by
    weight. The cells are :data:`MASS_CELL` node spacings wide (0.25 to 2
    gave quantization errors within 1% of each other on the benchmark's
    region).
    """
    lo = xy.min(axis=0)
    cell = MASS_CELL * spacing
    ij = np.floor((xy - lo) / cell).astype(np.int64)
    key = ij[:, 0] * (int(ij[:, 1].max()) + 1) + ij[:, 1]
    _, inverse = np.unique(key, return_inverse=True)
    cell_w = np.bincount(inverse, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(cell_w > 0, 1 / np.sqrt(cell_w), 0.0)
    return w * share[inverse]


def plan_tiles(xy: NDArray[np.float64], weights: NDArray[np.float64] | None, n_nodes: int, tiles: int) -> TilePlan:
    """Cut ``xy`` into ``tiles`` tiles by the seam rule (rules 1-4); nothing is trained."""
    n = len(xy)
    if tiles > n:
        raise ParameterError(f"tiles={tiles} is more than the {n:,} points: use fewer tiles")
    w = np.ones(n) if weights is None else np.asarray(weights, np.float64)
    lo = xy.min(axis=0)
    span = np.maximum(xy.max(axis=0) - lo, 1e-9 * max(1.0, float(np.abs(lo).max())))
    # The occupied area on a 256 x 256 grid, for the node spacing (the bounding box would overstate a coast).
    coarse = Grid(lo, span, 8)
    i, j = coarse.cells(xy)
    occupied = len(np.unique(i * 256 + j)) * float(np.prod(span / coarse.side))
    spacing = math.sqrt(occupied / n_nodes)
    halo = HALO_SPACINGS * spacing
    level = math.ceil(math.log2(2 * span.max() / halo + 1))
    level = min(MAX_LEVEL, max(MIN_LEVEL, level, math.ceil(math.log2(8 * math.sqrt(tiles)))))
    grid = Grid(lo, span, level)
    cell_w = float((span / grid.side).max())
    halo_cells = max(1, math.ceil(halo / cell_w))
    i, j = grid.cells(xy)
    keys = hilbert_keys(level)[i, j]
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    cuts = sorted_keys[np.round(np.arange(1, tiles) * n / tiles).astype(np.int64)]
    starts = np.concatenate([[0], np.searchsorted(sorted_keys, cuts, "left"), [n]])
    if np.any(np.diff(starts) == 0):
        raise ParameterError(f"tiles={tiles} leaves a tile without points (a few cells hold most of the {n:,} "
                             "points): use fewer tiles")
    tile_of_cell = np.searchsorted(cuts, hilbert_keys(level), "right").astype(np.int32)
    mass = node_mass(xy, w, spacing)
    own_mass = np.add.reduceat(mass[order], starts[:-1])
    shares = own_mass if own_mass.sum() > 0 else np.diff(starts).astype(np.float64)
    counts = largest_remainders(n_nodes, shares)
    if counts.min() < 3:
        t = int(np.argmin(counts))
        raise ParameterError(f"tiles={tiles}: tile {t} would get {counts[t]} of the {n_nodes:,} nodes, and a tile "
                             "trains at least 3: use fewer tiles, or more nodes")
    return TilePlan(grid, tile_of_cell, order, sorted_keys, starts, counts, halo_cells, spacing, mass)


# ------------------------------------------------------------ the training
@dataclass
class TiledTraining:
    """The stitched nodes of a tiled run and how they came about.

    ``tile`` is the tile of each node, ``local_counter`` its wins in its
    tile's last epoch (0 for a node added at a seam), ``seam`` whether it is
    a seam node (rule 6); ``qe`` the weighted mean squared distance from a
    point to its nearest node after the polish; ``n_iter`` the signals of all
    tiles; ``per_tile`` each tile's points, halo points, nodes trained and
    kept; ``seconds`` the wall time of each phase (``plan``: the cells, tiles
    and halos, here; ``train``: the tiles, on the workers; ``polish``: the
    count, the seam polish and the error).
    """

    nodes: NDArray[np.float64]
    tile: NDArray[np.int32]
    local_counter: NDArray[np.int64]
    seam: NDArray[np.bool_]
    plan: TilePlan
    qe: float
    n_iter: int
    per_tile: list[dict[str, int]]
    seconds: dict[str, float] = field(default_factory=dict)


def train_tile(xy: NDArray[np.float64], w: NDArray[np.float64] | None, n_train: int, seed: np.random.SeedSequence,
               gng_params: dict[str, Any], grid: Grid, tile_of_cell: NDArray[np.int32], t: int) -> dict[str, Any]:
    """One tile's GNG2D (a task on a worker): its nodes in its own cells (rule 5), their wins, its signals."""
    from urbangng.gng import GNG2D

    try:
        model = GNG2D(n_train, random_state=np.random.default_rng(seed), **gng_params).fit(xy, sample_weight=w)
    except ParameterError as exc:  # too few distinct points: name the tile, not its own node count
        raise DataError(f"tile {t} cannot train {n_train:,} nodes ({exc}): use fewer tiles, or fewer nodes") from None
    i, j = grid.cells(model.nodes_)
    kept = tile_of_cell[i, j] == t
    return {"nodes": model.nodes_[kept], "local_counter": model.local_counter_[kept], "n_iter": model.n_iter_}


def nearest_sums(xy: NDArray[np.float64], w: NDArray[np.float64] | None,
                 nodes: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per node, over the points nearest to it: weight, weighted x and y, weighted squared distance, (4, M)."""
    from scipy.spatial import cKDTree

    d, j = cKDTree(nodes).query(xy)
    w = np.ones(len(xy)) if w is None else w
    m = len(nodes)
    return np.stack([np.bincount(j, w, m), np.bincount(j, w * xy[:, 0], m), np.bincount(j, w * xy[:, 1], m),
                     np.bincount(j, w * d * d, m)])


def tile_seeds(random_state: Any, k: int) -> list[np.random.SeedSequence]:
    """The seed of each of ``k`` tiles (rule 4): ``SeedSequence(seed, spawn_key=(t,))``."""
    if isinstance(random_state, np.random.Generator):
        entropy = int(random_state.integers(0, 2**63))
    elif random_state is None:
        entropy = np.random.SeedSequence().entropy
    else:
        entropy = int(random_state)
    return [np.random.SeedSequence(entropy, spawn_key=(t,)) for t in range(k)]


def train_tiled(
    xy: NDArray[np.float64],
    weights: NDArray[np.float64] | None,
    n_nodes: int,
    *,
    tiles: int | str,
    random_state: int | np.random.Generator | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    **gng_params: Any,
) -> TiledTraining:
    """Train GNG2D on ``tiles`` tiles of ``xy`` (one Dask task each) and stitch the nodes by the seam rule.

    Parameters
    ----------
    xy : ndarray of shape (N, 2)
        The points (projected, metres).
    weights : ndarray of shape (N,), optional
        Their weights (the signals' probabilities).
    n_nodes : int
        ``M``, the nodes of the whole region.
    tiles : int or "auto"
        The number of tiles (:func:`n_tiles`); at least 2 here.
    random_state : int, Generator or None
        Seed of every tile (rule 4).
    scheduler, workers
        Where the tiles train (:func:`urbangng._support.cluster.cluster`); ``workers=0``
        trains them one after another in this process. The nodes are the same.
    progress : bool
        A progress bar over the tiles.
    **gng_params
        :class:`urbangng.GNG2D` parameters; a given ``n_iter`` is shared out
        in proportion to the tiles' nodes.
    """
    from tqdm.auto import tqdm

    from urbangng._support.cluster import require_dask

    require_dask("a tiled run")
    clock = [time.perf_counter()]
    k = n_tiles(tiles, len(xy))
    plan = plan_tiles(xy, weights, n_nodes, k)
    w = None if weights is None else np.asarray(weights, np.float64)
    seeds = tile_seeds(random_state, k)
    # The points whose nearest node can be a seam node: those in cells within two halos of a seam (rule 7).
    in_zone = plan.polish_cells[plan.grid.cells(xy)]
    calls, per_tile, zones = [], [], []
    for t in range(k):
        own, halo = plan.own(t), plan.halo(t)
        ext = np.concatenate([own, halo])
        w_own, w_ext = float(plan.mass[own].sum()), float(plan.mass[ext].sum())
        n_train = round(int(plan.n_nodes[t]) * w_ext / w_own)
        drawn = len(ext) if w is None else int(np.count_nonzero(w[ext] > 0))
        if n_train >= drawn:  # the distinct ones, which GNG2D counts, are checked on the worker
            raise DataError(f"tile {t} of {k} has {drawn:,} points of positive weight (its own and its halo's) for "
                            f"{n_train:,} nodes: use fewer tiles, or fewer nodes")
        params = dict(gng_params)
        if params.get("n_iter") not in (None, "auto"):  # "auto": each tile stops when its own nodes settle
            params["n_iter"] = max(n_train, round(params["n_iter"] * n_train / n_nodes))
        per_tile.append({"points": len(own), "halo_points": len(halo), "nodes": int(plan.n_nodes[t]),
                         "trained": n_train})
        zones.append(own[in_zone[own]])
        calls.append((t, ext, n_train, params))
    clock.append(time.perf_counter())
    with where_to_run(scheduler, workers) as client:
        runner = TaskRunner(client)
        tile_of_cell = runner.put(plan.tile_of_cell)
        with tqdm(total=len(calls), desc="tiles", unit="tile", disable=not progress, leave=False) as bar:
            trained = runner.map(train_tile, [(runner.put(xy[ext]), None if w is None else runner.put(w[ext]), n,
                                               seeds[t], params, plan.grid, tile_of_cell, t)
                                              for t, ext, n, params in calls], bar)
        clock.append(time.perf_counter())
        for t, out in enumerate(trained):
            per_tile[t]["kept"] = len(out["nodes"])
        nodes = np.concatenate([out["nodes"] for out in trained])
        counter = np.concatenate([out["local_counter"] for out in trained]).astype(np.int64)
        near_seams = [(runner.put(xy[z]), None if w is None else runner.put(w[z])) for z in zones]

        def sums(at: NDArray[np.float64], parts: list[tuple[Any, Any]]) -> NDArray[np.float64]:
            shares = runner.map(nearest_sums, [(p_xy, p_w, at) for p_xy, p_w in parts])
            total = np.zeros((4, len(at)))
            for share in shares:  # in tile order: the same bits whatever ran where
                total += share
            return total

        nodes, counter, seam = stitch(plan, nodes, counter, n_nodes, lambda at: sums(at, near_seams))
        # The error over every point, each tile summing its own.
        s = sums(nodes, [(runner.put(xy[own]), None if w is None else runner.put(w[own]))
                         for own in (plan.own(t) for t in range(k))])
    clock.append(time.perf_counter())
    seconds = dict(zip(("plan", "train", "polish"), np.diff(clock).tolist(), strict=True))
    qe = float(s[3].sum() / s[0].sum()) if s[0].sum() > 0 else 0.0
    n_iter = int(sum(out["n_iter"] for out in trained))
    log.info("tiled GNG2D: %d tiles (halo %.0f m), %d nodes (%d at seams), QE %.4g m²", k, plan.halo_m,
             len(nodes), int(seam.sum()), qe)
    return TiledTraining(nodes, plan.tile_of(nodes), counter, seam, plan, qe, n_iter, per_tile, seconds)


def fitted_model(training: TiledTraining, n_nodes: int, *, random_state: Any = None, **gng_params: Any) -> Any:
    """A :class:`urbangng.GNG2D` holding a tiled run's nodes as if it had trained them (``tiles_`` tells how).

    ``history_`` has one value, the stitched nodes' weighted squared error
    (:attr:`TiledTraining.qe`), and ``n_iter_`` the signals of every tile.
    """
    from urbangng.gng import GNG2D

    model = GNG2D(n_nodes, random_state=random_state, **gng_params)
    model.nodes_ = training.nodes
    model.local_counter_ = training.local_counter
    model.n_relocated_ = np.zeros(1, np.int64)
    model.n_dead_ = 0
    model.history_ = np.array([training.qe])
    model.n_iter_ = training.n_iter
    model.epoch_length_ = 0
    model.n_epochs_ = 1
    model.n_grid_refills_ = 0
    model.n_lloyd_iter_ = 0
    model.sample_error_ = np.empty(0)
    model.converged_ = False
    model.tiles_ = training
    return model


def stitch(plan: Any, nodes: NDArray[np.float64], counter: NDArray[np.int64], m: int,
           sums: Any) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """Rules 6 and 7 over the nodes the tiles kept: exactly ``m`` of them, the seam nodes polished.

    ``plan`` has the cells (``grid``, ``seam_cells``) and the ``spacing``;
    ``sums(at)`` gives :func:`nearest_sums` over the points near the seams
    for nodes ``at``, however the tiles hold them. Returns the nodes, their
    wins and which of them are seam nodes.
    """
    nodes, counter, added = _fix_count(plan, nodes, counter, m, sums)
    seam = plan.seam_cells[plan.grid.cells(nodes)] | added
    for _ in range(SEAM_ITER):
        s = sums(nodes)
        move = seam & (s[0] > 0)
        nodes = nodes.copy()
        nodes[move] = (s[1:3, move] / s[0, move]).T
    return nodes, counter, seam


def _fix_count(plan: Any, nodes: NDArray[np.float64], counter: NDArray[np.int64], m: int,
               sums: Any) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """Exactly ``m`` nodes (rule 6): the lightest seam nodes dropped, or the worst seam nodes split.

    Returns the nodes, their wins and which of them were added (they are polished with the seam nodes).
    """
    diff = len(nodes) - m
    if diff == 0:
        return nodes, counter, np.zeros(len(nodes), bool)
    if -diff > len(nodes):
        raise DataError(f"the tiles kept {len(nodes):,} of the {m:,} nodes: use fewer tiles")
    s = sums(nodes)
    seam = np.flatnonzero(plan.seam_cells[plan.grid.cells(nodes)])
    pool = seam if len(seam) >= abs(diff) else np.arange(len(nodes))
    if diff > 0:
        drop = pool[np.argsort(s[0, pool], kind="stable")[:diff]]
        keep = np.setdiff1d(np.arange(len(nodes)), drop)
        return nodes[keep], counter[keep], np.zeros(m, bool)
    split = pool[np.argsort(-s[3, pool], kind="stable")[:-diff]]
    twins = nodes[split] + np.array([0.1 * plan.spacing, 0.0])
    added = np.concatenate([np.zeros(len(nodes), bool), np.ones(len(split), bool)])
    return np.concatenate([nodes, twins]), np.concatenate([counter, np.zeros(len(split), np.int64)]), added
