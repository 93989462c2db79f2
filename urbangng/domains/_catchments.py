"""What the planning domains share: a GNG2D run over a layer's features, who serves whom, catchments.

:func:`serve` is the common pipeline of :mod:`~urbangng.domains.density` and
:mod:`~urbangng.domains.acupuncture`: one point per feature (its centroid),
weighted, meshed and clipped to where the features are; GNG2D over that mesh;
each feature then served by its nearest node (the winner rule of GNG2D's
training, so a node serves exactly the signals it would win); and each node's
catchment, its Voronoi cell clipped to the study area, so the catchments tile
the study area and each feature's centroid lies in its node's catchment.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from urbangng._errors import DataError, ParameterError
from urbangng._support.constraints import Rule
from urbangng._support.feedback import warn
from urbangng._support.progress import staged
from urbangng._support.signals import query_on_every_core
from urbangng._support.validation import check_layer
from urbangng._support.weights import read_weights, weight_spec, weight_values
from urbangng.domains._balance import balance_loads, nearest_on_side
from urbangng.domains._cells import voronoi_catchments
from urbangng.loaders.projection import to_metric
from urbangng.mesh.barriers import barrier_geometries, check_barriers, corridor_parts

if TYPE_CHECKING:
    import geopandas as gpd

    from urbangng.simplification import Simplification

log = logging.getLogger(__name__)

POLYGONAL = ("Polygon", "MultiPolygon")
PUNCTUAL = ("Point", "MultiPoint")

#: Balanced nodes closer than this share of their typical spacing over the study area (:func:`typical_spacing`)
#: are one place for a planner: :func:`merge_close` merges them.
MERGE_SHARE_OF_SPACING = 0.25

#: Radius (m) given to a point feature in a default study area, so that a point
#: the mesh leaves out (isolated, clipped away) still lies inside the area.
POINT_RADIUS_M = 1.0


def feature_layer(layer: Any, what: str, kinds: tuple[str, ...] = POLYGONAL) -> gpd.GeoDataFrame:
    """``layer`` as a projected GeoDataFrame of the geometry ``kinds``, or a clear error.

    Invalid polygons are repaired (logged), so the overlays downstream never
    meet a self-crossing ring. The result remembers the layer's own CRS in
    ``attrs["input_crs"]``: a study area given as a bare polygon is in it.
    """
    import geopandas as gpd

    wanted = "polygons (building footprints or parcels)" if kinds == POLYGONAL else "polygons or points"
    layer = check_layer(layer, what, wanted=f"a GeoDataFrame of {wanted}", loader="urbangng.load_buildings")
    layer = layer[~(layer.geometry.isna() | layer.geometry.is_empty)]
    if len(layer) == 0:
        raise DataError(f"{what} has no feature with a geometry")
    found = set(layer.geom_type)
    if not found <= set(kinds):
        raise DataError(f"{what} must be {wanted}, got {', '.join(sorted(found - set(kinds)))}")
    if found & set(POLYGONAL) and found & set(PUNCTUAL):
        raise DataError(f"{what} mixes polygons and points: give one kind of feature")
    geoms = np.asarray(layer.geometry.values)
    invalid = ~shapely.is_valid(geoms)
    if invalid.any():
        log.info("%s: repaired %d invalid geometries", what, int(invalid.sum()))
        geoms = geoms.copy()
        geoms[invalid] = shapely.make_valid(geoms[invalid], method="structure", keep_collapsed=False)
        layer = layer.set_geometry(gpd.GeoSeries(geoms, index=layer.index, crs=layer.crs))
        layer = layer[~layer.geometry.is_empty]
        if len(layer) == 0:
            raise DataError(f"{what}: no feature has a valid geometry left after repair")
    input_crs = layer.crs
    layer = to_metric(layer)
    layer.attrs["input_crs"] = input_crs
    return layer


def optional_column(layer: gpd.GeoDataFrame, column: str) -> NDArray[np.float64] | None:
    """A column reported when present (``dwellings``, ``floor_area_m2``): None if absent or unusable."""
    if column not in layer.columns:
        return None
    try:
        values = np.nan_to_num(np.asarray(layer[column].to_numpy(), dtype=np.float64), nan=0.0,
                               posinf=np.nan, neginf=np.nan)
    except (TypeError, ValueError):
        warn(f"column {column!r} is not numeric: not reported; convert it to numbers to have it reported",
             logger=log)
        return None
    if not np.isfinite(values).all() or (values < 0).any():
        warn(f"column {column!r} has negative or infinite values: not reported; fix or drop those values to "
             "have it reported", logger=log)
        return None
    return values


def numeric_column(layer: gpd.GeoDataFrame, column: str | None, role: str = "weight") -> NDArray[np.float64]:
    """A non-negative numeric column with a positive total (1 per feature when None).

    Read by :func:`urbangng._support.weights.read_weights`: missing values count as
    0, with a warning (log and ``warnings``) that names the column and their number.
    """
    if column is None:
        return np.ones(len(layer))
    return read_weights(layer, column, role=role, logger=log)


def with_weight_column(layer: Any, weight: Any, role: str = "weight") -> tuple[Any, str | None]:
    """``layer`` and a column name for ``weight``: a weight given as values becomes a column of the layer.

    ``weight`` is None or a column name (returned as they are), or one value
    per feature: a pandas Series aligned to the layer's index, or an array of
    ``len(layer)`` values in its order. Values are added to (a copy of) the
    layer as a column named after the Series, or ``role`` (``weight``,
    ``value``), with a numeric suffix if that name is taken, so they follow
    the features through every selection and appear in the output layers.
    They are aligned here and read once, by :func:`numeric_column`, over
    the features that are used (numeric, finite, non-negative, not all zero;
    missing ones count as 0, with a warning).
    A ``layer`` that is not a GeoDataFrame is returned as it is, for
    :func:`feature_layer` to refuse.
    """
    import geopandas as gpd

    if weight is None or isinstance(weight, str) or not isinstance(layer, gpd.GeoDataFrame):
        return layer, weight
    values, _ = weight_values(layer, weight, role=role)
    name = getattr(weight, "name", None)
    candidates = ([name] if isinstance(name, str) and name else []) + [role]
    column = next((c for c in candidates if c not in layer.columns), None)
    i = 1
    while column is None:
        column = f"{role}_{i}" if f"{role}_{i}" not in layer.columns else None
        i += 1
    return layer.assign(**{column: values}), column


def check_gng_run(count_name: str, n_nodes: Any, *, random_state: Any, progress: Any,
                  gng_params: dict[str, Any]) -> None:
    """Check a domain's node count (named ``count_name``), seed, progress flag and GNG2D parameters."""
    from urbangng.gng.estimator import check_gng_parameters
    from urbangng.simplification import check_gng_names

    check_gng_names(gng_params)
    check_gng_parameters(n_nodes, random_state=random_state, progress=progress, count_name=count_name,
                         **gng_params)


