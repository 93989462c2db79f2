"""Scripted case studies: one TOML file describes a study, ``urbangng run`` carries it out.

A case file names its inputs, the analyses to run on them and where to write
the results::

    [study]
    name = "Helsinki centre"
    output = "helsinki.gpkg"        # relative to the case file
    seed = 0                        # every analysis's random_state

    [inputs.buildings]
    dataset = "helsinki"            # a bundled sample, or: path = "data/buildings.gpkg"
    kind = "buildings"              # buildings | parcels | roads | features
    # layer, assume_crs, check_crs, network_type (roads) as the loaders take them

    [[analyses]]
    type = "density"                # simplify | density | hotspots | bikepaths | wifi
    input = "buildings"
    n_nodes = 30                    # then the analysis's own parameters

Every key is checked before anything runs (unknown keys and analyses, wrong
types, missing files each give a one-line error naming the key or path); the
layers of all analyses are written at the end, in one GeoPackage, under the
names each analysis gives them (``density_nodes``; ``density_nodes_2`` for a
second density analysis), in one transaction with the report and the resolved
case beside it, so a run that fails halfway changes none of them.
"""

from __future__ import annotations

import logging
import tomllib
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

from urbangng._errors import InputFileError, OutputExistsError, ParameterError, UrbanGNGError

__all__ = ["CaseStudy", "ANALYSES", "example", "load_case", "run_case"]

log = logging.getLogger(__name__)

_TYPE_NAMES = {int: "a whole number", float: "a number", str: "a string", bool: "true or false"}
_STUDY_KEYS = {"name": str, "output": str, "seed": int, "description": str}
#: Parameters where the string "none" means None (no weight: every feature alike).
_NONE_WORDS = ("weight", "value")
_INPUT_KEYS = {"path": str, "dataset": str, "kind": str, "layer": str, "assume_crs": str, "check_crs": bool,
               "network_type": str}
_KINDS = ("buildings", "parcels", "roads", "features")
_GNG_KEYS = {"n_iter": int, "epoch_length": int, "eps_winner": float, "eps_neighbor": float, "init": str,
             "schedule": str}

#: Analysis type -> (the input kinds it takes, its parameters and their types, those it needs).
ANALYSES: dict[str, tuple[tuple[str, ...], dict[str, type], tuple[str, ...]]] = {
    "simplify": (("buildings", "parcels", "roads", "features"),
                 {"n_nodes": int, "weight": str, "reconstruction": str, **_GNG_KEYS}, ("n_nodes",)),
    "density": (("buildings", "parcels"), {"n_nodes": int, "weight": str, **_GNG_KEYS}, ("n_nodes",)),
    "hotspots": (("buildings", "parcels", "features"), {"n_points": int, "value": str, **_GNG_KEYS}, ("n_points",)),
    "bikepaths": (("roads",), {"n_nodes": int, "weight": str, "link": str, "max_link_m": float,
                               "buildings": str, **_GNG_KEYS}, ("n_nodes",)),
    "wifi": (("buildings",), {"radius_m": float, "n_aps": int, "target_coverage": float, "weight": str,
                              "capacity": float, **_GNG_KEYS}, ("radius_m",)),
}


def example(name: str) -> Path:
    """Path of a bundled example case study (``helsinki``, ``tenerife``, ``bubenec``)."""
    here = Path(__file__).resolve().parent
    # Installed wheel: urbangng/case_studies/; source checkout: ../case_studies/.
    for folder in (here / "case_studies", here.parent / "case_studies"):
        if (folder / f"{name}.toml").is_file():
            return folder / f"{name}.toml"
    raise ParameterError(f"no example case study {name!r}")


@dataclass(frozen=True)
class CaseStudy:
    """A checked case file: the study, its inputs (resolved paths) and its analyses, in order."""

    source: Path
    name: str
    output: Path
    seed: int | None
    inputs: dict[str, dict[str, Any]]
    analyses: list[dict[str, Any]] = field(default_factory=list)
    description: str = ""


