"""Coordinate reference systems: settle, check, and make metric.

GNG2D measures distances, so every mesh lives in a projected CRS whose unit is
the metre and whose scale is true near the study area. Geographic CRSs
(longitude/latitude), Web Mercator (which inflates lengths by 1/cos(latitude):
about 1.6x in Prague, 2x in Helsinki) and projected CRSs in feet are replaced by
the local UTM zone, chosen by pyproj from the layer's extent.

Two rules come first (:func:`declare_crs`):

* ``assume_crs`` is honoured or refused, never silently ignored. It is
  assigned to a layer without a CRS; it replaces a CRS that the file does not
  declare but only inherits from its format (a GeoJSON or GeoJSON Text Sequence
  file without a ``"crs"`` member is WGS84 by RFC 7946, marked by
  :func:`urbangng.read_layer` with ``attrs[DEFAULT_CRS_ATTR]``); and it is
  refused when it contradicts a CRS that the file or GeoDataFrame declares.
* The coordinates must fit their CRS (:func:`check_coordinates`): inside its
  area of use (within :data:`AREA_OF_USE_TOLERANCE_KM`), valid degrees in a
  geographic CRS, and at least :data:`MIN_EXTENT_M` across in a projected one.
  ``check_crs=False`` (``--skip-crs-check`` on the command line) skips this.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Any

import numpy as np
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError as PyprojCRSError
from pyproj.exceptions import ProjError

from urbangng._errors import CRSError

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = [
    "AREA_OF_USE_TOLERANCE_KM",
    "DEFAULT_CRS_ATTR",
    "MIN_EXTENT_M",
    "TRUSTED_CRS_ATTR",
    "check_coordinates",
    "crs_checked",
    "declare_crs",
    "default_crs_format",
    "needs_reprojection",
    "require_metric_crs",
    "settle_crs",
    "to_metric",
]

log = logging.getLogger(__name__)

#: World-wide Mercator variants: projected and in metres, but with a scale error
#: that grows with latitude, so unfit for measuring a city.
_MERCATOR_CODES = {3857, 900913, 3395, 3785, 102100, 102113}

#: Key of ``GeoDataFrame.attrs`` that :func:`urbangng.read_layer` sets when the
#: layer's CRS is not declared by its file but is only its format's default; the
#: value names the format (``"GeoJSON"`` or ``"GeoJSONSeq"``). The mark counts
#: only while the layer's CRS is still WGS84, and :func:`declare_crs` and
#: :func:`to_metric` drop it.
DEFAULT_CRS_ATTR = "urbangng_default_crs"

#: Key of ``GeoDataFrame.attrs`` that :func:`declare_crs` sets, to the CRS's
#: WKT, when it is told ``check_crs=False`` (the caller vouches for the
#: coordinates, or checked them already). Later stages (``mesh_from``, the planning uses) that
#: settle the CRS again skip the check while the layer is still in that CRS, so
#: they never refuse what the loader was told to let through.
TRUSTED_CRS_ATTR = "urbangng_crs_checked"

#: How far (approximate great-circle km) data may lie outside its CRS's area of
#: use. Projections are routinely used beyond their official area: the Spanish
#: Catastro delivers the Canary Islands in ETRS89 / UTM 28N, whose area of use
#: begins at 34.9 N, up to 810 km away (El Hierro); Norway's national ETRS89 /
#: UTM 33N reaches Kirkenes, about 460 km beyond 18 E; synthetic data near a UTM
#: origin lies about 170 km beyond its zone. Longitude/latitude degrees read as
#: metres land at the projection's false origin, normally thousands of km away
#: (the equator for ETRS89 UTM zones: 3,900 km). A city's degrees are also
#: caught by :data:`MIN_EXTENT_M`, wherever the false origin is.
AREA_OF_USE_TOLERANCE_KM = 1000.0

#: A projected layer narrower than this in both directions (with more than one
#: distinct coordinate) is not a city: its coordinates are not in the CRS's unit.
MIN_EXTENT_M = 1.0

_KM_PER_DEGREE = 111.2
_SKIP = "if the coordinates are right, pass check_crs=False (--skip-crs-check on the command line)"
_WGS84_CODES = {4326, 4979}


def _as_crs(crs: Any) -> CRS:
    if crs is None:
        raise CRSError(
            "no CRS given: the data must say where it is; set one with "
            "GeoDataFrame.set_crs('EPSG:25830') (or --assume-crs EPSG:25830 on the command line)"
        )
    if isinstance(crs, CRS):
        return crs
    try:
        return CRS.from_user_input(crs)
    except PyprojCRSError as exc:
        raise CRSError(f"unknown CRS {crs!r}: {exc}") from None


def _code(crs: CRS) -> str | None:
    """``"EPSG:25830"`` style authority code, or None."""
    try:
        found = crs.to_authority(min_confidence=70)
    except ProjError:
        return None
    return f"{found[0]}:{found[1]}" if found else None


def _short(crs: CRS) -> str:
    return _code(crs) or repr(crs.name)


def _label(crs: CRS, more: str = "") -> str:
    """``EPSG:25830 (ETRS89 / UTM zone 30N)``, with ``more`` inside the parentheses."""
    code = _code(crs)
    inside = f"{crs.name}: {more}" if more else crs.name
    return f"{code} ({inside})" if code else f"{crs.name!r}" + (f" ({more})" if more else "")


def _same_crs(a: CRS, b: CRS) -> bool:
    if a == b or a.equals(b, ignore_axis_order=True):
        return True
    code = _code(a)
    return code is not None and code == _code(b)


def needs_reprojection(crs: Any) -> bool:
    """True when ``crs`` is geographic, world Mercator, or not in metres."""
    c = _as_crs(crs)
    if not c.is_projected:
        return True
    if c.to_epsg() in _MERCATOR_CODES or "Pseudo-Mercator" in c.name:
        return True
    unit = c.axis_info[0].unit_name if c.axis_info else ""
    return unit not in ("metre", "meter")


def require_metric_crs(crs: Any) -> CRS:
    """Return ``crs`` as a pyproj CRS, or raise CRSError if it is not a metric projection."""
    c = _as_crs(crs)
    if needs_reprojection(c):
        raise CRSError(
            f"CRS {c.to_string()} ({c.name}) is not a projected CRS in metres with true scale; "
            "reproject first, e.g. with urbangng.loaders.projection.to_metric(layer) or "
            "layer.to_crs(layer.estimate_utm_crs())"
        )
    return c


# ------------------------------------------------------------ assume_crs rule
def default_crs_format(layer: Any) -> str | None:
    """The format whose default CRS ``layer`` carries (see :data:`DEFAULT_CRS_ATTR`), or None.

    None also when the layer's CRS has changed since :func:`urbangng.read_layer`
    marked it (it is no longer WGS84).
    """
    attrs = getattr(layer, "attrs", None)
    fmt = attrs.get(DEFAULT_CRS_ATTR) if isinstance(attrs, dict) else None
    crs = getattr(layer, "crs", None)
    if not fmt or crs is None:
        return None
    return str(fmt) if _as_crs(crs).to_epsg() in _WGS84_CODES else None


def settle_crs(
    current: Any, assume_crs: Any, *, default_format: str | None = None, what: str = "the layer"
) -> tuple[CRS | None, bool]:
    """Apply the ``assume_crs`` rule to a CRS: the CRS to use, and whether it was assumed.

    Parameters
    ----------
    current : CRS-like or None
        The CRS the data has (None: none).
    assume_crs : CRS-like or None
        The CRS the user says the coordinates are in.
    default_format : str, optional
        Name of the format when ``current`` is only that format's default (a
        GeoJSON file without a ``"crs"`` member), so ``assume_crs`` replaces it.
    what : str
        The data, for messages.

    Returns
    -------
    (pyproj.CRS or None, bool)
        The CRS (None when there is none and nothing is assumed), and True when
        it comes from ``assume_crs``.

    Raises
    ------
    CRSError
        ``assume_crs`` contradicts a CRS that the data declares.
    """
    have = None if current is None else _as_crs(current)
    if assume_crs is None:
        return have, False
    wanted = _as_crs(assume_crs)
    if have is None:
        log.info("%s has no CRS: assuming %s", what, _label(wanted))
        return wanted, True
    if default_format is not None:
        if not _same_crs(have, wanted):
            log.info("%s has only the %s default CRS %s: assume_crs %s replaces it", what, default_format,
                     _short(have), _label(wanted))
        return wanted, True
    if _same_crs(have, wanted):
        return have, False
    raise CRSError(
        f"{what} declares its CRS as {_label(have)}, but assume_crs names {_label(wanted)}: assume_crs only "
        "fills in a missing CRS (or the WGS84 default of a GeoJSON file without a \"crs\" member), it never "
        f"overrides a declared one. To use {_short(have)}, drop assume_crs (--assume-crs); if the file's CRS "
        f"is wrong, fix it, e.g. ogr2ogr -a_srs {_short(wanted)} fixed.gpkg <input> "
        f"(a GeoDataFrame: .set_crs({_short(wanted)!r}, allow_override=True))"
    )


def _unmarked(layer: gpd.GeoDataFrame) -> gpd.GeoDataFrame:
    if DEFAULT_CRS_ATTR not in layer.attrs:
        return layer
    out = layer.copy(deep=False)
    out.attrs = {k: v for k, v in layer.attrs.items() if k != DEFAULT_CRS_ATTR}
    return out


def declare_crs(
    layer: gpd.GeoDataFrame, *, assume_crs: Any = None, check_crs: bool = True, what: str = "the layer"
) -> gpd.GeoDataFrame:
    """``layer`` with its CRS settled by the ``assume_crs`` rule and checked, not reprojected.

    Parameters
    ----------
    layer : GeoDataFrame
        Any vector layer.
    assume_crs : CRS-like, optional
        The CRS its coordinates are in. Assigned when the layer has no CRS;
        replaces the WGS84 default of a GeoJSON file without a ``"crs"``
        member; refused when the layer declares a different CRS.
    check_crs : bool, default True
        Check that the coordinates lie in the CRS's area of use (and are
        plausible in it: see :func:`check_coordinates`). ``False`` skips the
        check that coordinates lie in the CRS's area of use.
    what : str
        The layer, for messages.

    Returns
    -------
    GeoDataFrame
        ``layer`` itself, or a copy with the new CRS.

    Raises
    ------
    CRSError
        No CRS and no ``assume_crs``; ``assume_crs`` contradicts the layer's
        CRS; coordinates implausible in the CRS.
    """
    fmt = default_crs_format(layer)
    crs, assumed = settle_crs(layer.crs, assume_crs, default_format=fmt, what=what)
    if crs is None:
        raise CRSError(
            f"{what} has no CRS; say which one its coordinates are in with "
            "assume_crs, e.g. assume_crs='EPSG:25830' (--assume-crs on the command line), "
            "or fix the file, e.g. ogr2ogr -a_srs EPSG:25830 fixed.gpkg <input>"
        )
    if assumed:
        layer = layer.set_crs(crs, allow_override=True)
    if check_crs and not crs_checked(layer):
        check_coordinates(layer, crs, what=what, assumed=assumed, default_format=None if assumed else fmt)
    layer = _unmarked(layer)
    if not check_crs and not crs_checked(layer):  # a checked layer is returned as it is: no copy
        layer = layer.copy(deep=False)
        layer.attrs = {**layer.attrs, TRUSTED_CRS_ATTR: crs.to_wkt()}
    return layer


def crs_checked(layer: Any) -> bool:
    """True when :func:`declare_crs` checked (or was told to trust) ``layer``'s coordinates in its present CRS."""
    attrs = getattr(layer, "attrs", None)
    mark = attrs.get(TRUSTED_CRS_ATTR) if isinstance(attrs, dict) else None
    crs = getattr(layer, "crs", None)
    return bool(mark) and crs is not None and _same_crs(_as_crs(crs), _as_crs(mark))


