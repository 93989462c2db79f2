from __future__ import annotations

import numpy as np
import pytest

from urbangng import TriangleMesh, datasets

UTM33N = 32633


@pytest.fixture(scope="session")
def bubenec_path():
    return datasets.get_path("bubenec")


@pytest.fixture
def uniform_mesh():
    """2,000 uniform points in a 1 km square, Delaunay-triangulated."""
    pts = np.random.default_rng(7).random((2000, 2)) * 1000.0
    return TriangleMesh.from_points(pts, crs=UTM33N)


def two_squares(n_big: int = 4000, n_small: int = 1000, gap: float = 1000.0, seed: int = 3):
    """Two uniform squares of equal point density (sides 200 m and 100 m), ``gap`` apart."""
    rng = np.random.default_rng(seed)
    big = rng.random((n_big, 2)) * 200.0
    small = rng.random((n_small, 2)) * 100.0 + [200.0 + gap, 0.0]
    return np.concatenate([big, small])
