"""Wi-Fi access points: coverage targets, density, capacity, real samples, bad input."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
from conftest import UTM33N, grid_centres, spatial_layers, square_footprints

from urbangng import DataError, ParameterError, datasets, load_buildings
from urbangng.domains import site_access_points
from urbangng.faces.cli import main


@pytest.fixture(scope="module")
def catastro():
    return load_buildings(datasets.get_path("catastro-tenerife"))


def test_gng_placement_searches_the_count_by_bisection(town):
    wifi = site_access_points(town, radius_m=80, method="gng", random_state=0)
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
        site_access_points(few, radius_m=1, weight=None, target_coverage=1.0, method="gng", random_state=0)
    # The coverage siting may put an access point on every building: 16 of them cover all.
    every = site_access_points(few, radius_m=1, weight=None, target_coverage=1.0, random_state=0)
    assert every.metrics["n_aps"] == 16 and every.metrics["weight_covered"] == 1.0
    # The doubling stops at the most (31 here), not past it: a target reachable only near it is found.
    pairs = square_footprints(np.repeat(grid_centres(600, 150), 2, axis=0) + np.tile([[0, 0], [0, 20]], (16, 1)),
                              size=4)  # 16 pairs of buildings 20 m apart: 32 distinct centroids
    found = site_access_points(pairs, radius_m=25, weight=None, target_coverage=1.0, method="gng", random_state=0)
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
    assert discs.area == pytest.approx(wifi.coverage["area_m2"].iloc[0])  # whole discs: no study area was given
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
    assert "fewest found for 95% by the covering search" in printed and "covered:     dwellings" in printed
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
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[:2] == ["within reach", "building covered"] and legend[-1] == "access point"
    plt.close("all")


def test_the_map_tells_an_empty_building_from_one_out_of_reach(town):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    empty = town.assign(dwellings=np.where(np.arange(len(town)) >= 400, 0.0, town["dwellings"]))  # no houses
    result = site_access_points(empty, radius_m=80, target_coverage=1.0, random_state=0)
    assert result.metrics["uncovered_buildings"] == 0  # every flat is reached; the empty houses need nothing
    legend = [t.get_text() for t in result.plot().get_legend().get_texts()]
    assert "building with no dwellings" in legend and "building out of reach" not in legend
    plt.close("all")


@pytest.mark.parametrize(("method", "most"), [("coverage", 550), ("gng", 549)])
def test_capacity_no_number_can_meet_is_refused_at_once(town, method, most):
    # 3,350 dwellings, 95% of them 3,182.5: an access point on every building serves at most 550 x 5.
    with pytest.raises(DataError, match=f"a capacity of 5 cannot serve 95.0% of the dwellings .*even {most} "
                                        f"access points, the most, serve at most {most * 5}"):
        site_access_points(town, radius_m=80, capacity=5, method=method)


def test_bad_training_parameters_are_not_taken_for_an_unreachable_target(town):
    with pytest.raises(ParameterError, match="eps_winner"):
        site_access_points(town, radius_m=80, eps_winner=5.0)


def test_a_generator_seed_gives_one_seed_to_every_run(town):
    a = site_access_points(town, radius_m=80, method="gng", random_state=np.random.default_rng(3))
    again = site_access_points(town, radius_m=80, n_aps=a.metrics["n_aps"], method="gng",
                               random_state=int(np.random.default_rng(3).integers(2**63)))
    np.testing.assert_array_equal(a.aps.get_coordinates(), again.aps.get_coordinates())


def test_coverage_siting_needs_fewer_access_points_than_gng2d(town):
    ours = site_access_points(town, radius_m=80, random_state=0)
    gng = site_access_points(town, radius_m=80, method="gng", random_state=0)
    assert ours.metrics["method"] == "coverage" and ours.metrics["target_met"]
    assert ours.metrics["n_aps"] < gng.metrics["n_aps"]
    # An access point sits on an inhabited building's centroid.
    homes = town.centroid.get_coordinates().to_numpy()
    d = np.hypot(*(ours.aps.get_coordinates().to_numpy()[:, None, :] - homes[None, :, :]).transpose(2, 0, 1))
    assert np.allclose(d.min(axis=1), 0, atol=1e-6)
    # Coverage is what the layers say: within the radius of the nearest access point.
    covered = ours.buildings["covered"].to_numpy()
    assert (ours.buildings.distance_m[covered] <= 80).all() and (ours.buildings.distance_m[~covered] > 80).all()
    assert ours.metrics["weight_covered"] == pytest.approx(town.dwellings[covered].sum() / town.dwellings.sum())


def _exact_fewest(xy, w, radius, share):
    """The proven optimum of the partial set covering problem (HiGHS through scipy), for small instances."""
    from scipy.optimize import LinearConstraint, milp
    from scipy.spatial.distance import cdist

    n = len(xy)
    cover = (cdist(xy, xy) <= radius).astype(float)  # cover[i, j]: site j covers point i
    a = np.block([[-cover, np.eye(n)], [np.zeros((1, n)), w[None, :]]])
    res = milp(np.r_[np.ones(n), np.zeros(n)], integrality=np.r_[np.ones(n), np.zeros(n)], bounds=(0, 1),
               constraints=LinearConstraint(a, np.r_[np.full(n, -np.inf), share * w.sum()], np.r_[np.zeros(n), np.inf]))
    assert res.status == 0
    return round(res.fun)


@pytest.mark.parametrize("seed", range(6))
def test_the_local_search_finds_the_proven_optimum_on_small_towns(seed):
    from urbangng.domains._covering import coverage_graph, fewest_sites

    rng = np.random.default_rng(seed)
    # Clustered houses: a few villages of different sizes and spreads, and scattered farms.
    centres = rng.uniform(0, 1500, (4, 2))
    xy = np.concatenate([centres[i] + rng.normal(size=(25, 2)) * rng.uniform(40, 150) for i in range(4)]
                        + [rng.uniform(0, 1500, (20, 2))])
    w = rng.integers(1, 9, len(xy)).astype(float)
    found = fewest_sites(coverage_graph(xy, 100.0), w, 0.9 * w.sum(), seed=0)
    d = np.hypot(*(xy[:, None, :] - xy[None, found, :]).transpose(2, 0, 1))
    assert w[(d <= 100).any(axis=1)].sum() >= 0.9 * w.sum()
    assert len(found) == _exact_fewest(xy, w, 100.0, 0.9)


def test_best_k_sites_covers_what_brute_force_does():
    from itertools import combinations

    from urbangng.domains._covering import best_k_sites, coverage_graph

    rng = np.random.default_rng(7)
    xy = np.concatenate([rng.normal(size=(8, 2)) * 60 + c for c in ([0, 0], [400, 0], [0, 400], [380, 420])])
    w = rng.integers(1, 6, len(xy)).astype(float)
    cover = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)) <= 90
    best = max(w[cover[:, list(c)].any(axis=1)].sum() for c in combinations(range(len(xy)), 3))
    found = best_k_sites(coverage_graph(xy, 90.0), w, 3, seed=0)
    assert len(found) == 3 and w[cover[:, found].any(axis=1)].sum() == best


def test_the_same_seed_gives_the_same_bits_and_another_seed_still_meets_the_target(town):
    a = site_access_points(town, radius_m=60, random_state=11)
    b = site_access_points(town, radius_m=60, random_state=11)
    np.testing.assert_array_equal(a.aps.get_coordinates(), b.aps.get_coordinates())
    other = site_access_points(town, radius_m=60, random_state=12)
    assert other.metrics["target_met"] and abs(other.metrics["n_aps"] - a.metrics["n_aps"]) <= 2


def test_capacity_assigns_loads_to_the_nearest_access_point_with_room():
    # Two blocks of flats 60 m apart (6 and 2 dwellings) and four farms far apart. One access point covers
    # both blocks, but with a capacity of 4 it cannot serve them: a second opens on the other block and the
    # assignment gives each block's access point 4 dwellings, 2 of the first block's served from the second.
    homes = square_footprints(np.array([[0.0, 0.0], [60.0, 0.0], [2000, 0], [0, 2000], [2000, 2000], [4000, 0]]),
                              size=8, dwellings=np.array([6.0, 2.0, 1.0, 1.0, 1.0, 1.0]))
    plain = site_access_points(homes, radius_m=100, target_coverage=1.0, random_state=0)
    assert plain.metrics["n_aps"] == 5
    wifi = site_access_points(homes, radius_m=100, capacity=4, target_coverage=1.0, random_state=0)
    m = wifi.metrics
    assert m["n_aps"] == 6 and m["weight_within_capacity"] == pytest.approx(1) and m["target_met"]
    assert m["max_load"] == pytest.approx(4) and not wifi.aps["over_capacity"].any()
    # A building no assignment can hold (9 dwellings, one access point in range) overloads it, flagged.
    alone = square_footprints(np.array([[0.0, 0.0], [2000.0, 0.0], [0.0, 2000.0], [2000.0, 2000.0], [4000.0, 0]]),
                              size=8, dwellings=np.array([9.0, 1.0, 1.0, 1.0, 1.0]))
    over = site_access_points(alone, radius_m=50, n_aps=5, capacity=4, random_state=0)
    flagged = over.aps[over.aps["over_capacity"]]
    assert len(flagged) == 1 and flagged["load"].iloc[0] == pytest.approx(9)
    assert over.metrics["weight_within_capacity"] == pytest.approx(8 / 13)


def test_capacity_search_adds_access_points_until_the_target_is_served(town):
    wifi = site_access_points(town, radius_m=150, capacity=200, random_state=0)
    assert wifi.metrics["target_met"] and wifi.metrics["weight_within_capacity"] >= 0.95
    plain = site_access_points(town, radius_m=150, random_state=0)
    assert wifi.metrics["n_aps"] >= plain.metrics["n_aps"] >= 1
    assert not wifi.aps["over_capacity"].any() or wifi.metrics["weight_within_capacity"] < 1


def test_method_is_checked(town):
    with pytest.raises(ParameterError, match="method must be 'coverage'"):
        site_access_points(town, radius_m=50, method="ilp")


def test_as_many_access_points_as_buildings():
    homes = square_footprints(np.array([[0.0, 0], [50, 0], [0, 50], [300, 300], [320, 300], [600, 0]]), size=8,
                              dwellings=np.array([1.0, 2, 3, 4, 5, 6]))
    wifi = site_access_points(homes, radius_m=200, n_aps=6, random_state=0)
    assert wifi.metrics["n_aps"] == 6 and wifi.metrics["weight_covered"] == 1.0
    with pytest.raises(ParameterError, match=r"n_aps must be at most the number of distinct inhabited buildings"):
        site_access_points(homes, radius_m=200, n_aps=7, random_state=0)


def test_a_building_s_distance_is_to_the_access_point_serving_it(town):
    wifi = site_access_points(town, radius_m=150, n_aps=6, capacity=250, random_state=0)
    b = wifi.buildings
    ap = wifi.aps.set_index("ap_id").geometry
    d = b.centroid.distance(gpd.GeoSeries(ap.loc[b["ap_id"]].values, index=b.index, crs=b.crs))
    np.testing.assert_allclose(b["distance_m"], d, atol=1e-6)


def test_the_coverage_is_the_whole_discs_unless_a_study_area_was_given(town):
    import shapely

    wifi = site_access_points(town, radius_m=80, random_state=0)
    discs = shapely.union_all(shapely.buffer(np.asarray(wifi.aps.geometry.values), 80, quad_segs=32))
    assert wifi.coverage.geometry.iloc[0].equals(discs)  # not bitten by the buildings' mesh
    assert wifi.coverage["area_m2"].iloc[0] == pytest.approx(discs.area)
    box = shapely.box(0, 0, 250, 250)
    clipped = site_access_points(town, radius_m=80, study_area=box, random_state=0)
    assert clipped.coverage.geometry.iloc[0].difference(box).area < 1e-6  # a given area does clip it


def test_the_load_has_its_unit_in_the_summary(tmp_path, capsys):
    out = tmp_path / "w.gpkg"
    assert main(["wifi", str(datasets.get_path("catastro-tenerife")), "--radius-m", "150", "-o", str(out),
                 "--seed", "0", "-q"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("load:"))
    assert line.endswith("dwellings per access point") and "mean " in line and " dwellings, max " in line
