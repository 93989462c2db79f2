"""Building footprints with their dwellings, storeys, height and use, read by meaning from the data.

:func:`load_buildings` finds each attribute in the first field of
:mod:`urbangng.loaders.schemas` that the layer has (OpenStreetMap, INSPIRE
and Spain's Catastro, IGN BD TOPO, the Dutch BAG and 3D BAG, German ALKIS
and LoD2, the Finnish registers, the Ordnance Survey, NYC and Overture), or
in the columns the caller names, and records where every value came from:

* ``dwellings`` and ``dwellings_source``: the data's count (the source is
  the column, e.g. ``"NB_LOGTS"``), kept as it is, 0 included. Only a
  building with no count is estimated (:func:`estimate_dwellings`, the
  source ``"estimated: ..."``), by its use and its floor area, which counts
  its storeys where they are known.
* ``levels`` and ``levels_source``: storeys above ground from the data (the
  column), from its height over a storey of :data:`STOREY_HEIGHT_M`
  (``"HAUTEUR / 3 m"``), from the parts of the building (``"its parts"``),
  the number the caller gave (``"given"``), or ``default_levels``
  (``"assumed"``; ``"unknown"`` when that is None).
* ``height_m`` and ``height_source``, when the data has a height.
* ``use``: the data's own use value, when it has one.

A cadastre's building layer can hold more than buildings. Spain's Catastro
(``cons.shp`` as CatAtom2Osm writes it) puts each building's parts, with
their storeys, beside the building that carries the dwellings, and its
swimming pools among them. A construction that is no building (INSPIRE's
``nature`` of a pool, a pylon) is left out; a part (a feature with neither a
dwelling count nor a use, named after a building, ``<id>_part1``, or lying
mostly within one) is folded into its building, whose floor area becomes the
sum of its parts' and whose storeys those of its tallest part. So every
floor and every dwelling counts once. A feature with neither a count nor a
use, in a layer that gives both to its buildings, is none of them (a site
outline, a stray) and is left out too. docs/dwellings.md explains the rule.
"""

from __future__ import annotations

import logging
import numbers
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
import shapely

from urbangng._errors import DataError, ParameterError
from urbangng.loaders import schemas
from urbangng.loaders.osm import OSM_LAYERS, osm_layer_of, osm_tag
from urbangng.loaders.polygons import column_hint, is_osm, polygons, read_source
from urbangng.loaders.sources import ASSUMED, GIVEN, PARTS, UNKNOWN, BuildingSources, building_sources

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = [
    "estimate_dwellings",
    "load_buildings",
    "DWELLING_RULES",
    "FLOOR_AREA_PER_DWELLING_M2",
    "OUTBUILDING_FOOTPRINT_M2",
    "STOREY_HEIGHT_M",
    "TERRACE_HOUSE_FOOTPRINT_M2",
    "BuildingSources",
    "building_sources",
]

log = logging.getLogger(__name__)

#: Gross floor area (m², footprint times storeys) per dwelling, for buildings
#: whose dwellings are estimated from their floor area.
FLOOR_AREA_PER_DWELLING_M2 = 80.0
#: Footprint (m²) of one house of a ``building=terrace`` (a row mapped as one way).
TERRACE_HOUSE_FOOTPRINT_M2 = 50.0
#: Footprint (m²) under which a building of unknown use is an outbuilding without dwellings.
OUTBUILDING_FOOTPRINT_M2 = 30.0
#: Height (m) of one storey, for the storeys of a building whose data gives only its height: 3 m, the
#: storey that 3D city models take (Biljecki, Ledoux and Stoter 2017, "Generating 3D city models without
#: elevation data", Comput. Environ. Urban Syst. 64) and about a residential floor with its slab.
STOREY_HEIGHT_M = 3.0
#: A part is folded into the building holding at least this share of its footprint.
PART_WITHIN_SHARE = 0.5
#: OpenStreetMap's building types and their dwelling rules (:data:`urbangng.loaders.schemas.RULES`).
DWELLING_RULES = schemas.OSM_USES

#: ``dwellings_source`` of the estimates, by the rule that made them.
ESTIMATES = {"one": "estimated: use", "two": "estimated: use", "terrace": "estimated: use",
             "none": "estimated: use", "floor area": "estimated: floor area",
             "unknown": "estimated: floor area, use unknown"}


