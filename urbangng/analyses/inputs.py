"""Input kinds and how each is read: the one loader every face calls, and its parameters."""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from urbangng._errors import ParameterError
from urbangng.analyses.parameters import Parameter, parameters_of

__all__ = [
    "KINDS",
    "input_parameters",
    "load_input",
    "parse_input",
]


#: Input kinds: how a source is read (:func:`load_input`).
KINDS = {
    "geometries": "every vertex of every feature, as the layer is",
    "features": "one point per feature (a polygon's centroid), as the layer is",
    "buildings": "building footprints, with floor_area_m2 and dwellings (load_buildings)",
    "parcels": "cadastral parcels, with area_m2 (load_parcels)",
    "roads": "a street network: an OSM extract or a line layer (load_roads)",
    "barriers": "corridors a mesh must not bridge: an OSM extract's railways, motorways, rivers and water, "
                "or a line or polygon layer (load_barriers)",
    "area": "a study area: a polygon layer, its polygons taken together (load_area)",
}


#: Older names of kinds.
KIND_ALIASES = {"points": "features"}


#: The input parameters that apply to one kind of input only (the others, to every kind).
INPUT_KINDS = {"network_type": "roads", "dwellings_column": "buildings", "levels_column": "buildings",
               "height_column": "buildings", "default_levels": "buildings", "storey_height_m": "buildings"}


#: What a case file may also call an input parameter (``levels = "NB_ETAGES"``), and the flags it has besides.
INPUT_OVERRIDES = {
    "assume_crs": {"metavar": "CRS"}, "layer": {"metavar": "NAME"}, "encoding": {"metavar": "ENCODING"},
    "dwellings_column": {"aliases": ("dwellings",), "metavar": "COLUMN"},
    "levels_column": {"aliases": ("levels",), "metavar": "COLUMN"},
    "height_column": {"aliases": ("height",), "metavar": "COLUMN"},
    "default_levels": {"metavar": "STOREYS", "low": 0.0}, "storey_height_m": {"metavar": "METRES", "low": 0.0},
}


@functools.cache
def input_parameters() -> tuple[Parameter, ...]:
    """The parameters of :func:`load_input` after the kind and source."""
    return tuple(parameters_of(load_input, skip=2, group="input", overrides=INPUT_OVERRIDES))


def input_parameters_for(kinds: set[str] | frozenset[str]) -> tuple[Parameter, ...]:
    """The input parameters that apply to an input read as one of ``kinds``."""
    return tuple(p for p in input_parameters() if INPUT_KINDS.get(p.name, next(iter(kinds), "")) in kinds)


def parse_input(values: Mapping[str, Any], where: str, *, also: Sequence[str] = ()) -> dict[str, Any]:
    """An input's kind and :func:`load_input` keywords (a case file's ``[inputs.NAME]``), type checked.

    The kind may be absent (each analysis then reads the input as its
    default kind) or an old name (``points``). A parameter may be given by an
    alias (``levels`` for ``levels_column``). ``also`` names the keys the
    caller takes itself (a case file's ``path``, ``source``), for the message
    that lists the keys.
    """
    params = {key: p for p in input_parameters() for key in (p.name, *p.aliases)}
    parsed: dict[str, Any] = {}
    for key, value in values.items():
        if key == "kind":
            kind = KIND_ALIASES.get(value, value) if isinstance(value, str) else None
            if kind not in KINDS:
                raise ParameterError(f"{where}.kind must be one of {', '.join(KINDS)}, got {value!r}")
            parsed["kind"] = kind
        elif key in params:
            p = params[key]
            if p.name in parsed:
                raise ParameterError(f"{where}.{p.name} is given twice (two names of one key): keep one")
            parsed[p.name] = p.value(value, where)
        else:
            raise ParameterError(f"unknown key {where}.{key}; the keys are: {', '.join(also)}{', ' if also else ''}"
                                 f"kind, {', '.join(p.name for p in input_parameters())}")
    return parsed


