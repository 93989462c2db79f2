"""The long GeoPackage soak: many writers, signals, and a third-party editor on one file.

The test suite runs a bounded version (tests/test_reliability.py); this one runs
longer and in both SQLite journal modes (WAL, as QGIS leaves a GeoPackage it
edits, and the default rollback journal), then checks what the test checks:
every layer of every writer that was not signalled is there and complete (or,
where a write waited the whole lock timeout and gave up with a clear error,
absent), each write of a signalled writer is all there or not at all, every edit the third
party committed is there, its connection never failed, PRAGMA integrity_check
passes, no temporary file is left. It also times one write into a GeoPackage
that already holds a large layer, which the old copy-and-rename writer paid for
in full on every write. Results: benchmarks/results/soak_geopackage.json.

    python benchmarks/soak_geopackage.py [--writers 8] [--rounds 40] [--killed 6]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import soak  # noqa: E402

from urbangng import write_layers  # noqa: E402


def check(result: soak.SoakResult, writers: int, rounds: int) -> dict:
    expected = {f"w{w}_r{r}_{part}": rows for w in range(writers) for r in range(rounds)
                for part, rows in (("a", soak.ROWS_A), ("b", soak.ROWS_B))}
    missing = sorted(k for k, rows in expected.items() if result.layers.get(k) != rows)
    torn = []
    for w in result.killed:
        for name in {k.rsplit("_", 1)[0] for k in result.layers if k.startswith(f"w{w}_")}:
            if (result.layers.get(f"{name}_a"), result.layers.get(f"{name}_b")) != (soak.ROWS_A, soak.ROWS_B):
                torn.append(name)
    waits = np.asarray(result.seconds_per_write)
    return {
        "seconds": round(result.seconds, 2),
        "writes_committed": sum(1 for k in result.layers if k.endswith("_a")),
        "writes_that_gave_up_after_the_lock_timeout": sum(result.gave_up[w] for w in range(writers)),
        "seconds_per_write_median_p99_max": [round(float(np.median(waits)), 3),
                                             round(float(np.quantile(waits, 0.99)), 3),
                                             round(float(waits.max()), 3)],
        # A write that gave up changed nothing: its two layers are absent, and nothing else may be.
        "layers_absent": len(missing),
        "layers_lost": len(missing) - 2 * sum(result.gave_up[w] for w in range(writers)),
        "signalled_writers": {str(w): s.name for w, s in result.killed.items()},
        "writes_torn": torn,
        "third_party_edits": len(result.third_party.committed),
        "third_party_edits_lost": len(set(result.third_party.committed) - set(result.edits)),
        "third_party_errors": result.third_party.errors,
        "integrity_check": result.integrity,
        "temporary_files_left": result.leftovers,
    }


def big_file_write(rows: int) -> dict:
    """Seconds for one small write into a GeoPackage that already holds a layer of ``rows`` points."""
    import geopandas as gpd
    import shapely

    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "big.gpkg"
        xy = np.random.default_rng(0).uniform(0, 1e5, (rows, 2))
        write_layers({"big": gpd.GeoDataFrame({"v": np.arange(rows)}, geometry=shapely.points(xy), crs=32633)}, out)
        small = soak._layer(100, 0)
        times = []
        for i in range(5):
            start = time.perf_counter()
            write_layers({f"small_{i}": small}, out)
            times.append(time.perf_counter() - start)
        return {"existing_rows": rows, "file_mb": round(out.stat().st_size / 2**20, 1),
                "write_seconds_median": round(float(np.median(times)), 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--writers", type=int, default=8)
    parser.add_argument("--rounds", type=int, default=40)
    parser.add_argument("--killed", type=int, default=6)
    args = parser.parse_args()
    report = {"machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, python {platform.python_version()}",
              "writers": args.writers, "rounds": args.rounds, "killed": args.killed, "runs": {}}
    for mode in ("wal", "delete"):
        with tempfile.TemporaryDirectory() as folder:
            result = soak.soak(Path(folder), writers=args.writers, rounds=args.rounds, killed=args.killed,
                               journal_mode=mode, seed=1)
            report["runs"][mode] = check(result, args.writers, args.rounds)
            print(mode, json.dumps(report["runs"][mode]), flush=True)
    report["write_into_a_big_file"] = [big_file_write(n) for n in (10_000, 1_000_000)]
    print(json.dumps(report["write_into_a_big_file"]))
    (HERE / "results" / "soak_geopackage.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
