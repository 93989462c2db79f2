"""Every parameter is checked before any data is read; resources are bounded by the input and the machine."""

from __future__ import annotations

import inspect
import logging
import re
import time
import warnings

import geopandas as gpd
import numpy as np
import pandas as pd
import pytest
import shapely
from conftest import UTM33N, grid_centres, square_footprints

from urbangng import DataError, ParameterError, datasets, load_roads, mesh_from, simplify
from urbangng._support import resources
from urbangng.domains import (
    check_access_point_parameters,
    check_concentration_parameters,
    check_hotspot_parameters,
    check_network_parameters,
    check_stability_parameters,
    concentration_nodes,
    design_network,
    hotspot_stability,
    hotspots,
    site_access_points,
)
from urbangng.mesh.layers import check_mesh_parameters
from urbangng.simplification import check_simplify_parameters

MiB = 2**20


class Tripwire:
    """Stands for data that must not be read: any attribute access fails the test."""

    def __getattr__(self, name):
        raise AssertionError(f"the data was read (.{name}) before the parameters were checked")

    def __len__(self):
        raise AssertionError("the data was read (len) before the parameters were checked")


@pytest.fixture(scope="module")
def town():
    return square_footprints(grid_centres(300.0, 20.0), size=8, dwellings=np.arange(225) % 5 + 1.0)


@pytest.fixture(scope="module")
def leeds():
    return load_roads(datasets.get_path("leeds"))


@pytest.fixture
def little_memory(monkeypatch):
    """Pretend the machine has ``little_memory(bytes)`` available."""

    def set_to(n_bytes: int) -> None:
        monkeypatch.setattr(resources, "available_memory", lambda: int(n_bytes))

    return set_to


