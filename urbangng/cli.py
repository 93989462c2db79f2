"""The ``urbangng`` command line. It only composes the library's stages.

Every error a user can cause ends as one line, ``urbangng: error: <message>``,
and exit status 2, with no traceback. Ctrl-C (SIGINT), SIGTERM and SIGHUP end it
with status 128 + the signal's number, after the writers have removed their
temporary files.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from urbangng import __version__  # noqa: F401  (also imports the package)
from urbangng._errors import UrbanGNGError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), like every other error here."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"urbangng: error: {message} (see: {self.prog} --help)\n")
        raise SystemExit(EXIT_USAGE)


def _whole_number(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    return value


def _seed(text: str) -> int:
    value = _whole_number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed is a non-negative whole number, got {text!r}")
    return value


def _add_gng_options(p: argparse.ArgumentParser, *, n_iter: str = "3000 x nodes", schedule: str = "constant") -> None:
    g = p.add_argument_group("GNG2D training (defaults: see GNG2D's documentation)")
    g.add_argument("--n-iter", type=_whole_number, help=f"total signals It (default {n_iter})")
    g.add_argument("--epoch-length", type=_whole_number, help="signals per epoch λ (default 100 x nodes)")
    g.add_argument("--eps-winner", type=float, help="winner step (default 0.1)")
    g.add_argument("--eps-neighbor", type=float, help="step of 2nd and 3rd nearest (default 0.001)")
    g.add_argument("--init", choices=["spread", "sample", "uniform"], help="initial node positions (default spread)")
    g.add_argument("--schedule", choices=["constant", "exponential"], help=f"step schedule (default {schedule})")


def _gng_params(args: argparse.Namespace) -> dict:
    names = ("n_iter", "epoch_length", "eps_winner", "eps_neighbor", "init", "schedule")
    return {n: getattr(args, n) for n in names if getattr(args, n) is not None}


def _add_source_options(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("input", metavar="INPUT", help=what)
    p.add_argument("--layer", help="layer of INPUT to read (needed when it has several)")
    p.add_argument("--assume-crs", metavar="CRS",
                   help="CRS of an INPUT that has none (or a GeoJSON without a 'crs' member, which reads as WGS84), "
                        "e.g. EPSG:25830; refused if INPUT declares another")
    p.add_argument("--skip-crs-check", action="store_true",
                   help="skip the check that INPUT's coordinates lie in its CRS's area of use (for data you know "
                        "to be right in an unusual CRS)")


def _crs(args: argparse.Namespace) -> dict:
    """The loaders' CRS keywords from --assume-crs and --skip-crs-check."""
    return {"assume_crs": args.assume_crs, "check_crs": not args.skip_crs_check}


def _add_study_area_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--study-area", metavar="FILE",
                   help="polygon layer to tile (default: where the features are); features outside are left out")
    p.add_argument("--study-area-layer", metavar="NAME", help="layer of --study-area (needed when it has several)")


def _study_area(args: argparse.Namespace):
    from urbangng.loaders import read_layer

    if args.study_area is None:
        if args.study_area_layer is not None:
            raise UrbanGNGError("--study-area-layer needs --study-area FILE")
        return None
    return read_layer(args.study_area, layer=args.study_area_layer)


def _add_input_options(p: argparse.ArgumentParser) -> None:
    _add_source_options(p, "vector file GDAL reads (GeoPackage, GeoJSON, Shapefile, GML, GeoParquet) or an OSM "
                           "extract")
    g = p.add_argument_group("mesh (without --kind: every vertex of every feature is a mesh point)")
    g.add_argument("--kind", choices=["roads", "buildings", "parcels", "points"],
                   help="read INPUT as a street network (OSM extract or line layer; mesh at its nodes), buildings (floor "
                        "areas, dwellings), parcels or any features (one point per feature, see --points)")
    g.add_argument("--weight", metavar="COLUMN",
                   help="numeric column to weight the mesh by, or road_class for --kind roads (needs --kind)")
    g.add_argument("--points", choices=["centroid", "vertices"],
                   help="with --kind buildings|parcels|points: one point per feature (default) or every vertex")
    g.add_argument("--network-type", choices=["all", "drive", "bike", "walk"], default="all",
                   help="with --kind roads: which ways are streets, as osmnx filters them (default all)")
    g.add_argument("--densify", type=float, metavar="METRES",
                   help="with --kind roads: also a mesh point every METRES along each street")
    g.add_argument("--clip", choices=["auto", "none"], default="auto",
                   help="with --kind: drop triangles spanning gaps (default auto) or keep the convex hull")
    g.add_argument("--max-edge", type=float, metavar="METRES", help="drop mesh triangles with a longer edge")


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=_seed, help="random seed (same seed, same output)")
    p.add_argument("--progress", action="store_true", help="show a progress bar during training")


