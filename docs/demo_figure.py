"""Draw docs/demo.png, the README's picture: the layers `urbangng demo` writes, on one map.

urbangng demo --out urbangng-demo && python docs/demo_figure.py urbangng-demo/helsinki.gpkg
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pyogrio  # noqa: E402

from urbangng import datasets, load_buildings
from urbangng.output import palette  # noqa: E402


def main(gpkg: str) -> None:
    """Buildings, the bike network, density catchments and nodes, hot points and Wi-Fi access points."""
    layers = {name: pyogrio.read_dataframe(gpkg, layer=name) for name in
              ("density_catchments", "density_nodes", "hotspots", "bike_network", "wifi_aps", "wifi_coverage")}
    buildings = load_buildings(datasets.get_path("helsinki")).to_crs(layers["density_nodes"].crs)
    fig, ax = plt.subplots(figsize=(8, 6.4))
    layers["wifi_coverage"].plot(ax=ax, color=palette.COVERAGE, alpha=0.25, linewidth=0)
    layers["density_catchments"].boundary.plot(ax=ax, color="#999999", linewidth=0.6)
    buildings.plot(ax=ax, color="#bbbbbb", linewidth=0)
    layers["bike_network"].plot(ax=ax, color=palette.SIMPLIFIED, linewidth=1.6, label="bike network")
    layers["wifi_aps"].plot(ax=ax, color=palette.COVERAGE, markersize=10, label="Wi-Fi access points")
    layers["density_nodes"].plot(ax=ax, color=palette.NODES, markersize=60, marker="o", label="density nodes",
                                 edgecolor="white")
    layers["hotspots"].plot(ax=ax, color="black", markersize=90, marker="*", label="hot points")
    ax.set_axis_off()
    ax.legend(loc="center left", bbox_to_anchor=(0.98, 0.5), frameon=False, fontsize=9)
    ax.set_title("urbangng demo: central Helsinki (OpenStreetMap, ODbL)", fontsize=11)
    fig.tight_layout()
    fig.savefig(Path(__file__).resolve().parent / "demo.png", dpi=80)


if __name__ == "__main__":
    main(sys.argv[1])
