"""The report of a case-study run: one self-contained HTML page, and the case exactly as it ran (TOML)."""

from __future__ import annotations

from html import escape
from typing import TYPE_CHECKING, Any
from xml.sax.saxutils import quoteattr

from urbangng.faces.casefile import CASE_META, CASE_PREFIX, HASH_PREFIX, RUN_PREFIX

if TYPE_CHECKING:
    from urbangng.faces.casefile import CaseRun

__all__ = [
    "figure_png",
    "report_html",
    "resolved_toml",
]

def _table(rows: list[tuple[str, ...]], head: tuple[str, ...] = (), cls: str = "") -> str:
    header = "<tr>" + "".join(f"<th scope='col'>{escape(h)}</th>" for h in head) + "</tr>" if head else ""
    body = "".join("<tr><th scope='row'>" + escape(row[0]) + "</th>" + "".join(f"<td>{escape(c)}</td>" for c in row[1:])
                   + "</tr>" for row in rows)
    return f"<table{f' class={cls!r}' if cls else ''}>{header}{body}</table>"


def figure_png(run: Any) -> bytes:
    """A run's map as the report shows it: a PNG of :meth:`AnalysisRun.plot` on a map figure shaped like its area."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from urbangng.output.plot import map_axes

    # A figure of its own, not pyplot's: the caller's backend (a notebook's) stays as it is. The map's plot
    # gives it the shape of the area drawn.
    fig = Figure()
    FigureCanvasAgg(fig)
    run.plot(map_axes(fig))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def _figure(run: Any, caption: str) -> str:
    """The result's own map, as an inline PNG (the report stays one file), with its caption."""
    import base64

    image = base64.b64encode(figure_png(run)).decode()
    return (f"<figure><img alt={quoteattr('map: ' + caption)} src='data:image/png;base64,{image}'/>"
            f"<figcaption>{escape(caption)}</figcaption></figure>")


def _where(layers: list[Any]) -> str:
    """The layers' CRS and extent, in their metres and in longitude and latitude (one line)."""
    import numpy as np
    from pyproj import Transformer

    crs = next((g.crs for g in layers if g.crs is not None), None)
    # An empty geometry (a network with no link) has no extent: it does not make the study's nan.
    boxes = [box for g in layers if g.crs == crs and (~g.geometry.is_empty).any()
             for box in [g[~g.geometry.is_empty].total_bounds] if np.isfinite(box).all()]
    if crs is None or not boxes:
        return "no layer with a CRS and features"
    lo, hi = np.min([b[:2] for b in boxes], axis=0), np.max([b[2:] for b in boxes], axis=0)
    w, s, e, n = Transformer.from_crs(crs, 4326, always_xy=True).transform_bounds(lo[0], lo[1], hi[0], hi[1])
    code = crs.to_string()
    name = f"{code} ({crs.name})" if code != crs.name else code
    return (f"CRS {name}; extent x {lo[0]:,.0f} to {hi[0]:,.0f}, y {lo[1]:,.0f} to {hi[1]:,.0f} m "
            f"({(hi[0] - lo[0]) / 1000:,.2f} × {(hi[1] - lo[1]) / 1000:,.2f} km); longitude {w:.4f} to {e:.4f}, "
            f"latitude {s:.4f} to {n:.4f}")


#: OpenStreetMap's attribution, which its licence (ODbL 1.0) asks for wherever its data is shown.
OSM_ATTRIBUTION = "© OpenStreetMap contributors, ODbL 1.0 (openstreetmap.org/copyright)"


def relative(path: Any, folder: Any) -> str:
    """``path`` as the report beside the study's GeoPackage names it: relative to ``folder`` (its own), in ``/``."""
    import os
    from pathlib import Path

    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(folder).resolve())).as_posix()
    except ValueError:  # another drive (Windows): the path as it is
        return str(path)


