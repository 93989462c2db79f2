"""Reading one layer of any vector file GDAL opens, with clear errors.

Every layer comes back with valid geometries: features GDAL hands over broken
(an OpenStreetMap multipolygon whose ring a clipped extract cut to two
points, a self-crossing ring) are repaired (:func:`shapely.make_valid`,
``method="structure"``: outer rings filled, inner rings cut out) or, when
nothing of them is left, dropped; both counts are logged. GeoParquet is read
through GDAL when its build has the Parquet driver, else through
:func:`geopandas.read_parquet` (pyarrow, the ``parquet`` extra).

Every layer comes back in 2-D: urbangng measures on the plane, and a
national layer's 3-D footprints (IGN BD TOPO's, with -1000 for an unknown
altitude) would otherwise carry their Z into every output. :func:`flat`
drops Z and M, with one log line.

Text encodings
--------------
GeoPackage, GeoJSON, GML and GeoParquet declare their encoding, and GDAL
reads them by it. A Shapefile's ``.dbf`` declares it in its ``.cpg`` file
(or its header's code page byte); national downloads often ship UTF-8
``.dbf`` files without a ``.cpg``, which GDAL then reads as ISO-8859-1
("RÃ©sidentiel"). So, for a ``.dbf`` without a ``.cpg``: when its text
bytes are valid UTF-8 and not all ASCII, it is read as UTF-8 (logged at
INFO). ``encoding=`` (``--encoding`` on the command line, ``encoding`` in a
case file) names the encoding of a format that does not declare one and
overrides both rules; a format that declares its own ignores it (logged).
"""

from __future__ import annotations

import json
import logging
import re
import warnings
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyogrio
import shapely
from pyogrio.errors import DataLayerError, DataSourceError

from urbangng._errors import DataError, InputFileError
from urbangng._support.safefiles import check_input_path
from urbangng.loaders.osm import OSM_LAYERS, is_osm_file, read_osm_layer
from urbangng.loaders.projection import DEFAULT_CRS_ATTR

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["flat", "read_layer", "undeclared_encoding"]

log = logging.getLogger(__name__)


#: GDAL drivers whose files do not declare their text's encoding (a Shapefile's may, in its .cpg).
UNDECLARED_ENCODING = ("ESRI Shapefile", "MapInfo File", "CSV", "DXF", "DGN")


def read_layer(path: str | PathLike[str], *, layer: str | None = None,
               encoding: str | None = None) -> gpd.GeoDataFrame:
    """Read one vector layer (GeoPackage, GeoJSON, Shapefile, GeoParquet, ...).

    Parameters
    ----------
    path : path-like
        The file. An OpenStreetMap extract (``.osm.pbf``, ``.osm``,
        ``.osm.bz2``, ``.osm.gz``) is read by GDAL's OSM driver, compressed
        XML included; its buildings and streets are better read with
        :func:`urbangng.load_buildings` and :func:`urbangng.load_roads`.
    layer : str, optional
        Layer to read; required when the file has more than one vector layer
        (an OpenStreetMap extract has five: ``points``, ``lines``,
        ``multilinestrings``, ``multipolygons``, ``other_relations``).
    encoding : str, optional
        The text encoding of a format that does not declare one (a
        Shapefile's ``.dbf``, MapInfo, CSV), e.g. ``"cp1252"``; it overrides a
        Shapefile's ``.cpg``. Without it, a ``.dbf`` without a ``.cpg`` whose
        text is valid UTF-8 is read as UTF-8 (see the module docstring).

    Returns
    -------
    GeoDataFrame
        The features with a non-empty, valid geometry (invalid ones repaired,
        see the module docstring), in the file's CRS (which may be
        missing: see :func:`urbangng.loaders.projection.to_metric`). A GeoJSON file
        without a top-level ``"crs"`` member (or with ``"crs": null``), and any
        GeoJSON Text Sequence file, is WGS84 by RFC 7946 / RFC 8142: GDAL gives
        it EPSG:4326, and ``attrs[urbangng.loaders.projection.DEFAULT_CRS_ATTR]`` names
        the format (``"GeoJSON"`` or ``"GeoJSONSeq"``) so that ``assume_crs``
        may replace that default, where it is refused against a CRS the file
        declares. Finding the member reads the file's head, and its tail when
        ``"features"`` comes first; only when the tail holds ``"crs"`` is the
        whole file scanned. Z and M coordinates are dropped.

    Raises
    ------
    InputFileError
        Missing, unreadable or corrupt file; unknown layer; several layers and
        none chosen; a GeoParquet file while neither GDAL's Parquet driver
        nor pyarrow is installed.
    DataError
        The layer has no feature with a geometry.
    """
    path = check_input_path(path)
    if encoding is not None:
        encoding = _check_encoding(encoding)
    if is_osm_file(path):
        return flat(_non_empty(_valid(_read_osm(path, layer)), path, layer))
    if path.suffix.lower() in (".parquet", ".geoparquet") and "Parquet" not in pyogrio.list_drivers():
        return flat(_non_empty(_valid(_read_parquet(path)), path, layer))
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
    text_encoding = _text_encoding(path, layer, encoding)
    try:
        # "fix": a ring of fewer than 4 points is otherwise a GEOSException out of the WKB parser. A vertex of
        # NaN makes shapely warn as it parses: such features are dropped next (_finite), and said so.
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "invalid value encountered", RuntimeWarning)
            gdf = pyogrio.read_dataframe(path, layer=layer, on_invalid="fix",
                                         **({"encoding": text_encoding} if text_encoding else {}))
    except (DataSourceError, DataLayerError, OSError) as exc:
        raise InputFileError(f"cannot read layer {layer!r} of {str(path)!r}: {_first_line(exc)}") from None
    except (LookupError, UnicodeDecodeError) as exc:
        raise InputFileError(f"cannot read layer {layer!r} of {str(path)!r} as {text_encoding}: {exc}; give the "
                             "file's own encoding with encoding= (--encoding), e.g. cp1252 or utf-8") from None
    if gdf.crs is not None and gdf.crs.to_epsg() in (4326, 4979):
        fmt = _default_crs_format(path, layer)
        if fmt is not None:
            gdf.attrs[DEFAULT_CRS_ATTR] = fmt
            log.debug("%s has no \"crs\" member: its EPSG:4326 is only the %s default", path.name, fmt)
    return flat(_non_empty(_valid(finite(gdf)), path, layer))


