"""Beyond one machine: case-study batches on a Dask cluster, and tiled GNG2D runs that match the untiled one."""

from __future__ import annotations

import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import dask
import numpy as np
import pyogrio
import pytest
import shapely
from conftest import batch_case_file
from distributed import Client, LocalCluster
from pandas.testing import assert_frame_equal

from urbangng import ParameterError, TriangleMesh, UrbanGNGError, simplify
from urbangng.faces.batch import load_batch, run_batch
from urbangng.faces.casefile import HASH_PREFIX, case_hash, load_case, load_cases
from urbangng.faces.casestudy import run_case
from urbangng.faces.cli import main
from urbangng.gng.tiling import node_mass, plan_tiles, train_tiled

EXAMPLES = Path(__file__).resolve().parents[1] / "case_studies"
CASES = ("helsinki", "tenerife", "bubenec")


def copy_examples(folder: Path, names=CASES) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copy(EXAMPLES / f"{name}.toml", folder / f"{name}.toml")) for name in names]


def layers_of(path: Path) -> dict:
    return {name: pyogrio.read_dataframe(path, layer=name) for name, geometry in pyogrio.list_layers(path)
            if name != "layer_styles" and not name.startswith("urbangng")}


def assert_same_layers(a: Path, b: Path) -> None:
    left, right = layers_of(a), layers_of(b)
    assert sorted(left) == sorted(right)
    for name in left:
        assert_frame_equal(left[name].drop(columns="geometry"), right[name].drop(columns="geometry"))
        assert list(shapely.to_wkb(left[name].geometry.values)) == list(shapely.to_wkb(right[name].geometry.values))


@pytest.fixture(scope="module")
def local_cluster():
    """Two worker processes, one thread each, as `urbangng batch --workers 2` starts them."""
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    with cluster, Client(cluster) as client:
        yield client


# ------------------------------------------------------------------ batches
@pytest.mark.slow
def test_a_two_worker_batch_of_the_examples_writes_what_urbangng_run_writes(tmp_path, local_cluster):
    batch = copy_examples(tmp_path / "batch")
    single = copy_examples(tmp_path / "single")
    run = run_batch(batch, summary=tmp_path / "summary.gpkg")
    assert [o.status for o in run.outcomes] == ["done"] * 3
    assert [o.name for o in run.outcomes] == [load_case(p).name for p in batch]  # in the order given
    for path in single:
        assert main(["run", str(path), "-q"]) == 0
    for a, b in zip(batch, single, strict=True):
        assert_same_layers(a.with_suffix(".gpkg"), b.with_suffix(".gpkg"))
    # The summary indexes every case: its extent in WGS 84 and its key metrics side by side.
    summary = pyogrio.read_dataframe(tmp_path / "summary.gpkg", layer="cases")
    assert summary.crs.to_epsg() == 4326 and list(summary.status) == ["done"] * 3
    where = shapely.points([(24.945, 60.17), (-16.440, 28.237), (14.404, 50.103)])  # Helsinki, La Laguna, Bubeneč
    assert shapely.contains(summary.geometry.values, where).all()
    assert summary.loc[0, "wifi.n_aps"] > 0 and summary.loc[2, "simplify.area_iou"] > 0.9
    page = (tmp_path / "summary.html").read_text(encoding="utf-8")
    assert all(o.name in page for o in run.outcomes) and "density.load_cv" in page

    # A second run skips the unchanged cases; a changed one runs again (and needs --overwrite).
    again = run_batch(batch, summary=tmp_path / "summary.gpkg")
    assert [o.status for o in again.outcomes] == ["unchanged"] * 3
    kept, first = again.outcomes[0].metrics, run.outcomes[0].metrics  # kept from the earlier summary
    assert kept.keys() == first.keys() and all(float(kept[k]) == pytest.approx(float(first[k])) for k in first)
    text = batch[2].read_text(encoding="utf-8").replace("n_nodes = 10", "n_nodes = 11")
    batch[2].write_text(text, encoding="utf-8")
    refused = run_batch(batch, summary=tmp_path / "summary.gpkg")
    assert [o.status for o in refused.outcomes] == ["unchanged", "unchanged", "failed"]
    assert "overwrite" in refused.outcomes[2].error
    forced = run_batch(batch, summary=tmp_path / "summary.gpkg", force=True)  # --force is no --overwrite
    assert [o.status for o in forced.outcomes] == ["done", "done", "failed"]
    redone = run_batch(batch, summary=tmp_path / "summary.gpkg", overwrite=True)
    assert [o.status for o in redone.outcomes] == ["unchanged", "unchanged", "done"]
    assert redone.outcomes[2].metrics["density.n_nodes"] == 11
    # `urbangng batch folder/*.toml` again: the resolved cases the runs wrote beside them are no cases.
    every = sorted((tmp_path / "batch").glob("*.toml"))
    assert len(every) == 6 and [o.status for o in run_batch(every, summary=tmp_path / "summary.gpkg").outcomes] \
        == ["unchanged"] * 3


