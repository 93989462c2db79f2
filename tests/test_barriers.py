"""Corridors a mesh must not bridge (mesh_from(barriers=...)), and the bridges that cross them."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
import shapely
from conftest import UTM33N

from urbangng import load_roads, mesh_from
from urbangng._errors import CRSError, DataError, ParameterError
from urbangng.metrics import topology

ORIGIN = np.array([440_000.0, 4_470_000.0])
RIVER = (700.0, 950.0)  # a river band 250 m wide across the town, y from 700 to 950 m
BRIDGE_X = 600.0


def street_grid(block: float = 100.0, bridge: bool = True) -> gpd.GeoDataFrame:
    """A 1.5 km x 1.6 km street grid, no street in the river band but (optionally) one bridge."""
    xs, ys = np.arange(0, 1501, block), np.arange(0, 1601, block)
    on_land = ys[(ys <= RIVER[0]) | (ys >= RIVER[1])]
    segs = [shapely.LineString([(x, y), (x + block, y)]) for x in xs[:-1] for y in on_land]
    below, above = on_land[on_land <= RIVER[0]], on_land[on_land >= RIVER[1]]
    for side in (below, above):
        segs += [shapely.LineString([(x, a), (x, b)]) for x in xs for a, b in zip(side[:-1], side[1:], strict=True)]
    if bridge:
        segs.append(shapely.LineString([(BRIDGE_X, below.max()), (BRIDGE_X, above.min())]))
    lines = shapely.transform(np.asarray(segs), lambda a: a + ORIGIN)
    return gpd.GeoDataFrame({"highway": ["residential"] * len(segs)}, geometry=lines, crs=25830)


def river(width_inset: float = 0.0) -> gpd.GeoSeries:
    band = shapely.box(-500.0, RIVER[0] + 30 + width_inset, 2000.0, RIVER[1] - 30 - width_inset)
    return gpd.GeoSeries([shapely.transform(band, lambda a: a + ORIGIN)], crs=25830)


def water_covered(mesh) -> float:
    return shapely.intersection(mesh.region(), river(width_inset=10.0).iloc[0]).area


def test_a_street_mesh_bridges_a_river_only_at_its_bridge():
    roads = load_roads(street_grid())
    plain = mesh_from(roads)
    assert water_covered(plain) > 100_000  # the river looks like any block: the spacing clip meshes it
    cut = mesh_from(roads, barriers=river())
    # What is left over the water is the triangles at the bridge, within a block of it; the town stays whole.
    assert 0 < water_covered(cut) < 0.15 * water_covered(plain)
    near_bridge = shapely.buffer(shapely.LineString([ORIGIN + [BRIDGE_X, 0], ORIGIN + [BRIDGE_X, 1600]]), 110)
    assert shapely.difference(shapely.intersection(cut.region(), river().iloc[0]), near_bridge).area == 0
    assert topology(cut.region())[0] == 1
    without_bridge = mesh_from(load_roads(street_grid(bridge=False)), barriers=river())
    assert water_covered(without_bridge) == 0 and topology(without_bridge.region())[0] == 2


def test_a_street_across_one_barrier_does_not_carry_the_mesh_over_another():
    # A railway crosses the town at grade, so every street along the river bank crosses it: that must
    # not bring back the triangles over the river, which no street crosses.
    rail = shapely.LineString([ORIGIN + [650, -100], ORIGIN + [650, 1700]])
    barriers = gpd.GeoSeries([river().iloc[0], rail], crs=25830)
    cut = mesh_from(load_roads(street_grid(bridge=False)), barriers=barriers)
    assert water_covered(cut) == 0


def test_a_railway_line_splits_a_point_mesh():
    rng = np.random.default_rng(0)
    points = gpd.GeoDataFrame(geometry=shapely.points(rng.random((3000, 2)) * 1000 + 500_000), crs=UTM33N)
    rail = shapely.LineString([(500_000, 500_480), (501_000, 500_520)])
    plain = mesh_from(points)
    cut = mesh_from(points, barriers=rail)
    assert topology(plain.region())[0] == 1 and topology(cut.region())[0] == 2
    assert not shapely.relate_pattern(shapely.polygons(cut.points[cut.triangles]), rail, "T********").any()
    # Every triangle the rail does not cross is kept.
    crossed = shapely.relate_pattern(shapely.polygons(plain.points[plain.triangles]), rail, "T********")
    assert cut.n_triangles == plain.n_triangles - crossed.sum()


def test_a_motorway_given_as_street_and_barrier_splits_the_town():
    # The town's two halves meet only at a motorway through the river band, with junctions every
    # 100 m along it but no street across: the motorway runs beside the corridor, it crosses nothing.
    grid = street_grid(bridge=False)
    y = (RIVER[0] + RIVER[1]) / 2
    motorway = [shapely.LineString([ORIGIN + [x, y], ORIGIN + [x + 100, y]]) for x in range(0, 1500, 100)]
    with_motorway = gpd.GeoDataFrame({"highway": ["motorway"] * len(motorway)}, geometry=motorway, crs=25830)
    roads = load_roads(gpd.pd.concat([grid, with_motorway], ignore_index=True))
    assert topology(mesh_from(roads).region())[0] == 1
    line = shapely.LineString([ORIGIN + [0, y], ORIGIN + [1500, y]])
    cut = mesh_from(roads, barriers=line)
    assert not shapely.intersects(shapely.polygons(cut.points[cut.triangles]), line).any()
    assert topology(cut.region())[0] == 2
    # A street across it (an overpass, no junction with it) is a crossing: the town is joined there.
    overpass = gpd.GeoDataFrame({"highway": ["residential"]}, geometry=[
        shapely.LineString([ORIGIN + [650, RIVER[0]], ORIGIN + [650, RIVER[1]]])], crs=25830)
    joined = mesh_from(load_roads(gpd.pd.concat([grid, with_motorway, overpass], ignore_index=True)),
                       barriers=line)
    assert topology(joined.region())[0] == 1


def test_barriers_in_another_crs_are_reprojected():
    roads = load_roads(street_grid())
    in_degrees = river().to_crs(4326)
    a, b = mesh_from(roads, barriers=river()), mesh_from(roads, barriers=in_degrees)
    assert a.n_triangles == b.n_triangles


@pytest.mark.parametrize(("bad", "error", "match"), [
    ("river.gpkg", ParameterError, "read the file first"),
    (shapely.Point(0, 0), ParameterError, "line or polygon"),
    (gpd.GeoSeries([shapely.Point(500_000, 4_470_000)], crs=25830), ParameterError, "lines or polygons, got Point"),
    (gpd.GeoSeries([shapely.box(0, 0, 1, 1)]), CRSError, "no CRS"),
])
def test_bad_barriers_are_refused_with_what_to_do(bad, error, match):
    with pytest.raises(error, match=match):
        mesh_from(load_roads(street_grid()), barriers=bad)


def test_the_cli_reads_a_barrier_file(tmp_path):
    from urbangng.faces.cli import main
    from urbangng.mesh.stored import read_mesh

    streets, water = tmp_path / "streets.gpkg", tmp_path / "river.gpkg"
    street_grid().to_file(streets, engine="pyogrio")
    gpd.GeoDataFrame(geometry=river()).to_file(water, engine="pyogrio")
    out = tmp_path / "mesh.gpkg"
    assert main(["mesh", str(streets), "--kind", "roads", "--barriers", str(water), "-o", str(out), "-q"]) == 0
    mesh = read_mesh(out).mesh
    assert water_covered(mesh) < 0.15 * water_covered(mesh_from(load_roads(street_grid())))


# ------------------------------------------------------------- from OpenStreetMap
def test_an_extract_gives_its_railways_and_water_at_grade():
    from urbangng import datasets, load_barriers
    from urbangng.loaders.osm import osm_tag, read_osm_layer

    path = datasets.get_path("helsinki")
    barriers = load_barriers(path)
    assert barriers.crs.to_epsg() == 32635 and set(barriers.barrier) == {"railway", "water"}
    lines = read_osm_layer(path, "lines")
    rail = lines[lines.railway.isin(["rail", "light_rail", "narrow_gauge", "subway"])]
    above_or_below = (osm_tag(rail, "bridge").notna() & (osm_tag(rail, "bridge") != "no")) | (
        osm_tag(rail, "tunnel").notna() & (osm_tag(rail, "tunnel") != "no"))
    assert (barriers.barrier == "railway").sum() == (~above_or_below).sum() > 0  # trams and bridges are no barrier
    with pytest.raises(DataError, match="no railway, motorway, river or water"):
        load_barriers(datasets.get_path("leeds"))


def test_the_helsinki_rail_yard_is_not_meshed_over():
    from urbangng import datasets, load_barriers, load_buildings

    path = datasets.get_path("helsinki")
    buildings, barriers = load_buildings(path), load_barriers(path)
    plain, cut = mesh_from(buildings), mesh_from(buildings, barriers=barriers)
    rails = np.asarray(barriers.to_crs(cut.crs).geometry[barriers.barrier == "railway"].values)
    triangles = shapely.polygons(cut.points[cut.triangles])
    assert not shapely.STRtree(triangles).query(shapely.buffer(rails, 0.001), predicate="overlaps").size
    assert cut.region().area < 0.95 * plain.region().area  # the yard north of the station opens
    # A pond inside a triangle cuts nothing: only the triangles a barrier runs through go.
    assert plain.n_triangles - cut.n_triangles < 60


def test_the_command_line_takes_the_extract_as_its_own_barriers(tmp_path):
    from urbangng import datasets
    from urbangng.faces.cli import main

    path = str(datasets.get_path("helsinki"))
    out = tmp_path / "simplified.gpkg"
    assert main(["simplify", path, "--kind", "buildings", "-n", "40", "--barriers", path, "-o", str(out),
                 "--seed", "0", "-q"]) == 0
    with_barriers = gpd.read_file(out, layer="triangles").union_all().area
    assert main(["simplify", path, "--kind", "buildings", "-n", "40", "-o", str(tmp_path / "plain.gpkg"),
                 "--seed", "0", "-q"]) == 0
    assert with_barriers < 0.95 * gpd.read_file(tmp_path / "plain.gpkg", layer="triangles").union_all().area


def test_a_plain_layer_of_points_is_no_barrier(tmp_path):
    from urbangng import load_barriers

    points = gpd.GeoDataFrame(geometry=[shapely.Point(500_000, 4_470_000)], crs=25830)
    with pytest.raises(DataError, match="no line or polygon"):
        load_barriers(points)
    assert list(load_barriers(river().to_frame("geometry")).barrier) == ["layer"]


# ------------------------------------------------------------------- catchments
def river_town():
    """Buildings on both banks of a river 100 m wide, denser on the south bank; the river as a polygon."""
    from conftest import square_footprints

    rng = np.random.default_rng(4)
    south = rng.random((500, 2)) * [1000, 440] + [500_000, 500_000]
    # The north bank's houses stand far back, but for a few on the water's edge, nearer the south bank's nodes.
    north = np.concatenate([rng.random((200, 2)) * [1000, 100] + [500_000, 500_900],
                            rng.random((6, 2)) * [1000, 10] + [500_000, 500_555]])
    water = shapely.box(499_000, 500_450, 502_000, 500_550)
    return square_footprints(np.concatenate([south, north])), gpd.GeoSeries([water], crs=UTM33N), water


def test_catchments_stop_at_a_river():
    from urbangng.domains import concentration_nodes

    buildings, barriers, water = river_town()
    plain = concentration_nodes(buildings, 12, random_state=0)
    cut = concentration_nodes(buildings, 12, random_state=0, barriers=barriers)
    across = shapely.relate_pattern(np.asarray(plain.catchments.geometry.values), water, "T********")
    assert across.any()  # without barriers some catchment spans the river
    cells = np.asarray(cut.catchments.geometry.values)
    assert not shapely.relate_pattern(cells, water, "T********").any()
    # The catchments tile the study area, which is the land the river leaves.
    assert shapely.intersection(cut.study_area, water).area == 0
    assert float(cut.catchments.area_m2.sum()) == pytest.approx(cut.study_area.area, rel=1e-9)
    # Every building is served from its own bank, and no node is left without ground.
    north_node = cut.nodes.set_index("node_id").geometry.y > 500_500
    served = cut.buildings
    assert (north_node.loc[served.node_id].to_numpy() == (served.geometry.centroid.y > 500_500).to_numpy()).all()
    # ... and lies in the catchment of the node serving it, so the per-catchment figures add up.
    cells_by_node = cut.catchments.set_index("node_id").geometry
    centroids = served.geometry.centroid
    assert shapely.covers(np.asarray(cells_by_node.loc[served.node_id].values), np.asarray(centroids.values)).all()
    plain_north = plain.nodes.set_index("node_id").geometry.y > 500_500
    across = plain_north.loc[plain.buildings.node_id].to_numpy() != (plain.buildings.geometry.centroid.y > 500_500)
    assert across.any()  # without barriers the houses on the water's edge are served from the other bank


def test_the_density_command_takes_barriers(tmp_path):
    from urbangng.faces.cli import main

    buildings, barriers, _ = river_town()
    homes, river_file = tmp_path / "homes.gpkg", tmp_path / "river.gpkg"
    buildings.to_file(homes, engine="pyogrio")
    gpd.GeoDataFrame(geometry=barriers).to_file(river_file, engine="pyogrio")
    out = tmp_path / "density.gpkg"
    assert main(["density", str(homes), "-n", "8", "--barriers", str(river_file), "-o", str(out), "--seed", "0",
                 "-q"]) == 0
    cells = gpd.read_file(out, layer="density_catchments")
    assert not shapely.relate_pattern(np.asarray(cells.geometry.values), barriers.iloc[0], "T********").any()
