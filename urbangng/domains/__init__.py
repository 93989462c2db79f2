"""Planning uses of GNG2D: simplified meshes -> planning layers and their metrics."""

from urbangng.domains.acupuncture import HotspotResult, StabilityReport, hotspot_stability, hotspots
from urbangng.domains.bikepaths import BikeNetwork, design_network
from urbangng.domains.density import DensityResult, concentration_nodes
from urbangng.domains.wifi import AccessPoints, site_access_points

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
]
