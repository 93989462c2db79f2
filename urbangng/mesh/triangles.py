"""Planar triangle meshes: the input and the output of GNG2D.

A :class:`TriangleMesh` is vertices in a projected, metric CRS plus triangles as
triples of vertex indices, always counter-clockwise. It is built by Delaunay
triangulation of a point set (:meth:`TriangleMesh.from_points`) or from the
vertices of any vector layer (:meth:`TriangleMesh.from_geometries`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numba import njit
from numpy.typing import ArrayLike, NDArray
from pyproj import CRS
from scipy.spatial import QhullError

from urbangng._errors import CRSError, DataError, ParameterError
from urbangng._support.points import as_points, as_weights, merge_coincident
from urbangng.loaders.projection import check_coordinates, crs_checked, require_metric_crs
from urbangng.mesh.delaunay import delaunay_backend, delaunay_simplices

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = [
    "TriangleMesh",
    "boundary_edges",
    "doubled_signed_areas",
    "drop_degenerate",
    "edge_uses",
    "non_degenerate",
    "unique_edges",
    "unique_pairs",
    "longest_edges",
]

log = logging.getLogger(__name__)

#: A triangle whose doubled area is below this fraction of the squared extent of
#: the mesh is degenerate (collinear up to rounding) and is dropped.
DEGENERATE_RELATIVE_AREA = 1e-12


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """A planar triangle mesh in a projected, metric CRS.

    Parameters
    ----------
    points : ndarray of shape (N, 2)
        Vertex coordinates (metres).
    triangles : ndarray of shape (L, 3)
        Vertex indices of each triangle. Clockwise triangles are reoriented, so
        ``triangles`` is always counter-clockwise.
    crs : pyproj.CRS, str or int
        Projected CRS with metre units.
    weights : ndarray of shape (N,), optional
        Non-negative importance of each vertex.
    input_vertex : ndarray of shape (K,), optional
        For meshes built from points: the vertex of each input point (coincident
        input points share one vertex).

    Examples
    --------
    >>> import numpy as np
    >>> from urbangng import TriangleMesh
    >>> mesh = TriangleMesh.from_points(np.random.default_rng(0).random((100, 2)) * 1000, crs=32633)
    >>> mesh.n_vertices, mesh.triangles.shape[1]
    (100, 3)
    """

    points: NDArray[np.float64]
    triangles: NDArray[np.int64]
    crs: CRS
    weights: NDArray[np.float64] | None = None
    input_vertex: NDArray[np.int64] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        pts = as_points(self.points, min_points=1)
        tri = np.asarray(self.triangles)
        if tri.size == 0:
            tri = np.empty((0, 3), np.int64)
        if tri.ndim != 2 or tri.shape[1] != 3 or not np.issubdtype(tri.dtype, np.integer):
            raise DataError(f"triangles must be an (L, 3) integer array, got shape {tri.shape} of {tri.dtype}")
        tri = tri.astype(np.int64)
        if len(tri) and (tri.min() < 0 or tri.max() >= len(pts)):
            raise DataError(f"triangles refer to vertices outside 0..{len(pts) - 1}")
        tri = _counter_clockwise(pts, tri)
        w = as_weights(self.weights, len(pts)) if self.weights is not None else None
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "triangles", tri)
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "crs", require_metric_crs(self.crs))
        for arr in (pts, tri) + ((w,) if w is not None else ()):
            arr.flags.writeable = False

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_points(
        cls,
        points: ArrayLike,
        *,
        crs: Any,
        weights: ArrayLike | None = None,
        max_edge: float | None = None,
        backend: str = "auto",
    ) -> TriangleMesh:
        """Delaunay-triangulate a point set.

        Coincident points are merged into one vertex (their weights summed;
        ``input_vertex`` maps each input point to its vertex). Degenerate
        (zero-area) triangles are dropped. With ``max_edge``, every triangle with
        an edge longer than ``max_edge`` metres is removed, so that concave
        outlines and holes (parks, water) survive instead of being bridged by
        the convex hull.

        Parameters
        ----------
        points : array-like of shape (N, 2)
            Coordinates in ``crs`` (metres).
        crs : pyproj.CRS, str or int
            Projected CRS with metre units.
        weights : array-like of shape (N,), optional
            Non-negative importance per point.
        max_edge : float, optional
            Longest edge kept, in metres.
        backend : {"auto", "qhull", "cdt", "triangle"}, default "auto"
            Which Delaunay code triangulates (:func:`delaunay_simplices`):
            ``"auto"`` is the fastest licence-clean one installed, never
            Triangle. Points in general position give the same mesh with
            every backend, up to the order of the triangles.

        Raises
        ------
        DataError
            Fewer than three distinct points, non-finite coordinates, all points
            collinear, bad weights, or no triangle left after ``max_edge``.
        ParameterError
            A bad ``max_edge`` or ``backend``, or a backend asked for by name
            that is not installed.
        """
        backend = delaunay_backend(backend)  # a bad name fails before any work
        pts = as_points(points)
        w = as_weights(weights, len(pts))
        if max_edge is not None and not (np.isfinite(max_edge) and max_edge > 0):
            raise ParameterError(f"max_edge must be a positive length in metres, got {max_edge!r}")
        unique, inverse = merge_coincident(pts)
        if len(unique) < 3:
            raise DataError(
                f"need at least 3 distinct points to triangulate, got {len(unique)} "
                f"(from {len(pts)} points)"
            )
        merged_w = None if w is None else np.bincount(inverse, weights=w, minlength=len(unique))
        if len(unique) < len(pts):
            log.info("merged %d points that coincide with another: %d points, %d vertices", len(pts) - len(unique),
                     len(pts), len(unique))
        try:
            tri = delaunay_simplices(unique, backend=backend)
        except QhullError:
            raise DataError(
                f"the {len(unique)} distinct points are collinear (or nearly so): "
                "a triangle mesh needs points that span an area"
            ) from None
        tri = drop_degenerate(unique, tri)
        if len(tri) == 0:
            raise DataError(f"the {len(unique)} distinct points are collinear: no triangle has an area")
        if max_edge is not None:
            tri = tri[longest_edges(unique, tri) <= max_edge]
            if len(tri) == 0:
                raise DataError(
                    f"no triangle has all edges <= max_edge={max_edge} m; use a larger max_edge"
                )
        return cls(unique, tri, crs, merged_w, inverse)

    @classmethod
    def from_geometries(
        cls,
        layer: gpd.GeoDataFrame | gpd.GeoSeries,
        *,
        weight: str | None = None,
        max_edge: float | None = None,
        check_crs: bool = True,
        backend: str = "auto",
    ) -> TriangleMesh:
        """Triangulate every vertex of every feature of a projected layer.

        Parameters
        ----------
        layer : GeoDataFrame or GeoSeries
            Features in a projected CRS with metre units (see
            :func:`urbangng.loaders.projection.to_metric`).
        weight : str, optional
            Numeric column of ``layer`` whose value each vertex of the feature
            receives.
        max_edge : float, optional
            Longest triangle edge kept, in metres.
        check_crs : bool, default True
            Check that the vertices fit the layer's CRS, from their bounds
            (:func:`urbangng.loaders.projection.check_coordinates`: inside the CRS's
            area of use, and at least a metre across). ``False`` skips the
            check that coordinates lie in the CRS's area of use.
        backend : {"auto", "qhull", "cdt", "triangle"}, default "auto"
            Which Delaunay code triangulates, as in :meth:`from_points`.

        Raises
        ------
        CRSError
            The layer has no CRS or not a metric one, or its coordinates do not
            fit it (degrees declared as metres).
        """
        backend = delaunay_backend(backend)
        geoms = layer.geometry if hasattr(layer, "geometry") else layer
        if layer.crs is None:
            raise CRSError("the layer has no CRS: say which CRS its coordinates are in, "
                           "e.g. layer.set_crs('EPSG:25830')")
        crs = require_metric_crs(layer.crs)
        # Positions, not index labels: a layer's index may repeat (after concat).
        present = np.asarray(~(geoms.isna() | geoms.is_empty))
        if not present.any():
            raise DataError("the layer has no non-empty geometry to take vertices from")
        coords, owner = shapely.get_coordinates(np.asarray(geoms.values)[present], return_index=True)
        if check_crs and not crs_checked(layer) and len(coords) and np.isfinite(coords).all():
            check_coordinates((*coords.min(axis=0), *coords.max(axis=0)), crs, what="the layer")
        weights = None
        if weight is not None:
            if weight not in layer.columns:
                raise ParameterError(f"weight column {weight!r} not in the layer; columns: {list(layer.columns)}")
            try:
                values = np.asarray(layer[weight].to_numpy(), dtype=np.float64)
            except (TypeError, ValueError):
                raise DataError(f"weight column {weight!r} is not numeric") from None
            weights = values[present][owner]
        return cls.from_points(coords, crs=crs, weights=weights, max_edge=max_edge, backend=backend)

    # -------------------------------------------------------------- properties
    @property
    def n_vertices(self) -> int:
        """Number of vertices ``N``."""
        return len(self.points)

    @property
    def n_triangles(self) -> int:
        """Number of triangles ``L``."""
        return len(self.triangles)

    @property
    def edges(self) -> NDArray[np.int64]:
        """Unique undirected edges as an (E, 2) array with ``u < v``, sorted."""
        return unique_edges(self.triangles)

    @property
    def edge_lengths(self) -> NDArray[np.float64]:
        """Length in metres of each edge of :attr:`edges`."""
        e = self.edges
        return np.hypot(*(self.points[e[:, 1]] - self.points[e[:, 0]]).T)

    @property
    def triangle_areas(self) -> NDArray[np.float64]:
        """Area in m² of each triangle (non-negative: triangles are counter-clockwise)."""
        return 0.5 * doubled_signed_areas(self.points, self.triangles)

    @property
    def area(self) -> float:
        """Sum of the triangle areas, m². Overlapping triangles count twice."""
        return float(self.triangle_areas.sum())

    def region(self) -> shapely.Geometry:
        """The region the triangles cover: one (Multi)Polygon in :attr:`crs`, holes included.

        Degenerate triangles cover nothing. Computed once per mesh (a mesh is
        frozen) and kept: one original is compared with many simplifications.

        Examples
        --------
        >>> import numpy as np
        >>> from urbangng import TriangleMesh
        >>> square = TriangleMesh(np.array([[0.0, 0], [10, 0], [10, 10], [0, 10]]), [[0, 1, 2], [0, 2, 3]], 32633)
        >>> square.region().area
        100.0
        """
        return self._cover[0]

    @property
    def overlap_area(self) -> float:
        """Area covered more than once, m²: the sum of the triangle areas minus the covered area.

        A point under ``k`` triangles counts ``k - 1`` times. Zero for a valid
        planar mesh (every Delaunay mesh); positive where triangles fold over
        each other.
        """
        return self._cover[1]

    @property
    def _cover(self) -> tuple[shapely.Geometry, float]:
        # Kept in the instance's __dict__ by hand, not by functools.cached_property: on Python 3.11
        # that holds one lock for every instance of the class, so two meshes' regions could not be
        # computed at once (metrics.evaluate_meshes builds the original's and the simplified one's
        # side by side). Two threads asking one mesh at once both compute it, to the same result.
        cover = self.__dict__.get("_cover_cache")
        if cover is None:
            cover = _covered_region(self.points, self.triangles)
            object.__setattr__(self, "_cover_cache", cover)  # a frozen dataclass refuses plain assignment
        return cover

    def _triangle_polygons(self) -> NDArray[np.object_]:
        return shapely.polygons(self.points[self.triangles])

    # -------------------------------------------------------------- conversion
    def to_gdfs(self) -> dict[str, gpd.GeoDataFrame]:
        """The mesh as three GeoDataFrames: ``vertices``, ``edges``, ``triangles``.

        ``vertices`` has ``vertex_id`` and ``weight`` (1 per vertex when the mesh
        is unweighted); ``edges`` has ``u``, ``v``, ``length_m``; ``triangles``
        has ``a``, ``b``, ``c`` (counter-clockwise) and ``area_m2``.
        """
        import geopandas as gpd

        w = self.weights if self.weights is not None else np.ones(self.n_vertices)
        vertices = gpd.GeoDataFrame(
            {"vertex_id": np.arange(self.n_vertices), "weight": w},
            geometry=shapely.points(self.points),
            crs=self.crs,
        )
        return {"vertices": vertices, **self._edge_and_triangle_gdfs()}

    def _edge_and_triangle_gdfs(self) -> dict[str, gpd.GeoDataFrame]:
        import geopandas as gpd

        e = self.edges
        edges = gpd.GeoDataFrame(
            {"u": e[:, 0], "v": e[:, 1], "length_m": self.edge_lengths},
            geometry=shapely.linestrings(self.points[e]),
            crs=self.crs,
        )
        t = self.triangles
        triangles = gpd.GeoDataFrame(
            {"a": t[:, 0], "b": t[:, 1], "c": t[:, 2], "area_m2": self.triangle_areas},
            geometry=self._triangle_polygons(),
            crs=self.crs,
        )
        return {"edges": edges, "triangles": triangles}

    def __repr__(self) -> str:
        weighted = ", weighted" if self.weights is not None else ""
        return (
            f"TriangleMesh({self.n_vertices} vertices, {self.n_triangles} triangles{weighted}, "
            f"crs={self.crs.to_string()})"
        )


# ----------------------------------------------------------------- helpers
def unique_edges(triangles: NDArray[np.int64]) -> NDArray[np.int64]:
    """Unique undirected edges of a triangle array, as sorted (u < v) rows."""
    if len(triangles) == 0:
        return np.empty((0, 2), np.int64)
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e.sort(axis=1)
    return unique_pairs(e)


def unique_pairs(pairs: NDArray[np.int64]) -> NDArray[np.int64]:
    """The distinct rows of a (P, 2) array of non-negative ids, sorted: ``np.unique(pairs, axis=0)``, faster.

    Each row is one int64 key ``u * n + v`` (``n`` past the largest id), whose
    order is the rows' order, so one sort of integers does the work of a sort
    of rows (about 15 times faster on a million rows).
    """
    if len(pairs) == 0:
        return np.empty((0, 2), np.int64)
    n = int(pairs.max()) + 1
    if n > 3_037_000_499:  # n * n would overflow an int64
        return np.unique(pairs, axis=0)
    keys = np.unique(pairs[:, 0].astype(np.int64) * n + pairs[:, 1])
    return np.stack([keys // n, keys % n], axis=1)


def edge_uses(
    triangles: NDArray[np.int64], *, return_inverse: bool = False
) -> tuple[NDArray[np.int64], ...]:
    """How the triangles use each undirected edge.

    Returns the unique edges (as :func:`unique_edges`), and per edge the number
    of triangles that run along it from ``u`` to ``v`` and from ``v`` to ``u``.
    In a counter-clockwise mesh without folds, a boundary edge is used once and
    an interior edge twice, once in each direction (its two triangles lie on
    opposite sides of it). With ``return_inverse``, also the edge of each
    half-edge: half-edge ``h`` is side ``h // L`` (0: a-b, 1: b-c, 2: c-a) of
    triangle ``h % L``.
    """
    if len(triangles) == 0:
        empty = np.empty(0, np.int64)
        out = (np.empty((0, 2), np.int64), empty, empty)
        return out + (empty,) if return_inverse else out
    if not return_inverse:
        # One sort of an int64 per half-edge, its edge's key and its direction, and one pass over
        # the runs: no argsort, no inverse, a sixth of the time at two million triangles.
        code, n = _half_edge_codes(np.ascontiguousarray(triangles, dtype=np.int64))
        code.sort()
        return _edge_runs(code, n)
    half = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    forward = half[:, 0] < half[:, 1]
    half.sort(axis=1)
    # One int64 key per edge: a 1-D unique is an order of magnitude faster than rows.
    n = int(half.max()) + 1
    keys, inverse = np.unique(half[:, 0] * n + half[:, 1], return_inverse=True)
    edges = np.column_stack([keys // n, keys % n])
    inverse = inverse.ravel().astype(np.int64)
    n_forward = np.bincount(inverse, weights=forward, minlength=len(edges)).astype(np.int64)
    n_total = np.bincount(inverse, minlength=len(edges)).astype(np.int64)
    out = (edges, n_forward, n_total - n_forward)
    return out + (inverse,) if return_inverse else out


@njit(cache=True, nogil=True)
def _half_edge_codes(triangles: NDArray[np.int64]) -> tuple[NDArray[np.int64], int]:
    """Per half-edge ``(u, v)``: ``2 * (min * n + max) + (u < v)``, and ``n``, one more than the largest vertex."""
    n_tri = len(triangles)
    n = 0
    for t in range(n_tri):
        for k in range(3):
            n = max(n, triangles[t, k])
    n += 1
    code = np.empty(3 * n_tri, np.int64)
    for k in range(3):
        for t in range(n_tri):
            u, v = triangles[t, k], triangles[t, (k + 1) % 3]
            code[k * n_tri + t] = 2 * (u * n + v) + 1 if u < v else 2 * (v * n + u)
    return code, n


@njit(cache=True, nogil=True)
def _edge_runs(code: NDArray[np.int64], n: int) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """The edges of sorted half-edge codes, and how many half-edges run each way along each."""
    n_edges = 0
    for i in range(len(code)):
        if i == 0 or code[i] >> 1 != code[i - 1] >> 1:
            n_edges += 1
    edges = np.empty((n_edges, 2), np.int64)
    n_forward = np.zeros(n_edges, np.int64)
    n_backward = np.zeros(n_edges, np.int64)
    e = -1
    for i in range(len(code)):
        key = code[i] >> 1
        if i == 0 or key != code[i - 1] >> 1:
            e += 1
            edges[e, 0], edges[e, 1] = key // n, key % n
        if code[i] & 1:
            n_forward[e] += 1
        else:
            n_backward[e] += 1
    return edges, n_forward, n_backward


def boundary_edges(triangles: NDArray[np.int64]) -> NDArray[np.int64]:
    """Edges used by exactly one triangle: the outline of the mesh and of its holes."""
    edges, n_forward, n_backward = edge_uses(triangles)
    return edges[(n_forward + n_backward) == 1]


def doubled_signed_areas(points: NDArray[np.float64], tri: NDArray[np.int64]) -> NDArray[np.float64]:
    """Twice the signed area of each triangle (m²): positive when counter-clockwise, negative when clockwise.

    ``tri`` is an (L, 3) array of indices into ``points``; a fold of a
    simplified mesh shows as a change of sign.
    """
    # One pass, no temporary arrays: at two million triangles NumPy's eight gathers and
    # differences took fifteen times longer. The same operations, so the same values.
    return _doubled_areas(np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(tri, dtype=np.int64))


@njit(cache=True, nogil=True)
def _doubled_areas(points: NDArray[np.float64], tri: NDArray[np.int64]) -> NDArray[np.float64]:
    out = np.empty(len(tri))
    for t in range(len(tri)):
        a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
        ax, ay = points[a, 0], points[a, 1]
        out[t] = (points[b, 0] - ax) * (points[c, 1] - ay) - (points[b, 1] - ay) * (points[c, 0] - ax)
    return out


def _counter_clockwise(points: NDArray[np.float64], tri: NDArray[np.int64]) -> NDArray[np.int64]:
    if len(tri) == 0:
        return tri
    cw = doubled_signed_areas(points, tri) < 0
    if cw.any():
        tri = tri.copy()
        tri[cw, 1], tri[cw, 2] = tri[cw, 2], tri[cw, 1].copy()
    return tri


def non_degenerate(points: NDArray[np.float64], tri: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Which triangles have an area: doubled area above DEGENERATE_RELATIVE_AREA x extent²."""
    # Column by column: ptp along axis 0 of an (N, 2) array is several times slower.
    extent = float(max(np.ptp(points[:, 0]), np.ptp(points[:, 1])))
    return np.abs(doubled_signed_areas(points, tri)) > DEGENERATE_RELATIVE_AREA * extent * extent


