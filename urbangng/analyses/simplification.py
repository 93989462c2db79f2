"""A layer's mesh simplified with GNG2D: its entry, summary lines and findings."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from urbangng.analyses.model import Analysis, AnalysisRun, Library
from urbangng.analyses.parameters import AS_IS, MESH_KINDS, MESH_OVERRIDES, TILES, Parameter
from urbangng.analyses.wording import Figure, Findings, crs_text, figure_of, quality_lines, training_line
from urbangng.output.labels import format_measure, format_value

#: The planning output's Lloyd polish: `urbangng simplify` and a case file's simplify polish the nodes of
#: the constrained reconstruction, their default (simplify() in Python keeps the paper's nodes, which the
#: planning uses build on; --reconstruction paper or planar keeps them too).
SIMPLIFY_LLOYD_ITER = 5


WITH_MESH = Parameter("with_mesh", bool, False, "also write the input mesh (layers mesh_vertices, mesh_triangles), "
                       "so that `urbangng evaluate OUTPUT` can compare the two later", group="run")


EVALUATE = Parameter("evaluate", bool, True, "measure the quality in the summary (about a second per 100,000 "
                      "vertices)", group="run")


#: The planning output's reconstruction and polish (simplify() in Python keeps the paper's defaults).
SIMPLIFY_OVERRIDES = {
    "reconstruction": {"choices": ("paper", "planar", "constrained"), "default": "constrained",
                       "help": "constrained: the nodes kept, meshed inside the simplified outline; "
                               "paper: the paper's (it folds); planar: boundary nodes on the outline"},
    "lloyd_iter": {"help": f"exact Lloyd (k-means) iterations after training (default here: {SIMPLIFY_LLOYD_ITER} "
                           "with the constrained reconstruction, else 0: the paper's nodes)"},
}


# ----------------------------------------------------------------- the entries
def _split(call: dict[str, Any], function: Callable) -> dict[str, Any]:
    """Take out of ``call`` the parameters ``function`` names."""
    names = inspect.signature(function).parameters
    return {k: call.pop(k) for k in list(call) if k in names}


def simplify_findings(run: AnalysisRun, suffix: str = "") -> Findings:
    """How few nodes stand for the mesh, and how faithfully the simplified mesh keeps its ground and outline."""
    result = run.result
    n, v = len(result.nodes), result.original.n_vertices
    caption = (f"The {run.kind} (light grey) and their mesh (grey lines) under the simplified mesh (blue) and "
               "GNG2D's nodes (vermilion).")
    head = (f"{n:,} nodes stand for the {v:,} vertices of the {run.kind}' mesh ({v / n:.1f} times fewer), joined "
            f"into {result.simplified.n_triangles:,} triangles.")
    figures = [Figure("Mesh vertices to nodes", f"{v:,} to {n:,}", "how much GNG2D simplified the input",
                      f"{v / n:.1f} times fewer")]
    look = f"Open the layer triangles{suffix} over the input in QGIS"
    quality = run.quality() if run.params.get("evaluate", True) else {"not_measured": "evaluate off"}
    if "not_measured" in quality:
        return Findings("The simplified mesh", head + f" Its quality was not measured ({quality['not_measured']}).",
                        tuple(figures), look + ".", caption)
    q = quality
    head += (f" The simplified mesh covers {format_value(q['area_iou'], 'share')} of the same ground (area overlap, "
             f"IoU {format_measure('area_iou', q['area_iou'])}), its outline strays at most "
             f"{format_measure('hausdorff_m', q['hausdorff_m'])} from the input's, and a vertex lies typically "
             f"{format_measure('quantization_rms_m', q['quantization_rms_m'])} from its node.")
    same_topology = ((q["components_simplified"], q["holes_simplified"])
                     == (q["components_original"], q["holes_original"]))
    figures += [figure_of(q, "quantization_rms_m"), figure_of(q, "area_iou"), figure_of(q, "hausdorff_m"),
                *(figure_of(q, key, f"{format_value(q[key] / q['area_original_m2'], 'share')} of the input's area"
                          if q["area_original_m2"] > 0 else "") for key in ("area_bridged_m2", "area_missed_m2")),
                Figure("Pieces and holes", f"{q['components_simplified']} and {q['holes_simplified']}",
                       "separate pieces of ground and holes in it",
                       "as in the input" if same_topology else
                       f"the input has {q['components_original']} and {q['holes_original']}"),
                figure_of(q, "density_spearman"),
                Figure("Folded or degenerate triangles",
                       f"{(q['n_inverted'] or 0) + q['n_degenerate']:,}", "triangles turned over or with no area")]
    look += (f": where the two differ, the simplification bridged "
             f"{format_measure('area_bridged_m2', q['area_bridged_m2'])} and left out "
             f"{format_measure('area_missed_m2', q['area_missed_m2'])}.")
    return Findings("The simplified mesh", head, tuple(figures), look, caption)


def simplify_lines(run: AnalysisRun) -> list[str]:
    """The input mesh, the simplified one, the training and (unless ``evaluate=False``) the quality."""
    result = run.result
    mesh, simple = result.original, result.simplified
    isolated = "joined" if result.reconstruction == "paper" else "left in no triangle"
    lines = [
        f"input mesh:  {mesh.n_vertices:,} vertices, {mesh.n_triangles:,} triangles ({crs_text(mesh)})",
        f"simplified:  {len(result.nodes):,} nodes, {simple.n_triangles:,} triangles, "
        f"{result.reconstruction} reconstruction ({result.n_isolated} isolated nodes {isolated}"
        + (f"; {len(result.outline_vertices):,} outline vertices" if result.reconstruction == "constrained" else "")
        + ")",
        training_line(result.model),
    ]
    if not run.params.get("evaluate", True):
        return lines + ["quality:     not measured (evaluate off: --no-evaluate)"]
    return lines + quality_lines(run.quality())


def _run_simplify(run: AnalysisRun, data: Any, call: dict[str, Any], *, random_state: Any, progress: bool) -> Any:
    from urbangng.mesh.layers import mesh_from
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


def _library() -> Library:
    from urbangng.mesh.layers import check_mesh_parameters, mesh_from
    from urbangng.simplification import check_simplify_parameters, simplify

    return Library((mesh_from, simplify), (check_mesh_parameters, check_simplify_parameters))


ENTRY = Analysis(
    "simplify", "simplify the mesh of a layer with GNG2D",
    library=_library, kinds=MESH_KINDS, count="n_nodes", extra=(WITH_MESH, EVALUATE),
    layers=lambda p: ["nodes", "edges", "triangles"]
    + (["outline_vertices"] if p.get("reconstruction") == "constrained" else [])
    + (["mesh_vertices", "mesh_triangles"] if p.get("with_mesh") else []),
    summary=simplify_lines, findings=simplify_findings,
    kind_defaults=AS_IS, overrides={**MESH_OVERRIDES, "n_nodes": {"aliases": ("nodes",)}, **SIMPLIFY_OVERRIDES,
                                    **TILES},
    runner=_run_simplify, stages_at_info=True, gdfs=_simplify_gdfs, context=True,
    key_metrics=("quantization_rms_m", "area_iou", "hausdorff_m"))
