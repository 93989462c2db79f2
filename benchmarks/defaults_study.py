"""The measurements behind GNG2D's default steps and budget (a first, small study).

Quantization error (KD-tree, all points) of GNG2D against the training budget,
for a few step sizes and both schedules, on the clustered synthetic city of
bench_gng.py and on the bundled Bubeneč parcels. Budgets are in signals per
node, so the figures carry over between M. Writes
benchmarks/results/defaults_study.csv. The full parameter study (epoch length,
IoU, more inputs) is a separate benchmark.

    python benchmarks/defaults_study.py
"""

from __future__ import annotations

import csv
import itertools
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_gng import clustered_points  # noqa: E402

from urbangng import GNG2D, TriangleMesh, datasets, read_layer, to_metric  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "defaults_study.csv"


def inputs() -> dict[str, tuple[np.ndarray, int]]:
    parcels = to_metric(read_layer(datasets.get_path("bubenec"), layer="plots"))
    mesh = TriangleMesh.from_geometries(parcels)
    return {
        "clustered-100k/M=1000": (clustered_points(100_000), 1000),
        "bubenec-plots/M=200": (mesh.points, 200),
    }


def main() -> None:
    rows = []
    steps = [(0.02, 0.002), (0.05, 0.005), (0.1, 0.01), (0.05, 0.0005), (0.05, 0.02)]
    budgets = [100, 300, 1000, 3000]  # signals per node
    for (name, (points, m)), (ew, en), schedule, per_node in itertools.product(
        inputs().items(), steps, ("constant", "exponential"), budgets
    ):
        qes = [
            GNG2D(m, eps_winner=ew, eps_neighbor=en, n_iter=per_node * m, schedule=schedule, random_state=s)
            .fit(points)
            .quantization_error(points)
            for s in range(3)
        ]
        row = dict(input=name, eps_winner=ew, eps_neighbor=en, schedule=schedule,
                   signals_per_node=per_node, qe_m2=statistics.median(qes))
        rows.append(row)
        print(row, flush=True)
    OUT.parent.mkdir(exist_ok=True)
    with OUT.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