def _origin(spec: dict[str, Any], folder: Any) -> str:
    """Where an input comes from and its licence: the bundled sample's notice, or the case file's words.

    An OpenStreetMap extract without a ``licence`` gets OSM's attribution; any other file without one says
    that its licence was not given. A file is named relative to the report's ``folder``.
    """
    from urbangng import datasets
    from urbangng.loaders.osm import is_osm_file

    if spec.get("dataset"):
        return datasets.describe(spec["dataset"])
    source = spec.get("source", relative(spec["path"], folder))
    licence = spec.get("licence") or (OSM_ATTRIBUTION if is_osm_file(spec["path"]) else
                                      "licence not given (add licence = \"...\" to the input in the case file)")
    return f"{source}; {licence}"


def _versions() -> list[tuple[str, str]]:
    import platform
    from importlib.metadata import PackageNotFoundError, version

    import pyogrio

    rows = [("python", platform.python_version()), ("GDAL", pyogrio.__gdal_version_string__)]
    for package in ("urbangng", "numpy", "scipy", "shapely", "geopandas", "pyogrio", "pyproj", "osmnx", "networkx",
                    "numba", "esda"):
        try:
            rows.append((package, version(package)))
        except PackageNotFoundError:
            rows.append((package, "not installed"))
    return rows


def _count(data: Any, kind: str) -> str:
    """How much of an input a run used: ``"1,196 buildings"``, ``"6,959 street segments"``."""
    if hasattr(data, "graph"):  # a RoadNetwork: its streets, each way once
        return f"{len(data.streets):,} street segments"
    return f"{len(data):,} {kind}" if hasattr(data, "__len__") else kind


def _inputs_used(run: CaseRun) -> dict[str, str]:
    """Each input's name -> how much of it the analyses used, as they read it."""
    used: dict[str, str] = {}
    for (_, analysis), spec in zip(run.results, run.case.analyses, strict=True):
        used.setdefault(spec["input"], _count(analysis.data, analysis.kind))
        for p in analysis.analysis.parameters:
            if p.reference and spec.get(p.name) is not None and analysis.params.get(p.name) is not None:
                used.setdefault(spec[p.name], _count(analysis.params[p.name], p.reference))
    return used


_STYLE = (
    "body{font-family:system-ui,sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}"
    "h1{margin-bottom:0.2em}.lead{font-size:1.1em;color:#444}.kind{color:#777;font-weight:normal;font-size:0.8em}"
    "table{border-collapse:collapse;margin:0.5em 0}th,td{border:1px solid #ccc;padding:3px 8px;text-align:left;"
    "vertical-align:top;font-size:0.9em}th{background:#f3f3f3}table.figures td:nth-child(2){white-space:nowrap;"
    "font-weight:600}figure{margin:1em 0}figcaption{color:#555;font-size:0.9em}"
    "img{max-width:100%}.where{color:#555;font-size:0.9em}.summary{background:#f6f8fa;border:1px solid #dde;"
    "padding:0.5em 1.2em;border-radius:6px}code{font-size:0.9em}"
    "pre{font-size:0.8em;background:#f6f6f6;padding:0.5em;overflow-x:auto}"
    # On paper: A4; the summary and the inputs first, then each analysis on a page of its own; no table, map or
    # list item cut in two.
    "@page{size:A4;margin:15mm}@media print{body{max-width:none;margin:0;font-size:10pt}"
    "h2{break-before:page}h2.flow{break-before:auto}table,figure,pre,li{break-inside:avoid}"
    "pre{white-space:pre-wrap}}"
)


def _measure_rows(analysis: Any) -> list[tuple[str, str, str, str]]:
    """Every scalar measure of a run: its label, its value rounded with its unit, its meaning, its name."""
    from urbangng.output.labels import format_measure, measure

    weight = analysis.metrics.get("weight") or analysis.metrics.get("value")
    if weight in (None, "none", "features"):  # unweighted: the features themselves, by their kind
        weight = analysis.kind
    sources = analysis.sources
    footprint = sources is not None and sources.floor_area_is_footprint
    rows = []
    for key, value in analysis.metrics.items():
        if key.startswith("_") or isinstance(value, (dict, list, tuple)):
            continue
        m = measure(key)
        rows.append((m.label, format_measure(key, value, weight=weight, footprint=footprint), m.meaning, key))
    return rows


