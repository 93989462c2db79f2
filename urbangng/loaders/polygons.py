"""Building footprints and cadastral parcels as clean, projected polygon layers.

Dwellings
---------
:func:`load_buildings` gives every building a ``dwellings`` value and says in
``dwellings_source`` where it came from:

* ``"data"``: the source's own dwelling count (:data:`DWELLING_COLUMNS`, e.g.
  Catastro's ``dwellings``), kept as it is (missing values stay NaN). Only
  when the source has no such column are the dwellings of every building
  taken from the rest of this list.
* ``"building:flats"``: the OpenStreetMap tag ``building:flats``, where it is a
  non-negative number.
* ``"building type"``: by the ``building=*`` type (:data:`DWELLING_RULES`):
  1 for a house (``house``, ``detached``, ``semidetached_house``,
  ``bungalow``, ...); 0 for a building nobody lives in (``commercial``,
  ``industrial``, ``church``, ``garage``, ``shed``, ...); and for a
  ``terrace``, one per :data:`TERRACE_HOUSE_FOOTPRINT_M2` (50 m²) of
  footprint, at least 1.
* ``"floor area"``: ``apartments`` and ``residential``: the floor area
  (``floor_area_m2``) over :data:`FLOOR_AREA_PER_DWELLING_M2` (80 m²), at
  least 1.
* ``"floor area, type unknown"``: ``building=yes``, any other type and no
  type: 0 when the footprint is under :data:`OUTBUILDING_FOOTPRINT_M2` (30 m²:
  a shed, garage or kiosk), else the floor area over 80 m², at least 1.

Estimates are rounded to whole dwellings (halves up). Where the levels are
unknown and ``default_levels=None`` the footprint stands for the floor area.
The constants are assumptions, not measurements (gross floor area per
dwelling: a flat of about 65 m² of living space with its share of walls,
stairs and corridors); a town with its own dwelling counts should give them as
a column. docs/dwellings.md explains the rule.
"""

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

#: Gross floor area (m², footprint times storeys) per dwelling, for buildings
#: whose dwellings are estimated from their floor area.
FLOOR_AREA_PER_DWELLING_M2 = 80.0
#: Footprint (m²) of one house of a ``building=terrace`` (a row mapped as one way).
TERRACE_HOUSE_FOOTPRINT_M2 = 50.0
#: Footprint (m²) under which a building of unknown type is an outbuilding without dwellings.
OUTBUILDING_FOOTPRINT_M2 = 30.0
#: How the dwellings of a building follow from its OSM ``building=*`` type:
#: ``"one"`` dwelling, ``"none"``, ``"terrace"`` (one per
#: :data:`TERRACE_HOUSE_FOOTPRINT_M2` of footprint) or ``"floor area"`` (one per
#: :data:`FLOOR_AREA_PER_DWELLING_M2`). Types not listed (``yes`` included)
#: are estimated by floor area unless smaller than :data:`OUTBUILDING_FOOTPRINT_M2`.
DWELLING_RULES: dict[str, str] = {
    **dict.fromkeys(("house", "detached", "semidetached_house", "bungalow", "farm", "cabin", "static_caravan",
                     "houseboat"), "one"),
    "terrace": "terrace",
    **dict.fromkeys(("apartments", "residential"), "floor area"),
    **dict.fromkeys((
        "commercial", "industrial", "retail", "office", "warehouse", "supermarket", "kiosk", "hotel",
        "church", "chapel", "cathedral", "mosque", "temple", "synagogue", "shrine", "religious", "monastery",
        "garage", "garages", "carport", "parking", "shed", "roof", "hangar", "barn", "cowshed", "stable", "sty",
        "greenhouse", "farm_auxiliary", "school", "university", "college", "kindergarten", "hospital",
        "public", "civic", "government", "fire_station", "train_station", "transportation", "museum",
        "sports_hall", "sports_centre", "stadium", "grandstand", "pavilion", "toilets", "service",
        "transformer_tower", "water_tower", "bunker", "bridge", "construction", "ruins",
    ), "none"),
}


