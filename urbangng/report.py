"""The report of a case-study run: one self-contained HTML page, and the case exactly as it ran (TOML)."""

from __future__ import annotations

from html import escape
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from urbangng.casestudy import CaseRun

__all__ = ["report_html", "resolved_toml"]

def _scalar_rows(metrics: dict[str, Any]) -> list[tuple[str, str]]:
    rows = []
    for key, value in metrics.items():
        if key.startswith("_") or isinstance(value, (dict, list, tuple)):
            continue
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        rows.append((key, text))
    return rows


def _table(rows: list[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{escape(k)}</th><td>{escape(v)}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


def _figure(run: Any) -> str:
    """The result's own map, as an inline PNG (the report stays one file)."""
    import base64
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # A figure of its own, not pyplot's: the caller's backend (a notebook's) stays as it is.
    fig = Figure(figsize=(7.5, 7.5))
    FigureCanvasAgg(fig)
    run.plot(fig.add_subplot())
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return f'<img alt="map" src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}"/>'


def _where(layers: list[Any]) -> str:
    """The layers' CRS and extent, in their metres and in longitude and latitude (one line)."""
    import numpy as np
    from pyproj import Transformer

    crs = next((g.crs for g in layers if g.crs is not None), None)
    boxes = [g.total_bounds for g in layers if len(g) and g.crs == crs]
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


def _origin(spec: dict[str, Any]) -> str:
    """Where an input comes from and its licence: the bundled sample's notice, or the case file's words.

    An OpenStreetMap extract without a ``licence`` gets OSM's attribution; any other file without one says
    that its licence was not given.
    """
    from urbangng import datasets
    from urbangng.loaders.osm import is_osm_file

    if spec.get("dataset"):
        return datasets.describe(spec["dataset"])
    source = spec.get("source", spec["path"])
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


def report_html(run: CaseRun) -> str:
    """A single self-contained HTML page.

    It holds where the study lies (its CRS and extent), the inputs and their
    licences, then each analysis's extent, summary, parameters, metrics and
    map. It prints on A4, an analysis a page.
    """
    case = run.case
    inputs = [(name, f"{spec.get('kind', 'read as each analysis takes it')}: {_origin(spec)}")
              for name, spec in case.inputs.items()]
    layers = {prefix: list(analysis.to_gdfs().values()) for prefix, analysis in run.results}
    every = [g for group in layers.values() for g in group]
    parts = [f"<h1>{escape(case.name)}</h1>", f"<p>{escape(case.description)}</p>" if case.description else "",
             f"<p>Outputs: <code>{escape(', '.join(run.paths))}</code>; "
             f"{'seed ' + str(case.seed) if case.seed is not None else 'no seed (not reproducible)'}.</p>",
             f"<p class='where'>Where: {escape(_where(every))}.</p>",
             "<h2>Inputs and their sources</h2>", _table(inputs)]
    for (prefix, analysis), spec in zip(run.results, case.analyses, strict=True):
        params = [("input", f"{spec['input']} ({analysis.kind})")] + [(k, str(v)) for k, v in analysis.params.items()
                                                    if v is not None and not hasattr(v, "geometry")]
        summary = "".join(f"{escape(line)}\n" for line in analysis.summary())
        parts += [f"<h2>{escape(prefix)}</h2>", f"<p class='where'>{escape(_where(layers[prefix]))}.</p>",
                  f"<pre>{summary}</pre>", "<h3>Parameters</h3>", _table(params),
                  "<h3>Metrics</h3>", _table(_scalar_rows(analysis.metrics)), _figure(analysis)]
    parts += ["<h2>Software</h2>", _table(_versions())]
    style = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;margin:0.5em 0}th,td{border:1px solid #ccc;padding:2px 8px;"
             "text-align:left;font-size:0.9em}th{background:#f3f3f3}img{max-width:100%}.where{color:#555}"
             # On paper: A4, each analysis on a page of its own, no table or map cut in two.
             "@page{size:A4;margin:15mm}@media print{body{max-width:none;margin:0;font-size:10pt}"
             "h2{break-before:page}table,img,pre{break-inside:avoid}pre{white-space:pre-wrap}}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{escape(case.name)}</title>"
            f"<style>{style}</style></head><body>{''.join(parts)}</body></html>\n")


#: The resolved case's line that records the case's content hash (:func:`urbangng.casefile.case_hash`).
HASH_PREFIX = "# case hash (SHA-256 of the case and its inputs): "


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
    lines = ["# Resolved by urbangng run: the case exactly as it ran.",
             *([f"{HASH_PREFIX}{run.content_hash}"] if run.content_hash else []), "[study]",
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
