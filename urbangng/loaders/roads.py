"""Street networks from OpenStreetMap extracts and osmnx graphs, projected.

OSM extracts are read here (PBF through pyosmium, XML through the standard
library), filtered to the ``highway`` ways that osmnx's own ``network_type``
filter would keep (:data:`NETWORK_FILTERS`), trimmed where a clipped extract
lacks a way's nodes, cleaned of what real extracts hold (see below), and
handed to osmnx (``graph_from_xml``) to build and simplify the street graph.

Real streets are messy. Before the graph is built, nodes at the very same
spot (two OSM nodes a mapper placed on one point) are merged into one, a node
repeated in a row along a way counts once, and a way left with fewer than two
distinct nodes (a way of one node, or one closed on itself with no length) is
dropped; in a line layer, a line with no length is dropped. After it, any
street of no length (under 1 cm, as an osmnx graph may hold) is removed.
Each is counted in the log. A loop street of some length (a ring road, a
cul-de-sac loop) is a street and stays.

The street graph is directed, as osmnx builds it; :func:`undirected_streets`
(:attr:`RoadNetwork.streets`) is the one undirected model of it, a row per
street, that the road mesh and the bike routing share. :func:`highway_classes`
is the one reading of a street's ``highway`` value (a class, a list of them,
or such a list as text), behind :func:`highway_class` and :func:`class_values`.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pandas as pd

from urbangng._errors import CRSError, ParameterError
from urbangng.loaders.osm import is_osm_file
from urbangng.loaders.projection import check_coordinates, needs_reprojection, require_metric_crs, settle_crs
from urbangng.loaders.street_graph import (
    NETWORK_FILTERS,
    NETWORK_TYPES,
    graph_from_extract,
    graph_from_lines,
    tag_values,
    way_key,
    without_empty_streets,
)
from urbangng.loaders.vector import read_layer

if TYPE_CHECKING:
    import geopandas as gpd
    import networkx as nx

__all__ = [
    "RoadNetwork",
    "load_roads",
    "undirected_streets",
    "highway_classes",
    "highway_class",
    "class_values",
    "tag_values",
    "NETWORK_FILTERS",
    "NETWORK_TYPES",
    "ROAD_CLASS_WEIGHTS",
]

log = logging.getLogger(__name__)


#: Importance of a street by its OSM highway class (``weight="road_class"`` of
#: :func:`urbangng.mesh_from`); ``*_link`` ramps weigh as their road, unknown classes 1.
ROAD_CLASS_WEIGHTS = {
    "motorway": 6.0, "trunk": 5.0, "primary": 4.0, "secondary": 3.0, "tertiary": 2.0,
    "unclassified": 1.0, "residential": 1.0, "living_street": 1.0, "road": 1.0, "busway": 1.0,
    "service": 0.5, "track": 0.5, "pedestrian": 0.5, "footway": 0.5, "path": 0.5, "cycleway": 0.5,
    "bridleway": 0.5, "steps": 0.5, "corridor": 0.5, "trail": 0.5,
}


def highway_classes(value: Any) -> list[str]:
    """The OSM ``highway`` classes of a street, each ``*_link`` ramp as its road.

    Parameters
    ----------
    value
        One class (``"residential"``), a list of them (osmnx merges ways of
        several classes into one edge when it simplifies a graph), or such a
        list written as text (``"['path', 'residential']"``, as a GeoPackage
        or GeoJSON export of an osmnx graph stores it). None or NaN: no class.

    Returns
    -------
    list of str
        The classes in the order given, known or not.

    Examples
    --------
    >>> highway_classes("['primary_link', 'residential']")
    ['primary', 'residential']
    """
    return [str(c).strip().removesuffix("_link") for c in tag_values(value)]


def highway_class(value: Any) -> str | None:
    """The class of a street: the first of its :func:`highway_classes` that is known.

    Known classes are the keys of :data:`ROAD_CLASS_WEIGHTS`. A street with
    none of them has its first class, and one with no class None.

    Examples
    --------
    >>> highway_class("['disused', 'path', 'residential']")
    'path'
    """
    classes = highway_classes(value)
    return next((c for c in classes if c in ROAD_CLASS_WEIGHTS), classes[0] if classes else None)


def class_values(highways: Iterable[Any], table: Mapping[str, float], *, default: float = 1.0) -> np.ndarray:
    """The ``table`` value of each street by its :func:`highway_classes`.

    A street of several classes (merged by osmnx) takes the highest value of
    them; a class the table lacks, or a street with no class, counts
    ``default``.

    Examples
    --------
    >>> class_values(["primary", "['service', 'footway']", None], ROAD_CLASS_WEIGHTS).tolist()
    [4.0, 0.5, 1.0]
    """
    return np.array([max((table.get(c, default) for c in highway_classes(h)), default=default) for h in highways],
                    dtype=np.float64)


@dataclass(frozen=True, eq=False)
class RoadNetwork:
    """A projected street graph (osmnx MultiDiGraph) and its layers.

    Attributes
    ----------
    graph : networkx.MultiDiGraph
        osmnx graph in a metric CRS (``graph.graph["crs"]``); edges carry
        ``highway``, ``length`` (m), ``geometry`` where simplified, ``oneway``.
        A two-way street is two edges, one per direction: :attr:`streets`
        counts it once.
    """

    graph: nx.MultiDiGraph

    @property
    def crs(self):
        """The graph's CRS (``graph.graph["crs"]``)."""
        return self.graph.graph["crs"]

    @property
    def nodes(self) -> gpd.GeoDataFrame:
        """Junctions and dead ends, indexed by OSM node id, with ``street_count``."""
        import osmnx as ox

        return ox.graph_to_gdfs(self.graph, edges=False)

    @property
    def edges(self) -> gpd.GeoDataFrame:
        """Street segments between nodes, indexed by (u, v, key)."""
        import osmnx as ox

        return ox.graph_to_gdfs(self.graph, nodes=False)

    @property
    def streets(self) -> gpd.GeoDataFrame:
        """One row per street, whichever ways it runs: :func:`undirected_streets` of the graph.

        Computed anew on each access, so it follows edits of :attr:`graph`.
        """
        return undirected_streets(self.graph)

    @property
    def n_streets(self) -> int:
        """Street segments between junctions (or dead ends), each counted once whichever ways it runs."""
        return len(self.streets)

    def describe(self) -> str:
        """``"1,234 junctions and dead ends, 2,345 street segments"``: what the rest of urbangng counts."""
        return f"{self.graph.number_of_nodes():,} junctions and dead ends, {self.n_streets:,} street segments"

    def __repr__(self) -> str:
        return (f"RoadNetwork({self.graph.number_of_nodes()} nodes, {self.graph.number_of_edges()} edges, "
                f"crs={self.crs})")


