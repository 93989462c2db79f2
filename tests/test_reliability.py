"""Never losing a planner's data: GeoPackage writes as a database client, all-or-nothing runs, signals, bad paths.

Each test reproduces a way urbangng once lost data or hung (the numbers are the
findings of the reliability review, listed with their guarantees in
``docs/reliability.md``).
"""

from __future__ import annotations

import os
import random
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import geopandas as gpd
import numpy as np
import pyogrio
import pytest
import shapely
import soak
from conftest import UTM33N

from urbangng import OutputBusyError, OutputExistsError, ParameterError, UrbanGNGError, datasets, write_layers
from urbangng.output.export import check_writable

TENERIFE = str(datasets.get_path("catastro-tenerife"))


def _points(n: int = 5, seed: int = 0) -> gpd.GeoDataFrame:
    xy = np.random.default_rng(seed).uniform(0, 1000, (n, 2))
    return gpd.GeoDataFrame({"v": np.arange(n)}, geometry=shapely.points(xy), crs=UTM33N)


def _layers(path: Path) -> dict[str, int]:
    conn = sqlite3.connect(path)
    try:
        return {name: conn.execute(f'SELECT count(*) FROM "{name}"').fetchone()[0]
                for (name,) in conn.execute("SELECT table_name FROM gpkg_contents")}
    finally:
        conn.close()


def _integrity(path: Path) -> str:
    conn = sqlite3.connect(path)
    try:
        return conn.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        conn.close()


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".urbangng-"))


def _cli(*args: str, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "urbangng.faces.cli", *args], capture_output=True, text=True,
                          timeout=timeout, **kwargs)


# 1-3: concurrent writers, other programs' edits and connections ------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("journal_mode, writers, rounds", [("wal", 8, 10), ("delete", 3, 4)])
def test_concurrent_writers_signals_and_a_third_party_editor_lose_nothing(tmp_path, journal_mode, writers, rounds):
    result = soak.soak(tmp_path, writers=writers, rounds=rounds, killed=2, journal_mode=journal_mode)
    expected = {f"w{w}_r{r}_{part}": rows for w in range(writers) for r in range(rounds)
                for part, rows in (("a", soak.ROWS_A), ("b", soak.ROWS_B))}
    assert all(result.gave_up[w] == 0 for w in range(writers))  # nobody waited LOCK_TIMEOUT in vain
    assert {k: result.layers.get(k) for k in expected} == expected  # every layer of every writer, complete
    for w in result.killed:  # a writer ended by a signal: each of its writes is all there or not at all
        names = {k.rsplit("_", 1)[0] for k in result.layers if k.startswith(f"w{w}_")}
        for name in names:
            assert (result.layers[f"{name}_a"], result.layers[f"{name}_b"]) == (soak.ROWS_A, soak.ROWS_B)
    assert result.layers["base"] == 5
    assert result.edits == result.third_party.committed and len(result.edits) > 10  # every edit it committed
    assert result.third_party.errors == []  # its connection was never broken
    assert result.integrity == "ok"
    assert result.leftovers == []
    path = tmp_path / "soak.gpkg"
    assert len(pyogrio.read_dataframe(path, layer="w0_r0_a")) == soak.ROWS_A  # GDAL reads the result
    styles = pyogrio.read_dataframe(path, layer="layer_styles")
    assert set(styles["f_table_name"]) >= set(expected)
    assert not styles["f_table_name"].duplicated().any()


def test_an_edit_committed_while_urbangng_writes_is_kept(tmp_path, monkeypatch):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    conn = sqlite3.connect(out)
    conn.execute("CREATE TABLE notes (t TEXT)")
    conn.commit()
    real_write = pyogrio.write_dataframe
    saved = []

    def edit_meanwhile(*args, **kwargs):  # QGIS saves an edit while urbangng is writing its layers
        conn.execute("INSERT INTO notes VALUES (?)", (f"edit {len(saved)}",))
        conn.commit()
        saved.append(f"edit {len(saved)}")
        return real_write(*args, **kwargs)

    monkeypatch.setattr(pyogrio, "write_dataframe", edit_meanwhile)
    write_layers({"nodes": _points(9)}, out)
    assert saved and [r[0] for r in conn.execute("SELECT t FROM notes")] == saved
    conn.close()
    layers = _layers(out)
    assert (layers["parks"], layers["nodes"]) == (5, 9)


