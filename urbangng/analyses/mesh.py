"""The mesh of a layer: its entry, its summary line and its findings."""

from __future__ import annotations

from typing import Any

from urbangng.analyses.model import Analysis, AnalysisRun, Library
from urbangng.analyses.parameters import AS_IS, MESH_KINDS, MESH_OVERRIDES
from urbangng.analyses.wording import Figure, Findings, crs_text
from urbangng.output.labels import format_value


# ---------------------------------------------------------------- the uses
def mesh_findings(run: AnalysisRun, suffix: str = "") -> Findings:
    """A mesh's size and the ground it covers."""
    mesh = run.result
    area = format_value(mesh.area, "m2")
    return Findings(
        "The triangle mesh",
        f"The {run.kind} were triangulated into a mesh of {mesh.n_vertices:,} vertices and {mesh.n_triangles:,} "
        f"triangles covering {area}.",
        (Figure("Mesh vertices", f"{mesh.n_vertices:,}", "the points of the mesh"),
         Figure("Triangles", f"{mesh.n_triangles:,}", "the triangles between them"),
         Figure("Area covered", area, "the ground the mesh covers")),
        f"Open the layer triangles{suffix} over the input in QGIS: the mesh is what every analysis starts from.",
        f"The {run.kind} (light grey) under their triangle mesh (grey lines).")


def mesh_lines(run: AnalysisRun) -> list[str]:
    """A mesh's size, weighting, CRS and area."""
    mesh = run.result
    weighted = ", weighted" if mesh.weights is not None else ""
    return [f"mesh:        {mesh.n_vertices:,} vertices, {mesh.n_triangles:,} triangles{weighted} "
            f"({crs_text(mesh)}), {mesh.area / 1e6:.3f} km²"]


def _run_mesh(run: AnalysisRun, data: Any, call: dict[str, Any], **_: Any) -> Any:
    from urbangng.mesh.layers import mesh_from

    return mesh_from(data, **call)


def _library() -> Library:
    from urbangng.mesh.layers import check_mesh_parameters, mesh_from

    return Library((mesh_from,), (check_mesh_parameters,))


ENTRY = Analysis(
    "mesh", "write the triangle mesh of a layer (vertices, edges, triangles)",
    library=_library, kinds=MESH_KINDS, count=None,
    layers=lambda p: ["vertices", "edges", "triangles"], summary=mesh_lines, findings=mesh_findings,
    kind_defaults=AS_IS, overrides=MESH_OVERRIDES,
    gng=False, runner=_run_mesh, stages_at_info=True, context=True, key_metrics=("n_vertices", "n_triangles"))
