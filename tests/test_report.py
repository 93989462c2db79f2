"""The case-study report as a planner's document: a summary first, every figure labelled, rounded and explained.

The report is rendered and checked in a real browser in ``test_report_browser.py``; these tests read its text.
"""

from __future__ import annotations

import re
import shutil
import warnings
from html.parser import HTMLParser
from pathlib import Path

import pytest
from conftest import spatial_layers

from urbangng.faces.casestudy import example, run_case
from urbangng.output.labels import LAYERS, MEASURES, format_measure, format_number, format_value

pytestmark = pytest.mark.slow


class _Text(HTMLParser):
    """The report's visible text, split where the technical details begin, and its second-level headings."""

    def __init__(self) -> None:
        super().__init__()
        self.parts: list[list[str]] = [[]]
        self.headings: list[str] = []
        self._tag: list[str] = []

    def handle_starttag(self, tag, attrs):
        self._tag.append(tag)

    def handle_endtag(self, tag):
        if self._tag:
            self._tag.pop()

    def handle_data(self, data):
        if self._tag and self._tag[-1] in ("style", "title"):
            return
        if self._tag and self._tag[-1] == "h2":
            self.headings.append(data.strip())
            if data.strip() == "Technical details":
                self.parts.append([])
        self.parts[-1].append(data)


def read(html: str) -> tuple[str, str, list[str]]:
    parser = _Text()
    parser.feed(html)
    planner, technical = (" ".join(p) for p in parser.parts)
    return planner, technical, parser.headings


@pytest.fixture(scope="module")
def examples(tmp_path_factory):
    """The three example case studies, run once: each run and the text of its report."""
    runs = {}
    for name in ("helsinki", "tenerife", "bubenec"):
        folder = tmp_path_factory.mktemp(name)
        shutil.copy(example(name), folder)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the samples' missing dwellings: warned about elsewhere
            run = run_case(folder / f"{name}.toml")
        runs[name] = (run, Path(run.paths[1]).read_text(encoding="utf-8"))
    return runs


def test_every_measure_of_the_examples_has_a_label_a_unit_and_a_meaning(examples):
    for run, _ in examples.values():
        for _, analysis in run.results:
            for key in analysis.metrics:
                assert key in MEASURES, f"{analysis.analysis.name}: measure {key!r} has no label"
                assert MEASURES[key].meaning and MEASURES[key].label
                if MEASURES[key].unit != "text":
                    format_measure(key, analysis.metrics[key])  # a known unit
            for layer in analysis.to_gdfs():
                assert layer in LAYERS, f"layer {layer!r} has no description"


def test_the_report_opens_with_a_plain_summary_and_what_to_look_at_first(examples):
    run, html = examples["helsinki"]
    planner, _, headings = read(html)
    assert headings[0] == "In short" and headings[1] == "Inputs and their sources"
    summary = planner[:planner.index("Inputs and their sources")]
    assert summary.index("This study analysed 482 buildings") < summary.index("What to look at first")
    # One headline and one pointer per analysis, each with a place to find.
    titles = ["Where density should concentrate", "Hot points for urban acupuncture",
              "A bike network along the streets", "Wi-Fi access points"]
    assert all(summary.count(t) >= 2 for t in titles)  # a headline and a pointer
    assert len(re.findall(r"\d+\.\d{5}° N, \d+\.\d{5}° E", summary)) == 4
    assert [h.split(" (")[0] for h in headings[2:6]] == [f"{i}. {t}" for i, t in enumerate(titles, start=1)]
    assert "CRS EPSG:32635 (WGS 84 / UTM zone 35N)" in summary
    assert "© OpenStreetMap contributors" in planner


def test_the_baselines_are_stated_as_comparisons(examples):
    planner, _, _ = read(examples["helsinki"][1])
    r = dict(examples["helsinki"][0].results)["density"].metrics
    better = round(100 * (1 - r["load_cv"] / r["baseline_load_cv"]))
    assert f"the load is {better}% better balanced than an even spread" in planner
    assert re.search(r"\d+% shorter than an even spread \(\d+ m\)", planner)
    assert re.search(r"\d+\.\d points above an even spread \(\d+\.\d%\)", planner)  # the walking share
    assert re.search(r"it is \d+% longer and \d+% more efficient at joining every pair of key nodes", planner)
    assert re.search(r"\d+% fewer than a regular hexagonal layout over the whole study area \(\d+\)", planner)
    assert re.search(r"1\.\d times an even share \(37\.5%\)", planner)  # the top 3 of 8 hot points


def test_no_raw_name_or_unrounded_number_before_the_technical_details(examples):
    for name, (run, html) in examples.items():
        planner, technical, _ = read(html)
        names = {key for _, a in run.results for key in a.metrics if "_" in key}
        assert names and not {n for n in names if re.search(rf"\b{n}\b", planner)}, name
        assert names <= {n for n in names if n in technical}  # the names are there, for the Python user
        bare = re.sub(r"\d+\.\d+° [NSEW]|longitude [-\d., to]+|latitude [-\d., to]+", "", planner)
        assert not re.search(r"\d\.\d{5,}|\d[eE][+-]\d", bare), name  # no 0.39790225, no 1.398e+06
        assert "1.49 million m² of floor area" in read(examples["helsinki"][1])[0]


