"""Street networks from the bundled OpenStreetMap extracts."""

from __future__ import annotations

import bz2

import geopandas as gpd
import networkx as nx
import numpy as np
import pytest
import shapely

from urbangng import DataError, InputFileError, ParameterError, RoadNetwork, datasets, load_roads, mesh_from


@pytest.mark.parametrize(("name", "epsg"), [("helsinki", 32635), ("leeds", 32630), ("west-oakland", 32610)])
def test_extracts_load_projected_to_their_utm_zone(name, epsg):
    roads = load_roads(datasets.get_path(name))
    assert isinstance(roads, RoadNetwork) and roads.crs.to_epsg() == epsg
    edges = roads.edges
    assert len(edges) > 50 and edges["highway"].notna().all()
    # Edge geometries are in metres and match osmnx's length attribute.
    np.testing.assert_allclose(edges.geometry.length, edges["length"], rtol=0.01)


def test_clipped_extract_is_trimmed_not_fatal(helsinki_roads):
    assert helsinki_roads.graph.number_of_nodes() > 2000
    nodes = helsinki_roads.nodes
    assert nodes.crs.to_epsg() == 32635 and "street_count" in nodes.columns


def test_network_types_filter_like_osmnx(helsinki_roads):
    drive = load_roads(datasets.get_path("helsinki"), network_type="drive")
    walk = load_roads(datasets.get_path("helsinki"), network_type="walk")
    assert drive.graph.number_of_edges() < walk.graph.number_of_edges() <= helsinki_roads.graph.number_of_edges()
    kinds = {h for v in drive.edges["highway"] for h in (v if isinstance(v, list) else [v])}
    assert not kinds & {"footway", "cycleway", "steps", "pedestrian", "service"}


def test_graph_input_and_crs_choice(helsinki_roads):
    again = load_roads(helsinki_roads.graph)
    assert again.graph is helsinki_roads.graph  # already metric and counted: used as it is
    other = load_roads(helsinki_roads.graph, crs="EPSG:3067")  # ETRS-TM35FIN
    assert other.crs.to_epsg() == 3067


def test_bad_sources(tmp_path):
    with pytest.raises(ParameterError, match="network_type must be one of"):
        load_roads(datasets.get_path("leeds"), network_type="tram")
    with pytest.raises(InputFileError, match="has 4 vector layers"):
        load_roads(datasets.get_path("bubenec"))
    cut = tmp_path / "cut.osm.pbf"
    cut.write_bytes(datasets.get_path("leeds").read_bytes()[:3000])
    with pytest.raises(InputFileError, match="cannot read"):
        load_roads(cut)
    no_streets = tmp_path / "houses.osm.bz2"
    xml = (b"<?xml version='1.0'?><osm version='0.6'><node id='1' lat='0' lon='0'/><node id='2' lat='0' "
           b"lon='0.001'/><node id='3' lat='0.001' lon='0'/><way id='9'><nd ref='1'/><nd ref='2'/><nd ref='3'/>"
           b"<nd ref='1'/><tag k='building' v='house'/></way></osm>")
    no_streets.write_bytes(bz2.compress(xml))
    with pytest.raises(DataError, match="has no street"):
        load_roads(no_streets)
    with pytest.raises(InputFileError, match="does not exist"):
        load_roads(tmp_path / "missing.osm.pbf")
    with pytest.raises(ParameterError, match="an OSM extract, a line layer or an osmnx graph"):
        load_roads(nx.Graph())


def test_line_layer_streets_meet_at_shared_end_points():
    roads = load_roads(datasets.get_path("bubenec"), layer="streets")
    assert roads.crs.to_epsg() == 32633  # Web Mercator lines, reprojected
    streets = gpd.read_file(datasets.get_path("bubenec"), layer="streets")
    assert roads.graph.number_of_edges() == 2 * len(streets)  # every line both ways
    edges = roads.edges
    np.testing.assert_allclose(edges.geometry.length, edges["length"])
    # Lines sharing an end point share a node: fewer nodes than line ends.
    assert roads.graph.number_of_nodes() < 2 * len(streets)
    assert mesh_from(roads, densify=30.0).n_vertices > roads.graph.number_of_nodes()


def test_line_layer_network_type_needs_highway_tags():
    lines = gpd.GeoDataFrame(
        {"highway": ["residential", "footway", "primary"]},
        geometry=[shapely.LineString([(0, 0), (100, 0)]), shapely.LineString([(100, 0), (100, 100)]),
                  shapely.LineString([(100, 100), (0, 0)])],
        crs=32633,
    )
    drive = load_roads(lines, network_type="drive")
    assert set(drive.edges["highway"]) == {"residential", "primary"}
    with pytest.raises(ParameterError, match="needs a 'highway' column"):
        load_roads(lines.drop(columns="highway"), network_type="drive")
    with pytest.raises(DataError, match="no street for network_type='drive'"):
        load_roads(lines[lines.highway == "footway"], network_type="drive")


def test_parallel_lines_between_the_same_ends_are_two_streets():
    lines = [shapely.LineString([(0, 0), (100, 0)]), shapely.LineString([(0, 0), (50, 30), (100, 0)])]
    roads = load_roads(gpd.GeoDataFrame(geometry=lines, crs=32633))
    assert roads.graph.number_of_nodes() == 2 and roads.graph.number_of_edges() == 4  # both ways each
    assert sorted(round(d["length"]) for _, _, d in roads.graph.edges(data=True)) == [100, 100, 117, 117]


def test_streets_are_the_undirected_graph_one_row_per_street():
    import osmnx as ox

    roads = load_roads(datasets.get_path("leeds"))
    streets = roads.streets
    undirected = ox.convert.to_undirected(roads.graph)
    assert len(streets) == undirected.number_of_edges() < roads.graph.number_of_edges()
    assert streets["length"].sum() == pytest.approx(sum(d["length"] for *_, d in undirected.edges(data=True)))
    assert list(streets.columns[:8]) == ["u", "v", "key", "osmid", "highway", "road_class", "road_weight", "length"]
    assert streets.crs == roads.crs and "oneway" in streets.columns
    # Every geometry runs from its u to its v.
    ends = [shapely.get_coordinates(shapely.get_point(np.asarray(streets.geometry.values), i)) for i in (0, -1)]
    nodes = roads.nodes
    np.testing.assert_allclose(ends[0], nodes.loc[streets["u"], ["x", "y"]].to_numpy(), atol=1e-6)
    np.testing.assert_allclose(ends[1], nodes.loc[streets["v"], ["x", "y"]].to_numpy(), atol=1e-6)


def test_a_graph_without_edges_has_no_streets(helsinki_roads):
    bare = helsinki_roads.graph.copy()
    bare.remove_edges_from(list(bare.edges))
    streets = RoadNetwork(bare).streets
    assert len(streets) == 0 and "road_weight" in streets.columns and streets.crs == helsinki_roads.crs
