"""The street graph as arrays: lengths, bike cost factors and speeds, for routing bike links and walking catchments."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy.sparse import coo_matrix

from urbangng._errors import CRSError, DataError, ParameterError
from urbangng.loaders.roads import class_values
from urbangng.loaders.street_graph import tag_values

if TYPE_CHECKING:
    import geopandas as gpd

    from urbangng.loaders.roads import RoadNetwork

__all__ = [
    "BIKE_COST",
]


#: What a metre of street costs a cyclist, by OSM ``highway`` class (``*_link``
#: as its road; unknown classes 1): cycleways and quiet streets are preferred,
#: main roads avoided, motorways closed (infinite). Multiplied by 0.8 where
#: ``maxspeed`` is at most 30 km/h and by 1.5 where it is 60 km/h or more.
BIKE_COST = {
    "cycleway": 0.5, "living_street": 0.7, "residential": 0.8, "path": 0.8, "trail": 0.8, "track": 1.0,
    "service": 1.0, "unclassified": 1.0, "road": 1.0, "pedestrian": 1.2, "footway": 1.5,
    "bridleway": 1.5, "corridor": 1.5, "tertiary": 1.1, "secondary": 1.3, "primary": 1.6,
    "trunk": 3.0, "busway": 3.0, "steps": 5.0, "motorway": np.inf,
}


@dataclass(frozen=True, eq=False)
class Streets:
    """The undirected street graph as arrays: node positions, edges, lengths, costs, geometries."""

    osmid: NDArray[np.int64]
    xy: NDArray[np.float64]
    u: NDArray[np.int64]
    v: NDArray[np.int64]
    length: NDArray[np.float64]
    cost: NDArray[np.float64]
    geometry: NDArray[np.object_]  # from u to v
    crs: Any

    def edge_index(self) -> dict[tuple[int, int], int]:
        """(u, v) with u < v -> the cheapest street between them (the one a cheapest path takes)."""
        index: dict[tuple[int, int], int] = {}
        for e in np.argsort(-self.cost, kind="stable"):  # the cheapest written last
            index[(int(self.u[e]), int(self.v[e]))] = int(e)
        return index

    def matrix(self, values: NDArray[np.float64], keep: NDArray[np.bool_] | None = None):
        keep = np.isfinite(values) if keep is None else keep & np.isfinite(values)
        n = len(self.xy)
        # Parallel streets: the cheapest counts (a COO duplicate would add up, so keep the minimum first).
        order = np.lexsort((values[keep], self.v[keep], self.u[keep]))
        u, v, w = self.u[keep][order], self.v[keep][order], values[keep][order]
        first = np.r_[True, (u[1:] != u[:-1]) | (v[1:] != v[:-1])][:len(u)]
        return coo_matrix((w[first], (u[first], v[first])), shape=(n, n)).tocsr()


def street_arrays(roads: RoadNetwork) -> Streets:
    """The undirected street graph of ``roads`` as arrays (each street once, stored with u < v)."""
    # Cyclists ride both ways: the streets are taken undirected (RoadNetwork.streets, a
    # two-way street once), each geometry running from its u.
    nodes, edges = roads.nodes, roads.streets
    osmid = nodes.index.to_numpy()
    u = nodes.index.get_indexer(edges["u"])
    v = nodes.index.get_indexer(edges["v"])
    length = edges["length"].to_numpy(dtype=np.float64)
    geometry = np.asarray(edges.geometry.values).copy()
    xy = nodes[["x", "y"]].to_numpy(dtype=np.float64)
    # Store each edge with u < v, so that a path step (a, b) finds it either way.
    swap = u > v
    u, v = np.where(swap, v, u), np.where(swap, u, v)
    geometry[swap] = shapely.reverse(geometry[swap])
    return Streets(osmid, xy, u, v, length, length * _bike_factor(edges), geometry, roads.crs)


def _bike_factor(edges: gpd.GeoDataFrame) -> NDArray[np.float64]:
    """:data:`BIKE_COST` of each street (the dearest class of a merged one) times its speed factor."""
    factor = class_values(edges["highway"], BIKE_COST) if "highway" in edges else np.ones(len(edges))
    if "maxspeed" in edges:
        speed = edges["maxspeed"].map(_speed_kmh).to_numpy(dtype=np.float64)
        factor = factor * np.where(speed <= 30, 0.8, np.where(speed >= 60, 1.5, 1.0))
    return factor


def _speed_kmh(value: Any) -> float:
    """An OSM ``maxspeed`` in km/h (the highest of a list; mph converted), NaN if not a number."""
    values = tag_values(value)
    best = np.nan
    for v in values:
        text = str(v).strip().lower()
        scale = 1.609344 if text.endswith("mph") else 1.0
        try:
            best = np.fmax(best, float(text.removesuffix("mph").strip()) * scale)
        except ValueError:
            continue
    return float(best)


def check_roads(roads: Any, name: str = "roads") -> None:
    """A RoadNetwork from :func:`urbangng.load_roads`, in a metric CRS, with streets; else a clear error."""
    import networkx as nx

    from urbangng.loaders.roads import RoadNetwork

    if isinstance(roads, nx.MultiDiGraph):
        raise ParameterError(f"{name} must be a RoadNetwork: pass load_roads(graph), which projects an osmnx "
                             "graph to its UTM zone")
    if not isinstance(roads, RoadNetwork):
        raise ParameterError(f"{name} must be a RoadNetwork from load_roads, got {type(roads).__name__}")
    crs = roads.graph.graph.get("crs")
    from pyproj import CRS

    if crs is None or not CRS.from_user_input(crs).is_projected:
        raise CRSError(f"the street graph is in {crs or 'no CRS'}, not a metric CRS: load it with load_roads "
                       "(which projects it) or ox.project_graph it first")
    if roads.graph.number_of_edges() == 0:
        raise DataError("the street network has no edges: check network_type (e.g. 'all' instead of 'bike')")
