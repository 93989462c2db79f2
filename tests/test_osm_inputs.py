"""Inputs a planner actually has: OpenStreetMap extracts of a town, their exports, GeoParquet."""

from __future__ import annotations

import inspect
import re
import sys

import geopandas as gpd
import numpy as np
import pytest
import shapely

from urbangng import (
    InputFileError,
    ParameterError,
    UrbanGNGWarning,
    datasets,
    load_buildings,
    load_parcels,
    load_roads,
    mesh_from,
    read_layer,
    to_metric,
)
from urbangng.loaders import roads, street_graph
from urbangng.loaders.buildings import DWELLING_RULES
from urbangng.loaders.roads import ROAD_CLASS_WEIGHTS, class_values, highway_class, highway_classes

EXTRACTS = ("helsinki", "leeds", "west-oakland")


# ------------------------------------------------------ read_layer of an extract
def test_an_extract_read_without_a_layer_points_to_the_building_and_road_loaders():
    with pytest.raises(InputFileError) as info:
        read_layer(datasets.get_path("helsinki"))
    message = str(info.value)
    assert "OpenStreetMap extract" in message and "choose one with" not in message
    for hint in ("load_buildings", "load_roads", "--kind buildings", "--kind roads", "multipolygons",
                 "other_relations"):
        assert hint in message
    with pytest.raises(InputFileError, match="has no layer 'roads'; its layers are: points, lines"):
        read_layer(datasets.get_path("leeds"), layer="roads")


@pytest.mark.parametrize("name", EXTRACTS)
def test_extract_multipolygons_read_as_plain_features_are_valid_and_usable(name):
    from urbangng.domains import hotspots

    # Helsinki's multipolygons hold rings the extract's border cut to two points: reading them
    # raised a raw GEOSException, and 39 self-crossing ones broke the overlays downstream.
    layer = read_layer(datasets.get_path(name), layer="multipolygons")
    geoms = np.asarray(layer.geometry.values)
    assert len(layer) > 20 and shapely.is_valid(geoms).all() and not shapely.is_empty(geoms).any()
    assert set(layer.geom_type) <= {"Polygon", "MultiPolygon"}
    result = hotspots(to_metric(layer), 8, gi_star=False, random_state=0)
    assert len(result.points) == 8


def test_invalid_polygons_of_any_file_are_repaired_by_the_reader(tmp_path):
    bowtie = shapely.Polygon([(0, 0), (10, 10), (10, 0), (0, 10)])
    path = tmp_path / "plots.gpkg"
    gpd.GeoDataFrame({"name": ["bowtie", "square"]}, geometry=[bowtie, shapely.box(20, 0, 30, 10)],
                     crs=32633).to_file(path)
    layer = read_layer(path)
    assert layer.geometry.is_valid.all() and list(layer["name"]) == ["bowtie", "square"]
    assert layer.geometry.iloc[0].area == pytest.approx(50.0)  # the bow-tie's two triangles


# ------------------------------------------------------------------ dwellings
def test_helsinki_buildings_all_get_dwellings_and_say_where_they_come_from():
    buildings = load_buildings(datasets.get_path("helsinki"))
    dwellings = buildings["dwellings"].to_numpy()
    assert np.isfinite(dwellings).all() and (dwellings >= 0).all() and dwellings.sum() > 0
    sources = set(buildings["dwellings_source"])
    estimates = {"estimated: use", "estimated: floor area", "estimated: floor area, use unknown"}
    assert sources <= {"building:flats"} | estimates and estimates <= sources
    rule = buildings["building"].map(DWELLING_RULES)
    assert (buildings.loc[rule == "none", "dwellings"] == 0).all() and (rule == "none").sum() > 10
    flats = buildings[buildings["building"] == "apartments"]
    assert len(flats) > 10 and (flats["dwellings"] >= 1).all()
    assert set(flats["dwellings_source"]) == {"estimated: floor area"}
    assert set(buildings["use"]) == set(buildings["building"])  # OSM's use is its building type


def test_site_access_points_of_osm_buildings_weigh_by_their_dwellings():
    from urbangng.domains import site_access_points

    result = site_access_points(load_buildings(datasets.get_path("helsinki")), radius_m=100, random_state=0)
    assert result.metrics["weight"] == "dwellings" and result.metrics["dwellings_covered"] > 0.5


