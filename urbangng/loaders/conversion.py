"""``urbangng convert``: a layer larger than one process, streamed once into one spatially ordered GeoParquet file.

A national building layer or a country's OpenStreetMap extract does not fit
one planner's machine as a GeoDataFrame. :func:`convert_region` streams any vector
file GDAL reads (an ``.osm.pbf`` extract, a GeoPackage, a FlatGeobuf, a
Shapefile) into one GeoParquet file, a batch of features at a time, so that
the process holds a batch and a row group, never the layer:

1. the features are read in batches (``pyogrio.open_arrow``) and spooled,
   with their bounding boxes, to a temporary Parquet file beside the target;
2. the boxes' centres are counted on a ``2**10`` by ``2**10`` grid over the
   layer's extent, and the grid's cells, in the order of a Hilbert curve, are
   cut into runs of about ``rows_per_group`` features;
3. the spool is read again, a row group at a time, and each feature goes to
   the bucket file of its run;
4. each run's bucket is one row group of the target, its features projected
   to the target CRS (the local UTM zone for degrees, Web Mercator or feet, as
   :func:`urbangng.loaders.projection.to_metric` chooses), in Hilbert order
   within it, each with its ``bbox`` (GeoParquet 1.1's covering column).

So each row group covers a compact piece of the region, and its ``bbox``
statistics in the file's footer say where: :func:`~urbangng.loaders.region.region_info`
reads the extent, the counts and the CRS from the footer alone, and
:func:`~urbangng.loaders.region.read_region` reads only the row groups a
window meets. The file is written under a
temporary name and renamed; an existing file is replaced only with
``overwrite=True``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import shutil
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from urbangng._errors import (
    CRSError,
    DataError,
    InputFileError,
    OutputExistsError,
    ParameterError,
    UrbanGNGError,
    require_extra,
)
from urbangng._support.safefiles import as_write_error
from urbangng._support.signals import signals_as_exceptions
from urbangng.loaders.osm import is_osm_file, readable_extract
from urbangng.loaders.region import BBOX_FIELDS, RegionInfo, region_info

if TYPE_CHECKING:
    import pyarrow as pa
    from pyproj import CRS

__all__ = ["convert_region", "hilbert_index"]

log = logging.getLogger(__name__)

#: Features per row group of a converted region (a piece a worker reads at once).
ROWS_PER_GROUP = 200_000
#: Features read from the source at a time.
BATCH_ROWS = 65_536
#: The Hilbert grid of the partition: ``2**_LEVEL`` cells a side over the layer's extent.
_LEVEL = 10
#: The spool's columns of each feature's box, in the source CRS.
_BOX_COLUMNS = ("__urbangng_xmin", "__urbangng_ymin", "__urbangng_xmax", "__urbangng_ymax")
#: The spool's column of each feature's Hilbert key (pass 3 on).
_KEY = "__urbangng_key"
#: Bucket files open at once in pass 3 (more groups: more passes over the spool).
_OPEN_BUCKETS = 64
#: Rows held in memory for the open buckets in pass 3 before the largest is written out.
_BUFFERED_ROWS = 262_144
#: Features projected at a time when a row group is reprojected (the geometries are objects while they are).
_PROJECT_ROWS = 16_384


# ------------------------------------------------------------------ convert
def convert_region(source: str | Path, target: str | Path, *, layer: str | None = None, crs: Any = "auto",
            rows_per_group: int = ROWS_PER_GROUP, batch_rows: int = BATCH_ROWS,
            overwrite: bool = False) -> RegionInfo:
    """Stream a vector layer into one spatially ordered GeoParquet file; return what it holds.

    Parameters
    ----------
    source : path
        Any vector file GDAL reads: an OpenStreetMap extract (``.osm.pbf``,
        whose ``multipolygons`` layer, with the buildings and land use, is
        read unless ``layer`` says otherwise), a GeoPackage, a FlatGeobuf, a
        Shapefile.
    target : path
        The GeoParquet file to write (``.parquet``).
    layer : str, optional
        The source's layer; needed when it has more than one (but for an
        OpenStreetMap extract).
    crs : "auto" or CRS-like
        The target CRS: ``"auto"`` keeps a metric CRS and replaces degrees,
        Web Mercator or feet by the local UTM zone; any other value is used as
        given (it must be metric).
    rows_per_group : int
        About how many features a row group holds (a piece read at once).
    batch_rows : int
        Features read from the source at a time.
    overwrite : bool
        Replace an existing ``target``.

    Raises
    ------
    InputFileError
        The source is missing or GDAL cannot read it.
    ParameterError
        A layer name is needed or unknown, or a size is not a positive integer.
    OutputExistsError
        ``target`` exists and ``overwrite`` is False.
    DataError
        The layer has no feature with a geometry.
    CRSError
        The source has no CRS, or the target CRS is not metric.
    UrbanGNGError
        The target's folder ran out of space or refused a write (the message
        says which); nothing is left behind.
    """
    from urbangng._support.safefiles import (
        check_input_path,
        check_output_path,
        remove_quietly,
        replace_together,
        temporary_sibling,
    )

    require_extra("pyarrow.parquet", "converting a region to GeoParquet", "parquet", "pyarrow")
    for name, value in (("rows_per_group", rows_per_group), ("batch_rows", batch_rows)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ParameterError(f"{name} must be a positive integer, got {value!r}")
    source = check_input_path(source, what="source")
    target = check_output_path(target, what="converted region")
    if target.exists() and not overwrite:
        raise OutputExistsError(f"{str(target)!r} exists; pass overwrite=True (--overwrite) to replace it")
    spool, final = temporary_sibling(target, ".spool.parquet"), temporary_sibling(target)
    folder = temporary_sibling(target, ".buckets")
    # SIGTERM and SIGHUP end the conversion as Ctrl-C does, through the cleanup that removes every temporary.
    with signals_as_exceptions(), contextlib.ExitStack() as cleanup:
        cleanup.callback(shutil.rmtree, folder, ignore_errors=True)
        cleanup.callback(remove_quietly, spool, final)
        with readable_extract(source, target.parent) as readable:  # compressed OSM XML: decompressed beside
            layer = _source_layer(readable, source.name, layer)
            found = _spool(readable, source.name, layer, spool, int(batch_rows))
        found["osm_layer"] = layer if is_osm_file(source) else None
        target_crs = _target_crs(found["crs"], crs, found["bounds"])
        starts = _groups(spool, found["bounds"], int(rows_per_group))
        folder.mkdir()
        buckets = _route(spool, folder, starts, found["bounds"])
        remove_quietly(spool)
        _write(buckets, final, found, target_crs, int(rows_per_group))
        replace_together([(final, target)])
    info = region_info(target)
    log.info("converted %s (%s) into %s: %d features in %d row group(s), %s", source.name, layer, target.name,
             info.n_features, len(info.groups), info.crs.to_string())
    return info


def _source_layer(source: Path, name: str, layer: str | None) -> str:
    """The layer to read: the one named, an OpenStreetMap extract's multipolygons, or the only one."""
    import pyogrio

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # GDAL's notes on a damaged file: the error says it
            layers = [str(name) for name, _ in pyogrio.list_layers(source)]
    except Exception as exc:  # GDAL's own errors: a corrupt or unknown file
        raise InputFileError(f"GDAL cannot read the source {name!r}: {exc}") from None
    if layer is not None:
        if layer not in layers:
            raise ParameterError(f"the source {name!r} has no layer {layer!r}; its layers: "
                                 f"{', '.join(layers)}")
        return layer
    if "multipolygons" in layers and "points" in layers:  # GDAL's OpenStreetMap driver
        return "multipolygons"
    if len(layers) != 1:
        raise ParameterError(f"the source {name!r} has {len(layers)} layers ({', '.join(layers[:8])}); "
                             "say which to convert with layer= (--layer)")
    return layers[0]


