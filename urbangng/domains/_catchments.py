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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from urbangng._errors import DataError, ParameterError
from urbangng.projection import to_metric

if TYPE_CHECKING:
    import geopandas as gpd

    from urbangng.simplify import Simplification

log = logging.getLogger(__name__)

POLYGONAL = ("Polygon", "MultiPolygon")
PUNCTUAL = ("Point", "MultiPoint")

#: Radius (m) given to a point feature in a default study area, so that a point
#: the mesh leaves out (isolated, clipped away) still lies inside the area.
POINT_RADIUS_M = 1.0


def feature_layer(layer: Any, what: str, kinds: tuple[str, ...] = POLYGONAL) -> "gpd.GeoDataFrame":
    """``layer`` as a projected GeoDataFrame of the geometry ``kinds``, or a clear error."""
    import geopandas as gpd

    wanted = "polygons (building footprints or parcels)" if kinds == POLYGONAL else "polygons or points"
    if not isinstance(layer, gpd.GeoDataFrame):
        raise DataError(f"{what} must be a GeoDataFrame of {wanted} (e.g. from load_buildings), got "
                        f"{type(layer).__name__}")
    layer = layer[~(layer.geometry.isna() | layer.geometry.is_empty)]
    if len(layer) == 0:
        raise DataError(f"{what} has no feature with a geometry")
    found = set(layer.geom_type)
    if not found <= set(kinds):
        raise DataError(f"{what} must be {wanted}, got {', '.join(sorted(found - set(kinds)))}")
    if found & set(POLYGONAL) and found & set(PUNCTUAL):
        raise DataError(f"{what} mixes polygons and points: give one kind of feature")
    return to_metric(layer)


def numeric_column(layer: "gpd.GeoDataFrame", column: str | None, role: str = "weight") -> NDArray[np.float64]:
    """A non-negative numeric column with a positive total (1 per feature when None)."""
    from urbangng.layers import _weights

    if column is None:
        return np.ones(len(layer))
    return _weights(layer, column, np.ones(len(layer), bool), role=role)


def default_study_area(region: shapely.Geometry, layer: "gpd.GeoDataFrame") -> shapely.Geometry:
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


def ground_in(cells: NDArray[np.object_], geoms: NDArray[np.object_]) -> NDArray[np.float64]:
    """Area of the ground the polygons cover inside each cell, where they overlap counted once.

    Each polygon is cut by the cells it meets (a spatial index finds them);
    only the polygons that overlap another are dissolved, cell by cell, so the
    cost stays near linear in the number of polygons.
    """
    tree = shapely.STRtree(geoms)
    a, b = tree.query(geoms, predicate="intersects")
    pair = a != b
    a, b = a[pair], b[pair]
    overlapping = np.zeros(len(geoms), bool)
    overlap = ~shapely.touches(geoms[a], geoms[b])  # sharing a wall is not overlapping
    overlapping[a[overlap]] = True
    cell, geom = tree.query(cells, predicate="intersects")
    pieces = shapely.intersection(geoms[geom], cells[cell])
    plain = ~overlapping[geom]
    ground = np.bincount(cell[plain], weights=shapely.area(pieces[plain]), minlength=len(cells))
    cell, pieces = cell[~plain], pieces[~plain]  # sorted by cell, as the query returns them
    if len(cell):
        starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
        for c, group in zip(cell[starts], np.split(pieces, starts[1:]), strict=True):
            ground[c] += shapely.area(shapely.union_all(group))
    return ground


