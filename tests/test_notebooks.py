"""The planner notebooks run from a clean state, so they never rot."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_there_is_a_quickstart_and_one_notebook_per_planning_use():
    names = [p.stem for p in NOTEBOOKS]
    assert names == ["01_quickstart", "02_density", "03_acupuncture", "04_bike_paths", "05_wifi"]


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_and_draws(path, tmp_path):
    copy = tmp_path / path.name  # run where its outputs may be written
    shutil.copy(path, copy)
    notebook = nbformat.read(copy, as_version=4)
    assert all(not c.get("outputs") for c in notebook.cells if c.cell_type == "code")  # committed clean
    nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    images = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {})]
    assert images, "a notebook for planners shows at least one map"
    assert list(tmp_path.glob("*.gpkg")), "and writes its layers"
