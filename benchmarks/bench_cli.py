"""How fast the command line answers: ``urbangng --help`` and one analysis's ``--help``, as fresh processes.

Measures, asserts nothing. The median of 7 runs after a warm-up (the
filesystem cache and Python's bytecode cache), on this machine. Target
(issue: lazy imports): ``urbangng --help`` in under 0.5 s. Results in
benchmarks/results/bench_cli.json.

    python benchmarks/bench_cli.py
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import timed  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
COMMANDS = {
    "urbangng --help": ["--help"],
    "urbangng density --help": ["density", "--help"],
    "urbangng datasets": ["datasets"],
}


def main() -> None:
    report = {"machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
              "repeat": 7, "median_s": {}}
    for name, args in COMMANDS.items():
        def job(args=args):
            subprocess.run([sys.executable, "-m", "urbangng.faces.cli", *args], check=True, stdout=subprocess.DEVNULL)
        _, median, runs = timed(job, repeat=7)
        report["median_s"][name] = round(median, 3)
        print(f"{name:28s} median {median:.3f} s (runs {', '.join(f'{t:.3f}' for t in runs)})")
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_cli.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
