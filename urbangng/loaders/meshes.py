"""Reading back a mesh that urbangng wrote: vertex (or node) and triangle layers."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

import numpy as np
import shapely
from numpy.typing import NDArray

from urbangng._errors import DataError, InputFileError
from urbangng.loaders.vector import read_layer
from urbangng.mesh import TriangleMesh

__all__ = ["layer_source", "read_mesh"]


def layer_source(path: str | PathLike[str], layer: str) -> tuple[Path, str | None]:
    """Where layer ``layer`` of an urbangng output lives: ``(file, layer name)``.

    A GeoPackage holds every layer; a GeoJSON output ``out.geojson`` is one file
    per layer, ``out_<layer>.geojson``, beside it.
    """
    from urbangng.export import _geojson_targets, driver_for

    path = Path(path)
    if driver_for(path) == "GPKG":
        return path, layer
    return _geojson_targets([layer], path)[layer], None


def read_mesh(
    path: str | PathLike[str], *, vertices: str = "vertices", triangles: str = "triangles"
) -> tuple[TriangleMesh, NDArray[np.bool_] | None]:
    """Rebuild a :class:`TriangleMesh` from layers written by urbangng.

    Parameters
    ----------
    path : path-like
        A GeoPackage, or the base name of GeoJSON outputs.
    vertices : str
        Point layer with ``vertex_id`` or ``node_id`` and ``weight``:
        ``vertices`` as ``urbangng mesh`` writes it, ``nodes`` for a
        simplification, ``mesh_vertices`` for the input mesh ``urbangng
        simplify --with-mesh`` keeps beside its result.
    triangles : str
        Polygon layer with vertex ids ``a``, ``b``, ``c``.

    Returns
    -------
    (TriangleMesh, ndarray or None)
        The mesh, and the triangles' ``inverted`` flags when the layer has them.
    """
    vpath, vlayer = layer_source(path, vertices)
    tpath, tlayer = layer_source(path, triangles)
    for file in {vpath, tpath}:
        if not file.exists():
            raise InputFileError(f"{str(file)!r} does not exist")
    points_gdf = _read(vpath, vlayer, vertices)
    tri_gdf = _read(tpath, tlayer, triangles)
    id_col = next((c for c in ("vertex_id", "node_id") if c in points_gdf.columns), None)
    missing = [c for c in ("a", "b", "c") if c not in tri_gdf.columns]
    if id_col is None or missing:
        raise DataError(
            f"{str(path)!r} is not an urbangng mesh: layer {vertices!r} needs a vertex_id or node_id column "
            f"and layer {triangles!r} columns a, b, c"
        )
    ids = points_gdf[id_col].to_numpy()
    order = np.argsort(ids, kind="stable")
    if not np.array_equal(ids[order], np.arange(len(ids))):
        raise DataError(f"the {id_col} values of layer {vertices!r} are not 0..{len(ids) - 1}")
    xy = shapely.get_coordinates(points_gdf.geometry.to_numpy()[order])
    if len(xy) != len(ids):
        raise DataError(f"layer {vertices!r} must hold one point per {id_col}")
    weights = None
    if "weight" in points_gdf.columns:
        w = points_gdf["weight"].to_numpy(dtype=np.float64)[order]
        weights = None if np.all(w == 1.0) else w  # 1 everywhere is how an unweighted mesh is written
    tri = tri_gdf[["a", "b", "c"]].to_numpy(dtype=np.int64)
    mesh = TriangleMesh(xy, tri, points_gdf.crs, weights)
    inverted = tri_gdf["inverted"].to_numpy(dtype=bool) if "inverted" in tri_gdf.columns else None
    return mesh, inverted


def _read(file: Path, layer: str | None, name: str):
    try:
        return read_layer(file, layer=layer)
    except DataError as exc:
        raise DataError(f"cannot read the {name!r} layer of {str(file)!r}: {exc}") from None
