"""GNG2D training phase: the public estimator and its numba kernels."""

from urbangng.gng.estimator import GNG2D

__all__ = ["GNG2D"]