def test_the_content_hash_follows_the_case_and_the_bytes_of_its_inputs(tmp_path):
    data = tmp_path / "homes.gpkg"
    shutil.copy(EXAMPLES.parent / "data_samples" / "bubenec.gpkg", data)
    text = ('[study]\noutput = "out.gpkg"\nseed = 0\n[inputs.b]\npath = "homes.gpkg"\nlayer = "buildings"\n'
            'kind = "buildings"\n[[analyses]]\ntype = "density"\ninput = "b"\nn_nodes = 5\n')
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    first = case_hash(load_case(path))
    assert case_hash(load_case(path)) == first
    path.write_text(text.replace("seed = 0", "seed = 1"), encoding="utf-8")
    assert case_hash(load_case(path)) != first
    path.write_text(text, encoding="utf-8")
    with data.open("ab") as f:  # one byte more in the input
        f.write(b"\0")
    assert case_hash(load_case(path)) != first


def test_a_run_records_its_content_hash_in_the_resolved_case(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text('[study]\noutput = "out.gpkg"\nseed = 0\n[inputs.b]\ndataset = "bubenec"\nlayer = "buildings"\n'
                    'kind = "buildings"\n[[analyses]]\ntype = "density"\ninput = "b"\nn_nodes = 5\n', encoding="utf-8")
    run = run_case(path)
    resolved = Path(run.paths[2]).read_text(encoding="utf-8")
    assert f"{HASH_PREFIX}{case_hash(load_case(path))}" in resolved.splitlines()
    assert load_case(Path(run.paths[2])).name == "case"  # the comment leaves it a valid case file


def batch_case(tmp_path: Path, sources: str, towns=("north", "south")) -> Path:
    (tmp_path / "towns").mkdir(exist_ok=True)
    (tmp_path / "out").mkdir(exist_ok=True)
    for town in towns:
        shutil.copy(EXAMPLES.parent / "data_samples" / "bubenec.gpkg", tmp_path / "towns" / f"{town}.gpkg")
    shutil.copy(EXAMPLES.parent / "data_samples" / "bubenec.gpkg", tmp_path / "unused.gpkg")
    path = tmp_path / "towns.toml"
    path.write_text(batch_case_file("out/towns.gpkg", "unused.gpkg", sources), encoding="utf-8")
    return path


def test_a_batch_table_is_one_case_per_input(tmp_path):
    path = batch_case(tmp_path, 'glob = "towns/*.gpkg"')
    cases = load_cases(path)
    assert [c.name for c in cases] == ["Towns (north)", "Towns (south)"]
    assert [c.output.name for c in cases] == ["towns_north.gpkg", "towns_south.gpkg"]
    assert [Path(c.inputs["homes"]["path"]).name for c in cases] == ["north.gpkg", "south.gpkg"]
    listed = batch_case(tmp_path, 'paths = ["towns/south.gpkg"]')
    assert [c.name for c in load_cases(listed)] == ["Towns (south)"]
    with pytest.raises(ParameterError, match=r"\[batch\] table.*urbangng batch"):
        load_case(path)


@pytest.mark.parametrize(("sources", "message"), [
    ('glob = "nowhere/*.gpkg"', "matches no file"),
    ('paths = ["towns/north.gpkg", "towns/north.gpkg"]', "two inputs are named 'north'"),
    ('paths = ["towns/missing.gpkg"]', "batch case 'missing'.*does not exist"),
    ('paths = []', "non-empty list"),
    ('glob = "towns/*.gpkg"\npaths = ["towns/north.gpkg"]', "exactly one of paths"),
    ('input = "nothing"', "must name one of the inputs"),
])
def test_a_bad_batch_table_is_refused_before_any_work(tmp_path, sources, message):
    path = batch_case(tmp_path, sources)
    if sources.startswith("input"):
        path.write_text(path.read_text(encoding="utf-8").replace('input = "homes"\ninput', "input"),
                        encoding="utf-8")
    with pytest.raises(UrbanGNGError, match=message):
        load_cases(path)


def test_an_input_is_its_file_its_siblings_or_a_folder(tmp_path):
    from urbangng.faces.casefile import input_files

    for name in ("town.shp", "town.shx", "town.dbf", "town.prj", "town.gpkg", "town.html"):
        (tmp_path / name).write_bytes(b"x")
    assert [p.name for p in input_files(tmp_path / "town.shp")] == ["town.shp", "town.shx", "town.dbf", "town.prj"]
    assert "town.html" not in [p.name for p in input_files(tmp_path / "town.gpkg")]  # no output is an input
    gdb = tmp_path / "parcels.gdb"
    (gdb / "a").mkdir(parents=True)
    (gdb / "a" / "table.gdbtable").write_bytes(b"1")
    assert input_files(gdb) == [gdb / "a" / "table.gdbtable"]


def test_a_summary_may_not_write_over_a_case(tmp_path):
    case = copy_examples(tmp_path, ["bubenec"])[0]
    with pytest.raises(ParameterError, match="would write over an output of case"):
        run_batch([case], summary=tmp_path / "bubenec.gpkg")


def test_two_cases_writing_one_geopackage_are_refused(tmp_path):
    one, two = copy_examples(tmp_path / "a", ["bubenec"])[0], tmp_path / "a" / "copy.toml"
    shutil.copy(one, two)
    with pytest.raises(ParameterError, match="both write"):
        load_batch([one, two])


@pytest.mark.slow
def test_a_failed_case_is_reported_by_name_and_the_others_run(tmp_path, local_cluster, capsys):
    path = batch_case(tmp_path, 'glob = "towns/*.gpkg"', towns=("good", "broken"))
    (tmp_path / "towns" / "broken.gpkg").write_bytes(b"this is not a GeoPackage")
    status = main(["batch", str(path), "--summary", str(tmp_path / "sum.gpkg")])
    out, err = capsys.readouterr()
    assert status == 1
    assert "failed    Towns (broken)" in out and "done      Towns (good)" in out
    assert err.strip().splitlines()[-1] == f"urbangng: error: 1 of 2 cases failed: Towns (broken) [{path}]"
    summary = pyogrio.read_dataframe(tmp_path / "sum.gpkg", layer="cases")
    assert list(summary.status) == ["failed", "done"] and "broken.gpkg" in summary.error[0]
    assert (tmp_path / "out" / "towns_good.gpkg").is_file() and not (tmp_path / "out" / "towns_broken.gpkg").exists()


def _kill_the_worker_running(client: Client, prefix: str, timeout: float = 60) -> None:
    """SIGKILL the worker process that is running a task whose key starts with ``prefix``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for address, keys in client.processing().items():
            if any(str(k).startswith(prefix) for k in keys):
                time.sleep(0.5)  # into the case's run
                pid = client.run(os.getpid, workers=[address])[address]
                os.kill(pid, signal.SIGKILL)
                return
        time.sleep(0.05)
    raise AssertionError(f"no task {prefix}* ran within {timeout} s")


@pytest.mark.slow
@pytest.mark.parametrize("retries", [1, 0])
def test_a_worker_killed_mid_batch_retries_its_case_or_reports_it(tmp_path, retries):
    cases = copy_examples(tmp_path, ["tenerife", "bubenec"])
    # One case per worker at a time, so the kill stops the one case it aims at.
    with dask.config.set({"distributed.scheduler.allowed-failures": retries,
                          "distributed.scheduler.worker-saturation": 1.0}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    with cluster, Client(cluster) as client:
        done = {}
        worker = threading.Thread(target=lambda: done.update(run=run_batch(cases, summary=tmp_path / "s.gpkg")))
        worker.start()
        _kill_the_worker_running(client, "case-0-")
        worker.join(timeout=300)
    statuses = [o.status for o in done["run"].outcomes]
    if retries:
        assert statuses == ["done", "done"]  # tried again on a live worker
        assert_same_layers(tmp_path / "tenerife.gpkg", _reference(tmp_path, "tenerife"))
    else:
        assert statuses == ["failed", "done"]
        assert "worker died" in done["run"].outcomes[0].error
        assert not (tmp_path / "tenerife.gpkg").exists()  # nothing half-written


def _reference(tmp_path: Path, name: str) -> Path:
    path = copy_examples(tmp_path / "reference", [name])[0]
    run_case(path)
    return path.with_suffix(".gpkg")


def test_a_scheduler_that_does_not_answer_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("URBANGNG_CONNECT_TIMEOUT", "1")
    case = copy_examples(tmp_path, ["bubenec"])[0]
    assert main(["batch", str(case), "--scheduler", "tcp://127.0.0.1:9", "--summary", str(tmp_path / "s.gpkg")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("urbangng: error: the Dask scheduler 'tcp://127.0.0.1:9' does not "
                                               "answer") and "--scheduler" in err[0]
    assert not (tmp_path / "bubenec.gpkg").exists()


# ------------------------------------------------------------ tiled runs
def region(n: int = 60_000, seed: int = 0):
    """A synthetic region: dense towns over a sparse countryside, with a lake (a hole), weighted."""
    rng = np.random.default_rng(seed)
    towns = rng.random((12, 2)) * 8000
    xy = np.concatenate([towns[rng.integers(0, 12, n // 2)] + rng.normal(0, 400, (n // 2, 2)),
                         rng.random((n - n // 2, 2)) * 8000])
    xy = xy[(np.hypot(*(xy - 5200).T) > 900) & (xy >= 0).all(axis=1) & (xy <= 8000).all(axis=1)]  # a lake; the box
    return xy, rng.random(len(xy)) + 0.5


@pytest.fixture(scope="module")
def region_mesh():
    xy, w = region()
    return TriangleMesh.from_points(xy, crs=32633, weights=w)


@pytest.fixture(scope="module")
def untiled_and_tiled(region_mesh):
    one = simplify(region_mesh, 600, random_state=3, reconstruction="planar")
    four = simplify(region_mesh, 600, random_state=3, reconstruction="planar", tiles=4, workers=0)
    return one, four


@pytest.mark.slow
def test_a_tiled_run_matches_the_single_machine_run(untiled_and_tiled):
    one, four = untiled_and_tiled
    a, b = one.evaluate(), four.evaluate()
    assert len(four.nodes) == 600  # exactly M, however many the tiles kept
    assert len(np.unique(four.nodes, axis=0)) == 600  # no node twice at a seam
    assert b["quantization_rms_weighted_m"] <= 1.03 * a["quantization_rms_weighted_m"]
    assert abs(b["area_iou"] - a["area_iou"]) < 0.01
    # One planar triangulation across the seams: no overlap, no gap between the tiles' triangles.
    triangles = shapely.polygons(four.simplified.points[four.simplified.triangles])
    union = shapely.union_all(triangles)
    assert abs(union.area - shapely.area(triangles).sum()) < 1e-6 * union.area
    assert union.geom_type == "Polygon" or max(p.area for p in union.geoms) > 0.95 * union.area
    assert four.model.tiles_.plan.n_tiles == 4 and four.model.tiles_.seam.any()


@pytest.mark.slow
def test_the_density_stays_even_across_the_seams(untiled_and_tiled, region_mesh):
    """Nodes per unit weight near a seam are as near the rest of the region as the untiled run's are."""
    one, four = untiled_and_tiled
    plan = four.model.tiles_.plan
    at_seam = plan.seam_cells[plan.grid.cells(region_mesh.points)]
    rates = []
    for nodes in (one.nodes, four.nodes):
        near_seam = plan.seam_cells[plan.grid.cells(nodes)]
        w = region_mesh.weights
        rates.append((near_seam.sum() / w[at_seam].sum()) / ((~near_seam).sum() / w[~at_seam].sum()))
    assert abs(rates[1] - rates[0]) < 0.1


@pytest.mark.slow
def test_tiled_nodes_are_the_same_bits_in_this_process_and_on_one_or_two_workers(region_mesh, tmp_path):
    from urbangng import write_layers

    xy, w = region_mesh.points, region_mesh.weights
    runs = [train_tiled(xy, w, 300, tiles=3, random_state=5, workers=0)]
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
                Client(cluster):
            runs.append(train_tiled(xy, w, 300, tiles=3, random_state=5))
    for run in runs[1:]:
        assert np.array_equal(run.nodes, runs[0].nodes) and np.array_equal(run.tile, runs[0].tile)
    files = []
    for i, run in enumerate(runs):
        nodes = TriangleMesh.from_points(run.nodes, crs=32633).to_gdfs()["vertices"]
        (tmp_path / str(i)).mkdir()
        files += write_layers({"nodes": nodes}, tmp_path / str(i) / "tiled.geojson")
    assert len({Path(f).read_bytes() for f in files}) == 1  # byte-identical outputs


def test_one_tile_is_the_untiled_run(region_mesh):
    one = simplify(region_mesh, 50, random_state=1, n_iter=20_000)
    tiled = simplify(region_mesh, 50, random_state=1, n_iter=20_000, tiles=1)
    assert np.array_equal(one.nodes, tiled.nodes)


def test_the_seam_rule_gives_every_cell_and_every_point_one_tile(region_mesh):
    xy, w = region_mesh.points, region_mesh.weights
    plan = plan_tiles(xy, w, 600, 5)
    assert plan.tile_of_cell.shape == (1 << plan.grid.level,) * 2
    assert set(np.unique(plan.tile_of_cell)) == set(range(5))
    owner = np.empty(len(xy), int)
    for t in range(5):
        owner[plan.own(t)] = t
        halo = plan.halo(t)
        assert len(halo) and not np.isin(halo, plan.own(t)).any()
        # The halo is every other tile's point within the halo's width of a point of the tile, and no farther.
        from scipy.spatial import cKDTree

        gap, _ = cKDTree(xy[plan.own(t)]).query(xy[halo])
        assert gap.max() <= (plan.halo_cells + 1) * np.sqrt(2) * (plan.grid.span / plan.grid.side).max()
    assert np.array_equal(owner, plan.tile_of(xy))  # a point's tile is its cell's
    assert plan.n_nodes.sum() == 600
    mass = np.array([plan.mass[plan.own(t)].sum() for t in range(5)])
    assert np.abs(plan.n_nodes - 600 * mass / mass.sum()).max() < 1  # nodes in proportion to the node mass
    sizes = np.diff(plan.starts)
    assert sizes.max() < 1.5 * sizes.min()  # about equal numbers of points


def test_the_node_mass_follows_the_square_root_of_the_weight():
    """Four times the weight in a cell draws twice the nodes (rule 3)."""
    xy = np.array([[0.0, 0.0], [0.1, 0.1], [10.0, 10.0], [10.1, 10.1]])
    mass = node_mass(xy, np.array([1.0, 1.0, 4.0, 4.0]), spacing=1.0)
    assert mass[2:].sum() == pytest.approx(2 * mass[:2].sum())


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"tiles": 0}, "tiles must be a whole number of at least 1"),
    ({"tiles": "many"}, "tiles must be a whole number"),
    ({"tiles": 2, "workers": -1}, "workers must be"),
    ({"tiles": 2, "workers": 2, "scheduler": "tcp://x:1"}, "give one of them"),
    ({"tiles": 40}, "tile .* would get 1 of the 50 nodes"),
])
def test_bad_tile_settings_are_refused_before_any_work(region_mesh, kwargs, message):
    with pytest.raises(ParameterError, match=message):
        simplify(region_mesh, 50, random_state=0, **kwargs)


