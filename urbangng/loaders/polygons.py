"""Building footprints and cadastral parcels as clean, projected polygon layers."""

from __future__ import annotations

import logging
import numbers
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
import shapely

from urbangng._errors import DataError, ParameterError
from urbangng.loaders.osm import is_osm_file, osm_tag, read_osm_layer
from urbangng.loaders.vector import read_layer
from urbangng.projection import declare_crs, require_metric_crs, to_metric

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["load_buildings", "load_parcels"]

log = logging.getLogger(__name__)

#: Columns that give the storeys above ground, by source, in order of preference.
LEVEL_COLUMNS = (
    "building:levels",  # OpenStreetMap
    "lev_above",  # Spanish Catastro, cons.shp-style layers
    "numberOfFloorsAboveGround",  # INSPIRE BuildingPart (Catastro GML)
    "levels",
)
#: Columns that count dwellings (Catastro cons.shp).
DWELLING_COLUMNS = ("dwellings", "numberOfDwellings")


def load_parcels(
    source: Any,
    *,
    layer: str | None = None,
    crs: Any = "auto",
    assume_crs: Any = None,
    check_crs: bool = True,
) -> "gpd.GeoDataFrame":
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
        (:func:`urbangng.projection.check_coordinates`). ``False`` skips the
        check that coordinates lie in the CRS's area of use.

    Examples
    --------
    >>> from urbangng import datasets, load_parcels
    >>> plots = load_parcels(datasets.get_path("bubenec"), layer="plots")
    >>> plots.crs.to_epsg(), len(plots)
    (32633, 407)
    """
    gdf = _polygons(_read(source, layer, osm_layer=None), crs=crs, assume_crs=assume_crs, check_crs=check_crs,
                    what="parcels")
    gdf["area_m2"] = gdf.geometry.area
    return gdf


def load_buildings(
    source: Any,
    *,
    layer: str | None = None,
    crs: Any = "auto",
    assume_crs: Any = None,
    check_crs: bool = True,
    levels: str | float | None = None,
    default_levels: float | None = 1.0,
) -> "gpd.GeoDataFrame":
    """Building footprints as valid polygons in a metric CRS, with floor areas.

    Adds ``area_m2`` (footprint), ``levels`` (storeys above ground),
    ``floor_area_m2`` (``area_m2 * levels``) and, where the source counts
    them, ``dwellings``. Levels come from ``levels`` when given (a column name,
    or one number for every building), else from the first of
    ``building:levels`` (OpenStreetMap), ``lev_above`` (Catastro),
    ``numberOfFloorsAboveGround`` (INSPIRE) or ``levels``; a building whose
    levels are unknown gets ``default_levels`` (``None`` leaves it NaN).

    Parameters
    ----------
    source : path or GeoDataFrame
        An OpenStreetMap extract (``.osm.pbf``, ``.osm``, ``.osm.bz2``,
        ``.osm.gz``: every ``building=*`` area, ways and multipolygon
        relations), any polygon layer GDAL reads (including Catastro
        ``cons.shp`` and INSPIRE ``buildingpart`` GML), or a GeoDataFrame.
    layer, crs, assume_crs, check_crs
        As in :func:`load_parcels`.
    levels : str or float, optional
        Column of storeys, or one number for all.
    default_levels : float or None, default 1
        Storeys of a building whose levels the source does not give.

    Examples
    --------
    >>> from urbangng import datasets, load_buildings
    >>> parts = load_buildings(datasets.get_path("catastro-tenerife"))
    >>> int(parts["dwellings"].sum()) > 0
    True
    """
    raw = _read(source, layer, osm_layer="multipolygons")
    if _is_osm(source):
        raw = raw[raw["building"].notna() & (raw["building"] != "no")] if "building" in raw.columns else raw.iloc[:0]
        if raw.empty:
            raise DataError(f"{str(source)!r} has no building (no area tagged building=*)")
        raw = raw.assign(**{"building:levels": osm_tag(raw, "building:levels")})
    gdf = _polygons(raw, crs=crs, assume_crs=assume_crs, check_crs=check_crs, what="buildings")
    gdf["area_m2"] = gdf.geometry.area
    gdf["levels"] = _levels(gdf, levels, default_levels)
    gdf["floor_area_m2"] = gdf["area_m2"] * gdf["levels"]
    for column in DWELLING_COLUMNS:
        if column in gdf.columns:
            gdf["dwellings"] = _numeric(gdf[column], column)
            break
    return gdf


# ----------------------------------------------------------------- helpers
def _is_osm(source: Any) -> bool:
    return isinstance(source, (str, PathLike)) and is_osm_file(source)


def _read(source: Any, layer: str | None, *, osm_layer: str | None) -> "gpd.GeoDataFrame":
    import geopandas as gpd

    if isinstance(source, gpd.GeoDataFrame):
        return source.copy()
    if isinstance(source, gpd.GeoSeries):
        return gpd.GeoDataFrame(geometry=source)
    if not isinstance(source, (str, PathLike)):
        raise ParameterError(f"source must be a file path or a GeoDataFrame, got {type(source).__name__}")
    if _is_osm(source):
        if osm_layer is None:
            raise ParameterError(f"{str(source)!r} is an OpenStreetMap extract: it has no parcels")
        return read_osm_layer(source, layer or osm_layer)
    return read_layer(source, layer=layer)


def _polygons(
    gdf: "gpd.GeoDataFrame", *, crs: Any, assume_crs: Any, check_crs: bool, what: str
) -> "gpd.GeoDataFrame":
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
        raise DataError(f"the {what} layer has no polygon feature ({len(gdf)} features read)")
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


def _numeric(values: pd.Series, column: str) -> pd.Series:
    numbers_ = pd.to_numeric(values, errors="coerce")
    bad = values.notna() & numbers_.isna()
    if bad.any():
        log.info("ignored %d non-numeric values of %r (e.g. %r)", int(bad.sum()), column, values[bad].iloc[0])
    if (numbers_ < 0).any():
        raise DataError(f"column {column!r} has negative values (e.g. {numbers_[numbers_ < 0].iloc[0]!r})")
    return numbers_.astype(float)


def _levels(gdf: "gpd.GeoDataFrame", levels: str | float | None, default: float | None) -> pd.Series:
    if isinstance(levels, numbers.Real) and not isinstance(levels, bool):
        if not (np.isfinite(levels) and levels >= 0):
            raise ParameterError(f"levels must be a non-negative number or a column name, got {levels!r}")
        return pd.Series(float(levels), index=gdf.index)
    if levels is not None:
        if levels not in gdf.columns:
            raise ParameterError(f"levels column {levels!r} not in the layer; columns: {list(gdf.columns)}")
        column = levels
    else:
        column = next((c for c in LEVEL_COLUMNS if c in gdf.columns), None)
    found = _numeric(gdf[column], column) if column else pd.Series(np.nan, index=gdf.index)
    if column:
        log.info("levels from column %r (%d of %d buildings)", column, int(found.notna().sum()), len(found))
    if default is not None:
        if not (np.isfinite(default) and default >= 0):
            raise ParameterError(f"default_levels must be a non-negative number or None, got {default!r}")
        found = found.fillna(float(default))
    return found