def test_every_figure_has_a_value_and_a_meaning(examples):
    for _, (run, _) in examples.items():
        for _, analysis in run.results:
            findings = analysis.findings()
            assert findings.headline and findings.look_first and len(findings.figures) >= 3
            for figure in findings.figures:
                assert figure.label and figure.value and figure.meaning, figure
                assert "nan" not in figure.value and "None" not in figure.value


def test_each_analysis_lists_the_layers_it_wrote_with_their_counts(examples):
    run, html = examples["tenerife"]
    layers = spatial_layers(run.paths[0])
    planner, _, _ = read(html)
    aps = len(dict(run.results)["wifi"].result.aps)
    nodes = len(dict(run.results)["density"].result.nodes)  # 12 asked, less those merged into a neighbour
    for layer, count in (("density_nodes", nodes), ("hotspots", 8), ("wifi_aps", aps)):
        assert layer in layers
        assert re.search(rf"{layer}\s+{count}\s+the ", planner), layer


def run_text(tmp_path: Path, text: str) -> tuple[object, str]:
    """Run a case study written here; its run and the planner's part of its report."""
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = run_case(path, overwrite=True)
    return run, Path(run.paths[1]).read_text(encoding="utf-8")


def section(planner: str, number: int) -> str:
    """The text of analysis ``number``'s page."""
    return planner.split(f" {number}. ", 1)[-1].split(f" {number + 1}. ", 1)[0]


VARIANTS = """
[study]
output = "out.gpkg"
seed = 1

[inputs.homes]
dataset = "catastro-tenerife"
kind = "buildings"

[inputs.streets]
path = "{leeds}"
kind = "roads"

[inputs.centre]
dataset = "helsinki"
kind = "roads"

[[analyses]]
type = "simplify"
input = "homes"
n_nodes = 40
evaluate = false

[[analyses]]
type = "density"
input = "homes"
n_nodes = 6
weight = "none"
balance = false

[[analyses]]
type = "density"
input = "homes"
n_nodes = 12
weight = "dwellings"

[[analyses]]
type = "hotspots"
input = "homes"
n_points = 5
gi_star = false

[[analyses]]
type = "hotspots"
input = "homes"
n_points = 3
value = "dwellings"

[[analyses]]
type = "bikepaths"
input = "streets"
n_nodes = 10
link = "mst"

[[analyses]]
type = "bikepaths"
input = "centre"
n_nodes = 20
max_link_m = 150

[[analyses]]
type = "wifi"
input = "homes"
radius_m = 120
n_aps = 5

[[analyses]]
type = "wifi"
input = "homes"
radius_m = 250
n_aps = 5
capacity = 30

[[analyses]]
type = "wifi"
input = "homes"
radius_m = 2000
"""


def test_the_findings_of_every_variant_of_each_use(tmp_path):
    data = Path(__file__).resolve().parents[1] / "data_samples"
    run, html = run_text(tmp_path, VARIANTS.format(leeds=(data / "leeds-its.osm.pbf").as_posix()))
    planner, _, headings = read(html)
    assert [h.split(" (")[0] for h in headings[2:12]] == [
        "1. The simplified mesh", "2. Where density should concentrate", "3. Where density should concentrate",
        "4. Hot points for urban acupuncture", "5. Hot points for urban acupuncture",
        "6. A bike network along the streets", "7. A bike network along the streets", "8. Wi-Fi access points",
        "9. Wi-Fi access points", "10. Wi-Fi access points"]
    summary = planner[:planner.index("Inputs and their sources")]
    # A repeated analysis is told apart by its name, and its layers are named as they were written.
    assert "Where density should concentrate (density_2)." in summary
    assert "The nodes are in the layer density_nodes_2 (rank 1 serves the most)" in summary
    assert "in the layer wifi_aps_3, the ground they reach in wifi_coverage_3" in summary
    assert "Its quality was not measured" in section(planner, 1)
    unbalanced = section(planner, 2)
    assert "6 nodes where buildings should concentrate" in unbalanced  # unweighted: the buildings themselves
    assert "(GNG2D's nodes as trained, not balanced)" in unbalanced
    assert "Gi* finds" not in section(planner, 4) and "hot cluster" not in section(planner, 4)  # no check ran
    assert "did not run" not in section(planner, 4)  # and none was asked for (gi_star = false)
    three = section(planner, 5)
    assert "The hottest draws" in three and "The top 3 draw" not in three  # the top 3 of 3 is all of them
    tree = section(planner, 6)
    assert "The links follow the shortest tree joining the key nodes" in tree
    assert re.search(r"(longer|shorter) than GNG2D's mesh", tree)  # the tree against the other rules
    assert "No link could be made between the 20 key nodes" in section(planner, 7)
    assert "with no link between them" in section(planner, 7)  # the map's caption shows no link either
    assert "5 access points of 120 m reach cover" in section(planner, 8)
    capacity = section(planner, 9)
    assert re.search(r"each with a capacity of 30 dwellings, serve \d+\.\d% of the dwellings within their capacity "
                     r"\(the target was 95%: not met\)", capacity)
    assert re.search(r"\d access points are over capacity, the busiest at \d\.\d times it", capacity)
    assert re.search(r"A regular layout of about \d+ would reach the whole study area\.", capacity)  # no saving
    assert re.search(r"Largest load \d+ dwellings \d\.\d times the capacity", capacity)
    assert "1 access point of 2,000 m reach covers" in section(planner, 10)
    # An empty network has no extent: the study's stays a number.
    assert "nan" not in summary and "inf" not in summary


