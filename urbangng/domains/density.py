"""Urban density: new nodes where a sprawling built-up area's density should concentrate.

GNG2D over the mesh of the building centroids, signals weighted by floor area
(or any weight), places ``n_nodes`` nodes where the weight is, denser where it
is denser, while the mesh keeps the area's limits. Each node then serves the
buildings nearest to it; its catchment is its Voronoi cell clipped to the
study area, so the catchments tile the study area and every building is served
by exactly one node.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from urbangng._validation import weight_spec
from urbangng.barriers import check_barriers
from urbangng.domains._catchments import (
    check_gng_run,
    check_study_area,
    cut_by_cells,
    cv,
    even_points,
    feature_layer,
    gini,
    ground_in,
    nearest,
    numeric_column,
    optional_column,
    serve,
    with_weight_column,
)
from urbangng.results import LayeredResult
from urbangng.simplification import Simplification

if TYPE_CHECKING:
    import geopandas as gpd
    from matplotlib.axes import Axes
    from numpy.typing import ArrayLike

__all__ = ["DensityResult", "concentration_nodes", "check_concentration_parameters", "WALK_M"]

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

    def plot(self, ax: Axes | None = None) -> Axes:
        """Catchments shaded by the weight they serve, nodes sized by it, north up, in metres."""
        from urbangng.palette import CMAPS, NODES, WEIGHT_RAMP
        from urbangng.plot import get_axes, metric_axes, plot_mesh

        ax = get_axes(ax)
        plot_mesh(self.simplification.original, ax, linewidth=0.2, alpha=0.5)  # the input, faint
        self.catchments.plot(ax=ax, column="weight", cmap=CMAPS[WEIGHT_RAMP], alpha=0.55, edgecolor="white",
                             linewidth=0.6, legend=True, legend_kwds={"label": "weight served", "shrink": 0.6})
        size = 20 + 180 * self.nodes["share"] / max(self.nodes["share"].max(), 1e-12)
        self.nodes.plot(ax=ax, color=NODES, markersize=size, edgecolor="black", linewidth=0.4)
        metric_axes(ax, self.nodes.crs.name)
        ax.set_title(f"{len(self.nodes)} density concentration nodes and their catchments")
        return ax


def concentration_nodes(
    buildings: gpd.GeoDataFrame,
    n_nodes: int,
    *,
    weight: str | ArrayLike | None = "floor_area_m2",
    study_area: Any = None,
    barriers: Any = None,
    random_state: int | np.random.Generator | None = None,
    progress: bool = False,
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
    random_state : int, Generator or None
        Seed: the same seed gives the same nodes.
    progress : bool
        Show a progress bar during training.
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
        area (:func:`~urbangng.domains._catchments.even_points`, each serving
        about the same area), so the load figures are those of the original
        distribution over equal areas and the rebalancing shows as the
        difference; ``n_nodes``, ``n_buildings``, ``total_weight``,
        ``study_area_m2``.

    Examples
    --------
    >>> from urbangng import datasets, load_buildings
    >>> from urbangng.domains import concentration_nodes
    >>> homes = load_buildings(datasets.get_path("catastro-tenerife"))
    >>> result = concentration_nodes(homes, 12, weight="dwellings", random_state=0)
    >>> len(result.nodes), float(round(result.catchments.area_m2.sum() / result.study_area.area, 6))
    (12, 1.0)
    """
    import geopandas as gpd

    check_concentration_parameters(n_nodes, weight=weight, study_area=study_area, barriers=barriers,
                                   random_state=random_state, progress=progress, **gng_params)
    buildings, weight = with_weight_column(buildings, weight)
    layer = feature_layer(buildings, "buildings")
    values = numeric_column(layer, weight)
    s = serve(layer, values, n_nodes, study_area=study_area, random_state=random_state, progress=progress,
              gng_params=gng_params, barriers=barriers)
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

    b_node, b_dist = nearest(s.centroids, even_points(s.area, m))
    b_load = np.bincount(b_node, weights=values, minlength=m)
    metrics = {
        "n_nodes": m,
        "n_buildings": int(len(layer)),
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
    }
    return DensityResult(nodes_gdf, catchments, s.served_layer(), metrics, s.simplification, s.area)


def check_concentration_parameters(
    n_nodes: int,
    *,
    weight: str | ArrayLike | None = "floor_area_m2",
    study_area: Any = None,
    barriers: Any = None,
    random_state: int | np.random.Generator | None = None,
    progress: bool = False,
    **gng_params: Any,
) -> None:
    """Check every parameter of :func:`concentration_nodes` without the buildings.

    Takes its keywords (all but ``buildings``), so a caller can check them
    before it reads any data: ``n_nodes`` (an integer >= 3), ``weight`` (a
    column name, one value per building, or None), the kind of
    ``study_area`` and of ``barriers``, ``random_state``, ``progress`` and the GNG2D parameters
    (see :func:`urbangng.simplification.check_simplify_parameters`).

    Raises
    ------
    ParameterError
        Naming the parameter, its value and what it must be.
    """
    weight_spec("weight", weight)
    check_study_area(study_area)
    check_barriers(barriers)
    check_gng_run("n_nodes", n_nodes, random_state=random_state, progress=progress, gng_params=gng_params)
