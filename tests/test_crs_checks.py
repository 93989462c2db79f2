"""The CRS rules: assume_crs is honoured or refused, and coordinates must fit their CRS.

Findings 12 (degrees declared as metres ran and reported "study area 0.000
km²") and 13 (a GeoJSON in metres without a ``crs`` member is read as WGS84,
and assume_crs was silently ignored) of issue 12.
"""

from __future__ import annotations

import json

import geopandas as gpd
import networkx as nx
import numpy as np
import pytest
import shapely

from urbangng import (
    CRSError,
    TriangleMesh,
    datasets,
    load_buildings,
    load_parcels,
    load_roads,
    read_layer,
    to_metric,
)
from urbangng.loaders.projection import DEFAULT_CRS_ATTR, check_coordinates, declare_crs

#: Blocks of about 100 m in central Prague, as longitude/latitude degrees.
PRAGUE_LONLAT = [(14.40 + 0.0015 * i, 50.08 + 0.001 * j) for i in range(6) for j in range(6)]
#: The same kind of blocks in central Madrid, as ETRS89 / UTM 30N metres.
MADRID_25830 = [(440000.0 + 150 * i, 4474000.0 + 150 * j) for i in range(5) for j in range(5)]


def blocks(centres, half: float) -> list[shapely.Polygon]:
    return [shapely.box(x - half, y - half, x + half, y + half) for x, y in centres]


def write_geojson(path, centres, half: float, *, crs_member=None, crs_last: bool = False, lines: bool = False):
    """A FeatureCollection written by hand, so that no library adds a "crs" member."""
    features = []
    for k, (x, y) in enumerate(centres):
        if lines:
            geometry = {"type": "LineString", "coordinates": [[x, y], [x + 2 * half, y]]}
        else:
            ring = [[x - half, y - half], [x + half, y - half], [x + half, y + half], [x - half, y + half],
                    [x - half, y - half]]
            geometry = {"type": "Polygon", "coordinates": [ring]}
        features.append({"type": "Feature", "properties": {"id": k, "building:levels": 3}, "geometry": geometry})
    doc: dict = {"type": "FeatureCollection"}
    if crs_member is not None and not crs_last:
        doc["crs"] = crs_member
    doc["features"] = features
    if crs_member is not None and crs_last:
        doc["crs"] = crs_member  # allowed by the 2008 GeoJSON spec, and GDAL reads it
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def named_crs(code: str) -> dict:
    return {"type": "name", "properties": {"name": f"urn:ogc:def:crs:EPSG::{code.split(':')[1]}"}}


# ------------------------------------------------------ finding 12: plausibility
def test_degrees_declared_as_utm_are_refused_naming_the_crs_and_the_extent():
    layer = gpd.GeoDataFrame(geometry=blocks(PRAGUE_LONLAT, 0.0005))  # no CRS
    with pytest.raises(CRSError) as caught:
        to_metric(layer, assume_crs="EPSG:32633")
    message = str(caught.value)
    assert "EPSG:32633" in message and "UTM zone 33N" in message
    assert "x 14.3995..14.408" in message and "y 50.0795..50.0855" in message  # the extent, as given
    assert "longitude/latitude" in message and "EPSG:4326" in message  # what they look like
    assert "check_crs=False" in message and "--skip-crs-check" in message


def test_degrees_declared_as_utm_are_refused_by_every_loader(tmp_path):
    layer = gpd.GeoDataFrame(geometry=blocks(PRAGUE_LONLAT, 0.0005))
    with pytest.raises(CRSError, match="EPSG:32633"):
        load_buildings(layer, assume_crs=32633)
    with pytest.raises(CRSError, match="EPSG:32633"):
        load_parcels(layer, assume_crs=32633, crs="EPSG:32633")  # an explicit target CRS too
    lines = gpd.GeoDataFrame(geometry=[shapely.LineString([(x, y), (x + 0.001, y)]) for x, y in PRAGUE_LONLAT])
    with pytest.raises(CRSError, match="EPSG:32633"):
        load_roads(lines, assume_crs=32633)
    with pytest.raises(CRSError, match="EPSG:32633"):
        TriangleMesh.from_geometries(layer.set_crs(32633))


