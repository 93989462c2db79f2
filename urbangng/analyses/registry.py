"""The registry of planning uses: every use's entry by name, what a face reads of them, and one run of one."""

from __future__ import annotations

import contextlib
import logging
import time
from typing import Any

from urbangng.analyses import acupuncture, bikepaths, density, mesh, simplification, wifi
from urbangng.analyses.inputs import KINDS, input_parameters, input_parameters_for
from urbangng.analyses.model import Analysis, AnalysisRun
from urbangng.analyses.parameters import Parameter

#: Every planning use, by name, in the order the command line lists them.
ANALYSES: dict[str, Analysis] = {use.ENTRY.name: use.ENTRY for use in (
    mesh, simplification, density, acupuncture, bikepaths, wifi)}

log = logging.getLogger(__name__)

__all__ = ["ANALYSES", "describe", "run_analysis"]


def describe() -> dict[str, Any]:
    """The registry as plain data (JSON): every analysis, its kinds, per-kind defaults and parameters.

    What a face in another process reads (the QGIS provider runs urbangng as a command, out of QGIS's own
    process, and builds its forms from this), so that no face keeps a parameter list of its own. An
    analysis's ``inputs`` names the input parameters (``input``) that apply to what it reads.
    """
    def parameter(p: Parameter) -> dict[str, Any]:
        return {"name": p.name, "flag": p.flag, "type": p.type.__name__, "default": p.default, "help": p.help,
                "required": p.required, "nullable": p.nullable, "choices": list(p.choices),
                "reference": p.reference, "group": p.group, "low": p.low, "high": p.high}

    return {
        "kinds": KINDS,
        "input": [parameter(p) for p in input_parameters()],
        "analyses": {name: {"title": a.title, "kinds": list(a.kinds), "count": a.count,
                            "kind_defaults": {k: dict(v) for k, v in a.kind_defaults.items()},
                            "parameters": [parameter(p) for p in a.parameters],
                            "inputs": [p.name for p in input_parameters_for(a.kinds_read)]}
                     for name, a in ANALYSES.items()},
    }


def run_analysis(
    name: str,
    data: Any,
    *,
    kind: str,
    random_state: Any = None,
    progress: bool = False,
    **params: Any,
) -> AnalysisRun:
    """Run one planning use on loaded data with its parameters (by name; reference parameters loaded).

    Parameters
    ----------
    name : str
        An entry of :data:`ANALYSES`.
    data : GeoDataFrame or RoadNetwork
        The input, from :func:`load_input` with ``kind``.
    kind : str
        The input's kind: it chooses the defaults (parcels weigh by ``area_m2``).
    random_state : int, Generator or None
        Seed of every random step.
    progress : bool
        Show progress bars.
    **params
        The analysis's parameters (:attr:`Analysis.parameters`), by name or alias.

    Returns
    -------
    AnalysisRun
    """
    from urbangng._support.feedback import each_warning_once, info_as_debug
    from urbangng._support.progress import stage

    analysis = ANALYSES[name]
    named = {analysis.parameter(k).name: v for k, v in params.items()}
    values = analysis.check_parameters(named, kind=kind, random_state=random_state, progress=progress)
    start = time.perf_counter()
    run = AnalysisRun(analysis, kind, values, data, None)
    # The function gets its own parameters (not the run's extras), and GNG2D's only where set (else its defaults).
    extras = {p.name for p in analysis.extra if p.group == "run"}
    call = {k: v for k, v in values.items() if k not in extras and (k not in analysis.gng_names or v is not None)}
    # A planning use repeats the pipeline (Wi-Fi tries one count after another): its stages' INFO lines would
    # bury the log, so they count as DEBUG, and one line says what ran. For mesh and simplify the stages are
    # the news.
    with contextlib.nullcontext() if analysis.stages_at_info else info_as_debug(), each_warning_once(), stage(name):
        if analysis.runner is not None:
            run.result = analysis.runner(run, data, call, random_state=random_state, progress=progress)
        else:
            count = (call.pop(analysis.count),) if analysis.count else ()
            run.result = analysis.functions()[0](data, *count, random_state=random_state,
                                                           progress=progress, **call)
    run.seconds = time.perf_counter() - start
    run.extras.update(_source_counts(run))
    if not analysis.stages_at_info:
        log.info("%s on %s: %s (%.1f s)", name, kind, ", ".join(analysis.layer_names(values)), run.seconds)
    return run


def _source_counts(run: AnalysisRun) -> dict[str, Any]:
    """How many of the buildings' dwellings the data counts and how many were estimated, for the measures."""
    sources = run.sources
    if sources is None:
        return {}
    return {"dwellings_counted": sum(sources.dwellings_counted.values()), "dwellings_estimated": sources.n_estimated,
            "storeys_known": sources.storeys_known}
