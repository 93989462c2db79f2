"""Polygon layers, clean and projected: cadastral parcels here, and what the building loader shares.

:func:`read_source` reads any source (a file, an OSM extract's layer, a
GeoDataFrame) and :func:`polygons` keeps its valid polygons in a metric CRS;
:func:`urbangng.load_buildings` (:mod:`urbangng.loaders.buildings`) and
:func:`load_parcels` build on both.
"""

from __future__ import annotations

import logging
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from urbangng._errors import DataError, ParameterError
from urbangng._support.weights import column_hint
from urbangng.loaders.osm import is_osm_file, read_osm_layer
from urbangng.loaders.projection import declare_crs, require_metric_crs, to_metric
from urbangng.loaders.vector import finite, flat, read_layer

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["column_hint", "is_osm", "load_area", "load_parcels", "polygons", "read_source"]

log = logging.getLogger(__name__)

#: What to give, for each layer :func:`polygons` reads.
_AS_POLYGONS = {"buildings": "the buildings as polygons (their footprints)", "parcels": "the parcels as polygons",
                "study area": "the study area as polygons (its outline)"}
#: shapely's geometry type ids, by their names in GIS.
GEOMETRY_NAMES = {0: "Point", 1: "LineString", 2: "LinearRing", 3: "Polygon", 4: "MultiPoint", 5: "MultiLineString",
                  6: "MultiPolygon", 7: "GeometryCollection"}


def load_parcels(
    source: Any,
    *,
    layer: str | None = None,
    crs: Any = "auto",
    assume_crs: Any = None,
    check_crs: bool = True,
    encoding: str | None = None,
) -> gpd.GeoDataFrame:
    """Cadastral parcels as valid polygons in a metric CRS, with ``area_m2``.

    Parameters
    ----------
    source : path or GeoDataFrame
        Any polygon layer GDAL reads (GeoPackage, Shapefile, GeoJSON, GML,
        GeoParquet), or a GeoDataFrame.
    layer : str, optional
        Layer of a multi-layer file.
    crs : "auto" or CRS-like
        ``"auto"`` keeps a metric CRS and reprojects anything else (geographic,
        Web Mercator, feet) to the local UTM zone; or the metric CRS to use.
    assume_crs : CRS-like, optional
        The CRS the source's coordinates are in: assigned to a source that has
        none, and replacing the WGS84 default of a GeoJSON file without a
        ``"crs"`` member. Refused (:class:`~urbangng.CRSError`) when the source
        declares a different CRS.
    check_crs : bool, default True
        Check that the coordinates fit the CRS they are declared in
        (:func:`urbangng.loaders.projection.check_coordinates`). ``False`` skips the
        check that coordinates lie in the CRS's area of use.
    encoding : str, optional
        The text encoding of a file that does not declare one (a Shapefile's
        ``.dbf`` without a ``.cpg``); see :func:`urbangng.read_layer`.

    Examples
    --------
    >>> from urbangng import datasets, load_parcels
    >>> plots = load_parcels(datasets.get_path("bubenec"), layer="plots")
    >>> plots.crs.to_epsg(), len(plots)
    (32633, 407)
    """
    gdf = polygons(read_source(source, layer, osm_layer=None, encoding=encoding), crs=crs, assume_crs=assume_crs,
                   check_crs=check_crs, what="parcels")
    gdf["area_m2"] = gdf.geometry.area
    return gdf


def load_area(
    source: Any,
    *,
    layer: str | None = None,
    assume_crs: Any = None,
    check_crs: bool = True,
    encoding: str | None = None,
) -> gpd.GeoDataFrame:
    """A study area: the polygons of a layer (a municipality's outline, a district), in a metric CRS.

    What a planning use's ``study_area`` takes from a file. A layer with no
    polygon (a street layer, points) is refused, naming what it holds.

    Parameters
    ----------
    source : path or GeoDataFrame
        Any polygon layer GDAL reads, or a GeoDataFrame; an OSM extract needs ``layer`` (``"multipolygons"``).
    layer, assume_crs, check_crs, encoding
        As in :func:`load_parcels`.

    Returns
    -------
    GeoDataFrame
        Its valid polygons; the planning uses take them together.

    Examples
    --------
    >>> from urbangng import datasets
    >>> from urbangng.loaders import load_area
    >>> len(load_area(datasets.get_path("bubenec"), layer="plots"))
    407
    >>> load_area(datasets.get_path("bubenec"), layer="streets")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    urbangng._errors.DataError: the study area layer has no polygon feature (35 features read, all LineString): ...
    """
    if is_osm(source) and layer is None:
        raise ParameterError(f"{str(source)!r} is an OpenStreetMap extract: name the layer of its study area "
                             "polygons (layer='multipolygons', --study-area-layer multipolygons)")
    raw = read_layer(source, layer=layer, encoding=encoding) if isinstance(source, (str, PathLike)) else \
        read_source(source, layer, osm_layer=None)
    return polygons(raw, crs="auto", assume_crs=assume_crs, check_crs=check_crs, what="study area")


