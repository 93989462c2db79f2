"""The outputs in a real QGIS: the layers open valid, projected, styled, with their fields' labels, and no warning.

QGIS's Python is the system's (Debian's ``python3-qgis``), not this environment's: each check runs there in a
subprocess, headless (``QT_QPA_PLATFORM=offscreen``). ``.ci/run`` installs QGIS, so in CI these never skip.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from urbangng.faces.casestudy import example, run_case

QGIS_PYTHON = shutil.which("python3", path="/usr/bin") or "/usr/bin/python3"


def _has_qgis() -> bool:
    try:
        return subprocess.run([QGIS_PYTHON, "-c", "import qgis.core"], capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


if not _has_qgis():
    if os.environ.get("CI"):
        raise RuntimeError("CI must test with QGIS: .ci/run installs qgis, python3-qgis and qgis-providers")
    pytest.skip("QGIS is not installed (apt-get install -y qgis python3-qgis qgis-providers)", allow_module_level=True)

pytestmark = pytest.mark.slow

OPEN_IN_QGIS = textwrap.dedent('''
    import json
    import sys
    from osgeo import gdal
    from qgis.core import Qgis, QgsApplication, QgsUnitTypes, QgsVectorLayer

    messages, logged = [], []
    gdal.PushErrorHandler(lambda level, number, text: messages.append(text))
    gdal.OpenEx(sys.argv[1])
    app = QgsApplication([], False)
    app.initQgis()
    QgsApplication.messageLog().messageReceived.connect(
        lambda text, tag, level: logged.append(f"{tag}: {text}") if level >= Qgis.Warning else None)
    out = {"gdal": messages, "qgis": logged, "layers": {}}
    for name in sys.argv[2:]:
        layer = QgsVectorLayer(f"{sys.argv[1]}|layername={name}", name, "ogr")
        list(layer.getFeatures())  # read every feature, as drawing them would
        out["layers"][name] = {
            "valid": layer.isValid(), "features": layer.featureCount(), "crs": layer.crs().authid(),
            "metres": layer.crs().mapUnits() == QgsUnitTypes.DistanceMeters and not layer.crs().isGeographic(),
            "renderer": layer.renderer().type(),
            "aliases": {f.name(): layer.attributeAlias(i) for i, f in enumerate(layer.fields())},
        }
    print(json.dumps(out), flush=True)
    import os
    os._exit(0)  # QGIS 3.22 can crash tearing its layers down at exit; the answer is out
''')


def open_in_qgis(gpkg, layers) -> dict:
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "XDG_RUNTIME_DIR": str(gpkg.parent)}
    proc = subprocess.run([QGIS_PYTHON, "-c", OPEN_IN_QGIS, str(gpkg), *layers], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_case_studys_layers_open_in_qgis_valid_projected_styled_and_labelled(tmp_path):
    import pyogrio

    case = tmp_path / "tenerife.toml"
    shutil.copy(example("tenerife"), case)
    run_case(case)
    gpkg = case.with_suffix(".gpkg")
    names = [n for n, g in pyogrio.list_layers(gpkg) if g is not None]
    seen = open_in_qgis(gpkg, names)
    assert not [m for m in seen["gdal"] if "partially supported" in m], seen["gdal"]  # GeoPackage 1.3
    for name in names:
        layer = seen["layers"][name]
        assert layer["valid"] and layer["metres"], name
        assert layer["features"] == len(pyogrio.read_dataframe(gpkg, layer=name)), name
        assert layer["renderer"] in ("graduatedSymbol", "singleSymbol"), name
    catchments = seen["layers"]["density_catchments"]["aliases"]
    assert catchments["dwellings_per_ha"] == "Dwellings per ha" and catchments["area_m2"] == "Area (m²)"
    assert seen["layers"]["density_nodes"]["renderer"] == "graduatedSymbol"  # our style, not QGIS's default


# ------------------------------------------------------------ GeoPackages QGIS made
MAKE_WITH_QGIS_GDAL = textwrap.dedent('''
    import sys
    from osgeo import gdal, ogr, osr

    gdal.UseExceptions()
    path, version, wkt2 = sys.argv[1], sys.argv[2], sys.argv[3] == "yes"
    ds = ogr.GetDriverByName("GPKG").CreateDataSource(path, options=[f"VERSION={version}"])
    for name, epsg, x, y in (("wells", 4326, 14.40, 50.10), *((("parcels", 3993, 50000, 50000),) if wkt2 else ())):
        srs = osr.SpatialReference()
        srs.ImportFromEPSG(epsg)
        srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
        layer = ds.CreateLayer(name, srs, ogr.wkbPoint)
        feature = ogr.Feature(layer.GetLayerDefn())
        feature.SetGeometry(ogr.CreateGeometryFromWkt(f"POINT ({x} {y})"))
        layer.CreateFeature(feature)
    ds = None
    print(gdal.__version__)
''')


@pytest.mark.parametrize("version", ["1.2", "1.3"])
@pytest.mark.parametrize("wkt2", ["no", "yes"])  # yes: a layer in Guam SPCS, which GDAL 3.6 writes in WKT2 only,
def test_layers_written_into_a_geopackage_qgis_made_open_in_qgis_without_a_warning(tmp_path, version, wkt2):
    """GDAL 3.6 (QGIS 3.22's) makes the file; Krovak East North (EPSG:5516), WKT2 only today, goes in."""
    import sqlite3

    import geopandas as gpd
    import shapely

    from urbangng import write_layers

    gpkg = tmp_path / "project.gpkg"
    made = subprocess.run([QGIS_PYTHON, "-c", MAKE_WITH_QGIS_GDAL, str(gpkg), version, wkt2], capture_output=True,
                          text=True, timeout=120)
    assert made.returncode == 0, made.stderr
    with sqlite3.connect(gpkg) as conn:
        columns = [r[1] for r in conn.execute("PRAGMA table_info(gpkg_spatial_ref_sys)")]
    assert ("definition_12_063" in columns) == (wkt2 == "yes")  # so GDAL adds the extension
    here = gpd.GeoDataFrame({"v": [1, 2]}, geometry=shapely.points([(458000, 5551000), (458500, 5551500)]),
                            crs=25833)
    write_layers({"nodes": here, "nodes_krovak": here.to_crs(5516)}, gpkg)
    with sqlite3.connect(gpkg) as conn:
        columns = [r[1] for r in conn.execute("PRAGMA table_info(gpkg_spatial_ref_sys)")]
        assert "definition_12_063" in columns  # added for Krovak when missing, and filled for every CRS
        assert conn.execute("SELECT count(*) FROM gpkg_spatial_ref_sys WHERE definition_12_063 IS NULL OR "
                            "definition_12_063 = ''").fetchone() == (0,)
    names = ["wells", "nodes", "nodes_krovak", *(["parcels"] if wkt2 == "yes" else [])]
    seen = open_in_qgis(gpkg, names)
    assert seen["gdal"] == [] and seen["qgis"] == [], seen
    assert {n: (seen["layers"][n]["valid"], seen["layers"][n]["crs"]) for n in names} == {
        "wells": (True, "EPSG:4326"), "nodes": (True, "EPSG:25833"), "nodes_krovak": (True, "EPSG:5516"),
        **({"parcels": (True, "EPSG:3993")} if wkt2 == "yes" else {})}
    assert all(seen["layers"][n]["features"] == (1 if n in ("wells", "parcels") else 2) for n in names)


# ------------------------------------------------------------ the plugin
PLUGINS = Path(__file__).resolve().parents[1] / "qgis_plugin"
# Debian 12's qgis_process wrapper passes --noversioncheck, which qgis_process refuses: the binary is called.
QGIS_PROCESS = next((p for p in ("/usr/bin/qgis_process.bin", shutil.which("qgis_process")) if p and
                     Path(p).exists()), None)


@pytest.fixture(scope="module")
def qgis_env(tmp_path_factory):
    """A QGIS profile with the plugin installed from its zip and enabled, running this environment's urbangng."""
    import zipfile

    sys.path.insert(0, str(PLUGINS))
    from make_zip import build

    home = tmp_path_factory.mktemp("qgis")
    runtime = home / "runtime"
    runtime.mkdir(mode=0o700)
    plugins = home / "profile" / "profiles" / "default" / "python" / "plugins"
    with zipfile.ZipFile(build(home / "urbangng_qgis.zip")) as zf:  # what "Install from ZIP" does
        assert {n.split("/")[0] for n in zf.namelist()} == {"urbangng_qgis"} and "urbangng_qgis/metadata.txt" in \
            zf.namelist()
        zf.extractall(plugins)
    # QGIS's embedded Python finds its home from the first python3 on the PATH: not this environment's.
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONHOME", "PYTHONPATH")}
    env |= {"PATH": "/usr/bin:/bin:/usr/sbin:/sbin", "QT_QPA_PLATFORM": "offscreen", "XDG_RUNTIME_DIR": str(runtime),
           "QGIS_CUSTOM_CONFIG_PATH": str(home / "profile"), "UG_PLUGINS": str(plugins),
           "URBANGNG_COMMAND": str(Path(sys.executable).with_name("urbangng"))}
    subprocess.run([QGIS_PROCESS, "plugins", "enable", "urbangng_qgis"], env=env, capture_output=True, timeout=300)
    # Compiled once here, as the plugin's first run would, so that no run below spends its time (or its cancel
    # timer) compiling.
    subprocess.run([env["URBANGNG_COMMAND"], "warm", "--if-needed"], capture_output=True, timeout=900, check=True)
    return env


def qgis_process(env, algorithm, **values) -> dict:
    args = [QGIS_PROCESS, "--json", "run", f"urbangng:{algorithm}", "--", *(f"{k}={v}" for k, v in values.items())]
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600)
    # QGIS 3.22 can crash tearing down after a finished run: the JSON it printed is the answer.
    start = proc.stdout.find("{")
    assert start >= 0, proc.stderr[-2000:]
    return json.loads(proc.stdout[start:])


