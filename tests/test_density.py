"""Density concentration nodes: tiling, serving, rebalancing, real samples, bad input."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
import shapely
from conftest import UTM33N, grid_centres, spatial_layers, square_footprints

from urbangng import DataError, ParameterError, datasets, load_buildings
from urbangng.domains import concentration_nodes, hotspots
from urbangng.domains._balance import cv
from urbangng.domains._catchments import nearest
from urbangng.domains._cells import even_points, voronoi_catchments


@pytest.fixture(scope="module")
def uniform():
    return square_footprints(grid_centres(), levels=np.full(900, 3.0))


def test_uniform_layer_gets_nearly_equal_loads(uniform):
    result = concentration_nodes(uniform, 9, random_state=0)
    assert result.metrics["load_cv"] < 0.15
    assert result.metrics["load_gini"] < 0.1


def test_catchments_tile_the_study_area_and_every_building_has_one_node(uniform):
    result = concentration_nodes(uniform, 16, random_state=1)
    cells = result.catchments
    area = result.study_area.area
    assert cells.area_m2.sum() == pytest.approx(area, rel=0.005)
    assert shapely.union_all(cells.geometry.values).area == pytest.approx(area, rel=0.005)  # no overlaps
    assert result.nodes.buildings.sum() == len(uniform)
    # Each building's centroid lies in the catchment of the node that serves it.
    node, _ = nearest(shapely.get_coordinates(uniform.centroid), result.nodes.get_coordinates().to_numpy())
    assert shapely.covers(cells.geometry.values[node], uniform.centroid.values).all()
    np.testing.assert_array_equal(result.buildings.node_id, node)
    np.testing.assert_array_equal(result.buildings.node_rank, result.nodes["rank"].to_numpy()[node])


def test_dense_districts_draw_the_nodes():
    rng = np.random.default_rng(3)
    centres = np.array([[300.0, 300.0], [1500.0, 400.0], [900.0, 1500.0]])
    dense = np.concatenate([c + rng.normal(size=(400, 2)) * 60 for c in centres])
    sparse = rng.random((300, 2)) * 1800
    towers = square_footprints(dense, size=8, levels=np.full(len(dense), 8))
    houses = square_footprints(sparse, size=8, levels=np.ones(len(sparse)))
    layer = gpd.GeoDataFrame(
        {"floor_area_m2": np.r_[towers.floor_area_m2, houses.floor_area_m2]},
        geometry=np.r_[towers.geometry.values, houses.geometry.values], crs=UTM33N)
    result = concentration_nodes(layer, 30, random_state=0)
    near = np.min(np.hypot(*(result.nodes.geometry.get_coordinates().to_numpy()[:, None, :]
                             - centres[None, :, :]).transpose(2, 0, 1)), axis=1) < 250
    assert near.mean() > 0.6  # the three districts are a small part of the area
    by_district = {int(np.argmin(np.hypot(*(centres - p).T))) for p in
                   result.nodes.geometry.get_coordinates().to_numpy()[near]}
    assert by_district == {0, 1, 2}
    assert result.metrics["load_cv"] < result.metrics["baseline_load_cv"]


def test_catastro_dwellings_and_ratios():
    homes = load_buildings(datasets.get_path("catastro-tenerife"))
    result = concentration_nodes(homes, 12, weight="dwellings", random_state=0)
    nodes, cells = result.nodes, result.catchments
    assert nodes.dwellings.sum() == pytest.approx(np.nansum(homes.dwellings))
    assert nodes.share.sum() == pytest.approx(1.0)
    assert sorted(nodes["rank"]) == list(range(1, len(nodes) + 1)) and len(nodes) == 12 - result.metrics["n_merged"]
    assert nodes.sort_values("rank").weight.is_monotonic_decreasing
    np.testing.assert_allclose(cells.far, cells.floor_area_m2 / cells.area_m2)
    np.testing.assert_allclose(cells.dwellings_per_ha, nodes.dwellings / (cells.area_m2 / 1e4))
    assert (cells.coverage > 0).all() and (cells.coverage < 1).all()
    # Building parts overlap in the Catastro: the built-up ground counts them once.
    dissolved = shapely.union_all(homes.geometry.values)
    np.testing.assert_allclose(cells.footprint_m2, shapely.area(shapely.intersection(cells.geometry.values, dissolved)),
                               rtol=1e-8)
    assert cells.footprint_m2.sum() < homes.area.sum()
    assert nodes.crs.to_epsg() == 32628  # UTM 28N, Tenerife


@pytest.mark.parametrize(("name", "layer"), [("helsinki", None), ("bubenec", "buildings")])
def test_real_samples_and_a_seed(name, layer):
    buildings = load_buildings(datasets.get_path(name), layer=layer)
    a = concentration_nodes(buildings, 10, random_state=5)
    b = concentration_nodes(buildings, 10, random_state=5)
    np.testing.assert_array_equal(a.nodes.get_coordinates(), b.nodes.get_coordinates())
    assert a.catchments.area_m2.sum() == pytest.approx(a.study_area.area, rel=0.005)
    assert a.nodes.crs.is_projected


def test_a_study_area_leaves_out_the_buildings_outside(uniform):
    half = shapely.box(-10, -10, 300, 610)
    result = concentration_nodes(uniform, 6, study_area=half, random_state=0)
    assert result.nodes.buildings.sum() == int((uniform.centroid.x <= 300).sum())  # on the edge counts as in
    assert result.catchments.area_m2.sum() == pytest.approx(half.area, rel=0.005)


def test_layers_written_for_qgis(uniform, tmp_path):
    out = tmp_path / "density.gpkg"
    concentration_nodes(uniform, 5, random_state=0).to_file(out)
    assert spatial_layers(out) == {"density_nodes": "Point", "density_catchments": "Polygon"}
    cells = gpd.read_file(out, layer="density_catchments")
    assert cells.crs.to_epsg() == UTM33N
    assert {"node_id", "rank", "area_m2", "buildings", "far", "coverage"} <= set(cells.columns)


@pytest.mark.parametrize(("domain", "role"), [(concentration_nodes, "weight"), (hotspots, "value")])
def test_bad_columns_are_named(uniform, domain, role):
    bad = [("nope", uniform, ParameterError, f"{role} column 'nope' not in the layer"),
           ("kind", uniform.assign(kind="house"), DataError, f"{role} column 'kind' is not numeric"),
           ("w", uniform.assign(w=-1.0), DataError, "negative"),
           ("w", uniform.assign(w=np.inf), DataError, "infinite"),
           ("w", uniform.assign(w=0.0), DataError, "zero everywhere")]
    for column, layer, error, message in bad:
        with pytest.raises(error, match=message):
            domain(layer, 5, **{role: column})


def test_bad_input_is_named(uniform):
    with pytest.raises(ParameterError, match="n_nodes"):
        concentration_nodes(uniform, 2)
    with pytest.raises(ParameterError, match="n_nodes"):
        concentration_nodes(uniform, 10_000)
    with pytest.raises(DataError, match="does not intersect"):
        concentration_nodes(uniform, 5, study_area=shapely.box(5000, 5000, 6000, 6000))
    with pytest.raises(DataError, match="no feature's centroid lies in the study area"):
        concentration_nodes(uniform, 5, study_area=shapely.box(2, 2, 8, 8))  # meets one footprint only
    with pytest.raises(DataError, match="every feature in the study area weighs 0"):
        w = np.where(uniform.centroid.x < 100, 0.0, 1.0)
        concentration_nodes(uniform.assign(w=w), 5, weight="w", study_area=shapely.box(-10, -10, 90, 610))
    with pytest.raises(DataError, match="no CRS"):
        concentration_nodes(uniform, 5, study_area=gpd.GeoDataFrame(geometry=[shapely.box(0, 0, 99, 99)]))
    with pytest.raises(ParameterError, match="study_area must be"):
        concentration_nodes(uniform, 5, study_area=shapely.Point(0, 0))
    with pytest.raises(DataError, match="must be polygons"):
        concentration_nodes(gpd.GeoDataFrame(geometry=uniform.centroid, crs=UTM33N), 5)
    with pytest.raises(DataError, match="GeoDataFrame"):
        concentration_nodes(np.zeros((10, 2)), 5)


def test_plot_draws_catchments_and_nodes(uniform):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = concentration_nodes(uniform, 5, random_state=0).plot()
    assert len(ax.collections) >= 2 and ax.get_aspect() == 1.0
    assert "5 density concentration nodes" in ax.get_title()
    plt.close("all")


def test_far_over_coverage_is_the_number_of_storeys(uniform):
    cells = concentration_nodes(uniform, 7, random_state=3).catchments
    np.testing.assert_allclose(cells.far, 3 * cells.coverage)  # every building has 3 storeys
    assert cells.floor_area_m2.sum() == pytest.approx(uniform.floor_area_m2.sum())


def test_the_baseline_spreads_as_many_points_evenly():
    # An L-shaped area: the even points serve much more equal areas of it than random ones.
    area = shapely.union(shapely.box(0, 0, 1000, 300), shapely.box(0, 0, 300, 1000))
    points = even_points(area, 20)
    assert len(points) == 20 and shapely.contains_xy(area, points[:, 0], points[:, 1]).all()
    spread = cv(shapely.area(voronoi_catchments(points, area)))
    rng = np.random.default_rng(1)
    shapely.prepare(area)
    random = [p for p in rng.random((400, 2)) * 1000 if shapely.contains_xy(area, *p)][:20]
    assert spread < 0.25 < cv(shapely.area(voronoi_catchments(np.array(random), area)))
    np.testing.assert_array_equal(points, even_points(area, 20))  # reproducible


def test_one_building_with_most_of_the_weight():
    # One building carries 90% of the floor area: GNG2D pulls several nodes onto its point.
    rng = np.random.default_rng(0)
    layer = square_footprints(rng.random((300, 2)) * 1000)
    layer.loc[0, "floor_area_m2"] = 9 * layer.floor_area_m2.sum()
    result = concentration_nodes(layer, 12, random_state=0)
    assert 3 <= len(result.nodes) <= 12 and result.nodes.geometry.is_unique
    assert result.catchments.area_m2.sum() == pytest.approx(result.study_area.area, rel=0.005)
    assert result.nodes.buildings.sum() == 300


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_catastro_by_floor_area(seed):
    # The Catastro sample has one 1 km² building part with 91% of the floor area.
    homes = load_buildings(datasets.get_path("catastro-tenerife"))
    result = concentration_nodes(homes, 10, random_state=seed)
    assert result.nodes.buildings.sum() == len(homes)
    assert result.catchments.area_m2.sum() == pytest.approx(result.study_area.area, rel=0.005)


def test_study_areas_in_other_crs_and_in_parts(uniform):
    left, right = shapely.box(-10, -10, 190, 610), shapely.box(410, -10, 610, 610)  # edges between rows
    metric = concentration_nodes(uniform, 6, study_area=shapely.union(left, right), random_state=0)
    assert metric.catchments.area_m2.sum() == pytest.approx(left.area + right.area, rel=0.005)
    assert metric.nodes.buildings.sum() == int(((uniform.centroid.x < 190) | (uniform.centroid.x > 410)).sum())
    # The same area as a GeoDataFrame in geographic coordinates is reprojected.
    geographic = gpd.GeoDataFrame(geometry=[left, right], crs=UTM33N).to_crs(4326)
    again = concentration_nodes(uniform, 6, study_area=geographic, random_state=0)
    assert again.nodes.buildings.sum() == metric.nodes.buildings.sum()
    # A bare polygon is in the CRS of the layer as given, even when that is geographic.
    lonlat = uniform.to_crs(4326)
    box_lonlat = gpd.GeoSeries([left], crs=UTM33N).to_crs(4326).iloc[0]
    result = concentration_nodes(lonlat, 4, study_area=box_lonlat, random_state=0)
    assert result.nodes.crs.is_projected  # its own UTM zone (x = 0 in UTM 33N lies in zone 32)
    assert result.nodes.buildings.sum() == int((uniform.centroid.x < 190).sum())


def test_a_generator_seed_is_reproducible(uniform):
    a = concentration_nodes(uniform, 6, random_state=np.random.default_rng(8))
    b = concentration_nodes(uniform, 6, random_state=np.random.default_rng(8))
    np.testing.assert_array_equal(a.nodes.get_coordinates(), b.nodes.get_coordinates())


def test_invalid_footprints_are_repaired(uniform):
    bowtie = shapely.Polygon([(700, 700), (720, 720), (720, 700), (700, 720)])
    layer = pd.concat([uniform, gpd.GeoDataFrame({"floor_area_m2": [50.0]}, geometry=[bowtie], crs=UTM33N)],
                      ignore_index=True)
    result = concentration_nodes(layer, 5, random_state=0)
    assert result.nodes.buildings.sum() == len(layer)


def test_unusable_dwellings_are_left_out(uniform, caplog):
    result = concentration_nodes(uniform.assign(dwellings="many"), 5, random_state=0)
    assert "dwellings" not in result.nodes and "dwellings_per_ha" not in result.catchments
    assert "'dwellings' is not numeric" in caplog.text


def test_cli_study_area(uniform, tmp_path, capsys):
    from urbangng.faces.cli import main

    src, area, out = tmp_path / "b.gpkg", tmp_path / "area.geojson", tmp_path / "d.gpkg"
    uniform.to_file(src)
    gpd.GeoDataFrame(geometry=[shapely.box(-10, -10, 290, 610)], crs=UTM33N).to_file(area)
    assert main(["density", str(src), "-n", "5", "-o", str(out), "--study-area", str(area), "-q"]) == 0
    assert "as many points spread evenly" in capsys.readouterr().out
    nodes = gpd.read_file(out, layer="density_nodes")
    assert nodes.buildings.sum() == int((uniform.centroid.x < 290).sum())
    missing = tmp_path / "nope.gpkg"
    assert main(["density", str(src), "-n", "5", "-o", str(tmp_path / "e.gpkg"), "--study-area", str(missing)]) != 0
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "e.gpkg").exists()


@pytest.fixture(scope="module")
def even_suburb():
    """An even suburb: 1,200 houses of one storey, jittered about a grid, one 20 m street block each."""
    rng = np.random.default_rng(8)
    xy = grid_centres(1200, 35)[:1200] + rng.normal(size=(1200, 2)) * 4
    return square_footprints(xy, size=9, levels=np.ones(len(xy)))


@pytest.mark.parametrize("n", [5, 6, 8, 10, 20])
def test_balanced_nodes_never_lose_to_the_even_spread(even_suburb, n):
    leeds = load_buildings(datasets.get_path("leeds"))
    for layer, weight in ((even_suburb, "floor_area_m2"), (leeds, None)):
        for seed in range(3):
            m = concentration_nodes(layer, n, weight=weight, random_state=seed).metrics
            assert m["load_cv"] <= m["baseline_load_cv"], (n, seed, m)
            # Never less balanced than GNG2D's own nodes, unless two became one (it then serves both shares).
            assert m["load_cv"] <= m["gng_load_cv"] or m["n_merged"], (n, seed, m)


def test_balance_false_keeps_gng2d_nodes(even_suburb):
    plain = concentration_nodes(even_suburb, 6, balance=False, random_state=0)
    np.testing.assert_array_equal(plain.nodes.get_coordinates().to_numpy(), plain.simplification.nodes)
    assert plain.metrics["load_cv"] == plain.metrics["gng_load_cv"]
    balanced = concentration_nodes(even_suburb, 6, random_state=0)
    assert balanced.metrics["gng_load_cv"] == plain.metrics["load_cv"]  # the same GNG2D run before it
    assert balanced.metrics["load_cv"] < plain.metrics["load_cv"]
    again = concentration_nodes(even_suburb, 6, random_state=0)
    np.testing.assert_array_equal(balanced.nodes.get_coordinates(), again.nodes.get_coordinates())
    with pytest.raises(ParameterError, match="balance must be True or False"):
        concentration_nodes(even_suburb, 6, balance="yes")


def test_the_balance_sentence_says_which_is_better_and_why():
    from urbangng.domains.density import balance_sentence

    won = balance_sentence({"load_cv": 0.1, "baseline_load_cv": 0.4, "gng_load_cv": 0.3, "balanced": True})
    assert won.startswith("The nodes balance the load 75% better than an even spread (load CV 0.100 against "
                          "0.400)") and "the balancing moved GNG2D's nodes (CV 0.300)" in won
    lost = balance_sentence({"load_cv": 0.3, "baseline_load_cv": 0.1, "gng_load_cv": 0.3, "balanced": False})
    assert lost.startswith("An even spread balances the load better than the nodes") and "balance=False" in lost
    unbalanced = balance_sentence({"load_cv": 0.2, "baseline_load_cv": 0.4, "gng_load_cv": 0.2, "balanced": False})
    assert "GNG2D put more nodes where the weight is" in unbalanced


def _street_grid(n: int, step: float, crs=UTM33N):
    """N x n junctions ``step`` apart, as a RoadNetwork."""
    from urbangng import load_roads

    i, j = np.meshgrid(np.arange(n), np.arange(n - 1), indexing="ij")
    i, j = i.ravel(), j.ravel()
    ends = np.concatenate([np.column_stack([j, i, j + 1, i]), np.column_stack([i, j, i, j + 1])]) * step
    lines = shapely.linestrings(ends.reshape(-1, 2, 2))
    return load_roads(gpd.GeoDataFrame({"highway": ["residential"] * len(lines)}, geometry=lines, crs=crs))


def test_walking_share_along_the_streets():
    from urbangng.domains.density import walking_distances

    roads = _street_grid(11, 100.0)  # 1 km square of 100 m blocks
    xy = np.array([[50.0, 0.0], [250.0, 300.0], [1000.0, 1000.0]])
    node = np.array([[0.0, 0.0]])
    walk = walking_distances(roads, UTM33N, xy, node, np.zeros(3, np.int64))
    # To the nearest point of the nearest street, then along the grid: (50, 0) is on the first street, 50 m
    # from the node; (250, 300) is 500 m along, beyond 400 m, as the far corner is.
    assert walk[0] == pytest.approx(50.0)
    assert walk[1] == np.inf and walk[2] == np.inf
    near = walking_distances(roads, UTM33N, np.array([[120.0, 210.0]]), node, np.zeros(1, np.int64))
    assert near[0] == pytest.approx(10 + 20 + 300)  # 10 m to the street y = 200, 20 m to (100, 200), then 300
    # Both on one long street, 21 m apart between two junctions 1 km apart: a 21 m walk.
    long = _street_grid(2, 1000.0)
    one = walking_distances(long, UTM33N, np.array([[520.0, 10.0]]), np.array([[499.0, 10.0]]),
                            np.zeros(1, np.int64))
    assert one[0] == pytest.approx(10 + 21 + 10)
    # A street fragment apart from the network (nearer than any street of it) leads nowhere: not walked.
    stub = shapely.LineString([(510, 14), (515, 14)])
    edges = pd.concat([long.streets[["highway", "geometry"]],
                       gpd.GeoDataFrame({"highway": ["footway"]}, geometry=[stub], crs=long.crs)])
    from urbangng import load_roads

    with_stub = load_roads(gpd.GeoDataFrame(edges, crs=long.crs))
    kept = walking_distances(with_stub, UTM33N, np.array([[520.0, 10.0]]), np.array([[499.0, 10.0]]),
                             np.zeros(1, np.int64))
    assert kept[0] == pytest.approx(one[0])


def test_density_reports_the_walking_share_beside_the_straight_one():
    from urbangng import load_roads

    path = datasets.get_path("helsinki")
    homes, roads = load_buildings(path), load_roads(path)
    m = concentration_nodes(homes, 8, streets=roads, random_state=0).metrics
    # A walk along the streets is never shorter than the straight line.
    assert 0 < m["share_within_400m_walk"] <= m["share_within_400m"]
    assert 0 <= m["baseline_share_within_400m_walk"] <= m["baseline_share_within_400m"]
    with pytest.raises(ParameterError, match="streets must be a RoadNetwork"):
        concentration_nodes(homes, 8, streets=homes)


def test_cli_prints_the_balance_sentence_and_the_walking_share(tmp_path, capsys):
    from urbangng.faces.cli import main

    src = str(datasets.get_path("helsinki"))
    out = tmp_path / "d.gpkg"
    assert main(["density", src, "-n", "6", "--streets", src, "-o", str(out), "--seed", "0", "-q"]) == 0
    printed = capsys.readouterr().out
    assert "The nodes balance the load" in printed and "within a 400 m walk of its node" in printed


def test_balancing_keeps_each_node_on_its_side_of_a_barrier():
    from urbangng.domains._catchments import _part_of
    from urbangng.mesh.barriers import corridor_parts

    rng = np.random.default_rng(2)
    north = rng.random((300, 2)) * [1000, 400] + [0, 600]
    south = rng.random((100, 2)) * [1000, 400]
    layer = square_footprints(np.concatenate([north, south]), size=8, levels=np.ones(400))
    river = shapely.box(-100, 450, 1100, 550)
    result = concentration_nodes(layer, 8, barriers=gpd.GeoSeries([river], crs=UTM33N), random_state=0)
    m = result.metrics
    assert m["load_cv"] <= m["gng_load_cv"]
    sides = corridor_parts(shapely.box(-200, -200, 1200, 1200), river)
    gng_side = _part_of(result.simplification.nodes[:len(result.nodes)], sides)
    side = _part_of(result.nodes.get_coordinates().to_numpy(), sides)
    np.testing.assert_array_equal(np.sort(side), np.sort(gng_side))  # as many nodes on each bank as GNG2D put
    assert not shapely.intersects_xy(river, *result.nodes.get_coordinates().to_numpy().T).any()


def test_balanced_nodes_closer_than_a_quarter_of_their_spacing_are_one_place():
    """Tenerife's dwellings: the balancing brings two of 12 nodes within a few dozen metres; they become one."""
    from scipy.spatial import cKDTree

    homes = load_buildings(datasets.get_path("catastro-tenerife"))
    result = concentration_nodes(homes, 12, weight="dwellings", random_state=0)
    m = result.metrics
    assert m["n_merged"] >= 1 and m["n_nodes"] == 12 - m["n_merged"] == len(result.nodes)
    assert m["merge_m"] == pytest.approx(0.25 * np.sqrt(m["study_area_m2"] / 12))
    xy = result.nodes.get_coordinates().to_numpy()
    assert cKDTree(xy).query(xy, k=2)[0][:, 1].min() >= m["merge_m"]
    assert result.nodes["dwellings"].sum() == homes["dwellings"].sum()  # the merged node serves both loads
    unbalanced = concentration_nodes(homes, 12, weight="dwellings", balance=False, random_state=0)
    assert "n_merged" not in unbalanced.metrics and len(unbalanced.nodes) == 12  # GNG2D's nodes as trained
