"""The analysis registry: one description per planning use, read by every face.

Each planning use is one :class:`Analysis` entry in :data:`ANALYSES`: the
library function it runs, the input kinds it takes (with the defaults that
depend on the kind), its parameters, the layers it writes and the summary
lines it prints. The command line (:mod:`urbangng.cli`), the case-study runner
(:mod:`urbangng.casestudy`) and any other face build their options from it and
call :func:`load_input` and :func:`run_analysis`, so no face keeps a parameter
list, a default or a check of its own.

The parameters are read from the functions' signatures (names, defaults and
type hints) and their numpydoc docstrings (help text), plus GNG2D's own
parameters (the keywords of :class:`urbangng.GNG2D`). One word names a
parameter everywhere: the Python keyword is the TOML key, and the CLI flag is
the same word with dashes (``target_coverage``, ``--target-coverage``). Older
spellings stay as aliases (``--coverage``, ``-n``). Nothing here imports a
planning module until a parameter list or a run is asked for, so that
``urbangng --help`` answers at once.

Examples
--------
>>> from urbangng.analyses import ANALYSES
>>> list(ANALYSES)
['mesh', 'simplify', 'density', 'hotspots', 'bikepaths', 'wifi']
>>> ANALYSES["wifi"].parameter("radius").name
'radius_m'
>>> ANALYSES["density"].defaults("parcels")["weight"]
'area_m2'
"""

from __future__ import annotations

import ast
import contextlib
import functools
import importlib
import inspect
import logging
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib.util import find_spec
from pathlib import Path
from typing import Any, Literal

from urbangng._errors import ParameterError

__all__ = ["ANALYSES", "KINDS", "Analysis", "AnalysisRun", "Parameter", "describe", "input_parameters", "load_input",
           "parse_input", "run_analysis"]

#: Input kinds: how a source is read (:func:`load_input`).
KINDS = {
    "geometries": "every vertex of every feature, as the layer is",
    "features": "one point per feature (a polygon's centroid), as the layer is",
    "buildings": "building footprints, with floor_area_m2 and dwellings (load_buildings)",
    "parcels": "cadastral parcels, with area_m2 (load_parcels)",
    "roads": "a street network: an OSM extract or a line layer (load_roads)",
    "barriers": "corridors a mesh must not bridge: an OSM extract's railways, motorways, rivers and water, "
                "or a line or polygon layer (load_barriers)",
    "area": "a study area: a polygon layer, its polygons taken together (load_area)",
}
#: Older names of kinds.
KIND_ALIASES = {"points": "features"}
#: Parameters every face sets itself: the seed (``--seed``, ``study.seed``) and the progress bars.
FACE_PARAMETERS = ("random_state", "progress")
_EMPTY = inspect.Parameter.empty

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Parameter:
    """One parameter of an analysis, as every face shows and takes it.

    ``type`` is ``int``, ``float``, ``str`` or ``bool``; ``nullable`` means
    None is allowed (the word ``"none"`` in text). A ``reference`` parameter
    names another layer, read as that kind: a file on the command line, an
    input's name in a case file. ``low`` and ``high`` are the range a form
    may offer; the analysis's own checks are the judge.
    """

    name: str
    type: type
    default: Any = None
    help: str = ""
    required: bool = False
    nullable: bool = False
    #: The allowed words: of a ``str`` parameter, its values; of a number, the words it takes besides (``"auto"``).
    choices: tuple[str, ...] = ()
    #: Old spellings of the name (CLI flags and TOML keys), and of values (``{"greedy": "greedy_triangulation"}``).
    aliases: tuple[str, ...] = ()
    value_aliases: Mapping[str, str] = field(default_factory=dict)
    short: str | None = None
    reference: str | None = None
    group: str = "analysis"
    low: float | None = None
    high: float | None = None
    metavar: str | None = None

    @property
    def flag(self) -> str:
        """The CLI flag: the name with dashes (``--target-coverage``)."""
        return "--" + self.name.replace("_", "-")

    def value(self, raw: Any, where: str) -> Any:
        """A case file's value as the function takes it: type checked, ``"none"`` and value aliases resolved."""
        if isinstance(raw, str) and raw.lower() == "none" and self.nullable:
            return None
        if isinstance(raw, str) and raw in self.value_aliases:
            raw = self.value_aliases[raw]
        if self.type is not str and isinstance(raw, str) and raw in self.choices:
            return raw  # a number's word (tiles = "auto")
        want = self.type
        ok = isinstance(raw, want) and not (want is int and isinstance(raw, bool))
        if want is float:
            ok = isinstance(raw, (int, float)) and not isinstance(raw, bool)
            raw = float(raw) if ok else raw
        if not ok:
            names = {int: "a whole number", float: "a number", str: "a string", bool: "true or false"}
            none = ' or "none"' if self.nullable else ""
            words = "".join(f' or "{c}"' for c in self.choices) if want is not str else ""
            raise ParameterError(f"{where}.{self.name} must be {names[want]}{words}{none}, got {raw!r}")
        if self.choices and want is str and raw not in self.choices:
            raise ParameterError(f"{where}.{self.name} must be one of {', '.join(map(repr, self.choices))}, "
                                 f"got {raw!r}")
        return raw


def _function(path: str) -> Callable:
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def _docstring_help(doc: str | None) -> dict[str, str]:
    """Parameter name -> description, from a numpydoc ``Parameters`` section."""
    lines = inspect.cleandoc(doc or "").splitlines()
    out: dict[str, str] = {}
    try:
        start = next(i for i in range(len(lines) - 1) if lines[i].strip() == "Parameters"
                     and set(lines[i + 1].strip()) == {"-"}) + 2
    except StopIteration:
        return out
    names: list[str] = []
    for i in range(start, len(lines)):
        line = lines[i]
        if i + 1 < len(lines) and line.strip() and set(lines[i + 1].strip()) == {"-"}:
            break  # the next section
        if line and not line[0].isspace():
            names = [n.strip().lstrip("*") for n in line.split(":")[0].split(",")]
            for n in names:
                out[n] = ""
        elif names:
            for n in names:
                out[n] = (out[n] + " " + line.strip()).strip()
    return out


