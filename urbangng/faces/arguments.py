"""The command line's parser: one subcommand per planning use, with options read from the registry."""

from __future__ import annotations

import argparse
import re
import sys
from typing import Any, NoReturn

from urbangng.analyses.inputs import KIND_ALIASES, KINDS, input_parameters_for
from urbangng.analyses.model import Analysis
from urbangng.analyses.parameters import Parameter, first_sentence
from urbangng.analyses.registry import ANALYSES

_METAVARS = {int: "N", float: "X", str: "TEXT"}


_GROUPS = {"input": "input", "analysis": "analysis", "run": "analysis", "gng": "GNG2D training (unset: the use's "
           "defaults)"}


class _Version(argparse.Action):
    """``--version``: the installed version, read from the package metadata only when asked for."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: Any, values: Any, option: Any = None) -> None:
        from urbangng._support.metadata import __version__

        sys.stdout.write(f"urbangng {__version__}\n")
        parser.exit()


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), like every other error here."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"urbangng: error: {message} (see: {self.prog} --help)\n")
        raise SystemExit(EXIT_USAGE)

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        # "--progress json" names the form; a bare "--progress" before INPUT must not take INPUT for one.
        given = list(sys.argv[1:] if args is None else args)
        for i, arg in enumerate(given[:-1]):
            if arg == "--progress" and given[i + 1] in PROGRESS_FORMS:
                given[i: i + 2] = [f"--progress={given[i + 1]}"]
                break
        return super().parse_known_args([f"--progress={PROGRESS_FORMS[0]}" if a == "--progress" else a
                                         for a in given], namespace)


#: What ``--progress`` may show: bars for a person, one JSON line per stage's step for a program.
PROGRESS_FORMS = ("bar", "json")


def _value_type(p: Parameter):
    """Argparse ``type`` of a parameter: numbers parsed, ``none`` and value aliases resolved, choices checked."""
    def convert(text: str) -> Any:
        if p.nullable and text.lower() == "none":
            return None
        text = p.value_aliases.get(text, text)
        if p.type is not str and text in p.choices:
            return text  # a number's word (--tiles auto)
        try:
            value = p.type(text)
        except ValueError:
            what = ("a whole number" if p.type is int else "a number") + "".join(f" or {c}" for c in p.choices)
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if p.choices and p.type is str and value not in p.choices:
            none = ", none" if p.nullable else ""
            raise argparse.ArgumentTypeError(f"choose from {', '.join(p.choices)}{none}; got {text!r}")
        return value

    convert.__name__ = p.type.__name__  # argparse names it in "invalid int value"
    return convert


def _whole_number(low: int, what: str):
    """Argparse ``type`` of a whole number of at least ``low`` (``what`` names it in the error)."""
    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{what}, got {text!r}")
        return value

    convert.__name__ = "int"
    return convert


_seed = _whole_number(0, "a seed is a non-negative whole number")


_positive = _whole_number(1, "expected a whole number of at least 1")


def _help(p: Parameter, analysis: Analysis | None) -> str:
    """One readable line: the docstring's first sentence, RST markup dropped, the default (per kind) added."""
    text = first_sentence(p.help) if len(p.help) > 160 else p.help
    text = re.sub(r":\w+:`~?([^`]+)`", r"\1", text).replace("``", "").rstrip(".")
    if p.default is not None and "default" not in text:
        text += f" (default {_word(p.default)})"
    per_kind = [f"{_word(d[p.name])} for --kind {kind}" for kind, d in (analysis.kind_defaults if analysis
                                                                          else {}).items()
                if p.name in d and d[p.name] != p.default]
    if per_kind and text.endswith(")") and "(default " in text:
        text = text[:-1] + "; " + "; ".join(per_kind) + ")"
    elif per_kind:
        text += " (default " + "; ".join(per_kind) + ")"
    return text.replace("%", "%%")


def with_flags(message: str, *, layer: str, crs: str) -> str:
    """A loader's message about INPUT's ``--layer`` and ``--assume-crs``, for another layer's own flags."""
    return re.sub(r"--assume-crs\b", crs, re.sub(r"--layer\b", layer, message))


def _word(value: Any) -> str:
    """A default as it is typed on the command line: ``none`` for None."""
    return "none" if value is None else str(value)


