"""The analysis registry: every face takes every parameter of every planning use, under one name."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import geopandas as gpd
import pytest

from urbangng import datasets
from urbangng._errors import ParameterError
from urbangng.analyses.inputs import input_parameters, load_input
from urbangng.analyses.parameters import FACE_PARAMETERS
from urbangng.analyses.registry import ANALYSES, run_analysis
from urbangng.faces.casestudy import load_case, run_case
from urbangng.faces.cli import build_parser, main
from urbangng.gng import GNG2D

HELSINKI = str(datasets.get_path("helsinki"))
SAMPLE = {int: 7, float: 0.5, str: "auto", bool: False}


def _function(path):
    module, _, name = path.partition(":")
    return getattr(__import__(module, fromlist=[name]), name)


def _sample(p):
    if p.choices:
        return p.choices[-1]
    return SAMPLE[p.type]


@pytest.mark.parametrize("name", list(ANALYSES))
def test_the_parameters_are_the_functions_signatures_plus_gng2d_and_the_runs_own(name):
    analysis = ANALYSES[name]
    expected = []
    for function in analysis.functions():
        for p in list(inspect.signature(function).parameters.values())[1:]:
            if p.kind is not p.VAR_KEYWORD and p.name not in FACE_PARAMETERS and p.name not in expected:
                expected.append(p.name)
    expected += [p.name for p in analysis.extra]
    if analysis.gng:
        expected += [n for n in inspect.signature(GNG2D).parameters if n not in ("n_nodes", *FACE_PARAMETERS)]
    assert sorted(p.name for p in analysis.parameters) == sorted(expected)
    assert all(p.help for p in analysis.parameters), [p.name for p in analysis.parameters if not p.help]


def _subparser(name):
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices[name]


@pytest.mark.parametrize("name", list(ANALYSES))
def test_every_parameter_and_alias_is_a_cli_flag_and_a_case_key_with_the_same_value(name, tmp_path):
    analysis, sub = ANALYSES[name], _subparser(name)
    flags = {s: a.dest for a in sub._actions for s in a.option_strings}
    for p in [*analysis.parameters, *input_parameters()]:
        if p.name == "network_type" and "roads" not in analysis.kinds:
            continue
        assert flags.get(p.flag) == p.name, f"{name}: {p.flag}"
        for alias in p.aliases:
            assert flags.get("--" + alias.replace("_", "-")) == p.name, f"{name}: alias {alias}"
        value = _sample(p)
        argv = [name, "in.gpkg", "-o", "out.gpkg"]
        required = [a for q in analysis.parameters if q.required and q is not p
                    for a in (q.flag, str(_sample(q)))]
        cli = [p.flag] if value is True else [f"--no-{p.flag[2:]}"] if value is False else [p.flag, str(value)]
        args = sub.parse_args(argv[1:] + required + cli)
        assert getattr(args, p.name) == value, f"{name}: {p.flag}"
        if p.group != "input":  # a case file sets the input's keys on [inputs.NAME]
            assert p.value(value, "analyses[1]") == value
            assert analysis.parameter(p.name) is p and all(analysis.parameter(a) is p for a in p.aliases)


def test_case_files_and_the_cli_take_the_same_words(tmp_path):
    wifi = ANALYSES["wifi"]
    assert wifi.parameter("coverage").name == "target_coverage" and wifi.parameter("radius").name == "radius_m"
    args = _subparser("wifi").parse_args(["b.osm.pbf", "-o", "o.gpkg", "--radius", "80", "--coverage", "0.9"])
    same = _subparser("wifi").parse_args(["b.osm.pbf", "-o", "o.gpkg", "--radius-m", "80", "--target-coverage", "0.9"])
    assert (args.radius_m, args.target_coverage) == (same.radius_m, same.target_coverage) == (80.0, 0.9)
    case = tmp_path / "c.toml"
    case.write_text(f'[study]\noutput = "o.gpkg"\n[inputs.b]\npath = "{HELSINKI}"\n'
                    '[[analyses]]\ntype = "wifi"\ninput = "b"\nradius = 80\ncoverage = 0.9\n')
    spec = load_case(case).analyses[0]
    assert spec["radius_m"] == 80 and spec["target_coverage"] == 0.9


def test_an_unknown_parameter_names_the_known_ones():
    with pytest.raises(ParameterError, match="wifi has no parameter 'radius_km'; they are: radius_m, n_aps"):
        ANALYSES["wifi"].parameter("radius_km")


def test_defaults_follow_the_kind_and_the_source():
    density, hotspots = ANALYSES["density"], ANALYSES["hotspots"]
    assert density.defaults("buildings")["weight"] == "floor_area_m2"
    assert density.defaults("parcels")["weight"] == "area_m2"
    assert hotspots.resolve_kind(None, HELSINKI) == "buildings"  # an OSM extract needs no --kind
    assert hotspots.resolve_kind(None, "blocks.gpkg") == "features"
    assert ANALYSES["bikepaths"].resolve_kind(None, HELSINKI) == "roads"
    assert ANALYSES["simplify"].defaults("geometries")["points"] == "vertices"
    with pytest.raises(ParameterError, match="density takes buildings or parcels as input, got kind 'roads'"):
        density.resolve_kind("roads", HELSINKI)


def _small_run(name, tmp_path):
    kind = {"bikepaths": "roads", "mesh": "buildings"}.get(name, "buildings")
    data = load_input(kind, HELSINKI)
    count = {"simplify": {"n_nodes": 20}, "density": {"n_nodes": 6}, "hotspots": {"n_points": 5, "stability": 2},
             "bikepaths": {"n_nodes": 8, "baselines": True}, "wifi": {"radius_m": 150.0, "n_aps": 5},
             "mesh": {}}[name]
    return run_analysis(name, data, kind=kind, random_state=0, **count)


@pytest.mark.parametrize("name", list(ANALYSES))
def test_a_run_writes_the_layers_its_entry_names_and_summarises_itself(name, tmp_path):
    run = _small_run(name, tmp_path)
    layers = run.to_gdfs()
    assert list(layers) == ANALYSES[name].layer_names(run.params) or (
        name == "hotspots" and set(layers) <= set(ANALYSES[name].layer_names(run.params)))  # Gi* needs esda
    assert all(isinstance(gdf, gpd.GeoDataFrame) for gdf in layers.values())
    lines = run.summary()
    assert lines and all(isinstance(line, str) and line.strip() for line in lines)


def test_the_stability_study_runs_from_both_faces(tmp_path):
    run = _small_run("hotspots", tmp_path)
    assert {"stability_drop_0", "stability_drop_0.05"} <= set(run.extras)
    assert sum(line.startswith("stability:") for line in run.summary()) == 2


def _case(tmp_path, body, inputs=None):
    path = tmp_path / "case.toml"
    path.write_text('[study]\noutput = "out.gpkg"\nseed = 0\n' + (inputs or f'[inputs.town]\npath = "{HELSINKI}"\n')
                    + body)
    return path


@pytest.mark.slow
def test_osm_extracts_need_no_kind_in_either_face(tmp_path, capsys):
    """Wi-Fi and hot points on an OSM extract, with the defaults (OSM has no dwelling tags: they are estimated)."""
    assert main(["wifi", HELSINKI, "--radius", "100", "-o", str(tmp_path / "w.gpkg"), "--seed", "0", "-q"]) == 0
    assert main(["hotspots", HELSINKI, "-n", "8", "-o", str(tmp_path / "h.gpkg"), "--seed", "0", "-q"]) == 0
    run = run_case(_case(tmp_path, '[[analyses]]\ntype = "wifi"\ninput = "town"\nradius_m = 100\n'
                                   '[[analyses]]\ntype = "hotspots"\ninput = "town"\nn_points = 8\n'
                                   '[[analyses]]\ntype = "bikepaths"\ninput = "town"\nn_nodes = 10\n'))
    kinds = [r.kind for _, r in run.results]
    assert kinds == ["buildings", "buildings", "roads"]
    wifi = run.results[0][1]
    assert wifi.params["weight"] == "dwellings" and wifi.extras["dwellings_estimated"] > 0
    assert any(line.startswith("dwellings:   estimated for all") for line in wifi.summary())
    assert "estimated by their use and floor area" in Path(run.paths[1]).read_text()  # the report says so too


def test_density_on_parcels_weighs_by_area_from_both_faces(tmp_path):
    parcels = datasets.get_path("bubenec")
    run = run_case(_case(tmp_path, '[[analyses]]\ntype = "density"\ninput = "plots"\nn_nodes = 6\n',
                         inputs=f'[inputs.plots]\npath = "{parcels}"\nlayer = "plots"\nkind = "parcels"\n'))
    assert run.results[0][1].params["weight"] == "area_m2"
    out = tmp_path / "cli.gpkg"
    assert main(["density", str(parcels), "--layer", "plots", "--kind", "parcels", "-n", "6", "-o", str(out),
                 "--seed", "0", "-q"]) == 0
    cli = gpd.read_file(out, layer="density_nodes")
    toml = gpd.read_file(tmp_path / "out.gpkg", layer="density_nodes")
    assert cli.geometry.geom_equals_exact(toml.geometry, 0).all()  # same seed, same defaults: the same nodes


@pytest.mark.slow
def test_gi_star_baselines_and_final_step_ratio_are_case_keys(tmp_path):
    run = run_case(_case(tmp_path, '[[analyses]]\ntype = "hotspots"\ninput = "town"\nn_points = 6\ngi_star = false\n'
                                   'schedule = "exponential"\nfinal_step_ratio = 0.05\n'
                                   '[[analyses]]\ntype = "bikepaths"\ninput = "town"\nn_nodes = 8\nbaselines = true\n'
                                   'link = "greedy"\n'))
    hot, bike = run.results[0][1], run.results[1][1]
    assert "gi_star_cells" not in hot.to_gdfs() and hot.params["final_step_ratio"] == 0.05
    assert bike.params["link"] == "greedy_triangulation"
    assert {"bike_links_mesh", "bike_links_mst"} <= set(bike.to_gdfs())
    resolved = Path(run.paths[2]).read_text()
    assert "final_step_ratio = 0.05" in resolved and 'link = "greedy"' in resolved
    assert load_case(Path(run.paths[2])).analyses[1]["baselines"] is True  # the resolved case loads again


def test_a_case_key_of_the_wrong_type_names_the_analysis_and_key(tmp_path):
    with pytest.raises(ParameterError, match=r"analyses\[1\] \(hotspots\)\.gi_star must be true or false"):
        load_case(_case(tmp_path, '[[analyses]]\ntype = "hotspots"\ninput = "town"\nn_points = 6\ngi_star = 1\n'))


def test_help_answers_without_importing_the_science_stack():
    code = ("import sys\nfrom urbangng.faces.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\n"
            "heavy = [m for m in ('numpy', 'scipy', 'geopandas', 'shapely', 'osmnx') if m in sys.modules]\n"
            "print('HEAVY', heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "HEAVY []" in out


@pytest.mark.slow
def test_progress_bars_stay_off_a_redirected_stderr(tmp_path):
    err = tmp_path / "err.txt"
    with err.open("w") as stream:
        subprocess.run([sys.executable, "-m", "urbangng.faces.cli", "density", HELSINKI, "-n", "5", "-o",
                        str(tmp_path / "d.gpkg"), "--seed", "0"], stderr=stream, check=True)
    assert "it/s" not in err.read_text() and "\r" not in err.read_text()
    with err.open("w") as stream:
        subprocess.run([sys.executable, "-m", "urbangng.faces.cli", "density", HELSINKI, "-n", "5", "-o",
                        str(tmp_path / "e.gpkg"), "--seed", "0", "--progress"], stderr=stream, check=True)
    assert "GNG2D training" in err.read_text()


def _required(analysis):
    return {p.name: 100.0 if p.type is float else 10 for p in analysis.parameters if p.required}


@pytest.mark.parametrize("name", list(ANALYSES))
def test_the_ranges_a_form_offers_agree_with_the_checks(name):
    """A value just outside a parameter's declared range is refused; the bound itself (or just inside) is not."""
    analysis = ANALYSES[name]
    kind = analysis.kinds[-1]
    ranged = [p for p in analysis.parameters if p.type in (int, float) and (p.low is not None or p.high is not None)]
    assert ranged or name == "mesh"
    for p in ranged:
        step = 1 if p.type is int else 1e-6
        for bound, outside, inside in ((p.low, -step, step), (p.high, step, -step)):
            if bound is None:
                continue
            base = _required(analysis)
            if p.name == "n_iter":
                base["epoch_length"] = 1
            if p.name == "eps_winner":
                base["eps_neighbor"] = 1e-7  # the neighbour step may not exceed the winner's
            if p.name == "eps_neighbor":
                base["eps_winner"] = 1.0
            if p.name == "workers":
                base["tiles"] = 2  # workers belong to a tiled run
            with pytest.raises(ParameterError):
                analysis.check_parameters({**base, p.name: p.type(bound + outside)}, kind=kind)
            analysis.check_parameters({**base, p.name: p.type(bound + inside) if p.type is float else bound},
                                      kind=kind)