def report_html(run: CaseRun) -> str:
    """A single self-contained HTML page, for a planner to read and forward.

    It opens with a summary in plain language: what was analysed, each
    analysis's headline figures, and what to look at first. Then where the
    study lies (its CRS and extent), the inputs with their sources and
    licences, and a page per analysis: what it found, its figures (each with
    its label, unit, comparison and meaning; :mod:`urbangng.analyses.wording`), its
    map with a legend and a scale bar over the buildings or streets, and the
    layers it wrote. Technical details (every measure, the parameters, the
    software) close it. It prints on A4, an analysis a page.
    """
    from urbangng.output.labels import layer_description

    case = run.case
    # A repeated analysis's layers carry its suffix (density_nodes_2), and its title its name.
    suffixes = [prefix[len(spec["type"]):] for (prefix, _), spec in zip(run.results, case.analyses, strict=True)]
    findings = [analysis.findings(suffix) for (_, analysis), suffix in zip(run.results, suffixes, strict=True)]
    titles = [f.title for f in findings]
    titles = [t if titles.count(t) == 1 else f"{t} ({prefix})" for t, (prefix, _) in zip(titles, run.results,
                                                                                        strict=True)]
    layers = {prefix: analysis.to_gdfs() for prefix, analysis in run.results}
    every = [g for group in layers.values() for g in group.values()]
    used = _inputs_used(run)
    here = case.output.parent  # the report's own folder: every file is named from there
    inputs = [(name, spec.get("kind", "read as each analysis takes it"), used.get(name, "not used"),
               _origin(spec, here)) for name, spec in case.inputs.items()]
    parts_used = [used[name] if used[name].endswith(f" {name}") else f"{used[name]} ({name})"
                  for name in case.inputs if name in used]
    what = ", ".join(parts_used[:-1]) + " and " + parts_used[-1] if len(parts_used) > 1 else "".join(parts_used)
    seed = f"seed {case.seed}: the same case gives the same results" if case.seed is not None else \
        "no seed, so a rerun gives different results"
    gpkg = relative(run.paths[0] if run.paths else case.output, here)
    parts = [f"<h1>{escape(case.name)}</h1>",
             f"<p class='lead'>{escape(case.description)}</p>" if case.description else "",
             "<section class='summary'><h2 class='flow'>In short</h2>",
             f"<p>This study analysed {escape(what)}, with {len(findings)} "
             f"{'analysis' if len(findings) == 1 else 'analyses'}:</p><ul>",
             *(f"<li><b>{escape(t)}.</b> {escape(f.headline)}</li>" for t, f in zip(titles, findings, strict=True)),
             "</ul><h3>What to look at first</h3><ol>",
             *(f"<li><b>{escape(t)}:</b> {escape(f.look_first)}</li>" for t, f in zip(titles, findings, strict=True)),
             f"</ol><p>The layers are in <code>{escape(gpkg)}</code>: open it in QGIS, where each layer comes "
             f"styled and each field labelled. Run with {escape(seed)}.</p>",
             f"<p class='where'>Where: {escape(_where(every))}.</p></section>",
             "<h2 class='flow'>Inputs and their sources</h2>",
             _table(inputs, ("Input", "Read as", "Used", "Source and licence"))]
    for number, ((prefix, analysis), found, suffix) in enumerate(zip(run.results, findings, suffixes,
                                                                     strict=True), start=1):
        figures = [(f.label, f.value, f.compared or "—", f.meaning) for f in found.figures]
        written = [(name + suffix, f"{len(gdf):,}", layer_description(name)) for name, gdf in layers[prefix].items()]
        parts += [f"<h2>{number}. {escape(found.title)} <span class='kind'>({escape(prefix)})</span></h2>",
                  f"<p>{escape(found.headline)}</p>",
                  f"<p><b>Look first:</b> {escape(found.look_first)}</p>",
                  _table(figures, ("Figure", "Value", "Compared with", "What it means"), "figures"),
                  _figure(analysis, found.caption + " North up; the scale bar is in the lower left."),
                  "<h3>Layers written</h3>", _table(written, ("Layer", "Features", "What it shows")),
                  f"<p class='where'>{escape(_where(list(layers[prefix].values())))}.</p>"]
    parts += ["<h2>Technical details</h2>",
              "<p>Every measure of each analysis, by the name it has in urbangng's Python results, the parameters "
              "each ran with (as a case file names them), and the software.</p>"]
    for (prefix, analysis), spec in zip(run.results, case.analyses, strict=True):
        # As a case file writes them: a layer given by reference by its input's name, a switch as true or false.
        references = {p.name for p in analysis.analysis.parameters if p.reference}
        params = [("input", f"{spec['input']} ({analysis.kind})")] + [
            (k, str(spec.get(k, "a layer")) if k in references else str(v).lower() if isinstance(v, bool) else str(v))
            for k, v in analysis.params.items() if v is not None]
        summary = "".join(f"{escape(line)}\n" for line in analysis.summary())
        parts += [f"<h3>{escape(prefix)}</h3>", f"<pre>{summary}</pre>",
                  _table(_measure_rows(analysis), ("Measure", "Value", "What it means", "Name")),
                  "<h4>Parameters</h4>", _table(params, ("Parameter", "Value"))]
    parts += ["<h3>Software</h3>", _table(_versions(), ("Package", "Version")),
              f"<p>Outputs, beside this page: <code>{escape(', '.join(relative(p, here) for p in run.paths))}</code>."
              "</p>"]
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
            f"<meta name='{CASE_META}' content={quoteattr(relative(case.source, here))}>"
            f"<title>{escape(case.name)}</title>"
            f"<style>{_STYLE}</style></head><body>{''.join(parts)}</body></html>\n")


