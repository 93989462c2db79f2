"""One call from a mesh to its GNG2D simplification: training, then reconstruction."""

from __future__ import annotations

import inspect
import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
import shapely
from numpy.typing import NDArray

from urbangng._errors import DataError, ParameterError
from urbangng._support.constraints import Choice, constrained, parameter_check
from urbangng.gng import GNG2D
from urbangng.gng.estimator import check_gng_parameters
from urbangng.gng.tiling import check_tiles, fitted_model, n_tiles, train_tiled
from urbangng.mesh.triangles import TriangleMesh
from urbangng.reconstruction import METHODS, reconstruct
from urbangng.results import LayeredResult

if TYPE_CHECKING:
    import geopandas as gpd
    from matplotlib.axes import Axes

__all__ = ["Simplification", "simplify", "check_simplify_parameters", "simplified_layers"]

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Simplification(LayeredResult):
    """A mesh simplified by GNG2D.

    Attributes
    ----------
    original : TriangleMesh
        The input mesh.
    simplified : TriangleMesh
        The mesh over the trained nodes (vertex ``j`` is node ``j``; with
        ``constrained``, the outline vertices follow the nodes).
    association : ndarray of shape (N,)
        The node of each original vertex.
    model : GNG2D
        The fitted estimator (training history, counters, parameters).
    n_isolated : int
        ``paper``: nodes joined by the reconstruction's isolated-node step;
        ``planar`` and ``constrained``: nodes left in no triangle.
    inverted : ndarray of bool, shape (L,)
        Per simplified triangle, whether the reconstruction turned it over (a
        fold; see :class:`urbangng.Reconstruction`).
    reconstruction : str
        ``"paper"``, ``"planar"`` or ``"constrained"``.
    """

    original: TriangleMesh
    simplified: TriangleMesh
    association: NDArray[np.int64]
    model: GNG2D
    n_isolated: int
    inverted: NDArray[np.bool_]
    reconstruction: str = "paper"

    @property
    def nodes(self) -> NDArray[np.float64]:
        """Node positions, (M, 2).

        The trained ones, except that ``planar`` moves boundary nodes onto the
        original outline.
        """
        return self.simplified.points[: self.model.n_nodes]

    @property
    def outline_vertices(self) -> NDArray[np.float64]:
        """The simplified mesh's vertices that are no node, (B, 2): the outline of ``constrained``.

        Empty for ``paper`` and ``planar``. Vertex ``M + i`` of
        :attr:`simplified` is row ``i``.
        """
        return self.simplified.points[self.model.n_nodes:]

    @property
    def node_stats(self) -> pd.DataFrame:
        """Per node: vertices, weight and wins, indexed by ``node_id``.

        ``n_vertices`` associated, their summed ``weight`` (their number when
        the original mesh is unweighted) and the ``local_counter`` of wins in
        the last training epoch.
        """
        m = len(self.nodes)
        return pd.DataFrame(
            {
                "n_vertices": np.bincount(self.association, minlength=m),
                # The reconstruction weighs each node by its vertices' summed weight.
                "weight": self.simplified.weights[:m],
                "local_counter": self.model.local_counter_,
            },
            index=pd.RangeIndex(m, name="node_id"),
        )

    def to_gdfs(self) -> dict[str, gpd.GeoDataFrame]:
        """Layers ``nodes`` (Point), ``edges`` (LineString) and ``triangles`` (Polygon), and ``outline_vertices``.

        ``nodes``: ``node_id``, ``n_vertices``, ``weight``, ``local_counter``;
        ``edges``: ``u``, ``v`` (vertex ids), ``length_m``; ``triangles``: ``a``,
        ``b``, ``c`` (vertex ids, counter-clockwise), ``area_m2``, ``inverted``
        (a fold of the paper's reconstruction). A vertex id below ``M`` is a
        ``node_id``; with ``constrained``, the ids from ``M`` on are the
        ``vertex_id`` of layer ``outline_vertices`` (Point, written for it only). All in
        the mesh's CRS.
        """
        import geopandas as gpd

        stats = self.node_stats.reset_index()
        nodes = gpd.GeoDataFrame(stats, geometry=shapely.points(self.nodes), crs=self.simplified.crs)
        layers = simplified_layers(nodes, self.simplified, self.inverted)
        if self.reconstruction == "constrained":
            ids = pd.RangeIndex(len(self.nodes), self.simplified.n_vertices)
            layers["outline_vertices"] = gpd.GeoDataFrame(
                {"vertex_id": ids}, geometry=shapely.points(self.outline_vertices), crs=self.simplified.crs)
        return layers

    def evaluate(self) -> dict[str, Any]:
        """Every quality measure of this simplification (:func:`urbangng.metrics.evaluate`)."""
        from urbangng.metrics import evaluate

        return evaluate(self)

    def plot(self, ax: Axes | None = None, **kwargs: Any) -> Axes:
        """Original mesh (faint) under the simplified mesh and its nodes."""
        from urbangng.output.plot import plot_simplification

        return plot_simplification(self, ax=ax, **kwargs)

    def __repr__(self) -> str:
        return (
            f"Simplification({self.original.n_vertices} vertices -> {len(self.nodes)} nodes, "
            f"{self.simplified.n_triangles} triangles)"
        )


