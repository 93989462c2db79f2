from __future__ import annotations

import numpy as np
import pytest

from urbangng import TriangleMesh, datasets

UTM33N = 32633


@pytest.fixture(scope="session")
def bubenec_path():
    return datasets.get_path("bubenec")


@pytest.fixture(scope="session")
def helsinki_roads():
    """The street network of the bundled Helsinki extract, loaded once: tests only read it."""
    from urbangng import load_roads

    return load_roads(datasets.get_path("helsinki"))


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


def square_footprints(centres, size: float = 10.0, crs=UTM33N, **columns):
    """Square building footprints of side ``size`` around ``centres``, with ``floor_area_m2``.

    ``levels`` (a column) multiplies the floor area; it is 1 when not given.
    """
    import geopandas as gpd
    import shapely

    c = np.asarray(centres, dtype=float)
    boxes = shapely.box(*(c - size / 2).T, *(c + size / 2).T)
    gdf = gpd.GeoDataFrame(columns, geometry=boxes, crs=crs)
    gdf["floor_area_m2"] = shapely.area(boxes) * gdf.get("levels", 1)
    return gdf


@pytest.fixture(scope="module")
def town():
    """A dense block of flats (8 dwellings each) beside sparse houses (1 each), 1 km apart."""
    rng = np.random.default_rng(4)
    flats = rng.random((400, 2)) * 300
    houses = rng.random((150, 2)) * 900 + [1300, 0]
    return square_footprints(np.concatenate([flats, houses]), size=8,
                             dwellings=np.r_[np.full(400, 8.0), np.ones(150)])


def grid_centres(side: float = 600.0, step: float = 20.0):
    """Centres of a regular grid over a ``side`` x ``side`` square from the origin."""
    xs, ys = np.meshgrid(np.arange(0, side, step), np.arange(0, side, step))
    return np.column_stack([xs.ravel(), ys.ravel()])


def spatial_layers(path) -> dict[str, str]:
    """Layer name -> geometry type of the layers with geometry (the style table has none)."""
    import pyogrio

    return {str(name): str(kind) for name, kind in pyogrio.list_layers(path) if kind is not None}


def batch_case_file(output: str, path: str, sources: str) -> str:
    """A case file of one density analysis per file of ``sources`` (a ``[batch]`` line), its input ``path``."""
    return (f'[study]\nname = "Towns"\noutput = "{output}"\nseed = 0\n\n'
            f'[inputs.homes]\npath = "{path}"\nlayer = "buildings"\nkind = "buildings"\n\n'
            f'[batch]\ninput = "homes"\n{sources}\n\n'
            '[[analyses]]\ntype = "density"\ninput = "homes"\nn_nodes = 5\n')
