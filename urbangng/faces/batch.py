"""Many case studies at once on a Dask cluster: ``urbangng batch CASES...``.

Each case (a case file, or one input of a case file's ``[batch]`` table, see
:func:`urbangng.faces.casefile.load_cases`) is one task of a ``dask.distributed``
cluster (:func:`urbangng._support.cluster.cluster`: a LocalCluster on every core by
default, or any scheduler). A task runs :func:`urbangng.faces.casestudy.run_case`,
so each case writes its own GeoPackage, report and resolved case with the same
all-or-nothing rules as ``urbangng run``. Around the tasks:

- a case whose outputs are complete and record the same content hash
  (:func:`urbangng.faces.casefile.case_hash`: the case, urbangng's version and the
  bytes of its inputs) is skipped, unchanged;
- a case that fails is reported by name, with its error, and the others go on;
  a case whose worker dies (killed, or over its memory share) is tried again
  on another worker once, then reported;
- the batch summary, a GeoPackage layer ``cases`` (each case's extent in
  WGS 84, with its status, time and key metrics side by side) and an HTML page
  beside it, indexes every case in the order given.
"""

from __future__ import annotations

import contextlib
import logging
import time
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from html import escape
from os import PathLike
from pathlib import Path
from typing import Any

from urbangng._errors import OutputExistsError, ParameterError, UrbanGNGError
from urbangng.faces.casefile import CaseStudy, case_hash, load_cases

__all__ = ["BATCH_STUDY", "CaseOutcome", "BatchRun", "load_batch", "run_batch"]

log = logging.getLogger(__name__)

#: The owner the summary's layers are recorded under: a later batch rewrites its own summary.
BATCH_STUDY = "urbangng batch"

@dataclass
class CaseOutcome:
    """What became of one case of a batch.

    ``status`` is ``"done"`` (run now), ``"unchanged"`` (skipped: its outputs
    record the same content hash; ``seconds`` and ``metrics`` are those of
    the run that wrote them) or ``"failed"`` (``error`` says why).
    ``metrics`` holds each analysis's key metrics (the registry's
    ``Analysis.key_metrics``), keyed ``<analysis>.<metric>``;
    ``extent`` is the bounds of its layers in WGS 84, when known;
    ``warnings`` the warnings its run gave, once each.
    """

    name: str
    source: str
    output: str
    content_hash: str
    status: str
    seconds: float = 0.0
    error: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)
    extent: tuple[float, float, float, float] | None = None
    crs: str = ""
    warnings: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        """The case's name and its case file (two case files may name their studies alike), relative when below here."""
        source = Path(self.source)
        with contextlib.suppress(ValueError):
            source = source.relative_to(Path.cwd())
        return f"{self.name} [{source}]"


@dataclass
class BatchRun:
    """Every case's outcome, in the order given, and the summary files written."""

    outcomes: list[CaseOutcome]
    paths: list[str]
    dashboard: str = ""

    @property
    def failed(self) -> list[CaseOutcome]:
        """The cases that failed."""
        return [o for o in self.outcomes if o.status == "failed"]

    def to_gdf(self) -> Any:
        """The summary layer: one row per case, its extent (WGS 84) as a polygon."""
        return _summary_gdf(self.outcomes)


def load_batch(paths: Sequence[CaseStudy | str | PathLike[str]],
               summary: str | PathLike[str] = "batch.gpkg") -> list[CaseStudy]:
    """Every case of the case files ``paths`` (a ``[batch]`` table gives one per input), checked before any work.

    A :class:`~urbangng.faces.casefile.CaseStudy` among them is taken as it is. Two
    cases may not write the same GeoPackage, and no case may write what any
    case reads. A ``[batch]`` glob leaves out the batch's ``summary`` and its
    page, and the outputs an earlier run of the batch wrote.
    """
    summary = Path(summary)
    cases = []
    for path in paths:
        if isinstance(path, CaseStudy):
            cases.append(path)
        elif _is_resolved(Path(path)):  # `urbangng batch cases/*.toml` after a run: the runs' records, no case
            log.info("skipping %s: the resolved case of an earlier run", path)
        else:
            cases += load_cases(path, exclude=[summary, summary.with_suffix(".html")])
    if not cases:
        raise ParameterError("a batch needs at least one case file")
    seen: dict[Path, str] = {}
    for case in cases:
        if case.output in seen:
            raise ParameterError(f"cases {seen[case.output]!r} and {case.name!r} both write {str(case.output)!r}: "
                                 "give each study its own output")
        seen[case.output] = case.name
    _check_no_case_reads_another_s_output(cases)
    return cases


