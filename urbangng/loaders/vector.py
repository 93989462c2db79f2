"""Reading one layer of any vector file GDAL opens, with clear errors."""

from __future__ import annotations

import logging
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import pyogrio
from pyogrio.errors import DataLayerError, DataSourceError

from urbangng._errors import DataError, InputFileError

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["read_layer"]

log = logging.getLogger(__name__)


def read_layer(path: str | PathLike[str], *, layer: str | None = None) -> "gpd.GeoDataFrame":
    """Read one vector layer (GeoPackage, GeoJSON, Shapefile, GeoParquet, ...).

    Parameters
    ----------
    path : path-like
        The file.
    layer : str, optional
        Layer to read; required when the file has more than one vector layer.

    Returns
    -------
    GeoDataFrame
        The features with a non-empty geometry, in the file's CRS (which may be
        missing: see :func:`urbangng.projection.to_metric`).

    Raises
    ------
    InputFileError
        Missing, unreadable or corrupt file; unknown layer; several layers and
        none chosen.
    DataError
        The layer has no feature with a geometry.
    """
    path = Path(path)
    if not path.exists():
        raise InputFileError(f"input file {str(path)!r} does not exist")
    if path.suffix.lower() in (".parquet", ".geoparquet"):
        return _non_empty(_read_parquet(path), path, layer)
    try:
        layers = pyogrio.list_layers(path)
    except (DataSourceError, OSError) as exc:
        raise InputFileError(f"cannot read {str(path)!r} as a vector file: {_first_line(exc)}") from None
    vector = [str(name) for name, geom_type in layers if geom_type is not None]
    if layer is None:
        if len(vector) == 0:
            raise InputFileError(f"{str(path)!r} has no vector layer")
        if len(vector) > 1:
            raise InputFileError(
                f"{str(path)!r} has {len(vector)} vector layers ({', '.join(vector)}); choose one with "
                "layer= (--layer on the command line)"
            )
        layer = vector[0]
    elif layer not in vector:
        raise InputFileError(
            f"{str(path)!r} has no vector layer {layer!r}; its vector layers are: {', '.join(vector) or 'none'}"
        )
    try:
        gdf = pyogrio.read_dataframe(path, layer=layer)
    except (DataSourceError, DataLayerError, OSError) as exc:
        raise InputFileError(f"cannot read layer {layer!r} of {str(path)!r}: {_first_line(exc)}") from None
    return _non_empty(gdf, path, layer)


def _read_parquet(path: Path) -> "gpd.GeoDataFrame":
    import geopandas as gpd

    try:
        return gpd.read_parquet(path)
    except Exception as exc:  # pyarrow raises many types for corrupt files
        raise InputFileError(f"cannot read {str(path)!r} as GeoParquet: {_first_line(exc)}") from None


def _non_empty(gdf: "gpd.GeoDataFrame", path: Path, layer: str | None) -> "gpd.GeoDataFrame":
    keep = ~(gdf.geometry.isna() | gdf.geometry.is_empty)
    if not keep.any():
        where = f"layer {layer!r} of {str(path)!r}" if layer else repr(str(path))
        raise DataError(f"{where} has no feature with a geometry")
    if not keep.all():
        log.info("skipped %d features without geometry", int((~keep).sum()))
    return gdf[keep]


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__
