"""The run of a region on the workers, tile by tile, and its result."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urbangng._errors import DataError, ParameterError
from urbangng._support.cluster import TaskRunner, where_to_run
from urbangng._support.validation import check_integer
from urbangng.gng.tiling import (
    TiledTraining,
    check_tiles,
    fitted_model,
    stitch,
    tile_seeds,
)
from urbangng.loaders.region import region_info
from urbangng.mesh.layers import check_mesh_parameters
from urbangng.mesh.triangles import unique_pairs
from urbangng.reconstruction import paper_mesh
from urbangng.regions.plan import RegionPlan, auto_tiles, plan_region
from urbangng.regions.tiles import load_tile, seam_sums, tile_pieces, train_region_tile
from urbangng.results import LayeredResult
from urbangng.simplification import check_gng_names, simplified_layers

if TYPE_CHECKING:
    import geopandas as gpd

    from urbangng.gng import GNG2D
    from urbangng.mesh.triangles import TriangleMesh

__all__ = ["RegionSimplification", "simplify_region"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class RegionSimplification(LayeredResult):
    """A region simplified on the workers: the nodes and the mesh over them, never the region's points.

    Attributes
    ----------
    simplified : TriangleMesh
        The paper's mesh over the nodes (vertex ``j`` is node ``j``), with
        each node's weight (its vertices' summed weight).
    model : GNG2D
        The nodes as a fitted estimator (:func:`urbangng.gng.tiling.fitted_model`;
        ``model.tiles_`` the stitched training, with ``per_tile`` and ``seconds``).
    n_vertices : ndarray of shape (M,)
        The region's mesh vertices nearest to each node.
    n_isolated : int
        Nodes joined by the reconstruction's isolated-node step.
    inverted : ndarray of bool
        Per simplified triangle, whether it is a fold.
    plan : RegionPlan
        How the region was cut.
    original : dict
        The region's mesh, as the tiles counted it: ``vertices``,
        ``triangles`` and ``area_m2``.
    """

    simplified: TriangleMesh
    model: GNG2D
    n_vertices: NDArray[np.int64]
    n_isolated: int
    inverted: NDArray[np.bool_]
    plan: RegionPlan
    original: dict[str, float]

    @property
    def nodes(self) -> NDArray[np.float64]:
        """Node positions, (M, 2)."""
        return self.simplified.points

    def to_gdfs(self) -> dict[str, gpd.GeoDataFrame]:
        """Layers ``nodes`` (with ``tile`` and ``seam``), ``edges`` and ``triangles``, as a simplification's."""
        import geopandas as gpd
        import pandas as pd
        import shapely

        training = self.model.tiles_
        m = len(self.nodes)
        nodes = gpd.GeoDataFrame(
            {"node_id": pd.RangeIndex(m), "n_vertices": self.n_vertices, "weight": self.simplified.weights,
             "local_counter": self.model.local_counter_, "tile": training.tile, "seam": training.seam},
            geometry=shapely.points(self.nodes), crs=self.simplified.crs)
        return simplified_layers(nodes, self.simplified, self.inverted)

    def __repr__(self) -> str:
        return (f"RegionSimplification({self.original['vertices']:,} vertices in {self.plan.n_tiles} tiles -> "
                f"{len(self.nodes)} nodes, {self.simplified.n_triangles} triangles)")


