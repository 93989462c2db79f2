"""Real city samples bundled with urbangng, and a synthetic city of any size.

Licences and sources of the samples: ``data_samples/NOTICE.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from urbangng._errors import ParameterError

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["names", "describe", "get_path", "synthetic_city"]

# name -> (main file, inside data_samples; one line on what it is)
_SAMPLES = {
    "bubenec": (
        "bubenec.gpkg",
        "Bubeneč, Prague: GeoPackage layers buildings, streets, plots (cadastral parcels), tessellation; "
        "Web Mercator. momepy datasets (BSD-3); buildings © OpenStreetMap contributors (ODbL)",
    ),
    "helsinki": (
        "helsinki.osm.pbf",
        "central Helsinki, OpenStreetMap PBF (2020): streets, ~500 buildings, land use. "
        "© OpenStreetMap contributors (ODbL)",
    ),
    "leeds": (
        "leeds-its.osm.pbf",
        "around ITS Leeds, UK, OpenStreetMap PBF: 184 highway ways, 80 buildings. "
        "© OpenStreetMap contributors (ODbL)",
    ),
    "west-oakland": (
        "west-oakland.osm.bz2",
        "West Oakland, USA, OpenStreetMap XML (bz2): a small street network, 23 buildings. "
        "© OpenStreetMap contributors (ODbL)",
    ),
    "catastro-tenerife": (
        "catastro_tenerife/cons.shp",
        "San Cristóbal de La Laguna, Tenerife: Spanish Catastro building parts (cons.shp, 1,196, with "
        "currentUse, dwellings, lev_above) and INSPIRE building/buildingpart GML beside it; UTM 28N. "
        "Fuente: Dirección General del Catastro",
    ),
}


def _sample_dir() -> Path:
    here = Path(__file__).resolve().parent
    # Installed wheel: urbangng/data_samples/; source checkout: ../data_samples/.
    for candidate in (here / "data_samples", here.parent / "data_samples"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError("the bundled data_samples folder is missing from this installation")


def names() -> list[str]:
    """Names of the bundled samples."""
    return sorted(_SAMPLES)


def describe(name: str) -> str:
    """One line on what a sample holds and where it comes from."""
    return _SAMPLES[_check(name)][1]


def get_path(name: str) -> Path:
    """Path of a bundled sample's main file (companion files lie beside it).

    Examples
    --------
    >>> from urbangng import datasets
    >>> datasets.get_path("bubenec").name
    'bubenec.gpkg'
    """
    return _sample_dir() / _SAMPLES[_check(name)][0]


def _check(name: str) -> str:
    if name not in _SAMPLES:
        raise ParameterError(f"unknown sample {name!r}; available: {', '.join(names())}")
    return name


# ------------------------------------------------------------ synthetic city
#: The synthetic city lies in ETRS89 / UTM 30N around the centre of Elx (Elche), Spain.
SYNTHETIC_CRS = "EPSG:25830"
_CENTRE = np.array([701_500.0, 4_238_500.0])
_HALF_SIZE = 6_000.0  # metres: a 12 km x 12 km square


def synthetic_city(n_points: int, *, seed: int = 0) -> gpd.GeoDataFrame:
    """A reproducible synthetic city of ``n_points`` building points, in metres.

    A 12 km x 12 km square in ETRS89 / UTM 30N (EPSG:25830): a dense centre
    (45% of the points, Gaussian, 700 m spread), five sub-centres (35%, 250-450
    m spreads) and a sparse background (20%, uniform). It has holes a mesh must
    keep: a river crossing the whole city, 120 m wide and meandering, and three
    round parks of 300-450 m radius, with no point inside any of them.

    Parameters
    ----------
    n_points : int
        Number of points, >= 1.
    seed : int
        Random seed: the same seed gives the same city.

    Returns
    -------
    GeoDataFrame
        Points with ``floor_area_m2`` (log-normal, larger in the centre), in
        EPSG:25830.

    Examples
    --------
    >>> from urbangng import datasets
    >>> city = datasets.synthetic_city(10_000, seed=1)
    >>> len(city), city.crs.to_epsg()
    (10000, 25830)
    """
    import geopandas as gpd
    import shapely

    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 1:
        raise ParameterError(f"n_points must be a positive integer, got {n_points!r}")
    rng = np.random.default_rng(seed)
    sub_centres = rng.uniform(-3_800, 3_800, (5, 2))
    sub_spread = rng.uniform(250, 450, 5)
    parks = np.column_stack([rng.uniform(-3_000, 3_000, (3, 2)), rng.uniform(300, 450, 3)])
    kept: list[np.ndarray] = []
    n_kept = 0
    while n_kept < n_points:
        batch = max(1024, int(1.3 * (n_points - n_kept)))
        kind = rng.choice(3, size=batch, p=[0.45, 0.35, 0.20])
        xy = rng.uniform(-_HALF_SIZE, _HALF_SIZE, (batch, 2))  # background
        centre = kind == 0
        xy[centre] = rng.normal(size=(centre.sum(), 2)) * 700.0
        sub = kind == 1
        which = rng.integers(0, 5, sub.sum())
        xy[sub] = sub_centres[which] + rng.normal(size=(sub.sum(), 2)) * sub_spread[which, None]
        inside = (np.abs(xy) < _HALF_SIZE).all(axis=1)
        river = np.abs(xy[:, 1] - _river_y(xy[:, 0])) < 60.0
        in_park = ((xy[:, None, :] - parks[None, :, :2]) ** 2).sum(axis=2) < parks[None, :, 2] ** 2
        keep = inside & ~river & ~in_park.any(axis=1)
        kept.append(xy[keep])
        n_kept += int(keep.sum())
    xy = np.concatenate(kept)[:n_points]
    distance = np.hypot(xy[:, 0], xy[:, 1])
    floor_area = rng.lognormal(mean=np.log(400.0), sigma=0.6, size=n_points) * (1.0 + 3.0 * np.exp(-distance / 1500))
    return gpd.GeoDataFrame(
        {"floor_area_m2": floor_area},
        geometry=shapely.points(xy + _CENTRE),
        crs=SYNTHETIC_CRS,
    )


def _river_y(x: np.ndarray) -> np.ndarray:
    """The river's centre line, relative to the city centre: west to east, meandering."""
    return 1_200.0 + 400.0 * np.sin(x / 1_100.0)