def simplified_layers(nodes: gpd.GeoDataFrame, simplified: TriangleMesh,
                      inverted: NDArray[np.bool_]) -> dict[str, gpd.GeoDataFrame]:
    """Layers ``nodes`` (as given), ``edges`` and ``triangles`` (with ``inverted``) of a mesh over nodes."""
    mesh_layers = simplified.to_gdfs()  # its vertices are the nodes, which have more columns
    layers = {"nodes": nodes, "edges": mesh_layers["edges"], "triangles": mesh_layers["triangles"]}
    layers["triangles"].insert(len(layers["triangles"].columns) - 1, "inverted", inverted)
    return layers


def _simplify_after(values: dict[str, Any]) -> None:
    """The tiles, the names of GNG2D's parameters, and the node count with GNG2D's parameters."""
    check_tiles(values["tiles"], scheduler=values["scheduler"], workers=values["workers"])
    check_gng_names(values["gng_params"])
    check_gng_parameters(values["n_nodes"], random_state=values["random_state"], progress=values["progress"],
                         **values["gng_params"])


_CHECK_DOC = """Check every parameter of :func:`simplify` without the mesh; raise ParameterError on the first bad one.

Takes the keywords of :func:`simplify` (all but ``mesh``), so a caller can
check them before it reads any data: ``n_nodes`` (an integer >= 3),
``reconstruction``, ``random_state``, ``progress`` and every GNG2D
parameter in ``gng_params`` (its name, type and range, and the training
budget against the memory: see :func:`urbangng.gng.estimator.check_gng_parameters`).
Whether ``n_nodes`` is below the mesh's number of distinct vertices needs
the mesh: :func:`simplify` checks that.

Raises
------
ParameterError
    Naming the parameter, its value and what it must be.

Examples
--------
>>> from urbangng.simplification import check_simplify_parameters
>>> check_simplify_parameters(200, random_state=0, n_iter=600_000)
>>> check_simplify_parameters(200, schedule="linear")
Traceback (most recent call last):
...
urbangng._errors.ParameterError: schedule must be 'constant' or 'exponential', got 'linear'
"""


