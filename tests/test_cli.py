"""The command line end to end on the bundled sample, and every bad input it can meet."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import geopandas as gpd
import numpy as np
import pyogrio
import pytest
import shapely
from conftest import spatial_layers

from urbangng import datasets, load_buildings
from urbangng.faces.cli import main


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "urbangng.faces.cli", *args], capture_output=True, text=True)


def test_version():
    proc = run("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip().startswith("urbangng ")


def test_simplify_bundled_parcels_end_to_end(bubenec_path, tmp_path, capsys):
    out = tmp_path / "bubenec.gpkg"
    rc = main(["simplify", str(bubenec_path), "--layer", "plots", "-n", "120", "-o", str(out), "--seed", "1",
               "--max-edge", "60"])
    assert rc == 0
    summary = capsys.readouterr().out
    assert "120 nodes" in summary and "EPSG:32633" in summary and str(out) in summary
    # The planning output's defaults: the polished nodes, meshed inside the simplified outline.
    assert "constrained reconstruction" in summary and "5 Lloyd iterations" in summary
    layers = spatial_layers(out)
    assert set(layers) == {"nodes", "edges", "triangles", "outline_vertices"}
    nodes = gpd.read_file(out, layer="nodes")
    # Web Mercator input is reprojected to UTM 33N, where Prague is.
    assert nodes.crs.to_epsg() == 32633
    assert len(nodes) == 120
    x, y = shapely.get_coordinates(nodes.geometry).mean(axis=0)
    assert 450_000 < x < 465_000 and 5_540_000 < y < 5_560_000

    again = tmp_path / "again.gpkg"
    assert main(["simplify", str(bubenec_path), "--layer", "plots", "-n", "120", "-o", str(again),
                 "--seed", "1", "--max-edge", "60", "-q"]) == 0
    same = gpd.read_file(again, layer="nodes")
    np.testing.assert_array_equal(shapely.get_coordinates(same.geometry), shapely.get_coordinates(nodes.geometry))


def test_simplify_to_geojson(bubenec_path, tmp_path):
    rc = main(["simplify", str(bubenec_path), "--layer", "buildings", "-n", "50", "-o", str(tmp_path / "b"),
               "--format", "geojson", "--seed", "0", "-q"])
    assert rc == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "b_edges.geojson", "b_edges.qml", "b_nodes.geojson", "b_nodes.qml", "b_outline_vertices.geojson",
        "b_outline_vertices.qml", "b_triangles.geojson", "b_triangles.qml"]
    # And read back: the outline vertices follow the nodes.
    from urbangng.mesh.stored import read_mesh

    mesh = read_mesh(tmp_path / "b.geojson", vertices="nodes", outline_vertices="outline_vertices").mesh
    assert mesh.n_vertices > 50 and mesh.triangles.max() >= 50


@pytest.mark.slow
def test_demo_runs_the_helsinki_case_study(tmp_path):
    proc = run("demo", "--out", str(tmp_path / "demo"), "-q")
    assert proc.returncode == 0, proc.stderr
    layers = spatial_layers(tmp_path / "demo" / "helsinki.gpkg")
    assert {"density_nodes", "hotspots", "bike_links", "wifi_aps"} <= set(layers)
    report = (tmp_path / "demo" / "helsinki.html").read_text(encoding="utf-8")
    assert "Helsinki centre" in report and "OpenStreetMap" in report
    assert (tmp_path / "demo" / "helsinki.resolved.toml").exists()
    again = run("demo", "--out", str(tmp_path / "demo"))
    assert again.returncode == 2 and "--overwrite" in again.stderr


@pytest.fixture
def bad_inputs(tmp_path):
    """Files that a planner could hand us by mistake."""
    no_crs = tmp_path / "no_crs.shp"
    pts = shapely.points(np.random.default_rng(0).random((50, 2)) * 1000 + (440000, 4474000))  # Madrid, UTM 30N
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "crs was not provided": that is the point
        gpd.GeoDataFrame(geometry=pts).to_file(no_crs)
    empty = tmp_path / "empty.gpkg"
    pyogrio.write_dataframe(gpd.GeoDataFrame(geometry=gpd.GeoSeries([], crs=32633)), empty,
                            layer="nothing", geometry_type="Point")
    corrupt = tmp_path / "corrupt.gpkg"
    corrupt.write_bytes(b"SQLite format 3\x00" + bytes(range(256)) * 4)
    collinear = tmp_path / "line.gpkg"
    gpd.GeoDataFrame(geometry=[shapely.LineString([(0, 0), (10, 10), (20, 20), (30, 30)])],
                     crs=32633).to_file(collinear)
    return {"no_crs": no_crs, "empty": empty, "corrupt": corrupt, "collinear": collinear}


@pytest.mark.parametrize(
    ("case", "extra", "message"),
    [
        ("missing", ["-n", "10"], "does not exist"),
        ("multi", ["-n", "10"], "has 4 vector layers (tessellation, buildings, streets, plots); choose one"),
        ("multi", ["-n", "10", "--layer", "roads"], "has no vector layer 'roads'"),
        ("plots", ["-n", "2"], "n_nodes must be an integer >= 3, got 2"),
        ("plots", ["-n", "1000000"], "n_nodes must be smaller than the number of distinct points"),
        ("plots", ["-n", "10", "--eps-winner", "0"], "eps_winner must be a number in (0, 1], got 0.0"),
        ("plots", ["-n", "10", "--n-iter", "-3"], "n_iter must be a positive integer"),
        ("plots", ["-n", "10", "--seed", "-1"], "argument --seed: a seed is a non-negative whole number, got '-1'"),
        ("plots", ["-n", "ten"], "expected a whole number, got 'ten'"),
        ("plots", [], "the following arguments are required: -n/--n-nodes"),
        ("no_crs", ["-n", "10"], "the layer has no CRS"),
        ("empty", ["-n", "10"], "has no feature with a geometry"),
        ("corrupt", ["-n", "10"], "cannot read"),
        ("collinear", ["-n", "3"], "collinear"),
    ],
)
def test_bad_input_is_one_line_exit_2_nothing_written(case, extra, message, bubenec_path, bad_inputs, tmp_path):
    source = {"missing": tmp_path / "nowhere.gpkg", "multi": bubenec_path}.get(case) or bad_inputs.get(case)
    layer = ["--layer", "plots"] if case == "plots" else []
    if case == "plots":
        source = bubenec_path
    out = tmp_path / "out.gpkg"
    proc = run("simplify", str(source), *layer, "-o", str(out), *extra)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if line.startswith("urbangng: error:")]
    assert len(errors) == 1 and message in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_no_crs_can_be_assumed(bad_inputs, tmp_path):
    out = tmp_path / "out.gpkg"
    proc = run("simplify", str(bad_inputs["no_crs"]), "-n", "10", "-o", str(out), "--assume-crs", "EPSG:25830")
    assert proc.returncode == 0, proc.stderr
    assert gpd.read_file(out, layer="nodes").crs.to_epsg() == 25830


@pytest.mark.slow
def test_degrees_declared_as_metres_are_refused_unless_the_check_is_skipped(tmp_path):
    lonlat = tmp_path / "lonlat.shp"
    pts = shapely.points(np.random.default_rng(0).random((50, 2)) * 0.05 + (14.4, 50.1))  # Prague, in degrees
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        gpd.GeoDataFrame(geometry=pts).to_file(lonlat)
    out = tmp_path / "out.gpkg"
    proc = run("simplify", str(lonlat), "-n", "10", "-o", str(out), "--assume-crs", "EPSG:32633")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("urbangng: error: ") and "--skip-crs-check" in proc.stderr
    assert not out.exists()
    proc = run("simplify", str(lonlat), "-n", "10", "-o", str(out), "--assume-crs", "EPSG:32633", "--skip-crs-check")
    assert proc.returncode == 0, proc.stderr  # on the planner's word: the flag says what it does


def test_an_assumed_crs_that_contradicts_the_file_is_refused(bubenec_path, tmp_path):
    out = tmp_path / "out.gpkg"
    proc = run("simplify", str(bubenec_path), "--layer", "plots", "-n", "10", "-o", str(out), "--assume-crs",
               "EPSG:25830")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "EPSG:25830" in proc.stderr
    assert not out.exists()


@pytest.mark.slow
def test_existing_output_is_never_overwritten_without_flag(bubenec_path, tmp_path):
    out = tmp_path / "out.gpkg"
    args = ["simplify", str(bubenec_path), "--layer", "buildings", "-n", "20", "-o", str(out), "-q"]
    assert run(*args).returncode == 0
    before = out.read_bytes()
    proc = run(*args)
    assert proc.returncode == 2 and "already has layer(s)" in proc.stderr and "--overwrite" in proc.stderr
    assert out.read_bytes() == before
    assert run(*args, "--overwrite").returncode == 0


def test_demo_out_must_be_a_folder(tmp_path):
    target = tmp_path / "a_file"
    target.write_text("keep me")
    proc = run("demo", "--out", str(target))
    assert proc.returncode == 2 and "is a file" in proc.stderr and "Traceback" not in proc.stderr
    assert target.read_text() == "keep me"


def test_missing_output_folder(bubenec_path, tmp_path):
    proc = run("simplify", str(bubenec_path), "--layer", "plots", "-n", "10", "-o", str(tmp_path / "no" / "o.gpkg"))
    assert proc.returncode == 2 and "does not exist" in proc.stderr


def test_mesh_command_writes_a_weighted_mesh_of_catastro_buildings(tmp_path, capsys):
    out = tmp_path / "mesh.gpkg"
    cons = str(datasets.get_path("catastro-tenerife"))
    assert main(["mesh", cons, "--kind", "buildings", "--weight", "dwellings", "-o", str(out), "-q"]) == 0
    assert "weighted (EPSG:32628)" in capsys.readouterr().out
    assert set(spatial_layers(out)) == {"vertices", "edges", "triangles"}
    vertices = gpd.read_file(out, layer="vertices")
    raw = gpd.read_file(cons)
    assert vertices["weight"].sum() == pytest.approx(raw["dwellings"].fillna(0).sum())


def test_simplify_osm_buildings_by_floor_area(tmp_path):
    helsinki = str(datasets.get_path("helsinki"))
    out = tmp_path / "h.gpkg"
    assert main(["simplify", helsinki, "--kind", "buildings", "--weight", "floor_area_m2", "-n", "40",
                 "-o", str(out), "--seed", "0", "-q"]) == 0
    nodes = gpd.read_file(out, layer="nodes")
    assert nodes.crs.to_epsg() == 32635 and len(nodes) == 40
    buildings = load_buildings(helsinki)
    assert nodes["weight"].sum() == pytest.approx(buildings["floor_area_m2"].sum())


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--points", "middle"], "choose from centroid, vertices, nodes"),
        (["--kind", "buildings", "--weight", "height"], "weight column 'height' not in the layer"),
        (["--kind", "points", "--weight", "currentUse"], "weight column 'currentUse' is not numeric"),
    ],
)
def test_mesh_command_bad_input(args, message, tmp_path):
    cons = str(datasets.get_path("catastro-tenerife"))
    out = tmp_path / "m.gpkg"
    proc = run("mesh", cons, *args, "-o", str(out))
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.mark.slow
def test_bike_network_nodes_from_an_osm_extract(tmp_path):
    out = tmp_path / "bike.gpkg"
    proc = run("simplify", str(datasets.get_path("helsinki")), "--kind", "roads", "--network-type", "bike",
               "--weight", "road_class", "--densify", "50", "-n", "80", "-o", str(out), "--seed", "0")
    assert proc.returncode == 0, proc.stderr
    nodes = gpd.read_file(out, layer="nodes")
    assert len(nodes) == 80 and nodes.crs.to_epsg() == 32635
    wrong = run("mesh", str(datasets.get_path("helsinki")), "--kind", "roads", "--points", "vertices",
                "-o", str(tmp_path / "m.gpkg"))
    assert wrong.returncode == 2 and "a road network is meshed at its nodes" in wrong.stderr


def test_output_into_a_closed_pipe_is_quiet():
    # A pipe whose reader is already gone: the first write fails with EPIPE.
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        proc = subprocess.run([sys.executable, "-m", "urbangng.faces.cli", "datasets"], stdout=write_end,
                              stderr=subprocess.PIPE, text=True)
    finally:
        os.close(write_end)
    assert proc.returncode == 0
    assert "Traceback" not in proc.stderr and "BrokenPipeError" not in proc.stderr


def test_simplify_prints_quality_and_evaluate_reads_it_back(bubenec_path, tmp_path, capsys):
    out = tmp_path / "planar.gpkg"
    assert main(["simplify", str(bubenec_path), "--layer", "plots", "-n", "150", "-o", str(out), "--seed", "2",
                 "--max-edge", "80", "--reconstruction", "planar", "--with-mesh", "-q"]) == 0
    summary = capsys.readouterr().out
    assert "planar reconstruction" in summary and "area IoU" in summary and "overlap 0.000%" in summary
    assert set(spatial_layers(out)) == {"nodes", "edges", "triangles", "mesh_vertices", "mesh_triangles"}
    assert main(["evaluate", str(out)]) == 0
    evaluated = capsys.readouterr().out
    # The same measures, from the files, as printed at the end of the run.
    for line in ("error:", "shape:", "topology:", "density:", "validity:"):
        printed = next(t for t in summary.splitlines() if t.startswith(line))
        assert printed in evaluated.splitlines()


def test_evaluate_with_a_separate_mesh_file(bubenec_path, tmp_path, capsys):
    mesh, result = tmp_path / "mesh.gpkg", tmp_path / "paper.gpkg"
    common = [str(bubenec_path), "--layer", "buildings", "--kind", "buildings", "-q"]
    assert main(["mesh", *common, "-o", str(mesh)]) == 0
    assert main(["simplify", *common, "-n", "40", "-o", str(result), "--seed", "0"]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(result), "--original", str(mesh)]) == 0
    report = capsys.readouterr().out
    assert "40 nodes" in report and "inverted triangles" in report


def test_evaluate_geojson_outputs_and_skip_the_measures(bubenec_path, tmp_path, capsys):
    base = tmp_path / "g"
    assert main(["simplify", str(bubenec_path), "--layer", "buildings", "-n", "40", "-o", str(base), "--format",
                 "geojson", "--with-mesh", "--no-evaluate", "-q"]) == 0
    assert "quality:     not measured (evaluate off: --no-evaluate)" in capsys.readouterr().out
    assert main(["evaluate", str(base), "--format", "geojson"]) == 0
    assert "area IoU" in capsys.readouterr().out


def test_simplify_to_geoparquet_and_evaluate_it(bubenec_path, tmp_path, capsys):
    base = tmp_path / "p.parquet"
    assert main(["simplify", str(bubenec_path), "--layer", "plots", "-n", "40", "-o", str(base), "--with-mesh",
                 "--seed", "0", "--no-evaluate", "-q"]) == 0
    assert {"p_nodes.parquet", "p_nodes.qml", "p_mesh_vertices.parquet", "p_triangles.parquet"} <= {
        p.name for p in tmp_path.iterdir()}
    capsys.readouterr()
    assert main(["evaluate", str(base)]) == 0  # read back from the GeoParquet files, the format from the suffix
    assert "area IoU" in capsys.readouterr().out


@pytest.mark.slow
def test_evaluate_bad_input_is_one_line(bubenec_path, tmp_path):
    result = tmp_path / "r.gpkg"
    assert main(["simplify", str(bubenec_path), "--layer", "buildings", "-n", "30", "-o", str(result), "-q"]) == 0
    stale = tmp_path / "stale.gpkg"  # the mesh of one run beside the result of another
    assert main(["simplify", str(bubenec_path), "--layer", "plots", "-n", "30", "-o", str(stale), "--with-mesh",
                 "-q"]) == 0
    assert main(["simplify", str(bubenec_path), "--layer", "buildings", "-n", "30", "-o", str(stale),
                 "--overwrite", "-q"]) == 0
    bad_ids = tmp_path / "bad.gpkg"
    nodes = gpd.read_file(result, layer="nodes")
    nodes["node_id"] = "n" + nodes["node_id"].astype(str)
    nodes.to_file(bad_ids, layer="vertices")
    gpd.read_file(result, layer="triangles").to_file(bad_ids, layer="triangles")
    missing = str(tmp_path / "nothing.gpkg")
    for args, message in [
        ([missing], "holds no input mesh"),
        ([str(result)], "holds no input mesh"),  # written without --with-mesh
        ([str(result), "--original", missing], "does not exist"),
        ([str(result), "--original", str(result)], "has no vector layer 'vertices'"),
        ([str(stale)], "not the mesh it was simplified from"),
        ([str(result), "--original", str(bad_ids)], "must be numbers"),
    ]:
        proc = run("evaluate", *args)
        assert proc.returncode == 2, args
        assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("urbangng: error:")
        assert message in proc.stderr, proc.stderr


def test_density_command_writes_nodes_and_catchments(tmp_path, capsys):
    out = tmp_path / "density.gpkg"
    cons = str(datasets.get_path("catastro-tenerife"))
    assert main(["density", cons, "-n", "10", "--weight", "dwellings", "-o", str(out), "--seed", "0", "-q"]) == 0
    printed = capsys.readouterr().out
    assert "load CV" in printed and "within 400 m" in printed
    # Cells clipped to a study area with holes can have several parts: the layer is promoted to multi.
    assert spatial_layers(out) == {"density_nodes": "Point", "density_catchments": "MultiPolygon"}
    proc = run("density", cons, "-n", "10", "--weight", "nope", "-o", str(tmp_path / "other.gpkg"), "-q")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "'nope' not in the layer" in proc.stderr
    assert not (tmp_path / "other.gpkg").exists()


# ------------------------------------------------------------------ messages in a planner's terms
def test_messages_speak_of_layers_kinds_and_flags(bubenec_path, tmp_path, capsys):
    out = str(tmp_path / "out.gpkg")
    streets = ["--study-area", str(bubenec_path), "--study-area-layer", "streets"]
    assert main(["density", str(bubenec_path), "--layer", "buildings", "-n", "5", *streets, "-o", out, "-q"]) == 2
    err = capsys.readouterr().err
    assert "--study-area" in err and "the study area layer has no polygon feature (35 features read, all " \
        "LineString): give the study area as polygons" in err and "shapely" not in err
    commune = tmp_path / "commune.gpkg"
    gpd.GeoDataFrame(geometry=[shapely.box(457000, 5550000, 458000, 5551000)], crs=32633).to_file(commune)
    assert main(["density", str(commune), "-n", "8", "-o", out, "-q"]) == 2
    err = capsys.readouterr().err
    assert "the buildings layer has 1 feature" in err and "give it as the study area (--study-area)" in err
    assert main(["mesh", str(datasets.get_path("helsinki")), "--layer", "points", "-o", out, "-q"]) == 2
    err = capsys.readouterr().err
    assert "holds points (OSM nodes), not building areas" in err and "--kind features or geometries" in err
    assert main(["density", str(bubenec_path), "--layer", "buildings", "-n", "5", "--weight", "FLOOR_AREA_M2",
                 "-o", out, "-q"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'floor_area_m2'?" in err and "its columns are" not in err and err.count("\n") == 1


def test_the_help_speaks_of_columns_and_flags_not_python():
    from urbangng.faces.cli import build_parser

    for command in ("mesh", "density", "hotspots", "wifi", "bikepaths"):
        text = build_parser({command})._subparsers._group_actions[0].choices[command].format_help()
        assert "Series" not in text and "array" not in text, command
    mesh = build_parser({"mesh"})._subparsers._group_actions[0].choices["mesh"].format_help()
    assert "(default auto; none for --kind geometries)" in " ".join(mesh.split())
    assert ") (default" not in " ".join(mesh.split())


def test_one_street_network_is_counted_alike_in_the_log_the_summary_and_the_report(tmp_path, capsys):
    from urbangng import load_roads
    from urbangng.faces.casestudy import run_case

    leeds = datasets.get_path("leeds")
    n = load_roads(leeds).n_streets
    assert main(["bikepaths", str(leeds), "-n", "6", "-o", str(tmp_path / "b.gpkg"), "--seed", "0"]) == 0
    captured = capsys.readouterr()
    assert f"{n:,} street segments" in captured.out and f"{n:,} street segments in EPSG" in captured.err
    case = tmp_path / "case.toml"
    case.write_text(f'[study]\noutput = "out.gpkg"\nseed = 0\n[inputs.streets]\npath = "{leeds}"\n'
                    '[[analyses]]\ntype = "bikepaths"\ninput = "streets"\nn_nodes = 6\n', encoding="utf-8")
    report = (tmp_path / "out.html").read_text(encoding="utf-8") if run_case(case) else ""
    assert f"{n:,} street segments" in report and "edges" not in report.split("Technical details")[0]
