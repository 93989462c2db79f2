"""Planning uses of GNG2D: simplified meshes -> planning layers and their metrics."""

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
