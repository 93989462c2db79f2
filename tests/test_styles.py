"""Default QGIS styles: in the GeoPackage's layer_styles table and beside GeoJSON, read back from the files."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import geopandas as gpd
import numpy as np
import pyogrio
import pytest
import shapely
from conftest import UTM33N

# Each planning use registers its layers' styles when its domain module is imported (as a run imports it):
# this file reads those styles, so it imports them itself rather than rely on another test having done so.
import urbangng.domains.acupuncture
import urbangng.domains.bikepaths
import urbangng.domains.density
import urbangng.domains.wifi  # noqa: F401
from urbangng import write_layers
from urbangng.output.styles import RULES, qml


def points(n=20, **columns):
    xy = np.random.default_rng(0).random((n, 2)) * 500
    return gpd.GeoDataFrame(columns, geometry=shapely.points(xy), crs=UTM33N)


def renderer(style: str) -> ET.Element:
    return ET.fromstring(style.split("\n", 1)[1]).find("renderer-v2")


def test_graduated_by_the_layers_field_in_five_quantile_classes():
    hot = points(score=np.linspace(0.2, 3.0, 20))
    r = renderer(qml("hotspots", hot))
    assert r.get("type") == "graduatedSymbol" and r.get("attr") == "score"
    ranges = r.find("ranges").findall("range")
    assert len(ranges) == 5
    assert float(ranges[0].get("lower")) == pytest.approx(0.2) and float(ranges[-1].get("upper")) == pytest.approx(3.0)
    assert len(r.find("symbols").findall("symbol")) == 5
    assert {s.get("type") for s in r.find("symbols")} == {"marker"}


def test_every_value_falls_in_a_class_even_the_extremes():
    values = np.random.default_rng(2).random(50) / 3  # e.g. 0.3269123999337462: no rounding may drop it
    r = renderer(qml("wifi_aps", points(50, load=values)))
    limits = [(float(x.get("lower")), float(x.get("upper"))) for x in r.find("ranges")]
    assert all(any(lo <= v <= hi for lo, hi in limits) for v in values)
    assert r.find(".//layer/prop[@k='color']") is not None  # the older form of the properties too


def test_plain_styles_where_nothing_varies_or_no_rule_applies():
    assert renderer(qml("hotspots", points(score=np.ones(20)))).get("type") == "singleSymbol"
    lines = gpd.GeoDataFrame(geometry=[shapely.LineString([(0, 0), (5, 5)])], crs=UTM33N)
    r = renderer(qml("bike_network", lines))
    width = r.find(".//Option[@name='line_width']").get("value")
    assert r.get("type") == "singleSymbol" and float(width) == RULES["bike_network"].size
    assert renderer(qml("anything", lines)).find(".//layer").get("class") == "SimpleLine"
    translucent = qml("wifi_coverage", gpd.GeoDataFrame(geometry=[shapely.box(0, 0, 1, 1)], crs=UTM33N))
    assert "<layerOpacity>0.3</layerOpacity>" in translucent


def test_geopackage_layers_carry_their_default_style(tmp_path):
    out = tmp_path / "out.gpkg"
    write_layers({"wifi_aps": points(load=np.arange(20.0)), "wifi_coverage": gpd.GeoDataFrame(
        geometry=[shapely.box(0, 0, 100, 100)], crs=UTM33N)}, out)
    styles = pyogrio.read_dataframe(out, layer="layer_styles")
    assert sorted(styles.f_table_name) == ["wifi_aps", "wifi_coverage"]
    assert styles.useAsDefault.all() and (styles.f_geometry_column == "geom").all()
    aps = styles.set_index("f_table_name").styleQML["wifi_aps"]
    assert renderer(aps).get("attr") == "load"
    # Writing another layer keeps these styles; writing one again replaces its style, never doubles it.
    write_layers({"bike_links": gpd.GeoDataFrame(geometry=[shapely.LineString([(0, 0), (9, 9)])], crs=UTM33N)}, out)
    write_layers({"wifi_aps": points(load=np.arange(20.0) * 2)}, out, overwrite=True)
    styles = pyogrio.read_dataframe(out, layer="layer_styles")
    assert sorted(styles.f_table_name) == ["bike_links", "wifi_aps", "wifi_coverage"]
    assert "upper=\"38.0\"" in styles.set_index("f_table_name").styleQML["wifi_aps"]
    # The row QGIS looks for when it opens the layer.
    default = pyogrio.read_dataframe(out, layer="layer_styles", where="f_table_schema='' AND f_table_name='wifi_aps' "
                                     "AND f_geometry_column='geom' AND useAsDefault=1")
    assert len(default) == 1


def test_geojson_gets_a_qml_sidecar(tmp_path):
    paths = write_layers({"nodes": points(weight=np.arange(20.0))}, tmp_path / "out.geojson")
    sidecar = tmp_path / "out_nodes.qml"
    assert paths == [str(tmp_path / "out_nodes.geojson")] and sidecar.exists()
    assert renderer(sidecar.read_text(encoding="utf-8")).get("attr") == "weight"
    assert not list(tmp_path.glob(".*tmp*"))


def test_every_result_explores_as_a_web_map(tmp_path):
    from urbangng import TriangleMesh, simplify
    from urbangng.output.plot import plot_convergence

    pts = np.random.default_rng(1).random((400, 2)) * 500
    result = simplify(TriangleMesh.from_points(pts, crs=UTM33N), 30, random_state=0)
    m = result.explore()
    html = tmp_path / "map.html"
    m.save(html)
    text = html.read_text(encoding="utf-8")
    assert "nodes" in text and "triangles" in text and "leaflet" in text.lower()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax = plot_convergence(result)
    assert len(ax.lines[0].get_xdata()) == len(result.model.history_) and ax.get_yscale() == "log"
    plt.close("all")


def test_maps_have_one_scale_bar_and_the_input_faint():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from urbangng import datasets, load_buildings
    from urbangng.domains import concentration_nodes
    from urbangng.output.plot import _nice_length

    result = concentration_nodes(load_buildings(datasets.get_path("bubenec"), layer="buildings"), 6, random_state=0)
    ax = result.plot()
    ax.figure.canvas.draw()  # the legend, below the map, stays inside the figure a planner saves or shows
    assert ax.figure.bbox.contains(*ax.get_legend().get_window_extent().p0)
    bars = [a for a in ax.artists if a.get_gid() == "urbangng-scale-bar"]
    assert len(bars) == 1  # drawn once, though every layer set the axes
    # A legend for every colour, and the buildings themselves underneath (one patch each), not the mesh.
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "buildings", "catchment, by what it serves", "node, sized by its share"]
    assert not ax.lines and len(ax.collections[0].get_paths()) >= len(result.buildings)
    assert _nice_length(1600) == 200 and _nice_length(430) == 50 and _nice_length(12_000) == 2000
    plt.close("all")


def test_a_mesh_and_a_simplification_are_drawn_over_their_input_with_a_legend():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from urbangng import datasets, load_parcels
    from urbangng.analyses.registry import run_analysis

    plots = load_parcels(datasets.get_path("bubenec"), layer="plots")
    for name, params, last in (("mesh", {}, "mesh: "), ("simplify", {"n_nodes": 30}, "30 nodes")):
        run = run_analysis(name, plots, kind="parcels", random_state=0, **params)
        _, ax = plt.subplots()
        run.plot(ax)
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert legend[0] == "parcels" and legend[-1].startswith(last), legend  # the parcels first, underneath
        assert len(ax.collections[0].get_paths()) >= len(plots)  # one patch per parcel at least
    plt.close("all")


def test_a_legend_says_how_the_input_is_drawn_and_can_sit_in_the_map():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from urbangng.analyses.registry import run_analysis
    from urbangng.output.plot import legend

    rng = np.random.default_rng(0)
    points = gpd.GeoDataFrame(geometry=shapely.points(rng.random((200, 2)) * 500), crs=UTM33N)
    _, ax = plt.subplots()
    run_analysis("mesh", points, kind="features").plot(ax)
    first = ax.get_legend().legend_handles[0]
    assert isinstance(first, Line2D) and first.get_marker() == "o"  # points, not a filled patch
    _, ax = plt.subplots()
    legend(ax, [("x", "fill", "red")], loc="lower left")
    ax.figure.canvas.draw()
    assert ax.bbox.contains(*ax.get_legend().get_window_extent().p0)  # in the axes, as asked
    plt.close("all")


def test_the_hot_point_map_mentions_gi_clusters_only_when_there_are_some():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from conftest import grid_centres, square_footprints

    from urbangng.domains import hotspots

    even = square_footprints(grid_centres(600.0, 25.0), size=8.0)  # the same building everywhere: no cluster
    result = hotspots(even, 8, value="floor_area_m2", random_state=0)
    assert result.gi_cells is not None and not result.gi_cells["gi_hot"].any()
    ax = result.plot()
    assert "Gi*" not in ax.get_title()
    assert "significant hot cluster (Gi*)" not in [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close("all")


def test_gi_z_classes_are_centred_on_zero():
    r = renderer(qml("gi_star_cells", gpd.GeoDataFrame({"gi_z": [-1.0, 0.5, 4.0]},
                                                       geometry=[shapely.box(i, 0, i + 1, 1) for i in range(3)],
                                                       crs=UTM33N)))
    limits = [float(x.get("lower")) for x in r.find("ranges")] + [float(r.find("ranges")[-1].get("upper"))]
    assert limits == pytest.approx([-4.0, -2.4, -0.8, 0.8, 2.4, 4.0])


def test_a_geojson_style_is_not_overwritten_without_overwrite(tmp_path):
    from urbangng import OutputExistsError

    (tmp_path / "out_nodes.qml").write_text("mine")
    with pytest.raises(OutputExistsError, match="out_nodes.qml"):
        write_layers({"nodes": points(weight=np.arange(20.0))}, tmp_path / "out.geojson")
    assert (tmp_path / "out_nodes.qml").read_text() == "mine"


def test_fields_are_shown_by_their_labels_with_units(tmp_path):
    out = tmp_path / "out.gpkg"
    write_layers({"density_catchments": gpd.GeoDataFrame(
        {"node_id": [0], "dwellings_per_ha": [12.5], "my_column": [1]}, geometry=[shapely.box(0, 0, 9, 9)],
        crs=UTM33N)}, out)
    style = pyogrio.read_dataframe(out, layer="layer_styles").styleQML[0]
    root = ET.fromstring(style.split("\n", 1)[1])
    assert "Fields" in root.get("styleCategories")  # QGIS applies the aliases with the symbology
    aliases = {a.get("field"): a.get("name") for a in root.find("aliases")}
    assert aliases == {"node_id": "Node", "dwellings_per_ha": "Dwellings per ha", "my_column": "My column"}


def test_every_field_of_the_examples_has_a_label(tmp_path):
    """No field of a planning layer falls back to its raw name."""
    import shutil

    from urbangng.faces.casestudy import example, run_case
    from urbangng.output.labels import FIELDS

    seen = set()
    for name in ("tenerife", "bubenec"):
        case = tmp_path / f"{name}.toml"
        shutil.copy(example(name), case)
        run_case(case)
        for layer, geometry in pyogrio.list_layers(case.with_suffix(".gpkg")):
            if geometry is not None:
                seen |= set(pyogrio.read_info(case.with_suffix(".gpkg"), layer=layer)["fields"])
    assert seen and not seen - set(FIELDS)


def test_geopackages_are_made_in_a_version_every_qgis_in_use_reads(tmp_path):
    import sqlite3

    out = tmp_path / "out.gpkg"
    write_layers({"wifi_aps": points(load=np.arange(20.0))}, out)
    with sqlite3.connect(out) as conn:
        assert conn.execute("PRAGMA application_id").fetchone()[0] == 0x47504B47  # "GPKG"
        assert conn.execute("PRAGMA user_version").fetchone()[0] == 10300  # 1.3: GDAL 3.6 warns on 1.4