SAMPLES = Path(__file__).resolve().parents[1] / "data_samples"
RUNS = {
    "mesh": ({"INPUT": SAMPLES / "bubenec.gpkg|layername=plots"}, {"vertices", "edges", "triangles"}),
    "simplify": ({"INPUT": SAMPLES / "bubenec.gpkg|layername=plots", "n_nodes": 60},
                 {"nodes", "edges", "triangles", "outline_vertices"}),
    "density": ({"INPUT": SAMPLES / "catastro_tenerife" / "cons.shp", "n_nodes": 8, "weight": "dwellings"},
                {"density_nodes", "density_catchments"}),
    "hotspots": ({"INPUT": SAMPLES / "catastro_tenerife" / "cons.shp", "n_points": 5, "value": "dwellings",
                  "gi_star": 2}, {"hotspots", "hotspot_areas"}),
    "bikepaths": ({"INPUT": SAMPLES / "leeds-its.osm.pbf", "n_nodes": 10}, {"bike_nodes", "bike_links",
                                                                             "bike_network"}),
    "wifi": ({"INPUT": SAMPLES / "catastro_tenerife" / "cons.shp", "radius_m": 150}, {"wifi_aps", "wifi_coverage"}),
}


@pytest.mark.parametrize("algorithm", list(RUNS))
def test_every_algorithm_runs_through_qgis_process(qgis_env, tmp_path, algorithm):
    import pyogrio

    values, layers = RUNS[algorithm]
    out = tmp_path / f"{algorithm}.gpkg"
    answer = qgis_process(qgis_env, algorithm, **values, OUTPUT=out)
    assert answer["results"]["OUTPUT"] == str(out)
    written = {n for n, g in pyogrio.list_layers(out) if g is not None}
    assert written == layers
    styles = pyogrio.read_dataframe(out, layer="layer_styles")
    assert set(styles.f_table_name) == layers  # styled as the GeoPackage carries them
    for name in layers:
        layer = pyogrio.read_dataframe(out, layer=name)
        assert len(layer) and layer.crs.is_projected and layer.crs.axis_info[0].unit_name == "metre"
    if algorithm == "density":  # as the same run in Python: 8 asked, less those merged into a neighbour
        from urbangng import load_buildings
        from urbangng.domains import concentration_nodes

        nodes = pyogrio.read_dataframe(out, layer="density_nodes")
        same = concentration_nodes(load_buildings(values["INPUT"]), 8, weight="dwellings", random_state=0).nodes
        assert len(nodes) == len(same) and nodes["dwellings"].sum() == same["dwellings"].sum() == 298
    if algorithm == "simplify":
        assert len(pyogrio.read_dataframe(out, layer="nodes")) == 60


