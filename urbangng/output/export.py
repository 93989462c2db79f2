"""Writing layers to GeoPackage and GeoJSON without ever losing what is there.

Rules every writer in urbangng follows (``docs/reliability.md`` lists each
guarantee with the test that checks it):

* the output path is checked before any work (:func:`check_writable`): folder,
  name length, what is there now, the layers it has;
* a GeoPackage is written as a database client (:mod:`urbangng.output.geopackage`):
  GDAL writes the new layers into a private temporary GeoPackage, and one
  SQLite transaction on the target adds them. Its other layers, the edits
  other programs commit to it and their open connections are untouched;
  concurrent writers are serialised by SQLite's lock, waited for up to
  ``lock_timeout`` seconds;
* a new file (a GeoPackage that did not exist, each GeoJSON file and its
  ``.qml``) is written under a temporary name in the same folder and renamed
  into place, all files of one call together or none;
* every layer carries a default QGIS style (:mod:`urbangng.output.styles`): in the
  GeoPackage's ``layer_styles`` table, or as a ``.qml`` file beside a GeoJSON;
* an existing file (GeoJSON) or layer (GeoPackage) is never replaced unless
  ``overwrite=True``; an existing file that is not a GeoPackage is never
  touched.
"""

from __future__ import annotations

import contextlib
import logging
import os
import warnings
from collections.abc import Callable, Iterator, Mapping
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import pyogrio

from urbangng._errors import OutputExistsError, ParameterError, UrbanGNGError, require_extra
from urbangng._support.safefiles import (
    NO_HARD_LINKS,
    as_write_error,
    check_output_path,
    fsync_file,
    fsync_folder,
    remove_quietly,
    replace_together,
    replacing,
    temporary_sibling,
    write_reason,
)
from urbangng._support.signals import signals_as_exceptions
from urbangng.output import geopackage

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["write_layers", "check_writable", "driver_for", "geojson_files", "layer_files"]

log = logging.getLogger(__name__)

_DRIVERS = {".gpkg": "GPKG", ".geojson": "GeoJSON", ".json": "GeoJSON", ".parquet": "Parquet"}
#: The suffix of each file of a format written one file per layer.
_LAYER_SUFFIX = {"GeoJSON": ".geojson", "Parquet": ".parquet"}


#: The GeoPackage version urbangng creates files in. GDAL 3.6 (QGIS 3.22 to 3.28 as packaged, e.g. Debian 12)
#: reads 1.4, GDAL's default since 3.7, as "only partially supported", with a warning; 1.3 it reads cleanly.
GPKG_VERSION = "1.3"

def driver_for(path: str | PathLike[str], driver: str | None = None) -> str:
    """The format of ``path``, ``"GPKG"``, ``"GeoJSON"`` or ``"Parquet"`` (GeoParquet): ``driver``, or the suffix."""
    if driver is not None:
        names = {"gpkg": "GPKG", "geojson": "GeoJSON", "parquet": "Parquet"}
        if driver.lower() not in names:
            raise ParameterError(f"driver must be 'GPKG', 'GeoJSON' or 'Parquet', got {driver!r}")
        implied = _DRIVERS.get(Path(path).suffix.lower())
        if implied is not None and implied != names[driver.lower()]:
            raise ParameterError(
                f"{str(path)!r} is named like a {implied} file but the format asked is {names[driver.lower()]}: "
                f"give the output the suffix of its format, or leave the format out"
            )
        return names[driver.lower()]
    suffix = Path(path).suffix.lower()
    if suffix not in _DRIVERS:
        raise ParameterError(
            f"cannot tell the format of {str(path)!r} from its suffix {suffix!r}: "
            "use .gpkg (GeoPackage), .geojson or .parquet (GeoParquet), or name the format"
        )
    return _DRIVERS[suffix]