def outputs_of(case: CaseStudy) -> list[Path]:
    """The files a run of ``case`` writes: its GeoPackage, report and resolved case."""
    return [case.output, case.output.with_suffix(".html"), case.output.with_suffix(".resolved.toml")]


def _check_no_case_reads_another_s_output(cases: Sequence[CaseStudy]) -> None:
    """No case's output is any case's input (or a file of one): a task would write what another reads."""
    import os

    from urbangng.faces.casefile import input_files

    def identity(path: Path) -> tuple[int, int] | None:
        """The file's device and inode (one file under two names, a hard link, is one), or None if absent."""
        try:
            found = os.stat(path)
        except OSError:
            return None
        return found.st_dev, found.st_ino

    writes = {p.resolve(): case for case in cases for p in outputs_of(case)}
    files = {key: case for case in cases for p in outputs_of(case) if (key := identity(p)) is not None}
    for case in cases:
        for name, spec in case.inputs.items():
            for part in input_files(spec["path"]):
                writer = writes.get(part.resolve()) or files.get(identity(part))
                if writer is not None:
                    raise ParameterError(f"case {writer.name!r} writes {str(part)!r}, which case {case.name!r} reads "
                                         f"as its input {name!r}: a batch never writes what it reads; give the "
                                         "cases other outputs, or leave that input out of the batch")


def _is_resolved(path: Path) -> bool:
    """Whether ``path`` is a resolved case that a run wrote (``*.resolved.toml``, with its header)."""
    if not path.name.endswith(".resolved.toml") or not path.is_file():
        return False
    with path.open(encoding="utf-8", errors="replace") as f:
        return f.readline().startswith("# Resolved by urbangng run")


def _is_unchanged(case: CaseStudy, digest: str) -> bool:
    """The case's three outputs exist and its resolved case records ``digest``."""
    from urbangng.faces.casefile import HASH_PREFIX

    resolved = case.output.with_suffix(".resolved.toml")
    if not (case.output.is_file() and case.output.with_suffix(".html").is_file() and resolved.is_file()):
        return False
    with resolved.open(encoding="utf-8", errors="replace") as f:
        head = [next(f, "") for _ in range(3)]
    return any(line.strip() == f"{HASH_PREFIX}{digest}".strip() for line in head)


def _recorded(case: CaseStudy, digest: str) -> CaseOutcome:
    """An unchanged case's outcome as its last run recorded it: its seconds and key metrics, and its extent."""
    import json

    from urbangng.faces.casefile import RUN_PREFIX

    outcome = CaseOutcome(case.name, str(case.source), str(case.output), digest, "unchanged")
    with case.output.with_suffix(".resolved.toml").open(encoding="utf-8", errors="replace") as f:
        head = [next(f, "") for _ in range(4)]
    for line in head:
        if line.startswith(RUN_PREFIX):
            try:
                record = json.loads(line[len(RUN_PREFIX):])
                outcome.seconds, outcome.metrics = float(record["seconds"]), dict(record["metrics"])
            except (ValueError, KeyError, TypeError):
                log.info("%s: its resolved case records no readable run", case.name)
    try:
        outcome.extent, outcome.crs = _extent(case.output)
    except Exception as exc:  # noqa: BLE001 - the case is unchanged; only its extent is unknown
        log.warning("%s: its extent could not be read (%s)", case.name, exc)
    return outcome


def _extent(output: Path) -> tuple[tuple[float, float, float, float] | None, str]:
    """The bounds of a GeoPackage's layers in WGS 84, and their CRS."""
    import pyogrio
    import shapely
    from pyproj import CRS, Transformer

    boxes, crs = [], ""
    for name, geometry in pyogrio.list_layers(output):
        if geometry is None:
            continue
        info = pyogrio.read_info(output, layer=name)
        if info["crs"] is None or info["total_bounds"] is None or info["features"] == 0:
            continue
        to_wgs84 = Transformer.from_crs(CRS.from_user_input(info["crs"]), 4326, always_xy=True)
        boxes.append(to_wgs84.transform_bounds(*info["total_bounds"]))
        crs = crs or str(info["crs"])
    if not boxes:
        return None, crs
    union = shapely.union_all([shapely.box(*b) for b in boxes])
    return tuple(float(v) for v in union.bounds), crs  # type: ignore[return-value]


