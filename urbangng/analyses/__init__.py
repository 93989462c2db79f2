"""The registry of planning uses, read by every face: what each use takes, runs, writes and says.

A planning use lives in two files: its domain module (:mod:`urbangng.domains`)
and its analysis module here, which declares its entry (:class:`Analysis`), its
runner, its summary lines and its findings. ``parameters`` holds the parameter
model, ``inputs`` the input kinds and their loader, ``model`` the entry and the
run, ``wording`` a planner's words, and ``registry`` every entry by name.
"""

from typing import TYPE_CHECKING

from urbangng._lazy import lazy_names

if TYPE_CHECKING:
    from urbangng.analyses.inputs import KINDS, input_parameters, load_input, parse_input
    from urbangng.analyses.model import Analysis, AnalysisRun
    from urbangng.analyses.parameters import Parameter
    from urbangng.analyses.registry import ANALYSES, describe, run_analysis
    from urbangng.analyses.wording import Figure, Findings

__all__ = [
    "ANALYSES",
    "KINDS",
    "Analysis",
    "AnalysisRun",
    "Figure",
    "Findings",
    "Parameter",
    "describe",
    "input_parameters",
    "load_input",
    "parse_input",
    "run_analysis",
]

#: Public name -> the module it lives in.
_LAZY = {
    "ANALYSES": "urbangng.analyses.registry",
    "describe": "urbangng.analyses.registry",
    "run_analysis": "urbangng.analyses.registry",
    "KINDS": "urbangng.analyses.inputs",
    "input_parameters": "urbangng.analyses.inputs",
    "load_input": "urbangng.analyses.inputs",
    "parse_input": "urbangng.analyses.inputs",
    "Analysis": "urbangng.analyses.model",
    "AnalysisRun": "urbangng.analyses.model",
    "Parameter": "urbangng.analyses.parameters",
    "Figure": "urbangng.analyses.wording",
    "Findings": "urbangng.analyses.wording",
}

__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())