def drop_degenerate(points: NDArray[np.float64], tri: NDArray[np.int64]) -> NDArray[np.int64]:
    """The triangles of ``tri`` that have an area (see :func:`non_degenerate`)."""
    return tri[non_degenerate(points, tri)]


def _covered_region(points: NDArray[np.float64], triangles: NDArray[np.int64]) -> tuple[shapely.Geometry, float]:
    """Covered region and overlap area, without a polygon per triangle when it can.

    Crossing an edge used by ``t`` triangles changes the number of triangles
    over a point by an amount of the parity of ``t``. So the area that the
    edges used an odd number of times enclose (filled even-odd, as GEOS'
    BuildArea does) is the area covered an odd number of times; it equals the
    summed triangle area exactly when no point is covered twice. Then that
    area is the covered region, built from the outline alone: fast, and light
    for meshes of millions of triangles. Otherwise (folds, or outline linework
    GEOS cannot polygonize, such as a vertex on another triangle's edge) the
    region is the union of every triangle.
    """
    keep = non_degenerate(points, triangles)
    tri = triangles if keep.all() else triangles[keep]
    if len(tri) == 0:
        return shapely.Polygon(), 0.0
    # Coordinates near the origin: with UTM coordinates (10^5..10^6 m) the
    # shoelace sums of a big region lose digits to cancellation.
    origin = np.array([points[:, 0].min(), points[:, 1].min()])
    pts = points - origin
    total = 0.5 * float(doubled_signed_areas(pts, tri).sum())
    edges, n_forward, n_backward = edge_uses(tri)
    odd = (n_forward + n_backward) % 2 == 1
    region = None
    if odd.any():
        outline = shapely.multilinestrings(shapely.linestrings(pts[edges[odd]]))
        try:
            region = shapely.build_area(outline)
        except shapely.errors.GEOSException:
            region = None
    if region is not None and shapely.is_valid(region) and abs(region.area - total) <= 1e-9 * total:
        overlap = 0.0
    else:
        region = shapely.union_all(shapely.polygons(pts[tri]))
        overlap = total - float(region.area)
        overlap = overlap if overlap > 1e-9 * total else 0.0  # rounding, not overlap
    return shapely.transform(region, lambda xy: xy + origin), overlap


@njit(cache=True, nogil=True)
def longest_edges(points: NDArray[np.float64], tri: NDArray[np.int64]) -> NDArray[np.float64]:
    """The length of each triangle's longest edge (one pass, no (T, 3, 2) temporaries)."""
    out = np.empty(len(tri))
    for t in range(len(tri)):
        best = 0.0
        for k in range(3):
            a, b = tri[t, k], tri[t, (k + 1) % 3]
            dx, dy = points[b, 0] - points[a, 0], points[b, 1] - points[a, 1]
            best = max(best, dx * dx + dy * dy)
        out[t] = np.sqrt(best)
    return out
