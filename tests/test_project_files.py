"""A planner's project files: shared GeoPackages, batches beside their inputs, any GDAL's files, any file name.

Each test reproduces a fault a new user met: two studies run at once into one GeoPackage, a batch whose case
writes another's input, a GeoPackage with the OGC CRS WKT extension, a case file named like its report, a batch
summary asked into a planner's GeoPackage, a glob that met its own outputs, names that are not UTF-8, and the
one-line messages of the full disk, the reference layers and the cluster settings.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
import warnings
from pathlib import Path

import geopandas as gpd
import numpy as np
import pyogrio
import pytest
import shapely
from conftest import UTM33N, batch_case_file

from urbangng import OutputExistsError, ParameterError, UrbanGNGError, datasets, write_layers
from urbangng.faces.batch import load_batch, run_batch
from urbangng.faces.casefile import HASH_PREFIX, case_hash, load_cases, written_by
from urbangng.faces.casestudy import run_case
from urbangng.faces.cli import main

BUBENEC = datasets.get_path("bubenec")
TENERIFE = str(datasets.get_path("catastro-tenerife"))

STUDY = """
[study]
name = "{name}"
output = "{output}"
seed = 0

[inputs.homes]
path = "{input}"
layer = "buildings"
kind = "buildings"

[[analyses]]
type = "{analysis}"
input = "homes"
{parameters}
"""


def study(folder: Path, file: str, *, name: str = "study", output: str = "out.gpkg", analysis: str = "density",
          source: Path = BUBENEC, extra: str = "") -> Path:
    path = folder / file
    parameters = "n_nodes = 6" if analysis == "density" else ""
    path.write_text(STUDY.format(name=name, output=output, input=source, analysis=analysis,
                                 parameters=parameters) + extra, encoding="utf-8")
    return path


def layers(path: Path) -> dict[str, int]:
    with sqlite3.connect(path) as conn:
        return {name: conn.execute(f'SELECT count(*) FROM "{name}"').fetchone()[0]
                for (name,) in conn.execute("SELECT table_name FROM gpkg_contents")}


def owners(path: Path) -> dict[str, str]:
    from urbangng.output import geopackage

    return {k: v for k, v in geopackage.inventory(path).owners.items() if v is not None}


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def cli(*args: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "urbangng.faces.cli", *args], capture_output=True, text=True,
                          timeout=600, env={**os.environ, **(env or {})}, cwd=cwd)


def points(n: int = 5, crs=UTM33N) -> gpd.GeoDataFrame:
    """``n`` points in Prague, in ``crs``."""
    xy = np.random.default_rng(0).uniform(0, 1000, (n, 2)) + (458_000, 5_551_000)
    return gpd.GeoDataFrame({"v": np.arange(n)}, geometry=shapely.points(xy), crs=UTM33N).to_crs(crs)


# 1. two studies into one GeoPackage -------------------------------------------------------------------------


def test_a_study_whose_output_another_study_took_meanwhile_changes_nothing(tmp_path, monkeypatch):
    """Study B checked its targets before study A wrote them: under the lock, B finds A's report and stops."""
    import urbangng.faces.report

    a = study(tmp_path, "a.toml", name="A", analysis="density")
    b = study(tmp_path, "b.toml", name="B", analysis="mesh")
    real = urbangng.faces.report.report_html

    def a_finishes_first(run):
        if run.case.name == "B":
            run_case(a)  # A's whole run lands while B is at work
        return real(run)

    monkeypatch.setattr(urbangng.faces.report, "report_html", a_finishes_first)
    with pytest.raises(OutputExistsError, match="report of another study"):
        run_case(b)
    monkeypatch.setattr(urbangng.faces.report, "report_html", real)
    out = tmp_path / "out.gpkg"
    assert set(owners(out).values()) == {str(a.resolve())}  # none of B's layers went in
    assert "mesh_edges" not in layers(out)
    for sidecar in (out.with_suffix(".html"), out.with_suffix(".resolved.toml")):
        assert written_by(sidecar) == str(a.resolve())
    assert f"{HASH_PREFIX}{case_hash(load_cases(a)[0])}" in out.with_suffix(".resolved.toml").read_text()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_another_studys_report_is_never_replaced_even_with_overwrite(tmp_path):
    a = study(tmp_path, "a.toml", name="A")
    b = study(tmp_path, "b.toml", name="B", analysis="mesh")
    run_case(a)
    before = snapshot(tmp_path)
    for overwrite in (False, True):
        with pytest.raises(OutputExistsError, match=r"out.html' is the report of another study .*a.toml"):
            run_case(b, overwrite=overwrite)
    assert snapshot(tmp_path) == before