def load_buildings(
    source: Any,
    *,
    layer: str | None = None,
    crs: Any = "auto",
    assume_crs: Any = None,
    check_crs: bool = True,
    dwellings: str | None = None,
    levels: str | float | None = None,
    height: str | None = None,
    default_levels: float | None = 1.0,
    storey_height_m: float = STOREY_HEIGHT_M,
    encoding: str | None = None,
) -> gpd.GeoDataFrame:
    """Building footprints as valid 2-D polygons in a metric CRS, with dwellings, storeys and floor areas.

    Adds ``area_m2`` (footprint), ``levels`` and ``levels_source``,
    ``floor_area_m2`` (``area_m2 * levels``; for a building folded from its
    parts, the sum of theirs), ``dwellings`` and ``dwellings_source``, and,
    where the data has them, ``height_m``, ``height_source`` and ``use``
    (see the module docstring). Each is read from the first field of
    :mod:`urbangng.loaders.schemas` the layer has, case aside, unless a
    column is named here.

    Dwellings the data counts are kept as they are (0 stays 0). A building
    without a count gets one by the first rule that applies to its use
    (:data:`urbangng.loaders.schemas.RULES`):

    1. a house: 1; a two-dwelling house: 2; a terrace: ``area_m2 / 50``
       (:data:`TERRACE_HOUSE_FOOTPRINT_M2`), at least 1; a use nobody lives
       in (shops, offices, churches, sheds, BD TOPO's *Annexe*): 0, all
       ``"estimated: use"``;
    2. flats and any other housing: ``floor_area_m2 / 80``
       (:data:`FLOOR_AREA_PER_DWELLING_M2`), at least 1 where it has a floor
       above ground: ``"estimated: floor area"``;
    3. a use that says nothing (``building=yes``, *Indifférencié*) or no use:
       0 under 30 m² of footprint (:data:`OUTBUILDING_FOOTPRINT_M2`), else as
       flats: ``"estimated: floor area, use unknown"``.

    Estimates are rounded to whole dwellings (halves up); where
    ``floor_area_m2`` is NaN (``default_levels=None``) the footprint stands
    for it.

    Parameters
    ----------
    source : path or GeoDataFrame
        An OpenStreetMap extract (``.osm.pbf``, ``.osm``, ``.osm.bz2``,
        ``.osm.gz``: every ``building=*`` area, ways and multipolygon
        relations), any polygon layer GDAL reads (a national building layer,
        Catastro ``cons.shp``, INSPIRE GML), or a GeoDataFrame. Z and M
        coordinates are dropped.
    layer, crs, assume_crs, check_crs
        As in :func:`urbangng.load_parcels`.
    dwellings : str, optional
        The column that counts dwellings (default: the first of
        :data:`urbangng.loaders.schemas.DWELLING_FIELDS` the layer has).
    levels : str or float, optional
        The column of storeys above ground (default: the first of
        :data:`urbangng.loaders.schemas.LEVEL_FIELDS`), or one number for
        every building.
    height : str, optional
        The column of heights above ground in metres (default: the first of
        :data:`urbangng.loaders.schemas.HEIGHT_FIELDS`, in its own unit). A
        building with a height and no storeys gets ``height / storey_height_m``
        storeys, rounded, at least 1.
    default_levels : float or None, default 1
        Storeys of a building whose storeys and height the data does not give
        (``"assumed"``); None leaves them NaN.
    storey_height_m : float, default 3
        The height of one storey (:data:`STOREY_HEIGHT_M`).
    encoding : str, optional
        The text encoding of a file that does not declare one (a Shapefile's
        ``.dbf`` without a ``.cpg``), e.g. ``"cp1252"``; see
        :func:`urbangng.read_layer`.

    Returns
    -------
    GeoDataFrame
        Indexed 0, 1, ...; :func:`building_sources` sums up where its values came from.

    Examples
    --------
    >>> from urbangng import datasets, load_buildings
    >>> homes = load_buildings(datasets.get_path("catastro-tenerife"))
    >>> sources = homes["dwellings_source"].value_counts()
    >>> int(sources["dwellings"]), int(homes.loc[homes["dwellings_source"] == "dwellings", "dwellings"].sum())
    (327, 298)
    """
    _check_parameters(dwellings=dwellings, levels=levels, height=height, default_levels=default_levels,
                      storey_height_m=storey_height_m)
    raw = read_source(source, layer, osm_layer="multipolygons", encoding=encoding)
    if is_osm(source):
        raw = _osm_buildings(raw, source, layer)
    elif osm_layer_of(source) is not None:  # an extract's layer read from a converted region
        raw = _osm_buildings(raw, "the OpenStreetMap region", osm_layer_of(source))
    gdf = polygons(raw, crs=crs, assume_crs=assume_crs, check_crs=check_crs, what="buildings")
    gdf = _without_other_constructions(gdf)
    earlier = {c: gdf[c].copy() for c in ("dwellings_source", "levels_source") if c in gdf.columns}
    gdf["area_m2"] = gdf.geometry.area
    use_value, rule = _uses(gdf)
    if use_value is not None:
        gdf["use"] = use_value
    heights, height_from = _heights(gdf, height)
    if height_from is not None:
        gdf["height_m"], gdf["height_source"] = heights, height_from
    gdf["levels"], gdf["levels_source"] = _levels(gdf, levels, heights, height_from, default_levels,
                                                 storey_height_m)
    gdf["floor_area_m2"] = gdf["area_m2"] * gdf["levels"]
    counted, count_from = _dwelling_counts(gdf, dwellings)
    no_use = np.ones(len(gdf), bool) if use_value is None else use_value.isna().to_numpy()
    if count_from is not None:
        gdf, keep = _fold_parts(gdf, counted, no_use)
        counted, rule, no_use = counted[keep], rule[keep], no_use[keep]
        uncounted = np.isnan(counted)
        # Where most counted buildings have a use and no feature without a count has one (a cadastre counts
        # every building it describes), a feature with neither is none of its buildings (a site outline, a
        # stray): it holds no floor and no dwelling.
        described = use_value is not None and uncounted.any() and not uncounted.all() and \
            (~no_use[~uncounted]).mean() > 0.5 and no_use[uncounted].all()
        if described:
            log.info("left out %d features with neither a dwelling count (%s) nor a use, in a layer that gives "
                     "both to its buildings: none of its buildings (a site outline, a stray)", int(uncounted.sum()),
                     count_from)
            gdf, counted, rule = gdf[~uncounted], counted[~uncounted], rule[~uncounted]
    gdf["dwellings"], gdf["dwellings_source"] = estimate_dwellings(gdf, rule, counted, count_from)
    # A layer urbangng wrote keeps the sources it recorded (its dwellings and levels are then its own columns).
    for column, own in (("dwellings_source", "dwellings"), ("levels_source", "levels")):
        if column in earlier and gdf[column].eq(own).any():
            before = earlier[column].reindex(gdf.index)  # the rows kept (parts folded, strays left out)
            mine = gdf[column].eq(own) & before.notna()
            gdf.loc[mine, column] = before[mine]
    sources = building_sources(gdf)
    log.info("%s", sources.sentence() if sources else "")
    return _without_case_twins(gdf.reset_index(drop=True), {count_from, *(c for _, c in schemas.find_all(
        gdf.columns, [*schemas.LEVEL_FIELDS, *schemas.HEIGHT_FIELDS, *schemas.USE_FIELDS]))})