def load_roads(
    source: Any,
    *,
    network_type: Literal["all", "drive", "bike", "walk"] = "all",
    crs: Any = "auto",
    layer: str | None = None,
    assume_crs: Any = None,
    check_crs: bool = True,
    encoding: str | None = None,
) -> RoadNetwork:
    """The street network of an OpenStreetMap extract, a line layer or an osmnx graph, projected and cleaned.

    Parameters
    ----------
    source : path, GeoDataFrame or networkx.MultiDiGraph
        ``.osm.pbf``, ``.osm``, ``.osm.bz2`` or ``.osm.gz`` extract; a line
        layer (any file GDAL reads, or a GeoDataFrame of (Multi)LineStrings);
        or an osmnx graph (any CRS). In a line layer every line is a two-way
        street between its end points. Lines that share an end point (to the
        centimetre) meet at a node; lines that cross without a shared vertex
        are not joined, as in the layer itself. A line drawn twice (once each
        way, as an osmnx export such as ``ox.save_graph_geopackage`` stores a
        two-way street, or twice the same way) with the same ``osmid`` is one
        street: the repeats are dropped, with a warning saying how many.
    network_type : {"all", "drive", "bike", "walk"}
        Which ways are streets, exactly as osmnx filters them
        (:data:`NETWORK_FILTERS`). A line layer is filtered by its
        ``highway`` column; without one only ``"all"`` applies.
    crs : "auto" or CRS-like
        ``"auto"``: the local UTM zone (or the layer's own metric CRS); or the
        metric CRS to use.
    layer : str, optional
        Layer of a multi-layer line file.
    assume_crs : CRS-like, optional
        The CRS the source's coordinates are in: assigned to a line layer or
        graph that has none, and replacing the WGS84 default of a GeoJSON file
        without a ``"crs"`` member. Refused (:class:`~urbangng.CRSError`) when
        it contradicts the CRS the source declares (an OpenStreetMap extract is
        always EPSG:4326).
    check_crs : bool, default True
        Check that the coordinates of a line layer or graph fit the CRS they are
        declared in (:func:`urbangng.loaders.projection.check_coordinates`). ``False``
        skips the check that coordinates lie in the CRS's area of use.
    encoding : str, optional
        The text encoding of a line layer's file that does not declare one (see :func:`urbangng.read_layer`).

    Examples
    --------
    >>> from urbangng import datasets, load_roads
    >>> roads = load_roads(datasets.get_path("leeds"))
    >>> roads.crs.to_epsg()
    32630
    """
    import networkx as nx
    import osmnx as ox

    if network_type not in NETWORK_TYPES:
        raise ParameterError(f"network_type must be one of {', '.join(NETWORK_TYPES)}, got {network_type!r}")
    import geopandas as gpd

    if isinstance(source, nx.MultiDiGraph):
        graph = _declared_graph(source, assume_crs, check_crs)
    elif isinstance(source, (str, PathLike)) and is_osm_file(source):
        settle_crs("EPSG:4326", assume_crs, what=f"the OpenStreetMap extract {Path(source).name!r}")
        graph = graph_from_extract(Path(source), network_type)
    elif isinstance(source, (str, PathLike, gpd.GeoDataFrame)):
        lines = source if isinstance(source, gpd.GeoDataFrame) else read_layer(source, layer=layer,
                                                                                encoding=encoding)
        graph = graph_from_lines(lines, network_type, crs, assume_crs, check_crs)
    else:
        raise ParameterError(
            f"source must be an OSM extract, a line layer or an osmnx graph, got {type(source).__name__}"
        )
    if crs == "auto":
        projected = graph if not needs_reprojection(graph.graph.get("crs")) else ox.project_graph(graph)
    else:
        projected = ox.project_graph(graph, to_crs=require_metric_crs(crs))
    projected = without_empty_streets(projected, graph)
    if projected.number_of_nodes() and "street_count" not in next(iter(projected.nodes.values())):
        # Streets meeting at each node (junction size), as osmnx counts them.
        if projected is graph:
            projected = graph.copy()  # never change the caller's graph
        nx.set_node_attributes(projected, ox.stats.count_streets_per_node(projected), name="street_count")
    network = RoadNetwork(projected)
    log.info("street network: %s in %s", network.describe(), projected.graph["crs"])
    return network