# ------------------------------------------------------------ the check functions alone
BAD = [
    (check_simplify_parameters, (2,), {}, "n_nodes must be an integer >= 3, got 2"),
    (check_simplify_parameters, (3.5,), {}, "n_nodes must be an integer"),
    (check_simplify_parameters, (10,), dict(n_iter=-1), "n_iter must be a positive integer .*got -1"),
    (check_simplify_parameters, (10,), dict(epoch_length=0), "epoch_length must be a positive integer"),
    (check_simplify_parameters, (10,), dict(schedule="linear"), "schedule must be .*got 'linear'"),
    (check_simplify_parameters, (10,), dict(init="grid"), "init must be 'sample', 'spread' or 'uniform'"),
    (check_simplify_parameters, (10,), dict(eps_winner=0), r"eps_winner must be a number in \(0, 1\], got 0"),
    (check_simplify_parameters, (10,), dict(eps_winner=0.01, eps_neighbor=0.1), "must not exceed eps_winner"),
    (check_simplify_parameters, (10,), dict(final_step_ratio=2.0), "final_step_ratio .*got 2.0"),
    (check_simplify_parameters, (10,), dict(reconstruction="fancy"), "reconstruction must be one of"),
    (check_simplify_parameters, (10,), dict(eps=0.1), "unknown GNG2D parameter 'eps'"),
    (check_simplify_parameters, (10,), dict(random_state=-1), "random_state must be a non-negative integer"),
    (check_simplify_parameters, (10,), dict(n_iter=10**10, epoch_length=1),
     "10,000,000,000 epochs, more than 1,000,000"),
    (check_simplify_parameters, (10,), dict(progress="yes"), "progress must be True or False"),
    (check_mesh_parameters, (), dict(densify=0), "densify must be a positive spacing in metres, got 0"),
    (check_mesh_parameters, (), dict(densify=float("nan")), "densify must be a positive"),
    (check_mesh_parameters, (), dict(max_edge=-1.0), "max_edge must be a positive length in metres, got -1.0"),
    (check_mesh_parameters, (), dict(points="middle"), "points must be 'centroid', 'vertices' or 'nodes'"),
    (check_mesh_parameters, (), dict(clip="hull"), "clip must be 'auto'"),
    (check_mesh_parameters, (), dict(clip=shapely.Point(0, 0)), "clip must be 'auto', a shapely"),
    (check_mesh_parameters, (), dict(weight=5), "weight must be a column name, .*got int"),
    (check_mesh_parameters, (), dict(roads=False, points="nodes"), "points must be 'centroid' or 'vertices'"),
    (check_mesh_parameters, (), dict(roads=False, densify=10.0), "densify applies to road networks only"),
    (check_mesh_parameters, (), dict(roads=True, points="centroid"), "points must be 'nodes'"),
    (check_mesh_parameters, (), dict(roads=True, weight=np.ones(3)), "weight of a road network must be"),
    (check_concentration_parameters, (2,), {}, "n_nodes must be an integer >= 3, got 2"),
    (check_concentration_parameters, (5,), dict(weight=3.0), "weight must be a column name"),
    (check_concentration_parameters, (5,), dict(study_area=shapely.Point(0, 0)), "study_area must be"),
    (check_concentration_parameters, (5,), dict(study_area="area.gpkg"), "study_area must be"),
    (check_concentration_parameters, (5,), dict(eps_winner=2.0), "eps_winner"),
    (check_hotspot_parameters, (2,), {}, "n_points must be an integer >= 3, got 2"),
    (check_hotspot_parameters, (5,), dict(gi_cell_m=0), "gi_cell_m must be a positive cell side in metres, got 0"),
    (check_hotspot_parameters, (5,), dict(gi_permutations=-1), "gi_permutations must be an integer >= 0, got -1"),
    (check_hotspot_parameters, (5,), dict(gi_permutations=10**9), "gi_permutations must be at most 100,000"),
    (check_hotspot_parameters, (5,), dict(gi_star="yes"), "gi_star must be True, False or None"),
    (check_hotspot_parameters, (5,), dict(schedule="x"), "schedule must be"),
    (check_hotspot_parameters, (5,), dict(value=[1, 2]), None),  # an array is fine: checked against the data
    (check_stability_parameters, (5,), dict(runs=1), "runs must be an integer >= 2, got 1"),
    (check_stability_parameters, (5,), dict(runs=10**6), "runs must be at most 1,000"),
    (check_stability_parameters, (5,), dict(top_k=6), r"top_k must be an integer from 1 to n_points \(5\), got 6"),
    (check_stability_parameters, (5,), dict(drop=0.7), "drop must be a share of the features from 0 to below 0.5"),
    (check_stability_parameters, (5,), dict(random_state="x"), "random_state must be a non-negative integer"),
    (check_stability_parameters, (5,), dict(random_state=None), "random_state must be a non-negative integer"),
    (check_network_parameters, (2,), {}, "n_nodes must be an integer >= 3, got 2"),
    (check_network_parameters, (5,), dict(link="star"), "link must be one of mesh, mst, greedy_triangulation"),
    (check_network_parameters, (5,), dict(max_link_m=-1), "max_link_m must be a positive distance in metres"),
    (check_network_parameters, (5,), dict(max_link_m=True), "max_link_m must be a positive distance"),
    (check_network_parameters, (5,), dict(weight=np.ones(3)), "weight of a road network must be"),
    (check_access_point_parameters, (), dict(radius_m=0), "radius_m must be a positive distance in metres, got 0"),
    (check_access_point_parameters, (), dict(radius_m=float("inf")), "radius_m must be a positive distance"),
    (check_access_point_parameters, (), dict(radius_m=50, target_coverage=1.5), r"target_coverage .*\(0, 1\]"),
    (check_access_point_parameters, (), dict(radius_m=50, n_aps=2), "n_aps must be an integer >= 3 or None, got 2"),
    (check_access_point_parameters, (), dict(radius_m=50, n_aps=2.5), "n_aps must be an integer >= 3 or None"),
    (check_access_point_parameters, (), dict(radius_m=50, capacity=0), "capacity must be a positive weight"),
    (check_access_point_parameters, (), dict(radius_m=50, epoch_length=-5), "epoch_length"),
]


@pytest.mark.parametrize(("check", "args", "kwargs", "match"), BAD,
                         ids=[f"{c.__name__}-{a}-{k}" for c, a, k, _ in BAD])
def test_each_check_function_alone_refuses_a_bad_value(check, args, kwargs, match):
    if match is None:
        check(*args, **kwargs)
        return
    with pytest.raises(ParameterError, match=match):
        check(*args, **kwargs)


