"""Scripted case studies: ``urbangng run CASE.toml`` runs every analysis of a case file.

The case file is read and checked by :mod:`urbangng.faces.casefile` (its format is
described there and in docs/case_studies.md); this module runs it: each input
is loaded once per kind, each analysis runs through the registry
(:func:`urbangng.analyses.registry.run_analysis`), and the layers of every analysis
are written at the end, in one GeoPackage transaction with the HTML report
and the resolved case beside it, so a run that fails halfway changes none of
them.
"""

from __future__ import annotations

import os
import re
import time
from os import PathLike
from pathlib import Path
from typing import Any

from urbangng._errors import AnalysisFailedError, OutputExistsError, ParameterError, UrbanGNGError, failure_text
from urbangng.analyses.model import AnalysisRun
from urbangng.analyses.registry import ANALYSES
from urbangng.faces.casefile import (
    ABOUT_KEYS,
    CaseRun,
    CaseStudy,
    case_hash,
    example,
    given_parameters,
    layer_names,
    load_case,
    prefixes,
)

__all__ = [
    "CaseStudy",
    "example",
    "layer_names",
    "load_case",
    "run_case",
]


def _run_one(case: CaseStudy, spec: dict[str, Any], loaded: dict[tuple[str, str], Any], progress: bool) -> AnalysisRun:
    """One analysis of the case, each input loaded once per kind and kept in ``loaded``."""
    from urbangng._support.progress import stage
    from urbangng.analyses.inputs import load_input
    from urbangng.analyses.registry import run_analysis

    analysis = ANALYSES[spec["type"]]

    def load(name: str, kind: str) -> Any:
        source = case.inputs[name]
        if (name, kind) not in loaded:
            keywords = {k: v for k, v in source.items() if k not in ("path", "dataset", "kind", *ABOUT_KEYS)}
            try:
                with stage("read"):
                    loaded[name, kind] = load_input(kind, source["path"], **keywords)
            except UrbanGNGError as exc:  # which input, and its case-file keys in what to do
                text = re.sub(r"\(?--assume-crs( \S+)? on the command line\)?", f"assume_crs in [inputs.{name}]",
                              re.sub(r"\(?--layer( on the command line)?\)?", f"layer in [inputs.{name}]", str(exc)))
                raise type(exc)(f"input {name!r}: {text}") from None
        return loaded[name, kind]

    source = case.inputs[spec["input"]]
    kind = analysis.resolve_kind(source.get("kind"), source["path"], source.get("layer"))
    params = analysis.parse(given_parameters(spec), analysis.name)
    for p in analysis.parameters:
        if p.reference and params.get(p.name) is not None:
            params[p.name] = load(params[p.name], case.inputs[params[p.name]].get("kind", p.reference))
    return run_analysis(analysis.name, load(spec["input"], kind), kind=kind, random_state=case.seed,
                        progress=progress, **params)


def run_case(case: CaseStudy | str | PathLike[str], *, overwrite: bool = False, progress: bool = False) -> CaseRun:
    """Run every analysis of a case study, then write its GeoPackage, HTML report and resolved case.

    Every target is checked before any work (absent or a regular file, not an input). Nothing
    is written until every analysis has run and the report is built; then the
    layers go into the GeoPackage in one transaction, and the report and
    resolved case replace theirs together with that commit: after a failure
    the earlier outputs are as they were. With ``overwrite`` the layers this
    case study wrote before are replaced (or dropped, if this run no longer
    writes them); every other layer of the GeoPackage is kept, and one of the
    same name that urbangng did not write is refused. An error in an analysis names the study and the
    analysis (``study 'Tenerife', analyses[2] (density): ...``); an exception that is no
    :class:`~urbangng.UrbanGNGError` (a fault of urbangng's or a library's) becomes an
    :class:`~urbangng.AnalysisFailedError` saying so in one line, with the exception as its cause.
    """
    from urbangng._support.feedback import each_warning_once
    from urbangng._support.progress import stage
    from urbangng.faces.report import report_html, resolved_toml
    from urbangng.output.export import write_layers

    start = time.perf_counter()
    case = case if isinstance(case, CaseStudy) else load_case(case)
    targets = _check_targets(case, overwrite)
    content_hash = case_hash(case)  # before any input is read: the data this run reads
    loaded: dict[tuple[str, str], Any] = {}
    results: list[tuple[str, AnalysisRun]] = []
    layers: dict[str, Any] = {}
    # the analyses of a study share its inputs, and their faults: each said once
    with each_warning_once(), stage("case study", len(case.analyses)) as advance:
        for i, (spec, prefix) in enumerate(zip(case.analyses, prefixes(case), strict=True), start=1):
            results.append((prefix, _run_numbered(case, spec, i, loaded, progress)))
            layers.update({layer + prefix[len(spec["type"]):]: gdf for layer, gdf in results[-1][1].to_gdfs().items()})
            advance(1)
    done = CaseRun(case, results, [str(t) for t in targets], content_hash)
    with stage("report"):
        report = report_html(done)
    done.seconds = time.perf_counter() - start
    with stage("write"):
        write_layers(layers, case.output, overwrite=overwrite, study=str(case.source),
                     sidecars={targets[1]: report, targets[2]: resolved_toml(done)},
                     sidecar_check=lambda: _check_reports(case, targets[1:], overwrite))
    return done