def _check_table(table: Any, keys: dict[str, type], where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ParameterError(f"{where} must be a table, got {type(table).__name__}")
    for key, value in table.items():
        if key not in keys:
            raise ParameterError(f"unknown key {where}.{key}; the keys are: {', '.join(sorted(keys))}")
        want = keys[key]
        ok = isinstance(value, want) and not (want is int and isinstance(value, bool))
        if want is float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not ok:
            raise ParameterError(f"{where}.{key} must be {_TYPE_NAMES[want]}, got {value!r}")
    return table


def load_case(path: str | PathLike[str]) -> CaseStudy:
    """Read and check a case file; every path in it is resolved against the file's folder."""
    from urbangng import datasets
    from urbangng.safefiles import check_input_path

    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"case file {str(path)!r} does not exist")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{str(path)!r} is not valid TOML: {exc}") from None
    unknown = set(raw) - {"study", "inputs", "analyses"}
    if unknown:
        raise ParameterError(f"unknown table {sorted(unknown)[0]!r} in {path.name}; the tables are: study, inputs, "
                             "analyses")
    study = _check_table(raw.get("study", {}), _STUDY_KEYS, "study")
    if "output" not in study:
        raise ParameterError(f"study.output is missing in {path.name}: the GeoPackage to write")
    output = (path.parent / study["output"]).resolve()
    if output.suffix.lower() != ".gpkg":
        raise ParameterError(f"study.output must be a .gpkg file, got {study['output']!r}")
    if not output.parent.is_dir():
        raise ParameterError(f"study.output: the folder {str(output.parent)!r} does not exist")
    inputs: dict[str, dict[str, Any]] = {}
    raw_inputs = raw.get("inputs", {})
    if not isinstance(raw_inputs, dict) or not raw_inputs:
        raise ParameterError(f"{path.name} has no [inputs.NAME] table: name at least one input")
    for name, spec in raw_inputs.items():
        spec = dict(_check_table(spec, _INPUT_KEYS, f"inputs.{name}"))
        if ("path" in spec) == ("dataset" in spec):
            raise ParameterError(f"inputs.{name} needs exactly one of path and dataset")
        if "dataset" in spec:
            if spec["dataset"] not in datasets.names():
                raise ParameterError(f"inputs.{name}.dataset {spec['dataset']!r} is not a bundled sample; they are: "
                                     f"{', '.join(datasets.names())}")
            spec["path"] = str(datasets.get_path(spec["dataset"]))
        else:
            resolved = (path.parent / spec["path"]).resolve()
            check_input_path(resolved, what=f"inputs.{name}.path:")
            spec["path"] = str(resolved)
        kind = spec.setdefault("kind", "features")
        if kind not in _KINDS:
            raise ParameterError(f"inputs.{name}.kind must be one of {', '.join(_KINDS)}, got {kind!r}")
        inputs[name] = spec
    analyses = []
    raw_analyses = raw.get("analyses", [])
    if not isinstance(raw_analyses, list) or not raw_analyses:
        raise ParameterError(f"{path.name} has no [[analyses]]: add at least one")
    for i, spec in enumerate(raw_analyses, start=1):
        where = f"analyses[{i}]"
        if not isinstance(spec, dict) or not isinstance(spec.get("type"), str) or \
                not isinstance(spec.get("input"), str):
            raise ParameterError(f"{where} needs a type and an input, both strings")
        kind = spec["type"]
        if kind not in ANALYSES:
            raise ParameterError(f"{where}.type {kind!r} is not an analysis; they are: {', '.join(ANALYSES)}")
        takes, keys, needed = ANALYSES[kind]
        params = {k: v for k, v in spec.items() if k not in ("type", "input")}
        _check_table(params, keys, f"{where} ({kind})")
        for key in needed:
            if key not in params:
                raise ParameterError(f"{where} ({kind}) needs {key}")
        if spec["input"] not in inputs:
            raise ParameterError(f"{where}.input {spec['input']!r} is not one of the inputs: {', '.join(inputs)}")
        if inputs[spec["input"]]["kind"] not in takes:
            raise ParameterError(f"{where}: {kind} takes {' or '.join(takes)}, but input {spec['input']!r} is "
                                 f"{inputs[spec['input']]['kind']}")
        if kind == "bikepaths" and "buildings" in params:
            if params["buildings"] not in inputs:
                raise ParameterError(f"{where}.buildings {params['buildings']!r} is not one of the inputs")
            if inputs[params["buildings"]]["kind"] not in ("buildings", "parcels"):
                raise ParameterError(f"{where}.buildings: input {params['buildings']!r} is "
                                     f"{inputs[params['buildings']]['kind']}, not buildings")
        try:
            _check_values(kind, _parameters(params), seed=study.get("seed"))
        except UrbanGNGError as exc:
            raise type(exc)(f"{where} ({kind}): {exc}") from None
        analyses.append({"type": kind, "input": spec["input"], **params})
    return CaseStudy(path.resolve(), study.get("name", path.stem), output, study.get("seed"), inputs, analyses,
                     study.get("description", ""))


