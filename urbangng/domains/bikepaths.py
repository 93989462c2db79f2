"""Bike-path networks: key nodes from GNG2D over the weighted street mesh, links along real streets.

GNG2D over the street mesh (the street graph's junctions and dead ends,
weighted by road importance) places ``n_nodes`` key nodes, denser where the
important streets are; each is snapped to the nearest street-graph node. The
key nodes are joined by the simplified mesh's edges (``link="mesh"``) or, as
baselines, by their minimum spanning tree or their greedy triangulation; every
link is routed as the cheapest path on the street graph, where a street's
cost is its length times :data:`BIKE_COST` of its class (cycleways cheap,
trunk roads dear, motorways closed) and a speed factor.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from os import PathLike
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from urbangng._errors import DataError
from urbangng._support import resources
from urbangng._support.constraints import Choice, Number, Rule, constrained, parameter_check
from urbangng._support.feedback import warn
from urbangng._support.progress import staged
from urbangng._support.validation import check_layer
from urbangng._support.weights import weight_spec
from urbangng.domains._catchments import gng_run
from urbangng.domains._links import greedy_triangulation_links, mesh_links, mst_links
from urbangng.domains._streets import BIKE_COST, Streets, check_roads, street_arrays
from urbangng.output.labels import add_vocabulary
from urbangng.output.palette import NODES, ORIGINAL, SIMPLIFIED
from urbangng.output.styles import Style, add_rules
from urbangng.results import LayeredResult

if TYPE_CHECKING:
    import geopandas as gpd
    import pandas as pd
    from matplotlib.axes import Axes

    from urbangng.loaders.roads import RoadNetwork
    from urbangng.simplification import Simplification

__all__ = [
    "BikeNetwork",
    "design_network",
    "check_network_parameters",
    "LINKS",
    "COVER_M",
    "BIKE_COST",
]

#: How QGIS draws this use's layers (:mod:`urbangng.output.styles`) and what its fields are called.
STYLES = {"bike_nodes": Style(color=NODES, field="weight", size=2.5),
          "bike_links": Style(color=SIMPLIFIED, size=0.9),
          "bike_network": Style(color=SIMPLIFIED, size=1.4),
          **{f"bike_links_{link}": Style(color=ORIGINAL, size=0.5, dashed=True)
             for link in ("mst", "greedy_triangulation", "mesh")}}
FIELDS = {"osmid": "OSM node", "degree": "Links", "snap_m": "Distance to the street (m)",
          "main_component": "In the main network", "from": "From node", "to": "To node",
          "straight_m": "Straight line (m)", "detour": "Detour factor", "bike_cost": "Route cost", "link": "Link"}
add_rules(STYLES)
add_vocabulary(fields=FIELDS)

log = logging.getLogger(__name__)

LINKS = ("mesh", "mst", "greedy_triangulation")

#: "Near the network": 300 m, about a minute by bike, as the coverage metrics count it.
COVER_M = 300.0
#: The coverage areas are counted on a raster of cells this many metres wide
#: (a distance transform), exact to about a cell at the edge: a GEOS buffer of
#: a whole street network by 300 m takes minutes for a district.
COVER_CELL_M = 20.0


@dataclass(frozen=True, eq=False)
class BikeNetwork(LayeredResult):
    """Result of :func:`design_network`.

    Attributes
    ----------
    nodes : GeoDataFrame
        Layer ``bike_nodes`` (Point): ``node_id``, ``osmid`` (the street node
        it is snapped to), ``weight`` (mesh weight it stands for), ``degree``
        (links), ``snap_m`` (how far it moved), ``main_component`` (whether it
        is in the street graph's largest connected part).
    links : GeoDataFrame
        Layer ``bike_links`` (LineString along the streets): ``from``, ``to``
        (node ids), ``length_m`` (routed), ``straight_m``, ``detour``
        (``length_m / straight_m``), ``bike_cost`` (the routing cost).
    network : GeoDataFrame
        Layer ``bike_network``: the links dissolved into one MultiLineString,
        with ``length_m`` (each street counted once).
    metrics : dict
        The chosen design's metrics (see :func:`design_network`).
    comparison : DataFrame
        The same metrics for each of :data:`LINKS`, side by side (rows).
    baseline_links : dict of GeoDataFrame
        ``bike_links`` of the other two link rules.
    simplification : Simplification
        The GNG2D run behind the key nodes.
    roads : RoadNetwork
        The street network the links follow.
    """

    nodes: gpd.GeoDataFrame
    links: gpd.GeoDataFrame
    network: gpd.GeoDataFrame
    metrics: dict[str, Any]
    comparison: pd.DataFrame
    baseline_links: dict[str, gpd.GeoDataFrame] = field(repr=False)
    simplification: Simplification = field(repr=False)
    roads: RoadNetwork = field(repr=False)

    def to_gdfs(self, *, baselines: bool = False) -> dict[str, gpd.GeoDataFrame]:
        """Layers ``bike_nodes``, ``bike_links``, ``bike_network`` (and ``bike_links_<rule>`` of the baselines)."""
        layers = {"bike_nodes": self.nodes, "bike_links": self.links, "bike_network": self.network}
        if baselines:
            layers.update({f"bike_links_{name}": links for name, links in self.baseline_links.items()})
        return layers

    def to_file(self, path: str | PathLike[str], *, driver: str | None = None, overwrite: bool = False,
                baselines: bool = False) -> list[str]:
        """Write the layers (see :func:`urbangng.output.export.write_layers`); returns the paths written."""
        from urbangng.output.export import write_layers

        return write_layers(self.to_gdfs(baselines=baselines), path, driver=driver, overwrite=overwrite)

    def plot(self, ax: Axes | None = None) -> Axes:
        """The streets faint, the bike network on top, the key nodes sized by weight.

        North up, in metres, with a legend and a scale bar.
        """
        from urbangng.output.palette import NODES, ORIGINAL, SIMPLIFIED
        from urbangng.output.plot import get_axes, legend, marker_sizes, metric_axes

        ax = get_axes(ax)
        self.roads.streets.plot(ax=ax, color=ORIGINAL, linewidth=0.4, alpha=0.7)
        self.links.plot(ax=ax, color=SIMPLIFIED, linewidth=2.0)
        weight = self.nodes["weight"] / max(float(self.nodes["weight"].max()), 1e-12)
        size = marker_sizes(self.nodes.get_coordinates().to_numpy(), ax, largest=12.0, scale=weight.to_numpy())
        self.nodes.plot(ax=ax, color=NODES, markersize=size, edgecolor="black", linewidth=0.4, zorder=3)
        legend(ax, [("streets", "line", ORIGINAL), ("bike link, along the streets", "line", SIMPLIFIED),
                    ("key node, sized by weight", "point", NODES)])
        metric_axes(ax, self.nodes.crs.name)
        m = self.metrics
        ax.set_title(f"{len(self.nodes)} key nodes, {m['length_km']:.1f} km of bike network ({m['link']})")
        return ax


def _street_weight(name: str, value: Any) -> None:
    weight_spec("weight of a road network", value, arrays=False,
                what="'road_class', the name of a numeric edge attribute or None",
                hint="set the values as an edge attribute of roads.graph first")


def _buildings(name: str, value: Any) -> None:
    if value is not None:
        check_layer(value, name, wanted="a GeoDataFrame of polygons (building footprints or parcels)",
                    loader="urbangng.load_buildings")


def _network_after(values: dict[str, Any]) -> None:
    """The node count with GNG2D's parameters, and few enough key nodes that their pairs fit the memory."""
    gng_run("n_nodes")(values)
    n_nodes = values["n_nodes"]
    k = int(n_nodes)
    fit = int(np.sqrt(resources.memory_budget() / resources.NETWORK_BYTES_PER_PAIR))
    resources.require_memory(
        float(k) * k * resources.NETWORK_BYTES_PER_PAIR,
        subject=f"n_nodes={k} key nodes would be linked and measured over {resources.format_count(k * (k - 1) / 2)} "
                "pairs of them",
        fix=f"ask for at most {fit:,} key nodes",
    )


@constrained(weight=Rule(_street_weight, str), link=Choice(LINKS, what=f"one of {', '.join(LINKS)}"),
             max_link_m=Number(float, low=0.0, low_open=True, none=True, what="a positive distance in metres"),
             buildings=Rule(_buildings, str), after=_network_after)
def design_network(
    roads: RoadNetwork,
    n_nodes: int,
    *,
    weight: str | None = "road_class",
    link: Literal["mesh", "mst", "greedy_triangulation"] = "mesh",
    max_link_m: float | None = None,
    buildings: gpd.GeoDataFrame | None = None,
    random_state: int | np.random.Generator | None = None,
    progress: bool = False,
    **gng_params: Any,
) -> BikeNetwork:
    """A bike network over a street graph: GNG2D key nodes joined along real streets.

    Parameters
    ----------
    roads : RoadNetwork
        The streets, from :func:`urbangng.load_roads` (projected).
    n_nodes : int
        Number of key nodes, 3 <= n_nodes < the number of street nodes, and
        few enough that every pair of them (about 64 bytes each) and a table
        of their distances to every street node fit the memory. Each
        snaps to the nearest street node with a street open to bikes (not
        only motorways); key nodes that snap to the same street node are
        merged (logged).
    weight : "road_class", column or None
        Importance of a street for the key nodes: ``"road_class"``
        (:data:`urbangng.mesh.layers.ROAD_CLASS_WEIGHTS`: motorway 6 ... residential
        1, paths 0.5, each street's weight shared by its two end nodes, so
        big junctions of main roads weigh the most), a numeric edge
        attribute, or None (every junction alike).
    link : {"mesh", "mst", "greedy_triangulation"}
        Which key nodes to join: the edges of the GNG2D simplified mesh (joined
        by their shortest spanning-tree edges where the mesh falls apart), their
        Euclidean minimum spanning tree, or their greedy triangulation (Szell
        et al. 2022). All three are computed; this one is the result, the
        others are its ``comparison`` and ``baseline_links``.
    max_link_m : float, optional
        Leave out links whose end points are farther apart than this (straight).
    buildings : GeoDataFrame, optional
        Buildings, for the share of them within 300 m of the network.
    random_state : int, Generator or None
        Seed: the same seed gives the same network.
    progress : bool
        Show a progress bar during training.
    **gng_params
        Other :class:`urbangng.GNG2D` parameters.

    Every parameter is checked first, before the streets are looked at
    (:func:`check_network_parameters`).

    Returns
    -------
    BikeNetwork
        Its ``metrics``: ``link``, ``n_nodes``, ``n_street_parts`` (parts of
        the street graph holding key nodes: links stay within a part, so the
        network is connected wherever the street graph is), ``n_links``,
        ``n_unrouted`` (links with no street path; 0, since links stay
        within a part of the bikeable street graph), ``n_across_parts`` (mesh
        edges left out because their ends lie in different parts),
        ``length_km`` (the dissolved network), ``n_components`` (connected
        parts of the network, key nodes with no link each one),
        ``coverage_km2`` (area within 300 m of the network, on a 20 m
        raster),
        ``coverage_share`` (of the area within 300 m of any street),
        ``buildings_within_300m`` (share, when ``buildings`` are given),
        ``directness`` (mean over the links of straight / routed length) and
        ``efficiency`` (global efficiency as in Szell et al., after Latora and
        Marchiori: over all pairs of key nodes, the sum of 1 / distance on the
        network over the sum of 1 / straight distance; a pair the network does
        not join adds 0).

    Examples
    --------
    >>> from urbangng import datasets, load_roads
    >>> from urbangng.domains import design_network
    >>> roads = load_roads(datasets.get_path("leeds"))
    >>> net = design_network(roads, 8, random_state=0)
    >>> list(net.comparison.index)
    ['mesh', 'mst', 'greedy_triangulation']
    """
    import geopandas as gpd
    import pandas as pd

    from urbangng.mesh.layers import mesh_from
    from urbangng.simplification import simplify

    check_roads(roads)
    centroids = None
    if buildings is not None:
        from urbangng.domains._catchments import feature_layer

        b = feature_layer(buildings, "buildings").to_crs(roads.crs)
        centroids = np.asarray(shapely.centroid(np.asarray(b.geometry.values)))
    streets = street_arrays(roads)
    grid = _cover_grid(streets)
    _check_network_memory(int(n_nodes), len(streets.xy), grid)
    mesh = mesh_from(roads, weight=weight)
    result = simplify(mesh, n_nodes, random_state=random_state, progress=progress, **gng_params)

    keys = _key_nodes(streets, result)
    candidates, n_across = _candidate_links(result, keys, max_link_m)
    routes = _route(streets, keys.street, np.unique(np.concatenate(list(candidates.values())), axis=0))
    edge_of = streets.edge_index()
    near_streets = grid.covered_area(streets.geometry)
    designs, rows = {}, {}
    for name, pairs in candidates.items():
        links, used_edges = _links_layer(streets, edge_of, keys.xy, pairs, routes)
        metrics = _metrics(streets, keys.street, keys.xy, links, used_edges, grid, near_streets, centroids)
        designs[name], rows[name] = links, {"link": name, "n_nodes": keys.k,
                                            "n_street_parts": len(np.unique(keys.group)), **metrics}
    for name in rows:  # the baselines are built within parts: nothing of theirs is left out
        rows[name]["n_across_parts"] = n_across if name == "mesh" else 0
    links = designs[link]
    k, key_of = keys.k, keys.of
    node_gdf = gpd.GeoDataFrame(
        {"node_id": np.arange(k), "osmid": streets.osmid[keys.street], "weight": keys.weight,
         "degree": np.bincount(np.r_[links["from"], links["to"]].astype(np.int64), minlength=k),
         "snap_m": np.bincount(key_of, weights=keys.snap_m, minlength=k) / np.bincount(key_of, minlength=k),
         "main_component": ~keys.off_main},
        geometry=shapely.points(keys.xy), crs=roads.crs)
    dissolved = shapely.line_merge(shapely.union_all(np.asarray(links.geometry.values))) if len(links) else \
        shapely.MultiLineString()
    if dissolved.geom_type == "LineString":  # one geometry type for the layer
        dissolved = shapely.MultiLineString([dissolved])
    network = gpd.GeoDataFrame({"link": [link], "length_m": [rows[link]["length_km"] * 1000]},
                               geometry=[dissolved], crs=roads.crs)
    metrics = dict(rows[link])
    comparison = pd.DataFrame.from_dict(rows, orient="index").drop(columns="link")
    return BikeNetwork(node_gdf, links, network, metrics, comparison,
                       {name: d for name, d in designs.items() if name != link}, result, roads)


@dataclass(frozen=True)
class _KeyNodes:
    """GNG2D's nodes snapped to the street nodes a cyclist can use, and the parts of the street graph they are in."""

    street: NDArray[np.int64]  # each key node's street node
    of: NDArray[np.int64]  # each GNG2D node's key node
    xy: NDArray[np.float64]
    weight: NDArray[np.float64]
    snap_m: NDArray[np.float64]  # each GNG2D node's distance to its street node
    group: NDArray[np.int64]  # each key node's part of the street graph
    off_main: NDArray[np.bool_]  # in a part cut off from the largest

    @property
    def k(self) -> int:
        """How many key nodes."""
        return len(self.street)


def _key_nodes(streets: Streets, result: Simplification) -> _KeyNodes:
    """Each GNG2D node snapped to the nearest street node a cyclist can use; two on one street node are one.

    A usable street node has a street that is not closed to bikes. The parts of
    the street graph are as a cyclist rides it: closed streets (motorways) do
    not join; a key node outside the largest part is warned of.
    """
    cost_graph = streets.matrix(streets.cost)
    bikeable = np.flatnonzero(np.diff(cost_graph.indptr) + np.diff(cost_graph.tocsc().indptr) > 0)
    if len(bikeable) == 0:
        raise DataError("every street of the network is closed to bikes (motorways): give a network with others")
    snap_m, nearest_bikeable = cKDTree(streets.xy[bikeable]).query(result.nodes)
    street_node = bikeable[nearest_bikeable]
    key_street, key_of = np.unique(street_node, return_inverse=True)
    if len(key_street) < len(result.nodes):
        warn(f"{len(result.nodes) - len(key_street)} key node(s) snapped to the street node of another: "
             f"{len(key_street)} distinct key nodes of the {len(result.nodes)} asked; ask for fewer nodes to "
             "get as many distinct ones", logger=log)
    _, part = connected_components(cost_graph, directed=False)
    main = part == np.bincount(part).argmax()
    off_main = ~main[key_street]
    if off_main.any():
        warn(f"{int(off_main.sum())} key node(s) lie in a part of the street graph cut off from its largest "
             "part: they are linked only within their part; give a street network whose parts join "
             "(a larger extract, or the missing streets) to link them", logger=log)
    weights = result.simplified.weights if result.simplified.weights is not None else np.ones(len(result.nodes))
    return _KeyNodes(key_street, key_of, streets.xy[key_street],
                     np.bincount(key_of, weights=weights, minlength=len(key_street)), snap_m, part[key_street],
                     off_main)


def _candidate_links(result: Simplification, keys: _KeyNodes, max_link_m: float | None
                     ) -> tuple[dict[str, NDArray[np.int64]], int]:
    """The key-node pairs of each link rule, within the parts of the street graph, and how many mesh links cross.

    Across parts no street path exists, so links stay within a part; with
    ``max_link_m``, longer pairs are left out.
    """
    mesh_pairs = mesh_links(result.simplified.edges, keys.of, keys.xy)
    n_across = int((keys.group[mesh_pairs[:, 0]] != keys.group[mesh_pairs[:, 1]]).sum())
    candidates = {
        "mesh": mesh_links(result.simplified.edges, keys.of, keys.xy, keys.group),
        "mst": mst_links(keys.xy, keys.group),
        "greedy_triangulation": greedy_triangulation_links(keys.xy, max_link_m, keys.group),
    }
    if max_link_m is not None:
        for name, pairs in candidates.items():
            candidates[name] = pairs[np.hypot(*(keys.xy[pairs[:, 0]] - keys.xy[pairs[:, 1]]).T) <= max_link_m]
    return candidates, n_across


#: Every parameter of :func:`design_network` checked without the streets, as a call would check them.
check_network_parameters = parameter_check(design_network, "check_network_parameters")


def _check_network_memory(k: int, n_streets: int, grid: _Raster) -> None:
    """The key-by-street distances of the efficiency metric, and the coverage raster, must fit the memory."""
    per_key = n_streets * 8  # one float64 distance per street node
    resources.require_memory(
        float(k) * per_key,
        subject=f"n_nodes={k} key nodes over {n_streets:,} street nodes need a {k:,} x {n_streets:,} table of "
                "network distances",
        fix=f"ask for at most {max(int(resources.memory_budget() // per_key), 3):,} key nodes",
    )
    rows, cols = grid.shape
    resources.require_memory(
        float(rows) * cols * resources.COVER_BYTES_PER_CELL,
        subject=f"the streets span {cols * COVER_CELL_M / 1000:.1f} x {rows * COVER_CELL_M / 1000:.1f} km, so the "
                f"coverage raster of {COVER_CELL_M:g} m cells has {resources.format_count(float(rows) * cols)} cells",
        fix="design the network district by district (load_roads of a smaller extract or area)",
        error=DataError,
    )


@staged("routing")
def _route(streets: Streets, key_street: NDArray[np.int64], pairs: NDArray[np.int64],
           batch: int = 32) -> dict[tuple[int, int], NDArray[np.int64] | None]:
    """Key pair -> the street nodes of its cheapest path (bike cost), None when there is none.

    Dijkstra from each pair's first key node, a batch of sources at a time.
    """
    graph = streets.matrix(streets.cost)
    out: dict[tuple[int, int], NDArray[np.int64] | None] = {}
    sources = np.unique(pairs[:, 0])
    for start in range(0, len(sources), batch):
        chunk = sources[start:start + batch]
        dist, pred = dijkstra(graph, directed=False, indices=key_street[chunk], return_predecessors=True)
        row_of = {int(s): r for r, s in enumerate(chunk)}
        for a, b in pairs[np.isin(pairs[:, 0], chunk)]:
            r, target = row_of[int(a)], key_street[b]
            if not np.isfinite(dist[r, target]):
                out[(int(a), int(b))] = None
                continue
            path = [target]
            while path[-1] != key_street[a]:
                path.append(pred[r, path[-1]])
            out[(int(a), int(b))] = np.array(path[::-1], dtype=np.int64)
    return out


def _links_layer(streets: Streets, edge_of: dict[tuple[int, int], int], key_xy, pairs, routes):
    """``bike_links`` of one link rule, and the street edges it uses."""
    import geopandas as gpd

    rows, geoms, used = [], [], set()
    n_unrouted = 0
    for a, b in pairs:
        path = routes[(int(a), int(b))]
        if path is None:
            n_unrouted += 1
            continue
        coords, length, cost = [], 0.0, 0.0
        for p, q in zip(path[:-1], path[1:], strict=True):
            e = edge_of[(min(p, q), max(p, q))]
            used.add(e)
            c = shapely.get_coordinates(streets.geometry[e])
            coords.append(c if p < q else c[::-1])
            length += streets.length[e]
            cost += streets.cost[e]
        line = np.concatenate([coords[0]] + [c[1:] for c in coords[1:]]) if coords else key_xy[[a, a]]
        straight = float(np.hypot(*(key_xy[a] - key_xy[b])))
        rows.append((int(a), int(b), length, straight, length / straight if straight > 0 else 1.0, cost))
        geoms.append(shapely.linestrings(line))
    cols = ["from", "to", "length_m", "straight_m", "detour", "bike_cost"]
    data = {c: [r[i] for r in rows] for i, c in enumerate(cols)}
    links = gpd.GeoDataFrame(data, geometry=gpd.GeoSeries(geoms, crs=streets.crs), crs=streets.crs)
    links = links.astype({"from": np.int64, "to": np.int64, "length_m": float, "straight_m": float,
                          "detour": float, "bike_cost": float})
    links.attrs["n_unrouted"] = n_unrouted
    return links, np.array(sorted(used), dtype=np.int64)


@dataclass(frozen=True, eq=False)
class _Raster:
    """Cells of :data:`COVER_CELL_M` over the streets' bounds grown by :data:`COVER_M`."""

    origin: NDArray[np.float64]
    shape: tuple[int, int]

    def covered_area(self, lines: NDArray[np.object_]) -> float:
        """Area (m²) of the cells whose centre lies within :data:`COVER_M` of a line."""
        from scipy.ndimage import distance_transform_edt

        lines = lines[shapely.length(lines) > 0]  # a street of no length covers nothing its neighbours do not
        if len(lines) == 0:
            return 0.0
        xy = shapely.get_coordinates(shapely.segmentize(lines, COVER_CELL_M / 2))
        col, row = np.floor((xy - self.origin) / COVER_CELL_M).astype(np.int64).T
        free = np.ones(self.shape, bool)
        free[row, col] = False
        distance = distance_transform_edt(free, sampling=COVER_CELL_M)
        return float((distance <= COVER_M).sum() * COVER_CELL_M**2)


def _cover_grid(streets: Streets) -> _Raster:
    lo = streets.xy.min(axis=0) - COVER_M - COVER_CELL_M
    hi = streets.xy.max(axis=0) + COVER_M + COVER_CELL_M
    # Street geometries can bulge past their end nodes: grow the raster to their bounds too.
    bounds = shapely.bounds(streets.geometry)
    lo = np.minimum(lo, bounds[:, :2].min(axis=0) - COVER_M - COVER_CELL_M)
    hi = np.maximum(hi, bounds[:, 2:].max(axis=0) + COVER_M + COVER_CELL_M)
    n_cols, n_rows = np.ceil((hi - lo) / COVER_CELL_M).astype(int)
    return _Raster(lo, (int(n_rows), int(n_cols)))


@staged("network measures")
def _metrics(streets: Streets, key_street, key_xy, links, used_edges, grid, near_streets: float, centroids):
    k = len(key_street)
    on = np.zeros(len(streets.u), bool)
    on[used_edges] = True
    length_m = float(streets.length[on].sum())
    network_graph = streets.matrix(streets.length, keep=on)
    # Parts of the network: street nodes joined by used edges; a key node with no link is a part of its own.
    _, part = connected_components(network_graph, directed=False)
    touched = np.zeros(len(streets.xy), bool)
    touched[streets.u[on]] = touched[streets.v[on]] = True
    touched[key_street] = True
    n_components = len(np.unique(part[touched]))
    coverage = grid.covered_area(streets.geometry[on])
    metrics: dict[str, Any] = {
        "n_links": int(len(links)),
        "n_unrouted": int(links.attrs["n_unrouted"]),
        "length_km": length_m / 1000,
        "n_components": int(n_components),
        "coverage_km2": coverage / 1e6,
        "coverage_share": coverage / near_streets if near_streets > 0 else 0.0,
    }
    if centroids is not None:
        if not on.any():
            metrics["buildings_within_300m"] = 0.0
        else:
            tree = shapely.STRtree(streets.geometry[on])
            near = tree.query(centroids, predicate="dwithin", distance=COVER_M)[0]
            metrics["buildings_within_300m"] = float(len(np.unique(near)) / len(centroids))
    metrics["directness"] = float(np.mean(links["straight_m"] / links["length_m"])) if len(links) else 0.0
    # Global efficiency (Latora and Marchiori, as Szell et al. compute it): the sum of 1 / network
    # distance over every pair of key nodes, over the same sum for straight lines (0 where the
    # network does not join a pair). On the network's own nodes only: the street graph can be far larger.
    nodes = np.flatnonzero(touched)
    local = np.full(len(streets.xy), -1, np.int64)
    local[nodes] = np.arange(len(nodes))
    sub = network_graph[nodes][:, nodes]
    d_net = dijkstra(sub, directed=False, indices=local[key_street])[:, local[key_street]]
    d_straight = np.hypot(*(key_xy[:, None, :] - key_xy[None, :, :]).transpose(2, 0, 1))
    off_diagonal = ~np.eye(k, dtype=bool)
    with np.errstate(divide="ignore"):
        inv_net = np.where(np.isfinite(d_net) & (d_net > 0) & off_diagonal, 1.0 / d_net, 0.0)
        inv_straight = np.where((d_straight > 0) & off_diagonal, 1.0 / d_straight, 0.0)
    metrics["efficiency"] = float(inv_net.sum() / inv_straight.sum()) if inv_straight.sum() > 0 else 0.0
    return metrics