def _add_parameter(group: Any, p: Parameter, analysis: Analysis | None = None) -> None:
    """One option, unset unless given: then ``--weight none`` (None) differs from no ``--weight`` (the default)."""
    flags = ([p.short] if p.short else []) + [p.flag] + ["--" + a.replace("_", "-") for a in p.aliases]
    text = _help(p, analysis)
    if p.type is bool:
        group.add_argument(*flags, dest=p.name, action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS,
                           help=text)
        return
    choices = [*p.choices, *(["none"] if p.nullable and p.choices and p.group != "gng" else [])]
    metavar = p.metavar or ("{" + ",".join(choices) + "}" if choices else _METAVARS[p.type])
    group.add_argument(*flags, dest=p.name, type=_value_type(p), default=argparse.SUPPRESS,
                       required=p.required and p.default is None, metavar=metavar, help=text)
    if p.reference:
        group.add_argument(f"{p.flag}-layer", dest=f"{p.name}_layer", metavar="NAME",
                           help=f"layer of {p.flag} (needed when it has several)")
        group.add_argument(f"{p.flag}-assume-crs", dest=f"{p.name}_assume_crs", metavar="CRS",
                           help=f"CRS of a {p.flag} file that has none, e.g. EPSG:25830")


def _add_analysis(parser: argparse.ArgumentParser, analysis: Analysis) -> None:
    parser.add_argument("input", metavar="INPUT", help="a file GDAL reads (GeoPackage, GeoJSON, Shapefile, GML, "
                        "GeoParquet) or an OSM extract (.osm, .osm.pbf, .osm.bz2)")
    groups = {title: parser.add_argument_group(title) for title in dict.fromkeys(_GROUPS.values())}
    kinds = [k for k in analysis.kinds] + [a for a, k in KIND_ALIASES.items() if k in analysis.kinds]
    by_schema = "; a building layer of a national schema: buildings" if analysis.buildings_by_schema else ""
    groups["input"].add_argument("--kind", choices=kinds, help=f"read INPUT as (default {analysis.kinds[0]}; an "
                                 f"OSM extract: buildings or roads{by_schema}): " + "; ".join(
                                     f"{k}: {KINDS[k]}" for k in analysis.kinds))
    for p in input_parameters_for(analysis.kinds_read):
        _add_parameter(groups["input"], p)
    groups["input"].add_argument("--skip-crs-check", dest="check_crs", action="store_false", default=argparse.SUPPRESS,
                                 help="the same as --no-check-crs (an older spelling)")
    for p in analysis.parameters:
        _add_parameter(groups[_GROUPS[p.group]], p, analysis)
    out = parser.add_argument_group("output")
    out.add_argument("-o", "--output", required=True, metavar="OUTPUT", help=".gpkg file, or GeoJSON base name")
    out.add_argument("--format", choices=["gpkg", "geojson", "parquet"], help="output format (default: from "
                     "OUTPUT's suffix; geojson and parquet: one file per layer, OUTPUT_<layer>.<suffix>)")
    out.add_argument("--overwrite", action="store_true", help="replace existing output layers or files")
    out.add_argument("--seed", type=_seed, help="random seed (same seed, same output)")


def _tiles(text: str) -> int | str:
    return text if text == "auto" else _positive(text)


def _add_region(g: argparse.ArgumentParser) -> None:
    g.add_argument("region", metavar="REGION.parquet", help="a region `urbangng convert` wrote (any GeoParquet 1.1 "
                   "file with a bbox covering column, or a folder of them)")
    g.add_argument("-n", "--nodes", type=_whole_number(3, "a region needs at least 3 nodes"), required=True,
                   metavar="M", help="the nodes of the whole region")
    g.add_argument("-o", "--output", required=True, metavar="OUTPUT", help=".gpkg file, GeoJSON or GeoParquet base "
                   "name")
    g.add_argument("--format", choices=["gpkg", "geojson", "parquet"], help="output format (default: from OUTPUT's "
                   "suffix; geojson and parquet: one file per layer)")
    g.add_argument("--weight", metavar="COLUMN", help="a numeric column of the region: the features' weights")
    g.add_argument("--clip", choices=["auto", "none"], default="auto", help="drop the mesh's triangles longer than "
                   "twice the local spacing (auto, the default), or keep them")
    g.add_argument("--max-edge", type=float, metavar="METRES", help="also drop triangles with a longer edge")
    g.add_argument("--tiles", type=_tiles, default="auto", metavar="N", help="the tiles (default auto: one per "
                   "million features, fewer where a tile would get under 4000 nodes)")
    g.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (tcp://host:8786); default: a "
                   "LocalCluster on this machine")
    g.add_argument("--workers", type=_whole_number(0, "expected a whole number of at least 0"), metavar="N",
                   help="the LocalCluster's worker processes (default: one per core; 0: in this process)")
    g.add_argument("--seed", type=_seed, help="random seed (same seed, same output on any workers)")
    g.add_argument("--overwrite", action="store_true", help="replace existing output layers or files")