def gng_run(count_name: str, *, count: Callable[[dict[str, Any]], Any] | None = None,
            gng_params: Callable[[dict[str, Any]], dict[str, Any]] | None = None) -> Callable[[dict[str, Any]], None]:
    """The after-check of a planning use that trains GNG2D (:func:`urbangng._support.constraints.constrained`).

    It checks the node count ``count_name`` (``count(values)``, default the
    call's own) with the seed, the progress flag and GNG2D's parameters
    (``gng_params(values)``, default the call's own ``**gng_params``), as
    :func:`check_gng_run` does.
    """
    def after(values: dict[str, Any]) -> None:
        n = count(values) if count is not None else values[count_name]
        params = gng_params(values) if gng_params is not None else values["gng_params"]
        check_gng_run(count_name, n, random_state=values.get("random_state"),
                      progress=values.get("progress", False), gng_params=params)

    return after


#: A study area's kind, checked before it is read (:func:`check_study_area`).
STUDY_AREA = Rule(lambda _, value: check_study_area(value), str)
#: Corridors no catchment reaches across: their kind, checked before they are read.
BARRIERS = Rule(lambda _, value: check_barriers(value), str)
#: A weight: a column name, one value per feature, or None (:func:`urbangng._support.weights.weight_spec`).
WEIGHT = Rule(weight_spec, str)


