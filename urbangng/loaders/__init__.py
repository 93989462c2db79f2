"""Readers that turn files into clean, projected 2-D GeoDataFrames and street graphs.

Each name is imported from its module on first use (PEP 562), so that a module
that needs one loader (or only the CRS rules of ``projection``) does not load
them all.
"""

from typing import TYPE_CHECKING

from urbangng._lazy import lazy_names

if TYPE_CHECKING:
    from urbangng.loaders.buildings import load_buildings
    from urbangng.loaders.corridors import load_barriers
    from urbangng.loaders.polygons import load_area, load_parcels
    from urbangng.loaders.roads import RoadNetwork, load_roads, undirected_streets
    from urbangng.loaders.sources import BuildingSources, building_sources
    from urbangng.loaders.vector import read_layer

__all__ = ["read_layer", "load_area", "load_buildings", "load_parcels", "load_roads", "load_barriers", "RoadNetwork",
           "undirected_streets", "BuildingSources", "building_sources"]

#: Public name -> the module it lives in.
_LAZY = {
    "read_layer": "urbangng.loaders.vector",
    "load_area": "urbangng.loaders.polygons",
    "load_buildings": "urbangng.loaders.buildings",
    "load_parcels": "urbangng.loaders.polygons",
    "load_roads": "urbangng.loaders.roads",
    "load_barriers": "urbangng.loaders.corridors",
    "RoadNetwork": "urbangng.loaders.roads",
    "undirected_streets": "urbangng.loaders.roads",
    "BuildingSources": "urbangng.loaders.sources",
    "building_sources": "urbangng.loaders.sources",
}

__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())