def _geometry_field(schema: pa.Schema) -> str:
    for field in schema:
        if (field.metadata or {}).get(b"ARROW:extension:name") in (b"geoarrow.wkb", b"ogc.wkb"):
            return field.name
    raise DataError("the source layer has no geometry column: only layers with geometries can be converted")


def _spool(source: Path, name: str, layer: str, spool: Path, batch_rows: int) -> dict[str, Any]:
    """Pass 1: every feature with a geometry into ``spool``, with its box; the extent, count and CRS."""
    import pyarrow.parquet as pq
    import pyogrio
    import shapely

    writer, n, skipped, types = None, 0, 0, set()
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    try:
        with warnings.catch_warnings(), pyogrio.open_arrow(source, layer=layer, batch_size=batch_rows,
                                                           use_pyarrow=True) as (meta, reader):
            warnings.simplefilter("ignore", RuntimeWarning)  # GDAL warns about every unclosed ring of an extract
            geometry = _geometry_field(reader.schema)
            for batch in reader:
                # Rings a clipped extract leaves open are repaired, as the loaders do; the rest is skipped.
                geoms = shapely.from_wkb(batch.column(geometry).to_numpy(zero_copy_only=False), on_invalid="fix")
                geoms = shapely.force_2d(geoms)  # 2-D, as every loader reads a layer
                geoms[shapely.is_empty(geoms)] = None
                box = shapely.bounds(geoms)
                keep = np.isfinite(box).all(axis=1)
                skipped += int(len(keep) - keep.sum())
                if not keep.any():
                    continue
                box = box[keep]
                lo, hi = np.minimum(lo, box[:, :2].min(axis=0)), np.maximum(hi, box[:, 2:].max(axis=0))
                types.update(shapely.get_type_id(geoms[keep]).tolist())
                table = _spool_table(batch, geometry, keep, geoms, box)
                try:
                    if writer is None:
                        writer = pq.ParquetWriter(spool, table.schema)
                    writer.write_table(table)
                except OSError as exc:  # the spool's disk, not the source
                    raise as_write_error(exc, spool) from None
                n += table.num_rows
    except UrbanGNGError:
        raise
    except Exception as exc:  # GDAL's reading errors
        raise InputFileError(f"cannot read the layer {layer!r} of {name!r}: {exc}") from None
    finally:
        if writer is not None:
            writer.close()
    if skipped:
        log.info("skipped %d features whose geometry is missing, unreadable or has a NaN coordinate", skipped)
    if n == 0:
        raise DataError(f"the layer {layer!r} of {name!r} has no feature with a geometry: nothing to convert")
    if not meta.get("crs"):
        raise CRSError(f"the layer {layer!r} of {name!r} declares no CRS; declare it first "
                       "(ogr2ogr -a_srs EPSG:xxxx fixed.gpkg <source>)")
    return {"n": n, "crs": meta["crs"], "bounds": (*lo, *hi), "types": types}


