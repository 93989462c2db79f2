"""A large layer converted once into GeoParquet (`urbangng convert`), and read back by the piece.

For each size N, a synthetic national building layer of N square footprints (6-25 m a side, random order,
ETRS89 / UTM 33N, three attribute columns) is written as a GeoPackage, then converted in a fresh process
(`convert_region`, the function behind `urbangng convert`), whose wall time and peak resident memory (the
whole process: Python, GDAL, pyarrow) are recorded; then the
file's footer is read (`region_info`) and a window of a hundredth of the region (`read_region`). Measures,
asserts nothing.

    python benchmarks/bench_region.py                     # N = 1,000,000 and 3,000,000
    python benchmarks/bench_region.py --sizes 200000

Writes benchmarks/results/bench_region.json.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import machine  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def write_layer(path: Path, n: int, chunk: int = 500_000) -> float:
    """N footprints over 60 x 40 km in chunks of ``chunk`` (a GeoPackage grows by appending); the seconds."""
    import geopandas as gpd
    import shapely

    start = time.perf_counter()
    rng = np.random.default_rng(0)
    for first in range(0, n, chunk):
        k = min(chunk, n - first)
        x = rng.uniform(400_000, 460_000, k)
        y = rng.uniform(5_500_000, 5_540_000, k)
        side = rng.uniform(6, 25, k)
        part = gpd.GeoDataFrame({"gml_id": [f"DE{first + i:010d}" for i in range(k)],
                                 "storeys": rng.integers(1, 8, k), "area_m2": side * side},
                                geometry=shapely.box(x, y, x + side, y + side), crs="EPSG:25833")
        part.to_file(path, layer="buildings", engine="pyogrio", append=first > 0)
    return time.perf_counter() - start


def measure(n: int, folder: Path) -> dict:
    from urbangng import read_region, region_info

    source, target = folder / f"buildings_{n}.gpkg", folder / f"region_{n}.parquet"
    row = {"features": n, "write_gpkg_s": round(write_layer(source, n), 1),
           "gpkg_mb": round(source.stat().st_size / 2**20)}
    # In a fresh process that reports the seconds of the conversion and its own peak: VmHWM (kB), which starts
    # afresh at exec, where getrusage's maxrss would count the forked parent's pages too.
    child = ("import re, sys, time; from urbangng import convert_region; t = time.perf_counter(); "
             "convert_region(sys.argv[1], sys.argv[2]); "
             "print(time.perf_counter() - t, re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read())[1])")
    done = subprocess.run([sys.executable, "-c", child, str(source), str(target)], check=True, capture_output=True,
                          text=True)
    seconds, peak = done.stdout.split()
    row["convert_s"] = round(float(seconds), 1)
    row["convert_peak_mb"] = round(int(peak) / 1024)
    row["parquet_mb"] = round(target.stat().st_size / 2**20)
    start = time.perf_counter()
    info = region_info(target)
    row["footer_s"] = round(time.perf_counter() - start, 3)
    row["row_groups"] = len(info.groups)
    x0, y0, x1, y1 = info.bounds
    window = (x0, y0, x0 + (x1 - x0) / 10, y0 + (y1 - y0) / 10)
    start = time.perf_counter()
    part = read_region(target, window)
    row["window_s"] = round(time.perf_counter() - start, 2)
    row["window_features"] = len(part)
    row["window_row_groups_read"] = int(((info.groups[:, 1] <= window[2]) & (info.groups[:, 3] >= window[0])
                                         & (info.groups[:, 2] <= window[3]) & (info.groups[:, 4] >= window[1])).sum())
    print(json.dumps(row), flush=True)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1_000_000, 3_000_000])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="urbangng-region-") as tmp:
        rows = [measure(n, Path(tmp)) for n in args.sizes]
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_region.json").write_text(json.dumps({"machine": machine(), "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