def load_parcels(
    source: Any,
    *,
    layer: str | None = None,
    crs: Any = "auto",
    assume_crs: Any = None,
    check_crs: bool = True,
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
) -> gpd.GeoDataFrame:
    """Building footprints as valid polygons in a metric CRS, with floor areas.

    Adds ``area_m2`` (footprint), ``levels`` (storeys above ground),
    ``floor_area_m2`` (``area_m2 * levels``), ``dwellings`` and
    ``dwellings_source``. Levels come from ``levels`` when given (a column name,
    or one number for every building), else from the first of
    ``building:levels`` (OpenStreetMap), ``lev_above`` (Catastro),
    ``numberOfFloorsAboveGround`` (INSPIRE) or ``levels``; a building whose
    levels are unknown gets ``default_levels`` (``None`` leaves it NaN).

    Dwellings come from the source's dwelling column (``dwellings`` or
    ``numberOfDwellings``; ``dwellings_source`` ``"data"``) when it has one.
    Otherwise every building gets one, by the first rule that applies:

    1. ``building:flats`` (OSM tag), a non-negative number: ``"building:flats"``;
    2. by its ``building=*`` type (:data:`DWELLING_RULES`), ``"building type"``:
       1 for ``house``, ``detached``, ``semidetached_house``, ``bungalow``,
       ``farm``, ``cabin``, ``static_caravan``, ``houseboat``; 0 for a
       non-residential type (``commercial``, ``industrial``, ``retail``,
       ``office``, ``church``, ``garage``, ``shed``, ``school``, ``hotel``,
       ...); ``terrace``: ``area_m2 / 50`` (:data:`TERRACE_HOUSE_FOOTPRINT_M2`),
       at least 1;
    3. ``apartments`` and ``residential``: ``floor_area_m2 / 80``
       (:data:`FLOOR_AREA_PER_DWELLING_M2`), at least 1: ``"floor area"``;
    4. ``yes``, any other type or none: 0 when ``area_m2`` is under 30
       (:data:`OUTBUILDING_FOOTPRINT_M2`), else ``floor_area_m2 / 80``, at
       least 1: ``"floor area, type unknown"``.

    Estimates are rounded to whole dwellings (halves up); where
    ``floor_area_m2`` is NaN (``default_levels=None``) the footprint stands
    for it. Every estimate is finite and non-negative.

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
    >>> int(parts["dwellings"].sum()) > 0, set(parts["dwellings_source"])
    (True, {'data'})
    """
    raw = _read(source, layer, osm_layer="multipolygons")
    if _is_osm(source):
        raw = raw[raw["building"].notna() & (raw["building"] != "no")] if "building" in raw.columns else raw.iloc[:0]
        if raw.empty:
            raise DataError(f"{str(source)!r} has no building (no area tagged building=*)")
        raw = raw.assign(**{key: osm_tag(raw, key) for key in ("building:levels", "building:flats")})
    gdf = _polygons(raw, crs=crs, assume_crs=assume_crs, check_crs=check_crs, what="buildings")
    gdf["area_m2"] = gdf.geometry.area
    gdf["levels"] = _levels(gdf, levels, default_levels)
    gdf["floor_area_m2"] = gdf["area_m2"] * gdf["levels"]
    column = next((c for c in DWELLING_COLUMNS if c in gdf.columns), None)
    if column is not None:
        gdf["dwellings"] = _numeric(gdf[column], column)
        gdf["dwellings_source"] = "data"
    else:
        gdf["dwellings"], gdf["dwellings_source"] = _estimated_dwellings(gdf)
    return gdf


# ----------------------------------------------------------------- helpers
def _is_osm(source: Any) -> bool:
    return isinstance(source, (str, PathLike)) and is_osm_file(source)


def _read(source: Any, layer: str | None, *, osm_layer: str | None) -> gpd.GeoDataFrame:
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


def _estimated_dwellings(gdf: gpd.GeoDataFrame) -> tuple[pd.Series, pd.Series]:
    """Dwellings of each building and where they come from, by the rule of :func:`load_buildings`."""
    area = gdf["area_m2"].to_numpy(dtype=np.float64)
    floor = gdf["floor_area_m2"].to_numpy(dtype=np.float64)
    floor = np.where(np.isfinite(floor), floor, area)  # levels unknown: the footprint alone

    def whole(x: np.ndarray) -> np.ndarray:
        return np.maximum(np.floor(x + 0.5), 1.0)  # halves up, at least one dwelling

    kind = osm_tag(gdf, "building").astype("string").str.strip().str.lower()
    rule = kind.map(DWELLING_RULES).fillna("unknown").to_numpy(dtype=object)
    dwellings = np.select(
        [rule == "one", rule == "none", rule == "terrace", rule == "floor area"],
        [np.ones_like(area), np.zeros_like(area), whole(area / TERRACE_HOUSE_FOOTPRINT_M2),
         whole(floor / FLOOR_AREA_PER_DWELLING_M2)],
        default=np.where(area < OUTBUILDING_FOOTPRINT_M2, 0.0, whole(floor / FLOOR_AREA_PER_DWELLING_M2)),
    )
    source = np.select([np.isin(rule, ("one", "none", "terrace")), rule == "floor area"],
                       ["building type", "floor area"], default="floor area, type unknown").astype(object)
    flats_tag = osm_tag(gdf, "building:flats")
    flats = pd.to_numeric(flats_tag, errors="coerce").to_numpy(dtype=np.float64)
    tagged = np.isfinite(flats) & (flats >= 0)
    unusable = int((flats_tag.notna().to_numpy() & ~tagged).sum())
    if unusable:
        # "4-6" or "-1" says too little to count: the building falls back on its type.
        log.info("ignored %d building:flats values that are not a non-negative number", unusable)
    dwellings[tagged], source[tagged] = flats[tagged], "building:flats"
    log.info("dwellings estimated for %d buildings (the layer has no dwelling column): %s", len(gdf),
             ", ".join(f"{n} by {s}" for s, n in pd.Series(source).value_counts().items()))
    return pd.Series(dwellings, index=gdf.index), pd.Series(source, index=gdf.index, dtype=object)


def _levels(gdf: gpd.GeoDataFrame, levels: str | float | None, default: float | None) -> pd.Series:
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