@constrained(reconstruction=Choice(METHODS, what=f"one of {', '.join(map(repr, METHODS))}"), after=_simplify_after)
def simplify(
    mesh: TriangleMesh,
    n_nodes: int,
    *,
    random_state: int | np.random.Generator | None = None,
    reconstruction: str = "paper",
    progress: bool = False,
    tiles: int | str | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    **gng_params: Any,
) -> Simplification:
    """Simplify ``mesh`` to ``n_nodes`` nodes with GNG2D.

    Trains :class:`urbangng.GNG2D` on the mesh vertices (weighted signals when
    the mesh has weights), then rebuilds the mesh over the nodes with
    :func:`urbangng.reconstruction.reconstruct`.

    Parameters
    ----------
    mesh : TriangleMesh
        The mesh to simplify.
    n_nodes : int
        Number of nodes ``M``, 3 <= M < number of vertices.
    random_state : int, Generator or None
        Seed; the same seed gives bit-identical results.
    reconstruction : {"paper", "planar", "constrained"}
        ``paper``: the paper's triangulation phase, exactly (triangles can
        fold). ``planar``: a valid, non-overlapping triangulation of the nodes
        over the original's covered region, boundary nodes on its outline.
        ``constrained``: the nodes where training left them, triangulated
        inside the original's simplified outline and holes (the mesh gains
        the outline's vertices). See
        :func:`urbangng.reconstruction.reconstruct`. With ``lloyd_iter=5``,
        ``constrained`` keeps k-means' quantization error and the city's
        outline at once (docs/quality.md).
    progress : bool
        Show a progress bar during training.
    tiles : int, "auto" or None
        Train on this many spatial tiles in parallel on Dask, for a region
        larger than one GNG2D run should hold (``"auto"``: one tile per
        million vertices), and stitch the nodes by the seam rule of
        :mod:`urbangng.gng.tiling`; the reconstruction runs once over all of
        them. None or 1: one run, as without tiles.
    scheduler : str, optional
        With ``tiles``: the address of the Dask scheduler to train on
        (default: the current client, or a LocalCluster on every core).
    workers : int, optional
        With ``tiles``: the LocalCluster's worker processes; 0 trains the
        tiles one after another in this process. The nodes are the same, bit
        for bit, whatever the workers.
    **gng_params
        Any other :class:`GNG2D` parameter (``eps_winner``, ``n_iter``, ...).
        ``n_iter`` defaults here to ``"auto"``: with ``lloyd_iter > 0``
        training stops once its nodes have settled (2500 to 3000 signals per
        node); without, it is GNG2D's fixed default, ``3000 * n_nodes``.

    Every parameter is checked first, before the mesh is looked at
    (:func:`check_simplify_parameters`).

    Examples
    --------
    >>> import numpy as np
    >>> from urbangng import TriangleMesh, simplify
    >>> pts = np.random.default_rng(0).random((2000, 2)) * 1000
    >>> result = simplify(TriangleMesh.from_points(pts, crs=32633), 50, random_state=0)
    >>> result.nodes.shape
    (50, 2)
    """
    if not isinstance(mesh, TriangleMesh):
        raise DataError(
            f"simplify needs a TriangleMesh, got {type(mesh).__name__}; build one with "
            "TriangleMesh.from_points(...) or TriangleMesh.from_geometries(layer)"
        )
    gng_params = {"n_iter": "auto", **gng_params}
    if tiles is not None and n_tiles(tiles, mesh.n_vertices) > 1:
        training = train_tiled(mesh.points, mesh.weights, n_nodes, tiles=tiles, random_state=random_state,
                               scheduler=scheduler, workers=workers, progress=progress, **gng_params)
        model = fitted_model(training, n_nodes, random_state=random_state, **gng_params)
    else:
        model = GNG2D(n_nodes, random_state=random_state, progress=progress, **gng_params)
        model.fit(mesh.points, sample_weight=mesh.weights)
    rec = reconstruct(mesh, model.nodes_, method=reconstruction)
    log.info(
        "simplified %d vertices / %d triangles to %d nodes / %d triangles (%s reconstruction, %d isolated nodes)",
        mesh.n_vertices, mesh.n_triangles, len(model.nodes_), rec.mesh.n_triangles, reconstruction, rec.n_isolated,
    )
    return Simplification(mesh, rec.mesh, rec.association, model, rec.n_isolated, rec.inverted, rec.method)


#: Every parameter of :func:`simplify` checked without the mesh, as a call would check them.
check_simplify_parameters = parameter_check(simplify, "check_simplify_parameters", doc=_CHECK_DOC)
__test__ = {"check_simplify_parameters": _CHECK_DOC}  # its examples run as doctests, as a function's would


#: The GNG2D parameters ``**gng_params`` may hold (the others are simplify's own).
GNG_PARAMETERS = tuple(sorted(set(inspect.signature(GNG2D).parameters) - {"n_nodes", "random_state", "progress"}))
#: simplify's keywords for a tiled run (:mod:`urbangng.gng.tiling`), passed on by the planning uses that simplify.
TILE_PARAMETERS = ("tiles", "scheduler", "workers")


def check_gng_names(gng_params: dict[str, Any]) -> None:
    """Refuse a keyword that is no GNG2D parameter (a typo would otherwise be an opaque TypeError)."""
    unknown = sorted(set(gng_params) - set(GNG_PARAMETERS))
    if unknown:
        raise ParameterError(
            f"unknown GNG2D parameter {unknown[0]!r}; the parameters are: {', '.join(GNG_PARAMETERS)}"
        )
