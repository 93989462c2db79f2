"""The case-file format: one TOML file describes a study.

Read and checked here; run by :mod:`urbangng.faces.casestudy`.

A case file has a ``[study]`` table (name, output GeoPackage, seed,
description), one ``[inputs.NAME]`` table per input (``path`` or a bundled
``dataset``, an optional ``kind`` and :func:`urbangng.analyses.inputs.load_input`'s
keywords) and one ``[[analyses]]`` table per analysis: its ``type`` (an entry
of :data:`urbangng.analyses.registry.ANALYSES`), its ``input`` and its parameters,
named as the registry names them (the CLI's flags without dashes; old names are
aliases). A parameter that names a layer (``buildings``, ``study_area``) names
an input. Everything is checked here, before anything runs: unknown keys and
analyses, wrong types and missing files each give a one-line error naming the
key or path. docs/case_studies.md has the whole format.
"""

from __future__ import annotations

import os
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

from urbangng._errors import InputFileError, ParameterError, UrbanGNGError
from urbangng.analyses.inputs import parse_input
from urbangng.analyses.model import AnalysisRun
from urbangng.analyses.parameters import Parameter
from urbangng.analyses.registry import ANALYSES
from urbangng.output import geopackage

__all__ = [
    "CaseStudy",
    "case_hash",
    "example",
    "given_parameters",
    "layer_names",
    "load_case",
    "load_cases",
    "prefixes",
    "CaseRun",
]

_STUDY = {p.name: p for p in (Parameter("name", str), Parameter("output", str), Parameter("seed", int),
                               Parameter("description", str))}


def example(name: str) -> Path:
    """Path of a bundled example case study (``helsinki``, ``tenerife``, ``bubenec``)."""
    here = Path(__file__).resolve().parents[1]  # the package folder (this module is in urbangng/faces/)
    # Installed wheel: urbangng/case_studies/; source checkout: ../case_studies/.
    for folder in (here / "case_studies", here.parent / "case_studies"):
        if (folder / f"{name}.toml").is_file():
            return folder / f"{name}.toml"
    raise ParameterError(f"no example case study {name!r}")


@dataclass(frozen=True)
class CaseStudy:
    """A checked case file: the study, its inputs (resolved paths) and its analyses (canonical keys), in order."""

    source: Path
    name: str
    output: Path
    seed: int | None
    inputs: dict[str, dict[str, Any]]
    analyses: list[dict[str, Any]] = field(default_factory=list)
    description: str = ""


def _table(table: Any, where: str) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ParameterError(f"{where} must be a table, got {type(table).__name__}")
    return dict(table)


def _study(raw: dict[str, Any], path: Path) -> dict[str, Any]:
    study = _table(raw.get("study", {}), "study")
    for key, value in study.items():
        if key not in _STUDY:
            raise ParameterError(f"unknown key study.{key}; the keys are: {', '.join(sorted(_STUDY))}")
        _STUDY[key].value(value, "study")
    if "output" not in study:
        raise ParameterError(f"study.output is missing in {path.name}: the GeoPackage to write")
    return study


def _inputs(raw: Any, path: Path) -> dict[str, dict[str, Any]]:
    from urbangng import datasets
    from urbangng._support.safefiles import check_input_path

    if not isinstance(raw, dict) or not raw:
        raise ParameterError(f"{path.name} has no [inputs.NAME] table: name at least one input")
    inputs = {}
    for name, spec in raw.items():
        where, spec = f"inputs.{name}", _table(spec, f"inputs.{name}")
        if "license" in spec:  # the US spelling, taken as the word it is
            if "licence" in spec:
                raise ParameterError(f"{where} gives both licence and license (one word, two spellings): keep one")
            spec["licence"] = spec.pop("license")
        source = {k: spec.pop(k) for k in ("path", "dataset") if k in spec}
        if len(source) != 1 or not isinstance(next(iter(source.values())), str):
            raise ParameterError(f"{where} needs exactly one of path and dataset, a string")
        about = {k: spec.pop(k) for k in ABOUT_KEYS if k in spec}  # for the report; urbangng does not read them
        for key, value in about.items():
            if not isinstance(value, str) or not value.strip():
                raise ParameterError(f"{where}.{key} must be a non-empty string, got {value!r}")
        if "dataset" in source:
            if source["dataset"] not in datasets.names():
                raise ParameterError(f"{where}.dataset {source['dataset']!r} is not a bundled sample; they are: "
                                     f"{', '.join(datasets.names())}")
            source["path"] = str(datasets.get_path(source["dataset"]))
        else:
            source["path"] = str((path.parent / source["path"]).resolve())
            check_input_path(source["path"], what=f"{where}.path:")
        inputs[name] = {**source, **about, **parse_input(spec, where, also=("path", "dataset", *ABOUT_KEYS))}
    return inputs


