"""What the planning domains share: study areas, serving nodes, catchments, load statistics."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from urbangng._errors import DataError, ParameterError
from urbangng.projection import to_metric

if TYPE_CHECKING:
    import geopandas as gpd

    from urbangng.mesh import TriangleMesh

log = logging.getLogger(__name__)

POLYGONAL = ("Polygon", "MultiPolygon")


def polygon_layer(layer: Any, what: str) -> "gpd.GeoDataFrame":
    """``layer`` as a projected GeoDataFrame of polygons, or a clear error."""
    import geopandas as gpd

    if not isinstance(layer, gpd.GeoDataFrame):
        raise DataError(f"{what} must be a GeoDataFrame of polygons (e.g. from load_buildings), got "
                        f"{type(layer).__name__}")
    layer = layer[~(layer.geometry.isna() | layer.geometry.is_empty)]
    if len(layer) == 0:
        raise DataError(f"{what} has no feature with a geometry")
    kinds = set(layer.geom_type)
    if not kinds <= set(POLYGONAL):
        other = sorted(kinds - set(POLYGONAL))
        raise DataError(f"{what} must be polygons (building footprints or parcels), got {', '.join(other)}")
    return to_metric(layer)


def numeric_column(layer: "gpd.GeoDataFrame", column: str | None) -> NDArray[np.float64]:
    """A non-negative numeric column with a positive total (1 per feature when None)."""
    from urbangng.layers import _weights

    if column is None:
        return np.ones(len(layer))
    return _weights(layer, column, np.ones(len(layer), bool))


def study_area_of(layer: "gpd.GeoDataFrame", study_area: Any, mesh_region: shapely.Geometry | None) -> shapely.Geometry:
    """The study area: as given (checked), or the mesh's region together with the footprints."""
    if study_area is None:
        footprints = shapely.union_all(np.asarray(layer.geometry.values))
        return shapely.union(mesh_region, footprints) if mesh_region is not None else footprints
    if hasattr(study_area, "geometry") and hasattr(study_area, "crs"):  # a GeoDataFrame / GeoSeries
        if study_area.crs is not None and study_area.crs != layer.crs:
            study_area = study_area.to_crs(layer.crs)
        study_area = shapely.union_all(np.asarray(study_area.geometry.values))
    if not isinstance(study_area, shapely.Geometry) or shapely.get_type_id(study_area) not in (3, 6):
        raise ParameterError(
            f"study_area must be a shapely (Multi)Polygon in the layer's CRS or a polygon GeoDataFrame, "
            f"got {type(study_area).__name__}"
        )
    if not shapely.intersects(study_area, shapely.union_all(np.asarray(layer.geometry.values))):
        raise DataError("the study area does not intersect the layer: check that both are in the same CRS")
    return study_area


def serving_node(xy: NDArray[np.float64], nodes: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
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


def grid_points(area: shapely.Geometry, n: int) -> NDArray[np.float64]:
    """Centroids of about ``n`` equal square cells covering ``area`` (cells clipped to it)."""
    lo_x, lo_y, hi_x, hi_y = area.bounds
    side = np.sqrt(area.area / max(n, 1))
    xs = np.arange(lo_x, hi_x + side, side)
    ys = np.arange(lo_y, hi_y + side, side)
    boxes = shapely.box(*np.meshgrid(xs[:-1], ys[:-1]), *np.meshgrid(xs[1:], ys[1:])).ravel()
    cells = shapely.intersection(boxes, area)
    cells = cells[~shapely.is_empty(cells) & (shapely.area(cells) > 0)]
    return shapely.get_coordinates(shapely.point_on_surface(cells))


def region_of(mesh: "TriangleMesh") -> shapely.Geometry:
    from urbangng.metrics import covered_region

    return covered_region(mesh)