def test_country_wide_degrees_declared_as_metres_fall_outside_the_area_of_use():
    # Spain in degrees is over a metre wide, so only the area of use can tell.
    spain = gpd.GeoDataFrame(geometry=[shapely.box(-9.3, 36.0, 3.3, 43.8)])
    with pytest.raises(CRSError, match=r"km outside the area of use of EPSG:25830") as caught:
        to_metric(spain, assume_crs=25830)
    assert "x -9.3..3.3" in str(caught.value)


def test_check_crs_false_skips_the_check():
    layer = gpd.GeoDataFrame(geometry=blocks(PRAGUE_LONLAT, 0.0005))
    out = to_metric(layer, assume_crs="EPSG:32633", check_crs=False)
    assert out.crs.to_epsg() == 32633
    assert load_buildings(layer, assume_crs=32633, check_crs=False).crs.to_epsg() == 32633
    mesh = TriangleMesh.from_geometries(layer.set_crs(32633), check_crs=False)
    assert mesh.crs.to_epsg() == 32633


def test_metres_in_a_geographic_crs_are_refused_suggesting_assume_crs():
    layer = gpd.GeoDataFrame(geometry=blocks(MADRID_25830, 20), crs=4326)
    with pytest.raises(CRSError, match=r"cannot be longitude/latitude degrees") as caught:
        to_metric(layer)
    assert "assume_crs" in str(caught.value) and "--assume-crs" in str(caught.value)
    assert "x 439980..440620" in str(caught.value)


def test_a_metric_extent_under_a_metre_is_refused_but_one_point_is_not():
    with pytest.raises(CRSError, match=r"spans only 0\.5 m by 0\.2 m .* EPSG:32633"):
        check_coordinates((500000.0, 5000000.0, 500000.5, 5000000.2), 32633)
    check_coordinates((500000.0, 5000000.0, 500000.0, 5000000.0), 32633)  # one distinct coordinate
    check_coordinates((500000.0, 5000000.0, 500001.0, 5000000.0), 32633)  # a metre is enough


def test_a_coordinate_the_projection_cannot_invert_is_refused():
    ortho = "+proj=ortho +lat_0=50 +lon_0=14 +units=m"  # the visible hemisphere only
    with pytest.raises(CRSError, match="cannot be converted to longitude/latitude"):
        check_coordinates((0.0, 0.0, 9e7, 9e7), ortho)
    check_coordinates((0.0, 0.0, 1000.0, 1000.0), ortho)


def test_honest_synthetic_data_near_the_utm_origin_is_accepted():
    # Easting 0 in UTM 33N is 4.5 degrees west of the central meridian, about
    # 170 km beyond the zone: synthetic test data lives there.
    check_coordinates((0.0, 0.0, 1000.0, 1000.0), 32633)
    check_coordinates((-300.0, -10.0, 1800.0, 900.0), 32633)
    square = gpd.GeoDataFrame(geometry=[shapely.box(0, 0, 100, 100)], crs=32633)
    assert to_metric(square) is square


def test_utm_data_beyond_its_zone_as_used_in_practice_is_accepted():
    tenerife = gpd.read_file(datasets.get_path("catastro-tenerife"))
    # ETRS89 / UTM 28N's area of use starts at 34.9 N, about 700 km north of Tenerife.
    assert load_buildings(tenerife.to_crs(25828)).crs.to_epsg() == 25828
    # Kirkenes (30 E) in ETRS89 / UTM 33N, Norway's national CRS (12 E..18 E).
    kirkenes = gpd.GeoSeries([shapely.box(30.0, 69.70, 30.05, 69.73)], crs=4326).to_crs(25833)
    check_coordinates(kirkenes.total_bounds, 25833)


def test_the_check_also_covers_street_graphs():
    graph = nx.MultiDiGraph(crs="EPSG:32633")
    for k, (x, y) in enumerate(PRAGUE_LONLAT[:3]):
        graph.add_node(k, x=x, y=y)
    graph.add_edge(0, 1, length=1.0)
    graph.add_edge(1, 2, length=1.0)
    with pytest.raises(CRSError, match="the street graph"):
        load_roads(graph)


# ---------------------------------------- finding 13: assume_crs honoured or refused
def test_geojson_in_metres_without_crs_is_marked_as_only_the_geojson_default(tmp_path):
    path = write_geojson(tmp_path / "madrid.geojson", MADRID_25830, 20)
    layer = read_layer(path)
    assert layer.crs.to_epsg() == 4326 and layer.attrs[DEFAULT_CRS_ATTR] == "GeoJSON"
    declared = write_geojson(tmp_path / "declared.geojson", MADRID_25830, 20, crs_member=named_crs("EPSG:25830"))
    assert DEFAULT_CRS_ATTR not in read_layer(declared).attrs