#: The columns :func:`load_buildings` adds.
OUTPUTS = ("area_m2", "use", "height_m", "height_source", "levels", "levels_source", "floor_area_m2", "dwellings",
           "dwellings_source")


def _without_case_twins(gdf: gpd.GeoDataFrame, read: set[Any]) -> gpd.GeoDataFrame:
    """No column of the data that differs from one added only in case: a GeoPackage (SQLite) takes them for one.

    A twin the loader read (``Levels`` for ``levels``) is dropped, its values being in the added column and its
    name in the ``*_source``; any other is kept under a name of its own (``Use_1``), logged.
    """
    added = {c.casefold(): c for c in OUTPUTS if c in gdf.columns}
    twins = [c for c in gdf.columns if str(c).casefold() in added and c != added[str(c).casefold()]]
    if not twins:
        return gdf
    drop = [c for c in twins if c in read]
    taken = {str(c).casefold() for c in gdf.columns}
    rename = {}
    for c in twins:
        if c in read:
            continue
        i = 1
        while f"{c}_{i}".casefold() in taken:
            i += 1
        rename[c] = f"{c}_{i}"
        taken.add(rename[c].casefold())
    if drop or rename:
        log.info("the data's columns %s differ only in case from the ones added: %s", ", ".join(map(str, twins)),
                 "; ".join([*(f"{c} dropped (read into {added[str(c).casefold()]})" for c in drop),
                            *(f"{c} kept as {n}" for c, n in rename.items())]))
    return gdf.drop(columns=drop).rename(columns=rename)


