"""urbangng: simplify a city's layers into a handful of meaningful nodes with GNG2D.

The pipeline, one folder or module per stage, in the order the data flows
(docs/architecture.md draws it)::

    loaders/         load_buildings / load_parcels / load_roads / read_layer + to_metric -> a projected GeoDataFrame
    mesh/            mesh_from / TriangleMesh -> Delaunay mesh of its points, weighted and clipped
    gng/             GNG2D -> trained nodes (and tiled training for regions)
    reconstruction   reconstruct -> simplified mesh over the nodes
    simplification   simplify -> GNG2D + reconstruct in one call, a Simplification
    metrics          evaluate -> quality measures
    domains/         the planning uses: density, hot points, bike networks, Wi-Fi
    output/          write_layers -> GeoPackage / GeoJSON layers with QGIS styles; maps
    analyses/        the registry of planning uses that every face reads
    faces/           the command line, case files, reports and batches

Every public name is imported from its module on first use (PEP 562), so
``import urbangng`` (and ``urbangng --help``) loads none of NumPy, SciPy or
geopandas.
"""

import logging
from typing import TYPE_CHECKING

from urbangng._lazy import lazy_names, moved_modules

if TYPE_CHECKING:
    from urbangng import datasets, metrics
    from urbangng._errors import (
        AnalysisFailedError,
        ClusterError,
        CRSError,
        DataError,
        InputFileError,
        MissingExtraError,
        NotFittedError,
        OutputBusyError,
        OutputExistsError,
        ParameterError,
        UrbanGNGError,
        UrbanGNGWarning,
    )
    from urbangng.gng import GNG2D
    from urbangng.loaders import RoadNetwork, load_barriers, load_buildings, load_parcels, load_roads, read_layer
    from urbangng.loaders.conversion import convert_region
    from urbangng.loaders.projection import to_metric
    from urbangng.loaders.region import RegionInfo, read_region, region_info
    from urbangng.mesh.layers import check_mesh_parameters, mesh_from
    from urbangng.mesh.triangles import TriangleMesh
    from urbangng.metrics import evaluate, evaluate_meshes
    from urbangng.output.export import write_layers
    from urbangng.reconstruction import Reconstruction, reconstruct
    from urbangng.regions import RegionSimplification, simplify_region
    from urbangng.simplification import Simplification, check_simplify_parameters, simplify


# A library is silent unless its user configures logging.
logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "GNG2D",
    "TriangleMesh",
    "mesh_from",
    "Reconstruction",
    "Simplification",
    "reconstruct",
    "simplify",
    "check_simplify_parameters",
    "check_mesh_parameters",
    "evaluate",
    "evaluate_meshes",
    "metrics",
    "read_layer",
    "load_buildings",
    "load_parcels",
    "load_roads",
    "load_barriers",
    "RoadNetwork",
    "to_metric",
    "convert_region",
    "read_region",
    "region_info",
    "RegionInfo",
    "simplify_region",
    "RegionSimplification",
    "write_layers",
    "datasets",
    "UrbanGNGError",
    "UrbanGNGWarning",
    "ParameterError",
    "DataError",
    "CRSError",
    "ClusterError",
    "AnalysisFailedError",
    "InputFileError",
    "MissingExtraError",
    "NotFittedError",
    "OutputBusyError",
    "OutputExistsError",
    "__version__",
]

#: Public name -> the module it lives in (a submodule itself when the name is the module's).
_LAZY = {
    "GNG2D": "urbangng.gng",
    "TriangleMesh": "urbangng.mesh.triangles",
    "mesh_from": "urbangng.mesh.layers",
    "check_mesh_parameters": "urbangng.mesh.layers",
    "Reconstruction": "urbangng.reconstruction",
    "reconstruct": "urbangng.reconstruction",
    "Simplification": "urbangng.simplification",
    "simplify": "urbangng.simplification",
    "check_simplify_parameters": "urbangng.simplification",
    "evaluate": "urbangng.metrics",
    "evaluate_meshes": "urbangng.metrics",
    "metrics": "urbangng.metrics",
    "datasets": "urbangng.datasets",
    "read_layer": "urbangng.loaders",
    "load_buildings": "urbangng.loaders",
    "load_parcels": "urbangng.loaders",
    "load_roads": "urbangng.loaders",
    "load_barriers": "urbangng.loaders",
    "RoadNetwork": "urbangng.loaders",
    "to_metric": "urbangng.loaders.projection",
    "convert_region": "urbangng.loaders.conversion",
    "read_region": "urbangng.loaders.region",
    "region_info": "urbangng.loaders.region",
    "RegionInfo": "urbangng.loaders.region",
    "simplify_region": "urbangng.regions",
    "RegionSimplification": "urbangng.regions",
    "write_layers": "urbangng.output.export",
    "UrbanGNGError": "urbangng._errors",
    "UrbanGNGWarning": "urbangng._errors",
    "ParameterError": "urbangng._errors",
    "DataError": "urbangng._errors",
    "CRSError": "urbangng._errors",
    "ClusterError": "urbangng._errors",
    "AnalysisFailedError": "urbangng._errors",
    "InputFileError": "urbangng._errors",
    "MissingExtraError": "urbangng._errors",
    "NotFittedError": "urbangng._errors",
    "OutputBusyError": "urbangng._errors",
    "OutputExistsError": "urbangng._errors",
    # Read from the installed metadata on first use (importlib.metadata costs a fifth of `urbangng --help`).
    "__version__": "urbangng._support.metadata",
}

#: Where the summary lines and findings went: the shared words, and each planning use's own module.
_WORDS = ("urbangng.analyses.wording", *(f"urbangng.analyses.{use}" for use in (
    "mesh", "simplification", "density", "acupuncture", "bikepaths", "wifi")))

#: The modules that moved into the package's folders, old path -> new path (or the new paths its names went
#: to); each old path still imports, with a DeprecationWarning, for one release.
_MOVED = {
    "urbangng.resources": "urbangng._support.resources",
    "urbangng.cluster": "urbangng._support.cluster",
    "urbangng.safefiles": "urbangng._support.safefiles",
    "urbangng.projection": "urbangng.loaders.projection",
    "urbangng.layers": "urbangng.mesh.layers",
    "urbangng.barriers": "urbangng.mesh.barriers",
    "urbangng.loaders.meshes": "urbangng.mesh.stored",
    "urbangng.tiling": "urbangng.gng.tiling",
    "urbangng.export": "urbangng.output.export",
    "urbangng.geopackage": "urbangng.output.geopackage",
    "urbangng.styles": "urbangng.output.styles",
    "urbangng.plot": "urbangng.output.plot",
    "urbangng.palette": "urbangng.output.palette",
    "urbangng.labels": "urbangng.output.labels",
    # Their names went to the shared words and to each use's module.
    "urbangng.summaries": _WORDS,
    "urbangng.findings": _WORDS,
    "urbangng.cli": "urbangng.faces.cli",
    "urbangng.casefile": "urbangng.faces.casefile",
    "urbangng.casestudy": "urbangng.faces.casestudy",
    "urbangng.report": "urbangng.faces.report",
    "urbangng.batch": "urbangng.faces.batch",
}

moved_modules(_MOVED)

__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())