def _spool_table(batch: Any, geometry: str, keep: NDArray[np.bool_], geoms: NDArray[Any],
                 box: NDArray[np.float64]) -> pa.Table:
    """A batch's kept features: their attributes, their geometry as ISO WKB (``geometry``), their boxes.

    A source column named like one of the file's own (``geometry``, ``bbox``) or of the conversion's is
    kept with ``_source`` after its name.
    """
    import pyarrow as pa
    import shapely

    table = pa.Table.from_batches([batch]).filter(pa.array(keep))
    reserved = {"geometry", "bbox", _KEY, *_BOX_COLUMNS}
    names = [f"{c}_source" if c in reserved and c != geometry else c for c in table.column_names]
    table = table.rename_columns(names)
    table = table.set_column(names.index(geometry), "geometry",
                             pa.array(shapely.to_wkb(geoms[keep], flavor="iso"), pa.binary()))
    for k, column in enumerate(_BOX_COLUMNS):
        table = table.append_column(column, pa.array(box[:, k]))
    return table


def _target_crs(source_crs: Any, crs: Any, bounds: tuple[float, ...]) -> CRS:
    """The metric CRS the region is written in."""
    import geopandas as gpd
    import shapely
    from pyproj import CRS

    from urbangng.loaders.projection import needs_reprojection

    if not (isinstance(crs, str) and crs == "auto"):
        try:
            wanted = CRS.from_user_input(crs)
        except Exception as exc:
            raise CRSError(f"crs {crs!r} is not a CRS pyproj knows ({exc}); give e.g. 'EPSG:25830' or 'auto'") from None
        if needs_reprojection(wanted):
            raise CRSError(f"crs {wanted.to_string()} is not a metric projected CRS; give one in metres, or 'auto'")
        return wanted
    have = CRS.from_user_input(source_crs)
    if not needs_reprojection(have):
        return have
    extent = gpd.GeoSeries([shapely.box(*bounds)], crs=have)
    try:
        return extent.estimate_utm_crs()
    except (RuntimeError, ValueError) as exc:
        raise CRSError(f"cannot choose a UTM zone for the extent {bounds} in {have.to_string()}: {exc}; give "
                       "the target CRS with crs= (--crs)") from None


def hilbert_index(i: NDArray[np.int64], j: NDArray[np.int64], level: int) -> NDArray[np.int64]:
    """The distance along the Hilbert curve of cells ``(i, j)`` of a ``2**level`` grid (the classic xy2d)."""
    x, y = i.astype(np.int64).copy(), j.astype(np.int64).copy()
    d = np.zeros_like(x)
    s = 1 << (level - 1)
    while s > 0:
        rx = (x & s) > 0
        ry = (y & s) > 0
        d += s * s * ((3 * rx) ^ ry)
        # Rotate the quadrant so that the curve inside it runs the standard way.
        flip = ~ry
        swap_x = np.where(flip & rx, s - 1 - x, x)
        swap_y = np.where(flip & rx, s - 1 - y, y)
        x, y = np.where(flip, swap_y, swap_x), np.where(flip, swap_x, swap_y)
        s >>= 1
    return d