#: The keys of an input that describe it for the report (where it comes from, its licence), not how to read it.
ABOUT_KEYS = ("source", "licence")


def given_parameters(spec: dict[str, Any]) -> dict[str, Any]:
    """An ``[[analyses]]`` table's parameters, as given (without its type and input)."""
    return {k: v for k, v in spec.items() if k not in ("type", "input")}


def _check_reference(where: str, name: Any, kind: str, inputs: dict[str, dict[str, Any]]) -> None:
    """A parameter that names an input (``buildings``, ``study_area``): an input that can be read as ``kind``."""
    from urbangng.loaders.osm import is_osm_file

    if name not in inputs:
        raise ParameterError(f"{where} {name!r} is not one of the inputs: {', '.join(inputs)}")
    given = inputs[name].get("kind")
    try:
        _check_read_as(name, kind, inputs[name])
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None
    if kind == "buildings" and given not in ("buildings", "parcels", None):
        raise ParameterError(f"{where}: input {name!r} is {given}, not buildings or parcels")
    if kind == "area" and given not in ("area", "parcels", "features", "geometries", None):
        raise ParameterError(f"{where}: input {name!r} is read as {given}, not as a polygon layer (a study area)")
    if kind == "area" and given is None and "layer" not in inputs[name] and is_osm_file(inputs[name]["path"]):
        raise ParameterError(f"{where}: input {name!r} is an OpenStreetMap extract: give it a layer (e.g. layer = "
                             '"multipolygons") to read its polygons as the area')


def _check_read_as(name: str, kind: str, spec: dict[str, Any]) -> None:
    """An input read as ``kind`` has no key that applies to another kind only (network_type, dwellings_column)."""
    from urbangng.analyses.inputs import INPUT_KINDS

    for key, only in INPUT_KINDS.items():
        if spec.get(key) is not None and only != kind:
            raise ParameterError(f"input {name!r} has a {key}, which applies to {only} only, and is read as {kind}: "
                                 f"drop {key}, or give this analysis a {only} input")


def _analysis(i: int, spec: Any, inputs: dict[str, dict[str, Any]], seed: int | None) -> dict[str, Any]:
    """One ``[[analyses]]`` table checked against its registry entry; its parameters under their names."""
    where = f"analyses[{i}]"
    if not isinstance(spec, dict) or not isinstance(spec.get("type"), str) or not isinstance(spec.get("input"), str):
        raise ParameterError(f"{where} needs a type and an input, both strings")
    if spec["type"] not in ANALYSES:
        raise ParameterError(f"{where}.type {spec['type']!r} is not an analysis; they are: {', '.join(ANALYSES)}")
    analysis, name = ANALYSES[spec["type"]], spec["input"]
    if name not in inputs:
        raise ParameterError(f"{where}.input {name!r} is not one of the inputs: {', '.join(inputs)}")
    given = given_parameters(spec)
    params = analysis.parse(given, f"{where} ({analysis.name})")
    for p in analysis.parameters:
        if p.reference and params.get(p.name) is not None:
            _check_reference(f"{where}.{p.name}", params[p.name], p.reference, inputs)
    try:
        kind = analysis.resolve_kind(inputs[name].get("kind"), inputs[name]["path"], inputs[name].get("layer"))
        _check_read_as(name, kind, inputs[name])
        analysis.check_parameters(params, kind=kind, random_state=seed)
    except UrbanGNGError as exc:
        raise type(exc)(f"{where} ({analysis.name}): {exc}") from None
    return {"type": analysis.name, "input": name, **{analysis.parameter(k).name: v for k, v in given.items()}}