def test_a_national_layer_s_own_columns_can_be_named_in_qgis(qgis_env, tmp_path):
    """A BD TOPO layer whose fields a municipality renamed, its .dbf UTF-8 without a .cpg: named in the form."""
    import geopandas as gpd
    import pyogrio
    import schema_layers

    written = schema_layers.write_bd_topo(tmp_path)
    renamed = gpd.read_file(written.path, encoding="utf-8").rename(columns={"NB_LOGTS": "LOGEMENTS"})
    renamed.to_file(tmp_path / "communal.shp", encoding="utf-8")
    (tmp_path / "communal.cpg").unlink()
    out = tmp_path / "density.gpkg"
    qgis_process(qgis_env, "density", INPUT=tmp_path / "communal.shp", n_nodes=4, weight="dwellings",
                 dwellings_column="LOGEMENTS", encoding="utf-8", OUTPUT=out)
    import numpy as np

    from urbangng import load_buildings

    nodes = pyogrio.read_dataframe(out, layer="density_nodes")
    named = load_buildings(tmp_path / "communal.shp", dwellings="LOGEMENTS")
    assert nodes["dwellings"].sum() == named["dwellings"].sum() != load_buildings(tmp_path / "communal.shp")[
        "dwellings"].sum()  # the column named in the form, not the estimate of every building
    assert named.loc[named["dwellings_source"] == "LOGEMENTS", "dwellings"].sum() == np.nansum(written.dwellings)


