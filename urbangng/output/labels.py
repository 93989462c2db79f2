"""What every field and every measure urbangng writes is called for a planner: a label, a unit, a meaning.

One vocabulary for every face that shows a figure to a person. The QGIS
styles give each field its label as an alias ("Dwellings per ha" for
``dwellings_per_ha``, "Area (m²)" for ``area_m2``; :mod:`urbangng.output.styles`);
the case-study report shows each measure of a run (``load_cv``,
``share_within_400m``) by its label, rounded for its unit, with what it means
(:data:`MEASURES`, :func:`format_measure`).

The tables here hold the pipeline's own words (nodes, meshes, weights, a
simplification's quality). A planning use brings the words of its own fields,
measures and layers, beside the code that makes them, and adds them with
:func:`add_vocabulary` when its module is imported (its fields from its domain
module, its measures and layers from its analysis module): adding a use
touches no table here.

Examples
--------
>>> from urbangng.output.labels import format_measure, format_value, weight_unit
>>> format_value(0.8691946, "share")
'86.9%'
>>> format_measure("study_area_m2", 1356571.07)
'1.36 km²'
>>> format_measure("total_weight", 1397534.9, weight="floor_area_m2")
'1.40 million m² of floor area'
>>> weight_unit("dwellings")
'dwellings'
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["FIELDS", "LAYERS", "MEASURES", "WEIGHT_UNITS", "Measure", "add_vocabulary", "field_label",
           "format_measure", "format_number", "format_value", "layer_description", "measure", "weight_noun",
           "weight_unit"]


#: Field name -> its label (with its unit): the pipeline's own, and each planning use's (:func:`add_vocabulary`).
FIELDS: dict[str, str] = {
    # Nodes, meshes
    "node_id": "Node",
    "vertex_id": "Vertex",
    "n_vertices": "Mesh vertices",
    "local_counter": "Wins, last epoch",
    "u": "From vertex",
    "v": "To vertex",
    "a": "Vertex A",
    "b": "Vertex B",
    "c": "Vertex C",
    "inverted": "Folded",
    "length_m": "Length (m)",
    "area_m2": "Area (m²)",
    # Weights and what a node serves
    "weight": "Weight",
    "rank": "Rank",
    "share": "Share of the weight (0-1)",
    "buildings": "Buildings",
    "dwellings": "Dwellings",
    "features": "Features",
    "footprint_m2": "Built footprint (m²)",
    "floor_area_m2": "Floor area (m²)",
}


def field_label(name: str) -> str:
    """The label of field ``name``: its entry's, or the name made readable (``max_load`` -> ``Max load``)."""
    return FIELDS.get(name) or name.replace("_", " ").capitalize()


@dataclass(frozen=True)
class Measure:
    """How a measure is shown: its label, its unit (how it is rounded) and a one-line meaning.

    ``unit`` is one of ``"count"``, ``"share"`` (0-1, shown in %), ``"m"``,
    ``"m2"`` (shown in m², ha or km² by size), ``"km"``, ``"km2"``,
    ``"per_km2"``, ``"ratio"`` (two decimals; ``"ratio4"``: four), ``"p"`` (a probability),
    ``"weight"`` (in the run's weight: dwellings, m² of floor area),
    ``"yes/no"`` or ``"text"``.
    """

    label: str
    unit: str
    meaning: str


_LOAD_CV = "the spread of the weight the nodes serve, relative to its mean (0: every node serves the same)"
_GINI = "inequality of the weight served, from 0 (all alike) to 1 (one serves everything)"

