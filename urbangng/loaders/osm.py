"""Reading OpenStreetMap extracts (PBF, XML, XML.bz2/.gz) through GDAL's OSM driver.

GDAL turns an extract into five layers: ``points``, ``lines``,
``multilinestrings``, ``multipolygons`` (closed ways that are areas, and
multipolygon relations) and ``other_relations``. Common keys (``building``,
``highway``, ``name``, ...) are columns; every other tag sits in ``other_tags``,
an hstore string (``"building:levels"=>"5","roof:shape"=>"flat"``).
"""

from __future__ import annotations

import bz2
import contextlib
import gzip
import logging
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterator
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
import pyogrio
from pyogrio.errors import DataLayerError, DataSourceError

from urbangng._errors import InputFileError

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["OSM_LAYERS", "OSM_LAYER_ATTR", "is_osm_file", "osm_layer_of", "osm_tag", "read_osm_layer",
           "readable_extract"]

log = logging.getLogger(__name__)

_OSM_SUFFIXES = (".osm.pbf", ".pbf", ".osm", ".osm.bz2", ".osm.gz")

#: The layers GDAL's OSM driver makes of an extract.
OSM_LAYERS = ("points", "lines", "multilinestrings", "multipolygons", "other_relations")


#: ``GeoDataFrame.attrs`` key naming the OSM layer a frame was read from, when it was (a converted region's).
OSM_LAYER_ATTR = "urbangng_osm_layer"


def osm_layer_of(frame: Any) -> str | None:
    """The OpenStreetMap layer a GeoDataFrame was read from (a converted region's), or None."""
    layer = getattr(frame, "attrs", {}).get(OSM_LAYER_ATTR)
    return layer if isinstance(layer, str) else None


def is_osm_file(path: str | PathLike[str]) -> bool:
    """True for the OpenStreetMap extract formats urbangng reads."""
    name = Path(path).name.lower()
    return name.endswith(_OSM_SUFFIXES)


@contextlib.contextmanager
def readable_extract(path: Path, folder: Path | None = None) -> Iterator[Path]:
    """The extract as GDAL reads it: ``path``, or compressed XML (.bz2, .gz) decompressed into a temporary folder.

    The folder (inside ``folder`` when given, else the system's) is removed
    afterwards, whatever happens.
    """
    name = path.name.lower()
    if not name.endswith((".bz2", ".gz")):
        yield path
        return
    opener = bz2.open if name.endswith(".bz2") else gzip.open
    with tempfile.TemporaryDirectory(dir=folder, prefix=".urbangng-") as tmp:
        source = Path(tmp) / "extract.osm"
        try:
            with opener(path, "rb") as packed, source.open("wb") as plain:
                shutil.copyfileobj(packed, plain)
        except (OSError, EOFError, ValueError) as exc:
            raise InputFileError(f"cannot decompress {str(path)!r}: {exc}") from None
        yield source


def read_osm_layer(path: str | PathLike[str], layer: str) -> gpd.GeoDataFrame:
    """One GDAL OSM layer of an extract, in EPSG:4326.

    Compressed XML is decompressed to a temporary file first. Geometries that a
    clipped extract leaves broken (rings cut at the border) are repaired, or
    dropped when nothing is left of them; the count is logged.
    """
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"input file {str(path)!r} does not exist")
    with readable_extract(path) as source:
        try:
            with warnings.catch_warnings():
                # GDAL warns about every unclosed ring of a clipped extract.
                warnings.simplefilter("ignore", RuntimeWarning)
                gdf = pyogrio.read_dataframe(source, layer=layer, on_invalid="fix")
        except (DataSourceError, DataLayerError, OSError) as exc:
            text = str(exc).strip().splitlines()
            raise InputFileError(
                f"cannot read {str(path)!r} as an OpenStreetMap extract: {text[0] if text else exc}"
            ) from None
    if gdf.crs is None:
        gdf = gdf.set_crs(4326)
    broken = gdf.geometry.isna() | gdf.geometry.is_empty
    if broken.any():
        log.info("dropped %d OSM features whose geometry the extract's border cut away", int(broken.sum()))
    return gdf[~broken]


def osm_tag(gdf: gpd.GeoDataFrame, key: str) -> pd.Series:
    """The value of tag ``key`` per feature, from its column or from ``other_tags``."""
    if key in gdf.columns:
        return gdf[key]
    if "other_tags" not in gdf.columns:
        return pd.Series(np.nan, index=gdf.index, dtype=object)
    pattern = r'"' + re.escape(key) + r'"=>"((?:[^"\\]|\\.)*)"'
    return gdf["other_tags"].astype("string").str.extract(pattern, expand=False)