def _add_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT", help=".gpkg file, or GeoJSON base name")
    p.add_argument("--format", choices=["gpkg", "geojson"], help="output format (default: from OUTPUT's suffix)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output layers or files")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="urbangng",
        description="Simplify city layers into a handful of meaningful nodes with GNG2D.",
    )
    parser.add_argument("--version", action="version", version=f"urbangng {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", help="print only the summary and errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    s = sub.add_parser("simplify", parents=[common], help="simplify the mesh of a layer with GNG2D")
    _add_input_options(s)
    s.add_argument("-n", "--nodes", type=_whole_number, required=True, metavar="M", help="number of nodes")
    _add_output_options(s)
    _add_run_options(s)
    s.add_argument("--reconstruction", choices=["paper", "planar"], default="paper",
                   help="paper: the paper's triangulation, exactly (triangles can fold); planar: a valid, "
                        "non-overlapping triangulation of the nodes over the input's region (default paper)")
    s.add_argument("--no-evaluate", action="store_true",
                   help="skip the quality measures in the summary (they take a few seconds per 100,000 vertices)")
    s.add_argument("--with-mesh", action="store_true",
                   help="also write the input mesh (layers mesh_vertices, mesh_triangles), so that "
                        "`urbangng evaluate OUTPUT` can compare the two later")
    _add_gng_options(s)

    e = sub.add_parser("evaluate", parents=[common],
                       help="quality measures of a written simplification against its input mesh")
    e.add_argument("result", metavar="RESULT", help="output of `urbangng simplify` (.gpkg or GeoJSON base name)")
    e.add_argument("--format", choices=["gpkg", "geojson"],
                   help="format of RESULT (default: from its suffix; geojson for a base name written with "
                        "--format geojson)")
    e.add_argument("--original", metavar="MESH",
                   help="the input mesh as `urbangng mesh` wrote it (default: the mesh_* layers of RESULT, "
                        "written by `simplify --with-mesh`)")

    m = sub.add_parser("mesh", parents=[common], help="write the triangle mesh of a layer (vertices, edges, triangles)")
    _add_input_options(m)
    _add_output_options(m)

    dn = sub.add_parser("density", parents=[common],
                        help="nodes where a built-up area's density should concentrate, with their catchments")
    _add_source_options(dn, "building footprints or parcels (any polygon layer, OSM extract)")
    dn.add_argument("--kind", choices=["buildings", "parcels"], default="buildings",
                    help="read INPUT as buildings (floor areas, dwellings) or parcels (default buildings)")
    dn.add_argument("-n", "--nodes", type=_whole_number, required=True, metavar="M", help="number of nodes")
    dn.add_argument("--weight", metavar="COLUMN",
                    help="numeric column the nodes follow, or none (default: floor_area_m2 for buildings, "
                         "area_m2 for parcels)")
    _add_study_area_options(dn)
    _add_output_options(dn)
    _add_run_options(dn)
    _add_gng_options(dn)

    h = sub.add_parser("hotspots", parents=[common],
                       help="the few hot points where projects should act (urban acupuncture), checked with Gi*",
                       description="The few hot points where projects should act (urban acupuncture), ranked by "
                                   "the weight they attract and checked with Getis-Ord Gi*. GNG2D runs here with "
                                   "--schedule exponential and --n-iter 30000 x K unless given.")
    _add_source_options(h, "polygons (buildings, parcels, blocks) or points (activities), any layer GDAL reads")
    h.add_argument("--kind", choices=["buildings", "parcels", "features"], default="features",
                   help="read INPUT as buildings (adds floor_area_m2, dwellings), parcels (adds area_m2) or "
                        "as it is (default)")
    h.add_argument("-n", "--points", type=_whole_number, required=True, metavar="K", help="number of hot points")
    h.add_argument("--value", metavar="COLUMN",
                   help="numeric column calling for intervention (vacancy, deprivation, activity); "
                        "default: count the features, so the points follow building density")
    _add_study_area_options(h)
    _add_output_options(h)
    _add_run_options(h)
    h.add_argument("--no-gi", action="store_true", help="skip the Getis-Ord Gi* validation")
    h.add_argument("--gi-cell", type=float, metavar="METRES", help="side of the Gi* grid cells (default: from K)")
    h.add_argument("--gi-permutations", type=_whole_number, default=0, metavar="N",
                   help="Gi* p-values from N conditional permutations (default 0: normal approximation)")
    h.add_argument("--stability", type=_whole_number, metavar="RUNS",
                   help="also rerun RUNS times with other seeds (and with 5%% of the features dropped) and print how "
                        "much the top 3 move")
    _add_gng_options(h, n_iter="30000 x K", schedule="exponential")

    b = sub.add_parser("bikepaths", parents=[common],
                       help="a bike network: GNG2D key nodes over the weighted streets, links routed along them")
    _add_source_options(b, "streets: an OSM extract or a line layer")
    b.add_argument("-n", "--nodes", type=_whole_number, required=True, metavar="M", help="number of key nodes")
    b.add_argument("--link", choices=["mesh", "mst", "greedy"], default="mesh",
                   help="join the key nodes by the simplified mesh's edges (default), their minimum spanning tree "
                        "or their greedy triangulation; the other two are printed beside it")
    b.add_argument("--weight", default="road_class", metavar="COLUMN",
                   help="road_class (default), a numeric street attribute, or none")
    b.add_argument("--network-type", choices=["all", "drive", "bike", "walk"], default="all",
                   help="which ways are streets, as osmnx filters them (default all)")
    b.add_argument("--max-link", type=float, metavar="METRES", help="leave out links longer than this (straight)")
    b.add_argument("--buildings", metavar="FILE", help="buildings, for the share within 300 m of the network")
    b.add_argument("--buildings-layer", metavar="NAME", help="layer of --buildings (needed when it has several)")
    b.add_argument("--baselines", action="store_true", help="also write the links of the other two rules")
    _add_output_options(b)
    _add_run_options(b)
    _add_gng_options(b)

    w = sub.add_parser("wifi", parents=[common],
                       help="Wi-Fi access points over the inhabited buildings, denser where housing is denser")
    _add_source_options(w, "building footprints (any polygon layer, OSM extract)")
    w.add_argument("--radius", type=float, required=True, metavar="METRES", help="range of an access point")
    count = w.add_mutually_exclusive_group()
    count.add_argument("--aps", type=_whole_number, metavar="M", help="number of access points")
    count.add_argument("--coverage", type=float, default=0.95, metavar="SHARE",
                       help="find the fewest access points covering this share of the weight (default 0.95)")
    w.add_argument("--weight", default="dwellings", metavar="COLUMN",
                   help="what the access points follow and coverage counts: dwellings (default), floor_area_m2, "
                        "another column, or none (buildings)")
    w.add_argument("--capacity", type=float, metavar="LOAD", help="most weight one access point may serve")
    _add_study_area_options(w)
    _add_output_options(w)
    _add_run_options(w)
    _add_gng_options(w)

    r = sub.add_parser("run", parents=[common],
                       help="run a case study (TOML): every analysis into one GeoPackage, an HTML report beside it")
    r.add_argument("case", metavar="CASE.toml", help="the study: inputs, analyses, output (see docs/case_studies.md)")
    r.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier run")

    sub.add_parser("datasets", parents=[common], help="list the bundled city samples and where they are")

    d = sub.add_parser("demo", parents=[common],
                       help="run the Helsinki case study: density, hot points, bike network and Wi-Fi, with a report")
    d.add_argument("--out", default="urbangng-demo", metavar="DIR", help="output folder (default: urbangng-demo)")
    d.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    d.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier demo")
    return parser


def _preflight(args: argparse.Namespace, layer_names: list[str], check_parameters: Callable[[], None]) -> None:
    """Everything that can be checked before any data is read: the parameters, the input files, the output.

    A planner with a big city must not wait minutes to learn that ``--radius 0``
    is invalid, the output folder is read-only or the last input path has a typo.
    ``check_parameters`` calls the analysis's own ``check_*_parameters``, so each
    check exists once, in the library.
    """
    from urbangng.export import check_writable
    from urbangng.safefiles import check_input_path

    check_parameters()
    check_input_path(args.input, what="INPUT")
    for option in ("study_area", "buildings"):
        if getattr(args, option, None) is not None:
            check_input_path(getattr(args, option), what=f"--{option.replace('_', '-')}")
    check_writable(layer_names, args.output, driver=args.format, overwrite=args.overwrite)


def _check_mesh_options(args: argparse.Namespace) -> None:
    from urbangng.layers import check_mesh_parameters

    if args.kind is None:
        if args.weight is not None:
            raise UrbanGNGError("--weight needs --kind (buildings, parcels or points)")
        check_mesh_parameters(max_edge=args.max_edge)
    else:
        if args.kind == "roads" and args.points is not None:
            raise UrbanGNGError("--points does not apply to --kind roads (a street network is meshed at its nodes)")
        if args.kind != "roads" and args.densify is not None:
            raise UrbanGNGError("--densify applies to --kind roads only")
        check_mesh_parameters(points=args.points, weight=args.weight, clip=None if args.clip == "none" else "auto",
                              max_edge=args.max_edge, densify=args.densify, roads=args.kind == "roads")


def _build_mesh(args: argparse.Namespace):
    """The mesh of INPUT as the input options describe it."""
    from urbangng.layers import mesh_from
    from urbangng.loaders import load_buildings, load_parcels, load_roads, read_layer
    from urbangng.mesh import TriangleMesh
    from urbangng.projection import to_metric

    if args.kind is None:
        layer = to_metric(read_layer(args.input, layer=args.layer), **_crs(args))
        return TriangleMesh.from_geometries(layer, max_edge=args.max_edge, check_crs=not args.skip_crs_check)
    clip = None if args.clip == "none" else "auto"
    if args.kind == "roads":
        roads = load_roads(args.input, network_type=args.network_type, layer=args.layer,
                           **_crs(args))
        return mesh_from(roads, weight=args.weight, clip=clip, max_edge=args.max_edge, densify=args.densify)
    if args.kind == "buildings":
        layer = load_buildings(args.input, layer=args.layer, **_crs(args))
    elif args.kind == "parcels":
        layer = load_parcels(args.input, layer=args.layer, **_crs(args))
    else:
        layer = to_metric(read_layer(args.input, layer=args.layer), **_crs(args))
    return mesh_from(layer, points=args.points or "centroid", weight=args.weight, clip=clip,
                     max_edge=args.max_edge)


def _simplify_file(args: argparse.Namespace, *, progress: bool, gng_params: dict):
    """mesh -> simplify -> write; returns (result, paths, seconds)."""
    from urbangng.export import write_layers
    from urbangng.simplify import check_simplify_parameters, simplify

    with_mesh = getattr(args, "with_mesh", False)
    names = ["nodes", "edges", "triangles"] + (["mesh_vertices", "mesh_triangles"] if with_mesh else [])
    reconstruction = getattr(args, "reconstruction", "paper")

    def check_parameters() -> None:
        _check_mesh_options(args)
        check_simplify_parameters(args.nodes, random_state=args.seed, progress=progress,
                                  reconstruction=reconstruction, **gng_params)

    _preflight(args, names, check_parameters)
    start = time.perf_counter()
    mesh = _build_mesh(args)
    result = simplify(mesh, args.nodes, random_state=args.seed, progress=progress,
                      reconstruction=reconstruction, **gng_params)
    layers = result.to_gdfs()
    if with_mesh:
        original = mesh.to_gdfs()
        layers["mesh_vertices"], layers["mesh_triangles"] = original["vertices"], original["triangles"]
    paths = write_layers(layers, args.output, driver=args.format, overwrite=args.overwrite)
    return result, paths, time.perf_counter() - start


def _summary(result, paths: list[str], seconds: float, *, measure: bool = True) -> str:
    mesh, simple = result.original, result.simplified
    isolated = "joined" if result.reconstruction == "paper" else "left in no triangle"
    lines = [
        f"input mesh:  {mesh.n_vertices:,} vertices, {mesh.n_triangles:,} triangles ({mesh.crs.to_string()})",
        f"simplified:  {len(result.nodes):,} nodes, {simple.n_triangles:,} triangles, "
        f"{result.reconstruction} reconstruction ({result.n_isolated} isolated nodes {isolated})",
        f"training:    {result.model.n_iter_:,} signals in {result.model.n_epochs_} epochs, "
        f"last-epoch QE {result.model.history_[-1]:.4g} m²",
        _quality_text(result) if measure else "quality:     not measured (--no-evaluate)",
        f"time:        {seconds:.2f} s",
        "written:     " + ", ".join(paths),
    ]
    return "\n".join(lines)


def _quality_text(result) -> str:
    """The quality measures, or why there are none (the result is written already)."""
    try:
        return _metrics_text(result.evaluate())
    except UrbanGNGError as exc:
        return f"quality:     not measured: {exc}"


def _metrics_text(r: dict) -> str:
    """The quality measures of :func:`urbangng.metrics.evaluate_meshes`, a few lines."""
    weighted = (f", weighted RMS {r['quantization_rms_weighted_m']:.2f} m"
                if "quantization_rms_weighted_m" in r else "")
    inverted = "unknown" if r["n_inverted"] is None else f"{r['n_inverted']:,}"
    return "\n".join([
        f"error:       RMS distance vertex -> node {r['quantization_rms_m']:.2f} m "
        f"(mean squared {r['quantization_mse_m2']:.4g} m²){weighted}",
        f"shape:       area IoU {r['area_iou']:.4f}, Hausdorff {r['hausdorff_m']:.1f} m, "
        f"area {r['area_simplified_m2'] / 1e6:.4f} of {r['area_original_m2'] / 1e6:.4f} km²",
        f"topology:    components {r['components_simplified']} (input {r['components_original']}), "
        f"holes {r['holes_simplified']} (input {r['holes_original']})",
        f"density:     Spearman {r['density_spearman']:.3f} over {r['density_cells']} cells, "
        f"exponent {r['density_exponent']:.3f} (0.5: least-error spacing)",
        f"validity:    {r['n_degenerate']:,} degenerate, {inverted} inverted triangles, "
        f"overlap {100 * r['overlap_fraction']:.3f}% of the covered area",
    ])


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from urbangng.loaders.meshes import layer_source, read_mesh
    from urbangng.metrics import evaluate_meshes

    result_path = Path(args.result)
    if args.original is None:
        source, layer = layer_source(result_path, "mesh_vertices", driver=args.format)
        if not source.exists() or (layer is not None and not _has_layer(source, layer)):
            raise UrbanGNGError(
                f"{str(result_path)!r} holds no input mesh: pass the mesh with --original MESH "
                "(from `urbangng mesh`), or write the result with `urbangng simplify --with-mesh`"
            )
        original = read_mesh(result_path, vertices="mesh_vertices", triangles="mesh_triangles",
                             driver=args.format).mesh
    else:
        original = read_mesh(args.original).mesh
    simplified, inverted, represented = read_mesh(result_path, vertices="nodes", triangles="triangles",
                                                  driver=args.format)
    if represented is not None and represented != original.n_vertices:
        # E.g. a result replaced with --overwrite beside the mesh of an earlier run.
        raise UrbanGNGError(
            f"the result's nodes stand for {represented:,} vertices but the input mesh has "
            f"{original.n_vertices:,}: this is not the mesh it was simplified from; pass the right one with "
            "--original, or rerun simplify with --with-mesh"
        )
    report = evaluate_meshes(original, simplified, inverted=inverted)
    print(f"input mesh:  {original.n_vertices:,} vertices, {original.n_triangles:,} triangles "
          f"({original.crs.to_string()})")
    print(f"simplified:  {simplified.n_vertices:,} nodes, {simplified.n_triangles:,} triangles")
    print(_metrics_text(report))
    return 0


def _has_layer(path: Path, layer: str) -> bool:
    import pyogrio

    try:
        return layer in {str(name) for name, _ in pyogrio.list_layers(path)}
    except Exception:  # not a readable GeoPackage: read_mesh reports that precisely
        return True


def _cmd_simplify(args: argparse.Namespace) -> int:
    result, paths, seconds = _simplify_file(args, progress=args.progress, gng_params=_gng_params(args))
    print(_summary(result, paths, seconds, measure=not args.no_evaluate))
    return 0


def _cmd_density(args: argparse.Namespace) -> int:
    from urbangng.domains import check_concentration_parameters, concentration_nodes
    from urbangng.export import write_layers
    from urbangng.loaders import load_buildings, load_parcels

    weight = args.weight or ("floor_area_m2" if args.kind == "buildings" else "area_m2")
    _preflight(args, ["density_nodes", "density_catchments"], lambda: check_concentration_parameters(
        args.nodes, weight=_none(weight), random_state=args.seed, progress=args.progress, **_gng_params(args)))
    start = time.perf_counter()
    load = load_buildings if args.kind == "buildings" else load_parcels
    layer = load(args.input, layer=args.layer, **_crs(args))
    result = concentration_nodes(layer, args.nodes, weight=_none(weight),
                                 study_area=_study_area(args), random_state=args.seed, progress=args.progress,
                                 **_gng_params(args))
    paths = write_layers(result.to_gdfs(), args.output, driver=args.format, overwrite=args.overwrite)
    r = result.metrics
    print(f"input:       {r['n_buildings']:,} {args.kind}, weight {weight}, study area "
          f"{r['study_area_m2'] / 1e6:.3f} km² ({layer.crs.to_string()})")
    print(f"nodes:       {r['n_nodes']:,}; heaviest serves {100 * result.nodes['share'].max():.1f}% of the weight")
    print(f"balance:     load CV {r['load_cv']:.3f}, Gini {r['load_gini']:.3f} "
          f"(as many points spread evenly: CV {r['baseline_load_cv']:.3f}, Gini {r['baseline_load_gini']:.3f})")
    print(f"access:      {100 * r['share_within_400m']:.1f}% of the weight within 400 m of its node, mean "
          f"{r['mean_distance_m']:.0f} m (even spread: {100 * r['baseline_share_within_400m']:.1f}%, "
          f"{r['baseline_mean_distance_m']:.0f} m)")
    print(f"time:        {time.perf_counter() - start:.2f} s")
    print("written:     " + ", ".join(paths))
    return 0


def _cmd_hotspots(args: argparse.Namespace) -> int:
    from urbangng.domains import check_hotspot_parameters, check_stability_parameters, hotspots
    from urbangng.export import write_layers
    from urbangng.loaders import load_buildings, load_parcels, read_layer
    from urbangng.projection import to_metric

    names = ["hotspots", "hotspot_areas"] + ([] if args.no_gi else ["gi_star_cells"])

    def check_parameters() -> None:
        check_hotspot_parameters(args.points, value=args.value, gi_star=False if args.no_gi else None,
                                 gi_cell_m=args.gi_cell, gi_permutations=args.gi_permutations,
                                 random_state=args.seed, progress=args.progress, **_gng_params(args))
        if args.stability is not None:
            check_stability_parameters(args.points, top_k=min(3, args.points), runs=args.stability, drop=0.05,
                                       value=args.value, random_state=args.seed or 0, **_gng_params(args))

    _preflight(args, names, check_parameters)
    start = time.perf_counter()
    if args.kind == "features":
        layer = to_metric(read_layer(args.input, layer=args.layer), **_crs(args))
    else:
        load = load_buildings if args.kind == "buildings" else load_parcels
        layer = load(args.input, layer=args.layer, **_crs(args))
    area = _study_area(args)
    result = hotspots(layer, args.points, value=args.value, study_area=area, gi_star=False if args.no_gi else None,
                      gi_cell_m=args.gi_cell, gi_permutations=args.gi_permutations, random_state=args.seed,
                      progress=args.progress, **_gng_params(args))
    paths = write_layers(result.to_gdfs(), args.output, driver=args.format, overwrite=args.overwrite)
    r, top = result.metrics, result.points.iloc[:3]
    print(f"input:       {r['n_features']:,} features, value {r['value']}, study area "
          f"{r['study_area_m2'] / 1e6:.3f} km² ({layer.crs.to_string()})")
    print(f"hot points:  {r['n_points']}; the top 3 attract {100 * r['top3_share']:.1f}% of the weight "
          f"(scores {', '.join(f'{v:.2f}' for v in top['score'])}; 1 = an even share), load Gini "
          f"{r['load_gini']:.3f}")
    if "gi_hot_share" in r:
        print(f"Gi*:         {r['gi_hot_cells']} of {r['gi_cells']} cells of {r['gi_cell_m']:.0f} m are significant "
              f"hot clusters (FDR 0.05); {100 * r['gi_hot_share']:.0f}% of the hot points and "
              f"{100 * r['gi_hot_share_top3']:.0f}% of the top 3 lie in one")
    elif not args.no_gi:
        print("Gi*:         not checked: install esda (pip install 'urbangng[stats]')")
    if args.stability is not None:
        from urbangng.domains import hotspot_stability

        top_k = min(3, r["n_points"])
        for drop in (0.0, 0.05):
            st = hotspot_stability(layer, args.points, top_k=top_k, runs=args.stability, drop=drop,
                                   value=args.value, study_area=area, random_state=args.seed or 0,
                                   **_gng_params(args))
            print(f"stability:   {'as given' if drop == 0 else '5% dropped'}: the top {top_k} are the same set in "
                  f"{100 * st.same_set:.0f}% of the pairs of {st.runs} runs (within {st.match_m:.0f} m), move "
                  f"{st.match_distance_median_m:.0f} m (median), share {100 * st.feature_jaccard_mean:.0f}% of "
                  "their features")
    print(f"time:        {time.perf_counter() - start:.2f} s")
    print("written:     " + ", ".join(paths))
    return 0


def _none(text: str | None) -> str | None:
    return None if text is None or text.lower() == "none" else text


def _cmd_bikepaths(args: argparse.Namespace) -> int:
    from urbangng.domains import check_network_parameters, design_network
    from urbangng.export import write_layers
    from urbangng.loaders import load_buildings, load_roads

    link = "greedy_triangulation" if args.link == "greedy" else args.link
    names = ["bike_nodes", "bike_links", "bike_network"]
    if args.baselines:
        names += [f"bike_links_{other}" for other in ("mesh", "mst", "greedy_triangulation") if other != link]
    if args.buildings_layer is not None and args.buildings is None:
        raise UrbanGNGError("--buildings-layer needs --buildings FILE")
    _preflight(args, names, lambda: check_network_parameters(
        args.nodes, weight=_none(args.weight), link=link, max_link_m=args.max_link, random_state=args.seed,
        progress=args.progress, **_gng_params(args)))
    start = time.perf_counter()
    roads = load_roads(args.input, network_type=args.network_type, layer=args.layer, **_crs(args))
    buildings = load_buildings(args.buildings, layer=args.buildings_layer,
                                                  check_crs=not args.skip_crs_check) if args.buildings else None
    net = design_network(roads, args.nodes, weight=_none(args.weight), link=link, max_link_m=args.max_link,
                         buildings=buildings, random_state=args.seed, progress=args.progress,
                         **_gng_params(args))
    paths = write_layers(net.to_gdfs(baselines=args.baselines), args.output, driver=args.format,
                         overwrite=args.overwrite)
    g = roads.graph
    print(f"streets:     {g.number_of_nodes():,} nodes, {g.number_of_edges():,} edges ({args.network_type}, "
          f"{roads.crs.to_string()})")
    print(f"key nodes:   {len(net.nodes)}")
    header = f"{'':22s}{'links':>6s} {'km':>7s} {'parts':>5s} {'cover km²':>9s} {'directness':>10s} " \
             f"{'efficiency':>10s}" + (f" {'bldgs 300 m':>11s}" if buildings is not None else "")
    print(header)
    for name, row in net.comparison.iterrows():
        mark = "*" if name == link else " "
        line = (f"{mark}{name:21s}{int(row['n_links']):6d} {row['length_km']:7.2f} {int(row['n_components']):5d} "
                f"{row['coverage_km2']:9.2f} {row['directness']:10.3f} {row['efficiency']:10.3f}")
        if buildings is not None:
            line += f" {100 * row['buildings_within_300m']:10.1f}%"
        print(line)
    if net.metrics["n_unrouted"]:
        print(f"unrouted:    {net.metrics['n_unrouted']} link(s) found no street path open to bikes")
    if net.metrics["n_street_parts"] > 1:
        print(f"parts:       the key nodes lie in {net.metrics['n_street_parts']} parts of the street graph that "
              "no bikeable street joins; links stay within a part")
    print(f"time:        {time.perf_counter() - start:.2f} s")
    print("written:     " + ", ".join(paths))
    return 0


def _cmd_wifi(args: argparse.Namespace) -> int:
    from urbangng.domains import check_access_point_parameters, site_access_points
    from urbangng.export import write_layers
    from urbangng.loaders import load_buildings

    _preflight(args, ["wifi_aps", "wifi_coverage"], lambda: check_access_point_parameters(
        radius_m=args.radius, n_aps=args.aps, target_coverage=args.coverage, weight=_none(args.weight),
        capacity=args.capacity, random_state=args.seed, progress=args.progress, **_gng_params(args)))
    start = time.perf_counter()
    layer = load_buildings(args.input, layer=args.layer, **_crs(args))
    wifi = site_access_points(layer, radius_m=args.radius, n_aps=args.aps, target_coverage=args.coverage,
                              weight=_none(args.weight), capacity=args.capacity, study_area=_study_area(args),
                              random_state=args.seed, progress=args.progress, **_gng_params(args))
    paths = write_layers(wifi.to_gdfs(), args.output, driver=args.format, overwrite=args.overwrite)
    r = wifi.metrics
    how = "asked" if args.aps else f"fewest found for {100 * args.coverage:.0f}% ({len(wifi.search)} runs)"
    print(f"access pts:  {r['n_aps']} of {r['radius_m']:.0f} m ({how}), {r['aps_per_km2']:.1f} per km²")
    dw = f", dwellings {100 * r['dwellings_covered']:.1f}%" if "dwellings_covered" in r and r["weight"] != \
        "dwellings" else ""
    print(f"covered:     {r['weight']} {100 * r['weight_covered']:.1f}%, buildings "
          f"{100 * r['buildings_covered']:.1f}%{dw}")
    print(f"load:        mean {r['mean_load']:.1f}, max {r['max_load']:.1f} per access point")
    if r["uncovered_buildings"]:
        print(f"uncovered:   {r['uncovered_buildings']} buildings, {r['uncovered_mean_m']:.0f} m from an access "
              f"point on average (at most {r['uncovered_max_m']:.0f} m)")
    print(f"time:        {time.perf_counter() - start:.2f} s")
    print("written:     " + ", ".join(paths))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from urbangng.casestudy import load_case, run_case

    start = time.perf_counter()
    case = load_case(args.case)  # keys and types checked before any work
    run = run_case(case, overwrite=args.overwrite, progress=not args.quiet)
    print(f"study:       {case.name}: {len(case.analyses)} analyses on {len(case.inputs)} inputs")
    _print_case_run(run, time.perf_counter() - start)
    return 0


def _print_case_run(run, seconds: float) -> None:
    """Each analysis and its layers, the time, the files written."""
    for prefix, result in run.results:
        print(f"  {prefix:18s} {', '.join(result.to_gdfs())}")
    print(f"time:        {seconds:.2f} s")
    print("written:     " + ", ".join(run.paths))


def _cmd_mesh(args: argparse.Namespace) -> int:
    from urbangng.export import write_layers

    _preflight(args, ["vertices", "edges", "triangles"], lambda: _check_mesh_options(args))
    start = time.perf_counter()
    mesh = _build_mesh(args)
    paths = write_layers(mesh.to_gdfs(), args.output, driver=args.format, overwrite=args.overwrite)
    weighted = ", weighted" if mesh.weights is not None else ""
    print(f"mesh:     {mesh.n_vertices:,} vertices, {mesh.n_triangles:,} triangles{weighted} "
          f"({mesh.crs.to_string()}), {mesh.area / 1e6:.3f} km²")
    print(f"time:     {time.perf_counter() - start:.2f} s")
    print("written:  " + ", ".join(paths))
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
    run = run_case(case, overwrite=args.overwrite, progress=not args.quiet)
    print("demo: the Helsinki case study (case_studies/helsinki.toml) on the bundled OpenStreetMap extract")
    _print_case_run(run, time.perf_counter() - start)
    print("open the .gpkg in QGIS (styled layers), or the .html report in a browser")
    return 0


def _cmd_datasets(args: argparse.Namespace) -> int:
    from urbangng import datasets

    for name in datasets.names():
        print(f"{name}\n  {datasets.describe(name)}\n  {datasets.get_path(name)}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("urbangng: %(message)s"))
    logger = logging.getLogger("urbangng")
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING if args.quiet else logging.INFO)
    commands = {"simplify": _cmd_simplify, "mesh": _cmd_mesh, "evaluate": _cmd_evaluate, "density": _cmd_density,
                "hotspots": _cmd_hotspots, "bikepaths": _cmd_bikepaths, "wifi": _cmd_wifi, "run": _cmd_run, "demo": _cmd_demo,
                "datasets": _cmd_datasets}
    from urbangng._errors import UrbanGNGWarning
    from urbangng.safefiles import Terminated, signals_as_exceptions

    try:
        with signals_as_exceptions(), warnings.catch_warnings():  # SIGTERM, SIGHUP: clean up like Ctrl-C does
            # urbangng's warnings are logged too, and the log shows them as one line each, even with -q.
            warnings.simplefilter("ignore", UrbanGNGWarning)
            return commands[args.command](args)
    except UrbanGNGError as exc:
        sys.stderr.write(f"urbangng: error: {exc}\n")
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
    finally:
        logger.removeHandler(handler)  # main() may run again in one process


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