def _parameters(spec: dict[str, Any]) -> dict[str, Any]:
    """An analysis's parameters as its function takes them: ``"none"`` as None where it means no weight."""
    return {k: (None if k in _NONE_WORDS and isinstance(v, str) and v.lower() == "none" else v)
            for k, v in spec.items()}


def _check_values(kind: str, params: dict[str, Any], *, seed: int | None) -> None:
    """Every value of an analysis that can be checked without its data, by the analysis's own checks.

    Run by :func:`load_case`, so that ``radius_m = 0`` in the last analysis fails
    before the first one starts.
    """
    from urbangng.domains import (check_access_point_parameters, check_concentration_parameters,
                                  check_hotspot_parameters, check_network_parameters)
    from urbangng.layers import check_mesh_parameters
    from urbangng.simplify import check_simplify_parameters

    params = dict(params)
    if kind == "simplify":
        check_mesh_parameters(weight=params.pop("weight", None))
        check_simplify_parameters(params.pop("n_nodes"), random_state=seed, **params)
    elif kind == "density":
        check_concentration_parameters(params.pop("n_nodes"), random_state=seed, **params)
    elif kind == "hotspots":
        check_hotspot_parameters(params.pop("n_points"), random_state=seed, **params)
    elif kind == "bikepaths":
        params.pop("buildings", None)  # the name of another input, checked above
        check_network_parameters(params.pop("n_nodes"), random_state=seed, **params)
    else:
        check_access_point_parameters(random_state=seed, **params)


def _load(spec: dict[str, Any]):
    from urbangng.loaders import load_buildings, load_parcels, load_roads, read_layer
    from urbangng.projection import to_metric

    kind, path = spec["kind"], spec["path"]
    crs = {"assume_crs": spec.get("assume_crs"), "check_crs": spec.get("check_crs", True)}
    if kind == "roads":
        return load_roads(path, network_type=spec.get("network_type", "all"), layer=spec.get("layer"), **crs)
    if kind == "buildings":
        return load_buildings(path, layer=spec.get("layer"), **crs)
    if kind == "parcels":
        return load_parcels(path, layer=spec.get("layer"), **crs)
    return to_metric(read_layer(path, layer=spec.get("layer")), **crs)


@dataclass
class CaseRun:
    """What :func:`run_case` did: each analysis's result and layers, and the files written."""

    case: CaseStudy
    results: list[tuple[str, Any]]
    paths: list[str]