def test_the_dwelling_rule_on_a_small_town():
    kinds = ["house", "terrace", "apartments", "apartments", "commercial", "yes", "yes", None, "apartments",
             "SemiDetached_House"]
    sides = [12.0, 10.0, 20.0, 20.0, 30.0, 5.0, 10.0, 10.0, 10.0, 8.0]
    # A terrace row of 6 houses of 50 m² each: 300 m² in a 30 x 10 box.
    boxes = [shapely.box(100 * i, 0, 100 * i + s, s) for i, s in enumerate(sides)]
    boxes[1] = shapely.box(100, 0, 130, 10)
    town = gpd.GeoDataFrame(
        {"building": kinds,
         "building:levels": [2, 2, 5, 5, 3, 1, 4, 1, 1, 2],
         "building:flats": [None, None, "12", None, None, None, None, None, "4-6", None]},
        geometry=boxes, crs=32633,
    )
    out = load_buildings(town)
    # house 1; terrace 300 / 50; flats tag 12; 20x20x5 = 2000 m² / 80 = 25; commercial 0; a 25 m² shed 0;
    # unknown 100 m² x 4 = 400 / 80 = 5; no type 100 / 80 = 1.25 -> 1; apartments with an unusable
    # building:flats: 100 / 80 -> 1; a semi-detached half 1, whatever its case.
    assert out["dwellings"].tolist() == [1, 6, 12, 25, 0, 0, 5, 1, 1, 1]
    # building:flats is the data's own count; the other buildings are estimated.
    assert out["dwellings_source"].tolist() == [
        "estimated: use", "estimated: use", "building:flats", "estimated: floor area", "estimated: use",
        "estimated: floor area, use unknown", "estimated: floor area, use unknown",
        "estimated: floor area, use unknown", "estimated: floor area", "estimated: use",
    ]


def test_unknown_levels_estimate_dwellings_from_the_footprint():
    town = gpd.GeoDataFrame({"building": ["apartments"]}, geometry=[shapely.box(0, 0, 20, 20)], crs=32633)
    out = load_buildings(town, default_levels=None)
    assert np.isnan(out["floor_area_m2"].iloc[0]) and out["dwellings"].iloc[0] == 5.0  # 400 / 80


def test_dwelling_counts_in_the_data_are_kept():
    buildings = load_buildings(datasets.get_path("catastro-tenerife"))
    raw = gpd.read_file(datasets.get_path("catastro-tenerife"))
    counted = buildings["dwellings_source"] == "dwellings"
    assert counted.sum() == raw["dwellings"].notna().sum()
    assert buildings.loc[counted, "dwellings"].sum() == raw["dwellings"].sum() == buildings["dwellings"].sum()
    assert (buildings.loc[counted, "dwellings"] == 0).any()  # a count of 0 stays 0


def test_a_missing_weight_column_names_the_likely_weights_first():
    buildings = load_buildings(datasets.get_path("leeds"))
    with pytest.raises(ParameterError) as info:
        mesh_from(buildings, weight="dwelling")
    message = str(info.value)
    assert message.startswith("weight column 'dwelling' not in the layer; did you mean 'dwellings'")
    assert "'floor_area_m2', 'dwellings', 'area_m2' or None" in message
    assert "its columns" not in message and "\n" not in message  # a close name, not the whole list
    raw = to_metric(read_layer(datasets.get_path("leeds"), layer="multipolygons"))
    with pytest.raises(ParameterError, match=r"use None .*or load the layer with load_buildings"):
        mesh_from(raw, weight="dwellings")


# ------------------------------------------------------------------ GeoParquet
@pytest.fixture
def parquet_buildings(tmp_path):
    pytest.importorskip("pyarrow")
    path = tmp_path / "buildings.parquet"
    squares = gpd.GeoDataFrame({"building": ["house", "apartments"], "building:levels": [2, 4]},
                               geometry=[shapely.box(440000, 4474000, 440010, 4474010),
                                         shapely.box(440020, 4474000, 440040, 4474020)], crs=25830)
    squares.to_crs(4326).to_parquet(path)
    return path


def test_geoparquet_is_read_by_every_loader(parquet_buildings):
    layer = read_layer(parquet_buildings)
    assert len(layer) == 2 and layer.crs.to_epsg() == 4326
    buildings = load_buildings(parquet_buildings)
    assert buildings["floor_area_m2"].round().tolist() == [200.0, 1600.0]
    assert buildings["dwellings"].tolist() == [1.0, 20.0]
    assert load_parcels(parquet_buildings)["area_m2"].round().tolist() == [100.0, 400.0]
    geoparquet = parquet_buildings.with_suffix(".geoparquet")
    geoparquet.write_bytes(parquet_buildings.read_bytes())
    assert len(read_layer(geoparquet)) == 2


def test_geoparquet_without_pyarrow_names_the_extra(parquet_buildings, monkeypatch):
    import urbangng.loaders.vector as vector

    monkeypatch.setattr(vector.pyogrio, "list_drivers", lambda *a, **k: {})  # a GDAL without Parquet
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(InputFileError, match=re.escape("pip install 'urbangng[parquet]'")):
        read_layer(parquet_buildings)


def test_a_corrupt_geoparquet_file_is_an_input_error(tmp_path):
    pytest.importorskip("pyarrow")
    path = tmp_path / "broken.parquet"
    path.write_bytes(b"PAR1 not really")
    with pytest.raises(InputFileError, match="cannot read .*broken.parquet"):
        read_layer(path)


