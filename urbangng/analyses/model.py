"""The model of a planning use: what it takes, runs, writes and says (:class:`Analysis`), and one run of it.

Each planning use is one :class:`Analysis`, declared in its own module of
:mod:`urbangng.analyses` beside its summary lines and findings, and listed in
:data:`urbangng.analyses.registry.ANALYSES`: the library functions it runs,
the input kinds it takes (with the defaults that depend on the kind), its
parameters, the layers it writes and the words it says. The command line
(:mod:`urbangng.faces.cli`), the case-study runner
(:mod:`urbangng.faces.casestudy`) and any other face build their options from
it and call :func:`~urbangng.analyses.inputs.load_input` and
:func:`~urbangng.analyses.registry.run_analysis`, so no face keeps a parameter
list, a default or a check of its own.

The parameters are read from the functions' signatures (names, defaults and
type hints) and their numpydoc docstrings (help text), plus GNG2D's own
parameters (the keywords of :class:`urbangng.GNG2D`). One word names a
parameter everywhere: the Python keyword is the TOML key, and the CLI flag is
the same word with dashes (``target_coverage``, ``--target-coverage``). Older
spellings stay as aliases (``--coverage``, ``-n``). An entry holds its
functions behind a function that imports them, so that nothing imports a
planning module until a parameter list or a run is asked for, and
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

import inspect
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple

from urbangng._errors import ParameterError
from urbangng.analyses.inputs import KIND_ALIASES
from urbangng.analyses.parameters import Parameter, gng_parameters, high_of, parameters_of
from urbangng.analyses.wording import Figure, Findings

__all__ = ["Analysis", "AnalysisRun"]

log = logging.getLogger(__name__)


class Library(NamedTuple):
    """What a planning use runs, imported when first asked for: its functions and their parameter checks."""

    #: The functions it runs; their signatures (after the data) give the parameters. A mesh-based use lists
    #: :func:`urbangng.mesh_from` first.
    functions: tuple[Callable[..., Any], ...]
    #: The functions' own parameter checks, each called with the parameters it names.
    checks: tuple[Callable[..., Any], ...] = ()


@dataclass(frozen=True)
class Analysis:
    """One planning use, described once for every face.

    Parameters
    ----------
    name : str
        The command and the case file's ``type``.
    title : str
        One line on what it does.
    library : callable
        ``library() -> Library``: the functions it runs and their checks,
        imported when first asked for (a planning module loads NumPy), so
        that ``urbangng --help`` imports none.
    kinds : tuple of str
        The input kinds it takes (:data:`KINDS`); the first is the default,
        except that an OSM extract is read as ``buildings`` (or ``roads``)
        when the use takes them.
    count : str or None
        The parameter that counts the nodes (given positionally).
    layers : callable
        ``layers(params) -> list[str]``: the layers a run writes.
    summary : callable
        ``summary(run) -> list[str]``, its summary lines.
    findings : callable
        ``findings(run, suffix) -> Findings``, what the run found in a
        planner's words (:mod:`urbangng.analyses.wording`), for the report.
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
    library: Callable[[], Library]
    kinds: tuple[str, ...]
    count: str | None
    layers: Callable[[Mapping[str, Any]], list[str]]
    summary: Callable[[AnalysisRun], list[str]]
    findings: Callable[[AnalysisRun, str], Findings]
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

    def functions(self) -> tuple[Callable[..., Any], ...]:
        """The functions the use runs (:attr:`Library.functions`)."""
        return self.library().functions

    def checks(self) -> tuple[Callable[..., Any], ...]:
        """Their parameter checks, every check in the library, once (:attr:`Library.checks`)."""
        return self.library().checks

    @cached_property
    def parameters(self) -> tuple[Parameter, ...]:
        """Every parameter, in the order a form shows them: the function's, the run's, then GNG2D's."""
        seen: dict[str, Parameter] = {}
        for function in self.functions():
            for p in parameters_of(function, overrides=self.overrides):
                if p.name in seen:  # mesh_from's and the use's own weight, say: the first describes it
                    continue
                if p.name == self.count:
                    p = replace(p, required=True, nullable=False, short="-n", metavar="M", low=3)
                seen[p.name] = p
        first = [seen.pop(self.count)] if self.count in seen else []  # the node count leads every form
        params = [replace(p, high=high_of(p.name, p.high))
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
        for check in self.checks():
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
        from urbangng.loaders.sources import building_sources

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
        lines = self.analysis.summary(self)
        sources = self.sources
        if sources is not None:
            lines += [f"dwellings:   {sources.dwellings_text()}", f"storeys:     {sources.storeys_text()}"]
            if _weight_of(self) == "floor_area_m2" and sources.floor_area_caveat():
                lines.append(f"floor area:  {sources.floor_area_caveat()}")
        return lines

    def findings(self, suffix: str = "") -> Any:
        """What the run found, in a planner's words (:class:`urbangng.analyses.wording.Findings`), as the report opens.

        ``suffix`` is what a case study adds to the names of a repeated
        analysis's layers (``"_2"``), for the findings to name them right.
        A run over buildings says where their dwellings and storeys came
        from; when it weighs by dwellings of which some were estimated, its
        headline says so too.
        """
        found = self.analysis.findings(self, suffix)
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
        from urbangng.output.palette import CONTEXT
        from urbangng.output.plot import context_kind, finish_map, legend, plot_context, plot_mesh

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


def _weight_of(run: AnalysisRun) -> str | None:
    """The column a run weighs by (its ``weight`` or ``value``), or None."""
    for key in ("weight", "value"):
        value = run.params.get(key)
        if isinstance(value, str) and value != "none":
            return value
    return None