def write_layers(
    layers: Mapping[str, gpd.GeoDataFrame],
    path: str | PathLike[str],
    *,
    driver: str | None = None,
    overwrite: bool = False,
    lock_timeout: float | None = None,
    sidecars: Mapping[str | PathLike[str], str] | None = None,
    study: str | None = None,
    sidecar_check: Callable[[], None] | None = None,
) -> list[str]:
    """Write named layers to one GeoPackage, or to one GeoJSON or GeoParquet file per layer.

    Parameters
    ----------
    layers : mapping of str to GeoDataFrame
        Layer name -> layer.
    path : path-like
        A ``.gpkg`` file; or, for GeoJSON and GeoParquet, the base name:
        layer ``nodes`` of ``out.geojson`` is written to ``out_nodes.geojson``
        beside it (of ``out.parquet``, to ``out_nodes.parquet``: GeoParquet
        1.1 with its bbox covering column, which needs pyarrow, the
        ``parquet`` extra). Each file has its QGIS style beside it (``.qml``).
    driver : {"GPKG", "GeoJSON", "Parquet"}, optional
        Format; by default from the suffix of ``path``.
    overwrite : bool, default False
        Replace layers that urbangng wrote before (GeoPackage) or files
        (GeoJSON) that exist already. A GeoPackage's other layers are always
        kept, and a layer urbangng did not write is never replaced.
    lock_timeout : float, optional
        Seconds to wait while another program holds the GeoPackage locked
        (default: ``URBANGNG_LOCK_TIMEOUT`` or 30).
    sidecars : mapping of path to str, optional
        Text files to write together with the layers, all or nothing (the
        case-study runner's report and resolved case). Replaced when they
        exist, unless ``sidecar_check`` refuses.
    study : str, optional
        GeoPackage: the case study these layers belong to. The layers an
        earlier write of the same study made and this one does not are
        dropped with ``overwrite``, in the same transaction.
    sidecar_check : callable, optional
        Called once the write is sure to go ahead, just before the sidecars
        are put in place: under the GeoPackage's write lock, so that no other
        urbangng write can change them between the check and the commit. An
        exception it raises (an :class:`OutputExistsError`: a report that
        appeared meanwhile, or another study's) leaves every file as it was.

    Returns
    -------
    list of str
        The layer files written (not the sidecars).

    Raises
    ------
    OutputExistsError
        A target layer or file exists and ``overwrite`` is False, a layer of
        that name was not written by urbangng, or the target exists and is not
        a GeoPackage. Nothing is written.
    OutputBusyError
        Another program held the GeoPackage locked for ``lock_timeout`` seconds.
        Nothing is written.
    """
    import geopandas as gpd

    if not layers:
        raise ParameterError("no layers to write")
    for name, gdf in layers.items():
        if not isinstance(gdf, gpd.GeoDataFrame):
            raise ParameterError(f"layer {name!r} must be a GeoDataFrame, got {type(gdf).__name__}; build one with "
                                 "geopandas.GeoDataFrame(df, geometry=..., crs=...)")
    path = Path(path)
    geopackage.lock_timeout(lock_timeout)  # a bad value fails now, not when a lock is met
    with signals_as_exceptions():  # SIGTERM and SIGHUP clean up the temporary files, as Ctrl-C does
        # The layers of an existing GeoPackage are checked once, inside the write's own transaction.
        fmt = _check_paths(list(layers), path, driver=driver, overwrite=overwrite)
        texts = {Path(p): text for p, text in (sidecars or {}).items()}
        for p in texts:
            check_output_path(p, what="sidecar")
        if fmt == "GPKG":
            return [_write_geopackage(layers, path, overwrite=overwrite, timeout=lock_timeout, texts=texts,
                                      study=study, check=sidecar_check)]
        return _write_files(layers, path, texts, fmt, check=sidecar_check)


def check_writable(
    layer_names: list[str],
    path: str | PathLike[str],
    *,
    driver: str | None = None,
    overwrite: bool = False,
    lock_timeout: float | None = None,
    study: str | None = None,
) -> str:
    """Raise unless :func:`write_layers` could write ``layer_names`` to ``path``.

    Call it before long work, so a bad output path fails at once: a missing or
    read-only folder, a name too long for the file system, a folder or FIFO at
    the path, a file that is not a GeoPackage, layers that exist or that
    urbangng did not write. Nothing at the path is changed. Returns the driver
    (``"GPKG"``, ``"GeoJSON"`` or ``"Parquet"``).
    """
    path = Path(path)
    fmt = _check_paths(layer_names, path, driver=driver, overwrite=overwrite)
    if fmt == "GPKG" and path.exists():
        refused = geopackage.refusal(path, geopackage.inventory(path, timeout=lock_timeout), layer_names,
                                     overwrite=overwrite, study=study)
        if refused is not None:
            raise refused
    return fmt


def _check_paths(layer_names: list[str], path: Path, *, driver: str | None, overwrite: bool) -> str:
    """:func:`check_writable` but for a GeoPackage's layers, which the write itself checks in its transaction."""
    fmt = driver_for(path, driver)
    if fmt == "GPKG":
        geopackage.check_layer_names(layer_names)
        check_output_path(path, reserve=len("-journal"))
        if path.exists() and not geopackage.is_geopackage(path):
            raise OutputExistsError(f"{str(path)!r} exists and is not a GeoPackage; choose another output path")
    else:
        if fmt == "Parquet":
            require_extra("pyarrow.parquet", "a GeoParquet output", "parquet", "pyarrow")
        targets = layer_files(layer_names, path, fmt).values()
        for target in targets:
            check_output_path(target)
            check_output_path(target.with_suffix(".qml"))
        existing = [str(f) for t in targets for f in (t, t.with_suffix(".qml")) if f.exists()]  # data or style
        if existing and not overwrite:
            raise OutputExistsError(
                f"output file(s) exist already: {', '.join(existing)}; "
                "pass overwrite=True (--overwrite) to replace them"
            )
    return fmt


