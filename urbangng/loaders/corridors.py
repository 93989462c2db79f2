"""Corridors from an OpenStreetMap extract or a layer: the barriers of ``mesh_from(..., barriers=...)``."""

from __future__ import annotations

import logging
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np

from urbangng._errors import DataError
from urbangng.loaders.osm import is_osm_file, osm_tag, read_osm_layer
from urbangng.loaders.projection import to_metric
from urbangng.loaders.vector import flat, read_layer

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["load_barriers", "OSM_BARRIERS"]

log = logging.getLogger(__name__)

#: What load_barriers takes from an OpenStreetMap extract, as (layer, key, values) -> barrier kind.
#: Railways and motorways count where they run at grade (not on a bridge or in a tunnel); rivers and
#: canals as their centre lines, and water bodies (lakes, river areas, reservoirs, basins) as areas.
OSM_BARRIERS = {
    ("lines", "railway", ("rail", "light_rail", "narrow_gauge", "subway")): "railway",
    ("lines", "highway", ("motorway",)): "motorway",
    ("lines", "waterway", ("river", "canal")): "river",
    ("multipolygons", "natural", ("water",)): "water",
    ("multipolygons", "landuse", ("reservoir", "basin")): "water",
}


def load_barriers(
    source: str | PathLike[str] | gpd.GeoDataFrame,
    *,
    layer: str | None = None,
    assume_crs: Any = None,
    check_crs: bool = True,
    encoding: str | None = None,
) -> gpd.GeoDataFrame:
    """The corridors a mesh must not bridge, projected: railways, motorways, rivers and water.

    Parameters
    ----------
    source : path or GeoDataFrame
        An OpenStreetMap extract (``.osm.pbf``, ``.osm``, ``.osm.bz2``,
        ``.osm.gz``): its railways, motorways, rivers and water bodies
        (:data:`OSM_BARRIERS`) are taken. Or any line or polygon layer (a file
        GDAL reads, or a GeoDataFrame): every feature is a barrier.
    layer : str, optional
        Layer of a multi-layer file (not of an extract).
    assume_crs : CRS-like, optional
        The CRS of a layer that declares none (see :func:`urbangng.to_metric`).
    check_crs : bool, default True
        Check that the coordinates fit the CRS (:func:`urbangng.to_metric`).
    encoding : str, optional
        The text encoding of a file that does not declare one (see :func:`urbangng.read_layer`).

    Returns
    -------
    GeoDataFrame
        ``barrier`` (``railway``, ``motorway``, ``river``, ``water``, or
        ``layer`` for a plain layer's features) and the geometry, in a metric
        CRS (the layer's own, or its local UTM zone).

    Raises
    ------
    DataError
        An extract with no such corridor, or a layer with no line or polygon.

    Examples
    --------
    >>> from urbangng import datasets
    >>> from urbangng.loaders.corridors import load_barriers
    >>> sorted(set(load_barriers(datasets.get_path("helsinki")).barrier))
    ['railway', 'water']
    """
    import geopandas as gpd
    import pandas as pd

    if isinstance(source, (str, PathLike)) and is_osm_file(source):
        parts = []
        layers = {name: read_osm_layer(source, name) for name in {key[0] for key in OSM_BARRIERS}}
        for (name, key, values), kind in OSM_BARRIERS.items():
            features = layers[name]
            if key not in features.columns:
                continue
            take = features[key].isin(values).to_numpy().copy()
            if name == "lines":
                take &= ~_bridge_or_tunnel(features)
            if take.any():
                parts.append(gpd.GeoDataFrame({"barrier": [kind] * int(take.sum())},
                                              geometry=features.geometry[take].values, crs=features.crs))
        if not parts:
            raise DataError(f"{str(source)!r} has no railway, motorway, river or water body to use as a barrier")
        gdf = gpd.GeoDataFrame(pd.concat(parts, ignore_index=True), crs=parts[0].crs)
        log.info("barriers from %s: %s", source, gdf.barrier.value_counts().to_dict())
    else:
        gdf = flat(source.copy()) if isinstance(source, gpd.GeoDataFrame) else read_layer(source, layer=layer,
                                                                                          encoding=encoding)
        gdf = gpd.GeoDataFrame({"barrier": np.full(len(gdf), "layer")}, geometry=gdf.geometry.values, crs=gdf.crs)
    geoms = gdf.geometry
    lines_or_polygons = geoms.geom_type.isin(["LineString", "MultiLineString", "LinearRing", "Polygon",
                                              "MultiPolygon"]).to_numpy()
    if not lines_or_polygons.any():
        raise DataError("the barriers layer has no line or polygon: give rivers, railways or motorways as lines "
                        "or polygons")
    gdf = gdf[lines_or_polygons].reset_index(drop=True)
    return to_metric(gdf, assume_crs=assume_crs, check_crs=check_crs)


def _bridge_or_tunnel(lines: gpd.GeoDataFrame) -> np.ndarray:
    """Per OSM line: it runs on a bridge or in a tunnel (over or under the ground it would cut)."""
    above_or_below = np.zeros(len(lines), bool)
    for key in ("bridge", "tunnel"):
        value = osm_tag(lines, key)
        above_or_below |= (value.notna() & (value != "no")).to_numpy()
    return above_or_below
