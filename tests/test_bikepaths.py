"""Bike-path networks: links on the streets, connectivity, baselines, real samples, bad input."""

from __future__ import annotations

import geopandas as gpd
import networkx as nx
import numpy as np
import pytest
import shapely
from conftest import UTM33N, spatial_layers

from urbangng import CRSError, DataError, ParameterError, datasets, load_buildings, load_roads
from urbangng.domains import design_network
from urbangng.domains._links import greedy_triangulation_links, mst_links
from urbangng.faces.cli import main


def street_grid(n: int = 12, step: float = 100.0, main_every: int | None = 4, crs=UTM33N):
    """A square street grid of n x n junctions; every ``main_every``-th street is primary, the rest residential."""
    lines, highway = [], []
    for i in range(n):
        for j in range(n - 1):
            for a, b in (((i, j), (i, j + 1)), ((j, i), (j + 1, i))):
                lines.append(shapely.LineString([np.multiply(a, step), np.multiply(b, step)]))
                along = a[0] if a[0] == b[0] else a[1]
                highway.append("primary" if main_every and along % main_every == 0 else "residential")
    return load_roads(gpd.GeoDataFrame({"highway": highway}, geometry=lines, crs=crs))


@pytest.fixture(scope="module")
def grid():
    return street_grid()


def on_streets(links: gpd.GeoDataFrame, roads) -> float:
    """The largest distance (m) from a link vertex to the streets."""
    streets = shapely.union_all(roads.edges.geometry.values)
    vertices = shapely.points(shapely.get_coordinates(links.geometry.values))
    return float(shapely.distance(streets, vertices).max())


def test_links_follow_the_streets_and_connect_the_grid():
    grid = street_grid(main_every=None)  # all residential: every cheapest path is a shortest one
    net = design_network(grid, 10, weight=None, random_state=0)
    assert on_streets(net.links, grid) < 1.0
    assert net.metrics["n_components"] == 1 and net.metrics["n_unrouted"] == 0
    # A routed link is never shorter than the straight line between its ends; on a grid it is Manhattan.
    assert (net.links.length_m >= net.links.straight_m - 1e-6).all()
    np.testing.assert_allclose(net.links.length, net.links.length_m, rtol=1e-9)
    ends = net.nodes.set_index("node_id").geometry
    for row in net.links.itertuples():
        a, b = ends.loc[row._1], ends.loc[row.to]  # columns "from", "to"
        assert shapely.Point(row.geometry.coords[0]).distance(a) < 1e-6
        assert shapely.Point(row.geometry.coords[-1]).distance(b) < 1e-6
        manhattan = abs(a.x - b.x) + abs(a.y - b.y)
        assert row.length_m == pytest.approx(manhattan, abs=1e-6)


def test_key_nodes_are_street_nodes_drawn_to_the_main_roads(grid):
    net = design_network(grid, 12, random_state=1)
    nodes = grid.nodes
    assert set(net.nodes.osmid) <= set(nodes.index)
    xy = net.nodes.get_coordinates().to_numpy()
    on_main = ((np.round(xy / 100) % 4) == 0).any(axis=1)  # on a primary street
    assert on_main.mean() > (1 - (9 / 12) ** 2)  # more than junctions at random would give


def test_baselines_side_by_side(grid):
    net = design_network(grid, 10, random_state=0)
    cmp = net.comparison
    assert list(cmp.index) == ["mesh", "mst", "greedy_triangulation"]
    assert cmp.loc["mst", "n_links"] == 9  # a spanning tree of 10 nodes
    assert cmp.loc["mst", "length_km"] <= cmp.loc["greedy_triangulation", "length_km"]
    assert (cmp["n_components"] == 1).all()
    assert set(net.baseline_links) == {"mst", "greedy_triangulation"}
    greedy = design_network(grid, 10, link="greedy_triangulation", random_state=0)
    assert greedy.metrics["link"] == "greedy_triangulation"
    assert len(greedy.links) == cmp.loc["greedy_triangulation", "n_links"]