def resolved_toml(run: CaseRun) -> str:
    """The case as it ran: every path absolute, the defaults the run used written out."""
    import json
    import re

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        return json.dumps(str(v), ensure_ascii=False)  # JSON's string escapes are valid TOML

    def key(k: str) -> str:
        return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)

    case = run.case
    record = json.dumps({"seconds": round(run.seconds, 2), "metrics": run.key_metrics()}, ensure_ascii=False)
    lines = ["# Resolved by urbangng run: the case exactly as it ran.",
             *([f"{HASH_PREFIX}{run.content_hash}"] if run.content_hash else []), f"{RUN_PREFIX}{record}",
             f"{CASE_PREFIX}{run.case.source}", "[study]",
             f"name = {value(case.name)}", f"output = {value(str(case.output))}"]
    if case.seed is not None:
        lines.append(f"seed = {case.seed}")
    if case.description:
        lines.append(f"description = {value(case.description)}")
    for name, spec in case.inputs.items():
        lines += ["", f"[inputs.{key(name)}]"] + [f"{k} = {value(v)}" for k, v in spec.items() if k != "dataset"]
        if "dataset" in spec:
            lines.append(f"# bundled sample {spec['dataset']!r}")
    for spec, (_, analysis) in zip(case.analyses, run.results, strict=True):
        # As given (a weight of "none" stays "none"), then each default the run used.
        used = {k: v for k, v in analysis.params.items() if k not in spec and v is not None
                and isinstance(v, (bool, int, float, str))}
        lines += ["", "[[analyses]]"] + [f"{k} = {value(v)}" for k, v in {**spec, **used}.items()]
    return "\n".join(lines) + "\n"
