"""Readers that turn files into clean, projected GeoDataFrames."""

from urbangng.loaders.polygons import load_buildings, load_parcels
from urbangng.loaders.vector import read_layer

__all__ = ["read_layer", "load_buildings", "load_parcels"]