def default_study_area(region: shapely.Geometry, layer: gpd.GeoDataFrame) -> shapely.Geometry:
    """The mesh's covered region together with the features' own ground.

    Only the features not inside the region are dissolved into it, so this
    costs little even for a city's footprints (the region already holds most).
    """
    geoms = np.asarray(layer.geometry.values)
    if layer.geom_type.iloc[0] in PUNCTUAL:
        geoms = shapely.buffer(geoms, POINT_RADIUS_M)
    shapely.prepare(region)
    outside = geoms[~shapely.contains_properly(region, geoms)]
    return shapely.union(region, shapely.union_all(outside)) if len(outside) else region


def given_study_area(layer: gpd.GeoDataFrame, study_area: Any) -> shapely.Geometry:
    """A study area the user gave, in the (projected) layer's CRS, valid, checked to meet the layer.

    A GeoDataFrame or GeoSeries is reprojected from its own CRS; a bare
    shapely polygon is taken to be in the CRS of the layer as it was given
    (``layer.attrs["input_crs"]``, see :func:`feature_layer`).
    """
    import geopandas as gpd

    input_crs = layer.attrs.get("input_crs", layer.crs)
    check_study_area(study_area)
    if isinstance(study_area, (gpd.GeoDataFrame, gpd.GeoSeries)):
        if study_area.crs is None:
            raise DataError("the study area has no CRS: set it first, e.g. area.set_crs('EPSG:25830')")
        series = study_area.geometry.to_crs(layer.crs)
    elif isinstance(study_area, shapely.Geometry):
        series = gpd.GeoSeries([study_area], crs=input_crs).to_crs(layer.crs)
    else:
        series = None
    kinds = set(series.geom_type) if series is not None and len(series) else {"nothing"}
    if series is None or not kinds <= set(POLYGONAL):
        got = type(study_area).__name__ if series is None else ", ".join(sorted(kinds))
        raise ParameterError(
            f"study_area must be a shapely (Multi)Polygon in the layer's CRS ({input_crs}) or a polygon "
            f"GeoDataFrame, got {got}"
        )
    area = shapely.union_all(shapely.make_valid(np.asarray(series.values), method="structure"))
    if shapely.get_type_id(area) not in (3, 6) or area.area <= 0:
        raise ParameterError("study_area covers no area: give a polygon with a positive area")
    shapely.prepare(area)
    if not shapely.intersects(area, np.asarray(layer.geometry.values)).any():
        raise DataError(f"the study area does not intersect the layer: check that it is in the layer's CRS "
                        f"({input_crs})")
    return area


def check_study_area(study_area: Any) -> None:
    """Check a study area's kind without reading it: None, a shapely (Multi)Polygon, a GeoDataFrame or GeoSeries.

    What needs the layer (its CRS, that the area meets it) is checked by
    :func:`given_study_area`.
    """
    import geopandas as gpd

    if study_area is None or isinstance(study_area, gpd.GeoSeries):
        return
    if isinstance(study_area, gpd.GeoDataFrame):
        check_layer(study_area, "study_area", wanted="a polygon GeoDataFrame")
        return
    if isinstance(study_area, shapely.Geometry):
        if shapely.get_type_id(study_area) in (3, 6):
            return
        got = study_area.geom_type
    else:
        got = type(study_area).__name__
    raise ParameterError(
        f"study_area must be a shapely (Multi)Polygon in the layer's CRS or a polygon GeoDataFrame, got {got}"
        + (": read the file first, e.g. with urbangng.read_layer(path)" if isinstance(study_area, str) else "")
    )


