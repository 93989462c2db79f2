"""A region converted once into spatially ordered GeoParquet, and read back by the piece."""

from __future__ import annotations

import os
import subprocess
import sys

import geopandas as gpd
import numpy as np
import pytest
import shapely

from urbangng import (
    CRSError,
    DataError,
    InputFileError,
    MissingExtraError,
    OutputExistsError,
    ParameterError,
    convert_region,
    load_buildings,
    read_region,
    region_info,
)
from urbangng.datasets import get_path
from urbangng.loaders.conversion import hilbert_index
from urbangng.loaders.osm import read_osm_layer


@pytest.fixture(scope="module")
def footprints(tmp_path_factory):
    """5,000 building footprints of a national schema's fields, in ETRS89 / UTM 33N, in a random order."""
    rng = np.random.default_rng(3)
    n = 5000
    x = rng.uniform(400_000, 412_000, n)
    y = rng.uniform(5_550_000, 5_556_000, n)
    side = rng.uniform(6, 25, n)
    gdf = gpd.GeoDataFrame({"gml_id": [f"DEBY{k:07d}" for k in range(n)], "storeys": rng.integers(1, 8, n),
                            "function": rng.choice(["31001_1000", "31001_2000", "31001_1010"], n)},
                           geometry=shapely.box(x, y, x + side, y + side), crs="EPSG:25833")
    path = tmp_path_factory.mktemp("region") / "buildings.gpkg"
    gdf.to_file(path, layer="buildings")
    return path, gdf


def test_every_feature_arrives_once_with_its_fields_and_geometry(footprints, tmp_path):
    path, gdf = footprints
    out = tmp_path / "region.parquet"
    info = convert_region(path, out, rows_per_group=400, batch_rows=700)
    back = gpd.read_parquet(out)
    assert info.n_features == len(back) == len(gdf) and back.crs == gdf.crs  # a metric CRS is kept
    joined = back.set_index("gml_id").loc[gdf.gml_id]
    assert (joined.storeys.to_numpy() == gdf.storeys.to_numpy()).all()
    assert (joined.function.to_numpy() == gdf.function.to_numpy()).all()
    assert shapely.equals_exact(joined.geometry.values, gdf.geometry.values, 0.0).all()
    assert info.bounds == pytest.approx(tuple(gdf.total_bounds))
    assert info.geometry_types == ("Polygon",)


def test_row_groups_are_compact_pieces_of_the_region(footprints, tmp_path):
    path, gdf = footprints
    info = convert_region(path, tmp_path / "region.parquet", rows_per_group=400, batch_rows=700)
    counts, boxes = info.groups[:, 0], info.groups[:, 1:]
    assert 10 <= len(counts) <= 16 and counts.sum() == len(gdf)
    assert counts.max() <= 2 * 400  # runs of the curve of about rows_per_group each (a cell is never split)
    x0, y0, x1, y1 = info.bounds
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    # Random order in the source; in the file, each group covers a piece: together about the region once.
    assert areas.sum() < 2.0 * (x1 - x0) * (y1 - y0)


def test_the_footer_alone_says_what_the_region_holds(footprints, tmp_path):
    path, gdf = footprints
    out = tmp_path / "region.parquet"
    convert_region(path, out, rows_per_group=400)
    info = region_info(out)
    back = gpd.read_parquet(out)
    b = back.bounds
    assert info.n_features == len(back) and info.crs.to_epsg() == 25833
    assert info.groups[:, 1].min() == b.minx.min() and info.groups[:, 4].max() == b.maxy.max()


@pytest.mark.parametrize("window", [(401_000, 5_551_000, 404_000, 5_553_500), (300_000, 0, 300_100, 10),
                                    (405_000.5, 5_552_000.5, 405_000.5, 5_552_000.5)])
def test_a_window_reads_exactly_the_features_whose_boxes_meet_it(footprints, tmp_path, window):
    path, gdf = footprints
    out = tmp_path / "region.parquet"
    convert_region(path, out, rows_per_group=400)
    got = read_region(out, window)
    b = gdf.bounds
    want = gdf.gml_id[(b.minx <= window[2]) & (b.maxx >= window[0]) & (b.miny <= window[3]) & (b.maxy >= window[1])]
    assert sorted(got.gml_id) == sorted(want) and got.crs == gdf.crs
    assert list(read_region(out, window, columns=["storeys"]).columns) == ["storeys", "geometry"]
    # The same file through geopandas' own reader, which reads the bbox covering column.
    assert sorted(gpd.read_parquet(out, bbox=window).gml_id) == sorted(want)