# ------------------------------------------------------------ plausibility
def _bounds(data: Any) -> tuple[float, float, float, float] | None:
    if hasattr(data, "total_bounds"):
        geoms = data.geometry if hasattr(data, "geometry") else data
        if len(geoms) == 0:
            return None
        values = np.asarray(data.total_bounds, dtype=float)
    else:
        values = np.asarray(data, dtype=float).reshape(-1)
        if values.shape != (4,):
            raise CRSError(f"bounds must be (minx, miny, maxx, maxy), got {data!r}")
    if not np.isfinite(values).all():
        return None  # empty, or non-finite coordinates (refused elsewhere as bad data)
    x0, y0, x1, y1 = (float(v) for v in values)
    return x0, y0, x1, y1


def _num(v: float) -> str:
    return np.format_float_positional(v, precision=7, fractional=False, trim="-")


def _extent_text(b: tuple[float, float, float, float]) -> str:
    return f"x {_num(b[0])}..{_num(b[2])}, y {_num(b[1])}..{_num(b[3])}"


def _lon_text(lon: float) -> str:
    return f"{abs(lon):.2f}°{'E' if lon >= 0 else 'W'}"


def _lat_text(lat: float) -> str:
    return f"{abs(lat):.2f}°{'N' if lat >= 0 else 'S'}"