#: Abbreviations whose full stop ends no sentence.
_ABBREVIATIONS = ("e.g", "i.e", "et al", "etc", "cf", "vs")


def first_sentence(text: str) -> str:
    """The first sentence of a help text, for a one-line CLI help (``e.g.`` and ``et al.`` end none)."""
    for match in re.finditer(r"(?<=[a-z0-9)\]'`])[.;](?=\s|$)", text):
        if not text[: match.start()].lower().endswith(_ABBREVIATIONS):
            return text[: match.start() + 1].rstrip(";")
    return text


def _from_annotation(annotation: Any, default: Any) -> dict[str, Any]:
    """Type, nullability and choices from a signature's (string) type hint."""
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))
    parts = [p.strip().strip("'\"") for p in re.split(r"\|(?![^\[]*\])", text)]
    spec: dict[str, Any] = {"nullable": "None" in parts or default is None}  # a required one's default is _EMPTY
    for part in parts:
        if part.startswith("Literal["):
            spec["type"], spec["choices"] = str, tuple(ast.literal_eval("(" + part[8:-1] + ",)"))
            break
        if part in ("bool", "int", "float", "str"):
            spec["type"] = {"bool": bool, "int": int, "float": float, "str": str}[part]
            break
    spec.setdefault("type", type(default) if isinstance(default, (bool, int, float, str)) else str)
    return spec


def parameters_of(function: Callable, *, skip: int = 1, group: str = "analysis",
                  overrides: Mapping[str, Mapping[str, Any]] | None = None) -> list[Parameter]:
    """The parameters of ``function`` after its first ``skip`` (the data), from its signature and docstring."""
    doc = _docstring_help(function.__doc__)  # a class documents its __init__'s parameters itself, as GNG2D does
    out = []
    for p in list(inspect.signature(function).parameters.values())[skip:]:
        if p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL) or p.name in FACE_PARAMETERS:
            continue
        default = None if p.default is _EMPTY else p.default
        spec = {**_from_annotation(p.annotation, p.default), "default": default,
                "required": p.default is _EMPTY, "help": doc.get(p.name, ""), "group": group,
                **(overrides or {}).get(p.name, {})}
        out.append(Parameter(p.name, **spec))
    return out


#: The upper limits the library's checks enforce, by parameter, read from where each is declared (so a form never
#: offers what the run refuses).
_HIGHS = {"lloyd_iter": "urbangng.gng.estimator:MAX_LLOYD_ITER",
          "gi_permutations": "urbangng.domains.acupuncture:GI_MAX_PERMUTATIONS",
          "stability": "urbangng.domains.acupuncture:STABILITY_MAX_RUNS"}


def _high(name: str, given: float | None = None) -> float | None:
    """The upper limit of parameter ``name``: the library's own (:data:`_HIGHS`), else ``given``."""
    return _function(_HIGHS[name]) if name in _HIGHS else given


def gng_parameters(overrides: Mapping[str, Mapping[str, Any]] | None = None) -> list[Parameter]:
    """GNG2D's own parameters (its keywords but the node count, seed and progress bar)."""
    from urbangng.gng import GNG2D

    # Unset (None) means the use's own default: GNG2D's, or the one a use sets for itself (hot points train
    # with the exponential schedule). So a face passes only what its user gave.
    ranges = {"eps_winner": (0.0, 1.0), "eps_neighbor": (0.0, 1.0), "final_step_ratio": (0.0, 1.0),
              "epoch_length": (1, None), "n_iter": (1, None), "lloyd_iter": (0, None)}
    return [replace(p, default=None, nullable=True, low=ranges.get(p.name, (None, None))[0],
                    high=_high(p.name, ranges.get(p.name, (None, None))[1]),
                    help=p.help if p.default is None or "default" in p.help else f"{p.help} (default {p.default})")
            for p in parameters_of(GNG2D, skip=1, group="gng", overrides=overrides)]


#: The input parameters that apply to one kind of input only (the others, to every kind).
INPUT_KINDS = {"network_type": "roads", "dwellings_column": "buildings", "levels_column": "buildings",
               "height_column": "buildings", "default_levels": "buildings", "storey_height_m": "buildings"}
#: What a case file may also call an input parameter (``levels = "NB_ETAGES"``), and the flags it has besides.
_INPUT_OVERRIDES = {
    "assume_crs": {"metavar": "CRS"}, "layer": {"metavar": "NAME"}, "encoding": {"metavar": "ENCODING"},
    "dwellings_column": {"aliases": ("dwellings",), "metavar": "COLUMN"},
    "levels_column": {"aliases": ("levels",), "metavar": "COLUMN"},
    "height_column": {"aliases": ("height",), "metavar": "COLUMN"},
    "default_levels": {"metavar": "STOREYS", "low": 0.0}, "storey_height_m": {"metavar": "METRES", "low": 0.0},
}


@functools.cache
def input_parameters() -> tuple[Parameter, ...]:
    """The parameters of :func:`load_input` after the kind and source."""
    return tuple(parameters_of(load_input, skip=2, group="input", overrides=_INPUT_OVERRIDES))


def input_parameters_for(kinds: set[str] | frozenset[str]) -> tuple[Parameter, ...]:
    """The input parameters that apply to an input read as one of ``kinds``."""
    return tuple(p for p in input_parameters() if INPUT_KINDS.get(p.name, next(iter(kinds), "")) in kinds)