@pytest.mark.parametrize(("check", "args", "kwargs"), [
    (check_simplify_parameters, (50,),
     dict(random_state=0, reconstruction="planar", n_iter=1000, schedule="exponential")),
    (check_mesh_parameters, (), dict(points="vertices", weight="dwellings", clip=None, max_edge=50.0)),
    (check_mesh_parameters, (), dict(roads=True, weight="road_class", densify=20.0)),
    (check_concentration_parameters, (12,), dict(weight=None, study_area=shapely.box(0, 0, 1, 1))),
    (check_hotspot_parameters, (8,), dict(value="dwellings", gi_star=False, gi_cell_m=50.0, gi_permutations=999)),
    (check_stability_parameters, (8,), dict(top_k=3, runs=4, drop=0.05, random_state=np.random.default_rng(0))),
    (check_network_parameters, (8,), dict(link="mst", max_link_m=500.0, weight=None)),
    (check_access_point_parameters, (), dict(radius_m=150, n_aps=None, target_coverage=0.9, capacity=40.0)),
])
def test_good_parameters_pass_the_checks(check, args, kwargs):
    assert check(*args, **kwargs) is None


@pytest.mark.parametrize(("entry", "check", "data_args"), [
    (simplify, check_simplify_parameters, 1),
    (mesh_from, check_mesh_parameters, 1),
    (concentration_nodes, check_concentration_parameters, 1),
    (hotspots, check_hotspot_parameters, 1),
    (hotspot_stability, check_stability_parameters, 1),
    (design_network, check_network_parameters, 1),
    (site_access_points, check_access_point_parameters, 1),
])
def test_each_check_takes_the_keywords_of_its_entry_point(entry, check, data_args):
    def shape(f, skip=0):
        return [(p.name, p.kind, p.default) for p in list(inspect.signature(f).parameters.values())[skip:]]

    mine = {name: (kind, default) for name, kind, default in shape(check)}
    for name, kind, default in shape(entry, data_args):
        assert name in mine, f"{check.__name__} lacks {name}"
        assert mine[name] == (kind, default), f"{check.__name__}({name}) differs from {entry.__name__}"