#: Measure name -> how the report shows it: the pipeline's own, and each planning use's (:func:`add_vocabulary`).
MEASURES: dict[str, Measure] = {
    # What ran on what
    "n_nodes": Measure("Nodes", "count", "the points GNG2D placed"),
    "n_buildings": Measure("Buildings", "count", "the buildings of the input that were used"),
    "n_features": Measure("Features", "count", "the features of the input that were used"),
    "n_vertices": Measure("Mesh vertices", "count", "the points of the input's triangle mesh"),
    "n_triangles": Measure("Triangles", "count", "the triangles of the simplified mesh"),
    "total_weight": Measure("Total weight", "weight", "everything the nodes share between them"),
    "study_area_m2": Measure("Study area", "m2", "the area the analysis covers"),
    "weight": Measure("Weight", "text", "the column the nodes follow"),
    "dwellings_counted": Measure("Dwellings counted in the data", "count",
                                 "buildings whose dwellings the data counts (its own figure, 0 included)"),
    "dwellings_estimated": Measure("Dwellings estimated", "count",
                                   "buildings without a count in the data, whose dwellings were estimated by their "
                                   "use and floor area"),
    "storeys_known": Measure("Storeys known", "count",
                             "buildings whose storeys come from the data (a column, a height, their parts) or were "
                             "given for all"),
    # How evenly the weight is shared (urbangng.domains._balance)
    "load_cv": Measure("Load spread (CV)", "ratio", _LOAD_CV),
    "load_gini": Measure("Load inequality (Gini)", "ratio", _GINI),
    # A simplification's quality (urbangng.metrics.evaluate)
    "quantization_mse_m2": Measure("Mean squared error", "m2", "the squared distance from each mesh vertex to its "
                                   "node, averaged"),
    "quantization_rms_m": Measure("Typical error", "m", "how far a mesh vertex lies from its node (RMS)"),
    "quantization_rms_weighted_m": Measure("Typical error, weighted", "m", "the same, each vertex counted by its "
                                           "weight"),
    "area_original_m2": Measure("Area of the input", "m2", "the area the input's mesh covers"),
    "area_simplified_m2": Measure("Area simplified", "m2", "the area the simplified mesh covers"),
    "area_iou": Measure("Area overlap (IoU)", "ratio4", "shared area over the union of both (1: the same ground)"),
    "area_bridged_m2": Measure("Area bridged", "m2", "ground the simplified mesh covers outside the input (a bay "
                               "or hole bridged)"),
    "area_missed_m2": Measure("Area missed", "m2", "ground of the input the simplified mesh leaves out"),
    "hausdorff_m": Measure("Largest outline error", "m", "the farthest the simplified outline strays from the "
                           "input's (Hausdorff distance)"),
    "components_original": Measure("Pieces of the input", "count", "separate pieces of ground the input covers"),
    "holes_original": Measure("Holes of the input", "count", "holes in the ground the input covers"),
    "components_simplified": Measure("Pieces simplified", "count", "separate pieces the simplified mesh covers"),
    "holes_simplified": Measure("Holes simplified", "count", "holes in the simplified mesh"),
    "density_spearman": Measure("Density kept (Spearman)", "ratio", "how well the nodes follow where the input is "
                                "dense (1: the same order of dense and sparse places)"),
    "density_exponent": Measure("Density exponent", "ratio", "how node density grows with the input's (0.5: the "
                                "spacing of least error)"),
    "density_cells": Measure("Density cells", "count", "the cells the density check compares"),
    "n_degenerate": Measure("Degenerate triangles", "count", "triangles with no area"),
    "overlap_fraction": Measure("Overlap", "share", "of the covered area is covered twice by folded triangles"),
    "n_inverted": Measure("Folded triangles", "count", "triangles the reconstruction turned over"),
    "n_isolated": Measure("Isolated nodes", "count", "nodes in no triangle"),
    "not_measured": Measure("Quality", "text", "why the quality was not measured"),
}

#: A weight column -> the unit of an amount of it ("dwellings", "m² of floor area").
WEIGHT_UNITS: dict[str, str] = {
    "dwellings": "dwellings", "floor_area_m2": "m² of floor area", "footprint_m2": "m² of footprint",
    "area_m2": "m² of area", "buildings": "buildings", "parcels": "parcels", "features": "features",
}


def weight_unit(weight: str | None, *, footprint: bool = False) -> str:
    """The unit of an amount of ``weight``: ``"m² of floor area"``; a column of the user's is its own unit.

    Features, when there is no weight column. With ``footprint`` (no
    building's storeys are known), a floor area is what it then is: ``"m² of
    footprint area"``.

    Examples
    --------
    >>> weight_unit("floor_area_m2"), weight_unit("floor_area_m2", footprint=True), weight_unit("NB_LOGTS")
    ('m² of floor area', 'm² of footprint area', 'NB_LOGTS')
    """
    if weight in (None, "", "none"):
        return "features"
    if footprint and weight == "floor_area_m2":
        return "m² of footprint area"
    return WEIGHT_UNITS.get(weight) or str(weight)


def weight_noun(weight: str | None, none: str = "features", *, footprint: bool = False) -> str:
    """What an amount of ``weight`` is of, as a noun: ``"floor area"``, ``"dwellings"``; ``none`` when unweighted.

    A column of the user's is named as it is (``"NB_LOGTS"``); with
    ``footprint``, a floor area is a ``"footprint area"``.
    """
    if weight in (None, "", "none"):
        return none
    if weight in WEIGHT_UNITS:
        return weight_unit(weight, footprint=footprint).removeprefix("m² of ")
    return str(weight)


def measure(name: str) -> Measure:
    """The measure ``name`` is, or one made from its name (shown as it is) when it is not in :data:`MEASURES`."""
    return MEASURES.get(name) or Measure(field_label(name), "text", "")


def format_number(x: float) -> str:
    """``x`` rounded for a reader: three significant figures, thousands separated, millions spelt out."""
    if not math.isfinite(x):
        return "not available"
    size = abs(x)
    if round(size / 1e6, 2) >= 1:
        return f"{x / 1e6:,.2f} million"
    if size >= 100 or x == round(x):
        return f"{x:,.0f}"
    if size < 1e-3:  # not zero, but nothing a reader can use
        return "<0.001" if x > 0 else ">-0.001"
    return f"{x:.3g}" if size >= 1 else f"{x:.2g}"