# ------------------------------------------------------- osmnx exports of streets
def test_an_osmnx_export_of_streets_counts_each_street_once(helsinki_roads, tmp_path):
    import osmnx as ox

    path = tmp_path / "streets.gpkg"
    ox.save_graph_geopackage(helsinki_roads.graph, path, directed=True)  # one line per direction
    streets = helsinki_roads.streets
    n_lines = helsinki_roads.graph.number_of_edges()
    with pytest.warns(UrbanGNGWarning, match=rf"draws {n_lines - len(streets):,} of its {n_lines:,} lines twice"):
        again = load_roads(path, layer="edges")
    # Each line was two two-way edges, so every two-way street counted four times.
    assert again.graph.number_of_edges() == 2 * len(streets)
    assert len(again.streets) == len(streets)
    assert again.streets["length"].sum() == pytest.approx(streets["length"].sum(), rel=0.01)
    # The export writes merged streets' classes as text: they weigh as in the graph.
    exported = gpd.read_file(path, layer="edges")["highway"]
    assert exported.str.startswith("[").sum() > 50
    assert again.streets["road_weight"].sum() == pytest.approx(streets["road_weight"].sum())


def test_an_undirected_osmnx_export_loads_without_a_warning(helsinki_roads, tmp_path, recwarn):
    import osmnx as ox

    path = tmp_path / "streets.gpkg"
    ox.save_graph_geopackage(helsinki_roads.graph, path)  # osmnx's default: one line per street
    again = load_roads(path, layer="edges")
    assert not [w for w in recwarn if "twice" in str(w.message)]
    assert len(again.streets) == len(helsinki_roads.streets)


def test_a_line_drawn_both_ways_is_one_street_but_other_ways_stay_apart():
    there, back = shapely.LineString([(0, 0), (60, 10), (100, 0)]), shapely.LineString([(100, 0), (60, 10), (0, 0)])
    lines = gpd.GeoDataFrame({"osmid": [7, 7, 8]}, geometry=[there, back, back], crs=32633)
    with pytest.warns(UrbanGNGWarning, match="draws 1 of its 3 lines twice"):
        net = load_roads(lines)
    assert len(net.streets) == 2 and net.graph.number_of_edges() == 4  # way 8 is a street of its own


def test_list_valued_highway_text_picks_a_known_class():
    assert highway_classes("['primary_link', 'residential']") == ["primary", "residential"]
    assert highway_class("['disused', 'path', 'residential']") == "path"
    assert highway_class("[not a list") == "[not a list" and highway_class(None) is None
    # An unparsed "['service', 'footway']" is an unknown class, which weighs 1.
    assert class_values(["['service', 'footway']", ["service", "footway"], "service", None],
                        ROAD_CLASS_WEIGHTS).tolist() == [0.5, 0.5, 0.5, 1.0]


def test_bike_costs_read_list_valued_text_too():
    from urbangng.domains._streets import BIKE_COST, _bike_factor

    edges = gpd.GeoDataFrame({"highway": ["['cycleway', 'footway']", "cycleway"],
                              "maxspeed": ["['20', '30']", None]}, geometry=[None, None])
    np.testing.assert_allclose(_bike_factor(edges), [BIKE_COST["footway"] * 0.8, BIKE_COST["cycleway"]])


# ------------------------------------------------------------ network filters
#: Ways each network_type kept on the bundled extracts with osmnx 2.1's own filter strings.
KEPT_WAYS = {
    "helsinki": {"all": 2538, "drive": 913, "bike": 1278, "walk": 2397},
    "leeds": {"all": 180, "drive": 43, "bike": 100, "walk": 174},
    "west-oakland": {"all": 31, "drive": 17, "bike": 23, "walk": 29},
}


@pytest.mark.parametrize("name", EXTRACTS)
def test_network_filters_keep_the_ways_osmnx_kept(name):
    _, ways = street_graph._read_extract(datasets.get_path(name))
    for network_type, count in KEPT_WAYS[name].items():
        keep = street_graph._network_filter(network_type)
        assert sum(keep(tags) for _, _, tags in ways) == count, network_type


def test_network_filters_match_the_installed_osmnx():
    # The table copies osmnx's Overpass filters; where the installed osmnx still has its
    # private builder, check the copy against it, so an osmnx change shows up here.
    overpass = pytest.importorskip("osmnx._overpass")
    build = getattr(overpass, "_get_network_filter", None)
    if build is None:
        pytest.skip("this osmnx builds its filters differently")
    for network_type, conditions in roads.NETWORK_FILTERS.items():
        text = build(network_type)
        assert text.startswith('["highway"]')
        assert re.findall(r'\["([^"]+)"!~"([^"]*)"\]', text) == list(conditions)
    assert not re.search(r"(from|import)\s+osmnx\._", inspect.getsource(roads))  # no private osmnx import