# ------------------------------------------------------------------ the run
def simplify_region(
    region: str,
    n_nodes: int,
    *,
    weight: str | None = None,
    clip: Any = "auto",
    max_edge: float | None = None,
    tiles: int | str = "auto",
    random_state: int | np.random.Generator | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = False,
    **gng_params: Any,
) -> RegionSimplification:
    """Simplify a GeoParquet region to ``n_nodes`` nodes, every tile read, meshed, trained and rebuilt on a worker.

    Parameters
    ----------
    region : str or path
        A GeoParquet 1.1 file with a bbox covering column, as
        ``urbangng convert`` writes it (:func:`urbangng.convert_region`), or
        a folder of them (a partitioned dataset, one CRS and one set of
        columns). Its CRS must be metric.
    n_nodes : int
        ``M``, the nodes of the whole region.
    weight : str, optional
        A numeric column of the region, the features' weights.
    clip, max_edge
        As :func:`urbangng.mesh_from`, applied to each tile's mesh.
    tiles : int or "auto"
        The tiles (``"auto"``: :func:`auto_tiles`, one per million features,
        fewer where a tile would get under 4,000 nodes).
    random_state : int, Generator or None
        Seed; the same seed gives the same nodes and triangles on any workers.
    scheduler, workers
        Where the tiles run, as :func:`urbangng.simplify`'s (``workers=0``: in
        this process, one tile after another).
    progress : bool
        Progress bars over the tiles.
    **gng_params
        Any other :class:`urbangng.GNG2D` parameter; ``n_iter`` defaults to
        ``"auto"`` and a number is shared among the tiles by their nodes.

    Returns
    -------
    RegionSimplification
    """
    from tqdm.auto import tqdm

    check_gng_names(gng_params)
    check_tiles(tiles, scheduler=scheduler, workers=workers)
    check_integer("n_nodes", n_nodes, low=3, what="a whole number of at least 3")
    check_mesh_parameters(clip=clip, max_edge=max_edge)
    info = region_info(region)
    if not info.crs.is_projected:
        raise ParameterError(f"{str(info.path)!r} is in {info.crs.name}, not a metric CRS: convert it again with "
                             "urbangng convert, which projects it")
    if info.n_features == 0:
        raise DataError(f"{str(info.path)!r} holds no feature")
    columns = _columns(info)
    if weight is not None and weight not in columns:
        raise ParameterError(f"weight={weight!r} is not a column of {str(info.path)!r} (its columns: "
                             f"{', '.join(columns[:20])})")
    if n_nodes >= info.n_features:
        raise ParameterError(f"n_nodes={n_nodes:,} must be less than the region's {info.n_features:,} features")
    k = auto_tiles(info.n_features, n_nodes) if tiles == "auto" else int(tiles)
    gng_params = {"n_iter": "auto", **gng_params}
    clock = {"start": time.perf_counter()}
    with where_to_run(scheduler, workers) as client:
        runner = TaskRunner(client)
        plan = plan_region(info, n_nodes, k, runner, weight=weight)
        clock["plan"] = time.perf_counter()
        shared = runner.share(plan)
        held = runner.keep(load_tile, [(shared, t, clip, max_edge) for t in range(k)])
        seeds = [random_state] if k == 1 else tile_seeds(random_state, k)
        # Each tile trains as soon as its worker has read it: no tile waits for another's read.
        with tqdm(total=k, desc="tiles", unit="tile", disable=not progress, leave=False) as bar:
            calls = [(held[t], int(plan.n_nodes[t]), n_nodes, seeds[t], gng_params, shared) for t in range(k)]
            trained = runner.map(train_region_tile, calls, bar)
        clock["tiles"] = time.perf_counter()
        per_tile = [out["counts"] for out in trained]
        nodes = np.concatenate([out["nodes"] for out in trained])
        counter = np.concatenate([out["local_counter"] for out in trained]).astype(np.int64)

        def sums(at: NDArray[np.float64]) -> NDArray[np.float64]:
            total = np.zeros((4, len(at)))
            for share in runner.map(seam_sums, [(tile, at) for tile in held]):  # in tile order
                total += share
            return total

        nodes, counter, seam = stitch(plan, nodes, counter, n_nodes, sums)
        clock["polish"] = time.perf_counter()
        pieces = runner.map(tile_pieces, [(tile, nodes) for tile in held])
        simplified, n_vertices, n_isolated, inverted = _assemble(pieces, nodes, info.crs)
        clock["reconstruct"] = time.perf_counter()
    stamps = list(clock.values())
    seconds = dict(zip(list(clock)[1:], np.diff(stamps).tolist(), strict=True))
    error = np.zeros(2)
    for piece in pieces:  # in tile order
        error += piece["error"]
    qe = float(error[1] / error[0]) if error[0] > 0 else 0.0
    training = TiledTraining(nodes, plan.tile_of_cell[plan.grid.cells(nodes)], counter, seam, plan, qe,
                             int(sum(out["n_iter"] for out in trained)), per_tile, seconds)
    model = fitted_model(training, n_nodes, random_state=random_state, **gng_params)
    original = {"vertices": int(sum(c["points"] for c in per_tile)),
                "triangles": int(sum(c["triangles"] for c in per_tile)),
                "area_m2": float(sum(c["area_m2"] for c in per_tile))}
    log.info("region %s: %d tiles (halo %.0f m), %d vertices -> %d nodes, %d triangles; %s", info.path.name, k,
             plan.halo_m, original["vertices"], n_nodes, simplified.n_triangles,
             ", ".join(f"{name} {sec:.1f} s" for name, sec in seconds.items()))
    return RegionSimplification(simplified, model, n_vertices, n_isolated, inverted, plan, original)


def _columns(info: Any) -> list[str]:
    import pyarrow.parquet as pq

    return list(pq.read_schema(info.files[0]).names)


def _assemble(pieces: list[dict[str, NDArray[Any]]], nodes: NDArray[np.float64],
              crs: Any) -> tuple[TriangleMesh, NDArray[np.int64], int, NDArray[np.bool_]]:
    """The tiles' pieces added in tile order (rule 5), and the paper's step 4 over them."""
    m = len(nodes)
    triples = np.concatenate([p["triples"] for p in pieces])
    if len(triples):
        triples, inverse = np.unique(triples, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        votes = np.bincount(inverse, np.concatenate([p["votes"] for p in pieces]), len(triples))
        sources = np.bincount(inverse, np.concatenate([p["sources"] for p in pieces]), len(triples))
    else:
        triples, votes, sources = np.empty((0, 3), np.int64), np.empty(0), np.empty(0)
    pairs = unique_pairs(np.concatenate([p["pairs"] for p in pieces]))
    weight, n_vertices = np.zeros(m), np.zeros(m, np.int64)
    for p in pieces:
        weight += p["weight"]
        n_vertices += p["n_vertices"]
    simplified, n_isolated, inverted = paper_mesh(nodes, triples, votes > sources / 2, pairs, weight, crs)
    return simplified, n_vertices, n_isolated, inverted
