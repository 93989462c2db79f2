"""The outputs in a real QGIS: the layers open valid, projected, styled, with their fields' labels, and no warning.

QGIS's Python is the system's (Debian's ``python3-qgis``), not this environment's: each check runs there in a
subprocess, headless (``QT_QPA_PLATFORM=offscreen``). ``.ci/run`` installs QGIS, so in CI these never skip.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import textwrap

import pytest

from urbangng.casestudy import example, run_case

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
    from qgis.core import QgsApplication, QgsUnitTypes, QgsVectorLayer

    messages = []
    gdal.PushErrorHandler(lambda level, number, text: messages.append(text))
    gdal.OpenEx(sys.argv[1])
    app = QgsApplication([], False)
    app.initQgis()
    out = {"gdal": messages, "layers": {}}
    for name in sys.argv[2:]:
        layer = QgsVectorLayer(f"{sys.argv[1]}|layername={name}", name, "ogr")
        out["layers"][name] = {
            "valid": layer.isValid(), "features": layer.featureCount(),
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
