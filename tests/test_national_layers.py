"""A planner's own data through every face.

National layers and real OSM streets, from the CLI, a case file and Python;
one meaning per figure across the summary, the layers and the report; one
line per failure.
"""

from __future__ import annotations

import re
from html import unescape
from pathlib import Path

import numpy as np
import pyogrio
import pytest
import schema_layers as layers

from urbangng import AnalysisFailedError, load_buildings
from urbangng.faces.cli import main

WRITERS = [layers.write_bd_topo, layers.write_bd_topo_gpkg, layers.write_bag, layers.write_alkis,
           layers.write_helsinki_register, layers.write_os_ngd, layers.write_nyc, layers.write_overture]


def no_z(path: Path) -> None:
    for name, kind in pyogrio.list_layers(path):
        if kind is not None:
            assert "Z" not in kind and " M" not in kind, (name, kind)
            assert not pyogrio.read_dataframe(path, layer=name).has_z.any(), name


def percent(text: str) -> float:
    """The share a figure shows: "95.3%" -> 95.3 (the report writes 100% as "100%", the summary "100.0%")."""
    return float(re.fullmatch(r"[<>]?([\d.]+)%", text.strip()).group(1))


def report_figures(html: str) -> dict[str, str]:
    """Every figure of a report's figure tables: label -> value."""
    rows = re.findall(r"<tr><th scope='row'>([^<]*)</th><td>([^<]*)</td>", html.split("<h2>Technical details")[0])
    return {unescape(label): unescape(value) for label, value in rows}


# ------------------------------------------------------------------ every use, every layer, the defaults
@pytest.mark.slow
@pytest.mark.parametrize("write", WRITERS, ids=lambda w: w.__name__.removeprefix("write_"))
def test_every_use_runs_on_each_national_layer_with_the_defaults_and_writes_2d(write, tmp_path, capsys):
    written = write(tmp_path)
    loaded = load_buildings(written.path)
    total = loaded["dwellings"].sum()
    for use, args in (("mesh", []), ("density", ["-n", "4"]), ("hotspots", ["-n", "4"]),
                      ("wifi", ["--radius-m", "80"])):
        out = tmp_path / f"{use}.gpkg"
        assert main([use, str(written.path), *args, "-o", str(out), "--seed", "0", "-q"]) == 0, use
        summary = capsys.readouterr().out
        no_z(out)
        if use != "mesh":
            assert "\ndwellings:   " in summary and "\nstoreys:     " in summary  # where they came from, always
    nodes = pyogrio.read_dataframe(tmp_path / "density.gpkg", layer="density_nodes")
    assert nodes["dwellings"].sum() == pytest.approx(total)  # every dwelling served once, the data's as they are
    aps = pyogrio.read_dataframe(tmp_path / "wifi.gpkg", layer="wifi_aps")
    assert aps["dwellings"].sum() <= total


@pytest.mark.slow
def test_a_bike_network_on_an_osm_town_with_its_buildings_from_one_extract(tmp_path, capsys):
    town = layers.write_osm_town(tmp_path)
    out = tmp_path / "bike.gpkg"
    assert main(["bikepaths", str(town), "-n", "5", "--buildings", str(town), "-o", str(out), "--seed", "0",
                 "-q"]) == 0
    summary = capsys.readouterr().out
    no_z(out)
    assert re.search(r"streets:     33 junctions and dead ends, 59 street segments", summary)
    assert "dwellings:   from building:flats on 5 of 25 buildings" in summary


# ------------------------------------------------------------------ the planner names the columns
RENAMED = {"NB_LOGTS": "LOGEMENTS", "NB_ETAGES": "ETAGES", "HAUTEUR": "HAUT", "USAGE1": "USAGE1"}


def renamed_bd_topo(tmp_path: Path) -> Path:
    """A BD TOPO layer whose fields a municipality renamed: no schema finds them."""
    import geopandas as gpd

    (tmp_path / "raw").mkdir()
    written = layers.write_bd_topo(tmp_path / "raw")
    gdf = gpd.read_file(written.path, encoding="utf-8").rename(columns=RENAMED)
    path = tmp_path / "communal.gpkg"
    gdf.to_file(path)
    return path


