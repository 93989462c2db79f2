"""Regions in GeoParquet, read by the piece: what a file holds from its footer alone, and a window of it.

A region converted by ``urbangng convert`` (:mod:`urbangng.loaders.conversion`)
is one GeoParquet 1.1 file whose row groups are compact pieces of it, each
feature with its ``bbox`` (the covering column). :func:`region_info` reads the
CRS, the extent and each row group's count and box from the footer's
statistics, without reading a feature; :func:`read_region` reads only the row
groups a window meets, and of them only the features whose boxes meet it.
Other writers' GeoParquet 1.1 files with a bbox covering column and its
statistics are read the same way.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urbangng._errors import CRSError, InputFileError, ParameterError, require_extra

if TYPE_CHECKING:
    import geopandas as gpd
    from pyproj import CRS

__all__ = ["BBOX_FIELDS", "RegionInfo", "read_region", "region_info"]

#: The fields of the bbox covering column, in GeoParquet's order.
BBOX_FIELDS = ("xmin", "ymin", "xmax", "ymax")


@dataclass(frozen=True)
class RegionInfo:
    """What a converted region holds, from its file's footer alone (:func:`region_info`).

    Attributes
    ----------
    path : Path
        The GeoParquet file.
    crs : pyproj.CRS
        Its CRS (metric, when ``urbangng convert`` wrote it).
    n_features : int
        Its features.
    bounds : tuple of float
        ``(xmin, ymin, xmax, ymax)`` over every feature.
    groups : ndarray of shape (G, 5)
        Per row group: features, then the ``xmin, ymin, xmax, ymax`` of their
        boxes (NaN for an empty group).
    geometry_types : tuple of str
        The geometry types present (GeoParquet's names).
    osm_layer : str, optional
        The OpenStreetMap layer it was converted from, when it was: the
        loaders then read it as they read the extract (``load_buildings`` keeps
        the areas tagged ``building=*``).
    geometry_column, bbox_column : str
        The names of the geometry (WKB) and bbox covering columns.
    """

    path: Path
    crs: CRS
    n_features: int
    bounds: tuple[float, float, float, float]
    groups: NDArray[np.float64]
    geometry_types: tuple[str, ...]
    osm_layer: str | None = None
    geometry_column: str = "geometry"
    bbox_column: str = "bbox"


# ------------------------------------------------------------------ read
def region_info(path: str | Path) -> RegionInfo:
    """What a GeoParquet region holds (CRS, extent, features and boxes per row group), from its footer alone.

    Any GeoParquet 1.1 file with a bbox covering column and its statistics
    will do (``urbangng convert`` writes them; so do geopandas'
    ``to_parquet(write_covering_bbox=True)`` and GDAL).
    """
    require_extra("pyarrow.parquet", "reading a GeoParquet region", "parquet", "pyarrow")
    import pyarrow.parquet as pq

    from urbangng._support.safefiles import check_input_path

    path = check_input_path(path, what="region")
    again = "convert the layer first: urbangng convert SOURCE REGION.parquet"
    try:
        meta = pq.ParquetFile(path).metadata
        geo = json.loads(meta.metadata[b"geo"])
        primary = geo["primary_column"]
        column = geo["columns"][primary]
    except Exception as exc:
        raise InputFileError(f"{str(path)!r} is not a GeoParquet file urbangng can read ({exc}); {again}") from None
    covering = column.get("covering", {}).get("bbox")
    names = [meta.schema.column(k).path for k in range(meta.num_columns)]
    try:
        at = [names.index(".".join(covering[name])) for name in BBOX_FIELDS]
    except (TypeError, KeyError, ValueError):
        raise InputFileError(f"{str(path)!r} has no bbox covering column (GeoParquet 1.1's, which says where each "
                             f"row group lies); {again}") from None
    groups = []
    for g in range(meta.num_row_groups):
        group = meta.row_group(g)
        stats = [group.column(k).statistics for k in at]
        if group.num_rows == 0:  # kept, so that row i of groups is row group i
            groups.append((0, np.nan, np.nan, np.nan, np.nan))
            continue
        if any(st is None or not st.has_min_max for st in stats):
            raise InputFileError(f"{str(path)!r} has no statistics on its bbox column in row group {g}, so "
                                 f"where its features lie is not in the footer; {again}")
        groups.append((group.num_rows, stats[0].min, stats[1].min, stats[2].max, stats[3].max))
    table = np.array(groups, np.float64).reshape(-1, 5)
    full = table[table[:, 0] > 0]
    bounds = column.get("bbox") or (
        (full[:, 1].min(), full[:, 2].min(), full[:, 3].max(), full[:, 4].max()) if len(full) else (np.nan,) * 4)
    ours = json.loads(meta.metadata.get(b"urbangng", b"{}"))
    return RegionInfo(path, _footer_crs(path, column), int(meta.num_rows), tuple(float(b) for b in bounds), table,
                      tuple(column.get("geometry_types", ())), ours.get("osm_layer"), primary,
                      covering["xmin"][0])


def _footer_crs(path: Path, column: dict[str, Any]) -> CRS:
    """The geometry column's CRS: OGC:CRS84 when the metadata leaves it out, as GeoParquet says."""
    from pyproj import CRS

    crs = column.get("crs", "OGC:CRS84")
    if crs is None:
        raise CRSError(f"{str(path)!r} declares its CRS unknown (crs: null); convert it again from a source that "
                       "declares one (urbangng convert SOURCE REGION.parquet)")
    try:
        return CRS.from_json_dict(crs) if isinstance(crs, dict) else CRS.from_user_input(crs)
    except Exception as exc:
        raise CRSError(f"{str(path)!r} has a CRS pyproj cannot read ({exc})") from None


def read_region(path: str | Path, bbox: tuple[float, float, float, float] | None = None, *,
                columns: list[str] | None = None) -> gpd.GeoDataFrame:
    """The features of a converted region whose boxes meet ``bbox`` (all without one), reading only those row groups.

    ``columns`` limits the attribute columns read (the geometry always comes).
    """
    import geopandas as gpd
    import pyarrow as pa
    import pyarrow.parquet as pq
    import shapely

    info = region_info(path)
    bbox = _window(bbox)
    g = info.groups
    wanted = np.flatnonzero(g[:, 0] > 0) if bbox is None else np.flatnonzero(
        (g[:, 1] <= bbox[2]) & (g[:, 3] >= bbox[0]) & (g[:, 2] <= bbox[3]) & (g[:, 4] >= bbox[1]))
    parquet = pq.ParquetFile(info.path)
    geometry, cover = info.geometry_column, info.bbox_column
    read = None
    if columns is not None:
        unknown = [c for c in columns if c not in parquet.schema_arrow.names]
        if isinstance(columns, str) or unknown:
            raise ParameterError(f"columns must be a list of the region's columns; not in it: "
                                 f"{columns if isinstance(columns, str) else unknown} (its columns: "
                                 f"{', '.join(parquet.schema_arrow.names[:20])})")
        read = list(dict.fromkeys([*columns, geometry, cover]))
    tables = [parquet.read_row_group(int(k), columns=read) for k in wanted]
    table = pa.concat_tables(tables) if tables else parquet.schema_arrow.empty_table()
    if read is not None:
        table = table.select(read)
    if bbox is not None and table.num_rows:
        box = table[cover].combine_chunks()
        xmin, ymin, xmax, ymax = (box.field(name).to_numpy() for name in BBOX_FIELDS)
        table = table.filter(pa.array((xmin <= bbox[2]) & (xmax >= bbox[0]) & (ymin <= bbox[3]) & (ymax >= bbox[1])))
    frame = table.drop_columns([geometry, cover]).to_pandas()
    gdf = gpd.GeoDataFrame(frame, geometry=shapely.from_wkb(table[geometry].to_numpy(zero_copy_only=False)),
                           crs=info.crs)
    if info.osm_layer is not None:
        from urbangng.loaders.osm import OSM_LAYER_ATTR

        gdf.attrs[OSM_LAYER_ATTR] = info.osm_layer
    return gdf


def _window(bbox: Any) -> tuple[float, float, float, float] | None:
    """``bbox`` as four finite, ordered floats, or None."""
    if bbox is None:
        return None
    try:
        window = tuple(float(b) for b in bbox)
    except (TypeError, ValueError):
        window = ()
    if len(window) != 4 or not np.isfinite(window).all() or window[0] > window[2] or window[1] > window[3]:
        raise ParameterError(f"bbox must be (xmin, ymin, xmax, ymax), finite and ordered, got {bbox!r}")
    return window