def test_a_case_study_runs_through_qgis_process(qgis_env, tmp_path):
    import pyogrio

    case = tmp_path / "bubenec.toml"
    shutil.copy(example("bubenec"), case)
    answer = qgis_process(qgis_env, "case_study", CASE=case)
    assert answer["results"]["OUTPUT"] == str(tmp_path / "bubenec.gpkg")
    assert Path(answer["results"]["REPORT"]).is_file()
    assert "density_nodes" in {n for n, g in pyogrio.list_layers(tmp_path / "bubenec.gpkg")}


def test_an_error_of_urbangng_is_the_algorithms_error_and_writes_nothing(qgis_env, tmp_path):
    out = tmp_path / "bad.gpkg"
    args = [QGIS_PROCESS, "run", "urbangng:wifi", "--", f"INPUT={SAMPLES / 'catastro_tenerife' / 'cons.shp'}",
            "radius_m=0", f"OUTPUT={out}"]
    proc = subprocess.run(args, env=qgis_env, capture_output=True, text=True, timeout=600)
    assert "urbangng: error: radius_m" in proc.stdout + proc.stderr
    assert not out.exists()


#: PyQGIS with Processing and the plugin's provider (from the folder argv[1]): what both scripts below start with.
WITH_PROVIDER = textwrap.dedent('''
    import json
    import os
    import sys

    from qgis.core import QgsApplication

    app = QgsApplication([], False)
    app.initQgis()
    sys.path.insert(0, "/usr/share/qgis/python/plugins")
    sys.path.insert(0, sys.argv[1])
    from processing.core.Processing import Processing
    Processing.initialize()
    import processing
    from urbangng_qgis.provider import UrbanGNGProvider

    provider = UrbanGNGProvider()  # kept: the registry does not keep a Python object alive
    QgsApplication.processingRegistry().addProvider(provider)
''')

PROCESSING_RUN = WITH_PROVIDER + textwrap.dedent('''
    from qgis.core import QgsProcessingContext, QgsProject

    context = QgsProcessingContext()
    context.setProject(QgsProject.instance())
    result = processing.run("urbangng:density", {"INPUT": sys.argv[2], "n_nodes": 6, "weight": "dwellings",
                                                  "OUTPUT": sys.argv[3]}, context=context)
    loads = sorted(details.name for details in context.layersToLoadOnCompletion().values())
    print(json.dumps({**{k: str(v) for k, v in result.items()}, "loads": loads}), flush=True)
    os._exit(0)
''')