def _read(path: Path) -> dict[str, Any]:
    from urbangng._support.safefiles import check_path_text

    check_path_text(path.absolute(), what="case file", error=InputFileError)
    if not path.is_file():
        raise InputFileError(f"case file {str(path)!r} does not exist")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{str(path)!r} is not valid TOML: {exc}") from None
    unknown = set(raw) - {"study", "inputs", "analyses", "batch"}
    if unknown:
        raise ParameterError(f"unknown table {sorted(unknown)[0]!r} in {path.name}; the tables are: study, inputs, "
                             "analyses, batch")
    return raw


def _check(raw: dict[str, Any], path: Path) -> CaseStudy:
    """The case of a parsed case file (without its ``[batch]`` table), every key checked."""
    study = _study(raw, path)
    output = (path.parent / study["output"]).resolve()
    if output.suffix.lower() != ".gpkg":
        raise ParameterError(f"study.output must be a .gpkg file, got {study['output']!r}")
    if not output.parent.is_dir():
        raise ParameterError(f"study.output: the folder {str(output.parent)!r} does not exist")
    inputs = _inputs(raw.get("inputs", {}), path)
    raw_analyses = raw.get("analyses", [])
    if not isinstance(raw_analyses, list) or not raw_analyses:
        raise ParameterError(f"{path.name} has no [[analyses]]: add at least one")
    analyses = [_analysis(i, spec, inputs, study.get("seed")) for i, spec in enumerate(raw_analyses, start=1)]
    case = CaseStudy(path.resolve(), study.get("name", path.stem), output, study.get("seed"), inputs, analyses,
                     study.get("description", ""))
    names = [geopackage.fold(n) for n in layer_names(case)]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:  # mesh and simplify both write edges and triangles
        raise ParameterError(f"two analyses of {path.name} would write the layer {twice[0]!r}: a case holds one "
                             "of them; run the other on its own (urbangng mesh / simplify)")
    return case


def load_case(path: str | PathLike[str]) -> CaseStudy:
    """Read and check a case file; every path in it is resolved against the file's folder.

    A case file with a ``[batch]`` table is many cases: read it with :func:`load_cases`.
    """
    path = Path(path)
    raw = _read(path)
    if "batch" in raw:
        raise ParameterError(f"{path.name} has a [batch] table: it is one case per input; run it with urbangng "
                             "batch (load_cases in Python)")
    return _check(raw, path)


def load_cases(path: str | PathLike[str], exclude: Sequence[str | PathLike[str]] = ()) -> list[CaseStudy]:
    """The cases of a case file: itself, or one per path of its ``[batch]`` table.

    ``[batch]`` names the ``input`` that varies and its sources: ``paths``, a
    list, or ``glob``, a pattern (both relative to the case file's folder).
    Case ``i`` is the study with that input's ``path`` replaced, named
    ``"<name> (<file stem>)"`` and written to ``<output stem>_<file stem>.gpkg``
    beside the study's output. Every case is checked as a case file is.

    A glob leaves out exactly the files this batch writes (logged): the
    ``exclude`` paths (the batch's summary and its page) and the outputs an
    earlier run of this case file wrote for the files it matches. Any other
    match is a case, so an input named like an output is read, not skipped.
    """
    import copy

    path = Path(path)
    raw = _read(path)
    if "batch" not in raw:
        return [_check(raw, path)]
    batch = _table(raw.pop("batch"), "batch")
    unknown = set(batch) - {"input", "paths", "glob"}
    if unknown:
        raise ParameterError(f"unknown key batch.{sorted(unknown)[0]}; the keys are: input, paths, glob")
    name = batch.get("input")
    inputs = raw.get("inputs", {})
    if not isinstance(name, str) or not isinstance(inputs, dict) or name not in inputs:
        raise ParameterError(f"batch.input must name one of the inputs ({', '.join(inputs)}), got {name!r}")
    if ("paths" in batch) == ("glob" in batch):
        raise ParameterError("batch needs exactly one of paths (a list of files) and glob (a pattern such as "
                             '"towns/*.gpkg")')
    if "glob" in batch:
        if not isinstance(batch["glob"], str):
            raise ParameterError(f"batch.glob must be a string, got {batch['glob']!r}")
        sources = _glob_sources(path, batch["glob"], Path(_study(raw, path)["output"]), exclude)
    else:
        sources = batch["paths"]
        if not isinstance(sources, list) or not sources or not all(isinstance(p, str) for p in sources):
            raise ParameterError(f"batch.paths must be a non-empty list of strings, got {sources!r}")
    stems = [Path(p).stem.removesuffix(".osm") for p in sources]
    twice = sorted({s for s in stems if stems.count(s) > 1})
    if twice:
        raise ParameterError(f"batch: two inputs are named {twice[0]!r}; each case's outputs are named after its "
                             "input's file, so give them different names")
    study = _study(raw, path)
    output = Path(study["output"])
    cases = []
    for source, stem in zip(sources, stems, strict=True):
        one = copy.deepcopy(raw)
        spec = {k: v for k, v in one["inputs"][name].items() if k != "dataset"}
        one["inputs"][name] = {**spec, "path": source}
        one["study"]["name"] = f"{study.get('name', path.stem)} ({stem})"
        one["study"]["output"] = str(_case_output(output, stem))
        try:
            cases.append(_check(one, path))
        except UrbanGNGError as exc:
            raise type(exc)(f"batch case {stem!r}: {exc}") from None
    return cases