def test_greedy_triangulation_and_tree_on_known_points():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    gt = {tuple(p) for p in greedy_triangulation_links(square)}
    assert len(gt) == 5 and {(0, 1), (1, 2), (2, 3), (0, 3)} <= gt  # four sides and one diagonal, not both
    assert len(mst_links(square)) == 3
    rng = np.random.default_rng(0)
    pts = rng.random((40, 2))
    links = greedy_triangulation_links(pts)
    segments = shapely.linestrings(np.stack([pts[links[:, 0]], pts[links[:, 1]]], axis=1))
    # No two links cross (touching at a shared end is allowed).
    for i, s in enumerate(segments):
        others = np.delete(segments, i)
        shares_end = np.isin(links, links[i]).any(axis=1)
        crossing = shapely.crosses(s, others) & ~np.delete(shares_end, i)
        assert not crossing.any()
    assert len(links) <= 3 * len(pts) - 6
    # Three key nodes on a line and one above: the long pair on the line would overlap the two short ones.
    line = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 5.0]])
    assert greedy_triangulation_links(line).tolist() == [[0, 1], [0, 3], [1, 2], [1, 3], [2, 3]]


@pytest.mark.slow
def test_helsinki_with_buildings(helsinki_roads, tmp_path):
    buildings = load_buildings(datasets.get_path("helsinki"))
    net = design_network(helsinki_roads, 25, buildings=buildings, random_state=0)
    assert on_streets(net.links, helsinki_roads) < 1.0
    # Each link's geometry is its route: as long as the streets it follows, in order.
    np.testing.assert_allclose(net.links.length, net.links.length_m, rtol=0.01)
    # Connected within each street part its key nodes fall on (with this seed a
    # few land on street islands of the extract's border).
    assert (net.comparison["n_components"] == net.comparison["n_street_parts"]).all()
    assert 0 < net.metrics["efficiency"] <= 1 and 0 < net.metrics["directness"] <= 1
    assert 0.5 < net.metrics["buildings_within_300m"] <= 1
    # With more key nodes one lands on a street island: every design is connected within each part.
    many = design_network(helsinki_roads, 60, random_state=0)
    assert (many.comparison["n_components"] == many.comparison["n_street_parts"]).all()
    assert (many.comparison["n_unrouted"] == 0).all()
    out = tmp_path / "bike.gpkg"
    net.to_file(out, baselines=True)
    kinds = spatial_layers(out)
    assert kinds["bike_nodes"] == "Point" and kinds["bike_links"] == "LineString"
    assert {"bike_network", "bike_links_mst", "bike_links_greedy_triangulation"} <= kinds.keys()
    links = gpd.read_file(out, layer="bike_links")
    assert links.crs.to_epsg() == 32635 and {"from", "to", "length_m", "straight_m", "detour"} <= set(links.columns)


def test_leeds_and_a_seed():
    roads = load_roads(datasets.get_path("leeds"))
    a = design_network(roads, 8, random_state=3)
    b = design_network(roads, 8, random_state=3)
    np.testing.assert_array_equal(a.nodes.get_coordinates(), b.nodes.get_coordinates())
    assert a.links.geometry.geom_equals_exact(b.links.geometry, 0).all()


def test_disconnected_parts_are_reported_not_crashed():
    left = street_grid(6)
    right = nx.relabel_nodes(street_grid(6).graph, lambda n: n + 10_000)
    for _, data in right.nodes(data=True):
        data["x"] += 3000.0
    for _, _, data in right.edges(data=True):
        if "geometry" in data:
            data["geometry"] = shapely.affinity.translate(data["geometry"], 3000.0)
    both = load_roads(nx.compose(left.graph, right))
    net = design_network(both, 10, random_state=0)
    assert net.metrics["n_street_parts"] == 2 and not net.nodes.main_component.all()
    assert (net.comparison["n_components"] == 2).all() and (net.comparison["n_unrouted"] == 0).all()
    assert net.metrics["n_across_parts"] >= 1  # the simplified mesh joined the parts; no street does
    assert on_streets(net.links, both) < 1.0