def _looks_like_degrees(b: tuple[float, float, float, float]) -> bool:
    return max(abs(b[0]), abs(b[2])) <= 180 and max(abs(b[1]), abs(b[3])) <= 90


def _horizontal(crs: CRS) -> CRS:
    if crs.is_bound and crs.source_crs is not None:
        crs = crs.source_crs
    if crs.is_compound and crs.sub_crs_list:
        crs = crs.sub_crs_list[0]
    return crs


def _remedy(crs: CRS, assumed: bool, degrees: bool) -> str:
    example = "EPSG:4326" if degrees else "EPSG:25830"
    if assumed:
        return (f"Pass the CRS the coordinates are really in as assume_crs, e.g. assume_crs='{example}' "
                f"(--assume-crs {example} on the command line)")
    return (f"Say which CRS the coordinates are really in: with assume_crs (e.g. assume_crs='{example}'; "
            f"--assume-crs on the command line) when the file has no CRS, else fix the file, e.g. ogr2ogr "
            f"-a_srs {example} fixed.gpkg <input> (a GeoDataFrame: .set_crs('{example}', allow_override=True))")


def _arc(lons: np.ndarray) -> tuple[float, float]:
    """Smallest arc (start, width in degrees) of the circle of longitudes holding ``lons``."""
    s = np.sort(np.mod(lons, 360.0))
    gaps = np.diff(np.r_[s, s[0] + 360.0])
    k = int(np.argmax(gaps))
    return float(s[(k + 1) % len(s)]), float(360.0 - gaps[k])


