"""Reading back a mesh that urbangng wrote: vertex (or node) and triangle layers."""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import NamedTuple

import numpy as np
import shapely
from numpy.typing import NDArray

from urbangng._errors import DataError, InputFileError, UrbanGNGError
from urbangng.loaders.vector import read_layer
from urbangng.mesh.triangles import TriangleMesh

__all__ = ["MeshLayers", "layer_source", "read_mesh", "read_simplification"]


class MeshLayers(NamedTuple):
    """A mesh read back by :func:`read_mesh`."""

    mesh: TriangleMesh
    #: The triangles' ``inverted`` flags, when the layer has them.
    inverted: NDArray[np.bool_] | None
    #: For a simplification's nodes: the number of original vertices they stand
    #: for (the sum of ``n_vertices``), else None.
    n_represented: int | None
    #: Vertices read from the ``outline_vertices`` layer: the mesh's last ones.
    n_outline: int = 0


def layer_source(path: str | PathLike[str], layer: str, *, driver: str | None = None) -> tuple[Path, str | None]:
    """Where layer ``layer`` of an urbangng output lives: ``(file, layer name)``.

    A GeoPackage holds every layer; a GeoJSON output ``out.geojson`` (or base
    name ``out`` with ``driver="geojson"``) is one file per layer,
    ``out_<layer>.geojson``, beside it, and so is a GeoParquet one
    (``out_<layer>.parquet``).
    """
    from urbangng.output.export import driver_for, layer_files

    path = Path(path)
    fmt = driver_for(path, driver)
    if fmt == "GPKG":
        return path, layer
    return layer_files([layer], path, fmt)[layer], None


