"""Planning uses of GNG2D: simplified meshes -> planning layers and their metrics."""

from urbangng.domains.density import DensityResult, concentration_nodes

__all__ = ["DensityResult", "concentration_nodes"]