def _arc_gap(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Degrees of longitude between two arcs (0 when they overlap)."""
    if (b[0] - a[0]) % 360.0 <= a[1] or (a[0] - b[0]) % 360.0 <= b[1]:
        return 0.0
    return min((b[0] - (a[0] + a[1])) % 360.0, (a[0] - (b[0] + b[1])) % 360.0)


def _gap_km(lon: np.ndarray, lat: np.ndarray, area: tuple[float, float, float, float]) -> float:
    """Approximate distance in km between the data (lon/lat points) and an area of use."""
    west, south, east, north = area
    lat_lo, lat_hi = float(lat.min()), float(lat.max())
    dlat = max(south - lat_hi, lat_lo - north, 0.0)
    width = 360.0 if east - west >= 360.0 else (east - west) % 360.0
    dlon = 0.0 if width >= 360.0 else _arc_gap(_arc(lon), (west % 360.0, width))
    # Longitude degrees shrink with latitude: measure them at the nearest
    # latitudes of the two, taking the higher (the lenient choice).
    if dlat == 0.0:
        ref = max(abs(max(lat_lo, south)), abs(min(lat_hi, north)))
    else:
        ref = max(abs(lat_hi), abs(south)) if lat_hi < south else max(abs(lat_lo), abs(north))
    return _KM_PER_DEGREE * math.hypot(dlat, dlon * math.cos(math.radians(min(ref, 90.0))))


def check_coordinates(
    data: Any,
    crs: Any,
    *,
    what: str = "the layer",
    assumed: bool = False,
    default_format: str | None = None,
) -> None:
    """Refuse coordinates that cannot be in ``crs``.

    Only the bounds are used (O(N) for a layer). Refused are: in a geographic
    CRS, a longitude beyond ±180° or a latitude beyond ±90° (metres read as
    degrees: a GeoJSON file without a ``"crs"`` member is read as WGS84); in a
    projected CRS, an extent under :data:`MIN_EXTENT_M` in both directions
    while not a single point (degrees read as metres); coordinates the CRS
    cannot convert to longitude/latitude; and data lying more than
    :data:`AREA_OF_USE_TOLERANCE_KM` outside the CRS's area of use
    (``pyproj.CRS.area_of_use``; a CRS without one is not checked for this).

    Parameters
    ----------
    data : GeoDataFrame, GeoSeries or sequence of 4 floats
        The layer, or its bounds ``(minx, miny, maxx, maxy)`` in ``crs``.
    crs : CRS-like
        The CRS the coordinates are declared in.
    what : str
        The data, for messages.
    assumed : bool
        True when ``crs`` came from ``assume_crs``: the advice then is to
        pass another one.
    default_format : str, optional
        The format whose default CRS ``crs`` is (e.g. ``"GeoJSON"``); read from
        ``data.attrs`` when not given.

    Raises
    ------
    CRSError
        The coordinates do not fit ``crs``. Callers offer ``check_crs=False``
        (``--skip-crs-check``) to skip the check.
    """
    b = _bounds(data)
    if b is None:
        return
    c = _horizontal(_as_crs(crs))
    x0, y0, x1, y1 = b
    degrees = _looks_like_degrees(b)
    if c.is_geographic:
        unit = c.axis_info[0].unit_name if c.axis_info else "degree"
        if "degree" not in unit:
            return
        if not degrees:
            fmt = default_format or default_crs_format(data)
            origin = (f"It was read from a {fmt} file without a \"crs\" member, which GDAL reads as WGS84 "
                      "(RFC 7946)"
                      if fmt else
                      f"They are declared to be in {_short(c)} (a GeoJSON file without a \"crs\" member is "
                      "read as WGS84, RFC 7946)")
            raise CRSError(
                f"the coordinates of {what} ({_extent_text(b)}) cannot be longitude/latitude degrees "
                f"(|longitude| <= 180, |latitude| <= 90), which {_label(c)} needs: they look like metres of "
                f"a projected CRS. {origin}. Say which CRS they are in with assume_crs, e.g. "
                "assume_crs='EPSG:25830' (--assume-crs EPSG:25830 on the command line)"
                + ("" if fmt or assumed else
                   "; if the file declares the wrong CRS, fix it, e.g. ogr2ogr -a_srs EPSG:25830 fixed.gpkg "
                   "<input>")
            )
        lon = np.array([x0, x1, x0, x1, (x0 + x1) / 2])
        lat = np.array([y0, y0, y1, y1, (y0 + y1) / 2])
    elif c.is_projected:
        factor = c.axis_info[0].unit_conversion_factor if c.axis_info else 1.0
        width, height = (x1 - x0) * factor, (y1 - y0) * factor
        if 0 < max(width, height) < MIN_EXTENT_M:
            looks = ": they look like longitude/latitude degrees (EPSG:4326)" if degrees else ""
            raise CRSError(
                f"{what} spans only {width:.3g} m by {height:.3g} m ({_extent_text(b)}) in {_label(c)}: "
                f"less than a metre is not a city, so these coordinates are probably not in "
                f"{_short(c)}{looks}. {_remedy(c, assumed, degrees)}; {_SKIP}"
            )
        geodetic = c.geodetic_crs
        if geodetic is None:
            return
        gx, gy = np.meshgrid(np.linspace(x0, x1, 5), np.linspace(y0, y1, 5))
        try:
            transformer = Transformer.from_crs(c, geodetic, always_xy=True)
            lon, lat = transformer.transform(gx.ravel(), gy.ravel(), errcheck=False)
        except ProjError:
            return  # pyproj cannot build the conversion: nothing to check against
        lon, lat = np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)
        if not (np.isfinite(lon).all() and np.isfinite(lat).all()):
            raise CRSError(
                f"the coordinates of {what} ({_extent_text(b)}) cannot be converted to longitude/latitude "
                f"in {_label(c)}: they lie outside what this projection covers, so the CRS does not fit "
                f"the data. {_remedy(c, assumed, degrees)}; {_SKIP}"
            )
    else:
        return
    area = c.area_of_use
    if area is None:
        return
    gap = _gap_km(lon, lat, area.bounds)
    if gap > AREA_OF_USE_TOLERANCE_KM:
        w, s, e, n = area.bounds
        mid = len(lon) // 2
        looks = " (longitude/latitude degrees taken for metres?)" if degrees and c.is_projected else ""
        raise CRSError(
            f"the coordinates of {what} ({_extent_text(b)}) lie about {gap:,.0f} km outside the area of use "
            f"of {_label(c, f'{_lon_text(w)}..{_lon_text(e)}, {_lat_text(s)}..{_lat_text(n)}')}: in it they "
            f"would be near {_lon_text(float(lon[mid]))}, {_lat_text(float(lat[mid]))}, so the CRS does not "
            f"fit the data{looks}. {_remedy(c, assumed, degrees)}; {_SKIP}"
        )


# ------------------------------------------------------------ reprojection
def to_metric(layer: gpd.GeoDataFrame, *, assume_crs: Any = None, check_crs: bool = True) -> gpd.GeoDataFrame:
    """Return ``layer`` in a metric CRS, reprojecting to its local UTM zone if needed.

    Parameters
    ----------
    layer : GeoDataFrame
        Any vector layer.
    assume_crs : CRS-like, optional
        The CRS its coordinates are in: assigned when the layer has none, and
        replacing the WGS84 default of a GeoJSON file without a ``"crs"``
        member (see :func:`declare_crs`). A layer without a CRS is refused
        otherwise, and so is an ``assume_crs`` that contradicts the CRS the
        layer declares.
    check_crs : bool, default True
        Check the coordinates against the CRS they are declared in, before any
        reprojection (:func:`check_coordinates`). ``False`` skips the check
        that coordinates lie in the CRS's area of use.

    Returns
    -------
    GeoDataFrame
        ``layer`` itself when its CRS is already metric, else a reprojected copy.

    Raises
    ------
    CRSError
        See :func:`declare_crs`; or no UTM zone fits the layer.
    """
    layer = declare_crs(layer, assume_crs=assume_crs, check_crs=check_crs)
    if not needs_reprojection(layer.crs):
        return layer
    try:
        target = layer.estimate_utm_crs()
    except (RuntimeError, ValueError) as exc:
        bounds = _bounds(layer)
        where = f" ({_extent_text(bounds)} in {_short(layer.crs)})" if bounds else ""
        raise CRSError(
            f"cannot choose a UTM zone for this layer{where}: {exc}. If its coordinates are not in "
            f"{_short(layer.crs)}, say which CRS they are in with assume_crs, e.g. assume_crs='EPSG:25830' "
            "(--assume-crs EPSG:25830 on the command line); if they are, choose the metric CRS to use with "
            "crs='EPSG:3031' (load_buildings, load_parcels, load_roads) or layer.to_crs('EPSG:3031')"
        ) from None
    log.info("reprojecting from %s to %s (%s)", layer.crs.to_string(), target.to_string(), target.name)
    return layer.to_crs(target)