def _case_output(output: Path, stem: str) -> Path:
    """The GeoPackage of a batch case whose input is named ``stem``: ``<output stem>_<stem>.gpkg``."""
    return output.with_name(f"{output.stem}_{stem}{output.suffix}")


def _glob_sources(path: Path, pattern: str, output: Path, exclude: Sequence[str | PathLike[str]]) -> list[str]:
    """The files ``pattern`` matches beside the case file ``path``, but for those this batch writes itself."""
    import logging

    folder = path.resolve().parent
    output = folder / output
    found = sorted(p for p in folder.glob(pattern) if p.is_file())
    if not found:
        raise ParameterError(f"batch.glob {pattern!r} matches no file in {str(path.parent)!r}")
    matched = {p.resolve() for p in found}
    ours = {Path(p).resolve() for p in exclude}
    for match in found:  # each match's outputs, where an earlier run of this case file wrote them
        gpkg = _case_output(output, match.stem.removesuffix(".osm")).resolve()
        for out in (gpkg, gpkg.with_suffix(".html"), gpkg.with_suffix(".resolved.toml")):
            if out in matched and _written_by(out) == str(path.resolve()):
                ours.add(out)
    left = [p for p in found if p.resolve() in ours]
    if left:
        logging.getLogger(__name__).info("batch.glob %r: left out %d files this batch writes: %s", pattern,
                                         len(left), ", ".join(p.name for p in left))
    sources = [str(p) for p in found if p.resolve() not in ours]
    if not sources:
        raise ParameterError(f"batch.glob {pattern!r} matches only files this batch writes (its summary and its "
                             f"cases' outputs) in {str(path.parent)!r}: give a pattern that matches the inputs")
    return sources


def _written_by(path: Path) -> str | None:
    """The case file that wrote ``path``: a GeoPackage's recorded study, or a report's or resolved case's own record."""
    if path.suffix.lower() != ".gpkg":
        return written_by(path)
    try:
        studies = {s for s in geopackage.inventory(path).owners.values() if s is not None}
    except UrbanGNGError:
        return None
    return studies.pop() if len(studies) == 1 else None


#: The files beside an input that are part of it (a Shapefile's, a GML's application schema).
SIBLING_SUFFIXES = (".shx", ".dbf", ".prj", ".cpg", ".qix", ".sbn", ".sbx", ".gfs", ".xsd")
#: Keys that say where a run goes, not what it computes: not in the content hash.
_WHERE_KEYS = ("scheduler", "workers")


def input_files(path: str | PathLike[str]) -> list[Path]:
    """The files whose bytes an input is: the file and its siblings (:data:`SIBLING_SUFFIXES`), or a folder's files."""
    source = Path(path)
    if source.is_dir():  # a FileGDB
        return sorted(p for p in source.rglob("*") if p.is_file())
    siblings = [source.with_suffix(s) for s in SIBLING_SUFFIXES if source.with_suffix(s) != source]
    return [source] + [p for p in siblings if p.is_file()]