def parse_input(values: Mapping[str, Any], where: str, *, also: Sequence[str] = ()) -> dict[str, Any]:
    """An input's kind and :func:`load_input` keywords (a case file's ``[inputs.NAME]``), type checked.

    The kind may be absent (each analysis then reads the input as its
    default kind) or an old name (``points``). A parameter may be given by an
    alias (``levels`` for ``levels_column``). ``also`` names the keys the
    caller takes itself (a case file's ``path``, ``source``), for the message
    that lists the keys.
    """
    params = {key: p for p in input_parameters() for key in (p.name, *p.aliases)}
    parsed: dict[str, Any] = {}
    for key, value in values.items():
        if key == "kind":
            kind = KIND_ALIASES.get(value, value) if isinstance(value, str) else None
            if kind not in KINDS:
                raise ParameterError(f"{where}.kind must be one of {', '.join(KINDS)}, got {value!r}")
            parsed["kind"] = kind
        elif key in params:
            p = params[key]
            if p.name in parsed:
                raise ParameterError(f"{where}.{p.name} is given twice (two names of one key): keep one")
            parsed[p.name] = p.value(value, where)
        else:
            raise ParameterError(f"unknown key {where}.{key}; the keys are: {', '.join(also)}{', ' if also else ''}"
                                 f"kind, {', '.join(p.name for p in input_parameters())}")
    return parsed


@dataclass(frozen=True)
class Analysis:
    """One planning use, described once for every face.

    Parameters
    ----------
    name : str
        The command and the case file's ``type``.
    title : str
        One line on what it does.
    functions : tuple of str
        ``"module:function"`` of the function it runs; its signature (after
        the data) gives the parameters. A mesh-based use lists
        :func:`urbangng.mesh_from` first.
    kinds : tuple of str
        The input kinds it takes (:data:`KINDS`); the first is the default,
        except that an OSM extract is read as ``buildings`` (or ``roads``)
        when the use takes them.
    count : str or None
        The parameter that counts the nodes (given positionally).
    layers : callable
        ``layers(params) -> list[str]``: the layers a run writes.
    summary : str
        ``"module:function"`` of ``lines(run) -> list[str]``, its summary lines.
    findings : str
        ``"module:function"`` of ``findings(run, suffix) -> Findings``, what the run
        found in a planner's words (:mod:`urbangng.findings`), for the report.
    check : tuple of str
        ``"module:function"`` of the functions' own parameter checks, each
        called with the parameters it names (and GNG2D's, if it takes
        ``**gng_params``), so every check exists once, in the library.
    kind_defaults : mapping
        Kind -> defaults that replace the function's for that kind.
    overrides : mapping
        Parameter -> fields of :class:`Parameter` to set (aliases, help).
    extra : tuple of Parameter
        Parameters of the run that the functions do not take (what to write, what to add).
    gng : bool
        Whether GNG2D's parameters apply.
    runner : callable, optional
        ``runner(run, data, params, *, random_state, progress) -> result`` for
        a use that is more than one call of its function (simplify meshes
        first; hot points may add a stability study). Default: the function
        called with the data, the count and the parameters.
    stages_at_info : bool
        Log the pipeline's stages (mesh, training, reconstruction) at INFO;
        otherwise they count as DEBUG and one INFO line says what ran.
    gdfs : callable, optional
        ``gdfs(run) -> {name: GeoDataFrame}``, the layers of a run, when they
        depend on its parameters; default: ``run.result.to_gdfs()``.
    context : bool
        Draw the input under the run's map (a mesh's or a simplification's;
        the planning uses draw their own buildings or streets).
    key_metrics : tuple of str
        The metrics a batch summary puts side by side (those a run has).
    buildings_by_schema : bool
        Read a polygon layer with a building schema's fields as ``buildings``
        when no kind is given (:func:`urbangng.loaders.schemas.is_building_layer`).
    """

    name: str
    title: str
    functions: tuple[str, ...]
    kinds: tuple[str, ...]
    count: str | None
    layers: Callable[[Mapping[str, Any]], list[str]]
    summary: str
    findings: str
    check: tuple[str, ...] = ()
    kind_defaults: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    extra: tuple[Parameter, ...] = ()
    gng: bool = True
    runner: Callable[..., Any] | None = None
    stages_at_info: bool = False
    gdfs: Callable[[AnalysisRun], dict[str, Any]] | None = None
    context: bool = False
    key_metrics: tuple[str, ...] = ()
    buildings_by_schema: bool = False

    @cached_property
    def parameters(self) -> tuple[Parameter, ...]:
        """Every parameter, in the order a form shows them: the function's, the run's, then GNG2D's."""
        seen: dict[str, Parameter] = {}
        for path in self.functions:
            for p in parameters_of(_function(path), overrides=self.overrides):
                if p.name in seen:  # mesh_from's and the use's own weight, say: the first describes it
                    continue
                if p.name == self.count:
                    p = replace(p, required=True, nullable=False, short="-n", metavar="M", low=3)
                seen[p.name] = p
        first = [seen.pop(self.count)] if self.count in seen else []  # the node count leads every form
        params = [p if p.name not in _HIGHS else replace(p, high=_high(p.name))
                  for p in first + list(seen.values()) + list(self.extra)]
        if self.gng:
            params += gng_parameters(self.overrides)
        return tuple(params)

    @cached_property
    def kinds_read(self) -> frozenset[str]:
        """Every kind a run reads: its input's and its reference layers' (a bike network's buildings)."""
        return frozenset(self.kinds) | {p.reference for p in self.parameters if p.reference}

    @cached_property
    def gng_names(self) -> frozenset[str]:
        """The names of GNG2D's parameters among this use's (passed on only when set)."""
        return frozenset(p.name for p in self.parameters if p.group == "gng")

    def parameter(self, name: str) -> Parameter:
        """A parameter by its name or an alias."""
        for p in self.parameters:
            if name == p.name or name in p.aliases:
                return p
        raise ParameterError(f"{self.name} has no parameter {name!r}; they are: "
                             f"{', '.join(p.name for p in self.parameters)}")

    def parse(self, values: Mapping[str, Any], where: str) -> dict[str, Any]:
        """Values by name or alias (a case file's table, a form's fields), under their names and type checked.

        ``"none"`` and value aliases are resolved; a required parameter must
        be there. Errors name ``where`` (``analyses[2] (wifi)``) and the key.
        """
        known = {key for p in self.parameters for key in (p.name, *p.aliases)}
        parsed, keys = {}, {}
        for key, value in values.items():
            if key not in known:
                raise ParameterError(f"unknown key {where}.{key}; the keys are: "
                                     f"{', '.join(p.name for p in self.parameters)}")
            p = self.parameter(key)
            if p.name in parsed:
                raise ParameterError(f"{where}.{p.name} is given twice (as {keys[p.name]} and {key}, two names of "
                                     "one parameter): keep one")
            parsed[p.name], keys[p.name] = p.value(value, where), key
        for p in self.parameters:
            if p.required and p.name not in parsed:
                raise ParameterError(f"{where} needs {p.name}")
        return parsed

    def defaults(self, kind: str) -> dict[str, Any]:
        """Each parameter's default for an input of this kind."""
        values = {p.name: p.default for p in self.parameters}
        values.update(self.kind_defaults.get(kind, {}))
        return values

    def resolve_kind(self, kind: str | None, source: Any, layer: str | None = None, *, sniff: bool = True) -> str:
        """The kind to read ``source`` as: the one given (checked), or this use's default for it.

        The default of an OSM extract is its buildings (or roads); with
        ``buildings_by_schema``, a polygon layer whose fields are a building
        schema's (``NB_LOGTS``, ``numberOfDwellings``, ...) is read as
        buildings too, unless ``sniff`` is False (no file is opened then).
        """
        from urbangng.loaders.osm import is_osm_file

        if kind is not None:
            kind = KIND_ALIASES.get(kind, kind)
            if kind not in self.kinds:
                raise ParameterError(f"{self.name} takes {' or '.join(self.kinds)} as input, got kind {kind!r}")
            return kind
        if isinstance(source, (str, Path)) and is_osm_file(source):
            for osm_kind in ("buildings", "roads"):  # an OSM extract holds both: read what the use takes
                if osm_kind in self.kinds:
                    return osm_kind
        if sniff and self.buildings_by_schema and "buildings" in self.kinds and isinstance(source, (str, Path)):
            from urbangng.loaders.schemas import is_building_layer

            if is_building_layer(source, layer):
                return "buildings"
        return self.kinds[0]

    def layer_names(self, params: Mapping[str, Any]) -> list[str]:
        """The layers a run with ``params`` writes."""
        return self.layers({**self.defaults(""), **params})

    def check_parameters(self, params: Mapping[str, Any], *, kind: str, random_state: Any = None,
                         progress: bool = False) -> dict[str, Any]:
        """Every value checked without the data; returns the parameters with this kind's defaults filled in."""
        values = {**self.defaults(kind), **params}
        missing = [p.flag for p in self.parameters if p.required and values.get(p.name) is None]
        if missing:
            raise ParameterError(f"{self.name} needs {missing[0]} (in a case file: {missing[0][2:].replace('-', '_')})")
        for path in self.check:
            check = _function(path)
            accepted = inspect.signature(check).parameters
            takes_any = any(p.kind == p.VAR_KEYWORD for p in accepted.values())
            kwargs = {k: v for k, v in values.items() if k != self.count and not self._is_reference(k)
                      and (k in accepted or (takes_any and k in self.gng_names and v is not None))}
            if "random_state" in accepted:
                kwargs["random_state"] = random_state
            if "progress" in accepted:
                kwargs["progress"] = progress
            if "roads" in accepted:
                kwargs["roads"] = kind == "roads" if kind else None
            if "count_name" in accepted:
                kwargs["count_name"] = self.count
            args = (values[self.count],) if self.count and self.count in accepted else ()
            check(*args, **kwargs)
        return values

    def _is_reference(self, name: str) -> bool:
        return any(p.name == name and p.reference for p in self.parameters)