def _cell_keys(table: pa.Table, bounds: tuple[float, ...]) -> NDArray[np.int64]:
    """The Hilbert key of the cell of each spooled feature's box centre."""
    x0, y0, x1, y1 = (table[name].to_numpy() for name in _BOX_COLUMNS)
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    side = (1 << _LEVEL) - 1
    span = np.maximum(np.array(bounds[2:]) - np.array(bounds[:2]), 1e-9)
    i = np.clip((cx - bounds[0]) * (side / span[0]), 0, side).astype(np.int64)
    j = np.clip((cy - bounds[1]) * (side / span[1]), 0, side).astype(np.int64)
    return hilbert_index(i, j, _LEVEL)


def _groups(spool: Path, bounds: tuple[float, ...], rows_per_group: int) -> NDArray[np.int64]:
    """Pass 2: the first Hilbert key of each run of the curve, from the count of box centres per cell."""
    import pyarrow.parquet as pq

    counts = np.zeros(1 << (2 * _LEVEL), np.int64)
    spooled = pq.ParquetFile(spool)
    for g in range(spooled.num_row_groups):
        part = spooled.read_row_group(g, columns=list(_BOX_COLUMNS))
        counts += np.bincount(_cell_keys(part, bounds), minlength=len(counts))
    total = int(counts.sum())
    n_groups = max(1, math.ceil(total / rows_per_group))
    # Cut the curve where the running count passes each multiple of the share; a cell is never split.
    running = np.cumsum(counts)
    cuts = np.searchsorted(running, np.arange(1, n_groups) * (total / n_groups), side="left")
    return np.unique(np.concatenate([[0], cuts + 1]))[: n_groups].astype(np.int64)


def _route(spool: Path, folder: Path, starts: NDArray[np.int64], bounds: tuple[float, ...]) -> list[Path]:
    """Pass 3: each spooled feature into the bucket file of its run of the curve.

    At most :data:`_OPEN_BUCKETS` buckets are open at a time (more runs: one
    more read of the spool per wave of them), and their rows are held until
    :data:`_BUFFERED_ROWS` are, when the largest is written out: so neither
    the open files nor the memory grow with the layer.
    """
    import pyarrow.parquet as pq

    spooled = pq.ParquetFile(spool)
    buckets = [folder / f"{k:05d}.parquet" for k in range(len(starts))]
    written: set[int] = set()
    for first in range(0, len(starts), _OPEN_BUCKETS):
        wave = _Wave(buckets, range(first, min(first + _OPEN_BUCKETS, len(starts))))
        try:
            for g in range(spooled.num_row_groups):
                wave.add(spooled.read_row_group(g), starts, bounds)
            wave.finish()
        except OSError as exc:
            raise as_write_error(exc, folder) from None
        finally:
            wave.close()
        written.update(wave.writers)
    return [buckets[k] for k in sorted(written)]


class _Wave:
    """The open buckets of one wave of pass 3: their writers and the rows held for them."""

    def __init__(self, buckets: list[Path], runs: range) -> None:
        self.buckets, self.runs = buckets, runs
        self.writers: dict[int, Any] = {}
        self.held: dict[int, list[Any]] = {k: [] for k in runs}
        self.sizes = dict.fromkeys(runs, 0)

    def add(self, table: pa.Table, starts: NDArray[np.int64], bounds: tuple[float, ...]) -> None:
        """The rows of a spooled row group that belong to this wave's runs, held by run."""
        import pyarrow as pa

        keys = _cell_keys(table, bounds)
        run = np.searchsorted(starts, keys, side="right") - 1
        inside = (run >= self.runs.start) & (run < self.runs.stop)
        if not inside.any():
            return
        order = np.flatnonzero(inside)[np.argsort(run[inside], kind="stable")]  # each run's rows in one slice
        table = table.take(pa.array(order)).append_column(_KEY, pa.array(keys[order]))
        run = run[order]
        edges = np.flatnonzero(np.diff(run)) + 1
        for lo, hi in zip(np.r_[0, edges], np.r_[edges, len(run)], strict=True):
            k = int(run[lo])
            self.held[k].append(table.slice(lo, hi - lo))
            self.sizes[k] += hi - lo
        while sum(self.sizes.values()) > _BUFFERED_ROWS:
            self.flush(max(self.sizes, key=self.sizes.get))

    def flush(self, k: int) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if k not in self.writers:
            self.writers[k] = pq.ParquetWriter(self.buckets[k], self.held[k][0].schema)
        self.writers[k].write_table(pa.concat_tables(self.held[k]))
        self.held[k], self.sizes[k] = [], 0

    def finish(self) -> None:
        for k in self.runs:
            if self.sizes[k]:
                self.flush(k)

    def close(self) -> None:
        for writer in self.writers.values():
            writer.close()