def given_study_area(layer: "gpd.GeoDataFrame", study_area: Any) -> shapely.Geometry:
    """A study area the user gave, in the layer's CRS, checked to meet the layer."""
    if hasattr(study_area, "geometry") and hasattr(study_area, "crs"):  # a GeoDataFrame / GeoSeries
        if study_area.crs is not None and study_area.crs != layer.crs:
            study_area = study_area.to_crs(layer.crs)
        study_area = shapely.union_all(np.asarray(study_area.geometry.values))
    if not isinstance(study_area, shapely.Geometry) or shapely.get_type_id(study_area) not in (3, 6):
        raise ParameterError(
            f"study_area must be a shapely (Multi)Polygon in the layer's CRS or a polygon GeoDataFrame, "
            f"got {type(study_area).__name__}"
        )
    shapely.prepare(study_area)
    if not shapely.intersects(study_area, np.asarray(layer.geometry.values)).any():
        raise DataError("the study area does not intersect the layer: check that both are in the same CRS")
    return study_area


def nearest(xy: NDArray[np.float64], nodes: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The nearest node of each point (KD-tree) and the distance to it."""
    dist, idx = cKDTree(nodes).query(xy)
    return idx.astype(np.int64), dist


def voronoi_catchments(nodes: NDArray[np.float64], area: shapely.Geometry) -> NDArray[np.object_]:
    """Each node's Voronoi cell clipped to ``area``, in node order: they tile ``area``."""
    cells = shapely.get_parts(
        shapely.voronoi_polygons(shapely.multipoints(nodes), extend_to=area, ordered=True)
    )
    if len(cells) != len(nodes):
        raise DataError(f"{len(nodes) - len(cells)} node(s) coincide with another: their catchments are not defined")
    return shapely.intersection(cells, area)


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
        The GNG2D run; its nodes are the serving nodes.
    node, distance : ndarray (F,)
        Each feature's serving node (the nearest) and the distance to it.
    load, count : ndarray (M,)
        Weight and number of features each node serves.
    rank : ndarray (M,)
        1 for the node serving the most weight (:func:`ranks`).
    cells : ndarray (M,) of shapely Geometry
        Each node's catchment.
    """

    layer: "gpd.GeoDataFrame"
    values: NDArray[np.float64]
    centroids: NDArray[np.float64]
    area: shapely.Geometry
    simplification: "Simplification" = field(repr=False)
    node: NDArray[np.int64]
    distance: NDArray[np.float64]
    load: NDArray[np.float64]
    count: NDArray[np.int64]
    rank: NDArray[np.int64]
    cells: NDArray[np.object_]

    @property
    def nodes(self) -> NDArray[np.float64]:
        return self.simplification.nodes

    def node_sum(self, column: str) -> NDArray[np.float64]:
        """The column's total over the features each node serves (missing values 0)."""
        v = np.nan_to_num(np.asarray(self.layer[column].to_numpy(), dtype=np.float64))
        return np.bincount(self.node, weights=v, minlength=len(self.nodes))


def serve(
    layer: "gpd.GeoDataFrame",
    values: NDArray[np.float64],
    n_nodes: int,
    *,
    study_area: Any,
    random_state: Any,
    progress: bool,
    gng_params: dict[str, Any],
) -> Service:
    """Train GNG2D on the features' weighted mesh and let the nodes serve the features.

    The default study area (``study_area=None``) is the region the mesh covers
    (``mesh_from(..., clip="auto")``: holes and the built-up limit kept)
    together with the features' own ground, so no feature is left outside.
    A given study area clips the mesh and leaves out the features whose
    centroid lies outside it.
    """
    from urbangng.layers import mesh_from
    from urbangng.metrics import covered_region
    from urbangng.simplify import simplify

    centroids = shapely.get_coordinates(shapely.centroid(np.asarray(layer.geometry.values)))
    if study_area is not None:
        area = given_study_area(layer, study_area)
        shapely.prepare(area)
        inside = shapely.contains_xy(area, centroids[:, 0], centroids[:, 1])
        if not inside.any():
            raise DataError("no feature's centroid lies in the study area: give an area that contains features")
        if not (values[inside] > 0).any():
            raise DataError("every feature in the study area weighs 0: nothing to serve")
        layer, values, centroids = layer[inside], values[inside], centroids[inside]
    mesh = mesh_from(layer.assign(_weight=values), weight="_weight", clip="auto" if study_area is None else area)
    if study_area is None:
        area = default_study_area(covered_region(mesh), layer)
    result = simplify(mesh, n_nodes, random_state=random_state, progress=progress, **gng_params)
    node, dist = nearest(centroids, result.nodes)
    m = len(result.nodes)
    load = np.bincount(node, weights=values, minlength=m)
    return Service(
        layer=layer, values=values, centroids=centroids, area=area, simplification=result, node=node,
        distance=dist, load=load, count=np.bincount(node, minlength=m), rank=ranks(load),
        cells=voronoi_catchments(result.nodes, area),
    )


def gini(values: NDArray[np.float64]) -> float:
    """Gini coefficient of non-negative values: 0 all equal, towards 1 all in one."""
    v = np.sort(np.asarray(values, dtype=np.float64))
    n, total = len(v), v.sum()
    if n == 0 or total <= 0:
        return 0.0
    return float((2 * np.arange(1, n + 1) - n - 1) @ v / (n * total))


def cv(values: NDArray[np.float64]) -> float:
    """Coefficient of variation (standard deviation over mean)."""
    v = np.asarray(values, dtype=np.float64)
    return float(v.std() / v.mean()) if len(v) and v.mean() > 0 else 0.0


@dataclass(frozen=True, eq=False)
class SquareGrid:
    """Square cells of side ``side`` over an area, clipped to it (empty ones dropped)."""

    origin: tuple[float, float]
    side: float
    shape: tuple[int, int]  # rows, columns of the full grid
    row: NDArray[np.int64]
    col: NDArray[np.int64]
    cells: NDArray[np.object_]

    def locate(self, xy: NDArray[np.float64]) -> NDArray[np.int64]:
        """Index of the kept cell holding each point, -1 outside them."""
        r = np.floor((xy[:, 1] - self.origin[1]) / self.side).astype(np.int64)
        c = np.floor((xy[:, 0] - self.origin[0]) / self.side).astype(np.int64)
        lookup = np.full(self.shape, -1, np.int64)
        lookup[self.row, self.col] = np.arange(len(self.cells))
        ok = (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])
        out = np.full(len(xy), -1, np.int64)
        out[ok] = lookup[r[ok], c[ok]]
        return out

    def queen_neighbours(self) -> dict[int, list[int]]:
        """The kept cells sharing an edge or a corner with each kept cell."""
        lookup = np.full((self.shape[0] + 2, self.shape[1] + 2), -1, np.int64)
        lookup[self.row + 1, self.col + 1] = np.arange(len(self.cells))
        around = np.stack([lookup[self.row + 1 + dr, self.col + 1 + dc]
                           for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc], axis=1)
        return {i: [int(j) for j in a if j >= 0] for i, a in enumerate(around)}


def square_grid(area: shapely.Geometry, *, n_cells: int | None = None, side: float | None = None) -> SquareGrid:
    """A grid of about ``n_cells`` equal squares (or of the given ``side``) over ``area``."""
    lo_x, lo_y, hi_x, hi_y = area.bounds
    if side is None:
        side = float(np.sqrt(area.area / max(n_cells or 1, 1)))
    n_rows = max(int(np.ceil((hi_y - lo_y) / side)), 1)
    n_cols = max(int(np.ceil((hi_x - lo_x) / side)), 1)
    row, col = (a.ravel() for a in np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij"))
    x0, y0 = lo_x + col * side, lo_y + row * side
    cells = shapely.intersection(shapely.box(x0, y0, x0 + side, y0 + side), area)
    keep = ~shapely.is_empty(cells) & (shapely.area(cells) > 0)
    return SquareGrid((lo_x, lo_y), side, (n_rows, n_cols), row[keep], col[keep], cells[keep])


def grid_points(area: shapely.Geometry, n: int) -> NDArray[np.float64]:
    """One point in each of about ``n`` equal square cells covering ``area``: an even spread."""
    return shapely.get_coordinates(shapely.point_on_surface(square_grid(area, n_cells=n).cells))