@pytest.mark.parametrize("crs_last", [False, True], ids=["crs-first", "crs-after-features"])
def test_an_explicit_wgs84_crs_member_is_not_taken_for_the_default(tmp_path, crs_last):
    crs84 = {"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}}
    path = write_geojson(tmp_path / "prague.geojson", PRAGUE_LONLAT, 0.0004, crs_member=crs84, crs_last=crs_last)
    assert DEFAULT_CRS_ATTR not in read_layer(path).attrs
    with pytest.raises(CRSError, match="declares its CRS as EPSG:4326.*assume_crs names EPSG:4258"):
        load_buildings(path, assume_crs=4258)  # ETRS89: plausible coordinates, but not what the file says
    bare = write_geojson(tmp_path / "bare.geojson", PRAGUE_LONLAT, 0.0004)
    assert declare_crs(read_layer(bare), assume_crs=4258).crs.to_epsg() == 4258


def test_a_feature_property_named_crs_does_not_count_as_a_crs_member(tmp_path):
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"crs": {"type": "name", "properties": {"name": "EPSG:4326"}}},
         "geometry": {"type": "Point", "coordinates": [440000.0 + k, 4474000.0]}} for k in range(3)]}
    path = tmp_path / "points.geojson"
    path.write_text(json.dumps(doc), encoding="utf-8")
    assert read_layer(path).attrs[DEFAULT_CRS_ATTR] == "GeoJSON"
    assert to_metric(read_layer(path), assume_crs=25830).crs.to_epsg() == 25830


def test_geojson_in_metres_without_crs_honours_assume_crs(tmp_path):
    path = write_geojson(tmp_path / "madrid.geojson", MADRID_25830, 20)
    out = to_metric(read_layer(path), assume_crs="EPSG:25830")
    assert out.crs.to_epsg() == 25830 and DEFAULT_CRS_ATTR not in out.attrs
    np.testing.assert_allclose(out.geometry.area, 1600.0)
    assert load_parcels(path, assume_crs=25830).crs.to_epsg() == 25830
    buildings = load_buildings(path, assume_crs="EPSG:25830")
    assert buildings.crs.to_epsg() == 25830 and buildings["floor_area_m2"].sum() == pytest.approx(25 * 1600 * 3)
    assert load_parcels(path, assume_crs=25830, crs="EPSG:32630").crs.to_epsg() == 32630
    lines = write_geojson(tmp_path / "streets.geojson", MADRID_25830, 20, lines=True)
    roads = load_roads(lines, assume_crs=25830)
    assert roads.crs.to_epsg() == 25830
    np.testing.assert_allclose(roads.edges["length"], 40.0)


def test_geojson_text_sequence_in_metres_honours_assume_crs(tmp_path):
    path = tmp_path / "madrid.geojsons"
    feature = {"type": "Feature", "properties": {},
               "geometry": {"type": "Polygon", "coordinates": [[[440000, 4474000], [440040, 4474000],
                                                                [440040, 4474040], [440000, 4474000]]]}}
    path.write_text("".join("\x1e" + json.dumps(feature) + "\n" for _ in range(3)), encoding="utf-8")
    assert load_parcels(path, assume_crs=25830).crs.to_epsg() == 25830


def test_geojson_in_metres_without_crs_and_no_assume_crs_is_refused_suggesting_assume_crs(tmp_path):
    path = write_geojson(tmp_path / "madrid.geojson", MADRID_25830, 20)
    for load in (lambda: to_metric(read_layer(path)), lambda: load_buildings(path), lambda: load_parcels(path)):
        with pytest.raises(CRSError) as caught:
            load()
        message = str(caught.value)
        assert "assume_crs" in message and "--assume-crs" in message and 'without a "crs" member' in message
    # Without the check, the UTM zone cannot be chosen: that message names the option too.
    with pytest.raises(CRSError, match="cannot choose a UTM zone") as caught:
        to_metric(read_layer(path), check_crs=False)
    assert "assume_crs" in str(caught.value) and "--assume-crs" in str(caught.value)
    assert "yourself" not in str(caught.value)


def test_longitude_latitude_geojson_without_crs_still_loads(tmp_path):
    path = write_geojson(tmp_path / "prague.geojson", PRAGUE_LONLAT, 0.0004)
    assert load_buildings(path).crs.to_epsg() == 32633