def _declared_graph(graph: nx.MultiDiGraph, assume_crs: Any, check_crs: bool) -> nx.MultiDiGraph:
    """``graph`` with its CRS settled by the assume_crs rule and its node coordinates checked."""
    import numpy as np

    what = "the street graph"
    current = graph.graph.get("crs")
    crs, assumed = settle_crs(current, assume_crs, what=what)
    if crs is None:
        raise CRSError(
            f"{what} has no CRS (graph.graph['crs']); say which one its node coordinates are in with "
            "assume_crs, e.g. assume_crs='EPSG:25830' (--assume-crs on the command line)"
        )
    if assumed:
        graph = graph.copy()  # never change the caller's graph
        graph.graph["crs"] = crs
    if check_crs and graph.number_of_nodes():
        xy = np.array([(d.get("x", np.nan), d.get("y", np.nan)) for _, d in graph.nodes(data=True)], dtype=float)
        if np.isfinite(xy).all():
            check_coordinates((*xy.min(axis=0), *xy.max(axis=0)), crs, what=what, assumed=assumed)
    return graph


# ------------------------------------------------------- undirected streets
#: Columns of :func:`undirected_streets` before the graph's other edge attributes.
STREET_COLUMNS = ("u", "v", "key", "osmid", "highway", "road_class", "road_weight", "length")