@pytest.mark.parametrize("journal_mode", ["wal", "delete"])
def test_a_write_lock_held_elsewhere_is_waited_for_then_refused_with_nothing_changed(tmp_path, journal_mode):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    holder = sqlite3.connect(out, isolation_level=None)
    holder.execute(f"PRAGMA journal_mode={journal_mode}")
    holder.execute("CREATE TABLE notes (t TEXT)")
    holder.execute("BEGIN IMMEDIATE")
    holder.execute("INSERT INTO notes VALUES ('mine')")
    start = time.perf_counter()
    with pytest.raises(OutputBusyError, match="locked by another program.*waited 0.5 s.*nothing was changed"):
        write_layers({"nodes": _points()}, out, lock_timeout=0.5)
    assert 0.4 < time.perf_counter() - start < 20
    holder.execute("COMMIT")  # the other program's commit still works
    holder.close()
    assert set(_layers(out)) == {"parks", "layer_styles"} and _integrity(out) == "ok"
    assert _leftovers(tmp_path) == []


def test_a_lock_released_within_the_timeout_is_waited_for(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    holder = sqlite3.connect(out, isolation_level=None, check_same_thread=False)
    holder.execute("BEGIN EXCLUSIVE")
    threading.Timer(0.5, lambda: holder.execute("COMMIT")).start()
    write_layers({"nodes": _points()}, out, lock_timeout=30)
    holder.close()
    assert {"parks", "nodes"} <= set(_layers(out))


@pytest.mark.parametrize("journal_mode", ["wal", "delete"])
def test_a_lock_another_process_takes_during_the_write_is_waited_for(tmp_path, monkeypatch, journal_mode):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    hold = (f"import sqlite3, sys, time\nc = sqlite3.connect({str(out)!r}, isolation_level=None)\n"
            f"c.execute('PRAGMA journal_mode={journal_mode}'); c.execute('BEGIN EXCLUSIVE')\n"
            "print('held', flush=True); time.sleep(1.5); c.execute('COMMIT')\n")
    holders = []
    real_write = pyogrio.write_dataframe

    def lock_meanwhile(*args, **kwargs):  # after the check before the work, before the merge
        if not holders:
            holders.append(subprocess.Popen([sys.executable, "-c", hold], stdout=subprocess.PIPE, text=True))
            holders[0].stdout.readline()
        return real_write(*args, **kwargs)

    monkeypatch.setattr(pyogrio, "write_dataframe", lock_meanwhile)
    start = time.perf_counter()
    write_layers({"nodes": _points()}, out, lock_timeout=60)  # once: "locked" at once, from ATTACH
    assert time.perf_counter() - start > 1.0 and holders[0].wait(timeout=60) == 0
    assert {"parks", "nodes"} <= set(_layers(out))


def test_the_lock_timeout_comes_from_the_environment(tmp_path, monkeypatch):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    holder = sqlite3.connect(out, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    monkeypatch.setenv("URBANGNG_LOCK_TIMEOUT", "0.2")
    with pytest.raises(OutputBusyError, match="waited 0.2 s"):
        write_layers({"nodes": _points()}, out)
    monkeypatch.setenv("URBANGNG_LOCK_TIMEOUT", "soon")
    with pytest.raises(ParameterError, match="URBANGNG_LOCK_TIMEOUT must be a number of seconds from 0 to .*'soon'"):
        write_layers({"nodes": _points()}, out)
    holder.execute("ROLLBACK")
    holder.close()


# 14: a locked GeoPackage is reported as locked, not as "not a GeoPackage" ---------------------------------


def test_a_locked_geopackage_is_reported_as_locked(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    holder = sqlite3.connect(out, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    start = time.perf_counter()
    with pytest.raises(OutputBusyError, match="locked by another program"):
        check_writable(["nodes"], out, lock_timeout=0.3)
    assert time.perf_counter() - start < 10
    holder.execute("ROLLBACK")
    holder.close()
    check_writable(["nodes"], out)


def test_a_sqlite_database_that_is_not_a_geopackage_is_left_alone(tmp_path):
    out = tmp_path / "other.gpkg"
    conn = sqlite3.connect(out)
    conn.execute("CREATE TABLE t (x)")
    conn.commit()
    conn.close()
    before = out.read_bytes()
    with pytest.raises(OutputExistsError, match="not a GeoPackage"):
        write_layers({"nodes": _points()}, out, overwrite=True)
    assert out.read_bytes() == before


def test_a_table_that_is_not_a_layer_is_never_replaced(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    conn = sqlite3.connect(out)
    conn.execute("CREATE TABLE nodes (planner_data TEXT)")
    conn.commit()
    conn.close()
    with pytest.raises(OutputExistsError, match="not GeoPackage layers"):
        check_writable(["nodes"], out, overwrite=True)  # found before the work
    with pytest.raises(OutputExistsError, match="not GeoPackage layers"):
        write_layers({"nodes": _points()}, out, overwrite=True)
    conn = sqlite3.connect(out)
    assert [r[1] for r in conn.execute("PRAGMA table_info(nodes)")] == ["planner_data"]
    conn.close()


def test_layers_in_another_crs_keep_their_own_and_gdal_reads_them(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    write_layers({"homes": _points().set_crs(25828, allow_override=True)}, out)
    assert pyogrio.read_info(out, layer="homes")["crs"] == "EPSG:25828"
    assert pyogrio.read_info(out, layer="parks")["crs"] == f"EPSG:{UTM33N}"
    assert len(pyogrio.read_dataframe(out, layer="homes", bbox=(0, 0, 1000, 1000))) == 5  # the R-tree works


def test_a_custom_crs_numbered_like_one_in_the_file_is_renumbered(tmp_path):
    from pyproj import CRS

    out = tmp_path / "project.gpkg"
    one = CRS.from_proj4("+proj=tmerc +lat_0=0 +lon_0=15 +k=1 +x_0=0 +y_0=0 +ellps=GRS80 +units=m +no_defs")
    two = CRS.from_proj4("+proj=tmerc +lat_0=0 +lon_0=16 +k=1 +x_0=0 +y_0=0 +ellps=GRS80 +units=m +no_defs")
    write_layers({"a": _points().set_crs(one, allow_override=True)}, out)
    write_layers({"b": _points().set_crs(two, allow_override=True)}, out)
    a = gpd.read_file(out, layer="a")
    b = gpd.read_file(out, layer="b")
    assert CRS(a.crs).equals(one) and CRS(b.crs).equals(two)
    conn = sqlite3.connect(out)
    ids = dict(conn.execute("SELECT table_name, srs_id FROM gpkg_geometry_columns"))
    blob = conn.execute("SELECT geom FROM b LIMIT 1").fetchone()[0]
    conn.close()
    assert ids["a"] != ids["b"] and int.from_bytes(blob[4:8], "little") == ids["b"]  # the blobs say so too


def test_layer_names_fold_ascii_only_as_sqlite_does(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"Ärea": _points(3)}, out)
    write_layers({"ärea": _points(4)}, out)  # another table for SQLite and GDAL: both stay, each styled
    assert {k: v for k, v in _layers(out).items() if k != "layer_styles"} == {"Ärea": 3, "ärea": 4}
    styles = pyogrio.read_dataframe(out, layer="layer_styles")
    assert sorted(styles["f_table_name"]) == sorted(["Ärea", "ärea"])


def test_an_orphan_index_of_a_layer_deleted_by_hand_is_replaced_not_reported_as_a_lock(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"blocked_streets": _points()}, out)
    conn = sqlite3.connect(out)
    conn.execute("DROP TABLE blocked_streets")  # by hand, leaving its R-tree and metadata
    conn.execute("DELETE FROM gpkg_contents WHERE table_name = 'blocked_streets'")
    conn.commit()
    conn.close()
    write_layers({"blocked_streets": _points(6)}, out, lock_timeout=1)
    assert _layers(out)["blocked_streets"] == 6
    assert len(pyogrio.read_dataframe(out, layer="blocked_streets", bbox=(0, 0, 1000, 1000))) == 6


def test_a_layer_identifier_taken_by_another_layer_is_no_obstacle(tmp_path):
    out = tmp_path / "project.gpkg"
    pyogrio.write_dataframe(_points(), out, layer="roads", layer_options={"IDENTIFIER": "nodes"})
    write_layers({"nodes": _points(7)}, out)
    assert _layers(out)["nodes"] == 7 and pyogrio.read_info(out, layer="roads")["features"] == 5


def test_rewriting_a_custom_crs_layer_adds_no_crs_rows(tmp_path):
    from pyproj import CRS

    out = tmp_path / "project.gpkg"
    custom = CRS.from_proj4("+proj=tmerc +lat_0=0 +lon_0=15 +k=1 +x_0=0 +y_0=0 +ellps=GRS80 +units=m +no_defs")
    write_layers({"a": _points().set_crs(custom, allow_override=True)}, out)
    for _ in range(3):
        write_layers({"a": _points().set_crs(custom, allow_override=True)}, out, overwrite=True)
    conn = sqlite3.connect(out)
    assert conn.execute("SELECT count(*) FROM gpkg_spatial_ref_sys WHERE organization = 'NONE' AND srs_id > 0"
                        ).fetchone()[0] == 1
    conn.close()


def test_only_geodataframes_are_written_with_a_clear_message(tmp_path):
    import pandas as pd

    with pytest.raises(ParameterError, match="layer 'attrs' must be a GeoDataFrame, got DataFrame"):
        write_layers({"attrs": pd.DataFrame({"x": [1]})}, tmp_path / "out.gpkg")
    with pytest.raises(ParameterError, match="lock timeout must be a number of seconds from 0 to 1,000,000"):
        write_layers({"nodes": _points()}, tmp_path / "out.gpkg", lock_timeout=3e6)
    assert list(tmp_path.iterdir()) == []


def test_the_check_before_the_work_finds_what_overwrite_would_not_replace(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    pyogrio.write_dataframe(_points(), out, layer="edges")  # the planner's own layer, written by GDAL
    with pytest.raises(OutputExistsError, match="edges that urbangng did not write; they are never replaced"):
        check_writable(["edges"], out, overwrite=True)
    with pytest.raises(OutputExistsError, match="urbangng did not write"):
        write_layers({"edges": _points(9)}, out, overwrite=True)
    assert _layers(out)["edges"] == 5


def test_a_crashed_writers_hot_journal_is_rolled_back_not_refused(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    crash = (f"import os, sqlite3\nc = sqlite3.connect({str(out)!r}, isolation_level=None)\n"
             "c.execute('PRAGMA cache_size=1'); c.execute('BEGIN')\n"
             "c.execute('CREATE TABLE junk (x)')\n"
             "c.executemany('INSERT INTO junk VALUES (?)', [(os.urandom(500),) for _ in range(3000)])\n"
             "os._exit(0)\n")  # killed mid-transaction: pages spilled into the file, the journal left hot
    subprocess.run([sys.executable, "-c", crash], check=True, timeout=60)
    assert Path(f"{out}-journal").exists()
    check_writable(["nodes"], out)
    write_layers({"nodes": _points()}, out)
    assert set(_layers(out)) == {"parks", "nodes", "layer_styles"} and _integrity(out) == "ok"


# 4, 5: case studies -----------------------------------------------------------------------------------------

CASE = """
[study]
name = "reliability"
output = "{output}"
seed = 0

[inputs.homes]
path = "{input}"
kind = "buildings"

[[analyses]]
type = "density"
input = "homes"
n_nodes = 5
"""


def _case(tmp_path: Path, output: str, source: str = TENERIFE) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(CASE.format(output=output, input=source), encoding="utf-8")
    return path


def test_a_study_output_that_is_its_input_is_refused_before_any_work(tmp_path):
    from urbangng.faces.casestudy import run_case

    data = tmp_path / "city.gpkg"
    write_layers({"buildings": gpd.read_file(TENERIFE).to_crs(25828)}, data)
    before = _layers(data)
    with pytest.raises(ParameterError, match="is input 'homes' of the study"):
        run_case(_case(tmp_path, "city.gpkg", str(data)), overwrite=True)
    assert _layers(data) == before


def test_overwrite_replaces_only_the_layers_the_study_writes(tmp_path):
    from urbangng.faces.casestudy import run_case

    run_case(_case(tmp_path, "out.gpkg"))
    out = tmp_path / "out.gpkg"
    write_layers({"my_sketch": _points()}, out)  # the planner adds a layer to the study's GeoPackage
    run_case(_case(tmp_path, "out.gpkg"), overwrite=True)
    assert {"my_sketch", "density_nodes", "density_catchments"} <= set(_layers(out))


def test_a_copy_the_planner_made_of_a_study_layer_survives_a_rerun(tmp_path):
    from urbangng.faces.casestudy import run_case

    run_case(_case(tmp_path, "out.gpkg"))
    out = tmp_path / "out.gpkg"
    pyogrio.write_dataframe(pyogrio.read_dataframe(out, layer="density_nodes"), out, layer="density_nodes_keep")
    run_case(_case(tmp_path, "out.gpkg"), overwrite=True)
    assert {"density_nodes_keep", "density_nodes", "density_catchments"} <= set(_layers(out))


def test_a_study_goes_into_a_project_file_beside_the_planners_layers_and_never_over_them(tmp_path):
    from urbangng.faces.casestudy import run_case

    out = tmp_path / "project.gpkg"
    pyogrio.write_dataframe(_points(), out, layer="wells")
    run_case(_case(tmp_path, "project.gpkg"))  # no --overwrite needed: nothing of the study is there yet
    assert {"wells", "density_nodes"} <= set(_layers(out))
    for report in ("project.html", "project.resolved.toml"):
        (tmp_path / report).unlink()
    with pytest.raises(OutputExistsError, match="earlier run of this case study"):
        run_case(_case(tmp_path, "project.gpkg"))
    pyogrio.write_dataframe(_points(), out, layer="density_catchments_mine")
    pyogrio.write_dataframe(_points(), tmp_path / "other.gpkg", layer="density_catchments")
    with pytest.raises(OutputExistsError, match="density_catchments that urbangng did not write"):
        run_case(_case(tmp_path, "other.gpkg"), overwrite=True)
    assert _layers(tmp_path / "other.gpkg") == {"density_catchments": 5}


def test_a_report_that_cannot_be_replaced_is_found_before_any_work(tmp_path):
    from urbangng.faces.casestudy import run_case

    (tmp_path / "out.html").mkdir()
    start = time.perf_counter()
    with pytest.raises(OutputExistsError, match="out.html' is a folder"):
        run_case(_case(tmp_path, "out.gpkg"), overwrite=True)
    assert time.perf_counter() - start < 5 and not (tmp_path / "out.gpkg").exists()


def test_a_run_failing_at_the_last_rename_leaves_every_earlier_output(tmp_path, monkeypatch):
    from urbangng.faces.casestudy import run_case

    run_case(_case(tmp_path, "out.gpkg"))
    outputs = [tmp_path / n for n in ("out.gpkg", "out.html", "out.resolved.toml")]
    layers, texts = _layers(outputs[0]), [p.read_bytes() for p in outputs[1:]]
    real_replace = os.replace

    def fail_on_the_resolved_case(src, dst):
        if str(dst).endswith(".resolved.toml"):
            raise PermissionError(13, "Permission denied")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", fail_on_the_resolved_case)
    bigger = _case(tmp_path, "out.gpkg").read_text().replace("n_nodes = 5", "n_nodes = 7")
    (tmp_path / "case.toml").write_text(bigger)
    with pytest.raises(UrbanGNGError, match="could not write .*permission denied"):
        run_case(tmp_path / "case.toml", overwrite=True)
    assert _layers(outputs[0]) == layers and [p.read_bytes() for p in outputs[1:]] == texts
    assert _leftovers(tmp_path) == []


# 6, 7, 10: paths checked before any work, with one-line errors ---------------------------------------------


def _read_only_folder(tmp_path: Path) -> Path:
    if os.geteuid() == 0:  # root writes anywhere chmod forbids: take a folder of a read-only file system
        return Path("/sys")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    return folder


@pytest.mark.parametrize("where, message", [
    ("readonly", "cannot write in the output folder"),
    ("long-name", "bytes long, more than this file system allows"),
    ("no-room-for-the-journal", "more for the database's journal file beside it): at most 247"),
    ("long-path", "File name too long"),
    ("fifo", "is not a regular file"),
])
def test_bad_output_paths_fail_at_once_in_one_line(tmp_path, where, message):
    if where == "readonly":
        out = _read_only_folder(tmp_path) / "out.gpkg"
    elif where == "long-name":
        out = tmp_path / ("x" * 300 + ".gpkg")
    elif where == "no-room-for-the-journal":
        out = tmp_path / ("x" * 245 + ".gpkg")  # 250 bytes: SQLite could not create '<name>-journal' beside it
    elif where == "long-path":
        out = Path(str(tmp_path) + "/deep" * 900 + "/out.gpkg")
    else:
        out = tmp_path / "pipe.gpkg"
        os.mkfifo(out)
    start = time.perf_counter()
    run = _cli("density", TENERIFE, "-n", "5", "-o", str(out), timeout=120)
    assert run.returncode == 2, run.stderr
    assert run.stderr.count("\n") == 1 and message in run.stderr and "Traceback" not in run.stderr
    assert time.perf_counter() - start < 60  # before the work, not after it


def test_a_name_just_short_enough_is_written_with_its_short_temporary_name(tmp_path):
    out = tmp_path / ("x" * 242 + ".gpkg")  # 247 bytes, the most: the old '.<name>.<pid>.<hex>.tmp.gpkg' did not fit
    write_layers({"nodes": _points()}, out)
    write_layers({"edges": _points()}, out)
    assert {"nodes", "edges"} <= set(_layers(out)) and _leftovers(tmp_path) == []


# Parameters and input paths checked before any data is read --------------------------------------------------


@pytest.mark.parametrize("command, message", [
    (["wifi", "{bad}", "--radius", "0"], "radius_m must be"),
    (["density", "{bad}", "-n", "5", "--eps-winner", "2"], "eps_winner must be"),
    (["hotspots", "{bad}", "-n", "5", "--gi-permutations", "1000000000"], "gi_permutations"),
    (["simplify", "{bad}", "--kind", "roads", "-n", "5", "--densify", "0.000001"], "densify"),
    (["bikepaths", "{bad}", "-n", "5", "--max-link", "-1"], "max_link_m must be"),
    (["density", TENERIFE, "-n", "5", "--study-area", "{missing}"], "--study-area '"),
])
def test_every_parameter_and_input_path_is_checked_before_any_data_is_read(tmp_path, command, message):
    bad = tmp_path / "city.gpkg"
    bad.write_bytes(b"SQLite format 3\x00" + os.urandom(4096))  # reading it would fail: the check comes first
    args = [a.format(bad=bad, missing=tmp_path / "nowhere.gpkg") for a in command]
    run = _cli(*args, "-o", str(tmp_path / "out.gpkg"))
    assert run.returncode == 2 and run.stderr.count("\n") == 1, run.stderr
    assert message in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "out.gpkg").exists()


def test_a_case_file_is_checked_whole_before_any_analysis_runs(tmp_path):
    from urbangng.faces.casestudy import load_case

    text = CASE.format(output="out.gpkg", input=TENERIFE) + '\n[[analyses]]\ntype = "wifi"\ninput = "homes"\n' \
        'radius_m = 0\n'
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ParameterError, match=r"analyses\[2\] \(wifi\): radius_m must be"):
        load_case(path)


def test_missing_weights_are_reported_even_with_quiet(tmp_path):
    import schema_layers

    bd_topo = schema_layers.write_bd_topo(tmp_path).path  # NB_LOGTS on 25 of its 40 buildings
    run = _cli("density", str(bd_topo), "-n", "5", "--weight", "NB_LOGTS", "-q", "-o", str(tmp_path / "out.gpkg"))
    assert run.returncode == 0, run.stderr
    notices = [line for line in run.stderr.splitlines() if "missing" in line]
    assert len(notices) == 1 and "'NB_LOGTS'" in notices[0] and "count as 0" in notices[0]  # once, not twice


def test_a_fifo_as_input_is_refused_instead_of_read(tmp_path):
    fifo = tmp_path / "city.gpkg"
    os.mkfifo(fifo)
    run = _cli("density", str(fifo), "-n", "5", "-o", str(tmp_path / "out.gpkg"), timeout=120)
    assert run.returncode == 2 and "is not a regular file" in run.stderr and run.stderr.count("\n") == 1


# 9: signals -------------------------------------------------------------------------------------------------


#: A process that takes SIGTERM while scipy's KD-tree query waits for its worker threads.
DURING_A_QUERY = """
import os, signal, threading
import numpy as np
from scipy.spatial import cKDTree
from urbangng._support.signals import Terminated, query_on_every_core, signals_as_exceptions

rng = np.random.default_rng(0)
tree, points = cKDTree(rng.random((2000, 2))), rng.random((4_000_000, 2))
try:
    with signals_as_exceptions():
        threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGTERM)).start()
        query_on_every_core(tree, points)  # about a second, on threads of scipy's
except Terminated:  # raised once the query has returned: none of its threads is left running
    print(sum("_thread_func" in t.name for t in threading.enumerate()), "query threads left")
"""


def test_a_signal_during_a_threaded_query_lands_after_it():
    # scipy waits for its query threads in Python code: a signal raised there would free the buffers they write.
    run = subprocess.run([sys.executable, "-c", DURING_A_QUERY], capture_output=True, text=True, timeout=120,
                         preexec_fn=lambda: signal.signal(signal.SIGTERM, signal.SIG_DFL))
    assert run.returncode == 0 and run.stdout.strip() == "0 query threads left", (run.returncode, run.stderr)


#: A process that takes a signal inside numba's compiler: code whose module is numba's, as the compiler's is.
INSIDE_THE_COMPILER = """
import os, signal, time
from urbangng._support.signals import Terminated, signals_as_exceptions

compiler = {"__name__": "numba.core.compiler_machinery", "os": os, "signal": signal, "time": time}
exec(
    "def compile():\\n"
    "    os.kill(os.getpid(), signal.SIGNAL)\\n"
    "    end = time.monotonic() + 0.5\\n"
    "    while time.monotonic() < end:\\n"  # Python code, where a handler would run and raise
    "        pass\\n"
    "    return 'compiled'\\n", compiler)
done, arrived = [], []
try:
    with signals_as_exceptions(arrived):
        done.append(compiler["compile"]())  # not cut through: the module it was building is whole
        end = time.monotonic() + 10
        while time.monotonic() < end:  # outside the compiler: here the signal lands
            pass
        done.append("no signal")
except (Terminated, KeyboardInterrupt) as exc:
    print(done, arrived, type(exc).__name__)
"""


@pytest.mark.parametrize(("signum", "raised"), [("SIGTERM", "Terminated"), ("SIGINT", "KeyboardInterrupt")])
def test_a_signal_inside_numbas_compiler_lands_once_the_compiler_returns(signum, raised):
    number = int(getattr(signal, signum))
    default = signal.default_int_handler if signum == "SIGINT" else signal.SIG_DFL
    run = subprocess.run([sys.executable, "-c", INSIDE_THE_COMPILER.replace("SIGNAL", signum)], capture_output=True,
                         text=True, timeout=60, preexec_fn=lambda: signal.signal(number, default))
    assert run.stdout.strip() == f"['compiled'] [{number}] {raised}", run.stderr


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_a_signal_during_a_run_leaves_nothing_half_written(tmp_path, signum):
    out = tmp_path / "out.gpkg"
    write_layers({"my_sketch": _points()}, out)
    rng = random.Random(signum)
    outcomes = set()
    for _ in range(3):
        # The child starts with the signal's default disposition: under nohup SIGHUP is ignored, and
        # urbangng rightly keeps a signal its caller ignores, so the run would never be interrupted.
        # PYTHONFAULTHANDLER: a crash prints where it was (one was a signal raised while scipy's query threads
        # ran: test_a_signal_during_a_threaded_query_lands_after_it).
        proc = subprocess.Popen([sys.executable, "-m", "urbangng.faces.cli", "density", TENERIFE, "-n", "8", "-o",
                                 str(out), "--overwrite"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, preexec_fn=lambda: signal.signal(signum, signal.SIG_DFL),
                                env={**os.environ, "PYTHONFAULTHANDLER": "1"})
        proc.stderr.readline()  # its first notice: the input is read, the work under way
        time.sleep(rng.uniform(0, 0.8))  # somewhere in meshing, training or writing (about a second)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)
        outcomes.add(proc.returncode)
        # -signum: the signal came after the run was done, as the interpreter shut down (nothing to clean).
        assert proc.returncode in (0, 128 + signum, -signum), err
        if proc.returncode:
            assert err.strip().splitlines()[-1].startswith("urbangng: ") and "Traceback" not in err
        layers = _layers(out)
        assert layers["my_sketch"] == 5 and _integrity(out) == "ok"
        assert ("density_nodes" in layers) == ("density_catchments" in layers)
        assert _leftovers(tmp_path) == []
    assert outcomes - {0, -signum}, "no run was interrupted: the signal test tested nothing"


def _hold_exclusive_lock(path: Path) -> sqlite3.Connection:
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    return holder


@pytest.mark.slow
def test_ctrl_c_and_sigterm_are_acted_on_at_once_while_waiting_for_a_lock(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    holder = _hold_exclusive_lock(out)
    script = (f"import geopandas as gpd, shapely\nfrom urbangng import write_layers\n"
              f"g = gpd.GeoDataFrame(geometry=[shapely.Point(1, 1)], crs=32633)\nprint('ready', flush=True)\n"
              f"write_layers({{'nodes': g}}, {str(out)!r}, lock_timeout=120)\n")
    for signum, status in ((signal.SIGINT, (1, -signal.SIGINT)), (signal.SIGTERM, (128 + signal.SIGTERM,))):
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        proc.stdout.readline()
        time.sleep(1.5)  # it is waiting for the lock now
        start = time.perf_counter()
        proc.send_signal(signum)
        proc.communicate(timeout=60)
        assert time.perf_counter() - start < 5 and proc.returncode in status
        assert _leftovers(tmp_path) == []  # the API cleans up on SIGTERM too, not only the CLI
    holder.execute("ROLLBACK")
    holder.close()
    assert "nodes" not in _layers(out)


def test_reports_are_never_renamed_while_the_layers_wait_for_a_lock(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    report = tmp_path / "report.html"
    report.write_text("old report")
    holder = sqlite3.connect(out, isolation_level=None)
    holder.execute("BEGIN")
    holder.execute("SELECT count(*) FROM parks").fetchone()  # a reader in rollback-journal mode
    with pytest.raises(OutputBusyError):
        write_layers({"nodes": _points()}, out, lock_timeout=0.5, sidecars={report: "new report"})
    holder.execute("ROLLBACK")
    holder.close()
    assert report.read_text() == "old report" and _leftovers(tmp_path) == []
    write_layers({"nodes": _points()}, out, sidecars={report: "new report"})
    assert report.read_text() == "new report" and "nodes" in _layers(out)


# 15: messages that named internals --------------------------------------------------------------------------


def test_a_full_disk_gives_one_clear_line_and_keeps_the_file(tmp_path):
    out = tmp_path / "out.gpkg"
    write_layers({"my_sketch": _points()}, out)
    size = out.stat().st_size
    script = f"""
import resource, signal, sys
import geopandas as gpd, numpy as np, shapely
from urbangng import UrbanGNGError, write_layers
xy = np.random.default_rng(0).uniform(0, 1e4, (50000, 2))
big = gpd.GeoDataFrame({{"v": np.arange(50000)}}, geometry=shapely.points(xy), crs=32633)
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG, like a full disk
resource.setrlimit(resource.RLIMIT_FSIZE, ({size} + 20000, {size} + 20000))
try:
    write_layers({{"big": big}}, {str(out)!r})
except UrbanGNGError as exc:
    print(exc)
    sys.exit(2)
"""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2, run.stderr
    assert "could not write" in run.stdout and "gpkg_contents" not in run.stdout
    assert "the file grew past the size this process may write" in run.stdout and "nothing was changed" in run.stdout
    assert run.stdout.count("\n") == 1
    assert set(_layers(out)) == {"my_sketch", "layer_styles"} and _integrity(out) == "ok"
    assert _leftovers(tmp_path) == []


def test_a_layer_styles_table_of_another_schema_is_left_alone(tmp_path):
    out = tmp_path / "project.gpkg"
    write_layers({"parks": _points()}, out)
    conn = sqlite3.connect(out)
    conn.execute("DROP TABLE layer_styles")
    conn.execute("DELETE FROM gpkg_contents WHERE table_name = 'layer_styles'")
    conn.execute("CREATE TABLE layer_styles (name TEXT, body TEXT)")  # not QGIS's: no f_table_name
    conn.execute("INSERT INTO layer_styles VALUES ('mine', 'kept')")
    conn.commit()
    conn.close()
    write_layers({"nodes": _points()}, out)  # once: KeyError 'f_table_name'
    conn = sqlite3.connect(out)
    assert conn.execute("SELECT * FROM layer_styles").fetchall() == [("mine", "kept")]
    conn.close()
    assert _layers(out)["nodes"] == 5


def test_a_geojson_name_with_the_geopackage_format_is_one_line(tmp_path):
    run = _cli("density", TENERIFE, "-n", "5", "-o", str(tmp_path / "x.geojson"), "--format", "gpkg")
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "named like a GeoJSON file but the format asked is GPKG" in run.stderr
    assert list(tmp_path.iterdir()) == []


# 16: same seed, same bytes ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_geojson_outputs_of_the_same_seed_are_byte_identical(tmp_path):
    runs = []
    for name in ("one", "two"):
        folder = tmp_path / name
        folder.mkdir()
        run = _cli("density", TENERIFE, "-n", "5", "--seed", "3", "-o", str(folder / "out.geojson"))
        assert run.returncode == 0, run.stderr
        runs.append({p.name: p.read_bytes() for p in sorted(folder.iterdir())})
    assert runs[0] == runs[1]
    assert b'"name": "out_density_nodes"' in runs[0]["out_density_nodes.geojson"]
