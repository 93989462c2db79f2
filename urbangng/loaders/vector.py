"""Reading one layer of any vector file GDAL opens, with clear errors."""

from __future__ import annotations

import json
import logging
import re
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import pyogrio
from pyogrio.errors import DataLayerError, DataSourceError

from urbangng._errors import DataError, InputFileError
from urbangng.projection import DEFAULT_CRS_ATTR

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
        missing: see :func:`urbangng.projection.to_metric`). A GeoJSON file
        without a top-level ``"crs"`` member (or with ``"crs": null``), and any
        GeoJSON Text Sequence file, is WGS84 by RFC 7946 / RFC 8142: GDAL gives
        it EPSG:4326, and ``attrs[urbangng.projection.DEFAULT_CRS_ATTR]`` names
        the format (``"GeoJSON"`` or ``"GeoJSONSeq"``) so that ``assume_crs``
        may replace that default, where it is refused against a CRS the file
        declares. Finding the member reads the file's head, and its tail when
        ``"features"`` comes first; only when the tail holds ``"crs"`` is the
        whole file scanned.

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
    if gdf.crs is not None and gdf.crs.to_epsg() in (4326, 4979):
        fmt = _default_crs_format(path, layer)
        if fmt is not None:
            gdf.attrs[DEFAULT_CRS_ATTR] = fmt
            log.debug("%s has no \"crs\" member: its EPSG:4326 is only the %s default", path.name, fmt)
    return _non_empty(gdf, path, layer)


# ------------------------------------------------------ GeoJSON default CRS
#: Bytes read from each end of a GeoJSON file to find its top-level "crs" member.
_PEEK = 1 << 16
_WS = re.compile(r"[ \t\n\r]*")
_FEATURES_FIRST, _TRUNCATED = "features first", "truncated"


def _default_crs_format(path: Path, layer: str) -> str | None:
    """The format whose default WGS84 GDAL gave the layer, or None when the file declares its CRS."""
    try:
        with path.open("rb") as fh:
            head = fh.read(_PEEK)
    except OSError:
        return None
    start = head.lstrip(b"\xef\xbb\xbf").lstrip()[:1]
    if start not in (b"{", b"\x1e"):
        return None  # not JSON: GDAL read the CRS from the file itself
    try:
        driver = pyogrio.read_info(path, layer=layer)["driver"]
    except (DataSourceError, DataLayerError, OSError):
        return None
    if driver == "GeoJSONSeq":
        return "GeoJSONSeq"  # RFC 8142: always WGS84, no "crs" member
    if driver == "GeoJSON" and not _geojson_declares_crs(path, head):
        return "GeoJSON"
    return None


def _geojson_declares_crs(path: Path, head: bytes) -> bool:
    """True when the GeoJSON object at the top of the file has a non-null "crs" member."""
    found = _top_level_crs(_decode(head), stop_at_features=True)
    if isinstance(found, bool):
        return found
    if found == _FEATURES_FIRST:
        # A "crs" member after the features must lie near the end of the file.
        with path.open("rb") as fh:
            size = fh.seek(0, 2)
            fh.seek(max(0, size - _PEEK))
            if b'"crs"' not in fh.read():
                return False
    result = _top_level_crs(_decode(path.read_bytes()), stop_at_features=False)
    return result if isinstance(result, bool) else True  # cannot tell: treat the CRS as declared


def _decode(data: bytes) -> str:
    return data.decode("utf-8", errors="replace").lstrip("\ufeff")


def _top_level_crs(text: str, *, stop_at_features: bool) -> bool | str:
    """Walk the members of the top-level JSON object: True if a non-null "crs" is one of them.

    With ``stop_at_features``, returns ``_FEATURES_FIRST`` on reaching the
    "features" member, and ``_TRUNCATED`` when ``text`` (a file's head) ends
    first. Features are decoded one at a time, so memory stays small.
    """
    decoder = json.JSONDecoder()

    def skip(i: int) -> int:
        return _WS.match(text, i).end()

    try:
        i = skip(0)
        if text[i:i + 1] != "{":
            return False
        i = skip(i + 1)
        if text[i:i + 1] == "}":
            return False
        while True:
            key, i = decoder.raw_decode(text, i)
            i = skip(i)
            if text[i:i + 1] != ":":
                raise ValueError("expected ':'")
            i = skip(i + 1)
            if key == "features" and stop_at_features:
                return _FEATURES_FIRST
            if key == "features" and text[i:i + 1] == "[":
                i = skip(i + 1)
                if text[i:i + 1] == "]":
                    i += 1
                else:
                    while True:
                        _, i = decoder.raw_decode(text, i)
                        i = skip(i)
                        if text[i:i + 1] == ",":
                            i = skip(i + 1)
                        elif text[i:i + 1] == "]":
                            i += 1
                            break
                        else:
                            raise ValueError("expected ',' or ']'")
            else:
                value, i = decoder.raw_decode(text, i)
                if key == "crs":
                    return value is not None
            i = skip(i)
            if text[i:i + 1] == ",":
                i = skip(i + 1)
            elif text[i:i + 1] == "}":
                return False
            else:
                raise ValueError("expected ',' or '}'")
    except (ValueError, TypeError):
        return _TRUNCATED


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
