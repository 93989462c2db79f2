"""The ``urbangng`` command line: one subcommand per entry of :data:`urbangng.analyses.ANALYSES`.

Each planning use's options are built from its registry entry, so the flag is
the parameter's name with dashes (``--target-coverage``), with the older
spellings as aliases (``--coverage``). Every error a user can cause ends as one
line, ``urbangng: error: <message>``, and exit status 2, with no traceback.
Ctrl-C (SIGINT), SIGTERM and SIGHUP end it with status 128 + the signal's
number, after the writers have removed their temporary files.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import io
import logging
import os
import re
import signal
import sys
import time
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from urbangng import __version__
from urbangng._errors import AnalysisFailedError, UrbanGNGError, failure_text
from urbangng.analyses import (
    ANALYSES,
    INPUT_KINDS,
    KIND_ALIASES,
    KINDS,
    Analysis,
    Parameter,
    first_sentence,
    input_parameters,
    input_parameters_for,
)

EXIT_USAGE = 2
_METAVARS = {int: "N", float: "X", str: "TEXT"}
_GROUPS = {"input": "input", "analysis": "analysis", "run": "analysis", "gng": "GNG2D training (unset: the use's "
           "defaults)"}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), like every other error here."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"urbangng: error: {message} (see: {self.prog} --help)\n")
        raise SystemExit(EXIT_USAGE)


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
    out.add_argument("--format", choices=["gpkg", "geojson"], help="output format (default: from OUTPUT's suffix)")
    out.add_argument("--overwrite", action="store_true", help="replace existing output layers or files")
    out.add_argument("--seed", type=_seed, help="random seed (same seed, same output)")


def build_parser(commands: set[str] | None = None) -> argparse.ArgumentParser:
    """The parser; only the analyses in ``commands`` (default all) get their options, which import their modules."""
    parser = _Parser(prog="urbangng", description="Simplify city layers into a handful of meaningful nodes with "
                     "GNG2D.")
    parser.add_argument("--version", action="version", version=f"urbangng {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", help="print only the summary and errors")
    common.add_argument("-v", "--verbose", action="store_true", help="print the debugging log too, and the "
                        "traceback of an error that is urbangng's or a library's fault")
    common.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bars (default: when stderr is a terminal)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, analysis in ANALYSES.items():
        p = sub.add_parser(name, parents=[common], help=analysis.title, description=analysis.title)
        if commands is None or name in commands:
            _add_analysis(p, analysis)
    e = sub.add_parser("evaluate", parents=[common], help="quality measures of a written simplification against "
                       "its input mesh")
    e.add_argument("result", metavar="RESULT", help="output of `urbangng simplify` (.gpkg or GeoJSON base name)")
    e.add_argument("--format", choices=["gpkg", "geojson"], help="format of RESULT (default: from its suffix)")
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
    sub.add_parser("datasets", parents=[common], help="list the bundled city samples and where they are")
    sub.add_parser("registry", parents=[common], help="every analysis and its parameters, as JSON (for other "
                   "programs: the QGIS plugin builds its forms from it)")
    d = sub.add_parser("demo", parents=[common], help="run the Helsinki case study: density, hot points, bike "
                       "network and Wi-Fi, with a report")
    d.add_argument("--out", default="urbangng-demo", metavar="DIR", help="output folder (default: urbangng-demo)")
    d.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    d.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier demo")
    return parser


def _progress(args: argparse.Namespace) -> bool:
    """Progress bars when asked for, or by default on a terminal (never into a redirected file)."""
    if args.progress is not None:
        return args.progress
    return not args.quiet and sys.stderr.isatty()


def _cmd_analysis(args: argparse.Namespace) -> int:
    """Check everything that needs no data, read the input, run the use, write its layers, print its summary.

    A planner with a big city must not wait minutes to learn that ``--radius-m 0``
    is invalid, the output folder is read-only or an input path has a typo.
    """
    from urbangng.analyses import load_input, run_analysis
    from urbangng.export import check_writable, write_layers
    from urbangng.safefiles import check_input_path

    analysis = ANALYSES[args.command]
    params = {p.name: getattr(args, p.name) for p in analysis.parameters if hasattr(args, p.name)}
    references = [p for p in analysis.parameters if p.reference]
    for p in references:
        for option in ("layer", "assume_crs"):
            if getattr(args, f"{p.name}_{option}") is not None and params.get(p.name) is None:
                raise UrbanGNGError(f"{p.flag}-{option.replace('_', '-')} needs {p.flag} FILE")
    kind = analysis.resolve_kind(args.kind, args.input, getattr(args, "layer", None), sniff=False)
    progress, start = _progress(args), time.perf_counter()
    values = analysis.check_parameters(params, kind=kind, random_state=args.seed, progress=progress)
    check_input_path(args.input, what="INPUT")
    for p in references:
        if params.get(p.name) is not None:
            check_input_path(params[p.name], what=p.flag)
    check_writable(analysis.layer_names(values), args.output, driver=args.format, overwrite=args.overwrite)
    if params.get("tiles") is not None and params.get("scheduler") is not None:
        from urbangng.cluster import cluster

        with cluster(params["scheduler"], what=f"urbangng {analysis.name} --tiles"):
            pass  # a scheduler that does not answer is said now, not after the input is read
    # Every check is done: only now is INPUT's description read (a building layer of a national schema is read
    # as buildings by a use that takes them).
    kind = analysis.resolve_kind(args.kind, args.input, getattr(args, "layer", None))
    given = {p.name: getattr(args, p.name) for p in input_parameters() if hasattr(args, p.name)}
    read = {kind} | {p.reference for p in references if params.get(p.name) is not None}
    for name in given:
        kinds = {k for k in read if name in {q.name for q in input_parameters_for({k})}}
        if not kinds:
            flag = "--" + name.replace("_", "-")
            raise UrbanGNGError(f"{flag} applies to an input read as {INPUT_KINDS[name]}, and this command reads "
                                f"{' and '.join(sorted(read))}: drop it, or read INPUT as {INPUT_KINDS[name]} "
                                f"(--kind {INPUT_KINDS[name]})")

    def keywords(of_kind: str, *, main: bool) -> dict[str, Any]:
        """The input flags that apply to an input read as ``of_kind`` (--layer and --assume-crs: INPUT's)."""
        names = {q.name for q in input_parameters_for({of_kind})} - (set() if main else {"layer", "assume_crs"})
        return {k: v for k, v in given.items() if k in names}

    data = load_input(kind, args.input, **keywords(kind, main=True))
    for p in references:
        if params.get(p.name) is not None:
            try:
                params[p.name] = load_input(p.reference, params[p.name], layer=getattr(args, f"{p.name}_layer"),
                                            assume_crs=getattr(args, f"{p.name}_assume_crs"),
                                            **keywords(p.reference, main=False))
            except UrbanGNGError as exc:  # its flags, not INPUT's, in what to do
                raise type(exc)(f"{p.flag} {params[p.name]!r}: " + with_flags(str(exc), layer=f"{p.flag}-layer",
                                                                             crs=f"{p.flag}-assume-crs")) from None
    try:
        run = run_analysis(analysis.name, data, kind=kind, random_state=args.seed, progress=progress, **params)
    except UrbanGNGError:
        raise
    except Exception as exc:  # urbangng's own fault or a library's: one line, the cause with -v
        raise AnalysisFailedError(f"{analysis.name} failed: {failure_text(exc)}") from exc
    paths = write_layers(run.to_gdfs(), args.output, driver=args.format, overwrite=args.overwrite)
    for line in run.summary():
        print(line)
    print(f"time:        {time.perf_counter() - start:.2f} s")
    print("written:     " + ", ".join(paths))
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from urbangng.loaders.meshes import read_simplification
    from urbangng.metrics import evaluate_meshes
    from urbangng.summaries import quality_lines

    original, simplified, inverted, n_nodes = read_simplification(args.result, original=args.original,
                                                                  driver=args.format)
    print(f"input mesh:  {original.n_vertices:,} vertices, {original.n_triangles:,} triangles "
          f"({original.crs.to_string()})")
    outline = simplified.n_vertices - n_nodes
    print(f"simplified:  {n_nodes:,} nodes, {simplified.n_triangles:,} triangles"
          + (f", {outline:,} outline vertices" if outline else ""))
    nodes = simplified.points[:n_nodes]
    print("\n".join(quality_lines(evaluate_meshes(original, simplified, nodes=nodes, inverted=inverted))))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from urbangng.casestudy import load_case, run_case

    start = time.perf_counter()
    case = load_case(args.case)  # keys and types checked before any work
    run = run_case(case, overwrite=args.overwrite, progress=_progress(args))
    print(f"study:       {case.name}: {len(case.analyses)} analyses on {len(case.inputs)} inputs")
    _print_case_run(run, time.perf_counter() - start)
    return 0


def _print_case_run(run: Any, seconds: float) -> None:
    """Each analysis and its layers, the time, the files written."""
    for prefix, result in run.results:
        print(f"  {prefix:18s} {', '.join(result.to_gdfs())}")
    print(f"time:        {seconds:.2f} s")
    print("written:     " + ", ".join(run.paths))


def _cmd_batch(args: argparse.Namespace) -> int:
    from urbangng.batch import load_batch, run_batch
    from urbangng.cluster import require_dask

    start = time.perf_counter()
    require_dask("urbangng batch")
    cases = load_batch(args.cases, args.summary)  # every case checked before any runs

    def report(outcome: Any, finished: int, total: int) -> None:
        width = len(str(total))
        what = f" ({outcome.seconds:.1f} s)" if outcome.status == "done" else ""
        name = outcome.label if outcome.status == "failed" else outcome.name
        line = f"  [{finished:{width}d}/{total}] {outcome.status:9s} {name}{what}"
        if outcome.error:
            line += f": {outcome.error}"
        print(line + "".join(f"\n      warning: {w}" for w in outcome.warnings), flush=True)

    print(f"batch:       {len(cases)} cases", flush=True)
    run = run_batch(cases, scheduler=args.scheduler, workers=args.workers, summary=args.summary,
                    overwrite=args.overwrite, force=args.force, progress=_progress(args), on_case=report)
    counts = {s: sum(o.status == s for o in run.outcomes) for s in ("done", "unchanged", "failed")}
    print("cases:       " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    if run.dashboard:
        print(f"dashboard:   {run.dashboard}")
    print(f"time:        {time.perf_counter() - start:.2f} s")
    print("written:     " + ", ".join(run.paths))
    if run.failed:
        sys.stderr.write(f"urbangng: error: {len(run.failed)} of {len(cases)} cases failed: "
                         + ", ".join(o.label for o in run.failed) + "\n")
        return 1
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    import dataclasses

    from urbangng.casestudy import example, load_case, run_case

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UrbanGNGError(f"--out {str(out)!r} is a file; give a folder for the demo outputs")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UrbanGNGError(f"cannot create the output folder {str(out)!r}: {exc.strerror}") from None
    start = time.perf_counter()
    case = dataclasses.replace(load_case(example("helsinki")), output=(out / "helsinki.gpkg").resolve(),
                               seed=args.seed)
    run = run_case(case, overwrite=args.overwrite, progress=_progress(args))
    print("demo: the Helsinki case study (case_studies/helsinki.toml) on the bundled OpenStreetMap extract")
    _print_case_run(run, time.perf_counter() - start)
    print("open the .gpkg in QGIS (styled layers), or the .html report in a browser")
    return 0


def _cmd_datasets(args: argparse.Namespace) -> int:
    from urbangng import datasets

    for name in datasets.names():
        print(f"{name}\n  {datasets.describe(name)}\n  {datasets.get_path(name)}")
    return 0


def _cmd_registry(args: argparse.Namespace) -> int:
    import json

    from urbangng.analyses import describe

    print(json.dumps(describe(), indent=1, default=str))
    return 0


def _command(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv``, found without parsing (the first word that is not an option)."""
    return next((a for a in argv if not a.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    from urbangng._errors import UrbanGNGWarning
    from urbangng.safefiles import Terminated, signals_as_exceptions

    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"evaluate": _cmd_evaluate, "run": _cmd_run, "batch": _cmd_batch, "demo": _cmd_demo,
                "datasets": _cmd_datasets, "registry": _cmd_registry}
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("urbangng: %(message)s"))
    logger = logging.getLogger("urbangng")
    level = logger.level
    arrived: list[int] = []
    unraisable = sys.unraisablehook

    def quiet_signals(info: Any) -> None:
        # A signal raised inside a C callback (numba's compiler cache) cannot stop it: Python prints it as
        # "Exception ignored" and goes on. It is recorded in ``arrived``; the rest of the run ends as it should.
        if not isinstance(info.exc_value, (KeyboardInterrupt, Terminated)):
            unraisable(info)

    def after_signal(info: Any) -> None:
        # An object a signal left half-built in a library (an LLVM value numba was making) can fail again
        # when the interpreter collects it on the way out: the signal has been reported, this is its echo.
        pass

    sys.unraisablehook = quiet_signals
    for stream in (sys.stdout, sys.stderr):  # a name a strict terminal cannot show is escaped, never a traceback
        with contextlib.suppress(AttributeError, ValueError, io.UnsupportedOperation):
            stream.reconfigure(errors="backslashreplace")
    verbose, quieted = False, {}
    try:
        # From the first import on, SIGTERM and SIGHUP clean up as Ctrl-C does.
        with signals_as_exceptions(arrived), warnings.catch_warnings():
            parser = build_parser({_command(argv)} & set(ANALYSES))  # only the chosen analysis's options
            args = parser.parse_args(argv)
            if args.command is None:
                parser.print_help()
                return EXIT_USAGE
            logger.addHandler(handler)
            verbose = getattr(args, "verbose", False)
            logger.setLevel(logging.DEBUG if verbose else logging.WARNING if args.quiet else logging.INFO)
            if not verbose:  # Dask's own log lines (a task's traceback, a worker's notice) only with -v
                quieted = {name: logging.getLogger(name).level for name in ("distributed", "bokeh", "tornado")}
                for name in quieted:
                    logging.getLogger(name).setLevel(logging.CRITICAL)
            # urbangng's warnings are logged too, and the log shows them as one line each, even with -q. A
            # library's own warning (shapely's, pandas') is no line for a planner: it goes to the debugging log.
            warnings.simplefilter("ignore", UrbanGNGWarning)
            warnings.showwarning = _library_warning
            status = commands.get(args.command, _cmd_analysis)(args)
        if arrived:  # a signal that a library's callback swallowed: the work is done, the process still ends
            sys.stderr.write(f"urbangng: {_signal_text(arrived[-1])} after the outputs were written in full\n")
            return 128 + arrived[-1]
        return status
    except UrbanGNGError as exc:
        sys.stderr.write(f"urbangng: error: {exc}\n")
        if verbose and exc.__cause__ is not None:
            traceback.print_exception(exc.__cause__, file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("urbangng: interrupted; no output was left half-written\n")
        return 130
    except Terminated as exc:
        sys.stderr.write(f"urbangng: {exc}; no output was left half-written\n")
        return int(exc.code)
    except BrokenPipeError:
        # The reader went away (e.g. `urbangng datasets | head -1`): stop quietly.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception:
        if not arrived:
            raise
        # The signal landed inside a library's module initialisation, which reports it as its own error
        # ("ImportError: initialization failed"): it is still the signal, and the writers have cleaned up.
        sys.stderr.write(f"urbangng: {_signal_text(arrived[-1])}; no output was left half-written\n")
        return 128 + arrived[-1]
    finally:
        logger.removeHandler(handler)  # main() may run again in one process, or inside a caller's
        logger.setLevel(level)
        for name, old in quieted.items():
            logging.getLogger(name).setLevel(old)
        sys.unraisablehook = unraisable
        if arrived:  # the process is about to end: quiet only its last collections, after every atexit hook
            atexit.register(setattr, sys, "unraisablehook", after_signal)


def _library_warning(message: Any, category: type[Warning], filename: str, lineno: int, file: Any = None,
                     line: Any = None) -> None:
    """A library's warning, into urbangng's debugging log (shown with -v) instead of onto the terminal."""
    logging.getLogger("urbangng").debug("%s: %s (%s:%s)", category.__name__, message, filename, lineno)


def _signal_text(signum: int) -> str:
    name = signal.Signals(signum).name
    return "interrupted" if name == "SIGINT" else f"terminated by {name}"


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
