"""urbangng: simplify a city's layers into a handful of meaningful nodes with GNG2D.

The pipeline, one stage per module::

    load_buildings / load_parcels / read_layer + to_metric -> a projected GeoDataFrame
    mesh_from / TriangleMesh    -> Delaunay mesh of its points, weighted and clipped
    GNG2D                       -> trained nodes
    reconstruct                 -> simplified mesh over the nodes
    simplify                    -> GNG2D + reconstruct in one call, a Simplification
    evaluate                    -> quality measures (urbangng.metrics)
    write_layers                -> GeoPackage / GeoJSON layers
"""

import logging

from urbangng import datasets, metrics
from urbangng._errors import (
    CRSError,
    DataError,
    InputFileError,
    OutputBusyError,
    OutputExistsError,
    ParameterError,
    UrbanGNGError,
    UrbanGNGWarning,
)
from urbangng.export import write_layers
from urbangng.gng import GNG2D
from urbangng.layers import check_mesh_parameters, mesh_from
from urbangng.loaders import RoadNetwork, load_buildings, load_parcels, load_roads, read_layer
from urbangng.mesh import TriangleMesh
from urbangng.metrics import evaluate, evaluate_meshes
from urbangng.projection import to_metric
from urbangng.reconstruct import Reconstruction, reconstruct
from urbangng.simplify import Simplification, check_simplify_parameters, simplify

__version__ = "0.1.0"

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
    "RoadNetwork",
    "to_metric",
    "write_layers",
    "datasets",
    "UrbanGNGError",
    "UrbanGNGWarning",
    "ParameterError",
    "DataError",
    "CRSError",
    "InputFileError",
    "OutputBusyError",
    "OutputExistsError",
    "__version__",
]