@pytest.mark.slow
def test_density_takes_tiles_on_the_command_line(tmp_path, capsys):
    from urbangng import datasets

    out = tmp_path / "d.gpkg"
    assert main(["density", str(datasets.get_path("helsinki")), "-n", "30", "--tiles", "2", "--workers", "0",
                 "-o", str(out), "--seed", "0", "-q"]) == 0
    merged = pyogrio.read_dataframe(out, layer="density_nodes")
    assert 25 <= len(merged) <= 30  # balanced nodes closer than a quarter of their spacing are one
    assert main(["simplify", str(datasets.get_path("bubenec")), "--layer", "plots", "-n", "40", "--tiles", "auto",
                 "-o", str(tmp_path / "s.gpkg"), "-q"]) == 0  # auto: one tile for a small layer
    with pytest.raises(SystemExit) as refused:
        main(["density", str(datasets.get_path("helsinki")), "-n", "30", "--tiles", "x", "-o", str(tmp_path / "e")])
    assert refused.value.code == 2
    assert "expected a whole number or auto, got 'x'" in capsys.readouterr().err


def test_a_tiled_run_or_a_batch_without_the_dask_extra_names_it(monkeypatch, region_mesh, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ParameterError, match=r'a tiled run needs Dask: install it with pip install "urbangng\[dask\]"'):
        simplify(region_mesh, 50, random_state=0, tiles=2, workers=0)
    with pytest.raises(ImportError, match=r"urbangng\[dask\]"):  # also an ImportError, for a caller who catches one
        simplify(region_mesh, 50, random_state=0, tiles=2, workers=0)
    case = copy_examples(tmp_path, ["bubenec"])[0]
    assert main(["batch", str(case), "--summary", str(tmp_path / "s.gpkg")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        'urbangng: error: urbangng batch needs Dask: install it with pip install "urbangng[dask]" (import of '
        "distributed halted; None in sys.modules)"]


def test_a_tiled_run_checks_its_scheduler_before_it_reads_the_input(tmp_path, capsys, monkeypatch):
    from urbangng import datasets

    monkeypatch.setenv("URBANGNG_CONNECT_TIMEOUT", "1")
    status = main(["simplify", str(datasets.get_path("bubenec")), "--layer", "plots", "-n", "40", "--tiles", "2",
                   "--scheduler", "tcp://127.0.0.1:9", "-o", str(tmp_path / "s.gpkg")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "does not answer" in err[0]
    assert "reprojecting" not in err[0] and not (tmp_path / "s.gpkg").exists()
