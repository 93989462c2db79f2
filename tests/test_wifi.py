"""Wi-Fi access points: coverage targets, density, capacity, real samples, bad input."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
from conftest import UTM33N, grid_centres, spatial_layers, square_footprints

from urbangng import DataError, ParameterError, datasets, load_buildings
from urbangng.cli import main
from urbangng.domains import site_access_points


@pytest.fixture(scope="module")
def catastro():
    return load_buildings(datasets.get_path("catastro-tenerife"))


def test_the_target_coverage_is_reached_with_the_fewest_found(town):
    wifi = site_access_points(town, radius_m=80, random_state=0)
    m = wifi.metrics
    assert m["target_met"] and m["weight_covered"] >= 0.95
    # The search met the target at n and failed one below (the bisection's bracket).
    tried = {row["n_aps"]: row["weight_covered"] for row in wifi.search}
    assert m["n_aps"] > 3 and tried[m["n_aps"]] >= 0.95 and tried[m["n_aps"] - 1] < 0.95
    covered = wifi.buildings["covered"].to_numpy()
    assert (wifi.buildings.distance_m[covered] <= 80).all() and (wifi.buildings.distance_m[~covered] > 80).all()
    assert m["weight_covered"] == pytest.approx(town.dwellings[covered].sum() / town.dwellings.sum())


def test_access_points_are_closer_together_where_housing_is_denser(town):
    wifi = site_access_points(town, radius_m=80, n_aps=30, random_state=0)
    xy = wifi.aps.get_coordinates().to_numpy()
    in_flats = xy[:, 0] < 600
    flats_density = in_flats.sum() / (300 * 300)
    houses_density = (~in_flats).sum() / (900 * 900)
    assert flats_density > 2 * houses_density


def test_a_fixed_number_short_of_the_target_warns(town, caplog):
    wifi = site_access_points(town, radius_m=50, n_aps=5, random_state=0)
    assert not wifi.metrics["target_met"]
    assert "short of the 95.0% asked" in caplog.text and wifi.metrics["n_aps"] == 5


def test_capacity(town):
    wifi = site_access_points(town, radius_m=150, capacity=200, random_state=0)
    assert wifi.metrics["max_load"] <= 200 and wifi.metrics["target_met"]
    fixed = site_access_points(town, radius_m=150, n_aps=4, capacity=200, random_state=0)
    assert fixed.aps["over_capacity"].any()


def test_an_unreachable_target_says_what_was_reached():
    few = square_footprints(grid_centres(600, 150), size=8)  # 16 buildings far apart
    with pytest.raises(DataError, match=r"cannot be reached: 15 access points \(the most.*\) cover 6.2%"):
        site_access_points(few, radius_m=1, weight=None, target_coverage=1.0, random_state=0)
    # The doubling stops at the most (31 here), not past it: a target reachable only near it is found.
    pairs = square_footprints(np.repeat(grid_centres(600, 150), 2, axis=0) + np.tile([[0, 0], [0, 20]], (16, 1)),
                              size=4)  # 16 pairs of buildings 20 m apart: 32 distinct centroids
    found = site_access_points(pairs, radius_m=25, weight=None, target_coverage=1.0, random_state=0)
    assert found.metrics["target_met"] and 16 <= found.metrics["n_aps"] <= 31
    assert max(row["n_aps"] for row in found.search) <= 31


def test_catastro_dwellings_written_for_qgis(catastro, tmp_path):
    wifi = site_access_points(catastro, radius_m=150, random_state=0)
    assert wifi.metrics["dwellings_covered"] >= 0.95
    inhabited = np.nan_to_num(catastro.dwellings.to_numpy(dtype=float)) > 0
    assert wifi.aps["buildings"].sum() == int((wifi.buildings["covered"].to_numpy() & inhabited).sum())
    assert wifi.aps["dwellings"].sum() == pytest.approx(np.nansum(catastro.dwellings[wifi.buildings["covered"]]))
    out = tmp_path / "wifi.gpkg"
    wifi.to_file(out)
    kinds = spatial_layers(out)
    assert kinds["wifi_aps"] == "Point" and kinds["wifi_coverage"] in {"Polygon", "MultiPolygon"}
    coverage = gpd.read_file(out, layer="wifi_coverage")
    assert coverage.crs.to_epsg() == 32628
    discs = coverage.geometry.iloc[0]
    assert discs.within(wifi.study_area.buffer(0.01))  # clipped to the study area
    assert discs.area < len(wifi.aps) * np.pi * 150**2  # dissolved: overlaps counted once


@pytest.mark.parametrize(("name", "weight"), [("helsinki", "floor_area_m2"), ("leeds", None)])
def test_osm_samples_reach_the_target(name, weight):
    buildings = load_buildings(datasets.get_path(name))
    wifi = site_access_points(buildings, radius_m=120, weight=weight, random_state=1)
    assert wifi.metrics["weight_covered"] >= 0.95 and wifi.metrics["target_met"]


def test_same_seed_same_access_points(town):
    a = site_access_points(town, radius_m=80, n_aps=12, random_state=5)
    b = site_access_points(town, radius_m=80, n_aps=12, random_state=5)
    np.testing.assert_array_equal(a.aps.get_coordinates(), b.aps.get_coordinates())


def test_bad_input_is_named(town):
    with pytest.raises(ParameterError, match="radius_m"):
        site_access_points(town, radius_m=0)
    with pytest.raises(ParameterError, match="radius_m"):
        site_access_points(town, radius_m=-5)
    with pytest.raises(ParameterError, match="target_coverage"):
        site_access_points(town, radius_m=50, target_coverage=1.5)
    with pytest.raises(ParameterError, match="target_coverage"):
        site_access_points(town, radius_m=50, target_coverage=0)
    with pytest.raises(ParameterError, match="n_aps must be an integer >= 3"):
        site_access_points(town, radius_m=50, n_aps=2)
    with pytest.raises(ParameterError, match="capacity"):
        site_access_points(town, radius_m=50, capacity=0)
    with pytest.raises(ParameterError, match="weight column 'nope'"):
        site_access_points(town, radius_m=50, weight="nope")
    with pytest.raises(DataError, match="must be polygons"):
        site_access_points(gpd.GeoDataFrame(geometry=town.centroid, crs=UTM33N), radius_m=50)


def test_cli(tmp_path, capsys):
    out = tmp_path / "wifi.gpkg"
    src = str(datasets.get_path("catastro-tenerife"))
    assert main(["wifi", src, "--radius", "150", "-o", str(out), "--seed", "0", "-q"]) == 0
    printed = capsys.readouterr().out
    assert "fewest found for 95%" in printed and "covered:     dwellings" in printed
    assert main(["wifi", src, "--radius", "150", "--aps", "4", "-o", str(tmp_path / "b.gpkg"), "-q"]) == 0
    assert "(asked)" in capsys.readouterr().out
    assert main(["wifi", src, "--radius", "-1", "-o", str(tmp_path / "c.gpkg"), "-q"]) != 0
    err = capsys.readouterr().err
    assert "radius_m must be a positive distance" in err and not (tmp_path / "c.gpkg").exists()


def test_plot(town):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = site_access_points(town, radius_m=80, n_aps=8, random_state=0).plot()
    assert "8 access points of 80 m" in ax.get_title() and ax.get_aspect() == 1.0
    plt.close("all")


def test_capacity_no_number_can_meet_is_refused_at_once(town):
    with pytest.raises(DataError, match="one building alone weighs 8, more than capacity=5"):
        site_access_points(town, radius_m=80, capacity=5)


def test_bad_training_parameters_are_not_taken_for_an_unreachable_target(town):
    with pytest.raises(ParameterError, match="eps_winner"):
        site_access_points(town, radius_m=80, eps_winner=5.0)


def test_a_generator_seed_gives_one_seed_to_every_run(town):
    a = site_access_points(town, radius_m=80, random_state=np.random.default_rng(3))
    again = site_access_points(town, radius_m=80, n_aps=a.metrics["n_aps"],
                               random_state=int(np.random.default_rng(3).integers(2**63)))
    np.testing.assert_array_equal(a.aps.get_coordinates(), again.aps.get_coordinates())
