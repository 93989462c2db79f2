"""Writing layers: GeoPackage, GeoJSON and GeoParquet, atomic, never destroying what is there."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pyogrio
import pytest
import shapely
from conftest import UTM33N

from urbangng import OutputExistsError, ParameterError, UrbanGNGError, simplify, write_layers


@pytest.fixture
def result(uniform_mesh):
    return simplify(uniform_mesh, 60, random_state=0)


def _layers(path):
    return {str(name): str(kind) for name, kind in pyogrio.list_layers(path) if kind is not None}


def test_geopackage_layers_fields_and_crs(result, tmp_path):
    out = tmp_path / "out.gpkg"
    assert result.to_file(out) == [str(out)]
    assert _layers(out) == {"nodes": "Point", "edges": "LineString", "triangles": "Polygon"}
    nodes = gpd.read_file(out, layer="nodes")
    assert list(nodes.columns) == ["node_id", "n_vertices", "weight", "local_counter", "geometry"]
    assert nodes.crs.to_epsg() == UTM33N
    assert nodes["n_vertices"].sum() == result.original.n_vertices
    np.testing.assert_allclose(shapely.get_coordinates(nodes.geometry), result.nodes)
    edges = gpd.read_file(out, layer="edges")
    assert list(edges.columns) == ["u", "v", "length_m", "geometry"]
    tri = gpd.read_file(out, layer="triangles")
    assert list(tri.columns) == ["a", "b", "c", "area_m2", "inverted", "geometry"]
    assert len(tri) == result.simplified.n_triangles
    assert not list(tmp_path.glob(".*tmp*")), "no temporary file may remain"


def test_other_layers_of_an_existing_geopackage_are_kept(result, tmp_path):
    out = tmp_path / "city.gpkg"
    parks = gpd.GeoDataFrame({"name": ["park"]}, geometry=[shapely.box(0, 0, 50, 50)], crs=UTM33N)
    parks.to_file(out, layer="parks")
    result.to_file(out)
    assert set(_layers(out)) == {"parks", "nodes", "edges", "triangles"}
    assert gpd.read_file(out, layer="parks")["name"].tolist() == ["park"]


def test_existing_layer_is_refused_then_replaced_on_request(result, tmp_path, uniform_mesh):
    out = tmp_path / "out.gpkg"
    result.to_file(out)
    before = out.read_bytes()
    with pytest.raises(OutputExistsError, match="already has layer\\(s\\) edges, nodes, triangles"):
        result.to_file(out)
    assert out.read_bytes() == before
    other = simplify(uniform_mesh, 30, random_state=1)
    other.to_file(out, overwrite=True)
    assert len(gpd.read_file(out, layer="nodes")) == 30


def test_geojson_writes_one_file_per_layer(result, tmp_path):
    paths = result.to_file(tmp_path / "out.geojson")
    assert sorted(p.rsplit("/", 1)[1] for p in paths) == [
        "out_edges.geojson", "out_nodes.geojson", "out_triangles.geojson"]  # styles: out_nodes.qml, ...
    nodes = gpd.read_file(tmp_path / "out_nodes.geojson")
    assert nodes.crs.to_epsg() == UTM33N
    with pytest.raises(OutputExistsError, match="out_nodes.geojson"):
        result.to_file(tmp_path / "out.geojson")
    result.to_file(tmp_path / "out.geojson", overwrite=True)


def test_geoparquet_writes_one_file_per_layer_with_its_bbox_and_style(result, tmp_path):
    gpkg = result.to_file(tmp_path / "out.gpkg")[0]
    paths = result.to_file(tmp_path / "out.parquet")
    assert sorted(p.rsplit("/", 1)[1] for p in paths) == [
        "out_edges.parquet", "out_nodes.parquet", "out_triangles.parquet"]
    for layer in ("nodes", "edges", "triangles"):
        got, want = gpd.read_parquet(tmp_path / f"out_{layer}.parquet"), gpd.read_file(gpkg, layer=layer)
        assert got.crs.to_epsg() == UTM33N and list(got.columns) == list(want.columns)
        assert shapely.equals_exact(got.geometry.values, want.geometry.values, 1e-9).all()
        assert (tmp_path / f"out_{layer}.qml").exists()  # QGIS's default style beside the file
    # GeoParquet 1.1 with the bbox covering column: a window is read without decoding the rest.
    x, y = result.nodes[0]
    assert len(gpd.read_parquet(tmp_path / "out_nodes.parquet", bbox=(x, y, x, y))) >= 1
    with pytest.raises(OutputExistsError, match="out_nodes.parquet"):
        result.to_file(tmp_path / "out.parquet")
    result.to_file(tmp_path / "out.parquet", overwrite=True)
    assert not list(tmp_path.glob(".*tmp*")), "no temporary file may remain"


def test_geoparquet_without_pyarrow_names_the_extra_and_writes_nothing(result, tmp_path, monkeypatch):
    import sys

    from urbangng import MissingExtraError

    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(MissingExtraError, match=r"urbangng\[parquet\]"):
        result.to_file(tmp_path / "out.parquet")
    assert not list(tmp_path.iterdir())


def test_a_file_that_is_not_a_geopackage_is_left_alone(result, tmp_path):
    out = tmp_path / "notes.gpkg"
    out.write_text("my notes")
    with pytest.raises(OutputExistsError, match="not a GeoPackage"):
        result.to_file(out, overwrite=True)
    assert out.read_text() == "my notes"


def test_failed_write_leaves_the_original_and_no_temporary_file(tmp_path, monkeypatch):
    out = tmp_path / "out.gpkg"
    good = gpd.GeoDataFrame({"x": [1]}, geometry=[shapely.Point(0, 0)], crs=UTM33N)
    write_layers({"keep": good}, out)
    before = out.read_bytes()
    real_write = pyogrio.write_dataframe

    def disk_full_on_second_layer(df, path, layer=None, **kwargs):
        if "second" in str(layer):
            raise OSError("No space left on device")
        return real_write(df, path, layer=layer, **kwargs)

    monkeypatch.setattr(pyogrio, "write_dataframe", disk_full_on_second_layer)
    with pytest.raises(UrbanGNGError, match="could not write .*the disk is full"):
        write_layers({"first": good, "second": good}, out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.gpkg"]
    with pytest.raises(UrbanGNGError, match="could not write GeoJSON"):
        write_layers({"first": good, "second": good}, tmp_path / "out.geojson")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.gpkg"]


def test_unknown_format_and_missing_folder(result, tmp_path):
    with pytest.raises(ParameterError, match="suffix '.shp'"):
        result.to_file(tmp_path / "out.shp")
    with pytest.raises(ParameterError, match="does not exist"):
        result.to_file(tmp_path / "missing" / "out.gpkg")
    with pytest.raises(ParameterError, match="driver must be"):
        result.to_file(tmp_path / "out.gpkg", driver="KML")


def test_a_gdal_readable_file_that_is_not_a_geopackage_is_never_replaced(result, tmp_path):
    out = tmp_path / "roads.gpkg"  # really GeoJSON under a .gpkg name
    gpd.GeoDataFrame({"x": [1]}, geometry=[shapely.Point(0, 0)], crs=4326).to_file(out, driver="GeoJSON")
    before = out.read_bytes()
    with pytest.raises(OutputExistsError, match="not a GeoPackage"):
        result.to_file(out, overwrite=True)
    assert out.read_bytes() == before


def test_layer_names_clash_without_regard_to_case(result, tmp_path):
    out = tmp_path / "city.gpkg"
    other = gpd.GeoDataFrame({"x": [1]}, geometry=[shapely.Point(0, 0)], crs=UTM33N)
    write_layers({"Nodes": other, "parks": other}, out)
    with pytest.raises(OutputExistsError, match="already has layer\\(s\\) Nodes"):
        result.to_file(out)
    result.to_file(out, overwrite=True)
    assert {name.casefold() for name in _layers(out)} == {"nodes", "edges", "triangles", "parks"}
    assert len(gpd.read_file(out, layer="nodes")) == len(result.nodes)


def test_a_geopackage_open_in_another_program_is_written_into_and_stays_usable(result, tmp_path):
    import sqlite3

    out = tmp_path / "open.gpkg"
    write_layers({"parks": gpd.GeoDataFrame({"name": ["park"]}, geometry=[shapely.box(0, 0, 5, 5)], crs=UTM33N)},
                 out)
    other = sqlite3.connect(out)  # QGIS keeps its GeoPackages open, in WAL mode
    other.execute("PRAGMA journal_mode=WAL")
    other.execute("CREATE TABLE notes (t TEXT)")
    other.commit()
    result.to_file(out)
    other.execute("INSERT INTO notes VALUES ('still writable')")  # no 'readonly database' afterwards
    other.commit()
    other.close()
    assert set(_layers(out)) == {"parks", "nodes", "edges", "triangles"}
    check = sqlite3.connect(out)
    assert check.execute("SELECT t FROM notes").fetchall() == [("still writable",)]
    assert check.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    check.close()
