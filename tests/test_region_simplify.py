"""A region simplified on the workers: each tile read, meshed, trained and rebuilt where it lies."""

from __future__ import annotations

import geopandas as gpd
import numpy as np
import pytest
import shapely

from urbangng import (
    DataError,
    InputFileError,
    ParameterError,
    convert_region,
    mesh_from,
    read_region,
    reconstruct,
    simplify,
    simplify_region,
)
from urbangng._support.cluster import TaskRunner
from urbangng.gng.tiling import nearest_sums
from urbangng.regions import load_tile, plan_region


@pytest.fixture(scope="module")
def region(tmp_path_factory):
    """20,000 footprints in twelve districts and a scattered countryside, with Spain's cadastral dwellings field."""
    rng = np.random.default_rng(7)
    n = 20_000
    centres = rng.uniform(0, 6000, (12, 2))
    xy = centres[rng.integers(0, 12, n)] + rng.normal(0, 350, (n, 2))
    xy[n - 4000:] = rng.uniform(0, 6000, (4000, 2))
    xy += [500_000, 4_500_000]
    side = rng.uniform(6, 20, n)
    gdf = gpd.GeoDataFrame({"numberOfDwellings": rng.integers(1, 30, n)},
                           geometry=shapely.box(xy[:, 0], xy[:, 1], xy[:, 0] + side, xy[:, 1] + side),
                           crs="EPSG:25830")
    folder = tmp_path_factory.mktemp("region_simplify")
    gdf.to_file(folder / "buildings.gpkg", layer="building")
    path = folder / "buildings.parquet"
    convert_region(folder / "buildings.gpkg", path, rows_per_group=1000)
    return path


@pytest.fixture(scope="module")
def whole_mesh(region):
    return mesh_from(read_region(region), weight="numberOfDwellings")


@pytest.fixture(scope="module")
def four_tiles(region):
    return simplify_region(region, 300, tiles=4, random_state=2, workers=0, weight="numberOfDwellings")


def test_one_tile_is_simplify_of_the_whole_layer(region, whole_mesh):
    one = simplify_region(region, 300, tiles=1, random_state=2, workers=0, weight="numberOfDwellings")
    whole = simplify(whole_mesh, 300, random_state=2)
    np.testing.assert_array_equal(one.nodes, whole.nodes)
    np.testing.assert_array_equal(one.simplified.triangles, whole.simplified.triangles)
    np.testing.assert_allclose(one.simplified.weights, whole.simplified.weights)
    np.testing.assert_array_equal(one.n_vertices, whole.node_stats["n_vertices"])


def test_the_tiles_meshes_stitch_into_the_whole_layer_s_mesh_without_overlap_or_gap(region, whole_mesh):
    plan = plan_region(str(region), 300, 4, TaskRunner(None), weight="numberOfDwellings")
    tiles = [load_tile(plan, t, "auto", None) for t in range(4)]
    # Each tile checks its share: most of its triangles are shown to be the whole layer's from the cells it read.
    assert all(0 <= tile.unshown < 0.05 * len(tile.triangles) for tile in tiles)

    def corners(points, triangles):
        tri = np.sort(points[triangles].view([("x", float), ("y", float)]).reshape(len(triangles), 3), axis=1)
        return {tuple(row) for row in tri.tolist()}

    stitched = [corners(tile.points, tile.triangles) for tile in tiles]
    assert sum(len(s) for s in stitched) == whole_mesh.n_triangles  # no triangle twice: no overlap
    assert set().union(*stitched) == corners(whole_mesh.points, whole_mesh.triangles)  # none missing: no gap
    assert sum(int(tile.own.sum()) for tile in tiles) == whole_mesh.n_vertices  # every point owned once
    assert all((~tile.own).any() for tile in tiles)  # each tile trains on a halo too


def test_the_tiles_rebuild_the_mesh_reconstruct_builds_over_the_same_nodes(four_tiles, whole_mesh):
    rec = reconstruct(whole_mesh, four_tiles.nodes)
    np.testing.assert_array_equal(four_tiles.simplified.triangles, rec.mesh.triangles)
    np.testing.assert_array_equal(four_tiles.inverted, rec.inverted)
    np.testing.assert_allclose(four_tiles.simplified.weights, rec.mesh.weights)
    assert four_tiles.n_isolated == rec.n_isolated
    assert four_tiles.original["triangles"] == whole_mesh.n_triangles


def test_exactly_m_distinct_nodes_and_an_error_near_the_untiled_run(four_tiles, whole_mesh):
    assert len(np.unique(four_tiles.nodes, axis=0)) == 300
    assert four_tiles.model.tiles_.seam.any()
    untiled = simplify(whole_mesh, 300, random_state=2)

    def error(nodes):
        s = nearest_sums(whole_mesh.points, whole_mesh.weights, nodes)
        return s[3].sum() / s[0].sum()

    assert error(four_tiles.nodes) == pytest.approx(four_tiles.model.tiles_.qe)
    assert error(four_tiles.nodes) < 1.03 * error(untiled.nodes)


