"""The Delaunay backends (qhull, and the optional CDT and Triangle) and the Morton order they are fed in."""

from __future__ import annotations

import importlib
import logging

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import Delaunay

from urbangng._errors import ParameterError
from urbangng._support.validation import check_choice

log = logging.getLogger(__name__)

__all__ = [
    "DELAUNAY_BACKENDS",
    "available_delaunay_backends",
    "delaunay_backend",
    "delaunay_simplices",
    "morton_order",
]


#: The Delaunay backends of :func:`delaunay_simplices`, "auto" first
#: (docs/mesh_backends.md compares them).
DELAUNAY_BACKENDS = ("auto", "qhull", "cdt", "triangle")


#: The optional backends: the module each needs and the extra that installs it.
_OPTIONAL_BACKENDS = {"cdt": ("pythoncdt", "fast"), "triangle": ("triangle", "triangle")}


#: Bits per axis of :func:`morton_order`: 65,536 cells a side, 15 cm in a 10 km
#: city, finer than any spacing that matters for memory locality, and the
#: interleaved code fits a uint32 (a cheaper sort than uint64).
_MORTON_BITS = 16


def delaunay_backend(backend: str = "auto") -> str:
    """The backend that ``delaunay_simplices(points, backend=backend)`` runs.

    ``"auto"`` is the fastest licence-clean backend installed: ``"cdt"`` when
    pythoncdt is there (``pip install 'urbangng[fast]'``), else ``"qhull"``.
    It never picks ``"triangle"``: Shewchuk's Triangle is free for
    non-commercial use only, and a package installed for another reason
    must not bring its terms into a user's results unasked. Triangle runs
    only when asked for by name.

    Parameters
    ----------
    backend : {"auto", "qhull", "cdt", "triangle"}, default "auto"
        ``"qhull"``: scipy's qhull, always there (BSD-style licence).
        ``"cdt"``: the CDT library through pythoncdt (MPL-2.0), 5.6 times
        faster than qhull on a million clustered points. ``"triangle"``:
        Shewchuk's Triangle through the ``triangle`` package, 10.6 times
        faster, for non-commercial use only.

    Returns
    -------
    str
        ``"qhull"``, ``"cdt"`` or ``"triangle"``.

    Raises
    ------
    ParameterError
        ``backend`` is not one of the choices, or is an optional backend
        that is not installed (the message names the extra to install).

    Examples
    --------
    >>> from urbangng.mesh.delaunay import delaunay_backend
    >>> delaunay_backend("qhull")
    'qhull'
    >>> delaunay_backend("auto") in ("cdt", "qhull")
    True
    """
    check_choice("backend", backend, DELAUNAY_BACKENDS)
    if backend == "auto":
        return "cdt" if _installed("cdt") else "qhull"
    if backend in _OPTIONAL_BACKENDS and not _installed(backend):
        module, extra = _OPTIONAL_BACKENDS[backend]
        hint = " (Triangle is free for non-commercial use only)" if backend == "triangle" else ""
        raise ParameterError(
            f"backend={backend!r} needs {module}: pip install 'urbangng[{extra}]'{hint}, "
            "or use backend='auto'"
        )
    return backend


def available_delaunay_backends() -> tuple[str, ...]:
    """The backends of :func:`delaunay_simplices` installed here, ``"qhull"`` first (never ``"auto"``)."""
    return ("qhull",) + tuple(name for name in _OPTIONAL_BACKENDS if _installed(name))


def _installed(backend: str) -> bool:
    try:
        importlib.import_module(_OPTIONAL_BACKENDS[backend][0])
    except ImportError:
        return False
    return True