def test_the_case_study_docs_list_every_parameter_of_every_analysis():
    text = (Path(__file__).resolve().parent.parent / "docs" / "case_studies.md").read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip(" `"): line for line in text.splitlines() if line.startswith("| `")}
    for name, analysis in ANALYSES.items():
        missing = [p.name for p in analysis.parameters if p.group != "gng" and f"`{p.name}`" not in rows[name]]
        assert not missing, f"docs/case_studies.md: {name} lacks {missing}"


@pytest.mark.parametrize(("argv", "expected"), [
    (["simplify", "x.gpkg", "--layer", "plots", "-n", "120", "-o", "o.gpkg", "--seed", "1", "--reconstruction",
      "planar", "--no-evaluate", "--with-mesh", "--n-iter", "100", "--schedule", "exponential"],
     {"n_nodes": 120, "evaluate": False, "with_mesh": True, "n_iter": 100, "layer": "plots"}),
    (["mesh", "x.gpkg", "--kind", "points", "--points", "vertices", "--clip", "none", "--max-edge", "50", "-o", "m"],
     {"kind": "points", "points": "vertices", "clip": None, "max_edge": 50.0}),
    (["density", "x.gpkg", "--kind", "parcels", "-n", "10", "--weight", "none", "--study-area", "a.gpkg",
      "--study-area-layer", "a", "-o", "d.gpkg"], {"n_nodes": 10, "weight": None, "study_area_layer": "a"}),
    (["hotspots", "x.gpkg", "--kind", "buildings", "-n", "8", "--value", "v", "--no-gi", "--gi-cell", "100",
      "--gi-permutations", "99", "--stability", "3", "-o", "h.gpkg"],
     {"n_points": 8, "gi_star": False, "gi_cell_m": 100.0, "gi_permutations": 99, "stability": 3}),
    (["bikepaths", "x.osm.pbf", "-n", "30", "--link", "greedy", "--network-type", "bike", "--max-link", "800",
      "--buildings", "b.gpkg", "--buildings-layer", "L", "--baselines", "-o", "b.gpkg"],
     {"link": "greedy_triangulation", "network_type": "bike", "max_link_m": 800.0, "baselines": True}),
    (["wifi", "x.gpkg", "--radius", "100", "--aps", "12", "--capacity", "50", "--skip-crs-check", "-o", "w.gpkg"],
     {"radius_m": 100.0, "n_aps": 12, "capacity": 50.0, "check_crs": False}),
    (["wifi", "x.gpkg", "--radius", "100", "--coverage", "0.9", "-o", "w.gpkg"], {"target_coverage": 0.9}),
])
def test_the_old_command_lines_still_parse_to_the_same_parameters(argv, expected):
    args = build_parser({argv[0]}).parse_args(argv)
    assert {k: getattr(args, k) for k in expected} == expected