def _check_parameters(*, dwellings: Any, levels: Any, height: Any, default_levels: Any,
                      storey_height_m: Any) -> None:
    from urbangng._support.validation import check_number

    for name, value in (("dwellings", dwellings), ("height", height)):
        if value is not None and not isinstance(value, str):
            raise ParameterError(f"{name} must be a column name or None, got {value!r}")
    if isinstance(levels, numbers.Real) and not isinstance(levels, bool):
        check_number("levels", levels, low=0.0, what="a non-negative number or a column name")
    elif levels is not None and not isinstance(levels, str):
        raise ParameterError(f"levels must be a non-negative number or a column name, got {levels!r}")
    check_number("default_levels", default_levels, low=0.0, none=True, what="a non-negative number or None")
    check_number("storey_height_m", storey_height_m, low=0.0, low_open=True, what="a positive height in metres")


def _osm_buildings(raw: gpd.GeoDataFrame, source: Any, layer: str | None) -> gpd.GeoDataFrame:
    """The building areas of an OSM layer, with the tags the loader reads as columns."""
    if layer not in (None, "multipolygons"):
        kind = {"points": "points (OSM nodes)", "lines": "lines (open ways)",
                "multilinestrings": "multilinestring relations", "other_relations": "other relations"}
        raise DataError(
            f"layer {layer!r} of the OpenStreetMap extract {str(source)!r} holds {kind.get(layer, layer)}, not "
            f"building areas: buildings are in its 'multipolygons' layer, which is read without --layer (layer=); "
            f"to mesh its {layer} as they are, read them as --kind features or geometries (its layers: "
            f"{', '.join(OSM_LAYERS)})")
    raw = raw[raw["building"].notna() & (raw["building"] != "no")] if "building" in raw.columns else raw.iloc[:0]
    if raw.empty:
        raise DataError(f"{str(source)!r} has no building (no area tagged building=*)")
    return raw.assign(**{key: osm_tag(raw, key) for key in ("building:levels", "building:flats", "height")})


def _without_other_constructions(gdf: gpd.GeoDataFrame) -> gpd.GeoDataFrame:
    """The buildings without the constructions that are none (a cadastre's swimming pools)."""
    found = schemas.find(gdf.columns, [schemas.Field("nature", "INSPIRE constructionNature")])
    if found is None:
        return gdf
    nature = gdf[found[1]].map(lambda v: schemas.normalise(v).replace(" ", "") if isinstance(v, str) else "")
    other = nature.isin(schemas.OTHER_CONSTRUCTIONS).to_numpy()
    if not other.any():
        return gdf
    if other.all():
        raise DataError(f"the buildings layer holds no building: every feature is a construction of another "
                        f"nature ({', '.join(sorted(set(gdf.loc[other, found[1]])))})")
    log.info("left out %d of %d features that are no buildings (%s: %s)", int(other.sum()), len(gdf), found[1],
             ", ".join(sorted(set(gdf.loc[other, found[1]].astype(str)))))
    return gdf[~other].reset_index(drop=True)


def _uses(gdf: gpd.GeoDataFrame) -> tuple[pd.Series | None, np.ndarray]:
    """The data's use of each building (its first use field with a value; None: no use field), and its rule."""
    found = schemas.find_all(gdf.columns, schemas.USE_FIELDS)
    rule = np.full(len(gdf), "unknown", dtype=object)
    if not found:
        return None, rule
    value = pd.Series(pd.NA, index=gdf.index, dtype=object)
    for use_field, column in found:
        # A city has a few dozen uses among its buildings: each is read once.
        codes, uniques = pd.factorize(gdf[column], use_na_sentinel=True)
        words = [_as_text(u) for u in uniques]
        given = (codes >= 0) & np.isin(codes, [i for i, w in enumerate(words) if w.strip()])
        value = value.where(value.notna() | ~given, gdf[column].astype(object))
        by_code = np.array([use_field.rule(schemas.normalise(w)) for w in words] + ["unknown"], dtype=object)
        rules = by_code[codes]  # -1 (no value) takes the last: unknown
        open_ = rule == "unknown"
        rule[open_] = rules[open_]
    log.debug("use from %s", ", ".join(c for _, c in found))
    return value, rule