def _share_text(x: float) -> str:
    pct = 100 * x
    if pct == round(pct):
        return f"{pct:.0f}%"
    if abs(pct) < 0.01:  # not zero, but less than the rounding shows
        return "<0.01%" if pct > 0 else ">-0.01%"
    if abs(pct) < 1:  # a small share keeps two significant figures: 0.05%, not 0.1%
        return f"{pct:.2g}%"
    text = f"{pct:.1f}%"
    return ">99.9%" if text == "100.0%" and pct < 100 else text  # short of all is never shown as all


def _area_text(x: float) -> str:
    if round(abs(x) / 1e6, 2) >= 1:
        return f"{x / 1e6:,.2f} km²"
    if 0 < abs(x) < 0.5:  # not zero, but less than the rounding shows
        return "<1 m²"
    return f"{x / 1e4:,.1f} ha" if round(abs(x) / 1e4, 1) >= 1 else f"{x:,.0f} m²"


#: How a finite number in each unit is written.
_NUMBER_TEXT: dict[str, Callable[[float], str]] = {
    "count": lambda x: f"{x:,.0f}",
    "share": _share_text,
    "m": lambda x: f"{x:,.0f} m" if round(abs(x), 1) >= 10 else f"{x:.1f} m",
    "m2": _area_text,
    "km": lambda x: f"{x:,.1f} km" if round(abs(x), 1) >= 1 else f"{1000 * x:,.0f} m",  # 40 m, not 0.0 km
    "km2": lambda x: f"{x:,.2f} km²",
    "per_km2": lambda x: f"{x:,.1f} per km²",
    "ratio": lambda x: f"{round(x, 2) + 0.0:.2f}",  # + 0.0: no "-0.00"
    "ratio4": lambda x: f"{round(x, 4) + 0.0:.4f}",
    "p": lambda x: f"{x:.2g}",
}


def format_value(value: Any, unit: str, *, weight: str | None = None, footprint: bool = False) -> str:
    """``value`` in ``unit`` (see :class:`Measure`), rounded for a reader, with its unit.

    ``weight`` names the unit of a ``"weight"`` amount; ``footprint`` as in :func:`weight_unit`.
    """
    if value is None:
        return "not measured"
    if unit == "yes/no" or isinstance(value, bool):
        return "yes" if value else "no"
    if unit == "text" or isinstance(value, str):
        return str(value)
    x = float(value)
    if not math.isfinite(x):
        return "not available"
    if unit == "weight":
        return f"{format_number(x)} {weight_unit(weight, footprint=footprint)}"
    if unit not in _NUMBER_TEXT:
        raise ValueError(f"unknown unit {unit!r}")
    return _NUMBER_TEXT[unit](x)


def format_measure(name: str, value: Any, *, weight: str | None = None, footprint: bool = False) -> str:
    """Measure ``name``'s ``value`` as the report shows it: rounded for its unit, with the unit."""
    return format_value(value, measure(name).unit, weight=weight, footprint=footprint)


#: Layer name -> what it shows (a case study adds ``_2``, ... to repeats): the pipeline's own, and each
#: planning use's (:func:`add_vocabulary`).
LAYERS: dict[str, str] = {
    "vertices": "the vertices of the triangle mesh",
    "edges": "the edges of the mesh, with their lengths",
    "triangles": "the triangles of the mesh, with their areas",
    "nodes": "GNG2D's nodes, each with the mesh vertices it stands for",
    "outline_vertices": "the vertices of the simplified outline that the triangles follow",
    "mesh_vertices": "the input mesh's vertices, to evaluate the simplification again",
    "mesh_triangles": "the input mesh's triangles, to evaluate the simplification again",
}


def layer_description(name: str) -> str:
    """What layer ``name`` shows (a case study's repeat ``density_nodes_2`` as ``density_nodes``)."""
    import re

    return LAYERS.get(name) or LAYERS.get(re.sub(r"_\d+$", "", name), "")


def add_vocabulary(*, fields: Mapping[str, str] | None = None, measures: Mapping[str, Measure] | None = None,
                   layers: Mapping[str, str] | None = None) -> None:
    """Add a planning use's words: its fields' labels, its measures, its layers' descriptions.

    A name already known with other words is refused (two uses would show one
    field, measure or layer two ways); the same words again are accepted, so
    that importing a use's module twice (``importlib.reload``) changes nothing.

    Raises
    ------
    ValueError
        If a name is already known with other words.
    """
    for table, added in ((FIELDS, fields), (MEASURES, measures), (LAYERS, layers)):
        clash = sorted(k for k, v in (added or {}).items() if k in table and table[k] != v)
        if clash:
            raise ValueError(f"{', '.join(map(repr, clash))} already have other words: give the new ones other "
                             "names, or use the words that are there")
    for table, added in ((FIELDS, fields), (MEASURES, measures), (LAYERS, layers)):
        table.update(added or {})