def run_one(case: CaseStudy, digest: str, overwrite: bool) -> CaseOutcome:
    """Run one case (a batch's task, on a worker): its outputs written, or its error recorded.

    Outputs that already record ``digest`` are replaced even without
    ``overwrite``: they hold this very run (``--force``, or an earlier try of
    the task whose worker died after writing them).
    """
    from urbangng._errors import failure_text
    from urbangng.faces.casestudy import run_case

    overwrite = overwrite or _is_unchanged(case, digest)
    start = time.perf_counter()
    outcome = CaseOutcome(case.name, str(case.source), str(case.output), digest, "done")
    with warnings.catch_warnings(record=True) as caught:  # returned with the outcome, not printed by the worker
        warnings.simplefilter("always")
        try:
            run = run_case(case, overwrite=overwrite)
        except Exception as exc:  # noqa: BLE001 - run_case says what failed in one line; a bug says its type
            run = None
            outcome.status = "failed"
            outcome.error = str(exc) if isinstance(exc, UrbanGNGError) else (
                f"study {case.name!r}: {failure_text(exc)}")
            log.debug("%s failed", case.name, exc_info=True)
    if run is not None:
        outcome.metrics, outcome.seconds = run.key_metrics(), run.seconds
        try:
            outcome.extent, outcome.crs = _extent(case.output)
        except Exception as exc:  # noqa: BLE001 - the case is done; only its extent is unknown
            log.warning("%s: its extent could not be read (%s)", case.name, exc)
        if run.content_hash != digest:  # an input changed between the check and the run
            outcome.content_hash = run.content_hash
    outcome.warnings = list(dict.fromkeys(str(w.message) for w in caught))
    if run is None:  # how long the case ran before it stopped (a done case: its own record, as its outputs keep)
        outcome.seconds = time.perf_counter() - start
    return outcome


def _failure(case: CaseStudy, digest: str, exc: BaseException) -> CaseOutcome:
    """A task that ended without an outcome: its worker died, or a bug raised."""
    from distributed import KilledWorker

    if isinstance(exc, KilledWorker):
        text = ("its worker died each time it ran it (killed, or over its memory share): give the batch fewer "
                "workers (--workers), so each has more memory, or split the case")
    else:
        text = f"{type(exc).__name__}: {exc}"
    return CaseOutcome(case.name, str(case.source), str(case.output), digest, "failed", error=text)


def _previous(summary: Path) -> dict[str, CaseOutcome]:
    """The earlier summary's rows of the cases that were done, by content hash (for the unchanged ones)."""
    import pyogrio

    if not summary.is_file():
        return {}
    try:
        old = pyogrio.read_dataframe(summary, layer="cases")
    except Exception:  # no such layer, or not ours: the unchanged cases then have no metrics to repeat
        return {}
    rows = {}
    for _, row in old.iterrows():
        if row.get("status") in ("done", "unchanged") and isinstance(row.get("content_hash"), str):
            metrics = {k: getattr(v, "item", lambda v=v: v)() for k, v in row.items()
                       if "." in str(k) and v is not None and v == v}
            extent = None if row.geometry is None or row.geometry.is_empty else tuple(row.geometry.bounds)
            rows[row["content_hash"]] = CaseOutcome(row["name"], row["source"], row["output"], row["content_hash"],
                                                    "unchanged", metrics=metrics, extent=extent, crs=row["crs"] or "")
    return rows


