"""Urban acupuncture hot points: known answers, Gi* agreement, stability, real samples, bad input."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
import shapely
from conftest import UTM33N, grid_centres, spatial_layers, square_footprints

from urbangng import DataError, ParameterError, datasets, load_buildings, load_parcels
from urbangng.domains import hotspot_stability, hotspots
from urbangng.domains._catchments import nearest
from urbangng.faces.cli import main

CENTRES = np.array([[300.0, 300.0], [1500.0, 400.0], [900.0, 1500.0]])


@pytest.fixture(scope="module")
def districts():
    """Three dense districts of 300 buildings each in a sparse 1.8 km square of 300 more."""
    rng = np.random.default_rng(3)
    dense = np.concatenate([c + rng.normal(size=(300, 2)) * 50 for c in CENTRES])
    sparse = rng.random((300, 2)) * 1800
    return square_footprints(np.concatenate([dense, sparse]), size=8)


@pytest.fixture(scope="module")
def uniform():
    return square_footprints(grid_centres(), size=8, vacancy=np.ones(900))


def district_of(points: gpd.GeoDataFrame, radius: float = 250.0) -> list[int]:
    """The district each point lies in (-1: none)."""
    d = np.hypot(*(points.get_coordinates().to_numpy()[:, None, :] - CENTRES[None]).transpose(2, 0, 1))
    return [int(np.argmin(row)) if row.min() < radius else -1 for row in d]


def test_the_top_three_hot_points_are_the_three_dense_districts(districts):
    result = hotspots(districts, 10, random_state=0)
    assert sorted(district_of(result.points.iloc[:3])) == [0, 1, 2]
    assert (result.points.iloc[:3]["score"] > 1.5).all()
    # Gi* on the same counts agrees: the three lie in significant hot clusters, the sparse area has none.
    assert result.metrics["gi_hot_share_top3"] == 1.0
    hot = result.gi_cells[result.gi_cells.gi_hot]
    assert len(hot) > 0 and set(district_of(hot.centroid.to_frame("geometry").set_geometry("geometry"))) <= {0, 1, 2}


def test_the_value_decides_which_district_is_hottest(districts):
    # Vacancy high in the third district only: it must come first even though all three are as dense.
    vacancy = np.where(np.array(district_of(districts.centroid.to_frame("geometry").set_geometry("geometry"))) == 2,
                       5.0, 0.5)
    result = hotspots(districts.assign(vacancy=vacancy), 10, value="vacancy", random_state=0)
    assert district_of(result.points.iloc[:1]) == [2]
    assert result.metrics["value"] == "vacancy"
    assert result.points["weight"].sum() == pytest.approx(vacancy.sum())


def test_a_uniform_layer_has_no_hot_point(uniform):
    result = hotspots(uniform, 9, value="vacancy", random_state=0)
    assert result.metrics["load_gini"] < 0.1
    assert result.points["score"].between(0.7, 1.3).all()


def test_ranks_scores_and_areas_are_consistent(districts):
    result = hotspots(districts, 12, random_state=2)
    p, a = result.points, result.areas
    assert list(p["rank"]) == list(range(1, 13)) and list(a["rank"]) == list(range(1, 13))
    assert p["weight"].is_monotonic_decreasing
    np.testing.assert_allclose(p["score"], p["weight"] / (len(districts) / 12))
    np.testing.assert_allclose(p["share"].sum(), 1.0)
    # The areas tile the study area; each feature is served once, by the point whose area holds it.
    assert a.area_m2.sum() == pytest.approx(result.study_area.area, rel=0.005)
    assert shapely.union_all(a.geometry.values).area == pytest.approx(result.study_area.area, rel=0.005)
    assert p["features"].sum() == len(districts) == len(result.features)
    f = result.features
    by_id = a.set_index("point_id").geometry
    assert shapely.covers(by_id.loc[f.hotspot_id].values, f.centroid.values).all()
    node, _ = nearest(shapely.get_coordinates(f.centroid), result.simplification.nodes)
    np.testing.assert_array_equal(node, f.hotspot_id)
    np.testing.assert_array_equal(f.hotspot_rank, p.set_index("point_id")["rank"].loc[f.hotspot_id])


def test_same_seed_same_hot_points(districts):
    a = hotspots(districts, 8, random_state=11)
    b = hotspots(districts, 8, random_state=11)
    np.testing.assert_array_equal(a.points.get_coordinates(), b.points.get_coordinates())
    np.testing.assert_array_equal(a.points["gi_z"], b.points["gi_z"])


def test_top_three_are_stable_over_ten_seeds_and_a_perturbed_input(districts):
    report = hotspot_stability(districts, 10, top_k=3, runs=10, random_state=0)
    assert report.same_set == 1.0
    assert report.match_distance_max_m < report.match_m
    assert len(report.points) == 30 and set(report.points["run"]) == set(range(10))
    for _, top in report.points.groupby("run"):
        assert sorted(district_of(top)) == [0, 1, 2]
    dropped = hotspot_stability(districts, 10, top_k=3, runs=10, drop=0.05, random_state=0)
    assert dropped.same_set == 1.0 and dropped.feature_jaccard_min > 0.5
    for _, top in dropped.points.groupby("run"):
        assert sorted(district_of(top)) == [0, 1, 2]
    assert hotspot_stability(districts, 10, runs=3, random_state=4).summary() == \
        hotspot_stability(districts, 10, runs=3, random_state=4).summary()


@pytest.mark.slow
def test_gi_permutations_give_pseudo_p_values(districts):
    result = hotspots(districts, 10, gi_permutations=99, random_state=0)
    p = result.gi_cells["gi_p"]
    # The smallest two-sided pseudo p-value of 99 permutations:
    assert p.min() == pytest.approx(2 / 100) and p.max() <= 1.0
    assert result.metrics["gi_permutations"] == 99


def test_without_gi_there_are_two_layers(uniform, tmp_path):
    result = hotspots(uniform, 5, gi_star=False, random_state=0)
    assert "gi_z" not in result.points and "gi_hot_share" not in result.metrics
    result.to_file(tmp_path / "h.gpkg")
    assert spatial_layers(tmp_path / "h.gpkg") == {"hotspots": "Point", "hotspot_areas": "Polygon"}


def test_point_features(districts):
    points = districts.set_geometry(districts.centroid)
    result = hotspots(points, 10, random_state=0)
    assert sorted(district_of(result.points.iloc[:3])) == [0, 1, 2]
    assert result.areas.area_m2.sum() == pytest.approx(result.study_area.area, rel=0.005)


@pytest.mark.parametrize(
    ("name", "layer", "loader", "value"),
    [("helsinki", None, load_buildings, None), ("bubenec", "buildings", load_buildings, "floor_area_m2"),
     ("bubenec", "plots", load_parcels, None), ("catastro-tenerife", None, load_buildings, "dwellings")],
)
def test_real_samples_written_for_qgis(name, layer, loader, value, tmp_path):
    features = loader(datasets.get_path(name), layer=layer)
    result = hotspots(features, 8, value=value, random_state=0)
    out = tmp_path / "hot.gpkg"
    result.to_file(out)
    kinds = spatial_layers(out)  # clipped cells can have two parts: then the layer is multi
    assert kinds.keys() == {"hotspots", "hotspot_areas", "gi_star_cells"} and kinds["hotspots"] == "Point"
    assert {kinds["hotspot_areas"], kinds["gi_star_cells"]} <= {"Polygon", "MultiPolygon"}
    points = gpd.read_file(out, layer="hotspots")
    assert points.crs == features.crs and points.crs.is_projected
    assert list(points["rank"]) == list(range(1, 9))
    assert {"point_id", "score", "weight", "features", "intensity_per_ha", "gi_z", "gi_hot"} <= set(points.columns)
    areas = gpd.read_file(out, layer="hotspot_areas")
    assert areas.area.sum() == pytest.approx(result.study_area.area, rel=0.005)


def test_catastro_top_dwellings_lie_in_gi_hot_clusters():
    homes = load_buildings(datasets.get_path("catastro-tenerife"))
    result = hotspots(homes, 8, value="dwellings", random_state=0)
    assert result.points["weight"].sum() == pytest.approx(np.nansum(homes.dwellings))
    # The hottest point lies in a significant Gi* hot cluster (over seeds 0-3, so do the top two in three).
    assert bool(result.points["gi_hot"].iloc[0]) and result.metrics["gi_hot_share_top3"] >= 1 / 3


def test_bad_input_is_named(uniform):
    with pytest.raises(ParameterError, match="n_points must be an integer >= 3, got 2"):
        hotspots(uniform, 2)
    with pytest.raises(ParameterError, match="n_points=10000 needs more than 10000 distinct places"):
        hotspots(uniform, 10_000)
    # The weight and value columns: test_density.test_bad_columns_are_named.
    with pytest.raises(DataError, match="does not intersect"):
        hotspots(uniform, 5, study_area=shapely.box(5000, 5000, 6000, 6000))
    lines = gpd.GeoDataFrame(geometry=uniform.boundary, crs=UTM33N)
    with pytest.raises(DataError, match="polygons or points, got LineString"):
        hotspots(lines, 5)
    mixed = gpd.GeoDataFrame(geometry=np.r_[uniform.geometry.values[:50], uniform.centroid.values[50:]], crs=UTM33N)
    with pytest.raises(DataError, match="mixes polygons and points"):
        hotspots(mixed, 5)
    with pytest.raises(ParameterError, match="gi_cell_m"):
        hotspots(uniform, 5, gi_cell_m=0)
    with pytest.raises(ParameterError, match="more than 250,000 Gi\\* cells"):
        hotspots(uniform, 5, gi_cell_m=0.5)
    with pytest.raises(ParameterError, match="random_state"):
        hotspot_stability(uniform, 5, random_state="x")
    with pytest.raises(ParameterError, match="gi_permutations"):
        hotspots(uniform, 5, gi_permutations=-1)
    with pytest.raises(ParameterError, match="top_k"):
        hotspot_stability(uniform, 5, top_k=6)
    with pytest.raises(ParameterError, match="runs"):
        hotspot_stability(uniform, 5, runs=1)
    with pytest.raises(ParameterError, match="drop"):
        hotspot_stability(uniform, 5, drop=0.7)


def test_cli_prints_the_metrics_and_refuses_to_overwrite(tmp_path, capsys):
    src = datasets.get_path("catastro-tenerife")
    out = tmp_path / "hot.gpkg"
    args = ["hotspots", str(src), "--kind", "buildings", "-n", "8", "--value", "dwellings", "-o", str(out),
            "--seed", "0", "-q"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "Gi*:" in printed and "33% of the top 3" in printed
    assert set(spatial_layers(out)) == {"hotspots", "hotspot_areas", "gi_star_cells"}
    before = out.read_bytes()
    assert main(args) != 0
    assert "already has layer(s)" in capsys.readouterr().err
    assert out.read_bytes() == before
    bad = tmp_path / "bad.gpkg"
    assert main(["hotspots", str(src), "--kind", "buildings", "-n", "8", "--value", "nope", "-o", str(bad),
                 "-q"]) != 0
    err = capsys.readouterr().err
    assert "'nope'" in err and "Traceback" not in err and not bad.exists()


def test_plot_numbers_the_top_points(districts):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = hotspots(districts, 10, random_state=0).plot(label=3)
    assert [t.get_text() for t in ax.texts] == ["1", "2", "3"]
    assert "Gi* hot clusters" in ax.get_title() and ax.get_aspect() == 1.0
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[0] == "features drawn from" and legend[-1] == "hot point, numbered by rank"
    plt.close("all")


def test_cli_study_area_and_stability(districts, tmp_path, capsys):
    src, area = tmp_path / "districts.gpkg", tmp_path / "area.gpkg"
    districts.to_file(src, layer="buildings")
    gpd.GeoDataFrame(geometry=[shapely.box(0, 0, 1800, 900)], crs=UTM33N).to_crs(4326).to_file(area)
    out = tmp_path / "hot.gpkg"
    assert main(["hotspots", str(src), "-n", "6", "-o", str(out), "--study-area", str(area), "--stability", "3",
                 "--seed", "1", "-q"]) == 0
    printed = capsys.readouterr().out
    assert "stability:   as given: the top 3 are the same set in" in printed and "5% dropped" in printed
    areas = gpd.read_file(out, layer="hotspot_areas")
    assert areas.area.sum() == pytest.approx(shapely.box(0, 0, 1800, 900).area, rel=0.005)
    assert main(["hotspots", str(src), "-n", "6", "-o", str(tmp_path / "x.gpkg"), "--study-area-layer", "a"]) != 0
    assert "--study-area-layer needs --study-area" in capsys.readouterr().err


def test_every_hot_point_lies_in_its_study_area_with_a_gi_value():
    """Four districts at the corners of a square and three hot points: training leaves one between two."""
    rng = np.random.default_rng(3)
    corners = np.array([[0.0, 0.0], [1000.0, 0.0], [0.0, 1000.0], [1000.0, 1000.0]])
    layer = square_footprints(np.concatenate([c + rng.normal(size=(150, 2)) * 30 for c in corners]), size=6)
    result = hotspots(layer, 3, gi_star=True, random_state=0)
    trained = result.simplification.nodes
    assert (~shapely.intersects_xy(result.study_area, trained[:, 0], trained[:, 1])).any()  # the case at hand
    xy = result.points.get_coordinates().to_numpy()
    assert shapely.intersects_xy(result.study_area, xy[:, 0], xy[:, 1]).all()
    assert np.isfinite(result.points["gi_z"]).all() and np.isfinite(result.points["gi_p"]).all()
    # The one left between districts is shown at the nearest building it serves: a real place of its own area.
    moved = np.hypot(*(xy[:, None, :] - trained[None]).transpose(2, 0, 1)).min(axis=1) > 1e-6
    assert moved.sum() == 1
    centroids = shapely.get_coordinates(shapely.centroid(np.asarray(result.features.geometry.values)))
    assert np.hypot(*(centroids - xy[moved]).T).min() == pytest.approx(0, abs=1e-9)