@pytest.mark.slow
def test_two_studies_run_at_once_into_one_geopackage_leave_one_whole_study(tmp_path):
    a = study(tmp_path, "a.toml", name="A", analysis="density")
    b = study(tmp_path, "b.toml", name="B", analysis="mesh")
    runs = [subprocess.Popen([sys.executable, "-m", "urbangng.faces.cli", "run", "-q", str(c)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True) for c in (a, b)]
    done = [(p.wait(timeout=600), *p.communicate()) for p in runs]
    codes = sorted(code for code, _, _ in done)
    assert codes == [0, 2], done
    winner, loser = (a, b) if done[0][0] == 0 else (b, a)
    assert len(done[[a, b].index(loser)][2].strip().splitlines()) == 1
    out = tmp_path / "out.gpkg"
    assert set(owners(out).values()) == {str(winner.resolve())}
    for sidecar in (out.with_suffix(".html"), out.with_suffix(".resolved.toml")):
        assert written_by(sidecar) == str(winner.resolve())
    assert f"{HASH_PREFIX}{case_hash(load_cases(winner)[0])}" in out.with_suffix(".resolved.toml").read_text()


# 4. the case file and its own report --------------------------------------------------------------------------


@pytest.mark.parametrize("overwrite", [False, True])
def test_a_case_file_named_like_its_report_is_refused_before_any_work(tmp_path, overwrite):
    case = study(tmp_path, "out.html", output="out.gpkg")
    text = case.read_text()
    with pytest.raises(ParameterError, match="is the case file itself"):
        run_case(case, overwrite=overwrite)
    assert case.read_text() == text and not (tmp_path / "out.gpkg").exists()
    resolved = study(tmp_path, "out.resolved.toml", output="out.gpkg")
    with pytest.raises(ParameterError, match="is the case file itself"):
        run_case(resolved, overwrite=overwrite)


# 3. GeoPackages with the OGC CRS WKT extension, from any GDAL --------------------------------------------------


def _srs_rows(path: Path) -> dict[int, dict]:
    with sqlite3.connect(path) as conn:
        conn.row_factory = sqlite3.Row
        return {r["srs_id"]: dict(r) for r in conn.execute("SELECT * FROM gpkg_spatial_ref_sys")}


def _assert_new_crs_written(path: Path) -> None:
    before = {k: v for k, v in _srs_rows(path).items()}
    wkt = "definition_12_063" in next(iter(before.values()))
    write_layers({"nodes": points(crs="EPSG:25833")}, path)
    rows = _srs_rows(path)
    assert pyogrio.read_info(path, layer="nodes")["crs"] == "EPSG:25833"
    assert {k: v for k, v in rows.items() if k in before} == before  # the file's own rows as they were
    new = [r for k, r in rows.items() if k not in before]
    assert len(new) == 1 and new[0]["organization_coordsys_id"] == 25833
    if wkt:
        assert new[0]["definition_12_063"].startswith("PROJCRS[\"ETRS89 / UTM zone 33N\"")
    assert "wells" in layers(path)


@pytest.mark.parametrize("version", ["1.2", "1.3", "1.4"])
@pytest.mark.parametrize("extension", ["YES", "NO"])
def test_a_layer_in_a_new_crs_goes_into_a_geopackage_of_the_current_gdal(tmp_path, version, extension):
    path = tmp_path / "project.gpkg"
    pyogrio.write_dataframe(points(crs=4326), path, layer="wells",
                            dataset_options={"VERSION": version, "CRS_WKT_EXTENSION": extension})
    _assert_new_crs_written(path)


def test_the_bundled_bubenec_sample_takes_a_study_of_itself(tmp_path):
    project = Path(shutil.copy(BUBENEC, tmp_path / "p.gpkg"))
    assert main(["density", str(project), "--layer", "buildings", "-n", "8", "--seed", "0", "-o", str(project),
                 "-q"]) == 0
    assert {"buildings", "density_nodes"} <= set(layers(project))
    assert all(r.get("definition_12_063") for r in _srs_rows(project).values())


@pytest.mark.parametrize("version", ["1.2", "1.4"])
def test_a_crs_only_wkt2_describes_adds_the_extension_to_a_geopackage_without_it(tmp_path, version):
    """S-JTSK/05 / Modified Krovak East North (EPSG:5516), Czech cadastre's grid, has no WKT1."""
    from pyproj import CRS

    path = tmp_path / "project.gpkg"
    pyogrio.write_dataframe(points(crs=4326), path, layer="wells",
                            dataset_options={"VERSION": version, "CRS_WKT_EXTENSION": "NO"})
    krovak = points(crs=4326).to_crs(5516)
    write_layers({"nodes": krovak}, path)
    assert CRS(pyogrio.read_info(path, layer="nodes")["crs"]).equals(CRS(5516))
    assert CRS(pyogrio.read_info(path, layer="wells")["crs"]).equals(CRS(4326))
    with sqlite3.connect(path) as conn:
        extensions = {r[0] for r in conn.execute("SELECT extension_name FROM gpkg_extensions WHERE table_name = "
                                                 "'gpkg_spatial_ref_sys'")}
        undefined = conn.execute("SELECT count(*) FROM gpkg_spatial_ref_sys WHERE definition_12_063 IS NULL").fetchone()
    assert extensions == {"gpkg_crs_wkt_1_1" if version == "1.4" else "gpkg_crs_wkt"} and undefined == (0,)
    assert pyogrio.read_dataframe(path, layer="nodes").geometry.geom_equals_exact(krovak.geometry, 1e-6).all()


# 2, 5, 6, 8h. batches ---------------------------------------------------------------------------------------

def batch(folder: Path, sources: str, output: str = "res.gpkg", towns=("north", "south")) -> Path:
    (folder / "towns").mkdir(exist_ok=True)
    for town in towns:
        shutil.copy(BUBENEC, folder / "towns" / f"{town}.gpkg")
    path = folder / "towns.toml"
    path.write_text(batch_case_file(output, "towns/north.gpkg", sources), encoding="utf-8")
    return path


def test_a_batch_case_may_not_write_another_cases_input(tmp_path):
    shutil.copy(BUBENEC, tmp_path / "res_north.gpkg")
    path = batch(tmp_path, 'paths = ["towns/north.gpkg", "res_north.gpkg"]')
    before = snapshot(tmp_path)
    with pytest.raises(ParameterError, match=r"case 'Towns \(north\)' writes .*res_north.gpkg', which case "
                                             r"'Towns \(res_north\)' reads"):
        load_batch([path])
    assert main(["batch", str(path), "--summary", str(tmp_path / "b.gpkg")]) == 2
    assert snapshot(tmp_path) == before


def test_a_batch_case_may_not_write_a_hard_link_of_another_cases_input(tmp_path):
    path = batch(tmp_path, 'paths = ["towns/north.gpkg", "towns/south.gpkg"]', output="towns/res.gpkg")
    os.link(tmp_path / "towns" / "north.gpkg", tmp_path / "towns" / "res_south.gpkg")
    with pytest.raises(ParameterError, match="which case 'Towns \\(north\\)' reads"):
        load_batch([path])


def test_a_batch_summary_goes_into_a_planners_geopackage_only_with_overwrite(tmp_path):
    path = batch(tmp_path, 'paths = ["towns/north.gpkg"]')
    mine = tmp_path / "mine.gpkg"
    write_layers({"wells": points()}, mine)
    before = snapshot(tmp_path)
    with pytest.raises(OutputExistsError, match="mine.gpkg' exists already and no batch wrote it"):
        run_batch([path], summary=mine, workers=1)
    assert snapshot(tmp_path) == before
    (tmp_path / "notes.html").write_text("my notes", encoding="utf-8")
    with pytest.raises(OutputExistsError, match="notes.html' exists already and no batch wrote it"):
        run_batch([path], summary=tmp_path / "notes.gpkg", workers=1)
    assert (tmp_path / "notes.html").read_text(encoding="utf-8") == "my notes"
    assert not (tmp_path / "notes.gpkg").exists()


@pytest.mark.slow
def test_a_batch_globs_rerun_leaves_out_its_own_files_and_reads_inputs_named_like_outputs(tmp_path, capsys):
    path = batch(tmp_path, 'glob = "*.gpkg"', towns=())
    for name in ("north", "res_2020"):  # res_2020 is a planner's input, named like an output of res.gpkg
        shutil.copy(BUBENEC, tmp_path / f"{name}.gpkg")
    summary = tmp_path / "batch.gpkg"
    assert main(["batch", str(path), "--summary", str(summary), "--workers", "1", "-q"]) == 0
    assert {p.name for p in tmp_path.glob("res_*.gpkg")} == {"res_north.gpkg", "res_2020.gpkg",
                                                               "res_res_2020.gpkg"}
    capsys.readouterr()
    assert main(["batch", str(path), "--summary", str(summary), "--workers", "1"]) == 0  # every case unchanged
    out, err = capsys.readouterr()
    assert "batch:       2 cases" in out and out.count("] unchanged") == 2
    assert "left out 3 files this batch writes: batch.gpkg, res_north.gpkg, res_res_2020.gpkg" in err
    assert list(pyogrio.read_dataframe(summary, layer="cases").name) == ["Towns (north)", "Towns (res_2020)"]


def test_a_glob_reads_a_planners_file_named_like_an_output_and_refuses_the_clash(tmp_path):
    path = batch(tmp_path, 'glob = "*.gpkg"', towns=())
    for name in ("north", "res_north"):  # res_north.gpkg: no batch wrote it, so it is an input
        shutil.copy(BUBENEC, tmp_path / f"{name}.gpkg")
    with pytest.raises(ParameterError, match="which case 'Towns \\(res_north\\)' reads"):
        load_batch([path])


@pytest.mark.slow
def test_a_failed_batch_case_is_named_with_its_case_file(tmp_path, capsys, monkeypatch):
    for folder in ("a", "b"):  # two case files, one study name
        (tmp_path / folder).mkdir()
        shutil.copy(BUBENEC, tmp_path / folder / "homes.gpkg")
        study(tmp_path / folder, "case.toml", name="Same", source=tmp_path / folder / "homes.gpkg")
    (tmp_path / "b" / "homes.gpkg").write_bytes(b"not a GeoPackage")
    monkeypatch.chdir(tmp_path)
    assert main(["batch", "a/case.toml", "b/case.toml", "--workers", "1", "-q"]) == 1
    out, err = capsys.readouterr()
    assert "failed    Same [b/case.toml]" in out
    assert err.strip().splitlines()[-1] == "urbangng: error: 1 of 2 cases failed: Same [b/case.toml]"


# 7. file names ----------------------------------------------------------------------------------------------

LATIN1 = os.fsdecode(b"caf\xe9")  # a name from an old Windows share: not UTF-8


@pytest.mark.parametrize("name", [f"{LATIN1}.gpkg", "two\nlines.gpkg", "tab\there.gpkg", "cr\r.gpkg"])
def test_a_name_urbangng_cannot_carry_is_refused_in_one_line_before_any_work(tmp_path, name):
    try:
        odd = Path(shutil.copy(BUBENEC, tmp_path / name))
    except (OSError, UnicodeEncodeError):
        pytest.skip("this file system does not take such a name")
    good = Path(shutil.copy(BUBENEC, tmp_path / "good.gpkg"))
    before = snapshot(tmp_path)
    for args in ([str(odd), "-o", str(tmp_path / "out.gpkg")], [str(good), "-o", str(tmp_path / name)],
                 [str(good), "-o", str(tmp_path / name).replace(".gpkg", ".geojson")]):
        run = cli("density", *args, "--layer", "buildings", "-n", "5")
        assert run.returncode == 2, run.stderr
        lines = run.stderr.strip().splitlines()
        assert len(lines) == 1 and ("not valid UTF-8" in lines[0] or "control character" in lines[0]), lines
        assert "Traceback" not in run.stderr
    assert snapshot(tmp_path) == before


def test_a_batch_glob_meeting_a_name_that_is_not_utf8_is_one_line(tmp_path):
    path = batch(tmp_path, 'glob = "towns/*.gpkg"')
    try:
        shutil.copy(BUBENEC, tmp_path / "towns" / f"{LATIN1}.gpkg")
    except (OSError, UnicodeEncodeError):
        pytest.skip("this file system does not take such a name")
    with pytest.raises(UrbanGNGError, match="not valid UTF-8"):
        load_batch([path])
    run = cli("batch", str(path), "--summary", str(tmp_path / "b.gpkg"))
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr


def test_the_content_hash_reads_any_file_name_inside_a_folder_input(tmp_path):
    from urbangng.faces.casefile import CaseStudy

    gdb = tmp_path / "parcels.gdb"
    gdb.mkdir()
    try:
        (gdb / f"{LATIN1}.gdbtable").write_bytes(b"1")
    except (OSError, UnicodeEncodeError):
        pytest.skip("this file system does not take such a name")
    case = CaseStudy(tmp_path / "c.toml", "c", tmp_path / "c.gpkg", 0, {"p": {"path": str(gdb)}}, [])
    assert len(case_hash(case)) == 64


@pytest.mark.parametrize("encoding", ["utf-8:strict", "ascii:strict"])
def test_a_run_printing_a_name_the_terminal_cannot_show_ends_well(tmp_path, encoding):
    source = Path(shutil.copy(BUBENEC, tmp_path / "Bubeneč.gpkg"))
    run = cli("density", str(source), "--layer", "buildings", "-n", "5", "-o", str(tmp_path / "Bubeneč_out.gpkg"),
              env={"PYTHONIOENCODING": encoding})
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr and (tmp_path / "Bubeneč_out.gpkg").is_file()


# 8. messages and checks -------------------------------------------------------------------------------------

FILL_THE_DISK = """
import resource, signal, sys
import geopandas as gpd, numpy as np, shapely
from urbangng import UrbanGNGError, write_layers
xy = np.random.default_rng(0).uniform(0, 1e4, ({n}, 2)) + (450000, 5550000)
big = gpd.GeoDataFrame({{"v": np.arange({n})}}, geometry=shapely.points(xy), crs={crs})
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG, as on a full disk
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
try:
    write_layers({{"big": big}}, {out!r})
except UrbanGNGError as exc:
    print(exc)
    sys.exit(2)
"""


@pytest.mark.parametrize("extra", [0, 4_096, 20_000, 200_000, 2_000_000])
@pytest.mark.parametrize("crs", [32633, 25833])  # the file's own CRS, and one that adds a row
def test_a_full_disk_at_any_moment_is_said_so_and_changes_nothing(tmp_path, extra, crs):
    out = tmp_path / "out.gpkg"
    write_layers({"wells": points(crs=32633)}, out)
    before = out.read_bytes()
    script = FILL_THE_DISK.format(n=50_000, crs=crs, limit=len(before) + extra, out=str(out))
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2, run.stderr
    assert run.stdout.count("\n") == 1, run.stdout
    assert "the file grew past the size this process may write" in run.stdout and "nothing was changed" in run.stdout
    assert out.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.gpkg"]


def test_a_full_disk_on_a_new_geopackage_leaves_no_file(tmp_path):
    out = tmp_path / "new.gpkg"
    script = FILL_THE_DISK.format(n=50_000, crs=32633, limit=300_000, out=str(out))
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2 and "nothing was changed" in run.stdout, run.stdout + run.stderr
    assert list(tmp_path.iterdir()) == []


def _no_crs_area(tmp_path: Path, name: str = "area.shp") -> Path:
    homes = pyogrio.read_dataframe(BUBENEC, layer="buildings")
    area = gpd.GeoDataFrame(geometry=[shapely.box(*homes.total_bounds).buffer(-100)])  # no CRS: no .prj
    path = tmp_path / name
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "'crs' was not provided", UserWarning)  # no CRS: the point
        pyogrio.write_dataframe(area, path)
    return path, homes.crs