def run_batch(
    cases: Sequence[CaseStudy | str | PathLike[str]],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    summary: str | PathLike[str] = "batch.gpkg",
    overwrite: bool = False,
    force: bool = False,
    retries: int = 1,
    progress: bool = False,
    on_case: Callable[[CaseOutcome, int, int], None] | None = None,
) -> BatchRun:
    """Run many case studies on a Dask cluster, one task each, and index them in a summary.

    Parameters
    ----------
    cases : sequence of CaseStudy or path
        Checked cases, or case files (a ``[batch]`` table gives one case per
        input). Every case is checked before any runs.
    scheduler : str, optional
        A Dask scheduler's address; default: the current client, or a
        LocalCluster (:func:`urbangng._support.cluster.cluster`).
    workers : int, optional
        The LocalCluster's worker processes (default: one per core).
    summary : path-like, default "batch.gpkg"
        The summary GeoPackage (layer ``cases``); its HTML page is written
        beside it. A summary an earlier batch wrote is replaced; any other
        file there needs ``overwrite``.
    overwrite : bool, default False
        Replace the outputs of cases that changed since they were written (and
        a summary that no batch wrote). Without it such a case fails, by name,
        and its outputs stay as they are.
    force : bool, default False
        Run the unchanged cases too (their outputs are replaced by the same
        run's; a changed case still needs ``overwrite``).
    retries : int, default 1
        LocalCluster: how often a case whose worker died is tried again.
    progress : bool, default False
        A progress bar over the cases.
    on_case : callable, optional
        ``on_case(outcome, n_finished, n_cases)``, called as each case ends
        (the CLI prints a line).

    Returns
    -------
    BatchRun
        The outcomes in the order of ``cases``, and the summary's files.
    """
    from urbangng._support.cluster import require_dask
    from urbangng.output.export import check_writable, write_layers

    require_dask("urbangng batch")
    checked = load_batch(cases, summary)
    summary = Path(summary)
    page = summary.with_suffix(".html")
    for case in checked:
        theirs = {case.output.resolve(), case.output.with_suffix(".html").resolve(),
                  case.output.with_suffix(".resolved.toml").resolve()}
        if summary.resolve() in theirs or page.resolve() in theirs:
            raise ParameterError(f"summary {str(summary)!r} would write over an output of case {case.name!r}: give "
                                 "the summary another name")
    own = _own_summary(summary)
    check_writable(["cases"], summary, driver="GPKG", overwrite=overwrite or own, study=BATCH_STUDY)
    for target in (summary, page):  # a planner's GeoPackage takes a summary only when asked
        if target.exists() and not (overwrite or own):
            raise OutputExistsError(f"{str(target)!r} exists already and no batch wrote it; nothing was changed: "
                                    "give the summary another name (--summary), or pass overwrite=True "
                                    "(--overwrite) to write it there")
    digests = [case_hash(case) for case in checked]
    previous = _previous(summary)
    outcomes: list[CaseOutcome | None] = [None] * len(checked)
    todo = []
    for i, (case, digest) in enumerate(zip(checked, digests, strict=True)):
        if not force and _is_unchanged(case, digest):
            outcomes[i] = _recorded(case, digest)
            if not outcomes[i].metrics and digest in previous:  # a resolved case of an older urbangng
                outcomes[i] = previous[digest]
                outcomes[i].status = "unchanged"
        else:
            todo.append(i)
    finished = len(checked) - len(todo)
    for i in range(len(checked)):
        if outcomes[i] is not None and on_case is not None:
            on_case(outcomes[i], sum(o is not None for o in outcomes[: i + 1]), len(checked))
    dashboard = ""
    if todo:
        from distributed import as_completed

        with _warm_cluster(scheduler, workers, retries) as client:
            dashboard = client.dashboard_link or ""
            log.info("%d cases on %d workers; dashboard: %s", len(todo), len(client.scheduler_info()["workers"]),
                     dashboard or "none (install bokeh for it)")
            token = uuid.uuid4().hex[:8]  # two batches on one scheduler never share a task
            futures = {client.submit(run_one, checked[i], digests[i], overwrite, pure=False,
                                     key=f"case-{i}-{digests[i][:12]}-{token}"): i for i in todo}
            bar = _bar(len(todo), progress)
            for future in as_completed(futures):
                i = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:  # noqa: BLE001 - a dead worker or a bug: that case fails, the rest go on
                    outcome = _failure(checked[i], digests[i], exc)
                outcomes[i] = outcome
                finished += 1
                bar.update(1)
                if on_case is not None:
                    on_case(outcome, finished, len(checked))
            bar.close()
    done = [o for o in outcomes if o is not None]
    run = BatchRun(done, [str(summary), str(page)], dashboard)
    write_layers({"cases": run.to_gdf()}, summary, driver="GPKG", overwrite=True, study=BATCH_STUDY,
                 sidecars={page: summary_html(run)})
    return run