def test_a_signal_that_lands_in_a_library_import_still_ends_as_the_signal(monkeypatch, capsys):
    """SIGTERM inside a C extension's initialisation surfaces as ImportError; the CLI still reports the signal."""
    import os
    import signal

    import urbangng.faces.cli as cli
    import urbangng.faces.commands as commands

    def import_interrupted(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)  # the handler raises at once, in this frame
            time_enough = 10**7
            while time_enough:  # pragma: no cover (the signal arrives before the loop ends)
                time_enough -= 1
        except SystemExit as exc:
            raise ImportError("initialization failed") from exc
        return 0

    monkeypatch.setattr(commands, "datasets_command", import_interrupted)
    assert cli.main(["datasets"]) == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "urbangng: terminated by SIGTERM; no output was left half-written\n"


def test_none_on_the_command_line_is_none_not_the_default(tmp_path, capsys):
    out = tmp_path / "w.gpkg"
    assert main(["wifi", HELSINKI, "--radius-m", "100", "--n-aps", "12", "--weight", "none", "-o", str(out),
                 "--seed", "0", "-q"]) == 0
    assert "covered:     buildings" in capsys.readouterr().out  # every building alike, not dwellings
    args = _subparser("wifi").parse_args(["x.gpkg", "-o", "o.gpkg", "--radius-m", "1"])
    assert not hasattr(args, "weight")  # not given: the registry's default applies