# ------------------------------------------------------------ the entry points check first
@pytest.mark.parametrize(("call", "match"), [
    (lambda: simplify(Tripwire(), 2), "n_nodes must be an integer >= 3"),
    (lambda: simplify(Tripwire(), 10, schedule="linear"), "schedule"),
    (lambda: mesh_from(Tripwire(), densify=0), "densify must be a positive"),
    (lambda: mesh_from(Tripwire(), max_edge=0), "max_edge"),
    (lambda: concentration_nodes(Tripwire(), 2), "n_nodes"),
    (lambda: concentration_nodes(Tripwire(), 5, n_iter=0), "n_iter"),
    (lambda: hotspots(Tripwire(), 5, gi_permutations=10**9), "gi_permutations"),
    (lambda: hotspots(Tripwire(), 5, gi_cell_m=-1), "gi_cell_m"),
    (lambda: hotspot_stability(Tripwire(), 5, runs=1), "runs"),
    (lambda: design_network(Tripwire(), 5, link="star"), "link"),
    (lambda: design_network(Tripwire(), 100_000), "n_nodes=100000"),
    (lambda: site_access_points(Tripwire(), radius_m=0), "radius_m"),
    (lambda: site_access_points(Tripwire(), radius_m=50, n_aps=2), "n_aps"),
])
def test_every_entry_point_checks_its_parameters_before_it_reads_the_data(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


# ------------------------------------------------------------ resources
def test_available_memory_is_a_positive_number_of_bytes():
    assert resources.available_memory() > 0


def test_available_memory_falls_back_when_proc_meminfo_is_missing(monkeypatch, tmp_path):
    monkeypatch.setattr(resources, "MEMINFO", str(tmp_path / "no-meminfo"))
    assert resources.available_memory() > 0
    monkeypatch.setattr(resources, "_sysconf_available", lambda: None)
    assert resources.available_memory() == resources.FALLBACK_AVAILABLE


def test_meminfo_is_read_as_kibibytes(monkeypatch, tmp_path):
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       24683540 kB\nMemFree:  100 kB\nMemAvailable:   2048 kB\n")
    monkeypatch.setattr(resources, "MEMINFO", str(meminfo))
    monkeypatch.setattr(resources, "CGROUP_LIMITS", ())
    assert resources.available_memory() == 2048 * 1024


def test_a_cgroup_limit_lowers_the_available_memory(monkeypatch, tmp_path):
    meminfo, limit, usage = tmp_path / "meminfo", tmp_path / "memory.max", tmp_path / "memory.current"
    meminfo.write_text("MemAvailable:   20971520 kB\n")  # 20 GiB free on the host
    limit.write_text("1073741824\n")  # 1 GiB for this container
    usage.write_text("268435456\n")  # of which 256 MiB are used
    monkeypatch.setattr(resources, "MEMINFO", str(meminfo))
    monkeypatch.setattr(resources, "CGROUP_LIMITS", ((str(limit), str(usage)),))
    assert resources.available_memory() == 768 * MiB
    limit.write_text("max\n")
    assert resources.available_memory() == 20 * 1024 * MiB


def test_byte_counts_read_as_people_write_them():
    assert resources.format_bytes(81.7 * 2**30) == "81.7 GiB"
    assert resources.format_bytes(512) == "512 bytes"
    assert resources.format_bytes(3 * MiB) == "3.0 MiB"


def test_densify_too_fine_for_the_memory_is_refused_quickly_and_names_the_limit(leeds, little_memory):
    little_memory(8 * MiB)
    start = time.perf_counter()
    with pytest.raises(ParameterError) as info:
        mesh_from(leeds, densify=0.2)
    assert time.perf_counter() - start < 2.0
    message = str(info.value)
    assert re.search(r"densify=0\.2 would put [\d.,]+ points on [\d.]+ km of streets \(about [\d.]+ MiB", message), \
        message
    assert "8.0 MiB of memory" in message, message
    spacing = float(re.search(r"use a spacing of at least ([\d.]+) m", message).group(1))
    mesh = mesh_from(leeds, densify=spacing)  # the advice works
    assert mesh.n_vertices * resources.DENSIFY_BYTES_PER_POINT <= 8 * MiB


def test_densify_of_a_micrometre_is_refused_before_the_streets_are_read():
    with pytest.raises(ParameterError, match=r"densify=1e-06 is finer than .*use a spacing of at least 0.1 m"):
        mesh_from(Tripwire(), densify=1e-6)
    with pytest.raises(ParameterError, match=r"densify=1e-06 is finer than"):
        check_mesh_parameters(densify=1e-6)


def test_the_memory_check_counts_the_street_length_without_allocating_the_points(leeds, little_memory):
    import osmnx as ox

    length_km = shapely.length(np.asarray(ox.graph_to_gdfs(leeds.graph, nodes=False).geometry.values)).sum() / 1000
    little_memory(64 * MiB)
    start = time.perf_counter()
    with pytest.raises(ParameterError, match=r"densify=0.1 would put [\d,]+ points on ([\d.]+) km") as info:
        mesh_from(leeds, densify=0.1)
    assert time.perf_counter() - start < 2.0
    # Two-way streets count once: about half the directed length.
    km = float(re.search(r"on ([\d.]+) km", str(info.value)).group(1))
    assert 0.4 * length_km < km < 0.6 * length_km


def test_gi_permutations_beyond_the_memory_are_refused_before_training(town, little_memory, monkeypatch):
    import urbangng.domains.acupuncture as acupuncture

    monkeypatch.setattr(acupuncture, "serve", lambda *a, **k: pytest.fail("GNG2D ran before the check"))
    little_memory(1 * MiB)
    with pytest.raises(ParameterError, match=r"gi_permutations=99999 .*about 24.4 MiB.*1.0 MiB of memory"):
        hotspots(town, 5, gi_permutations=99_999)
    with pytest.raises(ParameterError, match="gi_permutations must be at most 100,000, got 1,000,000,000"):
        hotspots(town, 5, gi_permutations=10**9)


def test_gi_cells_too_small_for_the_study_area_are_refused_before_training(town, monkeypatch):
    import urbangng.domains.acupuncture as acupuncture

    monkeypatch.setattr(acupuncture, "serve", lambda *a, **k: pytest.fail("GNG2D ran before the check"))
    with pytest.raises(ParameterError, match=r"gi_cell_m=0.5 makes more than 250,000 Gi\* cells .*at least 1 m"):
        hotspots(town, 5, gi_cell_m=0.5, gi_star=True)
    area = gpd.GeoDataFrame(geometry=[shapely.box(-5000, -5000, 5000, 5000)], crs=UTM33N)
    with pytest.raises(ParameterError, match=r"gi_cell_m=10 makes more than 250,000 Gi\* cells .*at least 20 m"):
        hotspots(town, 5, gi_cell_m=10, gi_star=True, study_area=area)


def test_training_epochs_beyond_the_memory_are_refused(little_memory):
    little_memory(1 * MiB)
    with pytest.raises(ParameterError, match=r"n_iter / epoch_length gives 100,000 epochs .*about 3.8 MiB"):
        check_simplify_parameters(10, n_iter=100_000, epoch_length=1)
    check_simplify_parameters(10, n_iter=1000, epoch_length=1)


def test_key_nodes_beyond_the_memory_are_refused(little_memory):
    little_memory(64 * MiB)
    with pytest.raises(ParameterError, match=r"n_nodes=2000 key nodes .*about 244.1 MiB.*64.0 MiB of memory"):
        check_network_parameters(2000)
    check_network_parameters(500)


def test_a_street_network_too_wide_for_the_coverage_raster_is_refused_before_meshing(leeds, little_memory,
                                                                                      monkeypatch):
    import urbangng.mesh.layers

    monkeypatch.setattr(urbangng.mesh.layers, "mesh_from", lambda *a, **k: pytest.fail("meshed before the check"))
    little_memory(100 * 1024)
    with pytest.raises(DataError, match=r"the streets span [\d.]+ x [\d.]+ km, so the coverage raster of 20 m cells "
                                        r"has [\d,]+ cells \(about .*\): design the network district by district"):
        design_network(leeds, 5)


def test_key_nodes_too_many_for_their_distances_to_every_street_node_are_refused(leeds, little_memory, monkeypatch):
    import urbangng.mesh.layers

    monkeypatch.setattr(urbangng.mesh.layers, "mesh_from", lambda *a, **k: pytest.fail("meshed before the check"))
    little_memory(12 * 1024)
    n_streets = leeds.graph.number_of_nodes()
    with pytest.raises(ParameterError, match=rf"n_nodes=10 key nodes over {n_streets:,} street nodes need a "
                                             rf"10 x {n_streets:,} table .*: ask for at most \d+ key nodes"):
        design_network(leeds, 10)


def test_stability_runs_beyond_the_memory_are_refused_before_the_first_run(town, little_memory, monkeypatch):
    import urbangng.domains.acupuncture as acupuncture

    monkeypatch.setattr(acupuncture, "hotspots", lambda *a, **k: pytest.fail("a run started before the check"))
    little_memory(1 * MiB)
    with pytest.raises(ParameterError, match=r"runs=1000 .*225 features.*: use fewer runs"):
        hotspot_stability(town, 5, runs=1000)


# ------------------------------------------------------------ weights as arrays
@pytest.fixture(scope="module")
def points_layer():
    xy = np.random.default_rng(2).random((50, 2)) * 100
    return gpd.GeoDataFrame({"w": np.arange(1.0, 51.0)}, geometry=shapely.points(xy), crs=UTM33N)


def test_mesh_from_takes_a_numpy_array_of_one_weight_per_feature(points_layer):
    by_column = mesh_from(points_layer, weight="w", clip=None)
    by_array = mesh_from(points_layer, weight=points_layer["w"].to_numpy(), clip=None)
    np.testing.assert_array_equal(by_array.weights, by_column.weights)
    np.testing.assert_array_equal(mesh_from(points_layer, weight=list(range(1, 51)), clip=None).weights,
                                  by_column.weights)


def test_mesh_from_aligns_a_series_weight_to_the_layer_index(points_layer):
    shuffled = points_layer["w"].sample(frac=1.0, random_state=0)
    np.testing.assert_array_equal(mesh_from(points_layer, weight=shuffled, clip=None).weights,
                                  mesh_from(points_layer, weight="w", clip=None).weights)


@pytest.mark.parametrize(("weight", "match"), [
    (np.ones(49), r"weight must have one value per feature \(50\), got 49"),
    (np.ones((50, 2)), r"weight must have one value per feature.*, got an array of shape \(50, 2\)"),
    (pd.Series(np.ones(50), index=np.arange(100, 150)), "weight is a Series whose index misses 50 of the layer's"),
    (np.array(["a"] * 50), "weight is not numeric"),
    (-np.ones(50), "weight has negative values"),
    (np.zeros(50), "weight is zero everywhere"),
])
def test_a_bad_weight_array_is_refused_with_what_to_pass(points_layer, weight, match):
    with pytest.raises((ParameterError, DataError), match=match):
        mesh_from(points_layer, weight=weight)


def test_the_domains_take_a_weight_array_and_give_what_its_column_gives(town):
    values = town["dwellings"].to_numpy()
    a = concentration_nodes(town, 5, weight=values, random_state=0)
    b = concentration_nodes(town, 5, weight="dwellings", random_state=0)
    np.testing.assert_array_equal(a.nodes.get_coordinates(), b.nodes.get_coordinates())
    np.testing.assert_array_equal(a.buildings["weight"], values)  # the array is kept, as a column of its role
    h = hotspots(town, 4, value=town["dwellings"].rename("need"), gi_star=False, random_state=0)
    assert h.metrics["value"] == "need"  # the Series' name
    w = site_access_points(town, radius_m=80, n_aps=4, weight=values, random_state=0)
    assert w.metrics["weight_covered"] > 0
    st = hotspot_stability(town, 4, runs=2, value=values, random_state=0)
    assert st.runs == 2


def test_a_road_network_refuses_a_weight_array(leeds):
    with pytest.raises(ParameterError, match="weight of a road network must be 'road_class', the name of a numeric "
                                             "edge attribute or None, got ndarray"):
        mesh_from(leeds, weight=np.ones(10))
    with pytest.raises(ParameterError, match="weight of a road network must be"):
        design_network(leeds, 5, weight=np.ones(10))


# ------------------------------------------------------------ non-GeoDataFrames
def _plain(town):
    return pd.DataFrame(town)


@pytest.mark.parametrize(("name", "call"), [
    ("layer", lambda df: mesh_from(df)),
    ("buildings", lambda df: concentration_nodes(df, 5)),
    ("layer", lambda df: hotspots(df, 5)),
    ("layer", lambda df: hotspot_stability(df, 5)),
    ("buildings", lambda df: site_access_points(df, radius_m=50)),
])
def test_a_plain_dataframe_is_refused_with_how_to_make_a_geodataframe(town, name, call):
    with pytest.raises(DataError) as info:
        call(_plain(town))
    message = str(info.value)
    assert message.startswith(f"{name} must be a GeoDataFrame"), message
    assert "got DataFrame" in message and "geopandas.GeoDataFrame(df, geometry='geometry', crs=...)" in message


def test_a_plain_dataframe_of_buildings_for_a_bike_network_is_refused(leeds, town):
    with pytest.raises(DataError, match="buildings must be a GeoDataFrame .*got DataFrame"):
        design_network(leeds, 5, buildings=_plain(town))
    with pytest.raises(DataError, match="buildings must be a GeoDataFrame .*got str"):
        check_network_parameters(5, buildings="buildings.gpkg")


def test_a_dataframe_of_coordinates_is_told_about_points_from_xy():
    df = pd.DataFrame({"x": [0.0, 1.0, 2.0], "y": [0.0, 1.0, 0.0]})
    with pytest.raises(DataError, match=r"geopandas.points_from_xy\(df.x, df.y\)"):
        mesh_from(df)


def test_a_geodataframe_without_an_active_geometry_is_refused_clearly(town):
    bare = gpd.GeoDataFrame({"dwellings": town["dwellings"]})
    for call in (lambda: mesh_from(bare), lambda: concentration_nodes(bare, 5), lambda: hotspots(bare, 5)):
        with pytest.raises(DataError, match="has no active geometry column: set one with .set_geometry"):
            call()
    with pytest.raises(DataError, match="study_area has no active geometry column"):
        concentration_nodes(town, 5, study_area=bare)


def test_the_error_never_leaks_an_attribute_error(town):
    for bad in (pd.DataFrame(town), gpd.GeoDataFrame({"a": [1]}), "buildings.gpkg", [shapely.Point(0, 0)]):
        for call in (mesh_from, lambda x: concentration_nodes(x, 5), lambda x: site_access_points(x, radius_m=9)):
            with pytest.raises(DataError):
                call(bad)


# ------------------------------------------------------------ NaN weights
def _with_missing(layer: gpd.GeoDataFrame, column: str, n: int) -> gpd.GeoDataFrame:
    values = layer[column].to_numpy(dtype=float).copy()
    values[:n] = np.nan
    return layer.assign(**{column: values})


def test_missing_weights_warn_with_the_column_the_count_and_the_fix(points_layer, caplog):
    layer = _with_missing(points_layer, "w", 3)
    with caplog.at_level(logging.WARNING, logger="urbangng"), pytest.warns(UserWarning) as record:
        mesh_from(layer, weight="w", clip=None)
    message = str(record[0].message)
    assert "weight column 'w': 3 of 50 values are missing (NaN) and count as 0" in message
    assert "fillna" in message
    assert record[0].filename == __file__  # the warning points at the caller's line
    assert [r.levelno for r in caplog.records if "missing" in r.getMessage()] == [logging.WARNING]


def test_missing_weights_warn_at_the_caller_of_each_domain(town, caplog):
    layer = _with_missing(town, "dwellings", 7)
    for call in (lambda: concentration_nodes(layer, 5, weight="dwellings", random_state=0),
                 lambda: hotspots(layer, 5, value="dwellings", gi_star=False, random_state=0),
                 lambda: site_access_points(layer, radius_m=80, n_aps=4, random_state=0)):
        with pytest.warns(UserWarning, match=r"column 'dwellings': 7 of 225 values are missing") as record:
            call()
        assert [w.filename for w in record if "missing" in str(w.message)] == [__file__]


def test_missing_values_warn_once_for_a_whole_stability_study(town, caplog):
    layer = _with_missing(town, "dwellings", 7)
    with caplog.at_level(logging.WARNING, logger="urbangng"), warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        hotspot_stability(layer, 4, runs=3, value="dwellings", random_state=0)
    assert len([w for w in record if "missing" in str(w.message)]) == 1
    assert len([r for r in caplog.records if "missing" in r.getMessage()]) == 1


def test_missing_weights_are_seen_at_the_warning_level_that_quiet_keeps(points_layer, caplog):
    layer = _with_missing(points_layer, "w", 1)
    with caplog.at_level(logging.WARNING), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mesh_from(layer, weight="w", clip=None)
    assert any("1 of 50 values are missing" in r.getMessage() and r.levelno == logging.WARNING
               for r in caplog.records)


def test_a_count_a_use_works_out_itself_is_still_checked_by_gng2d():
    # 400 buildings 100 m apart, each out of every other's reach: the covering search trains GNG2D at about 380
    # nodes, a count it works out itself. The outer check saw the search's smallest count (3: 9,000 epochs of
    # one signal); at 380 the default budget makes 1.14 million, more than the limit, and GNG2D says so.
    scattered = square_footprints(grid_centres(2000.0, 100.0), size=4)
    with pytest.raises(ParameterError, match="epochs, more than 1,000,000"):
        site_access_points(scattered, radius_m=10, weight=None, epoch_length=1, random_state=0)


def test_a_reference_layer_is_checked_when_a_face_runs_the_use(town):
    from urbangng.analyses import run_analysis

    # A case file can read an input under another kind than the parameter wants: the use still refuses it.
    with pytest.raises(ParameterError, match="streets must be a RoadNetwork"):
        run_analysis("density", town, kind="buildings", n_nodes=5, streets=town, random_state=0)
