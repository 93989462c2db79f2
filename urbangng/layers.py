"""Meshes from planners' layers: points, building footprints, parcels.

:func:`mesh_from` is the one call from a projected layer to a weighted,
clipped :class:`~urbangng.mesh.TriangleMesh`.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pandas as pd
import shapely
from scipy.spatial import cKDTree

from urbangng._errors import DataError, ParameterError
from urbangng.mesh import TriangleMesh
from urbangng.projection import to_metric

if TYPE_CHECKING:
    import geopandas as gpd

    from urbangng.loaders.roads import RoadNetwork

__all__ = ["mesh_from", "AUTO_CLIP_FACTOR", "AUTO_CLIP_NEIGHBOUR", "ROAD_CLASS_WEIGHTS"]

#: Importance of a street by its OSM highway class (``weight="road_class"``);
#: ``*_link`` ramps weigh as their road, unknown classes 1.
ROAD_CLASS_WEIGHTS = {
    "motorway": 6.0, "trunk": 5.0, "primary": 4.0, "secondary": 3.0, "tertiary": 2.0,
    "unclassified": 1.0, "residential": 1.0, "living_street": 1.0, "road": 1.0, "busway": 1.0,
    "service": 0.5, "track": 0.5, "pedestrian": 0.5, "footway": 0.5, "path": 0.5, "cycleway": 0.5,
    "bridleway": 0.5, "steps": 0.5, "corridor": 0.5, "trail": 0.5,
}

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


def mesh_from(
    layer: "gpd.GeoDataFrame | RoadNetwork",
    *,
    points: Literal["centroid", "vertices", "nodes"] | None = None,
    weight: str | None = None,
    clip: Any = "auto",
    max_edge: float | None = None,
    densify: float | None = None,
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
    weight : str, optional
        Layers: a numeric, non-negative column (e.g. ``floor_area_m2``,
        ``dwellings``); with ``points="vertices"`` a feature's weight is shared
        equally by its vertices, so the total weight stays that of the layer.
        Roads: ``"road_class"`` (:data:`ROAD_CLASS_WEIGHTS`) or a numeric edge
        attribute; each street segment's weight is shared by its two end nodes,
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
        street.

    Returns
    -------
    TriangleMesh

    Examples
    --------
    >>> from urbangng import datasets, mesh_from
    >>> mesh = mesh_from(datasets.synthetic_city(5_000, seed=0), weight="floor_area_m2")
    >>> mesh.weights is not None
    True
    """
    from urbangng.loaders.roads import RoadNetwork

    if isinstance(layer, RoadNetwork):
        if points not in (None, "nodes"):
            raise ParameterError(f"a road network is meshed at its nodes: points must be 'nodes', got {points!r}")
        xy, w, crs = _road_points(layer, weight, densify)
    else:
        if points is None:
            points = "centroid"
        if points not in ("centroid", "vertices"):
            raise ParameterError(f"points must be 'centroid' or 'vertices' for a layer, got {points!r}")
        if densify is not None:
            raise ParameterError("densify applies to road networks only")
        xy, w, crs = _layer_points(to_metric(layer), points, weight)
    mesh = TriangleMesh.from_points(xy, crs=crs, weights=w, max_edge=max_edge)
    keep = _clip_mask(mesh, clip)
    if not keep.all():
        if not keep.any():
            raise DataError("clipping removed every triangle: the study area misses the layer")
        log.info("clip=%s dropped %d of %d triangles", "auto" if isinstance(clip, str) else "polygon",
                 int((~keep).sum()), len(keep))
        mesh = TriangleMesh(mesh.points, mesh.triangles[keep], mesh.crs, mesh.weights, mesh.input_vertex)
    return mesh


def _layer_points(layer: "gpd.GeoDataFrame", points: str, weight: str | None):
    geoms = np.asarray(layer.geometry.values)
    present = ~(shapely.is_missing(geoms) | shapely.is_empty(geoms))
    if not present.any():
        raise DataError("the layer has no feature with a geometry to mesh")
    values = _weights(layer, weight, present)
    if points == "centroid":
        return shapely.get_coordinates(shapely.centroid(geoms[present])), values, layer.crs
    xy, owner = shapely.get_coordinates(geoms[present], return_index=True)
    return xy, None if values is None else (values / np.bincount(owner))[owner], layer.crs