def test_the_layers_name_each_node_s_tile_and_open_in_a_geopackage(four_tiles, tmp_path):
    layers = four_tiles.to_gdfs()
    assert set(layers) == {"nodes", "edges", "triangles"}
    nodes = layers["nodes"]
    assert list(nodes.columns[:6]) == ["node_id", "n_vertices", "weight", "local_counter", "tile", "seam"]
    assert sorted(nodes["tile"].unique()) == [0, 1, 2, 3]
    assert nodes.crs.to_epsg() == 25830
    written = four_tiles.to_file(tmp_path / "region.gpkg")
    assert gpd.read_file(written[0], layer="triangles").shape[0] == four_tiles.simplified.n_triangles


def test_bad_regions_and_settings_are_refused_before_any_tile_runs(region, tmp_path):
    with pytest.raises(ParameterError, match="'storeys' is not a column"):
        simplify_region(region, 300, weight="storeys", workers=0, tiles=2)
    with pytest.raises(ParameterError, match="less than the region's 20,000 features"):
        simplify_region(region, 20_000, workers=0, tiles=2)
    with pytest.raises(ParameterError, match="unknown GNG2D parameter 'eps_winer'"):
        simplify_region(region, 300, workers=0, tiles=2, eps_winer=0.1)
    with pytest.raises(ParameterError, match="tiles"):
        simplify_region(region, 300, workers=0, tiles=0)
    with pytest.raises(ParameterError, match="a tile trains at least 3"):
        simplify_region(region, 20, workers=0, tiles=12)
    degrees = tmp_path / "degrees.parquet"
    gpd.GeoDataFrame(geometry=shapely.points(np.random.default_rng(0).random((50, 2))), crs=4326).to_parquet(
        degrees, write_covering_bbox=True)
    with pytest.raises(ParameterError, match="not a metric CRS"):
        simplify_region(degrees, 10, workers=0, tiles=2)
    corrupt = tmp_path / "corrupt.parquet"
    corrupt.write_bytes(region.read_bytes()[: region.stat().st_size // 2])
    with pytest.raises(InputFileError, match="not a GeoParquet file"):
        simplify_region(corrupt, 300, workers=0, tiles=2)
    with pytest.raises(InputFileError):
        simplify_region(tmp_path / "missing.parquet", 300, workers=0, tiles=2)


def test_a_damaged_row_group_is_named_by_the_tile_that_reads_it(region, tmp_path):
    damaged = tmp_path / "damaged.parquet"
    data = bytearray(region.read_bytes())
    data[len(data) // 3: len(data) // 3 + 4096] = b"\0" * 4096  # pages, not the footer
    damaged.write_bytes(bytes(data))
    with pytest.raises((InputFileError, DataError), match="damaged.parquet"):
        simplify_region(damaged, 300, workers=0, tiles=2)


def _same(a, b) -> bool:
    return (np.array_equal(a.nodes, b.nodes) and np.array_equal(a.simplified.triangles, b.simplified.triangles)
            and np.array_equal(a.simplified.weights, b.simplified.weights))


@pytest.mark.slow
def test_the_same_bits_in_this_process_and_on_two_workers(region, four_tiles):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster):
        on_two = simplify_region(region, 300, tiles=4, random_state=2, weight="numberOfDwellings")
    assert _same(on_two, four_tiles)


@pytest.mark.slow
@pytest.mark.parametrize("allowed_failures", [3, 0])
def test_a_worker_killed_mid_tile_is_replaced_or_named_in_one_line(region, four_tiles, allowed_failures):
    import os
    import signal
    import threading
    import time

    import dask
    from distributed import Client, LocalCluster

    from urbangng import ClusterError

    with dask.config.set({"distributed.scheduler.allowed-failures": allowed_failures}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    with cluster, Client(cluster) as client:
        done: dict = {}

        def run():
            try:
                done["result"] = simplify_region(region, 300, tiles=4, random_state=2, weight="numberOfDwellings",
                                                 n_iter=4_000_000)  # long enough to be killed in training
            except ClusterError as exc:
                done["error"] = exc

        thread = threading.Thread(target=run)
        thread.start()
        deadline = time.monotonic() + 120
        killed = False
        while not killed and time.monotonic() < deadline:
            for address, keys in client.processing().items():
                if any(str(k).startswith("train_region_tile-") for k in keys):
                    os.kill(client.run(os.getpid, workers=[address])[address], signal.SIGKILL)
                    killed = True
                    break
            time.sleep(0.05)
        thread.join(timeout=600)
    assert killed
    if allowed_failures:
        # The lost tiles were read and meshed again from the file, on a live worker: the same result.
        reference = simplify_region(region, 300, tiles=4, random_state=2, weight="numberOfDwellings", workers=0,
                                    n_iter=4_000_000)
        assert _same(done["result"], reference)
    else:
        assert "a worker died" in str(done["error"]) and "\n" not in str(done["error"])


def _partitions(region, folder, crs=None, rename=None):
    """The region written as a partitioned dataset: three files of its row groups, in a Hive-style folder."""
    import pyarrow.parquet as pq

    folder.mkdir()
    source = pq.ParquetFile(region)
    cuts = np.array_split(np.arange(source.num_row_groups), 3)
    for k, groups in enumerate(cuts):
        part = gpd.read_parquet(region).iloc[0:0]  # the schema
        table = source.read_row_groups(list(groups))
        frame = gpd.GeoDataFrame(table.drop_columns(["geometry", "bbox"]).to_pandas(),
                                 geometry=shapely.from_wkb(table["geometry"].to_numpy(zero_copy_only=False)),
                                 crs=part.crs)
        if k == 2 and crs is not None:
            frame = frame.to_crs(crs)
        if k == 2 and rename is not None:
            frame = frame.rename(columns=rename)
        (folder / f"part={k}").mkdir()
        frame.to_parquet(folder / f"part={k}" / "data.parquet", write_covering_bbox=True, row_group_size=1000)
    return folder


def test_a_partitioned_dataset_is_the_same_region_as_its_one_file(region, four_tiles, tmp_path):
    from urbangng import region_info

    folder = _partitions(region, tmp_path / "dataset")
    info = region_info(folder)
    assert len(info.files) == 3 and info.n_features == 20_000 and info.crs.to_epsg() == 25830
    window = (502_000, 4_502_000, 503_000, 4_503_000)
    assert sorted(read_region(folder, window)["numberOfDwellings"]) == sorted(
        read_region(region, window)["numberOfDwellings"])
    from_folder = simplify_region(folder, 300, tiles=4, random_state=2, workers=0, weight="numberOfDwellings")
    assert _same(from_folder, four_tiles)


def test_partitions_that_disagree_on_crs_or_columns_are_named(region, tmp_path):
    from urbangng import CRSError

    with pytest.raises(CRSError, match=r"partition 'part=2/data.parquet' .* is in ETRS89 / UTM zone 31N"):
        simplify_region(_partitions(region, tmp_path / "crs", crs=25831), 300, workers=0, tiles=2)
    with pytest.raises(InputFileError, match=r"partition 'part=2/data.parquet' .* other columns .*dwellings"):
        simplify_region(_partitions(region, tmp_path / "columns", rename={"numberOfDwellings": "dwellings"}), 300,
                        workers=0, tiles=2)
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputFileError, match="holds no .parquet file"):
        simplify_region(tmp_path / "empty", 300, workers=0, tiles=2)


def test_a_partition_gone_since_the_plan_is_named_and_nothing_is_written(region, tmp_path, monkeypatch):
    import urbangng.regions.run as regions

    folder = _partitions(region, tmp_path / "dataset")
    real = regions.load_tile

    def remove_then_load(plan, t, *args):
        (folder / "part=1" / "data.parquet").unlink(missing_ok=True)
        return real(plan, t, *args)

    monkeypatch.setattr(regions, "load_tile", remove_then_load)
    with pytest.raises(InputFileError, match="part=1"):
        simplify_region(folder, 300, workers=0, tiles=2)


def test_the_command_simplifies_a_region_and_refuses_in_one_line(region, four_tiles, tmp_path, capsys):
    from urbangng.faces.cli import main

    out = tmp_path / "nodes.gpkg"
    args = ["region", str(region), "-n", "300", "--tiles", "4", "--workers", "0", "--seed", "2", "--weight",
            "numberOfDwellings", "-o", str(out), "-q"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("region:      20,000 vertices") and "in 4 tiles" in printed and "written:" in printed
    nodes = gpd.read_file(out, layer="nodes")
    np.testing.assert_array_equal(shapely.get_coordinates(nodes.geometry), four_tiles.nodes)
    assert main(args) == 2  # the output exists: kept
    assert "--overwrite" in capsys.readouterr().err
    assert main([*args[:-3], "-o", str(tmp_path / "other.gpkg"), "--weight", "storeys", "-q"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("urbangng: error: weight='storeys' is not a column") and "\n" not in error
    assert main(["region", str(tmp_path / "missing.parquet"), "-n", "30", "-o", str(tmp_path / "x.gpkg")]) == 2
    assert "does not exist" in capsys.readouterr().err
