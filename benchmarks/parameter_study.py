"""The parameter study behind GNG2D's defaults: error and shape against the training budget.

For each input (bundled samples and synthetic cities of several sizes, at
M = N/20) GNG2D is trained with budgets of 100 .. 10,000 signals per node,
varying one thing at a time around the defaults of the time (CENTRE):

- the step pair (eps_winner, eps_neighbor), with epoch_length = 100 * M;
- epoch_length (10, 100 and 1000 * M), with steps 0.1 / 0.01;
- init ("spread" and "sample"), with steps 0.1 / 0.01.

Each run is measured by its quantization error (mean squared distance from
every vertex to its nearest node) and by the area IoU of the paper's
reconstruction with the original mesh; the median of three seeds is kept.
Writes benchmarks/results/parameter_study.csv and docs/parameter_study.png, and
prints the budget each setting needs to come within 1% of the input's converged
error (the lowest error any run reached).

    python benchmarks/parameter_study.py
    python benchmarks/parameter_study.py --report     # figure and summary from the CSV
"""

from __future__ import annotations

import argparse
import csv
import statistics
from pathlib import Path

import numpy as np

import urbangng as ug
from urbangng import datasets
from urbangng.metrics import area_iou, covered_region, quantization_error

ROOT = Path(__file__).resolve().parent.parent
CSV = ROOT / "benchmarks" / "results" / "parameter_study.csv"
PNG = ROOT / "docs" / "parameter_study.png"
BUDGETS = (100, 300, 1000, 3000, 10000)  # signals per node
SEEDS = (0, 1, 2)
# Centre of the one-at-a-time design: the defaults before this study (steps 0.1 / 0.01).
CENTRE = {"eps_winner": 0.1, "eps_neighbor": 0.01, "epoch_per_node": 100, "init": "spread"}
CHOSEN = "eps 0.1 / 0.001"  # the step pair the study chose as the default
STEPS = [(0.05, 0.005), (0.1, 0.01), (0.2, 0.02), (0.1, 0.001), (0.1, 0.03)]
EPOCHS = (10, 100, 1000)  # epoch_length per node


def inputs() -> dict[str, ug.TriangleMesh]:
    get = datasets.get_path
    return {
        "bubenec plots": ug.mesh_from(ug.load_parcels(get("bubenec"), layer="plots"), points="vertices"),
        "helsinki roads": ug.mesh_from(ug.load_roads(get("helsinki"))),
        "synthetic 10,000": ug.mesh_from(datasets.synthetic_city(10_000, seed=0)),
        "synthetic 100,000": ug.mesh_from(datasets.synthetic_city(100_000, seed=0)),
    }


def settings() -> list[dict]:
    out = [dict(CENTRE, eps_winner=ew, eps_neighbor=en, varied="steps") for ew, en in STEPS]
    out += [dict(CENTRE, epoch_per_node=e, varied="epoch_length") for e in EPOCHS if e != CENTRE["epoch_per_node"]]
    out += [dict(CENTRE, init="sample", varied="init")]
    return out


def run() -> None:
    rows = []
    for label, mesh in inputs().items():
        m = mesh.n_vertices // 20
        region = covered_region(mesh)
        for s in settings():
            for per_node in BUDGETS:
                qe, iou = [], []
                for seed in SEEDS:
                    result = ug.simplify(
                        mesh, m, random_state=seed, eps_winner=s["eps_winner"], eps_neighbor=s["eps_neighbor"],
                        epoch_length=s["epoch_per_node"] * m, n_iter=per_node * m, init=s["init"],
                    )
                    qe.append(quantization_error(mesh.points, result.nodes))
                    iou.append(area_iou(region, covered_region(result.simplified)))
                row = {"input": label, "n": mesh.n_vertices, "m": m, **s, "signals_per_node": per_node,
                       "qe_m2": statistics.median(qe), "iou": statistics.median(iou)}
                rows.append(row)
                print(row, flush=True)
    CSV.parent.mkdir(exist_ok=True)
    with CSV.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    report()


def _label(r) -> str:
    if r["varied"] == "steps":
        return f"eps {r['eps_winner']:g} / {r['eps_neighbor']:g}"
    if r["varied"] == "epoch_length":
        return f"λ = {r['epoch_per_node']:g}·M"
    return f"init {r['init']}"


def report() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    df = pd.read_csv(CSV)
    df["setting"] = [_label(r) for _, r in df.iterrows()]
    df["converged"] = df.groupby("input")["qe_m2"].transform("min")
    df["qe_rel"] = df.qe_m2 / df.converged
    inputs_ = list(dict.fromkeys(df.input))
    settings_ = list(dict.fromkeys(df.setting))
    colours = dict(zip(settings_, plt.cm.tab10(np.arange(len(settings_))), strict=True))
    fig, axes = plt.subplots(2, len(inputs_), figsize=(4.2 * len(inputs_), 7.5), sharex=True)
    for j, name in enumerate(inputs_):
        part = df[df.input == name]
        for setting, g in part.groupby("setting", sort=False):
            style = {"lw": 2.5} if setting == CHOSEN else {"lw": 1.0}
            axes[0, j].plot(g.signals_per_node, g.qe_rel, marker="o", ms=3, color=colours[setting], label=setting,
                            **style)
            axes[1, j].plot(g.signals_per_node, g.iou, marker="o", ms=3, color=colours[setting], **style)
        axes[0, j].axhline(1.01, color="grey", lw=0.6, ls="--")
        axes[0, j].set_title(f"{name} (N = {part.n.iloc[0]:,}, M = {part.m.iloc[0]:,})", fontsize=9)
        axes[0, j].set_xscale("log")
        axes[0, j].set_ylim(0.98, 1.6)
        axes[1, j].set_xlabel("signals per node (n_iter / M)")
    axes[0, 0].set_ylabel("quantization error / converged")
    axes[1, 0].set_ylabel("area IoU, paper reconstruction")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"GNG2D parameter study (benchmarks/parameter_study.py); thick: {CHOSEN}, the default; "
                 "dashed: 1% above converged")
    fig.tight_layout()
    PNG.parent.mkdir(exist_ok=True)
    fig.savefig(PNG, dpi=110)
    print(f"figure: {PNG}")
    print("\nsmallest budget within 1% of the converged error (signals per node; '-' = not reached):")
    table = {}
    for (name, setting), g in df.groupby(["input", "setting"], sort=False):
        ok = g[g.qe_rel <= 1.01].signals_per_node
        table.setdefault(setting, {})[name] = str(int(ok.min())) if len(ok) else "-"
    print("| setting | " + " | ".join(inputs_) + " |")
    print("|---|" + "---|" * len(inputs_))
    for setting in settings_:
        print(f"| {setting} | " + " | ".join(table[setting].get(n, "") for n in inputs_) + " |")
    print(f"\nquantization error relative to converged, and IoU, per budget ({CHOSEN}):")
    d = df[df.setting == CHOSEN]
    print("| input | " + " | ".join(f"{b}/node" for b in BUDGETS) + " |")
    print("|---|" + "---|" * len(BUDGETS))
    for name in inputs_:
        g = d[d.input == name].set_index("signals_per_node")
        print(f"| {name} | " + " | ".join(f"{g.qe_rel[b]:.3f} ({g.iou[b]:.3f})" for b in BUDGETS) + " |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--report", action="store_true", help="only rebuild the figure and tables from the CSV")
    if p.parse_args().report:
        report()
    else:
        run()


if __name__ == "__main__":
    main()