@dataclass
class AnalysisRun:
    """One run of an analysis: what it ran on, with which parameters, its result and its layers."""

    analysis: Analysis
    kind: str
    params: dict[str, Any]
    data: Any
    result: Any
    extras: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    def to_gdfs(self) -> dict[str, Any]:
        """The layers to write, named as :meth:`Analysis.layer_names` says."""
        if self.analysis.gdfs is not None:
            return self.analysis.gdfs(self)
        return self.result.to_gdfs()

    @property
    def sources(self) -> Any:
        """Where the dwellings and storeys of the buildings the run used came from, or None.

        A :class:`urbangng.loaders.BuildingSources`; None when the run used no
        buildings read by ``load_buildings``.
        """
        from urbangng.loaders.buildings import building_sources

        for layer in (self.data, self.params.get("buildings")):
            found = building_sources(layer)
            if found is not None:
                return found
        return None

    def summary(self) -> list[str]:
        """The summary lines, as the CLI prints them and the report shows them.

        A run over buildings ends with where their dwellings and storeys came
        from, and, when its weight is a floor area whose storeys are not all
        known, what that floor area is.
        """
        lines = _function(self.analysis.summary)(self)
        sources = self.sources
        if sources is not None:
            lines += [f"dwellings:   {sources.dwellings_text()}", f"storeys:     {sources.storeys_text()}"]
            if _weight_of(self) == "floor_area_m2" and sources.floor_area_caveat():
                lines.append(f"floor area:  {sources.floor_area_caveat()}")
        return lines

    def findings(self, suffix: str = "") -> Any:
        """What the run found, in a planner's words (:class:`urbangng.findings.Findings`), as the report opens.

        ``suffix`` is what a case study adds to the names of a repeated
        analysis's layers (``"_2"``), for the findings to name them right.
        A run over buildings says where their dwellings and storeys came
        from; when it weighs by dwellings of which some were estimated, its
        headline says so too.
        """
        from dataclasses import replace

        from urbangng.findings import Figure

        found = _function(self.analysis.findings)(self, suffix)
        sources = self.sources
        if sources is None:
            return found
        counted = sum(sources.dwellings_counted.values())
        figures = [Figure("Dwellings counted in the data", f"{counted:,} of {sources.n:,} buildings",
                          f"Dwellings {sources.dwellings_text()}: the "
                          "data's own count where it has one, else an estimate by use and floor area "
                          "(docs/dwellings.md)"),
                   Figure("Storeys known", f"{sources.storeys_known:,} of {sources.n:,} buildings",
                          f"Storeys {sources.storeys_text()}: what each "
                          "building's floor area counts")]
        headline = found.headline
        if _weight_of(self) == "dwellings" and sources.n_estimated:
            headline += (f" The dwellings of {sources.n_estimated:,} of the {sources.n:,} buildings are estimated by "
                         "their use and floor area, as the data gives no count for them (docs/dwellings.md).")
        if _weight_of(self) == "floor_area_m2" and sources.floor_area_caveat():
            headline += f" Floor area: {sources.floor_area_caveat()}."
        return replace(found, headline=headline, figures=(*found.figures, *figures))

    def quality(self) -> dict[str, Any]:
        """A simplification's quality measures (measured once), or why they were not measured."""
        from urbangng._errors import UrbanGNGError

        if "quality" not in self.extras:
            try:
                self.extras["quality"] = self.result.evaluate()
            except UrbanGNGError as exc:
                self.extras["quality"] = {"not_measured": str(exc)}
        return self.extras["quality"]

    @property
    def metrics(self) -> dict[str, Any]:
        """The result's metrics (a simplification's quality measures), and the run's own figures."""
        metrics = getattr(self.result, "metrics", None)
        if metrics is None and self.params.get("evaluate", True) and hasattr(self.result, "evaluate"):
            metrics = self.quality()
        scalars = {k: v for k, v in self.extras.items() if isinstance(v, (bool, int, float, str))}
        return {**(metrics or {}), **scalars}

    def plot(self, ax: Any) -> Any:
        """The result's map on ``ax``, over the input when the result does not draw it (a mesh, a simplification)."""
        from urbangng.palette import CONTEXT
        from urbangng.plot import context_kind, finish_map, legend, plot_context, plot_mesh

        context = getattr(self.data, "edges", self.data) if self.analysis.context else None  # a street graph's
        if not hasattr(context, "geometry"):
            context = None
        if context is not None:
            plot_context(context, ax)
        if hasattr(self.result, "plot"):
            keywords = inspect.signature(self.result.plot).parameters
            self.result.plot(ax=ax, **({"features": self.kind} if "features" in keywords else {}))
        else:
            plot_mesh(self.result, ax=ax, label=f"mesh: {self.result.n_triangles:,} triangles")
        if context is not None:
            legend(ax, [(self.kind, context_kind(context), CONTEXT)],
                   more=zip(*ax.get_legend_handles_labels(), strict=True))
            finish_map(ax)  # the legend grew: the map figure fits it
        return ax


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


