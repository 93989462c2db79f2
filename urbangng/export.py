"""Writing layers to GeoPackage and GeoJSON, safely.

Rules every writer in urbangng follows:

* a file is first written under a temporary name in the same folder and then
  renamed over the target, so a failure never leaves a half-written output;
* writing layers into an existing GeoPackage keeps its other layers (the file is
  copied, the layers are added to the copy, the copy replaces the original);
* every layer carries a default QGIS style (:mod:`urbangng.styles`): in the
  GeoPackage's ``layer_styles`` table, or as a ``.qml`` file beside a GeoJSON;
* an existing file (GeoJSON) or layer (GeoPackage) is never replaced unless
  ``overwrite=True``; an existing file that is not a GeoPackage, or one that
  another program has open (a ``-wal``/``-journal`` file beside it), is never
  touched.
"""

from __future__ import annotations

import logging
import os
from abc import ABC, abstractmethod
import shutil
import uuid
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING

import pyogrio
from pyogrio.errors import DataSourceError

from urbangng._errors import OutputExistsError, ParameterError, UrbanGNGError

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["write_layers", "check_writable", "driver_for", "LayeredResult"]

log = logging.getLogger(__name__)

_DRIVERS = {".gpkg": "GPKG", ".geojson": "GeoJSON", ".json": "GeoJSON"}


class LayeredResult(ABC):
    """What every urbangng result offers once it has :meth:`to_gdfs`: files and a web map of its layers."""

    @abstractmethod
    def to_gdfs(self) -> dict[str, "gpd.GeoDataFrame"]:
        """The result's layers, name -> GeoDataFrame, in drawing order."""

    def to_file(self, path: str | PathLike[str], *, driver: str | None = None, overwrite: bool = False) -> list[str]:
        """Write the layers of :meth:`to_gdfs` (see :func:`write_layers`, styles included); the paths written."""
        return write_layers(self.to_gdfs(), path, driver=driver, overwrite=overwrite)

    def explore(self, **kwargs):
        """An interactive web map of the layers (:func:`urbangng.plot.explore`; needs ``urbangng[maps]``)."""
        from urbangng.plot import explore

        return explore(self.to_gdfs(), **kwargs)


def driver_for(path: str | PathLike[str], driver: str | None = None) -> str:
    """The OGR driver for ``path``: ``"GPKG"`` or ``"GeoJSON"``, from ``driver`` or the suffix."""
    if driver is not None:
        names = {"gpkg": "GPKG", "geojson": "GeoJSON"}
        if driver.lower() not in names:
            raise ParameterError(f"driver must be 'GPKG' or 'GeoJSON', got {driver!r}")
        return names[driver.lower()]
    suffix = Path(path).suffix.lower()
    if suffix not in _DRIVERS:
        raise ParameterError(
            f"cannot tell the format of {str(path)!r} from its suffix {suffix!r}: "
            "use .gpkg (GeoPackage) or .geojson, or name the format"
        )
    return _DRIVERS[suffix]


def write_layers(
    layers: Mapping[str, "gpd.GeoDataFrame"],
    path: str | PathLike[str],
    *,
    driver: str | None = None,
    overwrite: bool = False,
) -> list[str]:
    """Write named layers to one GeoPackage, or to one GeoJSON file per layer.

    Parameters
    ----------
    layers : mapping of str to GeoDataFrame
        Layer name -> layer.
    path : path-like
        A ``.gpkg`` file; or, for GeoJSON, the base name: layer ``nodes`` of
        ``out.geojson`` is written to ``out_nodes.geojson`` beside it.
    driver : {"GPKG", "GeoJSON"}, optional
        Format; by default from the suffix of ``path``.
    overwrite : bool, default False
        Replace layers (GeoPackage) or files (GeoJSON) that exist already. Other
        layers of an existing GeoPackage are always kept.

    Returns
    -------
    list of str
        The files written.

    Raises
    ------
    OutputExistsError
        A target layer or file exists and ``overwrite`` is False, or the target
        exists and is not a GeoPackage. Nothing is written.
    """
    if not layers:
        raise ParameterError("no layers to write")
    path = Path(path)
    fmt = check_writable(list(layers), path, driver=driver, overwrite=overwrite)
    if fmt == "GPKG":
        return [_write_geopackage(layers, path)]
    return _write_geojson(layers, path)


def check_writable(
    layer_names: list[str], path: str | PathLike[str], *, driver: str | None = None, overwrite: bool = False
) -> str:
    """Raise unless :func:`write_layers` could write ``layer_names`` to ``path``.

    Call it before long work, so a bad output path fails at once. Returns the
    driver (``"GPKG"`` or ``"GeoJSON"``).
    """
    path = Path(path)
    fmt = driver_for(path, driver)
    if not path.parent.is_dir():
        raise ParameterError(f"the output folder {str(path.parent)!r} does not exist; create it first")
    if fmt == "GPKG":
        if path.is_dir():
            raise OutputExistsError(f"{str(path)!r} is a folder; give a .gpkg file path")
        if path.exists():
            _check_existing_geopackage(path, layer_names, overwrite)
    else:
        targets = _geojson_targets(layer_names, path).values()
        existing = [str(f) for t in targets for f in (t, t.with_suffix(".qml")) if f.exists()]  # data or style
        if existing and not overwrite:
            raise OutputExistsError(
                f"output file(s) exist already: {', '.join(existing)}; "
                "pass overwrite=True (--overwrite) to replace them"
            )
    return fmt