def test_an_openstreetmap_extract_is_projected_to_its_utm_zone(tmp_path):
    source = get_path("helsinki")
    out = tmp_path / "helsinki.parquet"
    info = convert_region(source, out, rows_per_group=200, batch_rows=300)
    raw = read_osm_layer(source, "multipolygons")  # the loaders' reading: open rings repaired, the rest dropped
    back = gpd.read_parquet(out)
    assert info.crs.to_epsg() == 32635 and len(back) == len(raw)
    assert back.area.sum() == pytest.approx(raw.to_crs(32635).area.sum(), rel=1e-9)
    # Read back by the piece, it is still the extract to the loaders: the same buildings as from the .pbf.
    assert info.osm_layer == "multipolygons" and region_info(tmp_path / "helsinki.parquet").osm_layer == "multipolygons"
    whole, from_region = load_buildings(source), load_buildings(read_region(out))
    assert len(from_region) == len(whole) and from_region.dwellings.sum() == pytest.approx(whole.dwellings.sum())


def test_a_compressed_openstreetmap_extract_is_decompressed_beside_and_removed(tmp_path):
    source = get_path("west-oakland")
    assert source.name.endswith(".osm.bz2")
    info = convert_region(source, tmp_path / "oakland.parquet")
    assert info.osm_layer == "multipolygons" and info.crs.to_epsg() == 32610  # UTM 10N
    assert len(load_buildings(read_region(tmp_path / "oakland.parquet"))) == len(load_buildings(source))
    assert sorted(os.listdir(tmp_path)) == ["oakland.parquet"]


def test_hilbert_index_visits_every_cell_once_and_each_step_is_to_a_neighbour():
    level = 4
    i, j = np.meshgrid(np.arange(16), np.arange(16), indexing="ij")
    d = hilbert_index(i.ravel(), j.ravel(), level)
    assert sorted(d) == list(range(256))
    order = np.argsort(d)
    steps = np.abs(np.diff(i.ravel()[order])) + np.abs(np.diff(j.ravel()[order]))
    assert (steps == 1).all()


def test_an_existing_region_is_kept_unless_overwrite(footprints, tmp_path):
    path, _ = footprints
    out = tmp_path / "region.parquet"
    out.write_bytes(b"a planner's file")
    with pytest.raises(OutputExistsError, match="overwrite"):
        convert_region(path, out)
    assert out.read_bytes() == b"a planner's file"
    convert_region(path, out, overwrite=True)
    assert region_info(out).n_features == 5000
    assert sorted(os.listdir(tmp_path)) == ["region.parquet"]  # no spool, bucket or temporary file left


def test_bad_sources_and_arguments_are_named(footprints, tmp_path):
    path, gdf = footprints
    out = tmp_path / "region.parquet"
    corrupt = tmp_path / "corrupt.gpkg"
    corrupt.write_bytes(b"SQLite format 3\x00" + b"\x00" * 200)
    with pytest.raises(InputFileError, match="corrupt.gpkg"):
        convert_region(corrupt, out)
    with pytest.raises(InputFileError, match="does not exist"):
        convert_region(tmp_path / "missing.gpkg", out)
    with pytest.raises(ParameterError, match="no layer 'roads'"):
        convert_region(path, out, layer="roads")
    with pytest.raises(ParameterError, match="rows_per_group must be a positive integer"):
        convert_region(path, out, rows_per_group=0)
    with pytest.raises(CRSError, match="not a metric"):
        convert_region(path, out, crs="EPSG:4326")
    empty = tmp_path / "empty.gpkg"
    gdf.iloc[:0].to_file(empty, layer="buildings")
    with pytest.raises(DataError, match="no feature with a geometry"):
        convert_region(empty, out)
    with pytest.raises(InputFileError, match="not a GeoParquet file"):
        region_info(corrupt)
    convert_region(path, out)
    with pytest.raises(ParameterError, match="bbox must be"):
        read_region(out, (1, 1, 0, 0))
    assert sorted(os.listdir(tmp_path)) == ["corrupt.gpkg", "empty.gpkg", "region.parquet"]