def _as_text(value: Any) -> str:
    """A use value as text: a whole number as one (GDAL reads an integer field with gaps as 1010.0)."""
    if isinstance(value, (float, np.floating)) and np.isfinite(value) and float(value).is_integer():
        return str(int(value))
    return str(value)


def _column(gdf: gpd.GeoDataFrame, name: str, what: str) -> str:
    """The layer's column named ``name`` (case aside, when only one matches), or a ParameterError."""
    if name in gdf.columns:
        return name
    folded = [c for c in gdf.columns if str(c).casefold() == name.casefold()]
    if len(folded) == 1:
        return str(folded[0])
    raise ParameterError(f"{what} column {name!r} not in the buildings layer" + column_hint(name, gdf.columns))


def _numbers(values: pd.Series, column: str, *, zero_is_unknown: bool = False) -> np.ndarray:
    """A column as non-negative numbers: text that is no number, negative codes (-1, -999) and NaN are unknown."""
    found = np.array(pd.to_numeric(values, errors="coerce"), dtype=np.float64)
    text = values.notna().to_numpy() & np.isnan(found)
    if text.any():
        log.info("%s: %d values are not numbers and count as unknown (e.g. %r)", column, int(text.sum()),
                 values[text].iloc[0])
    negative = found < 0
    if negative.any():
        log.info("%s: %d negative values (a code for unknown, e.g. %g) count as unknown", column,
                 int(negative.sum()), found[negative][0])
    found[negative | (zero_is_unknown & (found == 0))] = np.nan
    return found


def _heights(gdf: gpd.GeoDataFrame, height: str | None) -> tuple[np.ndarray, Any]:
    """Each building's height above ground (m), NaN where unknown, and where it came from (None: no field)."""
    if height is not None:
        column = _column(gdf, height, "height")
        fields: list[tuple[schemas.Field, str]] = [(schemas.Field(column, "given", "m"), column)]
    else:
        fields = schemas.find_all(gdf.columns, schemas.HEIGHT_FIELDS)
        fields = [(f, c) for f, c in fields if f.ground is None or schemas.find(gdf.columns, [schemas.Field(
            f.ground, "")])]
    if not fields:
        return np.full(len(gdf), np.nan), None
    out = np.full(len(gdf), np.nan)
    source = np.full(len(gdf), None, dtype=object)
    for f, column in fields:
        if pd.api.types.is_numeric_dtype(gdf[column]):
            metres = gdf[column].to_numpy(dtype=np.float64, na_value=np.nan) * schemas.length_m(1.0, f.unit)
        else:  # text with its own units (OSM's "12 m", "40'"): each distinct value read once
            codes, uniques = pd.factorize(gdf[column], use_na_sentinel=True)
            metres = np.r_[[schemas.length_m(u, f.unit) for u in uniques], np.nan][codes]
        label = column
        if f.ground is not None:
            ground = schemas.find(gdf.columns, [schemas.Field(f.ground, "")])[1]  # may lie below the datum
            metres = metres - np.array(pd.to_numeric(gdf[ground], errors="coerce"), dtype=np.float64)
            label = f"({column} - {ground})"
        metres[~(metres > 0)] = np.nan  # 0, negative or missing: no height known
        fill = np.isnan(out) & np.isfinite(metres)
        out[fill], source[fill] = metres[fill], label
    known = int(np.isfinite(out).sum())
    log.debug("heights from %s (%d of %d buildings)", ", ".join(c for _, c in fields), known, len(gdf))
    return out, pd.Series(source, index=gdf.index, dtype=object)


