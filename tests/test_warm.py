"""``urbangng warm``: after it, a new process of the same install compiles nothing, and ``--if-needed`` is free."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.slow

#: A planner's runs in a fresh process: which of urbangng's kernels it compiled, and which it found in the cache.
RUNS = textwrap.dedent('''
    import json
    import sys

    from numba.core.registry import CPUDispatcher

    import urbangng as ug
    from urbangng import datasets
    from urbangng.analyses.registry import run_analysis

    buildings = ug.load_buildings(datasets.get_path("catastro-tenerife"))
    run_analysis("simplify", buildings, kind="buildings", n_nodes=50, random_state=1)
    run_analysis("wifi", buildings, kind="buildings", radius_m=80, random_state=1)
    compiled, cached = [], []
    for name, module in list(sys.modules.items()):
        for attr, obj in list(vars(module).items()) if name.startswith("urbangng") else []:
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                if obj.stats.cache_misses:
                    compiled.append(f"{name}.{attr}")
                if obj.stats.cache_hits:
                    cached.append(f"{name}.{attr}")
    print(json.dumps({"compiled": sorted(set(compiled)), "cached": sorted(set(cached))}))
''')


def _cli(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "urbangng.faces.cli", *args], capture_output=True, text=True,
                          env=env, timeout=900)


def test_after_warm_a_new_process_compiles_nothing(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}  # an empty cache, as after an install
    first = _cli("warm", env=env)
    assert first.returncode == 0, first.stderr
    assert "every kernel compiled" in first.stdout and str(tmp_path / "numba") in first.stdout
    again = _cli("warm", "--if-needed", env=env)
    assert again.returncode == 0 and "already warm" in again.stdout
    runs = subprocess.run([sys.executable, "-c", RUNS], capture_output=True, text=True, env=env, timeout=900)
    assert runs.returncode == 0, runs.stderr[-2000:]
    seen = json.loads(runs.stdout.strip().splitlines()[-1])
    assert seen["compiled"] == []
    assert "urbangng.gng._kernels.train_segment" in seen["cached"]
    assert "urbangng.domains._covering._fewest" in seen["cached"]