def test_a_reference_layer_without_a_crs_is_told_its_own_flag_and_takes_it(tmp_path, capsys):
    area, crs = _no_crs_area(tmp_path)
    args = ["density", str(BUBENEC), "--layer", "buildings", "-n", "5", "--study-area", str(area)]
    assert main([*args, "-o", str(tmp_path / "a.gpkg")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"urbangng: error: --study-area {str(area)!r}: ") and "--study-area-assume-crs" in err
    assert "--assume-crs " not in err.replace("--study-area-assume-crs", "")
    assert main([*args, "--study-area-assume-crs", crs.to_string(), "-o", str(tmp_path / "b.gpkg"), "-q"]) == 0


def test_a_multi_layer_reference_file_is_told_its_own_layer_flag(tmp_path, capsys):
    two = tmp_path / "two.gpkg"
    for name in ("rails", "rivers"):
        pyogrio.write_dataframe(pyogrio.read_dataframe(BUBENEC, layer="buildings").head(3), two, layer=name)
    assert main(["mesh", str(BUBENEC), "--layer", "buildings", "--barriers", str(two), "-o",
                 str(tmp_path / "m.gpkg")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith(f"urbangng: error: --barriers {str(two)!r}: ") and "has 2 vector layers" in err
    assert "--barriers-layer" in err and "--layer " not in err.replace("--barriers-layer", "")


def test_a_case_files_reference_input_without_a_crs_is_told_its_case_file_keys(tmp_path):
    area, _ = _no_crs_area(tmp_path)
    case = study(tmp_path, "case.toml", extra=f'\n[inputs.area]\npath = "{area}"\nkind = "area"\n')
    case.write_text(case.read_text().replace("n_nodes = 6", 'n_nodes = 6\nstudy_area = "area"'), encoding="utf-8")
    with pytest.raises(UrbanGNGError, match=r"input 'area': .*assume_crs in \[inputs.area\]"):
        run_case(case)


@pytest.mark.parametrize("flags", [["--workers", "2"], ["--scheduler", "tcp://127.0.0.1:9"]])
def test_cluster_settings_without_tiles_are_refused_not_ignored(tmp_path, capsys, flags):
    assert main(["density", str(BUBENEC), "--layer", "buildings", "-n", "5", *flags, "-o",
                 str(tmp_path / "o.gpkg")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "applies to a tiled run only" in err[0]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", ["abc", "0", "-3", "nan", "1e9"])
def test_a_bad_connect_timeout_is_one_line(tmp_path, value):
    case = study(tmp_path, "case.toml")
    run = cli("batch", str(case), "--scheduler", "tcp://127.0.0.1:9", "--summary", str(tmp_path / "s.gpkg"),
              env={"URBANGNG_CONNECT_TIMEOUT": value})
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().splitlines() == [f"urbangng: error: URBANGNG_CONNECT_TIMEOUT must be a number of "
                                               f"seconds from 0 to 3,600, got {value!r}"]


def test_a_planners_own_layer_named_like_urbangngs_record_is_kept(tmp_path):
    out = tmp_path / "project.gpkg"
    pyogrio.write_dataframe(points(), out, layer="urbangng_layers")
    before = pyogrio.read_dataframe(out, layer="urbangng_layers")
    case = study(tmp_path, "case.toml", output="project.gpkg")
    run_case(case)
    run_case(case, overwrite=True)  # its layers recognised as its own: replaced, not refused
    after = pyogrio.read_dataframe(out, layer="urbangng_layers")
    assert after.equals(before)
    assert set(owners(out)) >= {"density_nodes", "density_catchments"}
    with sqlite3.connect(out) as conn:
        assert conn.execute("SELECT count(*) FROM urbangng_written_layers").fetchone()[0] >= 2


def test_a_licence_spelled_the_american_way_is_taken(tmp_path):
    case = study(tmp_path, "case.toml")
    case.write_text(case.read_text().replace('kind = "buildings"', 'kind = "buildings"\nlicense = "CC BY 4.0"'),
                    encoding="utf-8")
    run = run_case(case)
    assert "CC BY 4.0" in Path(run.paths[1]).read_text(encoding="utf-8")
    case.write_text(case.read_text().replace("license =", "licnse ="), encoding="utf-8")
    with pytest.raises(ParameterError, match="path, dataset, source, licence"):
        load_cases(case)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # the test's own NaN polygon
def test_nan_vertices_are_no_raw_warning_even_with_quiet(tmp_path):
    homes = pyogrio.read_dataframe(BUBENEC, layer="buildings")
    broken = homes.geometry.iloc[0]
    ring = np.asarray(broken.geoms[0].exterior.coords if hasattr(broken, "geoms") else broken.exterior.coords)
    ring[1] = np.nan
    homes.loc[homes.index[0], "geometry"] = shapely.Polygon(ring)
    source = tmp_path / "homes.gpkg"
    pyogrio.write_dataframe(homes, source, layer="buildings")
    run = cli("density", str(source), "-n", "5", "-q", "-o", str(tmp_path / "o.gpkg"))
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    loud = cli("density", str(source), "-n", "5", "-o", str(tmp_path / "p.gpkg"))
    assert "RuntimeWarning" not in loud.stderr and "skipped 1 features with NaN or infinite coordinates" in loud.stderr


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_a_geodataframe_with_nan_vertices_loses_only_those_features(tmp_path):
    from urbangng import load_buildings

    homes = pyogrio.read_dataframe(BUBENEC, layer="buildings")
    homes.loc[homes.index[0], "geometry"] = shapely.Polygon([(0, 0), (np.nan, 1), (1, 1), (0, 0)])
    assert len(load_buildings(homes)) == len(load_buildings(homes.iloc[1:]))


@pytest.mark.parametrize(("analysis", "name"), [("simplify", "lloyd_iter"), ("hotspots", "gi_permutations"),
                                                ("hotspots", "stability")])
def test_the_registry_gives_the_upper_limits_the_run_enforces(analysis, name):
    from urbangng.analyses.registry import ANALYSES

    parameter = {p.name: p for p in ANALYSES[analysis].parameters}[name]
    count = {"simplify": {"n_nodes": 10}, "hotspots": {"n_points": 3}}[analysis]
    kind = ANALYSES[analysis].kinds[0]
    assert parameter.high is not None
    ANALYSES[analysis].check_parameters({**count, name: parameter.high}, kind=kind, random_state=0)
    with pytest.raises(ParameterError, match=f"^{name} must .*{parameter.high:,}"):
        ANALYSES[analysis].check_parameters({**count, name: parameter.high + 1}, kind=kind, random_state=0)


DASK_COMPLAINS = """
import logging, sys
import distributed  # its logging configuration gives it a handler of its own on stderr
import urbangng.faces.cli
import urbangng.faces.commands

def a_worker_complains(args):
    logging.getLogger("distributed.worker").error("a worker's own ERROR line")
    return 0

urbangng.faces.commands.datasets_command = a_worker_complains
sys.exit(urbangng.faces.cli.main(["datasets", *sys.argv[1:]]))
"""


@pytest.mark.parametrize("flags", [["-q"], [], ["-v"]])
def test_dasks_own_log_lines_reach_the_terminal_only_with_verbose(flags):
    run = subprocess.run([sys.executable, "-c", DASK_COMPLAINS, *flags], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert ("a worker's own ERROR line" in run.stderr) == (flags == ["-v"])