def read_mesh(
    path: str | PathLike[str],
    *,
    vertices: str = "vertices",
    triangles: str = "triangles",
    driver: str | None = None,
    outline_vertices: str | None = None,
) -> MeshLayers:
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
    driver : {"gpkg", "geojson", "parquet"}, optional
        The format, when the suffix of ``path`` does not tell.
    outline_vertices : str, optional
        Point layer with ``vertex_id`` holding the mesh's vertices after the
        nodes (``outline_vertices`` of ``simplify --reconstruction
        constrained``); read when given, present, and the triangles name
        vertices beyond the nodes (so a layer an earlier run left is not).

    Returns
    -------
    MeshLayers
        The mesh, the triangles' ``inverted`` flags and the vertices the nodes
        stand for, where the layers have them.
    """
    vpath, vlayer = layer_source(path, vertices, driver=driver)
    tpath, tlayer = layer_source(path, triangles, driver=driver)
    for file in {vpath, tpath}:
        if not file.exists():
            raise InputFileError(f"{str(file)!r} does not exist")
    points_gdf = _read(vpath, vlayer, vertices)
    tri_gdf = _read(tpath, tlayer, triangles)
    id_col = next((c for c in ("vertex_id", "node_id") if c in points_gdf.columns), None)
    n_outline = 0
    # Only a mesh whose triangles name vertices beyond the nodes has outline vertices: a layer of that
    # name left in the file by an earlier constrained run (writing never drops other layers) is not read.
    if (outline_vertices is not None and id_col is not None and len(tri_gdf)
            and _max_id(tri_gdf) >= len(points_gdf)):
        points_gdf, n_outline = _with_outline(points_gdf, id_col, path, outline_vertices, driver)
    missing = [c for c in ("a", "b", "c") if c not in tri_gdf.columns]
    if id_col is None or missing:
        raise DataError(
            f"{str(path)!r} is not an urbangng mesh: layer {vertices!r} needs a vertex_id or node_id column "
            f"and layer {triangles!r} columns a, b, c"
        )
    try:
        ids = points_gdf[id_col].to_numpy(dtype=np.int64)
        tri = tri_gdf[["a", "b", "c"]].to_numpy(dtype=np.int64)
        w = points_gdf["weight"].to_numpy(dtype=np.float64) if "weight" in points_gdf.columns else None
        represented = (int(points_gdf["n_vertices"].fillna(0).to_numpy(dtype=np.int64).sum())
                       if "n_vertices" in points_gdf.columns else None)
        inverted = tri_gdf["inverted"].to_numpy(dtype=bool) if "inverted" in tri_gdf.columns else None
    except (TypeError, ValueError):
        raise DataError(
            f"{str(path)!r}: the id, a/b/c, weight or n_vertices columns of layers {vertices!r} and "
            f"{triangles!r} must be numbers without gaps; is this file an urbangng output?"
        ) from None
    order = np.argsort(ids, kind="stable")
    if not np.array_equal(ids[order], np.arange(len(ids))):
        raise DataError(f"the {id_col} values of layer {vertices!r} are not 0..{len(ids) - 1}")
    xy = shapely.get_coordinates(points_gdf.geometry.to_numpy()[order])
    if len(xy) != len(ids):
        raise DataError(f"layer {vertices!r} must hold one point per {id_col}")
    # 1 everywhere is how an unweighted mesh is written (a mesh weighted 1 everywhere reads as unweighted).
    weights = None if w is None or np.all(w == 1.0) else w[order]
    if points_gdf.crs is None:
        raise DataError(f"layer {vertices!r} of {str(path)!r} has no CRS; urbangng always writes one")
    mesh = TriangleMesh(xy, tri, points_gdf.crs, weights)
    return MeshLayers(mesh, inverted, represented, n_outline)


def _max_id(tri_gdf) -> int:
    try:
        return int(tri_gdf[["a", "b", "c"]].to_numpy(dtype=np.float64).max())
    except (KeyError, TypeError, ValueError):
        return -1  # the checks below name what is wrong with the columns


def _with_outline(points_gdf, id_col: str, path, layer: str, driver: str | None):
    """The vertex layer followed by the outline vertices (their ``vertex_id`` as ``id_col``), and how many."""
    import pandas as pd

    opath, olayer = layer_source(path, layer, driver=driver)
    if not opath.exists() or (olayer is not None and not _has_layer(opath, olayer)):
        return points_gdf, 0
    outline = _read(opath, olayer, layer)
    if "vertex_id" not in outline.columns:
        raise DataError(f"layer {layer!r} of {str(opath)!r} needs a vertex_id column; is this file an urbangng output?")
    outline = outline.rename(columns={"vertex_id": id_col})[[id_col, "geometry"]]
    outline["weight"] = 0.0  # an outline vertex stands for no original vertex
    if outline.crs != points_gdf.crs:
        raise DataError(f"layer {layer!r} is not in the CRS of the nodes; is this file an urbangng output?")
    return pd.concat([points_gdf, outline], ignore_index=True), len(outline)


def _read(file: Path, layer: str | None, name: str):
    try:
        return read_layer(file, layer=layer)
    except DataError as exc:
        raise DataError(f"cannot read the {name!r} layer of {str(file)!r}: {exc}") from None


def read_simplification(
    result: str | PathLike[str], *, original: str | PathLike[str] | None = None, driver: str | None = None
) -> tuple[TriangleMesh, TriangleMesh, NDArray[np.bool_] | None, int]:
    """A written simplification and the mesh it was simplified from: (original, simplified, inverted, nodes).

    ``inverted`` holds the triangles' fold flags (None when not written);
    ``nodes`` is the number of nodes, the simplified mesh's first vertices
    (the others are the outline vertices of ``--reconstruction constrained``).

    The original is the ``mesh_*`` layers of ``result`` (written by
    ``simplify --with-mesh``) unless ``original`` names a mesh that
    ``urbangng mesh`` wrote. A result whose nodes stand for another number of
    vertices than the original has (a result replaced beside the mesh of an
    earlier run) is refused.
    """
    result = Path(result)
    if original is None:
        source, layer = layer_source(result, "mesh_vertices", driver=driver)
        if not source.exists() or (layer is not None and not _has_layer(source, layer)):
            raise UrbanGNGError(f"{str(result)!r} holds no input mesh: pass the mesh with --original MESH (from "
                                "`urbangng mesh`), or write the result with `urbangng simplify --with-mesh`")
        mesh = read_mesh(result, vertices="mesh_vertices", triangles="mesh_triangles", driver=driver).mesh
    else:
        mesh = read_mesh(original).mesh
    simplified, inverted, represented, n_outline = read_mesh(result, vertices="nodes", triangles="triangles",
                                                             driver=driver, outline_vertices="outline_vertices")
    if represented is not None and represented != mesh.n_vertices:
        raise UrbanGNGError(f"the result's nodes stand for {represented:,} vertices but the input mesh has "
                            f"{mesh.n_vertices:,}: this is not the mesh it was simplified from; pass the right one "
                            "with --original, or rerun simplify with --with-mesh")
    return mesh, simplified, inverted, simplified.n_vertices - n_outline


def _has_layer(path: Path, layer: str) -> bool:
    import pyogrio

    try:
        return layer in {str(name) for name, _ in pyogrio.list_layers(path)}
    except Exception:  # not a readable GeoPackage: read_mesh reports that precisely
        return True