def _levels(gdf: gpd.GeoDataFrame, levels: str | float | None, heights: np.ndarray, height_from: Any,
            default: float | None, storey_height: float) -> tuple[pd.Series, pd.Series]:
    """Storeys above ground of each building, and where they came from."""
    n = len(gdf)
    if isinstance(levels, numbers.Real) and not isinstance(levels, bool):
        return pd.Series(float(levels), index=gdf.index), pd.Series(GIVEN, index=gdf.index, dtype=object)
    if levels is not None:
        column = _column(gdf, levels, "levels")
        fields = [(schemas.Field(column, "given"), column)]
    else:
        fields = schemas.find_all(gdf.columns, schemas.LEVEL_FIELDS)[:1]
    out = np.full(n, np.nan)
    source = np.full(n, UNKNOWN, dtype=object)
    for f, column in fields:
        out = _numbers(gdf[column], column, zero_is_unknown=f.zero_is_unknown)
        source[np.isfinite(out)] = column
        log.debug("storeys from %r (%d of %d buildings)", column, int(np.isfinite(out).sum()), n)
    from_height = np.isnan(out) & np.isfinite(heights)
    if from_height.any():
        out[from_height] = np.maximum(np.floor(heights[from_height] / storey_height + 0.5), 1.0)
        source[from_height] = [f"{h} / {storey_height:g} m" for h in np.asarray(height_from)[from_height]]
    if default is not None:
        assumed = np.isnan(out)
        out[assumed], source[assumed] = float(default), ASSUMED
    return pd.Series(out, index=gdf.index), pd.Series(source, index=gdf.index, dtype=object)


def _dwelling_counts(gdf: gpd.GeoDataFrame, dwellings: str | None) -> tuple[np.ndarray, str | None]:
    """Each building's dwelling count in the data (NaN where it gives none), and the column it came from."""
    if dwellings is not None:
        found: tuple[Any, str] | None = (schemas.Field(dwellings, "given"), _column(gdf, dwellings, "dwellings"))
    else:
        found = schemas.find(gdf.columns, schemas.DWELLING_FIELDS)
    if found is None:
        return np.full(len(gdf), np.nan), None
    f, column = found
    counts = _numbers(gdf[column], column)
    if f.only_where is not None:
        where = schemas.find(gdf.columns, [schemas.Field(f.only_where[0], "")])
        match = (gdf[where[1]].map(schemas.normalise) == f.only_where[1]).to_numpy() if where else np.zeros(
            len(gdf), bool)
        counts[~match] = np.nan
    return counts, column