def geojson_files(layer_names: list[str], path: str | PathLike[str]) -> dict[str, Path]:
    """The file of each layer of a GeoJSON output: one per layer, ``out_<layer>.geojson`` beside ``path``.

    ``path`` is ``out.geojson`` (or ``out.json``) or the base name ``out``.
    :func:`write_layers` writes there, and :func:`urbangng.mesh.stored.read_mesh`
    reads back from there.

    Examples
    --------
    >>> from urbangng.output.export import geojson_files
    >>> geojson_files(["nodes"], "results/out.geojson")["nodes"].as_posix()
    'results/out_nodes.geojson'
    """
    return layer_files(layer_names, path, "GeoJSON")


def layer_files(layer_names: list[str], path: str | PathLike[str], fmt: str) -> dict[str, Path]:
    """The file of each layer of a GeoJSON or GeoParquet output, ``out_<layer>.<suffix>`` beside ``path``.

    ``path`` is ``out.geojson`` / ``out.json`` / ``out.parquet`` or the base name ``out``.

    Examples
    --------
    >>> from urbangng.output.export import layer_files
    >>> layer_files(["nodes"], "results/out.parquet", "Parquet")["nodes"].as_posix()
    'results/out_nodes.parquet'
    """
    path = Path(path)
    suffix = _LAYER_SUFFIX[fmt]
    own = (".geojson", ".json") if fmt == "GeoJSON" else (suffix,)
    stem = path.stem if path.suffix.lower() in own else path.name
    return {name: path.with_name(f"{stem}_{name}{suffix}") for name in layer_names}


def _write_quietly(gdf: gpd.GeoDataFrame, path: Path, **kwargs) -> None:
    """pyogrio.write_dataframe with GDAL's warnings logged at DEBUG instead of printed."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pyogrio.write_dataframe(gdf, path, **kwargs)
    for w in caught:
        log.debug("GDAL: %s", w.message)


def _temporary_texts(texts: Mapping[Path, str]) -> list[tuple[Path, Path]]:
    """Each text written in full under a temporary name beside its target: the (temporary, target) pairs."""
    moves = []
    try:
        for target, text in texts.items():
            tmp = temporary_sibling(target)
            moves.append((tmp, target))
            tmp.write_text(text, encoding="utf-8")
    except BaseException:
        remove_quietly(*(tmp for tmp, _ in moves))
        raise
    return moves


@contextlib.contextmanager
def _checked(side: list[tuple[Path, Path]], check: Callable[[], None] | None) -> Iterator[None]:
    """The sidecars checked (``check``), then renamed into place around the block (:func:`replacing`)."""
    if check is not None and side:
        check()
    with replacing(side):
        yield


def _write_geopackage(layers: Mapping[str, gpd.GeoDataFrame], path: Path, *, overwrite: bool,
                      timeout: float | None, texts: Mapping[Path, str], study: str | None,
                      check: Callable[[], None] | None = None) -> str:
    tmp = temporary_sibling(path, ".gpkg")
    side: list[tuple[Path, Path]] = []
    try:
        for i, (name, gdf) in enumerate(layers.items()):
            # The file is made as GeoPackage GPKG_VERSION, which every QGIS in use reads without a warning.
            _write_quietly(gdf, tmp, layer=name, driver="GPKG",
                           dataset_options={"VERSION": GPKG_VERSION} if i == 0 else None)
        _write_styles(tmp, layers)
        geopackage.record_owner(tmp, list(layers), study)
        fsync_file(tmp)
        side = _temporary_texts(texts)  # before any lock is taken: nothing slow happens while one is held
        if not _create_new(tmp, path, side, check):
            # Under the write lock, the sidecars are checked again: another run may have put its own there.
            geopackage.merge_layers(path, tmp, list(layers), overwrite=overwrite, timeout=timeout, study=study,
                                    with_commit=lambda: _checked(side, check))
    except BaseException as exc:
        if isinstance(exc, (UrbanGNGError, KeyboardInterrupt, SystemExit)):
            raise
        raise as_write_error(exc, path, _size(tmp)) from exc
    finally:  # leave no temporary file behind, whatever happened
        remove_quietly(tmp, *(f"{tmp}{s}" for s in ("-journal", "-wal", "-shm")), *(t for t, _ in side))
    log.info("wrote layers %s to %s", ", ".join(layers), path)
    return str(path)


def _size(path: Path) -> int:
    """A file's size in bytes, 0 when it is not there."""
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _create_new(tmp: Path, path: Path, side: list[tuple[Path, Path]], check: Callable[[], None] | None = None
                ) -> bool:
    """Put the finished GeoPackage ``tmp`` at ``path`` if nothing is there; False if something is.

    ``os.link`` creates the name only if it is free, in one step, so a file
    another writer created meanwhile is never replaced: then the layers are
    merged into it instead (and the sidecars checked again under its lock).
    The sidecars are checked, then renamed with it, all or nothing.
    """
    if os.path.lexists(path):
        return False
    try:
        with _checked(side, check):
            try:
                os.link(tmp, path)
            except FileExistsError:
                raise
            except OSError as exc:
                if exc.errno not in NO_HARD_LINKS:
                    raise
                _claim_and_fill(tmp, path)
            fsync_folder(path.parent)
    except FileExistsError:
        return False
    return True