def _check_existing_geopackage(path: Path, layer_names: list[str], overwrite: bool) -> None:
    try:
        existing = [str(name) for name, _ in pyogrio.list_layers(path)]
        driver = pyogrio.read_info(path, layer=existing[0])["driver"] if existing else None
    except (DataSourceError, OSError, IndexError):
        driver = None
    if driver != "GPKG":
        raise OutputExistsError(f"{str(path)!r} exists and is not a GeoPackage; choose another output path")
    for suffix in ("-wal", "-journal"):
        if Path(f"{path}{suffix}").exists():
            raise OutputExistsError(
                f"{str(path)!r} is open in another program (its {suffix} file exists); "
                "close it there (e.g. in QGIS) and try again"
            )
    # GeoPackage layer names are case-insensitive: 'Nodes' and 'nodes' clash.
    wanted = {name.casefold() for name in layer_names}
    clash = sorted(name for name in existing if name.casefold() in wanted)
    if clash and not overwrite:
        raise OutputExistsError(
            f"{str(path)!r} already has layer(s) {', '.join(clash)}; "
            "pass overwrite=True (--overwrite) to replace them (other layers are kept)"
        )


def _geojson_targets(layer_names: list[str], path: Path) -> dict[str, Path]:
    stem = path.stem if path.suffix.lower() in (".geojson", ".json") else path.name
    return {name: path.with_name(f"{stem}_{name}.geojson") for name in layer_names}


def _temporary_sibling(path: Path) -> Path:
    return path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{path.suffix}")


def _write_geopackage(layers: Mapping[str, "gpd.GeoDataFrame"], path: Path) -> str:
    tmp = _temporary_sibling(path)
    try:
        if path.exists():
            shutil.copy2(path, tmp)
        for name, gdf in layers.items():
            # OVERWRITE also replaces a layer whose name differs only in case.
            pyogrio.write_dataframe(gdf, tmp, layer=name, driver="GPKG", layer_options={"OVERWRITE": "YES"})
        _write_styles(tmp, layers)
        os.replace(tmp, path)
    except BaseException as exc:  # leave no temporary file behind, whatever happened
        tmp.unlink(missing_ok=True)
        if isinstance(exc, (UrbanGNGError, KeyboardInterrupt)):
            raise
        raise UrbanGNGError(f"could not write {str(path)!r}: {exc}") from exc
    log.info("wrote layers %s to %s", ", ".join(layers), path)
    return str(path)


#: Columns of the ``layer_styles`` table, as QGIS creates and reads it.
_STYLE_COLUMNS = ("f_table_catalog", "f_table_schema", "f_table_name", "f_geometry_column", "styleName",
                  "styleQML", "styleSLD", "useAsDefault", "description", "owner", "ui", "update_time")


def _write_styles(gpkg: Path, layers: Mapping[str, "gpd.GeoDataFrame"]) -> None:
    """Each layer's default QGIS style into ``layer_styles``, keeping the styles of the other layers."""
    import pandas as pd

    from urbangng.styles import qml

    rows = []
    for name, gdf in layers.items():
        style = qml(name, gdf)
        if style is not None:
            rows.append({"f_table_catalog": "", "f_table_schema": "", "f_table_name": name,
                         "f_geometry_column": pyogrio.read_info(gpkg, layer=name)["geometry_name"] or "geom",
                         "styleName": name, "styleQML": style, "styleSLD": "", "useAsDefault": True,
                         "description": "urbangng default style", "owner": "", "ui": "",
                         "update_time": pd.Timestamp.now("UTC").floor("s")})
    if not rows:
        return
    table = pd.DataFrame(rows, columns=list(_STYLE_COLUMNS))
    if "layer_styles" in {str(n) for n, _ in pyogrio.list_layers(gpkg)}:
        kept = pyogrio.read_dataframe(gpkg, layer="layer_styles")
        mine = {name.casefold() for name in layers}
        kept = kept[~kept["f_table_name"].astype(str).str.casefold().isin(mine)]
        kept = kept.assign(update_time=pd.to_datetime(kept.get("update_time"), errors="coerce", utc=True))
        table = pd.concat([kept[[c for c in _STYLE_COLUMNS if c in kept.columns]], table], ignore_index=True)
    pyogrio.write_dataframe(table, gpkg, layer="layer_styles", driver="GPKG", layer_options={"OVERWRITE": "YES"})


def _write_geojson(layers: Mapping[str, "gpd.GeoDataFrame"], path: Path) -> list[str]:
    from urbangng.styles import qml

    targets = _geojson_targets(list(layers), path)
    temps: dict[Path, Path] = {}
    try:
        for name, gdf in layers.items():
            temps[targets[name]] = tmp = _temporary_sibling(targets[name])
            pyogrio.write_dataframe(gdf, tmp, driver="GeoJSON")
            style = qml(name, gdf)
            sidecar = targets[name].with_suffix(".qml")
            if style is not None:  # QGIS loads <name>.qml beside <name>.geojson as its default style
                temps[sidecar] = _temporary_sibling(sidecar)
                temps[sidecar].write_text(style, encoding="utf-8")
            else:
                sidecar.unlink(missing_ok=True)  # an old style would not fit the new data
        for target, tmp in temps.items():
            os.replace(tmp, target)
    except BaseException as exc:
        for tmp in temps.values():
            tmp.unlink(missing_ok=True)
        if isinstance(exc, (UrbanGNGError, KeyboardInterrupt)):
            raise
        raise UrbanGNGError(f"could not write GeoJSON beside {str(path)!r}: {exc}") from exc
    log.info("wrote %s", ", ".join(str(t) for t in targets.values()))
    return [str(t) for t in targets.values()]