def _fold_parts(gdf: gpd.GeoDataFrame, counted: np.ndarray, no_use: np.ndarray) -> tuple[gpd.GeoDataFrame,
                                                                                        np.ndarray]:
    """Fold the parts of buildings into them; returns the buildings and which rows of ``gdf`` they are.

    A part has neither a dwelling count nor a use, and is named after a
    building (``<localId>_part1``) or lies mostly (:data:`PART_WITHIN_SHARE`)
    within a feature that is not itself a part. Its building takes the sum
    of its parts' floor areas (a part whose storeys are unknown counts with
    the ones assumed) and the storeys of its tallest part, unless it has
    storeys of its own.
    """
    candidate = np.isnan(counted) & no_use
    owner = np.full(len(gdf), -1, np.int64)
    if not candidate.any():
        return gdf, np.ones(len(gdf), bool)
    ids = schemas.find(gdf.columns, [schemas.Field("localId", "INSPIRE")])
    if ids is not None:
        name = gdf[ids[1]].astype("string")
        row_of = pd.Series(np.arange(len(gdf)), index=name.to_numpy()).groupby(level=0).first()
        ref = name.str.rsplit("_", n=1).str[0].where(name.str.contains("_", regex=False))
        hit = ref.map(row_of).to_numpy(dtype=np.float64, na_value=np.nan)
        by_name = candidate & np.isfinite(hit)
        owner[by_name] = hit[by_name].astype(np.int64)
    rest = np.flatnonzero(candidate & (owner < 0))
    hosts = np.flatnonzero(~candidate)
    if len(rest) and len(hosts):
        geoms = np.asarray(gdf.geometry.values)
        part, host = shapely.STRtree(geoms[hosts]).query(geoms[rest], predicate="intersects")
        share = shapely.area(shapely.intersection(geoms[rest][part], geoms[hosts][host])) / np.maximum(
            shapely.area(geoms[rest][part]), 1e-12)
        ok = share >= PART_WITHIN_SHARE
        part, host, share = part[ok], host[ok], share[ok]
        best = np.lexsort((-share, part))
        first = best[np.r_[True, part[best][1:] != part[best][:-1]]] if len(best) else best
        owner[rest[part[first]]] = hosts[host[first]]
    owner[owner == np.arange(len(gdf))] = -1
    owner[(owner >= 0) & (owner[np.maximum(owner, 0)] >= 0)] = -1  # a part of a part: keep it as it is
    folded = owner >= 0
    if not folded.any():
        return gdf, np.ones(len(gdf), bool)
    gdf = gdf.copy()
    levels = gdf["levels"].to_numpy(dtype=np.float64)
    floor = gdf["floor_area_m2"].to_numpy(dtype=np.float64)
    part_known = folded & np.isfinite(levels) & (gdf["levels_source"].to_numpy() != ASSUMED)
    own_known = ~np.isin(gdf["levels_source"].to_numpy(), (ASSUMED, UNKNOWN))
    hosts_with_parts = np.unique(owner[part_known])
    take = hosts_with_parts[~own_known[hosts_with_parts]]
    if len(take):
        by = owner[folded]
        floor_sum = np.bincount(by, weights=np.nan_to_num(floor[folded]), minlength=len(gdf))
        tallest = np.full(len(gdf), -np.inf)
        np.maximum.at(tallest, owner[part_known], levels[part_known])
        levels_col = gdf["levels_source"].to_numpy(dtype=object)
        gdf.loc[gdf.index[take], "floor_area_m2"] = floor_sum[take]
        gdf.loc[gdf.index[take], "levels"] = tallest[take]
        part_source = pd.Series(levels_col[part_known], index=owner[part_known]).groupby(level=0).first()
        gdf.loc[gdf.index[take], "levels_source"] = [f"{PARTS} ({part_source[t]})" for t in take]
    log.info("folded %d building parts into their %d buildings (the floor area counted once, in the building)",
             int(folded.sum()), len(np.unique(owner[folded])))
    keep = ~folded
    return gdf[keep], keep


def estimate_dwellings(gdf: gpd.GeoDataFrame, rule: np.ndarray, counted: np.ndarray | None = None,
                       count_from: str | None = None) -> tuple[pd.Series, pd.Series]:
    """The dwellings of each building and where they came from: the data's count, else the rule of its use.

    Parameters
    ----------
    gdf : GeoDataFrame
        Buildings with ``area_m2`` and ``floor_area_m2``.
    rule : array of str
        Each building's dwelling rule (:data:`urbangng.loaders.schemas.RULES`).
    counted : array of float, optional
        The data's counts, NaN where it has none.
    count_from : str, optional
        The column they came from (the ``dwellings_source`` of a count).

    Returns
    -------
    (Series, Series)
        ``dwellings`` (finite, non-negative) and ``dwellings_source``.
    """
    area = gdf["area_m2"].to_numpy(dtype=np.float64)
    floor = gdf["floor_area_m2"].to_numpy(dtype=np.float64)
    floor = np.where(np.isfinite(floor), floor, area)  # storeys unknown: the footprint alone

    def whole(x: np.ndarray, at_least: np.ndarray) -> np.ndarray:
        return np.maximum(np.floor(x + 0.5), at_least)  # halves up

    by_floor = whole(floor / FLOOR_AREA_PER_DWELLING_M2, (floor > 0).astype(float))
    dwellings = np.select(
        [rule == "one", rule == "two", rule == "none", rule == "terrace", rule == "floor area"],
        [np.ones_like(area), np.full_like(area, 2.0), np.zeros_like(area),
         whole(area / TERRACE_HOUSE_FOOTPRINT_M2, np.ones_like(area)), by_floor],
        default=np.where(area < OUTBUILDING_FOOTPRINT_M2, 0.0, by_floor),
    )
    source = np.array([ESTIMATES[r] for r in rule], dtype=object)
    if counted is not None:
        known = np.isfinite(counted)
        dwellings[known], source[known] = counted[known], count_from
    return pd.Series(dwellings, index=gdf.index), pd.Series(source, index=gdf.index, dtype=object)