def delaunay_simplices(points: NDArray[np.float64], *, backend: str = "auto") -> NDArray[np.int64]:
    """Delaunay triangles (vertex indices) of distinct points.

    The points are centred on the origin first. qhull lifts each point to
    x² + y²; at projected coordinates (10^5..10^6 m) that squares away about
    eight of the sixteen digits, and near-degenerate spots then come out as
    overlapping slivers and points left out ("coplanar"). Measured on a
    synthetic city of a million points: 45 folded edges and 789 points left out
    uncentred, none centred, and a third faster. The other backends take the
    centred points too.

    qhull gets the points in Morton (Z-curve) order and its triangles are
    mapped back to the caller's indices: neighbours in the plane are then
    neighbours in memory, which took 13% off qhull's CPU time on a million
    clustered points and made no difference at 200,000
    (benchmarks/bench_mesh.py, docs/mesh_backends.md).

    What is guaranteed across input orders and backends: for points in
    general position (no four on one circle, not all on one line) the
    Delaunay triangulation is unique, so every order and every backend gives
    the same set of triangles, in some order and orientation. Where four or
    more points are cocircular (a regular grid) it is not unique: the same
    vertices and the same covered region, with as many triangles, but a
    cocircular group may be split along other diagonals. Pass the same
    ``backend`` by name for results that are the same bit for bit on any
    machine.

    Parameters
    ----------
    points : ndarray of shape (N, 2)
        Distinct, finite points (:meth:`TriangleMesh.from_points` merges
        coincident ones first). A point given twice is used once.
    backend : {"auto", "qhull", "cdt", "triangle"}, default "auto"
        Which Delaunay code runs (:func:`delaunay_backend`). ``"auto"`` is
        the fastest licence-clean one installed, never Triangle.

    Returns
    -------
    ndarray of shape (L, 3)
        Vertex indices of each triangle, in no particular order or
        orientation.

    Raises
    ------
    scipy.spatial.QhullError
        When the points span no area (fewer than three, or all on a line),
        whatever the backend: where an optional backend finds no triangle or
        refuses its input (pythoncdt refuses a point given twice), qhull
        takes over and answers as it always did.
    ParameterError
        An unknown ``backend``, or an optional one that is not installed.

    Examples
    --------
    >>> import numpy as np
    >>> from urbangng.mesh.delaunay import delaunay_simplices
    >>> square = np.array([[0.0, 0], [10, 0], [10, 10], [0, 10], [5, 4]])
    >>> len(delaunay_simplices(square, backend="qhull"))
    4
    """
    backend = delaunay_backend(backend)
    centred = np.ascontiguousarray(points - (points.min(axis=0) + points.max(axis=0)) / 2, dtype=np.float64)
    if backend != "qhull" and len(centred) >= 3:
        tri = _OPTIONAL_TRIANGULATORS[backend](centred)
        if tri is not None and len(tri):
            return tri
        log.debug("backend %r found no triangle for %d points: qhull takes over", backend, len(centred))
    order = morton_order(centred)
    return order[Delaunay(centred[order]).simplices]


def _cdt_simplices(centred: NDArray[np.float64]) -> NDArray[np.int64] | None:
    """CDT's Delaunay triangles, or None where it refuses the points (a point given twice)."""
    import pythoncdt

    # AUTO orders the insertion along a KD-tree of the points: faster than
    # Morton order given as is (measured), and deterministic.
    cdt = pythoncdt.Triangulation(
        pythoncdt.VertexInsertionOrder.AUTO, pythoncdt.IntersectingConstraintEdges.NOT_ALLOWED, 0.0
    )
    try:
        cdt.insert_vertices(centred)
    except RuntimeError as exc:  # "Duplicate vertex detected"; CDT wants distinct points
        log.debug("pythoncdt refused the points (%s)", exc)
        return None
    # CDT starts from a "super triangle" around the points, but decides every
    # flip at its corners by orientation alone, so the hull's thin triangles
    # are kept, as qhull keeps them (tested).
    cdt.erase_super_triangle()
    return cdt.triangles_array(copy=False)["vertices"].astype(np.int64)


def _triangle_simplices(centred: NDArray[np.float64]) -> NDArray[np.int64] | None:
    """Triangle's Delaunay triangles (it leaves a repeated point out), or None when it finds none."""
    import triangle

    # "Q": quiet; no other switch, so no point is added and no triangle refined away.
    tri = triangle.triangulate({"vertices": centred}, "Q").get("triangles")
    return None if tri is None else tri.astype(np.int64)


_OPTIONAL_TRIANGULATORS = {"cdt": _cdt_simplices, "triangle": _triangle_simplices}


def morton_order(points: NDArray[np.float64]) -> NDArray[np.int64]:
    """Indices that sort ``points`` along a Z-order (Morton) curve.

    Each point's cell on a 65,536 x 65,536 grid over the points' bounding
    square gets a code that interleaves the bits of its column (the low bit)
    and row; sorting by the code visits the plane in nested Z-shaped blocks,
    so points near each other are mostly near each other in the order.
    Points in one cell keep their input order (a stable sort).

    Examples
    --------
    >>> import numpy as np
    >>> from urbangng.mesh.delaunay import morton_order
    >>> morton_order(np.array([[1.0, 1.0], [0.0, 1.0], [1.0, 0.0], [0.0, 0.0]]))
    array([3, 2, 1, 0])
    """
    low = points.min(axis=0)
    extent = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    scale = ((1 << _MORTON_BITS) - 1) / extent if extent > 0 else 0.0
    cells = ((points - low) * scale).astype(np.uint32)
    code = _spread_bits(cells[:, 0]) | (_spread_bits(cells[:, 1]) << np.uint32(1))
    return np.argsort(code, kind="stable").astype(np.int64, copy=False)


def _spread_bits(v: NDArray[np.uint32]) -> NDArray[np.uint32]:
    """The 16 low bits of each value moved to the even bit positions (bit i to bit 2i)."""
    v = (v | (v << np.uint32(8))) & np.uint32(0x00FF00FF)
    v = (v | (v << np.uint32(4))) & np.uint32(0x0F0F0F0F)
    v = (v | (v << np.uint32(2))) & np.uint32(0x33333333)
    return (v | (v << np.uint32(1))) & np.uint32(0x55555555)
