"""Density concentration nodes: tiling, serving, rebalancing, real samples, bad input."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pyogrio
import pytest
import shapely
from conftest import UTM33N

from urbangng import DataError, ParameterError, datasets, load_buildings
from urbangng.domains import concentration_nodes
from urbangng.domains._catchments import nearest


def blocks(centres, size=10.0, crs=UTM33N, **columns):
    """Square footprints of side ``size`` around ``centres``."""
    c = np.asarray(centres, dtype=float)
    boxes = shapely.box(c[:, 0] - size / 2, c[:, 1] - size / 2, c[:, 0] + size / 2, c[:, 1] + size / 2)
    gdf = gpd.GeoDataFrame(columns, geometry=boxes, crs=crs)
    gdf["floor_area_m2"] = shapely.area(boxes) * gdf.get("levels", 1)
    return gdf


@pytest.fixture(scope="module")
def uniform():
    xs, ys = np.meshgrid(np.arange(0, 600, 20.0), np.arange(0, 600, 20.0))
    return blocks(np.column_stack([xs.ravel(), ys.ravel()]))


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
    node, _ = nearest(shapely.get_coordinates(uniform.centroid), result.simplification.nodes)
    assert shapely.covers(cells.geometry.values[node], uniform.centroid.values).all()


def test_dense_districts_draw_the_nodes():
    rng = np.random.default_rng(3)
    centres = np.array([[300.0, 300.0], [1500.0, 400.0], [900.0, 1500.0]])
    dense = np.concatenate([c + rng.normal(size=(400, 2)) * 60 for c in centres])
    sparse = rng.random((300, 2)) * 1800
    towers = blocks(dense, size=8, levels=np.full(len(dense), 8))
    houses = blocks(sparse, size=8, levels=np.ones(len(sparse)))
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
    assert sorted(nodes["rank"]) == list(range(1, 13))
    assert nodes.sort_values("rank").weight.is_monotonic_decreasing
    np.testing.assert_allclose(cells.far, cells.floor_area_m2 / cells.area_m2)
    np.testing.assert_allclose(cells.dwellings_per_ha, nodes.dwellings / (cells.area_m2 / 1e4))
    assert (cells.coverage > 0).all() and (cells.coverage < 1).all()
    # Building parts overlap in the Catastro: the built-up ground counts them once.
    dissolved = shapely.union_all(homes.geometry.values)
    np.testing.assert_allclose(cells.footprint_m2, shapely.area(shapely.intersection(cells.geometry.values, dissolved)),
                               rtol=1e-9)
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
    assert result.nodes.buildings.sum() == int((uniform.centroid.x < 300).sum())
    assert result.catchments.area_m2.sum() == pytest.approx(half.area, rel=0.005)


def test_layers_written_for_qgis(uniform, tmp_path):
    out = tmp_path / "density.gpkg"
    concentration_nodes(uniform, 5, random_state=0).to_file(out)
    assert dict(pyogrio.list_layers(out)) == {"density_nodes": "Point", "density_catchments": "Polygon"}
    cells = gpd.read_file(out, layer="density_catchments")
    assert cells.crs.to_epsg() == UTM33N
    assert {"node_id", "rank", "area_m2", "buildings", "far", "coverage"} <= set(cells.columns)


def test_bad_input_is_named(uniform):
    with pytest.raises(ParameterError, match="n_nodes"):
        concentration_nodes(uniform, 2)
    with pytest.raises(ParameterError, match="n_nodes"):
        concentration_nodes(uniform, 10_000)
    with pytest.raises(ParameterError, match="'nope' not in the layer"):
        concentration_nodes(uniform, 5, weight="nope")
    with pytest.raises(DataError, match="not numeric"):
        concentration_nodes(uniform.assign(kind="house"), 5, weight="kind")
    with pytest.raises(DataError, match="negative"):
        concentration_nodes(uniform.assign(w=-1.0), 5, weight="w")
    with pytest.raises(DataError, match="zero everywhere"):
        concentration_nodes(uniform.assign(w=0.0), 5, weight="w")
    with pytest.raises(DataError, match="does not intersect"):
        concentration_nodes(uniform, 5, study_area=shapely.box(5000, 5000, 6000, 6000))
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