# ----------------------------------------------------------------- helpers
def is_osm(source: Any) -> bool:
    """Whether ``source`` is the path of an OpenStreetMap extract."""
    return isinstance(source, (str, PathLike)) and is_osm_file(source)


def read_source(source: Any, layer: str | None, *, osm_layer: str | None,
                encoding: str | None = None) -> gpd.GeoDataFrame:
    """A layer from a file, an OSM extract (its ``osm_layer``, unless ``layer`` names another) or a GeoDataFrame.

    A GeoDataFrame is copied, never changed; every source comes back in 2-D
    (:func:`urbangng.loaders.vector.flat`), without the features that have a NaN or infinite coordinate
    (:func:`urbangng.loaders.vector.finite`).
    """
    import geopandas as gpd

    if isinstance(source, gpd.GeoDataFrame):
        return flat(finite(source.copy()))
    if isinstance(source, gpd.GeoSeries):
        return flat(finite(gpd.GeoDataFrame(geometry=source)))
    if not isinstance(source, (str, PathLike)):
        raise ParameterError(f"source must be a file path or a GeoDataFrame, got {type(source).__name__}")
    if is_osm(source):
        if osm_layer is None:
            raise ParameterError(f"{str(source)!r} is an OpenStreetMap extract: it has no parcels (read its "
                                 "buildings as --kind buildings, or one of its layers with --kind features)")
        return read_osm_layer(source, layer or osm_layer)
    return read_layer(source, layer=layer, encoding=encoding)


def polygons(
    gdf: gpd.GeoDataFrame, *, crs: Any, assume_crs: Any, check_crs: bool, what: str
) -> gpd.GeoDataFrame:
    """Valid (multi)polygons only, in the metric CRS asked for; raise if none is left."""
    target = None if _is_auto(crs) else require_metric_crs(crs)
    geoms = np.asarray(gdf.geometry.values)
    present = ~(shapely.is_missing(geoms) | shapely.is_empty(geoms))
    invalid = present & ~shapely.is_valid(geoms)
    if invalid.any():
        geoms = geoms.copy()
        geoms[invalid] = _polygonal(shapely.make_valid(geoms[invalid]))
        log.info("repaired %d invalid %s geometries", int(invalid.sum()), what)
    polygonal = np.isin(shapely.get_type_id(geoms), (3, 6)) & ~shapely.is_empty(geoms)  # Polygon, MultiPolygon
    skipped = int((present & ~polygonal).sum())
    if skipped:
        log.info("skipped %d non-polygon features of the %s layer", skipped, what)
    if not polygonal.any():
        kinds = sorted(set(shapely.get_type_id(geoms[present]).tolist()))
        names = ", ".join(GEOMETRY_NAMES.get(k, "other") for k in kinds)
        raise DataError(f"the {what} layer has no polygon feature ({len(gdf)} features read"
                        + (f", all {names}" if kinds else "") + f"): give {_AS_POLYGONS.get(what, what)}")
    out = gdf[polygonal].copy()
    out.geometry = geoms[polygonal]
    out = out.reset_index(drop=True)
    out = declare_crs(out, assume_crs=assume_crs, check_crs=check_crs, what=f"the {what} layer")
    return to_metric(out, check_crs=False) if target is None else out.to_crs(target)


def _is_auto(crs: Any) -> bool:
    return isinstance(crs, str) and crs == "auto"


def _polygonal(geoms: np.ndarray) -> np.ndarray:
    """The polygonal part of each geometry (make_valid can return collections); None if none."""
    parts, owner = shapely.get_parts(geoms, return_index=True)
    keep = np.isin(shapely.get_type_id(parts), (3, 6))
    polys, which = shapely.get_parts(parts[keep], return_index=True)  # MultiPolygons -> Polygons
    owners = owner[keep][which]
    out = np.full(len(geoms), None, dtype=object)
    if len(polys):
        has, dense = np.unique(owners, return_inverse=True)  # shapely wants indices 0, 1, 2, ...
        out[has] = shapely.multipolygons(polys, indices=dense)
        # A single polygon reads better as a Polygon than as a one-part MultiPolygon.
        single = has[shapely.get_num_geometries(out[has]) == 1]
        out[single] = shapely.get_geometry(out[single], 0)
    return out
