"""The mesh stage: points and weights -> a Delaunay :class:`TriangleMesh`, clipped to the study area.

``triangles`` holds the mesh and its edge and area arithmetic, ``delaunay`` the
triangulation backends, ``layers`` makes a mesh from a layer
(:func:`urbangng.mesh_from`), ``barriers`` cuts the corridors a mesh must not
bridge, ``stored`` reads back a mesh urbangng wrote.
"""

from typing import TYPE_CHECKING

from urbangng._lazy import lazy_names

if TYPE_CHECKING:
    from urbangng.mesh.delaunay import (
        DELAUNAY_BACKENDS,
        available_delaunay_backends,
        delaunay_backend,
        delaunay_simplices,
        morton_order,
    )
    from urbangng.mesh.triangles import (
        TriangleMesh,
        boundary_edges,
        doubled_signed_areas,
        drop_degenerate,
        edge_uses,
        non_degenerate,
        unique_edges,
    )

__all__ = [
    "DELAUNAY_BACKENDS",
    "TriangleMesh",
    "available_delaunay_backends",
    "boundary_edges",
    "delaunay_backend",
    "delaunay_simplices",
    "doubled_signed_areas",
    "drop_degenerate",
    "edge_uses",
    "morton_order",
    "non_degenerate",
    "unique_edges",
]

#: Public name -> the module it lives in (the names of the module ``urbangng.mesh`` was before it became a folder).
_DELAUNAY = ("DELAUNAY_BACKENDS", "available_delaunay_backends", "delaunay_backend", "delaunay_simplices",
             "morton_order")
_LAZY = {name: "urbangng.mesh.delaunay" if name in _DELAUNAY else "urbangng.mesh.triangles" for name in __all__}

__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())
