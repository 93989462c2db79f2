"""Coordinate reference systems: check that one is metric, or choose a local one.

GNG2D measures distances, so every mesh lives in a projected CRS whose unit is
the metre and whose scale is true near the study area. Geographic CRSs
(longitude/latitude), Web Mercator (which inflates lengths by 1/cos(latitude):
about 1.6x in Prague, 2x in Helsinki) and projected CRSs in feet are replaced by
the local UTM zone, chosen by pyproj from the layer's extent.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

from pyproj import CRS
from pyproj.exceptions import CRSError as PyprojCRSError

from urbangng._errors import CRSError

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["require_metric_crs", "needs_reprojection", "to_metric"]

log = logging.getLogger(__name__)

#: World-wide Mercator variants: projected and in metres, but with a scale error
#: that grows with latitude, so unfit for measuring a city.
_MERCATOR_CODES = {3857, 900913, 3395, 3785, 102100, 102113}


def _as_crs(crs: Any) -> CRS:
    if crs is None:
        raise CRSError(
            "no CRS given: the data must say where it is; set one with "
            "GeoDataFrame.set_crs('EPSG:25830') (or --assume-crs EPSG:25830 on the command line)"
        )
    try:
        return CRS.from_user_input(crs)
    except PyprojCRSError as exc:
        raise CRSError(f"unknown CRS {crs!r}: {exc}") from None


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
            "reproject first, e.g. with urbangng.projection.to_metric(layer) or "
            "layer.to_crs(layer.estimate_utm_crs())"
        )
    return c


def to_metric(layer: "gpd.GeoDataFrame", *, assume_crs: Any = None) -> "gpd.GeoDataFrame":
    """Return ``layer`` in a metric CRS, reprojecting to its local UTM zone if needed.

    Parameters
    ----------
    layer : GeoDataFrame
        Any vector layer.
    assume_crs : CRS-like, optional
        CRS to assign when the layer has none (its coordinates are taken to be in
        it). A layer without a CRS is refused otherwise.

    Returns
    -------
    GeoDataFrame
        ``layer`` itself when its CRS is already metric, else a reprojected copy.
    """
    if layer.crs is None:
        if assume_crs is None:
            raise CRSError(
                "the layer has no CRS; say which one its coordinates are in with "
                "assume_crs, e.g. assume_crs='EPSG:25830' (--assume-crs on the command line), "
                "or fix the file, e.g. ogr2ogr -a_srs EPSG:25830"
            )
        layer = layer.set_crs(_as_crs(assume_crs))
    if not needs_reprojection(layer.crs):
        return layer
    try:
        target = layer.estimate_utm_crs()
    except (RuntimeError, ValueError) as exc:
        raise CRSError(f"cannot choose a UTM zone for this layer ({exc}); pass a metric CRS yourself") from None
    log.info("reprojecting from %s to %s (%s)", layer.crs.to_string(), target.to_string(), target.name)
    return layer.to_crs(target)