def nearest(xy: NDArray[np.float64], nodes: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The nearest node of each point (KD-tree) and the distance to it."""
    dist, idx = query_on_every_core(cKDTree(nodes), xy)
    return idx.astype(np.int64), dist


def ranks(load: NDArray[np.float64]) -> NDArray[np.int64]:
    """1 for the largest load, 2 for the next...; ties by node order."""
    rank = np.empty(len(load), np.int64)
    rank[np.argsort(-load, kind="stable")] = np.arange(1, len(load) + 1)
    return rank


@dataclass(frozen=True, eq=False)
class Service:
    """A GNG2D run over a layer's features, and which node serves which feature.

    Attributes
    ----------
    layer : GeoDataFrame
        The features kept (centroid inside the study area), projected.
    values : ndarray (F,)
        Weight of each feature.
    centroids : ndarray (F, 2)
        One point per feature, as meshed.
    area : shapely Geometry
        The study area the catchments tile.
    simplification : Simplification
        The GNG2D run.
    node_ids : ndarray (M,)
        The serving nodes: the simplification's nodes, except any that sit on
        the very point of an earlier one (merged into it).
    xy : ndarray (M, 2)
        Their positions: the simplification's, or where the load balancing
        moved them (``serve(..., balance=True)``).
    sides : ndarray of shapely Geometry or None
        With barriers, the pieces of ground between them (none is served
        across).
    n_merged, merge_m : int, float
        With the balancing: how many nodes were merged into a neighbour
        closer than ``merge_m`` metres (:func:`merge_close`).
    trained_ids : ndarray
        The simplification's distinct nodes before any merge (``node_ids`` after it).
    node, distance : ndarray (F,)
        Each feature's serving node (the nearest) and the distance to it.
    load, count : ndarray (M,)
        Weight and number of features each node serves.
    rank : ndarray (M,)
        1 for the node serving the most weight (:func:`ranks`).
    cells : ndarray (M,) of shapely Geometry
        Each node's catchment.
    """

    layer: gpd.GeoDataFrame
    values: NDArray[np.float64]
    centroids: NDArray[np.float64]
    area: shapely.Geometry
    simplification: Simplification = field(repr=False)
    node_ids: NDArray[np.int64]
    node: NDArray[np.int64]
    distance: NDArray[np.float64]
    load: NDArray[np.float64]
    count: NDArray[np.int64]
    rank: NDArray[np.int64]
    cells: NDArray[np.object_]
    xy: NDArray[np.float64]
    sides: NDArray[np.object_] | None = None
    n_merged: int = 0
    merge_m: float = 0.0
    trained_ids: NDArray[np.int64] | None = None

    def nearest_node(self, nodes: NDArray[np.float64]) -> NDArray[np.int64]:
        """Each feature's nearest of ``nodes`` on its own side of the barriers: the rule that serves it."""
        from urbangng.domains._balance import nearest_on_side

        if self.sides is None:
            return nearest(self.centroids, nodes)[0]
        return nearest_on_side(self.centroids, nodes, 1, _part_of(self.centroids, self.sides),
                               _part_of(nodes, self.sides))[1][:, 0]

    @property
    def nodes(self) -> NDArray[np.float64]:
        """Positions of the serving nodes, (M, 2)."""
        return self.xy

    def served_layer(self) -> gpd.GeoDataFrame:
        """The features with the ``node_id`` and ``node_rank`` of the node serving each."""
        return self.layer.assign(node_id=self.node_ids[self.node], node_rank=self.rank[self.node])

    def node_sum(self, column: str) -> NDArray[np.float64] | None:
        """An optional numeric column's total over the features each node serves.

        None, with a warning, when the column is not a usable count (not
        numeric, negative or infinite); missing values count as 0.
        """
        values = optional_column(self.layer, column)
        return None if values is None else np.bincount(self.node, weights=values, minlength=len(self.node_ids))


def serve(
    layer: gpd.GeoDataFrame,
    values: NDArray[np.float64],
    n_nodes: int,
    *,
    study_area: Any,
    random_state: Any,
    progress: bool,
    gng_params: dict[str, Any],
    count_name: str = "n_nodes",
    barriers: Any = None,
    balance: bool = False,
    what: str = "features",
) -> Service:
    """Train GNG2D on the features' weighted mesh and let the nodes serve the features.

    The default study area (``study_area=None``) is the region the mesh covers
    (``mesh_from(..., clip="auto")``: holes and the built-up limit kept)
    together with the features' own ground, so no feature is left outside.
    A given study area clips the mesh and leaves out the features whose
    centroid lies outside it. ``count_name`` names ``n_nodes`` in errors.
    With ``barriers`` (see :func:`urbangng.mesh_from`), the mesh is not
    made across them, and neither the service nor the catchments reach
    across (:func:`served_within_parts`); the study area is then the ground
    the barriers leave. With ``balance``, the nodes are then moved until
    their loads are as even as the refinement finds
    (:func:`urbangng.domains._balance.balance_loads`, on each node's own side
    of the barriers).
    """
    from urbangng.mesh.layers import mesh_from
    from urbangng.metrics import covered_region
    from urbangng.simplification import simplify

    centroids = shapely.get_coordinates(shapely.centroid(np.asarray(layer.geometry.values)))
    if study_area is not None:
        area = given_study_area(layer, study_area)
        # On the boundary counts as inside: adjacent study areas may then share a feature, none loses it.
        inside = shapely.intersects_xy(area, centroids[:, 0], centroids[:, 1])
        if not inside.any():
            raise DataError("no feature's centroid lies in the study area: give an area that contains features")
        if not (values[inside] > 0).any():
            raise DataError("every feature in the study area weighs 0: nothing to serve")
        if not inside.all():
            log.info("study area: %d of %d features lie outside and are left out", int((~inside).sum()), len(inside))
        layer, values, centroids = layer[inside], values[inside], centroids[inside]
    _check_enough(layer, centroids, values, n_nodes, count_name, what)
    # The weights were read once, above: they reach the mesh as the array they are.
    mesh = mesh_from(layer, weight=values, clip="auto" if study_area is None else area, barriers=barriers)
    if study_area is None:
        area = default_study_area(covered_region(mesh), layer)
    try:
        result = simplify(mesh, n_nodes, random_state=random_state, progress=progress, **gng_params)
    except ParameterError as exc:  # name the count as the caller's signature does
        message = str(exc)
        if count_name != "n_nodes" and message.startswith("n_nodes "):
            raise ParameterError(count_name + message.removeprefix("n_nodes")) from None
        raise
    # A feature carrying much of the weight can pull several nodes onto its very
    # point: they are one node as far as serving goes (a Voronoi cell needs distinct sites).
    _, first = np.unique(result.nodes, axis=0, return_index=True)
    node_ids = np.sort(first)
    if len(node_ids) < len(result.nodes):
        warn(f"GNG2D put {len(result.nodes) - len(node_ids)} node(s) on the point of another (a feature with "
             f"much of the weight): {len(node_ids)} distinct nodes of the {len(result.nodes)} asked serve the "
             "features; ask for fewer nodes to have each serve on its own", logger=log)
    nodes = result.nodes[node_ids]
    trained_ids = node_ids  # before any merge: GNG2D's own distinct nodes
    merge_m, n_merged = 0.0, 0
    if barriers is None:
        if balance:
            merge_m = MERGE_SHARE_OF_SPACING * typical_spacing(area, len(nodes))
            nodes, node_ids = balanced_apart(centroids, values, nodes, node_ids, merge_m, area=area)
            n_merged = len(trained_ids) - len(node_ids)
        node, dist = nearest(centroids, nodes)
        cells = voronoi_catchments(nodes, area)
    else:
        ground = barrier_geometries(barriers, layer.crs)
        area = shapely.union_all(corridor_parts(area, ground))
        # The sides of the barriers: open ground between two features is no barrier, so the sides are cut
        # from the hull of everything, not from the study area (whose own gaps can be passed).
        hull = shapely.convex_hull(shapely.union_all([area, shapely.multipoints(nodes)]))
        sides = corridor_parts(hull, ground)
        if balance:
            merge_m = MERGE_SHARE_OF_SPACING * typical_spacing(area, len(nodes))
            nodes, node_ids = balanced_apart(centroids, values, nodes, node_ids, merge_m, area=area, sides=sides)
            n_merged = len(trained_ids) - len(node_ids)
        node, dist, cells = served_within_parts(centroids, nodes, area, sides)
    m = len(nodes)
    load = np.bincount(node, weights=values, minlength=m)
    return Service(
        layer=layer, values=values, centroids=centroids, area=area, simplification=result, node_ids=node_ids,
        node=node, distance=dist, load=load, count=np.bincount(node, minlength=m), rank=ranks(load),
        cells=cells, xy=nodes, sides=None if barriers is None else sides, n_merged=n_merged, merge_m=merge_m,
        trained_ids=trained_ids,
    )


@staged("balance")
def balanced_apart(centroids: NDArray[np.float64], values: NDArray[np.float64], nodes: NDArray[np.float64],
                   node_ids: NDArray[np.int64], merge_m: float, *, area: shapely.Geometry,
                   sides: NDArray[np.object_] | None = None) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The nodes balanced (:func:`balance_loads`), then those closer than ``merge_m`` merged: positions and ids.

    Balancing again after a merge would only gather the others where the merged one was (the weight that drew
    two nodes there is still there), so a merged node keeps both shares.
    """
    if sides is None:
        nodes = balance_loads(centroids, values, nodes)
        keep, nodes = merge_close(nodes, centroids, values, merge_m, area=area)
    else:
        nodes = balance_loads(centroids, values, nodes, side_of_feature=_part_of(centroids, sides),
                              side_of=lambda xy: _part_of(xy, sides))
        keep, nodes = merge_close(nodes, centroids, values, merge_m, side=_part_of(nodes, sides), area=area)
    return nodes, node_ids[keep]


def typical_spacing(area: shapely.Geometry, n: int) -> float:
    """The typical spacing of ``n`` nodes over ``area``: the side of a square of the area over their number.

    (Not the nodes' own distances: where much weight lies, the balancing gathers several, and their spacing
    there is what is judged.)
    """
    return float(np.sqrt(area.area / max(n, 1)))


def merge_close(nodes: NDArray[np.float64], centroids: NDArray[np.float64], values: NDArray[np.float64],
                distance_m: float, *, side: NDArray[np.int64] | None = None, area: shapely.Geometry | None = None
                ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Nodes closer than ``distance_m`` merged into one, at their load-weighted mean: which are kept, and where.

    The balancing can leave two nodes a few dozen metres apart where much
    weight lies (a dense block takes two nodes' share): they read as one place,
    so they become one node, serving both loads. Chains of close nodes merge
    whole; with ``side`` (each node's side of the barriers) only nodes on one
    side merge. A mean that falls outside ``area`` (a bend of the study area)
    takes the place of the group's heaviest node instead. Returns the index of
    the first node of each group, in order, and the groups' positions.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(nodes)
    pairs = cKDTree(nodes).query_pairs(distance_m, output_type="ndarray")
    if side is not None and len(pairs):
        pairs = pairs[side[pairs[:, 0]] == side[pairs[:, 1]]]
    if not len(pairs):
        return np.arange(m), nodes
    _, group = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m)),
                                    directed=False)
    load = np.bincount(nearest(centroids, nodes)[0], weights=values, minlength=m) + 1e-12
    total = np.bincount(group, weights=load)
    xy = np.column_stack([np.bincount(group, weights=nodes[:, k] * load) / total for k in (0, 1)])
    if area is not None:
        outside = np.flatnonzero(~shapely.intersects_xy(area, xy[:, 0], xy[:, 1]))
        for g in outside:
            members = np.flatnonzero(group == g)
            xy[g] = nodes[members[np.argmax(load[members])]]
    first = np.full(group.max() + 1, m, np.int64)
    np.minimum.at(first, group, np.arange(m))
    order = np.argsort(first)
    log.info("merged %d balanced nodes into a neighbour closer than %.0f m: %d nodes", m - len(first), distance_m,
             len(first))
    return first[order], xy[order]


def _check_enough(layer: Any, centroids: NDArray[np.float64], values: NDArray[np.float64], n_nodes: Any,
                  count_name: str, what: str) -> None:
    """More distinct places of positive weight than nodes, or an error that says what the layer is."""
    from urbangng._support.points import count_distinct, has_more_distinct

    if not isinstance(n_nodes, (int, np.integer)) or has_more_distinct(centroids[values > 0], int(n_nodes)):
        return
    n, d = len(layer), count_distinct(centroids[values > 0])
    outline = (" A single polygon is more likely the outline of the area: give it as the study area (--study-area), "
               f"and the {what} as the input." if n == 1 else "")
    raise ParameterError(f"{count_name}={int(n_nodes)} needs more than {int(n_nodes)} distinct places of positive "
                         f"weight, and the {what} layer has {n:,} feature{'s' if n != 1 else ''} ({d:,} such "
                         f"place{'s' if d != 1 else ''}): ask for fewer, or give a layer with more {what}.{outline}")


@staged("catchments")
def served_within_parts(
    centroids: NDArray[np.float64], nodes: NDArray[np.float64], area: shapely.Geometry, sides: NDArray[np.object_]
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.object_]]:
    """Each feature's node and the catchments tiling ``area``, none reaching across a barrier.

    ``sides`` are the pieces the barriers cut the ground into
    (:func:`urbangng.mesh.barriers.corridor_parts`). A feature is served by the
    nearest node on its own side; each node's Voronoi cell is cut by the
    sides, and a piece of it across a barrier from the node is shared out by
    the Voronoi cells of the nodes on that side, so a feature always lies in
    the catchment of the node serving it. A side with no node is served from
    across (by the nearest node): it must be served by something.
    """
    side_of_node, side_of_feature = _part_of(nodes, sides), _part_of(centroids, sides)
    dist, node = (a[:, 0] for a in nearest_on_side(centroids, nodes, 1, side_of_feature, side_of_node))
    members_of = {side: np.flatnonzero(side_of_node == side) for side in np.unique(side_of_node)}
    cells = voronoi_catchments(nodes, area)
    cell, side = shapely.STRtree(sides).query(cells, predicate="intersects")
    pieces = shapely.intersection(cells[cell], sides[side])
    keep = shapely.area(pieces) > 0
    cell, side, pieces = cell[keep], side[keep], pieces[keep]
    # A piece across a barrier from its node is shared out by the Voronoi cells of the nodes on its own
    # side: the same nearest-node-on-its-side rule that serves the features there.
    across = (side_of_node[cell] != side) & np.isin(side, list(members_of))
    owner, parts = list(cell[~across]), list(pieces[~across])
    for s in np.unique(side[across]):
        members = members_of[s]
        ground = shapely.union_all(pieces[across & (side == s)])
        if len(members) == 1:
            owner.append(members[0])
            parts.append(ground)
            continue
        shares = voronoi_catchments(nodes[members], ground)
        kept = shapely.area(shares) > 0
        owner.extend(members[kept])
        parts.extend(shares[kept])
    owner_arr, parts_arr = np.asarray(owner, dtype=np.int64), np.asarray(parts, dtype=object)
    out = np.empty(len(nodes), dtype=object)
    for i in range(len(nodes)):
        mine = parts_arr[owner_arr == i]
        out[i] = shapely.union_all(mine) if len(mine) else shapely.Polygon()
    return node, dist, out


def _part_of(xy: NDArray[np.float64], parts: NDArray[np.object_]) -> NDArray[np.int64]:
    """The piece each point lies in; for a point on a barrier's own ground, the nearest piece."""
    points = shapely.points(xy)
    _, part = shapely.STRtree(parts).query_nearest(points, all_matches=False)
    return part.astype(np.int64)