def load_input(
    kind: str,
    source: Any,
    *,
    layer: str | None = None,
    assume_crs: str | None = None,
    check_crs: bool = True,
    encoding: str | None = None,
    network_type: Literal["all", "drive", "bike", "walk"] | None = None,
    dwellings_column: str | None = None,
    levels_column: str | None = None,
    height_column: str | None = None,
    default_levels: float | None = 1.0,
    storey_height_m: float = 3.0,
) -> Any:
    """Read an input as the kind says, projected to a metric CRS, in 2-D.

    Parameters
    ----------
    kind : {"geometries", "features", "buildings", "parcels", "roads", "barriers", "area"}
        How to read it (:data:`KINDS`); ``"points"`` is an old name of ``"features"``.
    source : path or GeoDataFrame
        A file GDAL reads, an OSM extract (``.osm``, ``.osm.pbf``, ``.osm.bz2``), or a GeoDataFrame.
    layer : str, optional
        Layer of a multi-layer file; an OSM extract needs none for buildings or roads.
    assume_crs : str, optional
        CRS of a source that has none (or of a GeoJSON read as WGS84 by default), e.g. ``EPSG:25830``.
    check_crs : bool, default True
        Check that the coordinates lie in the CRS's area of use.
    encoding : str, optional
        Text encoding of a file that does not declare one (a Shapefile's .dbf without a .cpg), e.g. ``cp1252``;
        a .dbf without a .cpg whose text is valid UTF-8 is read as UTF-8 without it.
    network_type : {"all", "drive", "bike", "walk"}, optional
        Roads only: which ways are streets, as osmnx filters them (default all).
    dwellings_column : str, optional
        Buildings only: the column that counts dwellings (default: found by its name in the national schemas,
        docs/loaders.md).
    levels_column : str, optional
        Buildings only: the column of storeys above ground (default: found by its name).
    height_column : str, optional
        Buildings only: the column of heights above ground in metres (default: found by its name).
    default_levels : float or None, default 1
        Buildings only: the storeys of a building whose storeys and height the data does not give.
    storey_height_m : float, default 3
        Buildings only: the height of one storey, for storeys from a height.

    Returns
    -------
    GeoDataFrame or RoadNetwork
    """
    from urbangng import loaders
    from urbangng.loaders.projection import to_metric

    kind = KIND_ALIASES.get(kind, kind)
    if kind not in KINDS:
        raise ParameterError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    given = {"network_type": network_type, "dwellings_column": dwellings_column, "levels_column": levels_column,
             "height_column": height_column}
    for name, value in given.items():
        if value is not None and INPUT_KINDS[name] != kind:
            raise ParameterError(f"{name} applies to {INPUT_KINDS[name]} only, got {name}={value!r} for an input "
                                 f"read as {kind}")
    crs = {"layer": layer, "assume_crs": assume_crs, "check_crs": check_crs}
    if kind == "roads":
        return loaders.load_roads(source, network_type=network_type or "all", encoding=encoding, **crs)
    if kind == "buildings":
        return loaders.load_buildings(source, dwellings=dwellings_column, levels=levels_column, height=height_column,
                                      default_levels=default_levels, storey_height_m=storey_height_m,
                                      encoding=encoding, **crs)
    if kind == "parcels":
        return loaders.load_parcels(source, encoding=encoding, **crs)
    if kind == "barriers":
        return loaders.load_barriers(source, encoding=encoding, **crs)
    if kind == "area":
        return loaders.load_area(source, encoding=encoding, **crs)
    if isinstance(source, (str, Path)):
        layer_gdf = loaders.read_layer(source, layer=layer, encoding=encoding)
    else:
        from urbangng.loaders.vector import flat

        layer_gdf = flat(source)
    return to_metric(layer_gdf, assume_crs=assume_crs, check_crs=check_crs)