def run_case(case: CaseStudy | str | PathLike[str], *, overwrite: bool = False, progress: bool = False) -> CaseRun:
    """Run every analysis of a case study, then write its GeoPackage, HTML report and resolved case.

    Every target is checked before any work (absent or a regular file, not an input). Nothing
    is written until every analysis has run and the report is built; then the
    layers go into the GeoPackage in one transaction, and the report and
    resolved case replace theirs together with that commit: after a failure
    the earlier outputs are as they were. With ``overwrite`` the layers this
    case study wrote before are replaced (or dropped, if this run no longer
    writes them); every other layer of the GeoPackage is kept, and one of the
    same name that urbangng did not write is refused. An error in an analysis names it
    (``analyses[2] (density): ...``).
    """
    from urbangng.export import write_layers

    case = case if isinstance(case, CaseStudy) else load_case(case)
    targets = _check_targets(case, overwrite)
    loaded: dict[str, Any] = {}
    results: list[tuple[str, Any]] = []
    layers: dict[str, Any] = {}
    counts: dict[str, int] = {}
    for i, spec in enumerate(case.analyses, start=1):
        counts[spec["type"]] = counts.get(spec["type"], 0) + 1
        prefix = spec["type"] if counts[spec["type"]] == 1 else f"{spec['type']}_{counts[spec['type']]}"
        try:
            result = _run_one(case, spec, loaded, progress)
        except UrbanGNGError as exc:
            raise type(exc)(f"analyses[{i}] ({spec['type']}): {exc}") from None
        results.append((prefix, result))
        suffix = prefix[len(spec["type"]):]  # "" or "_2", ...: the second density writes density_nodes_2
        for layer, gdf in result.to_gdfs().items():
            layers[layer + suffix] = gdf
    run = CaseRun(case, results, [str(t) for t in targets])
    write_layers(layers, case.output, overwrite=overwrite, study=_study_key(case),
                 sidecars={targets[1]: report_html(run), targets[2]: resolved_toml(case)})
    return run


def _study_key(case: CaseStudy) -> str:
    """What marks this study's layers in its GeoPackage (``urbangng_layers.study``): its case file."""
    return str(case.source)


def _check_targets(case: CaseStudy, overwrite: bool) -> list[Path]:
    """The study's three output files, checked before any work.

    Each is absent or a regular file that can be written, and none is an input.
    Without ``overwrite``, the report and the resolved case must not exist, and
    the GeoPackage may exist only if it holds no earlier run of this study
    (a planner's project file takes a study's layers beside its own).
    """
    import os

    from urbangng import geopackage
    from urbangng.safefiles import check_output_path

    targets = [case.output, case.output.with_suffix(".html"), case.output.with_suffix(".resolved.toml")]
    for target in targets:
        check_output_path(target, what="study output", reserve=len("-journal") if target == case.output else 0)
        for name, spec in case.inputs.items():
            source = Path(spec["path"])
            if target.resolve() == source.resolve() or (target.exists() and os.path.samefile(target, source)):
                raise ParameterError(f"study.output: {str(target)!r} is input {name!r} of the study; write the "
                                     "results to another file, so the input stays as it is")
    existing = [str(t) for t in targets[1:] if t.exists()]
    if existing and not overwrite:
        raise OutputExistsError(f"{existing[0]!r} exists already; pass overwrite=True (--overwrite) to replace the "
                                "study's outputs")
    if case.output.exists():
        if not geopackage.is_geopackage(case.output):
            raise OutputExistsError(f"study.output: {str(case.output)!r} exists and is not a GeoPackage; choose "
                                    "another output path")
        refused = geopackage.refusal(case.output, geopackage.inventory(case.output), [], overwrite=overwrite,
                                     study=_study_key(case))
        if refused is not None:
            raise refused
    return targets


def _run_one(case: CaseStudy, spec: dict[str, Any], loaded: dict[str, Any], progress: bool) -> Any:
    """One analysis of the case, its inputs loaded once and kept in ``loaded``."""
    from urbangng.domains import concentration_nodes, design_network, hotspots, site_access_points
    from urbangng.layers import mesh_from
    from urbangng.simplify import simplify

    params = _parameters({k: v for k, v in spec.items() if k not in ("type", "input")})

    def load(name: str) -> Any:
        if name not in loaded:
            loaded[name] = _load(case.inputs[name])
        return loaded[name]

    data, seed = load(spec["input"]), case.seed
    log.info("%s: %s on %s", case.name, spec["type"], spec["input"])
    if spec["type"] == "simplify":
        n = params.pop("n_nodes")
        reconstruction = params.pop("reconstruction", "paper")
        mesh = mesh_from(data, weight=params.pop("weight", None))
        return simplify(mesh, n, random_state=seed, progress=progress, reconstruction=reconstruction, **params)
    if spec["type"] == "density":
        return concentration_nodes(data, params.pop("n_nodes"), random_state=seed, progress=progress, **params)
    if spec["type"] == "hotspots":
        return hotspots(data, params.pop("n_points"), random_state=seed, progress=progress, **params)
    if spec["type"] == "bikepaths":
        buildings = params.pop("buildings", None)
        return design_network(data, params.pop("n_nodes"), buildings=None if buildings is None else load(buildings),
                              random_state=seed, progress=progress, **params)
    return site_access_points(data, random_state=seed, progress=progress, **params)