def test_no_key_node_on_a_street_closed_to_bikes(grid):
    # A motorway beside the grid, weighing the most, joined to it by a link road only.
    lines = [shapely.LineString([(x, -300), (x + 200, -300)]) for x in range(0, 1100, 200)]
    extra = gpd.GeoDataFrame({"highway": ["motorway"] * len(lines) + ["motorway_link"]},
                             geometry=lines + [shapely.LineString([(0, -300), (0, 0)])], crs=UTM33N)
    streets = gpd.GeoDataFrame(
        {"highway": list(grid.edges["highway"].astype(str))[::2] + list(extra.highway)},
        geometry=list(grid.edges.geometry.values[::2]) + list(extra.geometry), crs=UTM33N)
    roads = load_roads(streets)
    net = design_network(roads, 12, random_state=0)
    assert (net.nodes.geometry.y > -250).all()  # none on the motorway
    assert net.metrics["n_components"] == net.metrics["n_street_parts"] == 1


def test_a_design_with_no_link_is_reported(grid):
    net = design_network(grid, 8, max_link_m=1.0, random_state=0)
    assert net.metrics["n_links"] == 0 and net.metrics["length_km"] == 0
    assert net.metrics["n_components"] == 8 and net.metrics["efficiency"] == 0


def test_bad_input_is_named(grid):
    with pytest.raises(ParameterError, match="RoadNetwork"):
        design_network(grid.graph, 5)
    with pytest.raises(ParameterError, match="link must be one of"):
        design_network(grid, 5, link="star")
    with pytest.raises(ParameterError, match="max_link_m"):
        design_network(grid, 5, max_link_m=-1)
    with pytest.raises(ParameterError, match="max_link_m"):
        design_network(grid, 5, max_link_m=True)
    with pytest.raises(ParameterError, match="n_nodes"):
        design_network(grid, 2)
    geographic = type(grid)(grid.graph.copy())
    geographic.graph.graph["crs"] = "EPSG:4326"
    with pytest.raises(CRSError, match="not a metric CRS"):
        design_network(geographic, 5)
    empty = nx.MultiDiGraph(crs=UTM33N)
    with pytest.raises(DataError, match="no edges"):
        design_network(type(grid)(empty), 5)


def test_cli_prints_the_three_designs(tmp_path, capsys):
    out = tmp_path / "bike.gpkg"
    src = str(datasets.get_path("leeds"))
    assert main(["bikepaths", src, "-n", "8", "-o", str(out), "--seed", "0", "-q"]) == 0
    printed = capsys.readouterr().out
    assert "*mesh" in printed and "mst" in printed and "greedy_triangulation" in printed
    before = out.read_bytes()
    assert main(["bikepaths", src, "-n", "8", "-o", str(out), "-q"]) != 0
    assert "already has layer(s)" in capsys.readouterr().err and out.read_bytes() == before


def test_routes_prefer_cycleways():
    # Two ways between the same corners: a straight primary road and a longer cycleway around.
    lines = [shapely.LineString([(0, 0), (1000, 0)]), shapely.LineString([(0, 0), (0, 200), (1000, 200), (1000, 0)]),
             shapely.LineString([(0, 0), (-300, 0)]), shapely.LineString([(1000, 0), (1300, 0)]),
             shapely.LineString([(-300, 0), (-300, -300)]), shapely.LineString([(1300, 0), (1300, -300)])]
    roads = load_roads(gpd.GeoDataFrame({"highway": ["primary", "cycleway", "residential", "residential",
                                                     "residential", "residential"]}, geometry=lines, crs=UTM33N))
    net = design_network(roads, 3, weight=None, random_state=0)
    cycle = lines[1]
    far_apart = net.links[net.links.straight_m > 900]
    assert len(far_apart) and all(shapely.distance(cycle, g.interpolate(0.5, normalized=True)) < 1
                                  for g in far_apart.geometry)


def test_plot(grid):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = design_network(grid, 8, random_state=0).plot()
    assert "8 key nodes" in ax.get_title() and ax.get_aspect() == 1.0
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "streets", "bike link, along the streets", "key node, sized by weight"]
    plt.close("all")