def finite(gdf: gpd.GeoDataFrame) -> gpd.GeoDataFrame:
    """``gdf`` without the features that have a NaN or infinite coordinate (no place a planner can use), logged.

    Returns ``gdf`` itself when every coordinate is finite (or it has no active geometry column).
    """
    import geopandas as gpd

    if not isinstance(gdf, gpd.GeoDataFrame) or gdf.geometry.name not in gdf.columns or not len(gdf):
        return gdf
    geoms = np.asarray(gdf.geometry.values)
    xy, owner = shapely.get_coordinates(geoms, include_z=False, return_index=True)
    finite = np.isfinite(xy)
    if finite.all():  # one flat pass first: the usual case, ten times faster than a check row by row
        return gdf
    bad = np.unique(owner[~finite.all(axis=1)])
    rows = ", ".join(str(i) for i in bad[:5]) + (", ..." if len(bad) > 5 else "")
    log.info("skipped %d features with NaN or infinite coordinates (rows %s)", len(bad), rows)
    keep = np.ones(len(gdf), bool)
    keep[bad] = False
    return gdf[keep]


def flat(gdf: gpd.GeoDataFrame) -> gpd.GeoDataFrame:
    """``gdf`` in 2-D: the Z and M coordinates of its geometries dropped (logged once), the frame else as it is.

    Returns ``gdf`` itself when it is 2-D already.
    """
    import geopandas as gpd

    if not isinstance(gdf, gpd.GeoDataFrame) or gdf.geometry.name not in gdf.columns or not len(gdf):
        return gdf
    geoms = np.asarray(gdf.geometry.values)
    has_z = shapely.has_z(geoms)
    has_m = shapely.has_m(geoms) if hasattr(shapely, "has_m") else np.zeros(len(geoms), bool)
    deep = has_z | has_m
    if not deep.any():
        return gdf
    what = " and ".join(w for w, a in (("Z", has_z), ("M", has_m)) if a.any())
    log.info("dropped the %s coordinates of %d of %d geometries: urbangng works in 2-D", what, int(deep.sum()),
             len(geoms))
    out = gdf.copy()
    out[gdf.geometry.name] = gpd.GeoSeries(shapely.force_2d(geoms), index=gdf.index, crs=gdf.crs)
    return out


def _check_encoding(encoding: str) -> str:
    """``encoding``'s canonical name (``latin-1`` -> ``iso8859-1``, which GDAL recodes from), or an error."""
    import codecs

    if not isinstance(encoding, str):
        raise InputFileError(f"encoding must be the name of a text encoding, e.g. 'utf-8' or 'cp1252', got "
                             f"{encoding!r}")
    try:
        return codecs.lookup(encoding).name
    except LookupError:
        raise InputFileError(f"unknown text encoding {encoding!r}: give one Python knows, e.g. 'utf-8', 'cp1252', "
                             "'latin-1' or 'cp850'") from None


def _text_encoding(path: Path, layer: str, encoding: str | None) -> str | None:
    """The encoding to read ``layer`` of ``path`` with (None: the file's own, as GDAL reads it)."""
    try:
        driver = pyogrio.read_info(path, layer=layer).get("driver")
    except (DataSourceError, DataLayerError, OSError):
        return encoding
    if encoding is not None:
        if driver in UNDECLARED_ENCODING:
            return encoding
        log.info("%s is a %s file, which declares its own encoding: encoding=%r is not used", path.name, driver,
                 encoding)
        return None
    if driver == "ESRI Shapefile":
        return undeclared_encoding(path)
    return None