def undirected_streets(graph: nx.MultiDiGraph) -> gpd.GeoDataFrame:
    """The streets of an osmnx graph, one row per street whichever ways it runs.

    osmnx stores a two-way street as two edges, u to v and v to u, of the same
    OSM way(s) and the same length; a one-way street as one edge. Here edges
    between the same two nodes (either way round) of the same way(s)
    (``osmid``; a merged street's list of ways in any order) and the same
    length to the millimetre are one street, and the first of them in the
    graph's edge order stands for it. Parallel streets between two nodes
    (other ways, or other lengths) stay apart. (``osmnx.convert.to_undirected``
    keeps the same streets but takes minutes on 100,000 of them.)

    Parameters
    ----------
    graph : networkx.MultiDiGraph
        An osmnx street graph, e.g. :attr:`RoadNetwork.graph`.

    Returns
    -------
    GeoDataFrame
        In the graph's CRS, indexed 0, 1, ...: ``u``, ``v`` (node ids),
        ``key`` (of the edge kept), ``osmid``, ``highway`` (as in the graph),
        ``road_class`` (:func:`highway_class`), ``road_weight``
        (:data:`ROAD_CLASS_WEIGHTS` by :func:`class_values`), ``length`` (in
        the graph's units, metres once projected), ``geometry`` (a
        LineString from ``u`` to ``v``; straight where the graph has none),
        then the graph's other edge attributes (``oneway``, ``maxspeed``,
        ``name``, ...). No row when the graph has no edge.

    Examples
    --------
    >>> from urbangng import datasets, load_roads
    >>> roads = load_roads(datasets.get_path("leeds"))
    >>> len(roads.streets) < roads.graph.number_of_edges()  # two-way streets counted once
    True
    """
    import geopandas as gpd
    import osmnx as ox
    import shapely

    crs = graph.graph.get("crs")
    if graph.number_of_edges() == 0:
        empty = {c: pd.Series(dtype=object if c in ("osmid", "highway", "road_class") else np.float64)
                 for c in STREET_COLUMNS}
        return gpd.GeoDataFrame(empty, geometry=gpd.GeoSeries([], crs=crs), crs=crs)
    nodes, edges = ox.graph_to_gdfs(graph)
    edges = edges.reset_index()
    u, v = edges["u"].to_numpy(), edges["v"].to_numpy()
    pair = pd.DataFrame({"a": np.minimum(u, v), "b": np.maximum(u, v),
                         "way": edges["osmid"].map(way_key).to_numpy() if "osmid" in edges else "",
                         "length": np.round(edges["length"].to_numpy(dtype=np.float64), 3)})
    edges = edges[~pair.duplicated().to_numpy()].reset_index(drop=True)
    # A geometry may run either way: orient every one from u.
    xy = nodes[["x", "y"]].to_numpy(dtype=np.float64)
    iu, iv = nodes.index.get_indexer(edges["u"]), nodes.index.get_indexer(edges["v"])
    geometry = np.asarray(edges.geometry.values).copy()
    start = shapely.get_coordinates(shapely.get_point(geometry, 0))
    flip = np.hypot(*(start - xy[iu]).T) > np.hypot(*(start - xy[iv]).T)
    geometry[flip] = shapely.reverse(geometry[flip])
    if "osmid" not in edges:
        edges["osmid"] = None
    if "highway" not in edges:
        edges["highway"] = None
    highway = edges["highway"]
    edges["road_class"] = highway.map(highway_class)
    edges["road_weight"] = class_values(highway, ROAD_CLASS_WEIGHTS)
    others = [c for c in edges.columns if c not in STREET_COLUMNS and c != edges.geometry.name]
    return gpd.GeoDataFrame(edges[list(STREET_COLUMNS) + others], geometry=geometry, crs=crs)


