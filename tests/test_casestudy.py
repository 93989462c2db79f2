"""Case studies: checked TOML, one GeoPackage with every layer, a self-contained report, the examples run."""

from __future__ import annotations

import re
import shutil
import tomllib
from pathlib import Path

import pyogrio
import pytest
from conftest import spatial_layers

from urbangng import InputFileError, OutputExistsError, ParameterError
from urbangng.faces.casestudy import load_case, run_case
from urbangng.faces.cli import main

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "case_studies").glob("*.toml"))
EXAMPLES = [p for p in EXAMPLES if not p.name.endswith(".resolved.toml")]

SMALL = """
[study]
name = "Tenerife, small"
output = "out.gpkg"
seed = 0

[inputs.homes]
dataset = "catastro-tenerife"
kind = "buildings"

[[analyses]]
type = "density"
input = "homes"
n_nodes = 6
weight = "dwellings"

[[analyses]]
type = "density"
input = "homes"
n_nodes = 9

[[analyses]]
type = "wifi"
input = "homes"
radius_m = 200
"""


def case(tmp_path: Path, text: str = SMALL) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_case_writes_every_layer_a_report_and_the_resolved_case(tmp_path):
    run = run_case(case(tmp_path))
    layers = spatial_layers(tmp_path / "out.gpkg")
    assert {"density_nodes", "density_catchments", "density_nodes_2", "density_catchments_2", "wifi_aps",
            "wifi_coverage"} == set(layers)
    styles = pyogrio.read_dataframe(tmp_path / "out.gpkg", layer="layer_styles")
    assert set(styles.f_table_name) == set(layers)  # every layer styled, the second density like the first
    gpkg, html, resolved = (Path(p) for p in run.paths)
    assert gpkg == tmp_path / "out.gpkg"
    text = html.read_text(encoding="utf-8")
    assert "Tenerife, small" in text and "Dirección General del Catastro" in text and "load_cv" in text
    assert text.count("data:image/png;base64,") == 3
    # Where the study lies: its CRS and extent, in metres and in longitude and latitude, and each analysis's.
    assert text.count("CRS EPSG:32628 (WGS 84 / UTM zone 28N); extent x ") == 4
    assert re.search(r"longitude -16\.4\d+ to -16\.4\d+, latitude 28\.2\d+ to 28\.2\d+", text)
    assert not re.search(r"""(src|href)=["']https?:""", text)  # one self-contained file to e-mail
    again = load_case(resolved)  # the resolved case is itself a valid case file
    assert [a["type"] for a in again.analyses] == ["density", "density", "wifi"]
    assert tomllib.loads(resolved.read_text(encoding="utf-8"))["study"]["seed"] == 0


@pytest.mark.slow
def test_the_same_seed_gives_the_same_layers(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    first.mkdir(), second.mkdir()
    run_case(case(first))
    run_case(case(second))
    a = pyogrio.read_dataframe(first / "out.gpkg", layer="wifi_aps")
    b = pyogrio.read_dataframe(second / "out.gpkg", layer="wifi_aps")
    assert a.geometry.geom_equals_exact(b.geometry, 0).all()


def test_an_existing_output_is_kept_unless_overwrite(tmp_path):
    path = case(tmp_path)
    (tmp_path / "out.gpkg").write_bytes(b"precious")
    with pytest.raises(OutputExistsError, match="out.gpkg"):
        run_case(path)
    assert (tmp_path / "out.gpkg").read_bytes() == b"precious"


def test_a_run_failing_halfway_leaves_no_geopackage(tmp_path):
    failing = SMALL.replace("radius_m = 200", "radius_m = 200\nn_aps = 100000")
    with pytest.raises(ParameterError, match=r"analyses\[3\] \(wifi\): n_aps must be at most the number"):
        run_case(case(tmp_path, failing))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]  # nothing written, no temporary file


@pytest.mark.slow
def test_overwrite_makes_the_geopackage_afresh(tmp_path):
    run_case(case(tmp_path))
    one = SMALL.replace("[[analyses]]\ntype = \"density\"\ninput = \"homes\"\nn_nodes = 9\n", "")
    run_case(case(tmp_path, one), overwrite=True)
    assert "density_nodes_2" not in spatial_layers(tmp_path / "out.gpkg")  # nothing left of the first run


def test_unweighted_and_awkward_names_round_trip(tmp_path):
    text = (SMALL.replace("[inputs.homes]", '[inputs."my homes"]').replace('input = "homes"', 'input = "my homes"')
            .replace('weight = "dwellings"', 'weight = "none"')
            .replace('name = "Tenerife, small"', 'name = "Tenerife, \\"small\\" \\\\ La Laguna"\n'
                     'description = """two\nlines, ñ"""'))
    run = run_case(case(tmp_path, text))
    again = load_case(Path(run.paths[2]))
    assert again.name == 'Tenerife, "small" \\ La Laguna' and again.description == "two\nlines, ñ"
    assert "my homes" in again.inputs and again.analyses[0]["weight"] == "none"


