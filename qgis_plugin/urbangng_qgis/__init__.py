"""urbangng for QGIS: a Processing provider with one algorithm per planning use of urbangng."""


def classFactory(iface):  # noqa: N802 - QGIS's name
    """The plugin QGIS loads (QGIS calls this by name)."""
    from .plugin import UrbanGNGPlugin

    return UrbanGNGPlugin(iface)