def test_processing_run_in_pyqgis(qgis_env, tmp_path):
    import pyogrio

    out = tmp_path / "density.gpkg"
    proc = subprocess.run([QGIS_PYTHON, "-c", PROCESSING_RUN, qgis_env["UG_PLUGINS"], str(SAMPLES /
                           "catastro_tenerife" / "cons.shp"), str(out)], env=qgis_env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    answer = json.loads(proc.stdout.strip().splitlines()[-1])
    assert answer["OUTPUT"] == str(out)
    assert len(pyogrio.read_dataframe(out, layer="density_nodes")) == 6
    # The layers this run wrote are loaded into the project, and no other layer of the file.
    assert answer["loads"] == ["density_catchments", "density_nodes"]


PROGRESS = WITH_PROVIDER + textwrap.dedent('''
    from qgis.core import QgsProcessingFeedback

    class Watched(QgsProcessingFeedback):
        def __init__(self):
            super().__init__()
            self.values, self.texts, self.infos = [], [], []

        def setProgress(self, value):  # the plugin sets it from the thread that reads urbangng's stderr
            self.values.append(value)
            super().setProgress(value)

        def setProgressText(self, text):
            self.texts.append(text)
            super().setProgressText(text)

        def pushInfo(self, info):
            self.infos.append(info)
            super().pushInfo(info)

    feedback = Watched()
    processing.run("urbangng:simplify", {"INPUT": sys.argv[2], "n_nodes": 60, "OUTPUT": sys.argv[3]},
                   feedback=feedback)
    print(json.dumps({"values": feedback.values, "texts": feedback.texts, "infos": feedback.infos}), flush=True)
    os._exit(0)
''')


def test_the_progress_bar_follows_urbangngs_stages(qgis_env, tmp_path):
    proc = subprocess.run([QGIS_PYTHON, "-c", PROGRESS, qgis_env["UG_PLUGINS"], str(SAMPLES / "bubenec.gpkg") +
                           "|layername=plots", str(tmp_path / "s.gpkg")], env=qgis_env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    # Each stage named as it starts, in the pipeline's order; the bar moves with them, never back, to the end.
    stages = [t.removeprefix("urbangng: ") for t in seen["texts"] if t.startswith("urbangng: ")]
    assert [s for s in ("read", "mesh", "training", "polish", "reconstruction", "write") if s in stages] == \
        ["read", "mesh", "training", "polish", "reconstruction", "write"]
    assert stages.index("read") < stages.index("mesh") < stages.index("training") < stages.index("write")
    values = seen["values"]
    assert values == sorted(values) and values[-1] == 100
    assert len({v for v in values if 24 <= v <= 78}) >= 3  # the training's share moves with its signals
    assert not any(line.startswith('{"stage"') for line in seen["infos"])  # the stream stays out of the log
    # Before its first run in a session the plugin makes sure the kernels are compiled (here: they are).
    assert "warm:        already warm for this urbangng and numba" in seen["infos"]


CANCEL = WITH_PROVIDER + textwrap.dedent('''
    import threading

    from qgis.core import QgsProcessingException, QgsProcessingFeedback

    feedback = QgsProcessingFeedback()
    threading.Timer(float(sys.argv[4]), feedback.cancel).start()
    try:
        processing.run("urbangng:simplify", {"INPUT": sys.argv[2], "n_nodes": 200, "n_iter": 2000000000,
                                              "OUTPUT": sys.argv[3]}, feedback=feedback)
        said = "finished"
    except QgsProcessingException as exc:
        said = str(exc)
    print(json.dumps({"said": said}), flush=True)
    os._exit(0)
''')


def test_cancel_stops_the_run_and_leaves_nothing_half_written(qgis_env, tmp_path):
    out = tmp_path / "simplified.gpkg"
    proc = subprocess.run([QGIS_PYTHON, "-c", CANCEL, qgis_env["UG_PLUGINS"], str(SAMPLES / "bubenec.gpkg") +
                           "|layername=plots", str(out), "8"], env=qgis_env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "canceled; no output was left half-written" in json.loads(proc.stdout.strip().splitlines()[-1])["said"]
    assert list(tmp_path.iterdir()) == []  # no output, no temporary file


MISSING = textwrap.dedent('''
    import os
    import sys

    from qgis.core import QgsApplication

    app = QgsApplication([], False)
    app.initQgis()
    said = []
    QgsApplication.messageLog().messageReceived.connect(lambda text, tag, level: said.append(text))
    sys.path.insert(0, sys.argv[1])
    from urbangng_qgis.provider import UrbanGNGProvider

    provider = UrbanGNGProvider()
    QgsApplication.processingRegistry().addProvider(provider)
    print(len(provider.algorithms()), "|", " ".join(said), flush=True)
    os._exit(0)
''')


def test_without_urbangng_the_plugin_says_how_to_install_it(qgis_env):
    env = {**qgis_env, "URBANGNG_COMMAND": "/nowhere/urbangng"}
    proc = subprocess.run([QGIS_PYTHON, "-c", MISSING, qgis_env["UG_PLUGINS"]], env=env, capture_output=True,
                          text=True, timeout=300)
    count, said = proc.stdout.strip().splitlines()[-1].split("|", 1)
    assert int(count) == 0
    for platform in ("Windows", "macOS", "Linux"):
        assert f"{platform}:" in said
    assert "pip install urbangng" in said and "Processing > Providers > urbangng" in said
