"""Bundled samples and the synthetic city."""

from __future__ import annotations

import numpy as np
import pyogrio
import pytest
import shapely

from urbangng import ParameterError, TriangleMesh, datasets
from urbangng.faces.cli import main


def test_every_sample_is_there_and_readable():
    assert datasets.names() == ["bubenec", "catastro-tenerife", "helsinki", "leeds", "west-oakland"]
    for name in datasets.names():
        path = datasets.get_path(name)
        assert path.is_file() and path.stat().st_size > 1000, name
        assert datasets.describe(name)
    # The vector samples GDAL reads directly (the OSM files are for the road loaders).
    assert {str(n) for n, _ in pyogrio.list_layers(datasets.get_path("bubenec"))} >= {"buildings", "streets", "plots"}
    cons = pyogrio.read_info(datasets.get_path("catastro-tenerife"))
    assert cons["features"] == 1196 and "dwellings" in cons["fields"]
    assert (datasets.get_path("catastro-tenerife").parent / "buildingpart.gml").is_file()


def test_every_sample_has_a_licence_notice():
    notice = (datasets.get_path("bubenec").parent / "NOTICE.md").read_text()
    for name in datasets.names():
        assert datasets.get_path(name).relative_to(datasets.get_path("bubenec").parent).parts[0] in notice


def test_unknown_sample():
    with pytest.raises(ParameterError, match="unknown sample 'paris'; available: bubenec"):
        datasets.get_path("paris")


def test_synthetic_city_is_reproducible_projected_and_sized():
    a = datasets.synthetic_city(20_000, seed=4)
    b = datasets.synthetic_city(20_000, seed=4)
    c = datasets.synthetic_city(20_000, seed=5)
    assert len(a) == 20_000 and a.crs.to_epsg() == 25830
    assert a.geometry.geom_equals_exact(b.geometry, tolerance=0).all()
    assert not a.geometry.geom_equals_exact(c.geometry, tolerance=0).all()
    assert (a["floor_area_m2"] > 0).all()


def test_synthetic_city_has_an_empty_river_that_a_mesh_keeps_open():
    city = datasets.synthetic_city(60_000, seed=2)
    xy = shapely.get_coordinates(city.geometry) - datasets._CENTRE
    off_river = np.abs(xy[:, 1] - datasets._river_y(xy[:, 0]))
    assert off_river.min() >= 60.0
    # A dense centre: points per km² within 1 km of the middle against the
    # north-east corner (2 km x 2 km, beyond every sub-centre).
    centre_density = (np.hypot(*xy.T) < 1000).sum() / np.pi
    corner_density = ((xy[:, 0] > 4000) & (xy[:, 1] > 4000)).sum() / 4.0
    assert centre_density > 10 * corner_density
    # Every third point (20,000) is still tens of metres apart along the banks, far closer than the
    # 120 m across the river, and meshes at a third of the cost of all 60,000.
    mesh = TriangleMesh.from_geometries(city.iloc[::3], max_edge=100.0)
    river_point = shapely.Point(*(datasets._CENTRE + [0.0, datasets._river_y(np.array([0.0]))[0]]))
    assert not mesh.region().contains(river_point)


def test_synthetic_city_bad_size():
    with pytest.raises(ParameterError, match="n_points must be a positive integer"):
        datasets.synthetic_city(0)


def test_cli_lists_the_samples(capsys):
    assert main(["datasets"]) == 0
    out = capsys.readouterr().out
    for name in datasets.names():
        assert name in out