def _road_points(roads: "RoadNetwork", weight: str | None, densify: float | None):
    """Street-graph nodes (and densified street points) with their weights."""
    import osmnx as ox

    if densify is not None and not (np.isfinite(densify) and densify > 0):
        raise ParameterError(f"densify must be a positive spacing in metres, got {densify!r}")
    nodes, edges = ox.graph_to_gdfs(roads.graph)
    # A two-way street counts once: its two directions are the same OSM way(s) between the same
    # two nodes, with the same length (to rounding). ox.convert.to_undirected keeps the same
    # edges, but takes minutes on 100,000 streets.
    u_id, v_id = edges.index.get_level_values("u"), edges.index.get_level_values("v")
    pair = pd.DataFrame({"a": np.minimum(u_id, v_id), "b": np.maximum(u_id, v_id),
                         "way": edges["osmid"].map(_way_key).to_numpy() if "osmid" in edges else "",
                         "length": np.round(edges["length"].to_numpy(dtype=np.float64), 3)})
    edges = edges[~pair.duplicated().to_numpy()]
    xy = nodes[["x", "y"]].to_numpy(dtype=np.float64)
    street_w = _street_weights(edges, weight)
    w = None
    if street_w is not None:
        u = nodes.index.get_indexer(edges.index.get_level_values("u"))
        v = nodes.index.get_indexer(edges.index.get_level_values("v"))
        w = np.bincount(u, weights=street_w / 2, minlength=len(xy)) + np.bincount(v, weights=street_w / 2,
                                                                                   minlength=len(xy))
    if densify is not None:
        geoms = np.asarray(edges.geometry.values)
        lengths = shapely.length(geoms)
        count = np.maximum(np.ceil(lengths / densify).astype(np.int64) - 1, 0)  # interior points
        owner = np.repeat(np.arange(len(geoms)), count)
        step = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count) + 1
        extra = shapely.get_coordinates(shapely.line_interpolate_point(geoms[owner], step * densify))
        xy = np.concatenate([xy, extra])
        if w is not None:
            w = np.concatenate([w, street_w[owner]])
    return xy, w, roads.crs


def _way_key(osmid) -> str:
    """The OSM way(s) of a street, in an order both its directions share."""
    return ",".join(sorted(map(str, osmid))) if isinstance(osmid, list) else str(osmid)


def _street_weights(edges: "gpd.GeoDataFrame", weight: str | None) -> np.ndarray | None:
    if weight is None:
        return None
    if weight == "road_class":
        highway = edges["highway"]
        merged = highway.map(lambda h: isinstance(h, list)).to_numpy(bool)
        base = highway.where(~merged, "").astype(str).str.removesuffix("_link")
        values = np.array(base.map(ROAD_CLASS_WEIGHTS).fillna(1.0), dtype=np.float64)  # a writable copy
        # Simplification can merge streets of several classes into one edge: the highest counts.
        values[merged] = [max(ROAD_CLASS_WEIGHTS.get(str(c).removesuffix("_link"), 1.0) for c in h)
                          for h in highway[merged]]
        return values
    return _weights(edges, weight, np.ones(len(edges), bool))


def _weights(layer: "gpd.GeoDataFrame", weight: str | None, present: np.ndarray, *,
             role: str = "weight") -> np.ndarray | None:
    """The column ``weight`` as non-negative floats (missing values 0); ``role`` names it in errors."""
    if weight is None:
        return None
    if weight not in layer.columns:
        raise ParameterError(f"{role} column {weight!r} not in the layer; columns: {list(layer.columns)}")
    try:
        values = np.asarray(layer[weight].to_numpy(), dtype=np.float64)[present]
    except (TypeError, ValueError):
        raise DataError(f"{role} column {weight!r} is not numeric") from None
    if np.isinf(values).any():
        raise DataError(f"{role} column {weight!r} has infinite values: give finite numbers")
    if np.isnan(values).any():
        log.info("%s column %r: %d missing values count as 0", role, weight, int(np.isnan(values).sum()))
        values = np.nan_to_num(values, nan=0.0)
    if (values < 0).any():
        raise DataError(f"{role} column {weight!r} has negative values (e.g. {values[values < 0][0]!r})")
    if not (values > 0).any():
        raise DataError(f"{role} column {weight!r} is zero everywhere: nothing to weigh by")
    return values


def _clip_mask(mesh: TriangleMesh, clip: Any) -> np.ndarray:
    tri = mesh.triangles
    if clip is None:
        return np.ones(len(tri), bool)
    if isinstance(clip, str):
        if clip != "auto":
            raise ParameterError(f"clip must be 'auto', a polygon or None, got {clip!r}")
        k = min(AUTO_CLIP_NEIGHBOUR, mesh.n_vertices - 1)
        spacing, _ = cKDTree(mesh.points).query(mesh.points, k=k + 1)
        local = spacing[:, k][tri].max(axis=1)
        p = mesh.points[tri]
        edges = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]], axis=1)
        longest = np.sqrt((edges * edges).sum(axis=2)).max(axis=1)
        return longest <= AUTO_CLIP_FACTOR * local
    if isinstance(clip, shapely.Geometry) and shapely.get_type_id(clip) in (3, 6):
        c = mesh.points[tri].mean(axis=1)
        return shapely.contains_xy(clip, c[:, 0], c[:, 1])
    raise ParameterError(f"clip must be 'auto', a shapely (Multi)Polygon or None, got {type(clip).__name__}")
