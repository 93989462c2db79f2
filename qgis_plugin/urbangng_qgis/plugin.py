"""The plugin: registers the Processing provider, and says how to install urbangng when it cannot be run."""

from qgis.core import Qgis, QgsApplication

from .command import command, install_hint
from .provider import UrbanGNGProvider


class UrbanGNGPlugin:
    """Adds the "urbangng" Processing provider (also under qgis_process, which calls initProcessing)."""

    def __init__(self, iface):
        self.iface = iface
        self.provider = None

    def initProcessing(self):  # noqa: N802 - QGIS's name
        self.provider = UrbanGNGProvider()
        QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):  # noqa: N802 - QGIS's name
        self.initProcessing()
        if command() is None and self.iface is not None:
            self.iface.messageBar().pushMessage("urbangng", install_hint(), level=Qgis.Warning, duration=0)

    def unload(self):
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