def case_hash(case: CaseStudy) -> str:
    """A content hash of a case: its resolved keys, urbangng's version and every input's bytes (SHA-256).

    An input's bytes are those of its file and siblings (:func:`input_files`).
    The keys that only say where a tiled run goes (``scheduler``,
    ``workers``) are left out. Equal hashes mean that a run would read the
    same case and the same data: ``urbangng batch`` skips a case whose
    outputs record its hash.
    """
    import hashlib
    import json

    from urbangng._support.metadata import __version__

    digest = hashlib.sha256()
    analyses = [{k: v for k, v in spec.items() if k not in _WHERE_KEYS} for spec in case.analyses]
    keys = {"urbangng": __version__, "name": case.name, "output": str(case.output), "seed": case.seed,
            "inputs": case.inputs, "analyses": analyses, "description": case.description}
    digest.update(json.dumps(keys, sort_keys=True, default=str).encode())
    for name in sorted(case.inputs):
        for part in input_files(case.inputs[name]["path"]):
            digest.update(b"\0" + name.encode() + b"\0" + os.fsencode(part.name) + b"\0")
            with part.open("rb") as f:
                for block in iter(lambda f=f: f.read(1 << 20), b""):
                    digest.update(block)
    return digest.hexdigest()


def prefixes(case: CaseStudy) -> list[str]:
    """Each analysis's name in the run: its type, numbered from the second of a type on (``density_2``)."""
    types = [spec["type"] for spec in case.analyses]
    return [t if types[:i].count(t) == 0 else f"{t}_{types[:i].count(t) + 1}" for i, t in enumerate(types)]


def layer_names(case: CaseStudy) -> list[str]:
    """The layers a run of the case writes, in order (``density_nodes``, then ``density_nodes_2``)."""
    names = []
    for spec, prefix in zip(case.analyses, prefixes(case), strict=True):
        analysis = ANALYSES[spec["type"]]
        params = analysis.parse(given_parameters(spec), analysis.name)
        names += [name + prefix[len(analysis.name):] for name in analysis.layer_names(params)]
    return names


#: The resolved case's line that records the case's content hash (:func:`urbangng.faces.casefile.case_hash`).
HASH_PREFIX = "# case hash (SHA-256 of the case and its inputs): "


#: The resolved case's line that records the run: its seconds and key metrics (JSON), for a batch's summary.
RUN_PREFIX = "# run (JSON): "


#: The resolved case's line that records which case file wrote it.
CASE_PREFIX = "# case file: "


#: The report's ``<meta>`` name that records which case file wrote it.
CASE_META = "urbangng-case"


def written_by(path: Any) -> str | None:
    """The case file (absolute) a report or resolved case at ``path`` records (None: none recorded, or no file)."""
    from html import unescape
    from pathlib import Path

    try:
        with Path(path).open(encoding="utf-8", errors="surrogateescape") as f:
            head = f.read(8192)
    except OSError:
        return None
    for line in head.splitlines()[:6]:
        if line.startswith(CASE_PREFIX):
            return line[len(CASE_PREFIX):]
    found = re.search(rf"<meta name='{CASE_META}' content=(\"[^\"]*\"|'[^']*')", head)
    if not found:
        return None
    # The report names its case file from its own folder, as it names every file.
    return str((Path(path).parent / unescape(found.group(1)[1:-1])).resolve())


@dataclass
class CaseRun:
    """What :func:`run_case` did: each analysis's run and layers, and the files written."""

    case: CaseStudy
    results: list[tuple[str, AnalysisRun]]
    paths: list[str]
    #: :func:`urbangng.faces.casefile.case_hash` of the case as it ran (recorded in the resolved case).
    content_hash: str = ""
    #: How long the case ran, from its first check to its report (recorded in the resolved case).
    seconds: float = 0.0

    def key_metrics(self) -> dict[str, Any]:
        """Each analysis's key metrics (its registry entry's ``key_metrics``), keyed ``<analysis>.<metric>``."""
        out = {}
        for prefix, run in self.results:
            metrics = run.metrics
            for key in run.analysis.key_metrics:
                value = metrics.get(key)
                if isinstance(value, (bool, int, float, str)):
                    out[f"{prefix}.{key}"] = value.item() if hasattr(value, "item") else value
        return out