def _write(buckets: list[Path], final: Path, found: dict[str, Any], target_crs: CRS, rows_per_group: int) -> None:
    """Pass 4: each bucket into one row group, projected, in Hilbert order, with its boxes; the geo metadata."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    transform = _transformer(found["crs"], target_crs)
    writer, lo, hi = None, np.full(2, np.inf), np.full(2, -np.inf)
    try:
        for bucket in buckets:
            table = pq.read_table(bucket)
            table = table.take(pc.sort_indices(table, [(_KEY, "ascending")])).drop_columns([_KEY])
            table, box = _projected(table, transform)
            lo, hi = np.minimum(lo, box[:, :2].min(axis=0)), np.maximum(hi, box[:, 2:].max(axis=0))
            try:
                if writer is None:
                    writer = pq.ParquetWriter(final, table.schema, write_statistics=True)
                # A run is one row group, unless one cell of the grid holds more: then slices of the run.
                writer.write_table(table, row_group_size=max(len(table) if len(table) <= 2 * rows_per_group
                                                             else rows_per_group, 1))
            except OSError as exc:
                raise as_write_error(exc, final) from None
            bucket.unlink()
        writer.add_key_value_metadata({"geo": json.dumps(_geo_metadata(target_crs, (*lo, *hi), found["types"])),
                                       "urbangng": json.dumps({"osm_layer": found["osm_layer"]})})
    finally:
        if writer is not None:
            writer.close()


def _transformer(source_crs: Any, target_crs: CRS) -> Any:
    from pyproj import CRS, Transformer

    have = CRS.from_user_input(source_crs)
    return None if have == target_crs else Transformer.from_crs(have, target_crs, always_xy=True)


def _projected(table: pa.Table, transform: Any) -> tuple[pa.Table, NDArray[np.float64]]:
    """``table`` with its geometries in the target CRS and their ``bbox`` column, the spool's boxes dropped; the boxes.

    Without a reprojection the boxes are the spool's and the geometries stay as
    they are; with one, they are projected a slice at a time.
    """
    import pyarrow as pa
    import shapely

    box = np.column_stack([table[name].to_numpy() for name in _BOX_COLUMNS])
    table = table.drop_columns(list(_BOX_COLUMNS))
    if transform is not None:
        wkb, boxes = [], []
        for first in range(0, table.num_rows, _PROJECT_ROWS):
            geoms = shapely.from_wkb(table["geometry"].slice(first, _PROJECT_ROWS).to_numpy(zero_copy_only=False))
            geoms = shapely.transform(geoms, lambda xy: np.column_stack(transform.transform(xy[:, 0], xy[:, 1])))
            wkb.append(pa.array(shapely.to_wkb(geoms), pa.binary()))
            boxes.append(shapely.bounds(geoms))
        table = table.set_column(table.column_names.index("geometry"), "geometry", pa.chunked_array(wkb))
        box = np.concatenate(boxes)
    bbox = pa.StructArray.from_arrays([pa.array(box[:, k]) for k in range(4)], names=list(BBOX_FIELDS))
    return table.append_column("bbox", bbox), box


_TYPE_NAMES = {0: "Point", 1: "LineString", 3: "Polygon", 4: "MultiPoint", 5: "MultiLineString", 6: "MultiPolygon",
               7: "GeometryCollection"}


def _geo_metadata(crs: CRS, bounds: tuple[float, ...], types: set[int]) -> dict[str, Any]:
    """GeoParquet 1.1's file metadata: WKB geometry, its CRS, its extent and its bbox covering column."""
    return {"version": "1.1.0", "primary_column": "geometry", "columns": {"geometry": {
        "encoding": "WKB", "geometry_types": sorted({_TYPE_NAMES.get(t, "GeometryCollection") for t in types}),
        "crs": crs.to_json_dict(), "bbox": [float(b) for b in bounds],
        "covering": {"bbox": {name: ["bbox", name] for name in BBOX_FIELDS}}}}}