def undeclared_encoding(path: str | PathLike[str]) -> str | None:
    """``"UTF-8"`` for a Shapefile whose ``.dbf`` has no ``.cpg`` and whose text is valid UTF-8 but not ASCII.

    None otherwise: a ``.cpg`` rules, and ASCII text reads the same in any
    encoding. The header's code-page byte is not trusted over the bytes: a
    non-ASCII text that decodes as UTF-8 throughout is, in practice, never of
    a single-byte code page. The records are read a block at a time, so a
    national layer's ``.dbf`` of hundreds of MB costs no more memory than one.
    """
    import codecs

    source = Path(path)
    dbf = next((source.with_suffix(s) for s in (".dbf", ".DBF") if source.with_suffix(s).is_file()), None)
    if dbf is None or any(source.with_suffix(s).is_file() for s in (".cpg", ".CPG")):
        return None
    decoder, ascii_only = codecs.getincrementaldecoder("utf-8")(), True
    with dbf.open("rb") as fh:
        head = fh.read(32)
        if len(head) < 32:
            return None
        fh.seek(int.from_bytes(head[8:10], "little"))  # past the header and the field descriptors
        try:
            for block in iter(lambda: fh.read(1 << 20), b""):
                ascii_only = ascii_only and block.isascii()
                decoder.decode(block)
            decoder.decode(b"", final=True)
        except UnicodeDecodeError:
            return None
    if ascii_only:
        return None
    log.info("%s has no .cpg and its text is valid UTF-8: read as UTF-8 (give encoding= or --encoding if it is "
             "not)", dbf.name)
    return "UTF-8"


def _read_osm(path: Path, layer: str | None) -> gpd.GeoDataFrame:
    """One layer of an OpenStreetMap extract; without ``layer``, an error that points to the loaders."""
    if layer is None:
        raise InputFileError(
            f"{str(path)!r} is an OpenStreetMap extract: load its buildings with load_buildings(path) or its "
            "streets with load_roads(path) (on the command line: --kind buildings or --kind roads), or name "
            f"one of its layers with layer= (--layer): {', '.join(OSM_LAYERS)}"
        )
    if layer not in OSM_LAYERS:
        raise InputFileError(
            f"{str(path)!r} is an OpenStreetMap extract and has no layer {layer!r}; its layers are: "
            f"{', '.join(OSM_LAYERS)}"
        )
    return read_osm_layer(path, layer)


def _valid(gdf: gpd.GeoDataFrame) -> gpd.GeoDataFrame:
    """``gdf`` with its invalid geometries repaired; those that collapse to nothing become empty (dropped next)."""
    geoms = np.asarray(gdf.geometry.values)
    invalid = ~(shapely.is_missing(geoms) | shapely.is_valid(geoms))
    if not invalid.any():
        return gdf
    # "structure" keeps a polygon's kind (a ring is filled, a hole cut out) where the
    # default "linework" can turn it into a collection of polygons and lines, which
    # every polygon consumer would then refuse. A polygon with no area is dropped.
    fixed = shapely.make_valid(geoms[invalid], method="structure", keep_collapsed=False)
    gdf = gdf.copy()
    geoms = geoms.copy()
    geoms[invalid] = fixed
    gdf[gdf.geometry.name] = type(gdf.geometry)(geoms, index=gdf.index, crs=gdf.crs)
    log.info("repaired %d invalid geometries (%d of them had nothing left and are dropped)", int(invalid.sum()),
             int(shapely.is_empty(fixed).sum()))
    return gdf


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


def _past_features(text: str, i: int, decoder: json.JSONDecoder, skip: Any) -> int:
    """The index just past a "features" array whose first item (or closing bracket) is at ``i``, one at a time."""
    if text[i:i + 1] == "]":
        return i + 1
    while True:
        _, i = decoder.raw_decode(text, i)
        i = skip(i)
        if text[i:i + 1] == ",":
            i = skip(i + 1)
        elif text[i:i + 1] == "]":
            return i + 1
        else:
            raise ValueError("expected ',' or ']'")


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
                i = _past_features(text, skip(i + 1), decoder, skip)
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


def _read_parquet(path: Path) -> gpd.GeoDataFrame:
    """A GeoParquet file through pyarrow, for a GDAL built without the Parquet driver."""
    import geopandas as gpd

    try:
        import pyarrow.parquet  # noqa: F401  (geopandas needs it; say which extra brings it)
    except ImportError:
        raise InputFileError(
            f"cannot read {str(path)!r}: reading GeoParquet needs pyarrow (this GDAL has no Parquet driver); "
            "install it with pip install 'urbangng[parquet]'"
        ) from None
    try:
        return gpd.read_parquet(path)
    except Exception as exc:  # pyarrow raises many types for corrupt files
        raise InputFileError(f"cannot read {str(path)!r} as GeoParquet: {_first_line(exc)}") from None


def _non_empty(gdf: gpd.GeoDataFrame, path: Path, layer: str | None) -> gpd.GeoDataFrame:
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
