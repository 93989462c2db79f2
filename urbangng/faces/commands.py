"""What each subcommand does: an analysis, evaluate, a case study, a batch, the demo, the samples, the registry."""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from urbangng._errors import AnalysisFailedError, UrbanGNGError, failure_text
from urbangng._support.progress import stage
from urbangng.analyses.inputs import INPUT_KINDS, input_parameters, input_parameters_for
from urbangng.analyses.registry import ANALYSES
from urbangng.faces.arguments import with_flags


def _progress(args: argparse.Namespace) -> bool:
    """Progress bars when asked for, or by default on a terminal (never into a redirected file, nor with json)."""
    if args.progress is not None:
        return args.progress == "bar"
    return not args.quiet and sys.stderr.isatty()


def listened(command: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run ``command`` with the listeners its flags ask for: ``--progress json`` and ``--profile``."""
    from urbangng._support.progress import Profile, json_lines, listening

    profile = Profile() if getattr(args, "profile", False) else None
    with contextlib.ExitStack() as stack:
        if getattr(args, "progress", None) == "json":
            stack.enter_context(listening(json_lines()))
        if profile is not None:
            stack.enter_context(listening(profile))
        status = command(args)
    if profile is not None:
        print("profile:")
        print("\n".join("  " + line for line in profile.lines()))
    return status


def _check_before_reading(args: argparse.Namespace, analysis: Any, params: dict[str, Any], progress: bool) -> None:
    """Every check that needs no data: the flags, the parameters, the input paths, the output, the scheduler."""
    from urbangng._support.safefiles import check_input_path
    from urbangng.output.export import check_writable

    references = [p for p in analysis.parameters if p.reference]
    for p in references:
        for option in ("layer", "assume_crs"):
            if getattr(args, f"{p.name}_{option}") is not None and params.get(p.name) is None:
                raise UrbanGNGError(f"{p.flag}-{option.replace('_', '-')} needs {p.flag} FILE")
    kind = analysis.resolve_kind(args.kind, args.input, getattr(args, "layer", None), sniff=False)
    values = analysis.check_parameters(params, kind=kind, random_state=args.seed, progress=progress)
    check_input_path(args.input, what="INPUT")
    for p in references:
        if params.get(p.name) is not None:
            check_input_path(params[p.name], what=p.flag)
    check_writable(analysis.layer_names(values), args.output, driver=args.format, overwrite=args.overwrite)
    if params.get("tiles") is not None and params.get("scheduler") is not None:
        from urbangng._support.cluster import cluster

        with cluster(params["scheduler"], what=f"urbangng {analysis.name} --tiles"):
            pass  # a scheduler that does not answer is said now, not after the input is read


def _read_inputs(args: argparse.Namespace, analysis: Any, params: dict[str, Any]) -> tuple[str, Any]:
    """The input's kind and the input, read; the layers that parameters name read into ``params``."""
    from urbangng.analyses.inputs import load_input

    references = [p for p in analysis.parameters if p.reference]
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
    return kind, data


def analysis_command(args: argparse.Namespace) -> int:
    """Check everything that needs no data, read the input, run the use, write its layers, print its summary.

    A planner with a big city must not wait minutes to learn that ``--radius-m 0``
    is invalid, the output folder is read-only or an input path has a typo.
    """
    from urbangng.analyses.registry import run_analysis
    from urbangng.output.export import write_layers

    analysis = ANALYSES[args.command]
    params = {p.name: getattr(args, p.name) for p in analysis.parameters if hasattr(args, p.name)}
    progress, start = _progress(args), time.perf_counter()
    _check_before_reading(args, analysis, params, progress)
    with stage("read"):
        kind, data = _read_inputs(args, analysis, params)
    try:
        run = run_analysis(analysis.name, data, kind=kind, random_state=args.seed, progress=progress, **params)
    except UrbanGNGError:
        raise
    except Exception as exc:  # urbangng's own fault or a library's: one line, the cause with -v
        raise AnalysisFailedError(f"{analysis.name} failed: {failure_text(exc)}") from exc
    with stage("write"):
        paths = write_layers(run.to_gdfs(), args.output, driver=args.format, overwrite=args.overwrite)
    with stage("summary"):  # with the quality measures, which read the whole mesh
        lines = run.summary()
    print("\n".join(lines))
    print(f"time:        {time.perf_counter() - start:.2f} s")
    print("written:     " + ", ".join(paths))
    return 0


def evaluate_command(args: argparse.Namespace) -> int:
    """``urbangng evaluate RESULT``: the quality measures of a written simplification against its input mesh."""
    from urbangng.analyses.wording import quality_lines
    from urbangng.mesh.stored import read_simplification
    from urbangng.metrics import evaluate_meshes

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


def run_command(args: argparse.Namespace) -> int:
    """``urbangng run CASE.toml``: one case study, into one GeoPackage with its report."""
    from urbangng.faces.casestudy import load_case, run_case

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


def batch_command(args: argparse.Namespace) -> int:
    """``urbangng batch CASE.toml ...``: many case studies on a Dask cluster, with a summary."""
    from urbangng._support.cluster import require_dask
    from urbangng.faces.batch import load_batch, run_batch

    start = time.perf_counter()
    require_dask("urbangng batch")
    cases = load_batch(args.cases, args.summary)  # every case checked before any runs

    print(f"batch:       {len(cases)} cases", flush=True)
    with stage("batch", len(cases)) as advance:  # the cases run on the workers: their end is the news here

        def report(outcome: Any, finished: int, total: int) -> None:
            width = len(str(total))
            what = f" ({outcome.seconds:.1f} s)" if outcome.status == "done" else ""
            name = outcome.label if outcome.status == "failed" else outcome.name
            line = f"  [{finished:{width}d}/{total}] {outcome.status:9s} {name}{what}"
            if outcome.error:
                line += f": {outcome.error}"
            print(line + "".join(f"\n      warning: {w}" for w in outcome.warnings), flush=True)
            advance(1)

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


def demo_command(args: argparse.Namespace) -> int:
    """``urbangng demo``: the Helsinki case study, from the bundled sample."""
    import dataclasses

    from urbangng.faces.casestudy import example, load_case, run_case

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


def warm_command(args: argparse.Namespace) -> int:
    """``urbangng warm``: every compiled kernel compiled once, into numba's cache."""
    from urbangng.faces.warm import warm
    from urbangng.gng.training import kernel_cache_folder

    seconds = warm(if_needed=args.if_needed)
    print(f"warm:        every kernel compiled or found in the cache in {seconds:.1f} s" if seconds else
          "warm:        already warm for this urbangng and numba")
    print(f"cache:       {kernel_cache_folder()} (and beside each module; NUMBA_CACHE_DIR moves it)")
    return 0


def convert_command(args: argparse.Namespace) -> int:
    """``urbangng convert``: a large layer streamed into one spatially ordered GeoParquet file."""
    from urbangng.loaders.conversion import convert_region

    start = time.perf_counter()
    with stage("convert"):
        info = convert_region(args.source, args.target, layer=args.layer, crs=args.crs,
                              rows_per_group=args.rows_per_group, overwrite=args.overwrite)
    x0, y0, x1, y1 = info.bounds
    groups = len(info.groups)
    print(f"convert:     {info.n_features:,} features into {info.path} ({groups} row group{'s' * (groups != 1)}, "
          f"{info.crs.to_string()}, {(x1 - x0) / 1000:.1f} x {(y1 - y0) / 1000:.1f} km) in "
          f"{time.perf_counter() - start:.1f} s")
    return 0


def region_command(args: argparse.Namespace) -> int:
    """``urbangng region``: a converted region simplified tile by tile on the workers, its layers written."""
    from urbangng._support.safefiles import check_input_path
    from urbangng.output.export import check_writable, write_layers
    from urbangng.regions import simplify_region

    start = time.perf_counter()
    check_input_path(args.region, what="REGION")
    check_writable(["nodes", "edges", "triangles"], args.output, driver=args.format, overwrite=args.overwrite)
    result = simplify_region(args.region, args.nodes, weight=args.weight, clip=None if args.clip == "none" else "auto",
                             max_edge=args.max_edge, tiles=args.tiles, random_state=args.seed,
                             scheduler=args.scheduler, workers=args.workers, progress=_progress(args))
    with stage("write"):
        paths = write_layers(result.to_gdfs(), args.output, driver=args.format, overwrite=args.overwrite)
    training, original = result.model.tiles_, result.original
    print(f"region:      {original['vertices']:,} vertices, {original['triangles']:,} triangles "
          f"({original['area_m2'] / 1e6:,.1f} km²) in {result.plan.n_tiles} tiles (halo {result.plan.halo_m:,.0f} m)")
    print(f"simplified:  {len(result.nodes):,} nodes ({int(training.seam.sum()):,} at seams), "
          f"{result.simplified.n_triangles:,} triangles, QE {training.qe:,.4g} m²")
    print("stages:      " + ", ".join(f"{name} {sec:.1f} s" for name, sec in training.seconds.items()))
    print(f"time:        {time.perf_counter() - start:.2f} s")
    print("written:     " + ", ".join(paths))
    return 0


def datasets_command(args: argparse.Namespace) -> int:
    """``urbangng datasets``: the bundled city samples and where they are."""
    from urbangng import datasets

    for name in datasets.names():
        print(f"{name}\n  {datasets.describe(name)}\n  {datasets.get_path(name)}")
    return 0


def registry_command(args: argparse.Namespace) -> int:
    """``urbangng registry``: the registry as JSON, for other programs (the QGIS plugin)."""
    import json

    from urbangng.analyses.registry import describe

    print(json.dumps(describe(), indent=1, default=str))
    return 0