@pytest.mark.parametrize(("body", "inputs", "message"), [
    ('[[analyses]]\ntype = "density"\ninput = "town"\nnodes = 5\nn_nodes = 7\n', None,
     r"analyses\[1\] \(density\)\.n_nodes is given twice \(as nodes and n_nodes"),
    ('[[analyses]]\ntype = "density"\ninput = "town"\nn_nodes = 5\n', f'[inputs.town]\npath = "{HELSINKI}"\n'
     'kind = ["roads"]\n', r"inputs\.town\.kind must be one of"),
    ('[[analyses]]\ntype = "mesh"\ninput = "town"\n[[analyses]]\ntype = "simplify"\ninput = "town"\nn_nodes = 20\n',
     None, "two analyses of case.toml would write the layer 'edges'"),
    ('[[analyses]]\ntype = "density"\ninput = "town"\nn_nodes = 5\nstudy_area = "streets"\n',
     f'[inputs.town]\npath = "{HELSINKI}"\n[inputs.streets]\npath = "{HELSINKI}"\nkind = "roads"\n',
     r"analyses\[1\]\.study_area: input 'streets' is read as roads, not as a polygon layer"),
    ('[[analyses]]\ntype = "density"\ninput = "town"\nn_nodes = 5\n',
     f'[inputs.town]\npath = "{HELSINKI}"\nnetwork_type = "bike"\n', "network_type, which applies to roads only"),
])
def test_case_files_that_cannot_run_are_refused_before_any_work(tmp_path, body, inputs, message):
    with pytest.raises(ParameterError, match=message):
        load_case(_case(tmp_path, body, inputs=inputs))


def test_help_lines_are_whole_sentences():
    from urbangng.analyses.parameters import first_sentence

    assert first_sentence("Most weight one AP may serve (e.g. dwellings per AP). More.") == \
        "Most weight one AP may serve (e.g. dwellings per AP)."
    assert first_sentence("As Szell et al. compute it; then more") == "As Szell et al. compute it"