@contextlib.contextmanager
def _warm_cluster(scheduler: str | None, workers: int | None, retries: int) -> Iterator[Any]:
    """The Dask client the cases run on, with urbangng's kernels compiled before any case starts.

    A LocalCluster's workers read this install's numba cache: it is warmed here, once. Each machine of a
    remote cluster has its own install: every worker warms it if needed (:func:`urbangng.faces.warm.warm`).
    """
    from urbangng._support.cluster import cluster
    from urbangng.faces.warm import warm

    if scheduler is None:
        _warm_quietly(lambda: warm(if_needed=True))
    with cluster(scheduler, workers=workers, retries=retries, what="urbangng batch") as client:
        if scheduler is not None:
            _warm_quietly(lambda: client.run(warm, if_needed=True))
        yield client


def _warm_quietly(warm_up: Callable[[], Any]) -> None:
    """Warm the kernels ahead of the cases; a warm-up that fails only costs the cases their compile time."""
    try:
        warm_up()
    except Exception as exc:  # noqa: BLE001 - a case that meets the same fault reports it as its own
        log.debug("warming the kernels before the batch failed (%s); each case compiles what it needs", exc)


def _bar(total: int, progress: bool) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="cases", unit="case", disable=not progress, leave=False)


def _own_summary(summary: Path) -> bool:
    """Whether ``summary`` is a GeoPackage whose layers a batch wrote (a re-run rewrites it)."""
    from urbangng.output import geopackage

    if not summary.is_file() or not geopackage.is_geopackage(summary):
        return False
    try:
        owners = geopackage.inventory(summary).owners
    except UrbanGNGError:
        return False
    return owners.get(geopackage.fold("cases")) == BATCH_STUDY


def _summary_gdf(outcomes: Sequence[CaseOutcome]) -> Any:
    import geopandas as gpd
    import numpy as np
    import pandas as pd
    import shapely

    keys = list(dict.fromkeys(k for o in outcomes for k in o.metrics))
    rows = {
        "name": [o.name for o in outcomes],
        "status": [o.status for o in outcomes],
        "seconds": [round(o.seconds, 2) for o in outcomes],
        "error": [o.error for o in outcomes],
        "output": [o.output for o in outcomes],
        "source": [o.source for o in outcomes],
        "crs": [o.crs for o in outcomes],
        "content_hash": [o.content_hash for o in outcomes],
    }
    for key in keys:
        values = [o.metrics.get(key) for o in outcomes]
        given = [v for v in values if v is not None]
        # A column with gaps keeps its type: booleans as GeoPackage booleans, numbers as numbers, not text.
        if all(isinstance(v, (bool, np.bool_)) for v in given):
            rows[key] = pd.array(values, dtype="boolean")
        elif all(isinstance(v, (int, float, np.number)) for v in given):
            rows[key] = np.array([np.nan if v is None else float(v) for v in values])
        else:
            rows[key] = values
    geometry = [shapely.box(*o.extent) if o.extent else None for o in outcomes]
    return gpd.GeoDataFrame(rows, geometry=geometry, crs=4326)


def summary_html(run: BatchRun) -> str:
    """The summary page: a table of every case, its status, time and key metrics side by side."""
    keys = list(dict.fromkeys(k for o in run.outcomes for k in o.metrics))
    counts = {s: sum(o.status == s for o in run.outcomes) for s in ("done", "unchanged", "failed")}

    def cell(value: Any) -> str:
        if isinstance(value, float):
            return f"{value:,.3g}" if abs(value) < 1000 else f"{value:,.0f}"
        return escape(str(value)) if value is not None else ""

    head = "".join(f"<th>{escape(h)}</th>" for h in ["case", "status", "seconds", *keys, "output or error"])
    body = []
    for o in run.outcomes:
        last = escape(o.error) if o.error else f"<a href='{escape(Path(o.output).with_suffix('.html').as_uri())}'>" \
            f"{escape(Path(o.output).name)}</a>"
        body.append(f"<tr class='{o.status}'><td>{escape(o.name)}</td><td>{o.status}</td><td>{o.seconds:.1f}</td>"
                    + "".join(f"<td>{cell(o.metrics.get(k))}</td>" for k in keys) + f"<td>{last}</td></tr>")
    style = ("body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #ccc;"
             "padding:3px 6px;text-align:right}td:first-child,td:last-child{text-align:left}tr.failed{background:"
             "#fde0dc}tr.unchanged{color:#555}")
    summary = ", ".join(f"{n} {s}" for s, n in counts.items() if n)
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>urbangng batch</title><style>{style}</style>"
            f"</head><body><h1>urbangng batch</h1><p>{len(run.outcomes)} cases: {summary}.</p>"
            f"<table><tr>{head}</tr>{''.join(body)}</table></body></html>\n")
