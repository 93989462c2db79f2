"""Meshes from planners' layers: points, building footprints, parcels.

:func:`mesh_from` is the one call from a projected layer to a weighted,
clipped :class:`~urbangng.mesh.triangles.TriangleMesh`.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import shapely
from scipy.spatial import cKDTree

from urbangng._errors import DataError, ParameterError
from urbangng._support import resources
from urbangng._support.progress import staged
from urbangng._support.signals import query_on_every_core
from urbangng._support.validation import check_choice, check_layer, check_number
from urbangng._support.weights import read_weights, weight_spec
from urbangng.loaders.projection import to_metric
from urbangng.loaders.roads import ROAD_CLASS_WEIGHTS
from urbangng.mesh.barriers import barrier_geometries, check_barriers, crossed_triangles
from urbangng.mesh.triangles import TriangleMesh, longest_edges

if TYPE_CHECKING:
    import geopandas as gpd
    from numpy.typing import ArrayLike

    from urbangng.loaders.roads import RoadNetwork

__all__ = ["mesh_from", "centroids", "check_mesh_parameters", "clip_mask", "AUTO_CLIP_FACTOR", "AUTO_CLIP_NEIGHBOUR",
           "ROAD_CLASS_WEIGHTS"]

# ROAD_CLASS_WEIGHTS (the importance of a street by its OSM highway class, for
# weight="road_class") lives with the street model in urbangng.loaders.roads.

log = logging.getLogger(__name__)

#: clip="auto" drops a triangle whose longest edge exceeds AUTO_CLIP_FACTOR times
#: the local point spacing of its corners: the largest of their distances to
#: their AUTO_CLIP_NEIGHBOUR-th nearest point. Measured on random points in an
#: annulus (the hole must stay, nothing else may open) and on synthetic_city's
#: 120 m river: the nearest neighbour alone is too noisy (209 spurious holes in
#: the annulus at factor 3); the 8th neighbour at factor 2 leaves just the true
#: hole, covers 97% of the annulus and keeps the river open from 40,000 points.
AUTO_CLIP_FACTOR = 2.0
AUTO_CLIP_NEIGHBOUR = 8


@staged("mesh")
def mesh_from(
    layer: gpd.GeoDataFrame | RoadNetwork,
    *,
    points: Literal["centroid", "vertices", "nodes"] | None = None,
    weight: str | ArrayLike | None = None,
    clip: Any = "auto",
    max_edge: float | None = None,
    densify: float | None = None,
    barriers: Any = None,
) -> TriangleMesh:
    """Delaunay mesh of a layer's features, weighted and clipped to where they are.

    Parameters
    ----------
    layer : GeoDataFrame or RoadNetwork
        Points or polygons (buildings, parcels), e.g. from
        :func:`urbangng.load_buildings`, or a street network from
        :func:`urbangng.load_roads`. A layer that is not in a metric CRS is
        reprojected to its local UTM zone (logged).
    points : {"centroid", "vertices", "nodes"}, optional
        Mesh points. Layers: one per feature (``"centroid"``, the default; a
        point feature is itself) or every vertex of every feature. Roads:
        ``"nodes"`` (the default and only choice), the street graph's junctions
        and dead ends, plus points every ``densify`` metres along the streets.
    weight : str or array-like, optional
        Layers: a numeric, non-negative column (e.g. ``floor_area_m2``,
        ``dwellings``), or one such value per feature: a pandas Series
        aligned to the layer's index, or an array of ``len(layer)`` values in
        the layer's order. Missing values (NaN) count as 0, with a warning
        that says how many. With ``points="vertices"`` a feature's weight is shared
        equally by its vertices, so the total weight stays that of the layer.
        Roads: ``"road_class"`` (:data:`ROAD_CLASS_WEIGHTS`) or a numeric edge
        attribute, read from :attr:`urbangng.RoadNetwork.streets` (a two-way
        street counts once); each street segment's weight is shared by its two end nodes,
        so junctions of main roads weigh the most, and a densified point
        carries the weight of its street.
    clip : "auto", polygon or None
        ``"auto"`` drops every triangle whose longest edge is more than
        ``AUTO_CLIP_FACTOR`` (2) times the local point spacing of its corners:
        the largest distance from one of them to its ``AUTO_CLIP_NEIGHBOUR``-th
        (8th) nearest point. A gap narrower than the points' own spacing is
        not a hole and stays meshed.
        Parks, water and the town edge then stay empty, and the mesh keeps its
        holes and concavities while sparse outskirts stay meshed. A shapely
        (Multi)Polygon keeps only the triangles whose centroid lies in it (in
        the layer's CRS after reprojection). ``None`` keeps the whole Delaunay
        triangulation (the convex hull).
    max_edge : float, optional
        Also drop triangles with an edge longer than this, in metres.
    densify : float, optional
        Roads only: also put a mesh point every ``densify`` metres along each
        street; at least 0.1 m (:data:`urbangng._support.resources.DENSIFY_MIN_M`). A
        spacing that would put more points on the streets than the memory
        holds (about 1 KiB each, :data:`urbangng._support.resources.DENSIFY_BYTES_PER_POINT`)
        is refused before any is made, with the smallest spacing that fits.
    barriers : GeoDataFrame, GeoSeries or shapely geometry, optional
        Corridors the mesh must not bridge: rivers, railways, motorways, as
        lines or polygons (a layer in its own CRS, reprojected; a bare
        geometry in the mesh's CRS). Every triangle whose interior a barrier
        crosses is dropped, except, for a street network, the triangles that
        touch a street crossing the barrier (a bridge, to its two ends): there
        the data says the corridor is crossed (:mod:`urbangng.mesh.barriers`). Without
        barriers, a corridor narrower than about 1.5 times the points'
        spacing looks like any other gap between points and stays meshed
        (measured in docs/quality.md).

    Returns
    -------
    TriangleMesh

    Raises
    ------
    ParameterError
        A bad parameter (:func:`check_mesh_parameters`, called first), or a
        ``densify`` too fine for the memory.
    DataError
        ``layer`` is not a GeoDataFrame or RoadNetwork, has no geometry, or
        bad weights.

    Examples
    --------
    >>> from urbangng import datasets, mesh_from
    >>> mesh = mesh_from(datasets.synthetic_city(5_000, seed=0), weight="floor_area_m2")
    >>> mesh.weights is not None
    True
    """
    from urbangng.loaders.roads import RoadNetwork

    roads = isinstance(layer, RoadNetwork)
    check_mesh_parameters(points=points, weight=weight, clip=clip, max_edge=max_edge, densify=densify, roads=roads,
                          barriers=barriers)
    if roads:
        xy, w, crs = _road_points(layer, weight, densify)
    else:
        layer = check_layer(layer, "layer", wanted="a GeoDataFrame or a RoadNetwork")
        xy, w, crs = _layer_points(to_metric(layer), points or "centroid", weight)
    mesh = TriangleMesh.from_points(xy, crs=crs, weights=w, max_edge=max_edge)
    keep, _ = clip_mask(mesh, clip)
    if not keep.all():
        log.info("clip=%s dropped %d of %d triangles", "auto" if isinstance(clip, str) else "polygon",
                 int((~keep).sum()), len(keep))
    if barriers is not None:
        streets = np.asarray(layer.streets.geometry.values) if roads else None
        crossed = crossed_triangles(mesh.points, mesh.triangles, barrier_geometries(barriers, mesh.crs), streets)
        log.info("barriers dropped %d of %d triangles", int((crossed & keep).sum()), len(keep))
        keep &= ~crossed
    if not keep.all():
        if not keep.any():
            raise DataError("clipping removed every triangle: the study area misses the layer"
                            + (", or the barriers cross every triangle" if barriers is not None else ""))
        mesh = TriangleMesh(mesh.points, mesh.triangles[keep], mesh.crs, mesh.weights, mesh.input_vertex)
    return mesh


def check_mesh_parameters(
    *,
    points: Literal["centroid", "vertices", "nodes"] | None = None,
    weight: str | ArrayLike | None = None,
    clip: Any = "auto",
    max_edge: float | None = None,
    densify: float | None = None,
    roads: bool | None = None,
    barriers: Any = None,
) -> None:
    """Check every parameter of :func:`mesh_from` without the layer; raise ParameterError on the first bad one.

    Takes the keywords of :func:`mesh_from`, so a caller can check them
    before it reads any data, plus ``roads``: True when the layer will be a
    street network, False when a GeoDataFrame, None when not known yet (then
    the checks that depend on it, ``points`` and ``densify``, are left for
    :func:`mesh_from`). What needs the data is checked there: the weight
    column, an array's length, and ``densify`` against the streets' length
    and the memory.

    Raises
    ------
    ParameterError
        Naming the parameter, its value and what it must be.

    Examples
    --------
    >>> from urbangng.mesh.layers import check_mesh_parameters
    >>> check_mesh_parameters(weight="road_class", densify=20.0, roads=True)
    >>> check_mesh_parameters(densify=0, roads=True)
    Traceback (most recent call last):
    ...
    urbangng._errors.ParameterError: densify must be a positive spacing in metres, got 0
    """
    if roads is None:
        check_choice("points", points, ("centroid", "vertices", "nodes"), none=True)
    elif roads:
        check_choice("points", points, ("nodes",), none=True,
                     what="'nodes' (a road network is meshed at its nodes) or None")
    else:
        check_choice("points", points, ("centroid", "vertices"), none=True,
                     what="'centroid' or 'vertices' for a layer (or None: 'centroid')")
    if roads:
        weight_spec("weight of a road network", weight, arrays=False,
                    what="'road_class', the name of a numeric edge attribute or None",
                    hint="set the values as an edge attribute of roads.graph first")
    else:
        weight_spec("weight", weight)
    _check_clip(clip)
    check_barriers(barriers)
    check_number("max_edge", max_edge, low=0.0, low_open=True, none=True, what="a positive length in metres")
    check_number("densify", densify, low=0.0, low_open=True, none=True, what="a positive spacing in metres")
    if densify is not None and densify < resources.DENSIFY_MIN_M:
        raise ParameterError(
            f"densify={densify!r} is finer than street geometries mean anything (OSM stores coordinates to about "
            f"1 cm and draws streets to about a metre): use a spacing of at least {resources.DENSIFY_MIN_M:g} m"
        )
    if roads is False and densify is not None:
        raise ParameterError(f"densify applies to road networks only, got densify={densify!r} for a layer: "
                             "drop it, or mesh a street network from load_roads")


def _check_clip(clip: Any) -> None:
    if clip is None or (isinstance(clip, str) and clip == "auto"):
        return
    if isinstance(clip, str):
        raise ParameterError(f"clip must be 'auto', a polygon or None, got {clip!r}")
    if isinstance(clip, shapely.Geometry) and shapely.get_type_id(clip) in (3, 6):
        return
    raise ParameterError(f"clip must be 'auto', a shapely (Multi)Polygon or None, got {type(clip).__name__}")


def _layer_points(layer: gpd.GeoDataFrame, points: str, weight: str | ArrayLike | None):
    geoms = np.asarray(layer.geometry.values)
    present = ~(shapely.is_missing(geoms) | shapely.is_empty(geoms))
    if not present.any():
        raise DataError("the layer has no feature with a geometry to mesh")
    values = read_weights(layer, weight, rows=present, logger=log)
    if points == "centroid":
        return centroids(geoms[present]), values, layer.crs
    xy, owner = shapely.get_coordinates(geoms[present], return_index=True)
    return xy, None if values is None else (values / np.bincount(owner))[owner], layer.crs


def centroids(geoms: np.ndarray) -> np.ndarray:
    """The centroid of each geometry (none missing or empty), (N, 2); a layer of points is its own coordinates."""
    if len(geoms) and (shapely.get_type_id(geoms) == 0).all():  # shapely's centroid of a point is the point
        return shapely.get_coordinates(geoms)
    return shapely.get_coordinates(shapely.centroid(geoms))


def _road_points(roads: RoadNetwork, weight: str | None, densify: float | None):
    """Street-graph nodes (and densified street points) with their weights."""
    nodes = roads.nodes
    edges = roads.streets  # a two-way street counts once
    xy = nodes[["x", "y"]].to_numpy(dtype=np.float64)
    street_w = _street_weights(edges, weight)
    w = None
    if street_w is not None:
        u = nodes.index.get_indexer(edges["u"])
        v = nodes.index.get_indexer(edges["v"])
        w = np.bincount(u, weights=street_w / 2, minlength=len(xy)) + np.bincount(v, weights=street_w / 2,
                                                                                   minlength=len(xy))
    if densify is not None:
        geoms = np.asarray(edges.geometry.values)
        lengths = shapely.length(geoms)
        with np.errstate(over="ignore"):
            extra_points = np.maximum(np.ceil(lengths / densify) - 1, 0)  # float: no overflow, however fine
        _check_densify_memory(densify, float(extra_points.sum()), float(lengths.sum()), len(xy))
        count = extra_points.astype(np.int64)  # interior points
        owner = np.repeat(np.arange(len(geoms)), count)
        step = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count) + 1
        extra = shapely.get_coordinates(shapely.line_interpolate_point(geoms[owner], step * densify))
        xy = np.concatenate([xy, extra])
        if w is not None:
            w = np.concatenate([w, street_w[owner]])
    return xy, w, roads.crs


def _check_densify_memory(densify: float, n_extra: float, length_m: float, n_nodes: int) -> None:
    """Refuse a ``densify`` whose points would not fit the memory, with the finest spacing that does."""
    per_point = resources.DENSIFY_BYTES_PER_POINT
    need = (n_extra + n_nodes) * per_point
    room = resources.memory_budget() - n_nodes * per_point
    if room > per_point:
        fix = f"use a spacing of at least {resources.round_up(length_m * per_point / room):g} m"
    else:
        fix = "leave densify out: the street nodes alone fill the memory"
    resources.require_memory(
        need,
        subject=f"densify={densify!r} would put {resources.format_count(n_extra)} points on "
                f"{length_m / 1000:.1f} km of streets",
        fix=fix,
    )


def _street_weights(streets: gpd.GeoDataFrame, weight: str | None) -> np.ndarray | None:
    """The weight of each street of :attr:`RoadNetwork.streets`."""
    if weight is None:
        return None
    if weight == "road_class":
        # A street osmnx merged from several classes weighs as its highest (class_values).
        return streets["road_weight"].to_numpy(dtype=np.float64)
    return read_weights(streets, weight, suggest=("road_class", "length"), logger=log)


def clip_mask(mesh: TriangleMesh, clip: Any) -> tuple[np.ndarray, np.ndarray | None]:
    """The triangles ``clip`` keeps (:func:`mesh_from`'s rule), and with ``"auto"`` each vertex's local spacing."""
    tri = mesh.triangles
    if clip is None:
        return np.ones(len(tri), bool), None
    if isinstance(clip, str):  # "auto": check_mesh_parameters refused every other value
        k = min(AUTO_CLIP_NEIGHBOUR, mesh.n_vertices - 1)
        # The exact k-th neighbour, from a KD-tree: a best-first walk over the
        # mesh's own edges finds it only on a whole Delaunay mesh (max_edge may
        # have cut this one), and was slower (docs/mesh_backends.md).
        # k=[k + 1] returns the k-th distance alone, queried on every core:
        # the same distances as one core asking for all k + 1.
        spacing, _ = query_on_every_core(cKDTree(mesh.points), mesh.points, k=[k + 1])
        local = spacing[:, 0][tri].max(axis=1)
        return longest_edges(mesh.points, tri) <= AUTO_CLIP_FACTOR * local, spacing[:, 0]
    c = mesh.points[tri].mean(axis=1)
    return shapely.contains_xy(clip, c[:, 0], c[:, 1]), None
