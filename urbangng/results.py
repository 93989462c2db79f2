"""What every urbangng result offers: its layers, written to files or shown on a web map.

A result (a :class:`~urbangng.Simplification`, a density, hotspot, bike or
Wi-Fi result) says what its layers are, in :meth:`LayeredResult.to_gdfs`; the
rest of the protocol follows from that. The writer (:mod:`urbangng.output.export`)
and the web map (:mod:`urbangng.output.plot`) are reached only when called, as
geopandas' ``GeoDataFrame.to_file`` reaches its ``io.file`` writer: a result
is made, compared and kept without either being imported.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from os import PathLike
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import folium
    import geopandas as gpd

__all__ = ["LayeredResult"]


class LayeredResult(ABC):
    """What every urbangng result offers once it has :meth:`to_gdfs`: files and a web map of its layers."""

    @abstractmethod
    def to_gdfs(self) -> dict[str, gpd.GeoDataFrame]:
        """The result's layers, name -> GeoDataFrame, in drawing order."""

    def to_file(self, path: str | PathLike[str], *, driver: str | None = None, overwrite: bool = False) -> list[str]:
        """Write the layers of :meth:`to_gdfs` (:func:`urbangng.write_layers`, styles included); the paths written."""
        from urbangng.output.export import write_layers

        return write_layers(self.to_gdfs(), path, driver=driver, overwrite=overwrite)

    def explore(self, **kwargs: Any) -> folium.Map:
        """An interactive web map of the layers (:func:`urbangng.output.plot.explore`; needs ``urbangng[maps]``)."""
        from urbangng.output.plot import explore

        return explore(self.to_gdfs(), **kwargs)