def test_the_command_converts_in_one_line_and_refuses_in_one(footprints, tmp_path):
    path, _ = footprints
    out = tmp_path / "region.parquet"
    cmd = [sys.executable, "-m", "urbangng.faces.cli", "convert", str(path), str(out), "--rows-per-group", "1000"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("convert:     5,000 features into") and "EPSG:25833" in done.stdout
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "Traceback" not in again.stderr
    assert again.stderr.strip().splitlines()[-1].startswith("urbangng: error:") and "--overwrite" in again.stderr


def test_without_pyarrow_the_extra_is_named(footprints, tmp_path, monkeypatch):
    path, _ = footprints
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(MissingExtraError, match=r"urbangng\[parquet\]"):
        convert_region(path, tmp_path / "region.parquet")
    assert not any(tmp_path.iterdir())


def test_many_runs_are_routed_in_waves_and_a_crowded_cell_is_sliced(tmp_path):
    rng = np.random.default_rng(5)
    n = 6000
    x, y = rng.uniform(0, 5000, n), rng.uniform(0, 5000, n)
    x[:2500], y[:2500] = 1234.5, 2345.5  # a quarter of the layer on one point: one cell of the grid
    gdf = gpd.GeoDataFrame({"uid": np.arange(n)}, geometry=shapely.points(x, y), crs="EPSG:25833")
    path = tmp_path / "points.gpkg"
    gdf.to_file(path, layer="points")
    info = convert_region(path, tmp_path / "r.parquet", rows_per_group=20, batch_rows=1000)
    back = gpd.read_parquet(tmp_path / "r.parquet")
    assert sorted(back.uid) == list(range(n))  # every feature once, through several waves of open buckets
    assert len(info.groups) > 64 and info.groups[:, 0].max() <= 2 * 20


def test_source_columns_named_like_the_files_own_are_kept_under_another_name(tmp_path):
    gdf = gpd.GeoDataFrame({"bbox": ["a", "b", "c"], "__urbangng_key": [1, 2, 3]},
                           geometry=shapely.points([0, 10, 20], [0, 5, 9]), crs="EPSG:25833")
    path = tmp_path / "odd.gpkg"
    gdf.to_file(path, layer="odd")
    convert_region(path, tmp_path / "r.parquet")
    back = read_region(tmp_path / "r.parquet")
    assert sorted(back.bbox_source) == ["a", "b", "c"] and sorted(back["__urbangng_key_source"]) == [1, 2, 3]
    assert len(gpd.read_parquet(tmp_path / "r.parquet")) == 3


def test_other_writers_geoparquet_is_read_when_it_has_a_covering_and_named_when_not(footprints, tmp_path):
    _, gdf = footprints
    covered, bare = tmp_path / "covered.parquet", tmp_path / "bare.parquet"
    gdf.to_parquet(covered, write_covering_bbox=True, row_group_size=1000)
    gdf.to_parquet(bare)
    info = region_info(covered)
    assert info.n_features == len(gdf) and len(info.groups) == 5 and info.crs.to_epsg() == 25833
    window = (401_000, 5_551_000, 402_000, 5_552_000)
    b = gdf.bounds
    want = (b.minx <= window[2]) & (b.maxx >= window[0]) & (b.miny <= window[3]) & (b.maxy >= window[1])
    assert sorted(read_region(covered, window).gml_id) == sorted(gdf.gml_id[want])
    with pytest.raises(InputFileError, match="no bbox covering column"):
        region_info(bare)
    gdf.iloc[:0].to_parquet(tmp_path / "empty.parquet", write_covering_bbox=True)
    assert region_info(tmp_path / "empty.parquet").n_features == 0
    assert len(read_region(tmp_path / "empty.parquet", window)) == 0


def test_bad_windows_columns_and_a_source_without_crs_are_named(footprints, tmp_path):
    path, gdf = footprints
    out = tmp_path / "region.parquet"
    convert_region(path, out)
    for window in ("abcd", 5, (0, 0, 1), (0, 0, np.nan, 1)):
        with pytest.raises(ParameterError, match="bbox must be"):
            read_region(out, window)
    with pytest.raises(ParameterError, match="not in it: \\['nope'\\]"):
        read_region(out, columns=["nope"])
    bare = tmp_path / "nocrs.gpkg"
    gdf.set_crs(None, allow_override=True).iloc[:10].to_file(bare, layer="b")
    with pytest.raises(CRSError, match="declares no CRS"):
        convert_region(bare, tmp_path / "nocrs.parquet")
    assert not (tmp_path / "nocrs.parquet").exists()


def test_a_sigterm_mid_conversion_leaves_nothing_behind(footprints, tmp_path):
    path, _ = footprints
    out = tmp_path / "region.parquet"
    # The signal arrives in the last pass, when the spool, the buckets and the temporary target all exist.
    child = (
        "import os, signal, sys, time\n"
        "from urbangng.loaders import conversion\n"
        "real = conversion._write\n"
        "def write(*args):\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "    time.sleep(5)\n"
        "    real(*args)\n"
        "conversion._write = write\n"
        "try:\n"
        "    conversion.convert_region(sys.argv[1], sys.argv[2], rows_per_group=500)\n"
        "except BaseException as exc:\n"
        "    print(type(exc).__name__)\n"
        "    sys.exit(3)\n"
    )
    done = subprocess.run([sys.executable, "-c", child, str(path), str(out)], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 3 and done.stdout.strip() == "Terminated", done.stderr
    assert list(tmp_path.iterdir()) == []