@pytest.mark.parametrize(("edit", "error", "message"), [
    (("n_nodes = 6", "n_nodes = 6\nspeed = 3"), ParameterError, r"unknown key analyses\[1\] \(density\)\.speed"),
    (('type = "wifi"', 'type = "teleport"'), ParameterError, r"analyses\[3\]\.type 'teleport' is not an analysis"),
    (("n_nodes = 6", 'n_nodes = "six"'), ParameterError,
     r"analyses\[1\] \(density\)\.n_nodes must be a whole number, got 'six'"),
    (('dataset = "catastro-tenerife"', 'path = "nowhere.gpkg"'), InputFileError, r"inputs\.homes\.path: .*nowhere"),
    (('output = "out.gpkg"', 'output = "no/such/folder/out.gpkg"'), ParameterError, "study.output: the folder"),
    (('kind = "buildings"', 'kind = "roads"'), ParameterError,
     r"analyses\[1\] \(density\): density takes buildings or parcels"),
    (("[study]", "[stduy]"), ParameterError, "unknown table 'stduy'"),
    (('input = "homes"\nradius_m', 'input = "houses"\nradius_m'), ParameterError, r"input 'houses' is not one"),
    (("radius_m = 200", "weight = 'dwellings'"), ParameterError, r"analyses\[3\] \(wifi\) needs radius_m"),
    (('type = "wifi"', "type = [1]"), ParameterError, r"analyses\[3\] needs a type and an input, both strings"),
])
def test_bad_case_files_name_the_key_or_path(tmp_path, edit, error, message):
    with pytest.raises(error, match=message):
        load_case(case(tmp_path, SMALL.replace(*edit)))


def test_cli_run_and_its_one_line_errors(tmp_path, capsys):
    path = case(tmp_path)
    assert main(["run", str(path), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "3 analyses on 1 inputs" in printed and "out.html" in printed
    assert main(["run", str(path), "-q"]) != 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--overwrite" in err
    assert main(["run", str(tmp_path / "missing.toml")]) != 0
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("example", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_case_study_runs(tmp_path, example):
    copy = tmp_path / example.name  # the examples use the bundled samples only: they run from anywhere
    shutil.copy(example, copy)
    run = run_case(copy)
    assert run.paths[0] == str(load_case(copy).output) and all(Path(p).exists() for p in run.paths)
    assert len(spatial_layers(run.paths[0])) >= 2 * len(run.case.analyses)


def test_the_report_gives_each_input_its_source_and_licence(tmp_path):
    shutil.copy(Path(__file__).resolve().parents[1] / "data_samples" / "catastro_tenerife" / "cons.shp", tmp_path)
    for suffix in (".shx", ".dbf", ".prj", ".cpg"):
        shutil.copy(Path(__file__).resolve().parents[1] / "data_samples" / "catastro_tenerife" / f"cons{suffix}",
                    tmp_path)
    shutil.copy(Path(__file__).resolve().parents[1] / "data_samples" / "leeds-its.osm.pbf", tmp_path)
    text = """
[study]
output = "out.gpkg"
seed = 0

[inputs.homes]
path = "cons.shp"
kind = "buildings"
source = "Catastro, municipality of La Laguna, 2024"
licence = "CC BY 4.0, Dirección General del Catastro"

[inputs.streets]
path = "leeds-its.osm.pbf"
kind = "roads"

[[analyses]]
type = "density"
input = "homes"
n_nodes = 5
weight = "dwellings"

[[analyses]]
type = "bikepaths"
input = "streets"
n_nodes = 8
"""
    run = run_case(case(tmp_path, text))
    report = Path(run.paths[1]).read_text(encoding="utf-8")
    assert "Catastro, municipality of La Laguna, 2024; CC BY 4.0, Dirección General del Catastro" in report
    assert "© OpenStreetMap contributors, ODbL 1.0" in report  # detected for an OSM extract
    resolved = load_case(Path(run.paths[2]))  # the keys are kept, and the resolved case still loads
    assert resolved.inputs["homes"]["licence"] == "CC BY 4.0, Dirección General del Catastro"
    with pytest.raises(ParameterError, match="inputs.homes.licence must be a non-empty string"):
        load_case(case(tmp_path, text.replace('licence = "CC BY 4.0, Dirección General del Catastro"',
                                              "licence = 4")))


def test_a_warning_is_given_once_per_study_and_the_report_names_files_from_its_own_folder(tmp_path, caplog):
    import logging
    import warnings

    import schema_layers

    from urbangng.faces.casestudy import run_case

    (tmp_path / "study").mkdir()
    bd_topo = schema_layers.write_bd_topo(tmp_path).path  # NB_LOGTS on 25 of its 40 buildings
    case = tmp_path / "study" / "case.toml"
    case.write_text(f'[study]\noutput = "out.gpkg"\nseed = 0\n[inputs.homes]\npath = "{bd_topo}"\n'
                    'kind = "buildings"\n'
                    '[[analyses]]\ntype = "density"\ninput = "homes"\nn_nodes = 5\nweight = "NB_LOGTS"\n'
                    '[[analyses]]\ntype = "wifi"\ninput = "homes"\nradius_m = 60\nweight = "NB_LOGTS"\n'
                    '[[analyses]]\ntype = "hotspots"\ninput = "homes"\nn_points = 4\nvalue = "NB_LOGTS"\n',
                    encoding="utf-8")
    with caplog.at_level(logging.WARNING, logger="urbangng"), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = run_case(case)
    missing = [r for r in caplog.records if "values are missing" in r.getMessage()]
    assert len(missing) == 2  # the weight's (density, wifi: one message) and the value's (hot points), once each
    assert len([w for w in caught if "values are missing" in str(w.message)]) == 2
    html = (tmp_path / "study" / "out.html").read_text(encoding="utf-8")
    assert str(tmp_path) not in html  # no absolute path of this machine's
    assert "<code>out.gpkg</code>" in html and "out.gpkg, out.html, out.resolved.toml" in html
    assert run.paths[0] == str(tmp_path / "study" / "out.gpkg")
