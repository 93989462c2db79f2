"""Corridors a mesh must not bridge: rivers, railways, motorways given as a layer.

A mesh of building points or street junctions cannot tell a river 150 m wide
from a street block of the same size: both are ground without a point inside
(measured in ``docs/quality.md``). When the planner has the corridors, as
lines or polygons, :func:`mesh_from(..., barriers=...) <urbangng.mesh_from>`
drops every triangle that a barrier crosses, except where the data
says the corridor is crossed: for a street network, the triangles that touch
a street crossing the barrier (a bridge, a level crossing) are kept, so the
mesh stays joined there and only there.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numpy.typing import NDArray

from urbangng._errors import CRSError, ParameterError

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["barrier_geometries", "check_barriers", "crossed_triangles", "corridor_parts"]

#: Geometry type ids a barrier may have: LineString, LinearRing, Polygon, MultiLineString, MultiPolygon.
_BARRIER_TYPES = (1, 2, 3, 5, 6)
#: The DE-9IM pattern of two geometries whose interiors meet.
_INTERIORS_MEET = "T********"
#: A line barrier is a corridor this many metres either side of the line: so a
#: line drawn along triangle edges (a motorway that is also a street of the
#: mesh) cuts the triangles on both sides, not none.
LINE_HALF_WIDTH = 0.01


def check_barriers(barriers: Any) -> None:
    """Check the kind of ``barriers`` without reading it: None, a GeoDataFrame, GeoSeries or shapely geometry.

    Raises
    ------
    ParameterError
        Anything else, or a shapely geometry that is no line or polygon.
    """
    import geopandas as gpd

    if barriers is None or isinstance(barriers, (gpd.GeoDataFrame, gpd.GeoSeries)):
        return
    if isinstance(barriers, shapely.Geometry) and shapely.get_type_id(barriers) in _BARRIER_TYPES:
        return
    got = barriers.geom_type if isinstance(barriers, shapely.Geometry) else type(barriers).__name__
    raise ParameterError(
        "barriers must be a line or polygon GeoDataFrame (rivers, railways, motorways), a GeoSeries or a "
        f"shapely (Multi)LineString or (Multi)Polygon, got {got}"
        + (": read the file first, e.g. with urbangng.read_layer(path)" if isinstance(barriers, str) else "")
    )


def barrier_geometries(barriers: gpd.GeoDataFrame | gpd.GeoSeries | shapely.Geometry, crs: Any) -> NDArray:
    """The barriers as an array of line and polygon geometries in ``crs`` (a bare geometry is taken to be in it).

    Raises
    ------
    CRSError
        A layer without a CRS.
    ParameterError
        A layer with no line or polygon, or with other geometry types.
    """
    check_barriers(barriers)
    if isinstance(barriers, shapely.Geometry):
        geoms = np.array([barriers], dtype=object)
    else:
        if barriers.crs is None:
            raise CRSError("the barriers layer has no CRS: set it first, e.g. barriers.set_crs('EPSG:25830')")
        series = barriers.geometry if hasattr(barriers, "geometry") else barriers
        geoms = np.asarray(series.to_crs(crs).values, dtype=object)
    geoms = geoms[~(shapely.is_missing(geoms) | shapely.is_empty(geoms))]
    kinds = shapely.get_type_id(geoms)
    if len(geoms) == 0 or not np.isin(kinds, _BARRIER_TYPES).all():
        other = sorted({g.geom_type for g in geoms[~np.isin(kinds, _BARRIER_TYPES)]}) or ["nothing"]
        raise ParameterError(f"barriers must be lines or polygons, got {', '.join(other)}")
    return shapely.make_valid(geoms)


def crossed_triangles(
    points: NDArray[np.float64],
    triangles: NDArray[np.int64],
    barriers: NDArray,
    crossings_of: NDArray | None = None,
) -> NDArray[np.bool_]:
    """Per triangle, whether a barrier crosses it where no crossing of ``crossings_of`` lies.

    A line barrier crosses a triangle whose interior it meets; a polygon
    barrier one it runs through, meeting the insides of at least two of its
    edges (a pond inside a triangle, or a bank denting one edge, does not).

    Parameters
    ----------
    points, triangles
        The mesh.
    barriers : array of shapely geometries
        Lines and polygons, in the mesh's CRS (:func:`barrier_geometries`).
    crossings_of : array of shapely geometries, optional
        The streets of a street network: a triangle that a barrier crosses
        stays when it touches a street crossing that same barrier (over a
        polygon barrier's interior, or meeting a line barrier without running
        along it); it goes when any other barrier crosses it too.

    A line barrier counts as a corridor :data:`LINE_HALF_WIDTH` metres either
    side of it, so that triangles with an edge on the line are cut too.

    Returns
    -------
    ndarray of bool, shape (T,)
        True for the triangles to drop.
    """
    crossed = np.zeros(len(triangles), bool)
    if len(triangles) == 0:
        return crossed
    polygons = shapely.polygons(points[triangles])
    tree = shapely.STRtree(polygons)
    lines = shapely.get_dimensions(barriers) == 1
    areas = _ground(barriers)
    # Candidate pairs by bounding box, then the exact test: the interiors meet (a polygon barrier
    # touching a triangle's edge or corner crosses nothing).
    b, t = tree.query(areas, predicate="intersects")
    meets = shapely.relate_pattern(polygons[t], areas[b], _INTERIORS_MEET)
    # A polygon barrier crosses a triangle when it runs through it: in through one edge and out through
    # another. A pond or a fountain inside a triangle, or a bank that dents one edge, cuts nothing.
    area_pairs = np.flatnonzero(meets & ~lines[b])
    if len(area_pairs):
        corners = points[triangles[t[area_pairs]]]
        sides = shapely.linestrings(np.stack([corners, np.roll(corners, -1, axis=1)], axis=2).reshape(-1, 2, 2))
        cut = shapely.relate_pattern(sides, np.repeat(areas[b[area_pairs]], 3), _INTERIORS_MEET).reshape(-1, 3)
        meets[area_pairs] = cut.sum(axis=1) >= 2
    t, b = t[meets], b[meets]  # (triangle, the barrier that crosses it)
    if crossings_of is not None and len(t):
        # A pair is held when a street crossing that same barrier touches the triangle: a street over
        # a railway does not carry the mesh over the river beside it.
        street, over = _crossings(crossings_of, barriers)
        if len(street):
            s, touched = tree.query(crossings_of[street], predicate="intersects")
            held = np.unique(touched * len(barriers) + over[s])
            t, b = t[~np.isin(t * len(barriers) + b, held)], b[~np.isin(t * len(barriers) + b, held)]
    crossed[t] = True
    return crossed


def _crossings(streets: NDArray, barriers: NDArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The streets that cross a barrier, whole, as pairs (street index, barrier index).

    A street crosses a polygon barrier when it runs over its interior (a
    bridge), and a line barrier when it meets it without running along it (a
    crossing, or a junction on it). Whole streets, so that the triangles at
    both of a bridge's ends hold it and the mesh stays joined by their edges,
    not by a corner.
    """
    tree = shapely.STRtree(streets)
    b, s = tree.query(barriers, predicate="intersects")
    line = shapely.get_dimensions(barriers[b]) == 1
    # A street drawn along a line barrier (a motorway given as a barrier and as a street) meets it
    # in a line: it runs beside the corridor, it does not cross it.
    along = shapely.relate_pattern(streets[s], barriers[b], "1********")
    over = shapely.relate_pattern(streets[s], barriers[b], _INTERIORS_MEET)
    keep = np.where(line, ~along, over)
    return s[keep].astype(np.int64), b[keep].astype(np.int64)


def corridor_parts(area: shapely.Geometry, barriers: NDArray) -> NDArray:
    """The pieces the barriers cut ``area`` into (each a Polygon): ``area`` less the barriers' ground.

    A polygon barrier takes its own ground; a line barrier a corridor
    :data:`LINE_HALF_WIDTH` metres either side of it, so a railway across a
    study area splits it in two.
    """
    parts = shapely.get_parts(shapely.difference(area, shapely.union_all(_ground(barriers))))
    return parts[shapely.area(parts) > 0]


def _ground(barriers: NDArray) -> NDArray:
    """Each barrier's own ground: a polygon itself, a line its corridor of LINE_HALF_WIDTH either side."""
    return np.where(shapely.get_dimensions(barriers) == 1, shapely.buffer(barriers, LINE_HALF_WIDTH), barriers)