def test_the_planner_names_the_columns_in_every_face(tmp_path, capsys):
    path = renamed_bd_topo(tmp_path)
    found = load_buildings(path)
    assert not (found["dwellings_source"] == "LOGEMENTS").any()  # nobody's schema: every dwelling estimated
    python = load_buildings(path, dwellings="LOGEMENTS", levels="ETAGES", height="HAUT")
    assert (python["dwellings_source"] == "LOGEMENTS").sum() == 25
    assert set(python["levels_source"]) == {"ETAGES", "HAUT / 3 m"}
    out = tmp_path / "cli.gpkg"
    assert main(["density", str(path), "-n", "4", "--dwellings-column", "LOGEMENTS", "--levels-column", "etages",
                 "--height-column", "HAUT", "--weight", "dwellings", "-o", str(out), "--seed", "0", "-q"]) == 0
    assert "dwellings:   from LOGEMENTS on 25 of 40 buildings" in capsys.readouterr().out
    cli = pyogrio.read_dataframe(out, layer="density_nodes")
    assert cli["dwellings"].sum() == pytest.approx(python["dwellings"].sum())
    case = tmp_path / "case.toml"
    case.write_text(f'[study]\noutput = "case.gpkg"\nseed = 0\n[inputs.homes]\npath = "{path.name}"\n'
                    'kind = "buildings"\ndwellings = "LOGEMENTS"\nlevels = "ETAGES"\nheight_column = "HAUT"\n'
                    'storey_height_m = 3.0\nencoding = "utf-8"\n'
                    '[[analyses]]\ntype = "density"\ninput = "homes"\nn_nodes = 4\nweight = "dwellings"\n',
                    encoding="utf-8")
    from urbangng.faces.casestudy import run_case

    run = run_case(case)
    nodes = pyogrio.read_dataframe(tmp_path / "case.gpkg", layer="density_nodes")
    np.testing.assert_allclose(nodes["dwellings"], cli["dwellings"])
    assert "storey_height_m = 3.0" in Path(run.paths[2]).read_text(encoding="utf-8")  # the resolved case has it
    # A buildings key on an input read as streets, and a buildings flag for a street command, are refused.
    with pytest.raises(Exception, match="has a dwellings_column, which applies to buildings only"):
        main_case = tmp_path / "bad.toml"
        main_case.write_text(f'[study]\noutput = "bad.gpkg"\n[inputs.streets]\npath = "{path.name}"\n'
                             'dwellings = "LOGEMENTS"\n[[analyses]]\ntype = "bikepaths"\ninput = "streets"\n'
                             'n_nodes = 4\n', encoding="utf-8")
        from urbangng.faces.casestudy import load_case

        load_case(main_case)