def load_input(
    kind: str,
    source: Any,
    *,
    layer: str | None = None,
    assume_crs: str | None = None,
    check_crs: bool = True,
    encoding: str | None = None,
    network_type: Literal["all", "drive", "bike", "walk"] | None = None,
    dwellings_column: str | None = None,
    levels_column: str | None = None,
    height_column: str | None = None,
    default_levels: float | None = 1.0,
    storey_height_m: float = 3.0,
) -> Any:
    """Read an input as the kind says, projected to a metric CRS, in 2-D.

    Parameters
    ----------
    kind : {"geometries", "features", "buildings", "parcels", "roads", "barriers", "area"}
        How to read it (:data:`KINDS`); ``"points"`` is an old name of ``"features"``.
    source : path or GeoDataFrame
        A file GDAL reads, an OSM extract (``.osm``, ``.osm.pbf``, ``.osm.bz2``), or a GeoDataFrame.
    layer : str, optional
        Layer of a multi-layer file; an OSM extract needs none for buildings or roads.
    assume_crs : str, optional
        CRS of a source that has none (or of a GeoJSON read as WGS84 by default), e.g. ``EPSG:25830``.
    check_crs : bool, default True
        Check that the coordinates lie in the CRS's area of use.
    encoding : str, optional
        Text encoding of a file that does not declare one (a Shapefile's .dbf without a .cpg), e.g. ``cp1252``;
        a .dbf without a .cpg whose text is valid UTF-8 is read as UTF-8 without it.
    network_type : {"all", "drive", "bike", "walk"}, optional
        Roads only: which ways are streets, as osmnx filters them (default all).
    dwellings_column : str, optional
        Buildings only: the column that counts dwellings (default: found by its name in the national schemas,
        docs/loaders.md).
    levels_column : str, optional
        Buildings only: the column of storeys above ground (default: found by its name).
    height_column : str, optional
        Buildings only: the column of heights above ground in metres (default: found by its name).
    default_levels : float or None, default 1
        Buildings only: the storeys of a building whose storeys and height the data does not give.
    storey_height_m : float, default 3
        Buildings only: the height of one storey, for storeys from a height.

    Returns
    -------
    GeoDataFrame or RoadNetwork
    """
    from urbangng import loaders
    from urbangng.projection import to_metric

    kind = KIND_ALIASES.get(kind, kind)
    if kind not in KINDS:
        raise ParameterError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    given = {"network_type": network_type, "dwellings_column": dwellings_column, "levels_column": levels_column,
             "height_column": height_column}
    for name, value in given.items():
        if value is not None and INPUT_KINDS[name] != kind:
            raise ParameterError(f"{name} applies to {INPUT_KINDS[name]} only, got {name}={value!r} for an input "
                                 f"read as {kind}")
    crs = {"layer": layer, "assume_crs": assume_crs, "check_crs": check_crs}
    if kind == "roads":
        return loaders.load_roads(source, network_type=network_type or "all", encoding=encoding, **crs)
    if kind == "buildings":
        return loaders.load_buildings(source, dwellings=dwellings_column, levels=levels_column, height=height_column,
                                      default_levels=default_levels, storey_height_m=storey_height_m,
                                      encoding=encoding, **crs)
    if kind == "parcels":
        return loaders.load_parcels(source, encoding=encoding, **crs)
    if kind == "barriers":
        return loaders.load_barriers(source, encoding=encoding, **crs)
    if kind == "area":
        return loaders.load_area(source, encoding=encoding, **crs)
    if isinstance(source, (str, Path)):
        layer_gdf = loaders.read_layer(source, layer=layer, encoding=encoding)
    else:
        from urbangng.loaders.vector import flat

        layer_gdf = flat(source)
    return to_metric(layer_gdf, assume_crs=assume_crs, check_crs=check_crs)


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
    from urbangng._validation import each_warning_once, info_as_debug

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
    with contextlib.nullcontext() if analysis.stages_at_info else info_as_debug(), each_warning_once():
        if analysis.runner is not None:
            run.result = analysis.runner(run, data, call, random_state=random_state, progress=progress)
        else:
            count = (call.pop(analysis.count),) if analysis.count else ()
            run.result = _function(analysis.functions[0])(data, *count, random_state=random_state,
                                                           progress=progress, **call)
    run.seconds = time.perf_counter() - start
    run.extras.update(_source_counts(run))
    if not analysis.stages_at_info:
        log.info("%s on %s: %s (%.1f s)", name, kind, ", ".join(analysis.layer_names(values)), run.seconds)
    return run


