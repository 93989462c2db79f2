"""Planning uses of GNG2D: simplified meshes -> planning layers and their metrics."""

from urbangng.domains.acupuncture import HotspotResult, StabilityReport, hotspot_stability, hotspots
from urbangng.domains.density import DensityResult, concentration_nodes

__all__ = [
    "DensityResult",
    "HotspotResult",
    "StabilityReport",
    "concentration_nodes",
    "hotspot_stability",
    "hotspots",
]