def test_parcels_an_estimate_and_a_mesh_are_called_what_they_are(tmp_path):
    _, html = run_text(tmp_path, """
[study]
output = "out.gpkg"
seed = 0

[inputs.plots]
dataset = "bubenec"
layer = "plots"
kind = "parcels"

[inputs.houses]
dataset = "bubenec"
layer = "buildings"
kind = "buildings"

[[analyses]]
type = "mesh"
input = "plots"

[[analyses]]
type = "density"
input = "plots"
n_nodes = 8

[[analyses]]
type = "wifi"
input = "houses"
radius_m = 60
""")
    planner, _, headings = read(html)
    assert headings[2].startswith("1. The triangle mesh")
    assert re.search(r"The parcels were triangulated into a mesh of [\d,]+ vertices and [\d,]+ triangles covering",
                     planner)
    assert "8 nodes where parcel area should concentrate, over 407 parcels" in planner  # weighted by area_m2
    assert "The parcels (light grey) under the catchments" in planner
    # Bubeneč's buildings carry no dwelling count: every dwelling figure is an estimate, and says so.
    assert re.search(r"The dwellings of 144 of the 144 buildings are estimated by their use and floor area", planner)


@pytest.mark.parametrize(("value", "unit", "text"), [
    (0.8691946, "share", "86.9%"), (1.0, "share", "100%"), (0.99996, "share", ">99.9%"), (0.0004, "share", "0.04%"),
    (47.92, "m", "48 m"), (7.349, "m", "7.3 m"), (1363147.7, "m2", "1.36 km²"), (344265.9, "m2", "34.4 ha"),
    (180.19, "m2", "180 m²"), (11.877, "km", "11.9 km"), (0.39790225, "ratio", "0.40"), (1196, "count", "1,196"),
    (True, "yes/no", "yes"), (71.5, "weight", "71.5 features"), (float("nan"), "m", "not available"),
    (None, "m", "not measured"), (1.7e-16, "share", "<0.01%"), (0.0, "share", "0%"), (-0.004, "ratio", "0.00"),
    (9.96, "m", "10 m"), (0.04, "km", "40 m"), (999_999.0, "m2", "1.00 km²"), (9_999.6, "m2", "1.0 ha"),
])
def test_values_are_rounded_for_their_unit(value, unit, text):
    assert format_value(value, unit) == text


def test_numbers_are_rounded_for_a_reader():
    assert [format_number(x) for x in (1397534.9, 999_999.9, 39142.04, 298.0, 47.9, 0.0046, 1e-12)] == [
        "1.40 million", "1.00 million", "39,142", "298", "47.9", "0.0046", "<0.001"]
    assert format_measure("max_load", 84423.4, weight="floor_area_m2") == "84,423 m² of floor area"
    assert format_measure("mean_load", 3.5, weight="population") == "3.5 population"  # the column names its unit


def test_comparisons_say_which_way_and_how_far():
    from urbangng.analyses.wording import change_words, compared_with, share_against

    even = "an even spread"
    assert compared_with(0.19, 0.59, "better balanced", "less balanced", even, lower_is_better=True) == (
        "68% better balanced than an even spread")
    assert compared_with(0.8, 0.5, "better balanced", "less balanced", even, lower_is_better=True) == (
        "60% less balanced than an even spread")
    assert compared_with(11.9, 8.0, "longer", "shorter", "the tree", lower_is_better=False) == (
        "49% longer than the tree")
    assert compared_with(1.0, 1.002, "longer", "shorter", "the tree", lower_is_better=False) == "the same as the tree"
    assert change_words(3.0, 0.0, "more", "less", lower_is_better=False) == "more"  # no percentage of nothing
    assert change_words(0.0, 0.0, "more", "less", lower_is_better=False) == ""
    assert share_against(0.869, 0.805, even) == "6.4 points above an even spread (80.5%)"
    assert share_against(0.5, 0.75, even) == "25.0 points below an even spread (75%)"


def test_a_gi_check_that_could_not_run_is_said_so(examples):
    from dataclasses import replace

    run = dict(examples["tenerife"][0].results)["hotspots"]
    metrics = {k: v for k, v in run.result.metrics.items() if not k.startswith("gi_")}  # as without esda
    without = replace(run, result=replace(run.result, metrics=metrics, gi_cells=None))
    assert 'it needs esda (pip install "urbangng[stats]")' in without.findings().headline