def _claim_and_fill(tmp: Path, path: Path) -> None:
    """On a file system without hard links: claim the name with an empty file, then rename the GeoPackage over it.

    Meanwhile another writer sees an empty file, which it refuses as "not a
    GeoPackage" rather than writing into it.
    """
    os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
    try:
        os.replace(tmp, path)
    except BaseException:
        remove_quietly(path)
        raise


#: Columns of the ``layer_styles`` table, as QGIS creates and reads it.
_STYLE_COLUMNS = ("f_table_catalog", "f_table_schema", "f_table_name", "f_geometry_column", "styleName",
                  "styleQML", "styleSLD", "useAsDefault", "description", "owner", "ui", "update_time")


def _write_styles(gpkg: Path, layers: Mapping[str, gpd.GeoDataFrame]) -> None:
    """Each layer's default QGIS style into the ``layer_styles`` table of the fresh GeoPackage ``gpkg``."""
    import pandas as pd

    from urbangng.output.styles import qml

    rows = []
    for name, gdf in layers.items():
        style = qml(name, gdf)
        if style is not None:
            rows.append({"f_table_catalog": "", "f_table_schema": "", "f_table_name": name,
                         "f_geometry_column": pyogrio.read_info(gpkg, layer=name)["geometry_name"] or "geom",
                         "styleName": name, "styleQML": style, "styleSLD": "", "useAsDefault": True,
                         "description": "urbangng default style", "owner": "", "ui": "",
                         "update_time": pd.Timestamp.now("UTC").floor("s")})
    if rows:
        _write_quietly(pd.DataFrame(rows, columns=list(_STYLE_COLUMNS)), gpkg, layer="layer_styles", driver="GPKG")


def _write_parquet(gdf: gpd.GeoDataFrame, path: Path) -> None:
    """One layer as GeoParquet 1.1, with its bbox covering column (geopandas through pyarrow, checked before)."""
    gdf.to_parquet(path, index=False, schema_version="1.1.0", write_covering_bbox=True)


def _write_files(layers: Mapping[str, gpd.GeoDataFrame], path: Path, texts: Mapping[Path, str], fmt: str,
                 check: Callable[[], None] | None = None) -> list[str]:
    """One file per layer (GeoJSON or GeoParquet), each with its style beside it, all or nothing."""
    from urbangng.output.styles import qml

    targets = layer_files(list(layers), path, fmt)
    moves: list[tuple[Path, Path]] = []
    stale: list[Path] = []
    try:
        for name, gdf in layers.items():
            tmp = temporary_sibling(targets[name])
            moves.append((tmp, targets[name]))
            if fmt == "Parquet":
                _write_parquet(gdf, tmp)
            else:  # the layer's name inside the file is the file's own, not the temporary one: same bytes
                _write_quietly(gdf, tmp, driver="GeoJSON", layer=targets[name].stem)
            style = qml(name, gdf)
            sidecar = targets[name].with_suffix(".qml")
            if style is not None:  # QGIS loads <name>.qml beside <name>.geojson (.parquet) as its default style
                moves.append((temporary_sibling(sidecar), sidecar))
                moves[-1][0].write_text(style, encoding="utf-8")
            elif sidecar.exists():
                stale.append(sidecar)  # an old style would not fit the new data
        moves += _temporary_texts(texts)
        if check is not None and texts:
            check()
        replace_together(moves)
        remove_quietly(*stale)
    except BaseException as exc:
        if isinstance(exc, (UrbanGNGError, KeyboardInterrupt, SystemExit)):
            raise
        raise UrbanGNGError(f"could not write {fmt} beside {str(path)!r}: {write_reason(exc, path.parent)}; "
                            "nothing was changed") from exc
    finally:
        remove_quietly(*(tmp for tmp, _ in moves))
    log.info("wrote %s", ", ".join(str(t) for t in targets.values()))
    return [str(t) for t in targets.values()]
