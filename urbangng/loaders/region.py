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

__all__ = ["BBOX_FIELDS", "RegionInfo", "read_groups", "read_region", "region_info"]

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
    files : tuple of Path
        The files that hold it: ``(path,)``, or a partitioned dataset's files
        (every ``*.parquet`` under the folder ``path``, in name order).
    parts : ndarray of shape (G, 2)
        Per row group of :attr:`groups`: its file (an index into ``files``)
        and its row group in that file.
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
    files: tuple[Path, ...] = ()
    parts: NDArray[np.int64] | None = None


# ------------------------------------------------------------------ read
def region_info(path: str | Path) -> RegionInfo:
    """What a GeoParquet region holds (CRS, extent, features and boxes per row group), from its footer alone.

    Any GeoParquet 1.1 file with a bbox covering column and its statistics
    will do (``urbangng convert`` writes them; so do geopandas'
    ``to_parquet(write_covering_bbox=True)`` and GDAL). A folder is a
    partitioned dataset: every ``*.parquet`` file under it (Hive-style
    subfolders too), in name order, one region if they agree on the CRS and
    the columns.
    """
    require_extra("pyarrow.parquet", "reading a GeoParquet region", "parquet", "pyarrow")
    from urbangng._support.safefiles import check_input_path

    path = check_input_path(path, what="region")
    if path.is_dir():
        return _dataset_info(path)
    return _file_info(path)


def _file_info(path: Path) -> RegionInfo:
    """One GeoParquet file's :class:`RegionInfo`, from its footer."""
    import pyarrow.parquet as pq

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
    parts = np.column_stack([np.zeros(len(table), np.int64), np.arange(len(table))])
    return RegionInfo(path, _footer_crs(path, column), int(meta.num_rows), tuple(float(b) for b in bounds), table,
                      tuple(column.get("geometry_types", ())), ours.get("osm_layer"), primary,
                      covering["xmin"][0], (path,), parts)


def _dataset_info(folder: Path) -> RegionInfo:
    """A partitioned dataset's :class:`RegionInfo`: its files' footers, which must agree on the CRS and the columns."""
    import pyarrow.parquet as pq

    files = sorted(folder.rglob("*.parquet"))
    if not files:
        raise InputFileError(f"the folder {str(folder)!r} holds no .parquet file: give a GeoParquet file or a "
                             "folder of them (a partitioned dataset)")
    infos = [_file_info(f) for f in files]
    first, schema = infos[0], pq.read_schema(files[0]).remove_metadata()
    for info in infos[1:]:
        name = str(info.path.relative_to(folder))
        if info.crs != first.crs:
            raise CRSError(f"partition {name!r} of {str(folder)!r} is in {info.crs.name}, and "
                           f"{files[0].relative_to(folder)!s} in {first.crs.name}: write every partition in one CRS")
        other = pq.read_schema(info.path).remove_metadata()
        if not other.equals(schema) or (info.geometry_column, info.bbox_column) != (first.geometry_column,
                                                                                     first.bbox_column):
            differ = sorted(set(map(str, other)) ^ set(map(str, schema))) or ["their order"]
            raise InputFileError(f"partition {name!r} of {str(folder)!r} has other columns than "
                                 f"{files[0].relative_to(folder)!s} ({'; '.join(differ[:4])}): write every "
                                 "partition with the same columns")
    groups = np.concatenate([info.groups for info in infos])
    parts = np.concatenate([np.column_stack([np.full(len(info.groups), k), np.arange(len(info.groups))])
                            for k, info in enumerate(infos)]).astype(np.int64)
    bounds = np.array([info.bounds for info in infos], np.float64)
    box = (np.nanmin(bounds[:, 0]), np.nanmin(bounds[:, 1]), np.nanmax(bounds[:, 2]), np.nanmax(bounds[:, 3]))
    layers = {info.osm_layer for info in infos}
    return RegionInfo(folder, first.crs, sum(info.n_features for info in infos), tuple(float(b) for b in box),
                      groups, tuple(dict.fromkeys(t for info in infos for t in info.geometry_types)),
                      layers.pop() if len(layers) == 1 else None, first.geometry_column, first.bbox_column,
                      tuple(files), parts)


def read_groups(info: RegionInfo, groups: Any, columns: list[str] | None = None) -> Any:
    """Row groups ``groups`` (indices into ``info.groups``) of a region as one Arrow table, in their order."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    opened: dict[int, Any] = {}
    tables = []
    for g in groups:
        k, index = (int(v) for v in info.parts[int(g)])
        try:
            if k not in opened:
                opened[k] = pq.ParquetFile(info.files[k])
            tables.append(opened[k].read_row_group(index, columns=columns))
        except Exception as exc:  # gone since its footer was read, or a damaged page: named, not Arrow's words
            raise InputFileError(f"{str(info.files[k])!r}: row group {index} cannot be read ({exc}); write or "
                                 "convert it again (urbangng convert)") from None
    if not tables:
        schema = pq.read_schema(info.files[0])
        return (schema if columns is None else pa.schema([schema.field(c) for c in columns])).empty_table()
    return pa.concat_tables(tables)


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


def read_region(path: str | Path | RegionInfo, bbox: tuple[float, float, float, float] | None = None, *,
                columns: list[str] | None = None) -> gpd.GeoDataFrame:
    """The features of a converted region whose boxes meet ``bbox`` (all without one), reading only those row groups.

    ``path`` is the file or folder, or its :class:`RegionInfo` (then the
    files it lists are read, and none other: a partition removed since is an
    error, not a smaller region). ``columns`` limits the attribute columns
    read (the geometry always comes).
    """
    import geopandas as gpd
    import pyarrow as pa
    import pyarrow.parquet as pq
    import shapely

    info = path if isinstance(path, RegionInfo) else region_info(path)
    bbox = _window(bbox)
    g = info.groups
    wanted = np.flatnonzero(g[:, 0] > 0) if bbox is None else np.flatnonzero(
        (g[:, 1] <= bbox[2]) & (g[:, 3] >= bbox[0]) & (g[:, 2] <= bbox[3]) & (g[:, 4] >= bbox[1]))
    names = pq.read_schema(info.files[0]).names
    geometry, cover = info.geometry_column, info.bbox_column
    read = None
    if columns is not None:
        unknown = [c for c in columns if c not in names]
        if isinstance(columns, str) or unknown:
            raise ParameterError(f"columns must be a list of the region's columns; not in it: "
                                 f"{columns if isinstance(columns, str) else unknown} (its columns: "
                                 f"{', '.join(names[:20])})")
        read = list(dict.fromkeys([*columns, geometry, cover]))
    table = read_groups(info, wanted, read)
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