def _weight_of(run: AnalysisRun) -> str | None:
    """The column a run weighs by (its ``weight`` or ``value``), or None."""
    for key in ("weight", "value"):
        value = run.params.get(key)
        if isinstance(value, str) and value != "none":
            return value
    return None


def _source_counts(run: AnalysisRun) -> dict[str, Any]:
    """How many of the buildings' dwellings the data counts and how many were estimated, for the measures."""
    sources = run.sources
    if sources is None:
        return {}
    return {"dwellings_counted": sum(sources.dwellings_counted.values()), "dwellings_estimated": sources.n_estimated,
            "storeys_known": sources.storeys_known}


# ----------------------------------------------------------------- the entries
def _split(call: dict[str, Any], function: Callable) -> dict[str, Any]:
    """Take out of ``call`` the parameters ``function`` names."""
    names = inspect.signature(function).parameters
    return {k: call.pop(k) for k in list(call) if k in names}


def _run_mesh(run: AnalysisRun, data: Any, call: dict[str, Any], **_: Any) -> Any:
    from urbangng.layers import mesh_from

    return mesh_from(data, **call)


#: The planning output's Lloyd polish: `urbangng simplify` and a case file's simplify polish the nodes of
#: the constrained reconstruction, their default (simplify() in Python keeps the paper's nodes, which the
#: planning uses build on; --reconstruction paper or planar keeps them too).
SIMPLIFY_LLOYD_ITER = 5


def _run_simplify(run: AnalysisRun, data: Any, call: dict[str, Any], *, random_state: Any, progress: bool) -> Any:
    from urbangng.layers import mesh_from
    from urbangng.simplification import simplify

    mesh = mesh_from(data, **_split(call, mesh_from))
    if call.get("lloyd_iter") is None and call.get("reconstruction") == "constrained":
        call["lloyd_iter"] = SIMPLIFY_LLOYD_ITER  # the paper's and the planar mode keep the paper's nodes
    return simplify(mesh, call.pop("n_nodes"), random_state=random_state, progress=progress, **call)


def _simplify_gdfs(run: AnalysisRun) -> dict[str, Any]:
    layers = dict(run.result.to_gdfs())
    if run.params.get("with_mesh"):
        original = run.result.original.to_gdfs()
        layers["mesh_vertices"], layers["mesh_triangles"] = original["vertices"], original["triangles"]
    return layers


def _gi_star_cells(params: Mapping[str, Any]) -> list[str]:
    """The Gi* layer, when the check runs: asked for, or left to the default and esda installed."""
    gi_star = params.get("gi_star")
    return ["gi_star_cells"] if gi_star or (gi_star is None and find_spec("esda") is not None) else []


def _run_hotspots(run: AnalysisRun, data: Any, call: dict[str, Any], *, random_state: Any, progress: bool) -> Any:
    from urbangng.domains import hotspot_stability, hotspots

    runs = run.params.get("stability")
    result = hotspots(data, call.pop("n_points"), random_state=random_state, progress=progress, **call)
    if runs:
        top_k = min(3, result.metrics["n_points"])
        keep = {k: v for k, v in call.items() if k in inspect.signature(hotspot_stability).parameters
                or k in run.analysis.gng_names}
        for drop in (0.0, 0.05):
            run.extras[f"stability_drop_{drop:g}"] = hotspot_stability(
                data, result.metrics["n_points"], top_k=top_k, runs=runs, drop=drop,
                random_state=random_state or 0, **keep)
    return result