def _scalar_rows(metrics: dict[str, Any]) -> list[tuple[str, str]]:
    rows = []
    for key, value in metrics.items():
        if key.startswith("_") or isinstance(value, (dict, list, tuple)):
            continue
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        rows.append((key, text))
    return rows


def _table(rows: list[tuple[str, str]]) -> str:
    from html import escape

    body = "".join(f"<tr><th>{escape(k)}</th><td>{escape(v)}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


def _figure(result: Any) -> str:
    """The result's own map, as an inline PNG (the report stays one file)."""
    import base64
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # A figure of its own, not pyplot's: the caller's backend (a notebook's) stays as it is.
    fig = Figure(figsize=(7.5, 7.5))
    FigureCanvasAgg(fig)
    result.plot(ax=fig.add_subplot())
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return f'<img alt="map" src="data:image/png;base64,{base64.b64encode(buf.getvalue()).decode()}"/>'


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
    """A single self-contained HTML page: inputs and their licences, each analysis's parameters, metrics and map."""
    from html import escape

    from urbangng import datasets

    case = run.case
    inputs = []
    for name, spec in case.inputs.items():
        source = spec.get("dataset")
        origin = datasets.describe(source) if source else spec["path"]
        inputs.append((name, f"{spec['kind']}: {origin}"))
    parts = [f"<h1>{escape(case.name)}</h1>", f"<p>{escape(case.description)}</p>" if case.description else "",
             f"<p>Outputs: <code>{escape(', '.join(run.paths))}</code>; "
             f"{'seed ' + str(case.seed) if case.seed is not None else 'no seed (not reproducible)'}.</p>",
             "<h2>Inputs and their sources</h2>", _table(inputs)]
    for (prefix, result), spec in zip(run.results, case.analyses, strict=True):
        params = [(k, str(v)) for k, v in spec.items()]
        metrics = getattr(result, "metrics", None)
        if metrics is None and hasattr(result, "evaluate"):
            metrics = result.evaluate()
        parts += [f"<h2>{escape(prefix)}</h2>", "<h3>Parameters</h3>", _table(params),
                  "<h3>Metrics</h3>", _table(_scalar_rows(metrics or {})), _figure(result)]
    parts += ["<h2>Software</h2>", _table(_versions())]
    style = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;margin:0.5em 0}th,td{border:1px solid #ccc;padding:2px 8px;"
             "text-align:left;font-size:0.9em}th{background:#f3f3f3}img{max-width:100%}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{escape(case.name)}</title>"
            f"<style>{style}</style></head><body>{''.join(parts)}</body></html>\n")


def resolved_toml(case: CaseStudy) -> str:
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

    lines = ["# Resolved by urbangng run: the case exactly as it ran.", "[study]",
             f"name = {value(case.name)}", f"output = {value(str(case.output))}"]
    if case.seed is not None:
        lines.append(f"seed = {case.seed}")
    if case.description:
        lines.append(f"description = {value(case.description)}")
    for name, spec in case.inputs.items():
        lines += ["", f"[inputs.{key(name)}]"] + [f"{k} = {value(v)}" for k, v in spec.items() if k != "dataset"]
        if "dataset" in spec:
            lines.append(f"# bundled sample {spec['dataset']!r}")
    for spec in case.analyses:
        lines += ["", "[[analyses]]"] + [f"{k} = {value(v)}" for k, v in spec.items()]
    return "\n".join(lines) + "\n"
