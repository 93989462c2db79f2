"""The parameter model every face shows: each parameter's type, default, range and help, read once."""

from __future__ import annotations

import ast
import functools
import inspect
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from urbangng._errors import ParameterError

__all__ = [
    "Parameter",
]


#: Parameters every face sets itself: the seed (``--seed``, ``study.seed``) and the progress bars.
FACE_PARAMETERS = ("random_state", "progress")


_EMPTY = inspect.Parameter.empty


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


#: The largest bound a form offers (QGIS's integer fields are 32-bit).
FORM_LIMIT = 2**31


def _from_constraint(constraint: Any) -> dict[str, Any]:
    """Type, range, choices and nullability from a declared constraint (:mod:`urbangng._support.constraints`)."""
    from urbangng._support.constraints import Choice, Flag, Number

    if isinstance(constraint, Number):
        # A bound no form could offer (2**62 signals) is no bound to a form.
        bounds = (("low", constraint.low), ("high", constraint.high))
        return {"type": constraint.type, "nullable": constraint.none,
                **({"choices": constraint.words} if constraint.words else {}),
                **{k: v for k, v in bounds if v is not None and abs(v) < FORM_LIMIT}}
    if isinstance(constraint, Choice):
        return {"type": constraint.type, "choices": tuple(constraint.values), "nullable": constraint.none}
    if isinstance(constraint, Flag):
        return {"type": bool, "nullable": constraint.none}
    return {"type": constraint.type} if getattr(constraint, "type", None) is not None else {}


def parameters_of(function: Callable, *, skip: int = 1, group: str = "analysis",
                  overrides: Mapping[str, Mapping[str, Any]] | None = None) -> list[Parameter]:
    """The parameters of ``function`` after its first ``skip`` (the data), from its signature and declarations.

    The type, range and choices come from the constraints the function
    declares (:func:`urbangng._support.constraints.constrained`), else from
    its type hints; the help from its docstring; ``overrides`` adds what
    only a face needs (aliases, metavars).
    """
    from urbangng._support.constraints import constraints_of

    doc = _docstring_help(function.__doc__)  # a class documents its __init__'s parameters itself, as GNG2D does
    declared = constraints_of(function)
    out = []
    for p in list(inspect.signature(function).parameters.values())[skip:]:
        if p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL) or p.name in FACE_PARAMETERS:
            continue
        default = None if p.default is _EMPTY else p.default
        spec = {**_from_annotation(p.annotation, p.default), "default": default,
                "required": p.default is _EMPTY, "help": doc.get(p.name, ""), "group": group,
                **(_from_constraint(declared[p.name]) if p.name in declared else {}),
                **(overrides or {}).get(p.name, {})}
        out.append(Parameter(p.name, **spec))
    return out


@functools.cache
def library_highs() -> dict[str, float]:
    """The upper limits the library's checks enforce, by parameter, read from where each is declared.

    So a form never offers what the run refuses. Imported when first asked for
    (the modules that declare them load NumPy).
    """
    from urbangng.domains import acupuncture

    # A run's own parameter (hot points' stability study) that no library function declares.
    return {"stability": acupuncture.STABILITY_MAX_RUNS}


def high_of(name: str, given: float | None = None) -> float | None:
    """The upper limit of parameter ``name``: the library's own (:func:`library_highs`), else ``given``."""
    return library_highs().get(name, given)


def gng_parameters(overrides: Mapping[str, Mapping[str, Any]] | None = None) -> list[Parameter]:
    """GNG2D's own parameters (its keywords but the node count, seed and progress bar)."""
    from urbangng.gng import GNG2D

    # Unset (None) means the use's own default: GNG2D's, or the one a use sets for itself (hot points train
    # with the exponential schedule). So a face passes only what its user gave. The ranges are GNG2D's own
    # declarations (urbangng.gng.parameters.GNG_CONSTRAINTS).
    given = {name: {**GNG_FACE_OVERRIDES.get(name, {}), **(overrides or {}).get(name, {})}
             for name in {*GNG_FACE_OVERRIDES, *(overrides or {})}}
    return [replace(p, default=None, nullable=True,
                    help=p.help if p.default is None or "default" in p.help else f"{p.help} (default {p.default})")
            for p in parameters_of(GNG2D, skip=1, group="gng", overrides=given)]


#: How a face offers GNG2D's budget: a number of signals or auto, the faces' default (simplify()'s).
GNG_FACE_OVERRIDES = {
    "n_iter": {"metavar": "auto|N",
               "help": "It, total signals: N, or auto (the default: with a Lloyd polish, stop once the nodes have "
                       "settled, 2500-3000 per node; without, 3000 per node)"},
}


MESH_KINDS = ("geometries", "features", "buildings", "parcels", "roads")


#: Every vertex of every feature, unclipped: the mesh of the layer as it is.
AS_IS = {"geometries": {"points": "vertices", "clip": None}}


MESH_OVERRIDES = {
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


BARRIERS = {"type": str, "reference": "barriers", "metavar": "FILE",
             "help": "rivers, railways, motorways no catchment reaches across: an OSM extract (its own) or a line "
                     "or polygon layer"}


#: A tiled run's parameters (urbangng.gng.tiling), for the uses that can train on tiles.
TILES = {"tiles": {"choices": ("auto",), "metavar": "auto|N",
                    "help": "train on N spatial tiles in parallel on Dask and stitch the nodes (auto: one tile per "
                            "million points); for regions larger than one run should hold"},
          "scheduler": {"metavar": "ADDRESS", "help": "with --tiles: a running Dask scheduler (tcp://host:8786); "
                        "default: a LocalCluster on this machine"},
          "workers": {"metavar": "N", "low": 0, "help": "with --tiles: the LocalCluster's worker processes (default: "
                      "one per core; 0: in this process)"}}


STUDY_AREA = {"type": str, "reference": "area", "metavar": "FILE",
               "help": "polygon layer to tile (default: where the features are); features outside are left out"}
