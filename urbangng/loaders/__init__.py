"""Readers that turn files into clean, projected GeoDataFrames."""

from urbangng.loaders.vector import read_layer

__all__ = ["read_layer"]