@pytest.mark.parametrize("crs_last", [False, True], ids=["crs-first", "crs-after-features"])
def test_explicit_crs_contradicting_assume_crs_is_refused(tmp_path, crs_last):
    path = write_geojson(tmp_path / "madrid.geojson", MADRID_25830, 20, crs_member=named_crs("EPSG:25830"),
                         crs_last=crs_last)
    with pytest.raises(CRSError) as caught:
        load_parcels(path, assume_crs="EPSG:32630")
    message = str(caught.value)
    assert "EPSG:25830" in message and "EPSG:32630" in message
    assert "drop assume_crs" in message and "ogr2ogr -a_srs EPSG:32630" in message


def test_explicit_crs_of_every_source_contradicting_assume_crs_is_refused(tmp_path):
    layer = gpd.GeoDataFrame(geometry=blocks(MADRID_25830, 20), crs=25830)
    with pytest.raises(CRSError, match="EPSG:25830.*EPSG:32630"):
        to_metric(layer, assume_crs=32630)
    gpkg = tmp_path / "madrid.gpkg"
    layer.to_file(gpkg)
    with pytest.raises(CRSError, match="EPSG:25830.*EPSG:32630"):
        load_buildings(gpkg, assume_crs=32630)
    lines = gpd.GeoDataFrame(geometry=[shapely.LineString([(x, y), (x + 40, y)]) for x, y in MADRID_25830],
                             crs=25830)
    with pytest.raises(CRSError, match="EPSG:25830.*EPSG:32630"):
        load_roads(lines, assume_crs=32630)
    with pytest.raises(CRSError, match="EPSG:4326.*EPSG:32630"):
        load_roads(datasets.get_path("leeds"), assume_crs=32630)  # an OSM extract is always EPSG:4326
    with pytest.raises(CRSError, match="EPSG:4326.*EPSG:32630"):
        load_buildings(datasets.get_path("leeds"), assume_crs=32630)


def test_equal_explicit_crs_and_assume_crs_are_accepted(tmp_path):
    path = write_geojson(tmp_path / "madrid.geojson", MADRID_25830, 20, crs_member=named_crs("EPSG:25830"))
    assert load_parcels(path, assume_crs="EPSG:25830").crs.to_epsg() == 25830
    shapefile = tmp_path / "madrid.shp"  # an ESRI .prj, not an EPSG code
    gpd.GeoDataFrame(geometry=blocks(MADRID_25830, 20), crs=25830).to_file(shapefile)
    assert load_parcels(shapefile, assume_crs=25830).crs.to_epsg() == 25830
    assert load_buildings(datasets.get_path("catastro-tenerife"), assume_crs=32628).crs.to_epsg() == 32628
    assert load_roads(datasets.get_path("leeds"), assume_crs="EPSG:4326").crs.to_epsg() == 32630


def test_declare_crs_assigns_assume_crs_to_a_layer_without_one():
    layer = gpd.GeoDataFrame(geometry=blocks(MADRID_25830, 20))
    assert declare_crs(layer, assume_crs=25830).crs.to_epsg() == 25830
    with pytest.raises(CRSError, match="has no CRS"):
        declare_crs(layer)


# ------------------------------------------------------------- bundled samples
@pytest.mark.parametrize(
    ("name", "layer", "epsg"),
    [("bubenec", "plots", 32633), ("bubenec", "buildings", 32633), ("catastro-tenerife", None, 32628),
     ("leeds", None, 32630), ("west-oakland", None, 32610)],
)
def test_bundled_samples_pass_the_check(name, layer, epsg):
    path = datasets.get_path(name)
    if layer == "plots":
        assert load_parcels(path, layer=layer).crs.to_epsg() == epsg
    else:
        assert load_buildings(path, layer=layer).crs.to_epsg() == epsg
    if name != "bubenec":
        return
    raw = read_layer(path, layer=layer)
    check_coordinates(raw, raw.crs)  # Web Mercator, as declared
    assert TriangleMesh.from_geometries(to_metric(raw)).crs.to_epsg() == epsg


def test_bundled_street_samples_pass_the_check():
    assert load_roads(datasets.get_path("bubenec"), layer="streets").crs.to_epsg() == 32633
    assert load_roads(datasets.get_path("west-oakland")).crs.to_epsg() == 32610