def _check_stability(n_points: int, *, stability: int | None = None, value: Any = None,
                     random_state: Any = None, **gng_params: Any) -> None:
    """The stability study's parameters (``hotspots --stability RUNS``), checked like the study checks them."""
    from urbangng.domains import check_stability_parameters

    if stability is not None:
        try:
            check_stability_parameters(n_points, top_k=min(3, n_points), runs=stability, drop=0.05, value=value,
                                       random_state=random_state or 0, **gng_params)
        except ParameterError as exc:  # the study's runs are this run's stability
            text = str(exc)
            raise ParameterError("stability" + text[len("runs"):] if text.startswith("runs ") else text) from None


_LINKS = ("mesh", "mst", "greedy_triangulation")
_BASELINES = Parameter("baselines", bool, False, "also write the links of the other two rules", group="run")
_WITH_MESH = Parameter("with_mesh", bool, False, "also write the input mesh (layers mesh_vertices, mesh_triangles), "
                       "so that `urbangng evaluate OUTPUT` can compare the two later", group="run")
_EVALUATE = Parameter("evaluate", bool, True, "measure the quality in the summary (about a second per 100,000 "
                      "vertices)", group="run")
_STABILITY = Parameter("stability", int, None, "also rerun this many times with other seeds (and with 5% of the "
                       "features dropped) and report how much the top 3 move", nullable=True, group="run",
                       metavar="RUNS", low=2)
_MESH_KINDS = ("geometries", "features", "buildings", "parcels", "roads")
#: Every vertex of every feature, unclipped: the mesh of the layer as it is.
_AS_IS = {"geometries": {"points": "vertices", "clip": None}}
_MESH_OVERRIDES = {
    "points": {"choices": ("centroid", "vertices", "nodes")},
    "clip": {"type": str, "choices": ("auto",), "nullable": True,
             "help": "auto: drop triangles spanning gaps wider than the local spacing; none: keep the convex hull"},
    "max_edge": {"metavar": "METRES", "low": 0.0},
    "densify": {"metavar": "METRES", "low": 0.1},
    "weight": {"metavar": "COLUMN", "help": "numeric, non-negative column of the layer whose amount each point "
               "carries (e.g. floor_area_m2, dwellings; road_class for streets), or none (every point alike)"},
    "barriers": {"type": str, "reference": "barriers", "metavar": "FILE",
                 "help": "rivers, railways, motorways the mesh must not bridge: an OSM extract (its own) or a line "
                         "or polygon layer; a street crossing one (a bridge) keeps its triangles"},
}
_BARRIERS = {"type": str, "reference": "barriers", "metavar": "FILE",
             "help": "rivers, railways, motorways no catchment reaches across: an OSM extract (its own) or a line "
                     "or polygon layer"}
#: The planning output's reconstruction and polish (simplify() in Python keeps the paper's defaults).
_SIMPLIFY_OVERRIDES = {
    "reconstruction": {"choices": ("paper", "planar", "constrained"), "default": "constrained",
                       "help": "constrained: the nodes kept, meshed inside the simplified outline; "
                               "paper: the paper's (it folds); planar: boundary nodes on the outline"},
    "lloyd_iter": {"help": f"exact Lloyd (k-means) iterations after training (default here: {SIMPLIFY_LLOYD_ITER} "
                           "with the constrained reconstruction, else 0: the paper's nodes)"},
}
#: A tiled run's parameters (urbangng.tiling), for the uses that can train on tiles.
_TILES = {"tiles": {"choices": ("auto",), "metavar": "auto|N",
                    "help": "train on N spatial tiles in parallel on Dask and stitch the nodes (auto: one tile per "
                            "million points); for regions larger than one run should hold"},
          "scheduler": {"metavar": "ADDRESS", "help": "with --tiles: a running Dask scheduler (tcp://host:8786); "
                        "default: a LocalCluster on this machine"},
          "workers": {"metavar": "N", "low": 0, "help": "with --tiles: the LocalCluster's worker processes (default: "
                      "one per core; 0: in this process)"}}
_STUDY_AREA = {"type": str, "reference": "area", "metavar": "FILE",
               "help": "polygon layer to tile (default: where the features are); features outside are left out"}
_SUMMARIES = "urbangng.summaries"
_FINDINGS = "urbangng.findings"