def _check_reports(case: CaseStudy, reports: list[Path], overwrite: bool) -> None:
    """The study's report and resolved case may be put in place now: under the GeoPackage's write lock.

    Another study's are never replaced, even with ``overwrite``; without it, neither are ones that appeared
    since the check before the work (another run of this study, at the same time).
    """
    from urbangng.faces.casefile import written_by

    for target in reports:
        if not os.path.lexists(target):
            continue
        owner = written_by(target)
        if owner is not None and owner != str(case.source):
            raise OutputExistsError(f"{str(target)!r} is the report of another study ({owner}), written while this "
                                    "one ran; nothing was changed: give this study another output")
        if not overwrite:
            raise OutputExistsError(f"{str(target)!r} appeared while the study ran (another run wrote it); nothing "
                                    "was changed: pass overwrite=True (--overwrite) to replace it")


def _run_numbered(case: CaseStudy, spec: dict[str, Any], i: int, loaded: dict[tuple[str, str], Any],
                  progress: bool) -> AnalysisRun:
    """Analysis ``i`` of the case; an error names the study and the analysis in one line."""
    try:
        return _run_one(case, spec, loaded, progress)
    except UrbanGNGError as exc:
        raise type(exc)(f"study {case.name!r}, analyses[{i}] ({spec['type']}): {exc}") from None
    except Exception as exc:  # noqa: BLE001 - a library's or urbangng's own fault: one line, the cause kept
        raise AnalysisFailedError(f"study {case.name!r}, analyses[{i}] ({spec['type']}) failed: "
                                  f"{failure_text(exc)}") from exc


def _check_targets(case: CaseStudy, overwrite: bool) -> list[Path]:
    """The study's three output files, checked before any work.

    Each is absent or a regular file that can be written, and none is an input or the case file itself. The
    report and the resolved case of another study (they record their case file) are never replaced.
    Without ``overwrite``, the report and the resolved case must not exist, and
    the GeoPackage may exist only if it holds no earlier run of this study and
    none of its layer names (a planner's project file takes a study's layers
    beside its own; the study's layers are marked with its case file).
    """
    from urbangng._support.safefiles import check_output_path
    from urbangng.output.export import check_writable

    targets = [case.output, case.output.with_suffix(".html"), case.output.with_suffix(".resolved.toml")]
    for target in targets:
        check_output_path(target, what="study output", reserve=len("-journal") if target == case.output else 0)
        if target.resolve() == case.source.resolve() or (target.exists() and os.path.samefile(target, case.source)):
            raise ParameterError(f"study.output: {str(target)!r} is the case file itself, which a run would replace "
                                 "with its report; give the output another name (the report is named after it)")
        for name, spec in case.inputs.items():
            source = Path(spec["path"])
            if target.resolve() == source.resolve() or (target.exists() and os.path.samefile(target, source)):
                raise ParameterError(f"study.output: {str(target)!r} is input {name!r} of the study; write the "
                                     "results to another file, so the input stays as it is")
    from urbangng.faces.casefile import written_by

    for target in targets[1:]:
        owner = written_by(target)
        if owner is not None and owner != str(case.source):
            raise OutputExistsError(f"{str(target)!r} is the report of another study ({owner}); it is never replaced, "
                                    "even with --overwrite: give this study another output (or delete that report, "
                                    "if the study is the same)")
    existing = [str(t) for t in targets[1:] if t.exists()]
    if existing and not overwrite:
        raise OutputExistsError(f"{existing[0]!r} exists already; pass overwrite=True (--overwrite) to replace the "
                                "study's outputs")
    check_writable(layer_names(case), case.output, driver="GPKG", overwrite=overwrite, study=str(case.source))
    return targets
