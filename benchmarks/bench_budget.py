"""The budget by convergence (``n_iter="auto"``) against today's fixed default, with the command line's polish.

For every input of ``compare.py`` (the bundled samples and synthetic cities) at M = N/20 and N/100, GNG2D
trains with the fixed default (``n_iter=None``: 3000 signals per node) and with ``n_iter="auto"``, both
followed by the command line's polish (``lloyd_iter=5``), for three seeds. Each row gives the median over
the seeds of the final quantization error of auto relative to the fixed default's (same seed), the signals
per node auto trained, and the fit's time (start, training and polish) of each. Measures, asserts nothing.

    python benchmarks/bench_budget.py              # up to N = 100,000
    python benchmarks/bench_budget.py --max-n 1000000

Writes benchmarks/results/bench_budget.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import machine  # noqa: E402
from compare import inputs  # noqa: E402

from urbangng import GNG2D  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
SEEDS = (0, 1, 2)
LLOYD = 5


def fit(mesh, m: int, seed: int, n_iter) -> tuple[GNG2D, float]:
    start = time.perf_counter()
    model = GNG2D(m, random_state=seed, n_iter=n_iter, lloyd_iter=LLOYD).fit(mesh.points, sample_weight=mesh.weights)
    return model, time.perf_counter() - start


def row(mesh, m: int) -> dict:
    ratios, per_node, t_auto, t_fixed = [], [], [], []
    for seed in SEEDS:
        fixed, tf = fit(mesh, m, seed, None)
        auto, ta = fit(mesh, m, seed, "auto")
        # The weighted error where the mesh has weights, as the training optimises it.
        err = [np.average(np.square(_nearest(model.nodes_, mesh.points)), weights=mesh.weights)
               for model in (auto, fixed)]
        ratios.append(err[0] / err[1])
        per_node.append(auto.n_iter_ / m)
        t_auto.append(ta)
        t_fixed.append(tf)
    med = statistics.median
    return {"error_auto_over_fixed": round(med(ratios), 4), "error_range": [round(min(ratios), 4),
            round(max(ratios), 4)], "signals_per_node_auto": med(per_node), "seconds_auto": round(med(t_auto), 3),
            "seconds_fixed": round(med(t_fixed), 3)}


def _nearest(nodes, points):
    from scipy.spatial import cKDTree

    return cKDTree(nodes).query(points, workers=-1)[0]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--max-n", type=int, default=100_000)
    args = p.parse_args()
    GNG2D(5, lloyd_iter=1, n_iter="auto").fit(np.random.default_rng(0).random((500, 2)))  # compile first
    report = {"machine": machine(), "lloyd_iter": LLOYD, "seeds": list(SEEDS), "rows": []}
    for label, build in inputs(args.max_n).items():
        mesh = build()
        for divisor in (20, 100):
            m = mesh.n_vertices // divisor
            if m < 10 or (mesh.n_vertices >= 1_000_000 and divisor == 20):
                continue  # too few nodes; 50,000 nodes on a million points: minutes per seed
            r = {"input": label, "n": mesh.n_vertices, "m": m, **row(mesh, m)}
            report["rows"].append(r)
            print(f"{label:28s} M={m:>6,}: auto/fixed error {r['error_auto_over_fixed']:.4f} "
                  f"({r['error_range'][0]:.4f}-{r['error_range'][1]:.4f}), {r['signals_per_node_auto']:.0f} "
                  f"signals/node, {r['seconds_auto']:.2f} s against {r['seconds_fixed']:.2f} s", flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_budget.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