#: Every planning use, by name.
ANALYSES: dict[str, Analysis] = {a.name: a for a in (
    Analysis(
        "mesh", "write the triangle mesh of a layer (vertices, edges, triangles)",
        functions=("urbangng.layers:mesh_from",), kinds=_MESH_KINDS, count=None,
        layers=lambda p: ["vertices", "edges", "triangles"], summary=f"{_SUMMARIES}:mesh_lines",
        findings=f"{_FINDINGS}:mesh_findings",
        check=("urbangng.layers:check_mesh_parameters",), kind_defaults=_AS_IS, overrides=_MESH_OVERRIDES,
        gng=False, runner=_run_mesh, stages_at_info=True, context=True, key_metrics=("n_vertices", "n_triangles")),
    Analysis(
        "simplify", "simplify the mesh of a layer with GNG2D",
        functions=("urbangng.layers:mesh_from", "urbangng.simplification:simplify"), kinds=_MESH_KINDS,
        count="n_nodes", extra=(_WITH_MESH, _EVALUATE),
        layers=lambda p: ["nodes", "edges", "triangles"]
        + (["outline_vertices"] if p.get("reconstruction") == "constrained" else [])
        + (["mesh_vertices", "mesh_triangles"] if p.get("with_mesh") else []),
        summary=f"{_SUMMARIES}:simplify_lines",
        findings=f"{_FINDINGS}:simplify_findings",
        check=("urbangng.layers:check_mesh_parameters", "urbangng.simplification:check_simplify_parameters"),
        kind_defaults=_AS_IS, overrides={**_MESH_OVERRIDES, "n_nodes": {"aliases": ("nodes",)},
                                         **_SIMPLIFY_OVERRIDES, **_TILES},
        runner=_run_simplify, stages_at_info=True, gdfs=_simplify_gdfs, context=True,
        key_metrics=("quantization_rms_m", "area_iou", "hausdorff_m")),
    Analysis(
        "density", "nodes where a built-up area's density should concentrate, with their catchments",
        functions=("urbangng.domains:concentration_nodes",), kinds=("buildings", "parcels"), count="n_nodes",
        layers=lambda p: ["density_nodes", "density_catchments"], summary=f"{_SUMMARIES}:density_lines",
        findings=f"{_FINDINGS}:density_findings",
        check=("urbangng.domains:check_concentration_parameters",),
        kind_defaults={"parcels": {"weight": "area_m2"}},
        overrides={"n_nodes": {"aliases": ("nodes",)}, "study_area": _STUDY_AREA, "barriers": _BARRIERS, **_TILES,
                   "balance": {"help": "move GNG2D's nodes until each serves about the same weight (the "
                                       "default; --no-balance: GNG2D's nodes as trained)"},
                   "streets": {"type": str, "reference": "roads", "metavar": "FILE",
                               "help": "streets (an OSM extract or a line layer), for the share of the weight "
                                       "within a 400 m walk of its node along them"},
                   "weight": {"metavar": "COLUMN", "help": "numeric, non-negative column the nodes follow, or none "
                              "(each building alike)"}},
        key_metrics=("n_nodes", "load_cv", "baseline_load_cv", "share_within_400m", "share_within_400m_walk")),
    Analysis(
        "hotspots", "the few hot points where projects should act (urban acupuncture), checked with Gi*",
        functions=("urbangng.domains:hotspots",), kinds=("features", "buildings", "parcels"), count="n_points",
        extra=(_STABILITY,),
        layers=lambda p: ["hotspots", "hotspot_areas", *_gi_star_cells(p)],
        summary=f"{_SUMMARIES}:hotspot_lines",
        findings=f"{_FINDINGS}:hotspot_findings",
        check=("urbangng.domains:check_hotspot_parameters", "urbangng.analyses:_check_stability"),
        overrides={"n_points": {"aliases": ("points",)}, "study_area": _STUDY_AREA,
                   "gi_star": {"aliases": ("gi",)},
                   "gi_cell_m": {"aliases": ("gi_cell",), "metavar": "METRES", "low": 0.0},
                   "gi_permutations": {"metavar": "N", "low": 0},
                   "value": {"metavar": "COLUMN", "help": "numeric, non-negative column calling for intervention "
                             "(vacancy, deprivation, dwellings), or none (the default: each feature alike, so the "
                             "hot points follow building density)"},
                   "n_iter": {"help": "It, total signals (default here: 30000 * n_points)"},
                   "schedule": {"help": "step schedule (default here: exponential)"}},
        runner=_run_hotspots, key_metrics=("n_points", "top3_share", "load_gini"), buildings_by_schema=True),
    Analysis(
        "bikepaths", "a bike network: GNG2D key nodes over the weighted streets, links routed along them",
        functions=("urbangng.domains:design_network",), kinds=("roads",), count="n_nodes", extra=(_BASELINES,),
        layers=lambda p: ["bike_nodes", "bike_links", "bike_network"] + (
            [f"bike_links_{o}" for o in _LINKS if o != p.get("link", "mesh")] if p.get("baselines") else []),
        summary=f"{_SUMMARIES}:bike_lines",
        findings=f"{_FINDINGS}:bike_findings", check=("urbangng.domains:check_network_parameters",),
        gdfs=lambda run: run.result.to_gdfs(baselines=run.params["baselines"]),
        overrides={"n_nodes": {"aliases": ("nodes",)}, "link": {"value_aliases": {"greedy": "greedy_triangulation"}},
                   "max_link_m": {"aliases": ("max_link",), "metavar": "METRES", "low": 0.0},
                   "buildings": {"type": str, "reference": "buildings", "metavar": "FILE",
                                 "help": "buildings, for the share within 300 m of the network"},
                   "weight": {"metavar": "COLUMN", "help": "importance of a street for the key nodes: road_class "
                              "(motorway 6 ... residential 1, paths 0.5), a numeric column of the streets, or none "
                              "(every junction alike)"}},
        key_metrics=("n_links", "length_km", "coverage_share")),
    Analysis(
        "wifi", "Wi-Fi access points over the inhabited buildings, denser where housing is denser",
        functions=("urbangng.domains:site_access_points",), kinds=("buildings",), count=None,
        layers=lambda p: ["wifi_aps", "wifi_coverage"], summary=f"{_SUMMARIES}:wifi_lines",
        findings=f"{_FINDINGS}:wifi_findings",
        check=("urbangng.domains:check_access_point_parameters",),
        overrides={"radius_m": {"aliases": ("radius",), "metavar": "METRES", "low": 0.0},
                   "n_aps": {"aliases": ("aps",), "metavar": "M", "low": 3},
                   "target_coverage": {"aliases": ("coverage",), "metavar": "SHARE", "low": 0.0, "high": 1.0},
                   "capacity": {"metavar": "LOAD", "low": 0.0}, "study_area": _STUDY_AREA,
                   "method": {"help": "coverage (the default): the fewest access points for the coverage, by a "
                                      "local search from GNG2D's nodes; gng: GNG2D's nodes as the paper places them"},
                   "weight": {"metavar": "COLUMN", "help": "numeric, non-negative column the access points follow and "
                              "the coverage counts (dwellings, floor_area_m2, a population column), or none (every "
                              "building alike)"}},
        key_metrics=("n_aps", "weight_covered", "aps_per_km2", "target_met")),
)}
