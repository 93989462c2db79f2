"""A concurrency soak of the GeoPackage writer: many urbangng writers and a third-party editor on one file.

Used by ``tests/test_reliability.py`` (small, bounded) and by
``benchmarks/soak_geopackage.py`` (long). Run as a script, it is one writer:

    python tests/soak.py TARGET WRITER_ID ROUNDS

Each round writes two layers, ``w<id>_r<round>_a`` and ``..._b``, in one call of
:func:`urbangng.write_layers`, and prints ``done <round> <seconds>`` once they
are committed (``busy ...`` if it waited ``LOCK_TIMEOUT`` s for the lock and
gave up, changing nothing). SIGTERM and SIGHUP end it as the CLI ends (``signals_as_exceptions``).
"""

from __future__ import annotations

import os
import random
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

ROWS_A, ROWS_B = 7, 3
LOCK_TIMEOUT = 120
HERE = Path(__file__).resolve()


def _layer(n: int, seed: int):
    import geopandas as gpd
    import numpy as np
    import shapely

    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 1000, (n, 2))
    return gpd.GeoDataFrame({"v": np.arange(n)}, geometry=shapely.points(xy), crs=32633)


def writer(target: str, writer_id: int, rounds: int) -> None:
    from urbangng import OutputBusyError, write_layers
    from urbangng._support.signals import signals_as_exceptions

    with signals_as_exceptions():
        for r in range(rounds):
            name = f"w{writer_id}_r{r}"
            start = time.perf_counter()
            try:
                write_layers({f"{name}_a": _layer(ROWS_A, r), f"{name}_b": _layer(ROWS_B, r)}, target,
                             lock_timeout=LOCK_TIMEOUT)
            except OutputBusyError:  # gave up waiting, with nothing changed: counted, not fatal
                print(f"busy {r} {time.perf_counter() - start:.3f}", flush=True)
                continue
            print(f"done {r} {time.perf_counter() - start:.3f}", flush=True)


def make_target(path: Path, journal_mode: str) -> None:
    """A GeoPackage with one layer and a plain table that the third party edits."""
    from urbangng import write_layers

    write_layers({"base": _layer(5, 0)}, path)
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA journal_mode={journal_mode}")
    conn.execute("CREATE TABLE edits (id INTEGER PRIMARY KEY, note TEXT NOT NULL)")
    conn.commit()
    conn.close()


@dataclass
class ThirdParty:
    """Another program on the same file: it reads, and commits an edit, over and over, sometimes holding its lock."""

    path: Path
    committed: list[int] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    stop: threading.Event = field(default_factory=threading.Event)

    def run(self) -> None:
        rng = random.Random(1)
        conn = sqlite3.connect(self.path, timeout=120, isolation_level=None)
        i = 0
        while not self.stop.is_set():
            try:
                conn.execute("SELECT count(*) FROM gpkg_contents").fetchone()
                conn.execute("BEGIN IMMEDIATE")
                conn.execute("INSERT INTO edits (id, note) VALUES (?, ?)", (i, f"edit {i}"))
                if rng.random() < 0.2:
                    time.sleep(0.05)  # a slow edit: writers must wait, not fail
                conn.execute("COMMIT")
                self.committed.append(i)
                i += 1
            except sqlite3.Error as exc:  # a failed commit of ours would be the writer's fault
                self.errors.append(str(exc))
                if conn.in_transaction:
                    conn.execute("ROLLBACK")
            time.sleep(rng.uniform(0, 0.02))
        conn.close()


@dataclass
class SoakResult:
    finished: dict[int, int]  # writer id -> rounds it reported done
    gave_up: dict[int, int]  # writer id -> rounds that waited LOCK_TIMEOUT for the lock and changed nothing
    seconds_per_write: list[float]  # of the writes done, lock wait included
    killed: dict[int, int]  # writer id -> signal sent
    layers: dict[str, int]  # layer -> feature count
    edits: list[int]
    third_party: ThirdParty
    integrity: str
    leftovers: list[str]
    seconds: float


def soak(folder: Path, *, writers: int = 8, rounds: int = 10, killed: int = 2, journal_mode: str = "wal",
         seed: int = 0) -> SoakResult:
    """Run ``writers`` writers of ``rounds`` rounds, plus ``killed`` that get a signal at a random moment."""
    rng = random.Random(seed)
    target = folder / "soak.gpkg"
    make_target(target, journal_mode)
    party = ThirdParty(target)
    thread = threading.Thread(target=party.run, daemon=True)
    start = time.perf_counter()
    thread.start()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE.parents[1]), os.environ.get("PYTHONPATH", "")])}
    procs = {w: subprocess.Popen([sys.executable, str(HERE), str(target), str(w), str(rounds)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for w in range(writers + killed)}
    signals = {}
    for w in range(writers, writers + killed):
        proc = procs[w]
        proc.stdout.readline()  # its first round is in: the next ones are under way when the signal comes
        time.sleep(rng.uniform(0, 0.3))
        signals[w] = rng.choice([signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
        proc.send_signal(signals[w])
    finished, gave_up, seconds = {}, {}, []
    for w, proc in procs.items():
        out, err = proc.communicate(timeout=1800)
        if w < writers and proc.returncode != 0:
            raise RuntimeError(f"writer {w} failed ({proc.returncode}): {err.strip()[-2000:]}")
        lines = [line.split() for line in out.splitlines()]
        finished[w] = sum(1 for line in lines if line[0] == "done")
        gave_up[w] = sum(1 for line in lines if line[0] == "busy")
        seconds += [float(line[2]) for line in lines if line[0] == "done"]
    party.stop.set()
    thread.join()
    conn = sqlite3.connect(target)
    layers = {name: conn.execute(f'SELECT count(*) FROM "{name}"').fetchone()[0]
              for (name,) in conn.execute("SELECT table_name FROM gpkg_contents WHERE data_type = 'features'")}
    edits = [row[0] for row in conn.execute("SELECT id FROM edits ORDER BY id")]
    integrity = conn.execute("PRAGMA integrity_check").fetchone()[0]
    conn.close()
    leftovers = sorted(p.name for p in folder.iterdir() if p.name.startswith(".urbangng-"))
    return SoakResult(finished, gave_up, seconds, signals, layers, edits, party, integrity, leftovers,
                      time.perf_counter() - start)


if __name__ == "__main__":
    writer(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