# ------------------------------------------------------------------ one meaning per figure
def _weights(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    bd = layers.write_bd_topo(tmp_path)
    alkis = layers.write_alkis(tmp_path)
    return {"dwellings from the data": (bd.path, "dwellings"), "another column": (bd.path, "NB_LOGTS"),
            "estimated dwellings": (alkis.path, "dwellings")}


@pytest.mark.slow
@pytest.mark.parametrize("case", ["dwellings from the data", "another column", "estimated dwellings"])
def test_the_summary_the_layers_and_the_report_agree_on_every_figure(case, tmp_path):
    from urbangng.faces.casestudy import run_case

    path, weight = _weights(tmp_path)[case]
    study = tmp_path / "study.toml"
    study.write_text(f'[study]\noutput = "out.gpkg"\nseed = 0\n[inputs.homes]\npath = "{path.name}"\n'
                     f'kind = "buildings"\n[[analyses]]\ntype = "density"\ninput = "homes"\nn_nodes = 4\n'
                     f'weight = "{weight}"\n[[analyses]]\ntype = "wifi"\ninput = "homes"\nradius_m = 80\n'
                     f'weight = "{weight}"\n[[analyses]]\ntype = "hotspots"\ninput = "homes"\nn_points = 4\n'
                     f'value = "{weight}"\n', encoding="utf-8")
    run = run_case(study)
    html = Path(run.paths[1]).read_text(encoding="utf-8")
    homes = load_buildings(path)
    dwellings = homes["dwellings"].to_numpy()
    values = homes[weight].fillna(0).to_numpy()
    sections = html.split("<h2>")
    density, wifi, hot = (dict(run.results)[name] for name in ("density", "wifi", "hotspots"))

    # Density: the nodes share the weight, and count every dwelling once.
    nodes = pyogrio.read_dataframe(run.paths[0], layer="density_nodes")
    assert nodes["weight"].sum() == pytest.approx(values.sum())
    assert nodes["dwellings"].sum() == pytest.approx(dwellings.sum())
    figures = report_figures(sections[1])
    noun = "dwellings" if weight == "dwellings" else weight
    total = f"{values.sum():,.0f} {noun}"
    assert figures[f"Total {noun}"] == total
    cells = pyogrio.read_dataframe(run.paths[0], layer="density_catchments")
    assert figures["Dwellings per ha, by catchment"] == (f"{cells['dwellings_per_ha'].min():,.1f} to "
                                                         f"{cells['dwellings_per_ha'].max():,.1f}")
    # Wi-Fi: the weight's share and the dwellings' share, each by its own name, the same in all three faces.
    aps = pyogrio.read_dataframe(run.paths[0], layer="wifi_aps")
    covered = 100 * aps["load"].sum() / values.sum()
    summary = "\n".join(wifi.summary())
    assert percent(re.search(rf"covered:     {weight} ([\d.]+%)", summary).group(1)) == pytest.approx(covered, abs=0.05)
    wifi_figures = report_figures(sections[2])
    assert percent(wifi_figures[f"{noun[0].upper()}{noun[1:]} covered"]) == pytest.approx(covered, abs=0.05)
    if weight != "dwellings":
        share = 100 * aps["dwellings"].sum() / dwellings.sum()
        assert percent(re.search(r", dwellings ([\d.]+%)", summary).group(1)) == pytest.approx(share, abs=0.05)
        assert percent(wifi_figures["Dwellings covered"]) == pytest.approx(share, abs=0.05)
    unit = "dwellings" if weight == "dwellings" else weight
    assert re.search(rf"load:        mean [\d.,]+ {unit}, max [\d.,]+ {unit} per access point", summary)
    # Hot points: the top three's share of the value, alike in the layer, the summary and the report.
    points = pyogrio.read_dataframe(run.paths[0], layer="hotspots")
    top3 = 100 * points.sort_values("rank")["share"].iloc[:3].sum()
    said = re.search(r"the top 3 attract ([\d.]+%)", "\n".join(hot.summary())).group(1)
    assert percent(said) == pytest.approx(top3, abs=0.05)
    assert percent(report_figures(sections[3])["Top 3 hot points' share"]) == pytest.approx(top3, abs=0.05)
    # Where the dwellings came from: the same counts in the summary line and the report's figure.
    sources = density.sources
    counted = sum(sources.dwellings_counted.values())
    assert figures["Dwellings counted in the data"] == f"{counted:,} of {len(homes):,} buildings"
    said = "\n".join(density.summary())
    if case == "estimated dwellings":  # ALKIS: no count, storeys from AOG (0 there is unknown)
        assert "dwellings:   estimated for all 30 buildings, as the data counts none: 18 by floor area, 12 by use" \
            in said and "storeys:     from AOG on 24 of 30 buildings; 6 assumed (1)" in said
    else:
        assert "dwellings:   from NB_LOGTS on 25 of 40 buildings; 15 without a count estimated: 5 by use, 5 by " \
            "floor area, 5 by floor area (use unknown)" in said
        assert "storeys:     from NB_ETAGES on 30, from HAUTEUR / 3 m on 10 of 40 buildings" in said
    if case == "estimated dwellings":
        assert counted == 0 and "are estimated by their use and floor area" in sections[2]
    assert "((" not in html and "no dwelling count in the data" not in html


# ------------------------------------------------------------------ real OSM streets
@pytest.mark.slow
@pytest.mark.parametrize("defect", layers.STREET_DEFECTS)
def test_a_street_defect_of_a_real_extract_crashes_no_use(defect, tmp_path, capsys):
    town = layers.write_osm_town(tmp_path, defects=(defect,))
    for use, args in (("bikepaths", ["-n", "5", "--buildings", str(town)]), ("mesh", ["--kind", "roads"]),
                      ("density", ["-n", "4", "--streets", str(town)]),
                      ("bikepaths", ["-n", "5", "--network-type", "walk"])):
        out = tmp_path / f"{use}.gpkg"
        assert main([use, str(town), *args, "-o", str(out), "--seed", "0", "-q", "--overwrite"]) == 0, (use, defect)
        assert "Traceback" not in capsys.readouterr().err


def test_a_fault_inside_a_study_is_one_line_naming_the_study_the_analysis_and_the_cause(tmp_path, monkeypatch,
                                                                                          capsys):
    from shapely.errors import GEOSException

    from urbangng.domains import bikepaths

    def broken(self, lines):
        raise GEOSException("IllegalArgumentException: point array must contain 0 or >1 elements")

    monkeypatch.setattr(bikepaths._Raster, "covered_area", broken)
    town = layers.write_osm_town(tmp_path)
    case = tmp_path / "study.toml"
    case.write_text(f'[study]\nname = "Lisbon"\noutput = "out.gpkg"\nseed = 0\n[inputs.town]\npath = "{town.name}"\n'
                    '[[analyses]]\ntype = "wifi"\ninput = "town"\nradius_m = 80\n'
                    '[[analyses]]\ntype = "bikepaths"\ninput = "town"\nn_nodes = 5\n', encoding="utf-8")
    from urbangng.faces.casestudy import run_case

    with pytest.raises(AnalysisFailedError) as info:
        run_case(case)
    assert str(info.value) == ("study 'Lisbon', analyses[2] (bikepaths) failed: GEOSException: "
                               "IllegalArgumentException: point array must contain 0 or >1 elements")
    assert isinstance(info.value.__cause__, GEOSException) and not (tmp_path / "out.gpkg").exists()
    assert main(["run", str(case), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "analyses[2] (bikepaths) failed" in err
    assert main(["run", str(case), "-q", "-v"]) == 2
    assert "Traceback" in capsys.readouterr().err  # -v: the cause, for a bug report


@pytest.mark.slow
def test_a_batch_reports_a_fault_in_one_line_with_its_seconds_and_an_unchanged_case_its_metrics(tmp_path,
                                                                                                   monkeypatch):
    from distributed import Client, LocalCluster

    from urbangng.domains import bikepaths
    from urbangng.faces.batch import run_batch

    town = layers.write_osm_town(tmp_path)
    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text(f'[study]\nname = "good"\noutput = "good.gpkg"\nseed = 0\n[inputs.town]\npath = "{town.name}"\n'
                    '[[analyses]]\ntype = "wifi"\ninput = "town"\nradius_m = 80\n', encoding="utf-8")
    bad.write_text(f'[study]\nname = "bad"\noutput = "bad.gpkg"\nseed = 0\n[inputs.town]\npath = "{town.name}"\n'
                   '[[analyses]]\ntype = "bikepaths"\ninput = "town"\nn_nodes = 5\n', encoding="utf-8")

    def broken(self, lines):
        raise RuntimeError("a fault deep in a library")

    monkeypatch.setattr(bikepaths._Raster, "covered_area", broken)
    # Workers in this process (threads), so that the fault is theirs too.
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster, \
            Client(cluster):
        first = run_batch([good, bad], scheduler=cluster.scheduler_address, summary=tmp_path / "a.gpkg")
        done, failed = first.outcomes
        assert done.status == "done" and failed.status == "failed"
        assert failed.error == "study 'bad', analyses[1] (bikepaths) failed: RuntimeError: a fault deep in a library"
        assert failed.seconds > 0  # how long it ran before it stopped
        again = run_batch([good], scheduler=cluster.scheduler_address, summary=tmp_path / "new.gpkg")
    unchanged = again.outcomes[0]
    assert unchanged.status == "unchanged"
    assert unchanged.metrics == done.metrics and unchanged.metrics
    assert unchanged.seconds == pytest.approx(done.seconds, abs=0.01) and done.seconds > 0
    summary = pyogrio.read_dataframe(tmp_path / "new.gpkg", layer="cases")
    assert summary["wifi.n_aps"].iloc[0] == done.metrics["wifi.n_aps"] and summary["seconds"].iloc[0] > 0


def test_a_fault_in_one_command_is_one_line_too(tmp_path, monkeypatch, capsys):
    from urbangng.domains import bikepaths

    def broken(self, lines):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(bikepaths._Raster, "covered_area", broken)
    town = layers.write_osm_town(tmp_path)
    assert main(["bikepaths", str(town), "-n", "5", "-o", str(tmp_path / "b.gpkg"), "-q"]) == 2
    err = capsys.readouterr().err
    assert err == "urbangng: error: bikepaths failed: ZeroDivisionError: division by zero\n"
    assert not (tmp_path / "b.gpkg").exists()


def test_a_street_of_no_length_between_two_nodes_joins_them_rather_than_cutting_the_network():
    import networkx as nx
    import shapely

    from urbangng import load_roads

    graph = nx.MultiDiGraph(crs="EPSG:32633")
    spots = {1: (450_000.0, 5_550_000.0), 2: (450_100.0, 5_550_000.0), 3: (450_100.0005, 5_550_000.0),
             4: (450_200.0, 5_550_000.0)}
    for node, (x, y) in spots.items():
        graph.add_node(node, x=x, y=y)
    for u, v in ((1, 2), (2, 3), (3, 4)):
        line = shapely.LineString([spots[u], spots[v]])
        for a, b in ((u, v), (v, u)):
            graph.add_edge(a, b, osmid=10 * u + v, highway="residential", length=line.length, geometry=line)
    roads = load_roads(graph)
    assert nx.number_weakly_connected_components(roads.graph) == 1 and roads.graph.number_of_nodes() == 3
    assert min(length for _, _, length in roads.graph.edges(data="length")) > 99