def build_parser(commands: set[str] | None = None) -> argparse.ArgumentParser:
    """The parser; only the analyses in ``commands`` (default all) get their options, which import their modules."""
    parser = _Parser(prog="urbangng", description="Simplify city layers into a handful of meaningful nodes with "
                     "GNG2D.")
    parser.add_argument("--version", action=_Version, nargs=0, help="show the version and exit")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", help="print only the summary and errors")
    common.add_argument("-v", "--verbose", action="store_true", help="print the debugging log too, and the "
                        "traceback of an error that is urbangng's or a library's fault")
    common.add_argument("--progress", choices=PROGRESS_FORMS, default=None, metavar="{bar,json}",
                        help="progress bars (bar, the form of a bare --progress; default: when stderr is a "
                             "terminal), or json: one JSON line per stage's step on stderr, for a program to follow")
    common.add_argument("--no-progress", dest="progress", action="store_const", const="none",
                        help="no progress bars")
    common.add_argument("--profile", action="store_true", help="after the summary, the time and peak memory of "
                        "every stage of the run")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, analysis in ANALYSES.items():
        p = sub.add_parser(name, parents=[common], help=analysis.title, description=analysis.title)
        if commands is None or name in commands:
            _add_analysis(p, analysis)
    e = sub.add_parser("evaluate", parents=[common], help="quality measures of a written simplification against "
                       "its input mesh")
    e.add_argument("result", metavar="RESULT", help="output of `urbangng simplify` (.gpkg or GeoJSON base name)")
    e.add_argument("--format", choices=["gpkg", "geojson", "parquet"], help="format of RESULT (default: from its "
                   "suffix)")
    e.add_argument("--original", metavar="MESH", help="the input mesh as `urbangng mesh` wrote it (default: the "
                   "mesh_* layers of RESULT, written by `simplify --with-mesh`)")
    r = sub.add_parser("run", parents=[common], help="run a case study (TOML): every analysis into one GeoPackage, "
                       "an HTML report beside it")
    r.add_argument("case", metavar="CASE.toml", help="the study: inputs, analyses, output (see docs/case_studies.md)")
    r.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier run")
    b = sub.add_parser("batch", parents=[common], help="run many case studies on a Dask cluster (a LocalCluster "
                       "on every core by default), one task each, with a summary")
    b.add_argument("cases", nargs="+", metavar="CASE.toml", help="case files; one with a [batch] table is one case "
                   "per input it lists")
    b.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (tcp://host:8786); default: a "
                   "LocalCluster on this machine")
    b.add_argument("--workers", type=_positive, metavar="N", help="the LocalCluster's worker processes (default: "
                   "one per core)")
    b.add_argument("--summary", default="batch.gpkg", metavar="GPKG", help="the batch summary (layer cases), with "
                   "its HTML page beside it (default: batch.gpkg)")
    b.add_argument("--overwrite", action="store_true", help="replace the outputs of cases that changed since "
                   "their last run")
    b.add_argument("--force", action="store_true", help="run the unchanged cases too")
    c = sub.add_parser("convert", parents=[common], help="stream a large layer (an .osm.pbf extract, a GeoPackage, "
                       "a FlatGeobuf) into one spatially ordered GeoParquet file, read by the piece")
    c.add_argument("source", metavar="SOURCE", help="any vector file GDAL reads")
    c.add_argument("target", metavar="REGION.parquet", help="the GeoParquet file to write")
    c.add_argument("--layer", help="the source's layer (default: the only one; multipolygons for an .osm.pbf)")
    c.add_argument("--crs", default="auto", help="the metric CRS to write in (default auto: kept when metric, "
                   "else the local UTM zone)")
    c.add_argument("--rows-per-group", type=_positive, default=200_000, metavar="N", help="about how many "
                   "features a row group (a piece read at once) holds (default 200000)")
    c.add_argument("--overwrite", action="store_true", help="replace an existing REGION.parquet")
    _add_region(sub.add_parser("region", parents=[common], help="simplify a converted GeoParquet region on a "
                               "Dask cluster: every tile read, meshed, trained and rebuilt on a worker"))
    sub.add_parser("datasets", parents=[common], help="list the bundled city samples and where they are")
    w = sub.add_parser("warm", parents=[common], help="compile every kernel once, so that the first real run is as "
                       "quick as the next (the QGIS plugin and batch do this on first use)")
    w.add_argument("--if-needed", action="store_true", help="do nothing when this urbangng and numba are warm "
                   "already")
    sub.add_parser("registry", parents=[common], help="every analysis and its parameters, as JSON (for other "
                   "programs: the QGIS plugin builds its forms from it)")
    d = sub.add_parser("demo", parents=[common], help="run the Helsinki case study: density, hot points, bike "
                       "network and Wi-Fi, with a report")
    d.add_argument("--out", default="urbangng-demo", metavar="DIR", help="output folder (default: urbangng-demo)")
    d.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    d.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier demo")
    return parser


EXIT_USAGE = 2
