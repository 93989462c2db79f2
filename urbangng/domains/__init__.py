"""Planning uses of GNG2D: simplified meshes -> planning layers and their metrics.

Each name is imported from its module on first use (PEP 562), so one use
does not load the others.
"""

from typing import TYPE_CHECKING

from urbangng._lazy import lazy_names

if TYPE_CHECKING:
    from urbangng.domains.acupuncture import (
        HotspotResult,
        StabilityReport,
        check_hotspot_parameters,
        check_stability_parameters,
        hotspot_stability,
        hotspots,
    )
    from urbangng.domains.bikepaths import BikeNetwork, check_network_parameters, design_network
    from urbangng.domains.density import DensityResult, check_concentration_parameters, concentration_nodes
    from urbangng.domains.wifi import AccessPoints, check_access_point_parameters, site_access_points

__all__ = [
    "AccessPoints",
    "site_access_points",
    "BikeNetwork",
    "design_network",
    "DensityResult",
    "HotspotResult",
    "StabilityReport",
    "concentration_nodes",
    "hotspot_stability",
    "hotspots",
    "check_access_point_parameters",
    "check_concentration_parameters",
    "check_hotspot_parameters",
    "check_network_parameters",
    "check_stability_parameters",
]

#: Public name -> the module it lives in.
_LAZY = {
    "HotspotResult": "urbangng.domains.acupuncture",
    "StabilityReport": "urbangng.domains.acupuncture",
    "check_hotspot_parameters": "urbangng.domains.acupuncture",
    "check_stability_parameters": "urbangng.domains.acupuncture",
    "hotspot_stability": "urbangng.domains.acupuncture",
    "hotspots": "urbangng.domains.acupuncture",
    "BikeNetwork": "urbangng.domains.bikepaths",
    "check_network_parameters": "urbangng.domains.bikepaths",
    "design_network": "urbangng.domains.bikepaths",
    "DensityResult": "urbangng.domains.density",
    "check_concentration_parameters": "urbangng.domains.density",
    "concentration_nodes": "urbangng.domains.density",
    "AccessPoints": "urbangng.domains.wifi",
    "check_access_point_parameters": "urbangng.domains.wifi",
    "site_access_points": "urbangng.domains.wifi",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())
