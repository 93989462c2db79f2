"""Urban density: new nodes where a sprawling built-up area's density should concentrate.

GNG2D over the mesh of the building centroids, signals weighted by floor area
(or any weight), places ``n_nodes`` nodes where the weight is, denser where it
is denser, while the mesh keeps the area's limits. A load-balancing refinement
then moves them until each serves about the same weight
(:mod:`urbangng.domains._balance`; ``balance=False`` keeps GNG2D's nodes).
Each node serves the buildings nearest to it; its catchment is its Voronoi
cell clipped to the study area, so the catchments tile the study area and
every building is served by exactly one node.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from urbangng._support.constraints import Flag, Rule, constrained, parameter_check
from urbangng._support.progress import staged
from urbangng.domains._balance import cv, gini
from urbangng.domains._catchments import (
    BARRIERS,
    STUDY_AREA,
    WEIGHT,
    feature_layer,
    gng_run,
    nearest,
    numeric_column,
    optional_column,
    serve,
    with_weight_column,
)
from urbangng.domains._cells import cut_by_cells, even_points, ground_in
from urbangng.gng.tiling import check_tiles
from urbangng.output.labels import add_vocabulary
from urbangng.output.palette import NODES
from urbangng.output.styles import Style, add_rules
from urbangng.results import LayeredResult
from urbangng.simplification import Simplification

if TYPE_CHECKING:
    import geopandas as gpd
    from matplotlib.axes import Axes
    from numpy.typing import ArrayLike, NDArray

    from urbangng.loaders.roads import RoadNetwork

__all__ = ["DensityResult", "concentration_nodes", "check_concentration_parameters", "balance_sentence",
           "walking_distances", "WALK_M"]

#: How QGIS draws this use's layers (:mod:`urbangng.output.styles`) and what its fields are called.
STYLES = {"density_nodes": Style(color=NODES, field="weight", size=3.0),
          "density_catchments": Style(field="weight", opacity=0.55)}
FIELDS = {"far": "Floor area ratio", "coverage": "Site coverage (0-1)", "dwellings_per_ha": "Dwellings per ha"}
add_rules(STYLES)
add_vocabulary(fields=FIELDS)

#: "Within walking distance of a node": 400 m, about five minutes on foot.
WALK_M = 400.0


@dataclass(frozen=True, eq=False)
class DensityResult(LayeredResult):
    """Result of :func:`concentration_nodes`.

    Attributes
    ----------
    nodes : GeoDataFrame
        Layer ``density_nodes`` (Point): ``node_id``, ``rank`` (1 = the most
        weight served), ``weight`` served, ``buildings`` served, ``dwellings``
        served (when the layer has a ``dwellings`` column), ``share`` of the
        total weight. A building is served whole by the node nearest its
        centroid.
    catchments : GeoDataFrame
        Layer ``density_catchments`` (Polygon or MultiPolygon): ``node_id``,
        ``rank``, ``area_m2``, ``buildings`` and ``weight`` served,
        ``footprint_m2`` (the built-up ground inside the catchment, building
        parts that overlap counted once), ``floor_area_m2`` (when known; a
        building crossing the catchment's edge counts by the part of its
        footprint inside), ``far`` (floor area over catchment area),
        ``coverage`` (built-up ground over catchment area), so ``far`` /
        ``coverage`` is the mean number of storeys; ``dwellings_per_ha``
        (dwellings served per hectare, when known).
    buildings : GeoDataFrame
        The buildings used, with the ``node_id`` and ``node_rank`` of the node
        serving each.
    metrics : dict
        See :func:`concentration_nodes`.
    simplification : Simplification
        The GNG2D run behind the nodes.
    study_area : shapely Geometry
        The area the catchments tile.
    """

    nodes: gpd.GeoDataFrame
    catchments: gpd.GeoDataFrame
    buildings: gpd.GeoDataFrame = field(repr=False)
    metrics: dict[str, float]
    simplification: Simplification = field(repr=False)
    study_area: shapely.Geometry = field(repr=False)

    def to_gdfs(self) -> dict[str, gpd.GeoDataFrame]:
        """Layers ``density_nodes`` and ``density_catchments``."""
        return {"density_nodes": self.nodes, "density_catchments": self.catchments}

    @property
    def balance_summary(self) -> str:
        """One sentence: which balances the load better, the nodes or an even spread, by how much, and why."""
        return balance_sentence(self.metrics)

    def plot(self, ax: Axes | None = None, *, features: str = "buildings") -> Axes:
        """The buildings under the catchments, shaded by the weight served, and the nodes sized by their share.

        North up, in metres, with a legend and a scale bar; ``features`` names the input in the legend (parcels).
        """
        from urbangng.loaders.sources import building_sources
        from urbangng.output.labels import weight_unit
        from urbangng.output.palette import CMAPS, CONTEXT, NODES, WEIGHT_RAMP
        from urbangng.output.plot import colorbar, get_axes, legend, marker_sizes, metric_axes, plot_context

        ax = get_axes(ax)
        plot_context(self.buildings, ax)
        weight = self.metrics.get("weight")
        sources = building_sources(self.buildings)
        unit = features if weight in (None, "none") else weight_unit(
            weight, footprint=sources is not None and sources.floor_area_is_footprint)
        self.catchments.plot(ax=ax, column="weight", cmap=CMAPS[WEIGHT_RAMP], alpha=0.55, edgecolor="white",
                             linewidth=0.6)
        colorbar(ax, ax.collections[-1], f"served by the node ({unit})")
        share = self.nodes["share"] / max(self.nodes["share"].max(), 1e-12)
        size = marker_sizes(self.nodes.get_coordinates().to_numpy(), ax, largest=14.0, scale=share.to_numpy())
        self.nodes.plot(ax=ax, color=NODES, markersize=size, edgecolor="black",
                        linewidth=0.4 if len(self.nodes) < 200 else 0.2, zorder=3)
        legend(ax, [(features, "fill", CONTEXT), ("catchment, by what it serves", "fill", WEIGHT_RAMP[2]),
                    ("node, sized by its share", "point", NODES)])
        metric_axes(ax, self.nodes.crs.name)
        ax.set_title(f"{len(self.nodes)} density concentration nodes and their catchments")
        return ax


def _density_after(values: dict[str, Any]) -> None:
    check_tiles(values["tiles"], scheduler=values["scheduler"], workers=values["workers"])
    gng_run("n_nodes")(values)


def _streets_rule(name: str, value: Any) -> None:
    if value is not None:
        from urbangng.domains._streets import check_roads  # the street graph's modules load only when given

        check_roads(value, name)


@constrained(weight=WEIGHT, study_area=STUDY_AREA, barriers=BARRIERS,
             balance=Flag(), streets=Rule(_streets_rule, str), after=_density_after)
def concentration_nodes(
    buildings: gpd.GeoDataFrame,
    n_nodes: int,
    *,
    weight: str | ArrayLike | None = "floor_area_m2",
    study_area: Any = None,
    barriers: Any = None,
    balance: bool = True,
    streets: RoadNetwork | None = None,
    random_state: int | np.random.Generator | None = None,
    progress: bool = False,
    tiles: int | str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    **gng_params: Any,
) -> DensityResult:
    """Nodes of density concentration over a built-up area, with their catchments.

    Parameters
    ----------
    buildings : GeoDataFrame
        Building footprints (or parcels), e.g. from :func:`urbangng.load_buildings`.
    n_nodes : int
        Number of nodes, 3 <= n_nodes < the number of distinct centroids of
        buildings with a positive weight (inside the study area). Nodes that
        GNG2D puts on the very point of another (one building with much of
        the weight can pull several) are merged, with a warning, so there
        can be fewer.
    weight : str, array-like or None
        Numeric, non-negative column the nodes follow (default ``floor_area_m2``),
        or one such value per building (a Series aligned to the index, or an
        array in the layer's order: it is added to the buildings as a column
        named after the Series, or ``weight``); None weighs every building
        alike. Missing values count as 0, with a warning.
    study_area : (Multi)Polygon or polygon GeoDataFrame, optional
        The area to tile with catchments; buildings whose centroid lies outside
        it are left out (on its edge counts as in). A shapely polygon is in the
        CRS of ``buildings``; a GeoDataFrame is reprojected from its own.
        Default: the region the buildings' mesh covers
        (``mesh_from(..., clip="auto")``: holes and the built-up limit kept)
        together with the footprints themselves.
    barriers : GeoDataFrame, GeoSeries or shapely geometry, optional
        Rivers, railways, motorways no catchment may reach across (lines or
        polygons, e.g. :func:`urbangng.load_barriers` of an OpenStreetMap
        extract). The buildings' mesh is not made across them
        (:func:`urbangng.mesh_from`), a building is served by the nearest
        node on its side, and a node's catchment stops at them: the part of
        its Voronoi cell across goes to the nearest node there. The study area
        becomes the ground the barriers leave.
    balance : bool
        Move GNG2D's nodes until each serves about the same weight (the
        default): a capacity-constrained Voronoi refinement
        (:func:`urbangng.domains._balance.balance_loads`) that keeps the
        positions of most even nearest-node loads, so the balancing never
        leaves the nodes less balanced than GNG2D did, and, with equal weight
        per node, they still lie denser where the weight is denser. Balanced nodes
        closer than a quarter of their typical spacing (the side of a square
        of the study area over ``n_nodes``) read as one place and are merged
        into one, at their load-weighted mean, serving both loads
        (:func:`~urbangng.domains._catchments.merge_close`; ``n_merged`` says
        how many; the merged node serves more than its share, so ``load_cv``
        may rise a little, and ``gng_load_cv`` stays that of GNG2D's nodes
        before the balancing and the merge). False: GNG2D's nodes as trained.
    streets : RoadNetwork, optional
        The street graph (:func:`urbangng.load_roads`): the share of the
        weight within a 400 m walk of its node along the streets is then
        reported beside the straight-line one.
    random_state : int, Generator or None
        Seed: the same seed gives the same nodes.
    progress : bool
        Show a progress bar during training.
    tiles : int, "auto" or None
        Train GNG2D on this many spatial tiles in parallel on Dask, for a
        region larger than one run should hold (``"auto"``: one tile per
        million buildings), stitched by the seam rule of
        :mod:`urbangng.gng.tiling`; the balancing and the catchments then run
        over all the nodes at once. None or 1: one run.
    scheduler : str, optional
        With ``tiles``: a Dask scheduler's address (default: the current
        client, or a LocalCluster on every core).
    workers : int, optional
        With ``tiles``: the LocalCluster's worker processes (0: in this
        process). The nodes are the same whatever the workers.
    **gng_params
        Other :class:`urbangng.GNG2D` parameters.

    Every parameter is checked first, before the buildings are looked at
    (:func:`check_concentration_parameters`).

    Returns
    -------
    DensityResult
        Its ``metrics``: ``load_cv`` and ``load_gini`` (how evenly the weight
        is spread over the catchments), ``share_within_400m`` (of the weight,
        building centroid to its node), ``mean_distance_m`` (weighted mean
        distance from a building to its node); and the same four figures,
        prefixed ``baseline_``, for the buildings as they are, with no
        concentration: served by as many points spread evenly over the study
        area (:func:`~urbangng.domains._cells.even_points`, each serving
        about the same area), so the load figures are those of the original
        distribution over equal areas and the rebalancing shows as the
        difference; ``n_nodes``, ``n_buildings``, ``weight`` (the weight
        column, or ``"none"``: each alike), ``total_weight``,
        ``study_area_m2``; ``gng_load_cv`` (GNG2D's nodes before the
        balancing); with the balancing, ``n_merged`` (nodes merged into a
        closer neighbour than ``merge_m`` metres); with ``streets``,
        ``share_within_400m_walk`` and ``baseline_share_within_400m_walk`` (the weight whose walk to its node
        is at most 400 m: to the nearest street junction in a straight line,
        along the streets, and from the junction nearest the node to it).
        :attr:`DensityResult.balance_summary` says in a sentence which
        balances better.

    Examples
    --------
    >>> from urbangng import datasets, load_buildings
    >>> from urbangng.domains import concentration_nodes
    >>> homes = load_buildings(datasets.get_path("catastro-tenerife"))
    >>> result = concentration_nodes(homes, 12, weight="dwellings", random_state=0)
    >>> len(result.nodes), result.metrics["n_merged"]  # two balanced nodes in one place merged into one
    (11, 1)
    >>> float(round(result.catchments.area_m2.sum() / result.study_area.area, 6))  # the catchments tile the area
    1.0
    """
    import geopandas as gpd

    tiled = {"tiles": tiles, "scheduler": scheduler, "workers": workers} if tiles is not None else {}
    buildings, weight = with_weight_column(buildings, weight)
    layer = feature_layer(buildings, "buildings")
    values = numeric_column(layer, weight)
    s = serve(layer, values, n_nodes, study_area=study_area, random_state=random_state, progress=progress,
              gng_params={**gng_params, **tiled}, barriers=barriers, balance=balance, what="buildings")
    layer, values, m = s.layer, s.values, len(s.nodes)
    geoms = np.asarray(layer.geometry.values)
    node_cols: dict[str, Any] = {"node_id": s.node_ids, "rank": s.rank, "weight": s.load, "buildings": s.count}
    dwellings = s.node_sum("dwellings")
    if dwellings is not None:
        node_cols["dwellings"] = dwellings
    node_cols["share"] = s.load / s.load.sum()
    nodes_gdf = gpd.GeoDataFrame(node_cols, geometry=shapely.points(s.nodes), crs=layer.crs)

    cell_area = shapely.area(s.cells)
    cut = cut_by_cells(s.cells, geoms)
    footprint = ground_in(cut, geoms)
    cat: dict[str, Any] = {"node_id": s.node_ids, "rank": s.rank, "area_m2": cell_area, "buildings": s.count,
                           "weight": s.load, "footprint_m2": footprint}
    floor_area = optional_column(layer, "floor_area_m2")
    with np.errstate(divide="ignore", invalid="ignore"):
        if floor_area is not None:
            cat["floor_area_m2"] = cut.split(floor_area, geoms)
            cat["far"] = cat["floor_area_m2"] / cell_area
        cat["coverage"] = footprint / cell_area
        if dwellings is not None:
            cat["dwellings_per_ha"] = dwellings / (cell_area / 1e4)
    catchments = gpd.GeoDataFrame(cat, geometry=s.cells, crs=layer.crs)

    even = even_points(s.area, m)
    b_node, b_dist = nearest(s.centroids, even)
    b_load = np.bincount(b_node, weights=values, minlength=m)
    gng_nodes = s.simplification.nodes[s.trained_ids]
    metrics = {
        "n_nodes": m,
        "n_buildings": int(len(layer)),
        "weight": weight or "none",
        "total_weight": float(values.sum()),
        "study_area_m2": float(s.area.area),
        "load_cv": cv(s.load),
        "load_gini": gini(s.load),
        "share_within_400m": float(values[s.distance <= WALK_M].sum() / values.sum()),
        "mean_distance_m": float(np.average(s.distance, weights=values)),
        "baseline_load_cv": cv(b_load),
        "baseline_load_gini": gini(b_load),
        "baseline_share_within_400m": float(values[b_dist <= WALK_M].sum() / values.sum()),
        "baseline_mean_distance_m": float(np.average(b_dist, weights=values)),
        "gng_load_cv": cv(np.bincount(s.nearest_node(gng_nodes), weights=values, minlength=len(gng_nodes))),
        "balanced": bool(balance),
    }
    if balance:
        metrics.update({"n_merged": s.n_merged, "merge_m": s.merge_m})
    if streets is not None:
        walk = walking_distances(streets, layer.crs, s.centroids, s.nodes, s.node)
        b_walk = walking_distances(streets, layer.crs, s.centroids, even, b_node)
        metrics["share_within_400m_walk"] = float(values[walk <= WALK_M].sum() / values.sum())
        metrics["baseline_share_within_400m_walk"] = float(values[b_walk <= WALK_M].sum() / values.sum())
    return DensityResult(nodes_gdf, catchments, s.served_layer(), metrics, s.simplification, s.area)


#: Every parameter of :func:`concentration_nodes` checked without the buildings, as a call would check them.
check_concentration_parameters = parameter_check(concentration_nodes, "check_concentration_parameters")


def balance_sentence(metrics: dict[str, Any]) -> str:
    """Which balances the load better, the nodes or as many points spread evenly, by how much, and why.

    From a :func:`concentration_nodes` result's ``metrics`` (``load_cv``,
    ``baseline_load_cv``, ``gng_load_cv``, ``balanced``).
    """
    ours, even = metrics["load_cv"], metrics["baseline_load_cv"]
    gng, balanced = metrics.get("gng_load_cv", ours), metrics.get("balanced", False)
    figures = f"load CV {ours:.3f} against {even:.3f}"
    if ours <= even:
        better = f"{100 * (1 - ours / even):.0f}% better" if even > 0 else "as well"
        why = (f"the balancing moved GNG2D's nodes (CV {gng:.3f}) until each serves about the same weight, while "
               "evenly spread points each serve the same area, however much weight it holds"
               if balanced and ours < gng else
               "GNG2D put more nodes where the weight is, so each serves a more similar share than equal areas do")
        return f"The nodes balance the load {better} than an even spread ({figures}): {why}."
    if not balanced:
        return (f"An even spread balances the load better than the nodes ({figures}): these are GNG2D's nodes as "
                "trained (balance=False), placed for the least distance to the weight, not for equal loads; "
                "balance=True moves them until each serves about the same weight.")
    return (f"An even spread balances the load better than the nodes ({figures}): the balancing could not even "
            "out the loads further, as a few buildings carry much of the weight and a building is served whole.")


@staged("walking distances")
def walking_distances(
    streets: RoadNetwork, crs: Any, xy: NDArray[np.float64], nodes: NDArray[np.float64], node_of: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Each feature's walk to its node along the streets (m); infinite when that is beyond :data:`WALK_M`.

    A walk goes in a straight line to the nearest point of the nearest
    street, along the streets (either way, whatever their one-way tags), and
    from the nearest point of the street nearest the node to the node; along
    one street when both are on it. Only the largest connected part of the
    street graph is walked: a fragment cut off from it leads nowhere. ``xy`` and ``nodes`` are in ``crs``; the
    streets are reprojected to it. Only the part along the streets is
    searched up to :data:`WALK_M`, so a walk reported finite may still be
    longer than that in all.
    """
    from pyproj import CRS, Transformer
    from scipy.sparse.csgraph import connected_components, dijkstra

    from urbangng.domains._streets import street_arrays

    net = street_arrays(streets)
    lines = net.geometry
    if not CRS.from_user_input(streets.crs).equals(CRS.from_user_input(crs)):
        move = Transformer.from_crs(streets.crs, crs, always_xy=True)
        lines = shapely.transform(lines, lambda c: np.column_stack(move.transform(c[:, 0], c[:, 1])))
    graph = net.matrix(net.length)
    # Walks start and end on the largest connected part of the street graph: a fragment the extract's
    # border or a missing link leaves apart (a footway stub, a courtyard) leads nowhere.
    _, part = connected_components(graph, directed=False)
    main = np.flatnonzero(part[net.u] == np.bincount(part).argmax())
    tree = shapely.STRtree(lines[main])

    def on_street(points: NDArray[np.float64]):
        """Nearest street, the distance to it, and the lengths along it to its u and v ends."""
        geoms = shapely.points(points)
        (_, nearest_main), off = tree.query_nearest(geoms, all_matches=False, return_distance=True)
        edge = main[nearest_main]
        scale = net.length[edge] / np.maximum(shapely.length(lines[edge]), 1e-12)  # to the street's own length
        to_u = shapely.line_locate_point(lines[edge], geoms) * scale
        return edge, off, to_u, net.length[edge] - to_u

    f_edge, f_off, f_u, f_v = on_street(xy)
    n_edge, n_off, n_u, n_v = on_street(nodes)
    walk = np.full(len(xy), np.inf)
    for i in np.unique(node_of):
        mine = np.flatnonzero(node_of == i)
        from_u, from_v = dijkstra(graph, directed=False, indices=[net.u[n_edge[i]], net.v[n_edge[i]]],
                                  limit=WALK_M)
        fu, fv = net.u[f_edge[mine]], net.v[f_edge[mine]]
        along = np.minimum.reduce([f_u[mine] + from_u[fu] + n_u[i], f_v[mine] + from_u[fv] + n_u[i],
                                   f_u[mine] + from_v[fu] + n_v[i], f_v[mine] + from_v[fv] + n_v[i]])
        same = f_edge[mine] == n_edge[i]
        along[same] = np.minimum(along[same], np.abs(f_u[mine][same] - n_u[i]))
        walk[mine] = np.where(along <= WALK_M, f_off[mine] + along + n_off[i], np.inf)
    return walk
