"""What every field and every measure urbangng writes is called for a planner: a label, a unit, a meaning.

One vocabulary for every face that shows a figure to a person. The QGIS
styles give each field its label as an alias ("Dwellings per ha" for
``dwellings_per_ha``, "Area (m²)" for ``area_m2``; :mod:`urbangng.output.styles`);
the case-study report shows each measure of a run (``load_cv``,
``share_within_400m``) by its label, rounded for its unit, with what it means
(:data:`MEASURES`, :func:`format_measure`).

Examples
--------
>>> from urbangng.output.labels import format_measure, weight_unit
>>> format_measure("share_within_400m", 0.8691946)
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
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["FIELDS", "LAYERS", "MEASURES", "WEIGHT_UNITS", "Measure", "field_label", "format_measure", "format_number",
           "format_value", "layer_description", "measure", "weight_noun", "weight_unit"]


#: Field name -> its label (with its unit), for every field of every layer urbangng writes.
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
    # Density catchments
    "footprint_m2": "Built footprint (m²)",
    "floor_area_m2": "Floor area (m²)",
    "far": "Floor area ratio",
    "coverage": "Site coverage (0-1)",
    "dwellings_per_ha": "Dwellings per ha",
    # Hot points
    "point_id": "Hot point",
    "score": "Score (1 = an even share)",
    "intensity_per_ha": "Weight per ha",
    "gi_z": "Gi* z-score",
    "gi_p": "Gi* p-value",
    "gi_hot": "Gi* hot spot",
    "cell_id": "Cell",
    # Bike networks
    "osmid": "OSM node",
    "degree": "Links",
    "snap_m": "Distance to the street (m)",
    "main_component": "In the main network",
    "from": "From node",
    "to": "To node",
    "straight_m": "Straight line (m)",
    "detour": "Detour factor",
    "bike_cost": "Route cost",
    "link": "Link",
    # Wi-Fi
    "ap_id": "Access point",
    "load": "Load served",
    "over_capacity": "Over capacity",
    "radius_m": "Radius (m)",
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

#: Measure name -> how the report shows it, for every measure of every planning use.
MEASURES: dict[str, Measure] = {
    # What ran on what
    "n_nodes": Measure("Nodes", "count", "the points GNG2D placed"),
    "n_buildings": Measure("Buildings", "count", "the buildings of the input that were used"),
    "n_features": Measure("Features", "count", "the features of the input that were used"),
    "n_points": Measure("Hot points", "count", "the points where projects should act"),
    "n_vertices": Measure("Mesh vertices", "count", "the points of the input's triangle mesh"),
    "n_triangles": Measure("Triangles", "count", "the triangles of the simplified mesh"),
    "total_weight": Measure("Total weight", "weight", "everything the nodes share between them"),
    "study_area_m2": Measure("Study area", "m2", "the area the analysis covers"),
    "value": Measure("Value", "text", "the column whose amount makes a place hot"),
    "weight": Measure("Weight", "text", "the column the nodes follow"),
    "method": Measure("Method", "text", "how the access points were placed"),
    "link": Measure("Link rule", "text", "how the key nodes were joined into a network"),
    "balanced": Measure("Balanced", "yes/no", "whether the nodes were moved until each serves about the same"),
    "dwellings_counted": Measure("Dwellings counted in the data", "count",
                                 "buildings whose dwellings the data counts (its own figure, 0 included)"),
    "dwellings_estimated": Measure("Dwellings estimated", "count",
                                   "buildings without a count in the data, whose dwellings were estimated by their "
                                   "use and floor area"),
    "storeys_known": Measure("Storeys known", "count",
                             "buildings whose storeys come from the data (a column, a height, their parts) or were "
                             "given for all"),
    # Density
    "load_cv": Measure("Load spread (CV)", "ratio", _LOAD_CV),
    "load_gini": Measure("Load inequality (Gini)", "ratio", _GINI),
    "share_within_400m": Measure("Within 400 m", "share", "of the weight lies within 400 m, in a straight line, of "
                                 "its node (a five-minute walk)"),
    "share_within_400m_walk": Measure("Within a 400 m walk", "share",
                                      "of the weight lies within a 400 m walk of its node along the streets"),
    "mean_distance_m": Measure("Mean distance to the node", "m", "how far the weight lies from its node, on average"),
    "baseline_load_cv": Measure("Load spread (CV), even spread", "ratio",
                                "the same measure for as many points spread evenly over the study area"),
    "baseline_load_gini": Measure("Load inequality (Gini), even spread", "ratio",
                                  "the same measure for as many points spread evenly"),
    "baseline_share_within_400m": Measure("Within 400 m, even spread", "share",
                                          "the same measure for as many points spread evenly"),
    "baseline_share_within_400m_walk": Measure("Within a 400 m walk, even spread", "share",
                                               "the same measure for as many points spread evenly"),
    "baseline_mean_distance_m": Measure("Mean distance, even spread", "m",
                                        "the same measure for as many points spread evenly"),
    "n_merged": Measure("Nodes merged", "count", "balanced nodes merged into a neighbour that lay closer than a "
                        "quarter of the typical node spacing: one place"),
    "merge_m": Measure("Merge distance", "m", "balanced nodes closer than this are merged into one"),
    "gng_load_cv": Measure("Load spread (CV) before balancing", "ratio",
                           "the spread of GNG2D's nodes as trained, before they were moved to balance the load"),
    # Hot points
    "top3_share": Measure("Top 3 hot points' share", "share", "of the weight is drawn by the three hottest points"),
    "gi_cell_m": Measure("Gi* cell size", "m", "the side of the grid cells the Gi* check counts in"),
    "gi_cells": Measure("Gi* cells", "count", "the grid cells of the Gi* check"),
    "gi_permutations": Measure("Gi* permutations", "count",
                               "random relabellings for the p-values (0: the analytical p-values)"),
    "gi_hot_cells": Measure("Significant hot cells", "count",
                            "cells whose surroundings hold markedly more than the average (Gi*, FDR 5%)"),
    "gi_fdr_p": Measure("Gi* p-value threshold", "p",
                        "the p-value below which a cell is significant, after the false-discovery-rate correction"),
    "gi_hot_share": Measure("Hot points in a hot cluster", "share",
                            "of the hot points lie in a statistically significant hot cluster (Gi*)"),
    "gi_hot_share_top3": Measure("Top 3 in a hot cluster", "share",
                                 "of the three hottest points lie in a statistically significant hot cluster"),
    # Bike networks
    "n_street_parts": Measure("Street network parts", "count",
                              "parts of the street graph that no bikeable street joins"),
    "n_links": Measure("Links", "count", "the routes between key nodes"),
    "n_unrouted": Measure("Links with no route", "count", "links that found no street path open to bikes"),
    "length_km": Measure("Network length", "km", "the length of street the network uses"),
    "n_components": Measure("Separate pieces", "count", "pieces of the network not joined to each other (1: one "
                            "connected network)"),
    "coverage_km2": Measure("Area served", "km2", "the area within reach of the network"),
    "coverage_share": Measure("Street area served", "share", "of the area near any street lies within reach of the "
                              "network"),
    "buildings_within_300m": Measure("Buildings within 300 m", "share", "of the buildings lie within 300 m of the "
                                     "network"),
    "directness": Measure("Directness", "ratio", "straight-line distance over network distance between the key "
                          "nodes (1: as the crow flies)"),
    "efficiency": Measure("Efficiency", "ratio", "how well the network joins every pair of key nodes, against "
                          "straight lines between all of them (1: as good as straight lines)"),
    "n_across_parts": Measure("Links across parts", "count", "links between parts of the street graph (always 0)"),
    # Wi-Fi
    "n_aps": Measure("Access points", "count", "the Wi-Fi access points placed"),
    "radius_m": Measure("Radius", "m", "how far an access point reaches"),
    "weight_covered": Measure("Weight covered", "share", "of the weight lies within reach of an access point"),
    "buildings_covered": Measure("Buildings covered", "share", "of the inhabited buildings lie within reach of an "
                                 "access point"),
    "dwellings_covered": Measure("Dwellings covered", "share", "of the dwellings lie within reach of an access "
                                 "point"),
    "weight_within_capacity": Measure("Served within capacity", "share", "of the weight is served by an access "
                                      "point that is not over its capacity"),
    "mean_load": Measure("Mean load", "weight", "what an access point serves, on average"),
    "max_load": Measure("Largest load", "weight", "what the busiest access point serves"),
    "aps_per_km2": Measure("Access points per km²", "per_km2", "how densely the access points are placed"),
    "uncovered_buildings": Measure("Buildings not covered", "count", "inhabited buildings out of every access "
                                   "point's reach"),
    "uncovered_mean_m": Measure("Their mean distance", "m", "how far those buildings lie from an access point, on "
                                "average"),
    "uncovered_max_m": Measure("Their largest distance", "m", "how far the farthest of them lies from an access "
                               "point"),
    "target_coverage": Measure("Coverage target", "share", "of the weight the access points were to cover"),
    "target_met": Measure("Target met", "yes/no", "whether the access points cover the target"),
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


#: Layer name -> what it shows, for every layer the planning uses write (a case study adds ``_2``, ... to repeats).
LAYERS: dict[str, str] = {
    "vertices": "the vertices of the triangle mesh",
    "edges": "the edges of the mesh, with their lengths",
    "triangles": "the triangles of the mesh, with their areas",
    "nodes": "GNG2D's nodes, each with the mesh vertices it stands for",
    "outline_vertices": "the vertices of the simplified outline that the triangles follow",
    "mesh_vertices": "the input mesh's vertices, to evaluate the simplification again",
    "mesh_triangles": "the input mesh's triangles, to evaluate the simplification again",
    "density_nodes": "the nodes where density should concentrate, ranked by the weight they serve (1: the most)",
    "density_catchments": "the ground each node serves: its buildings, floor area, floor area ratio, dwellings per ha",
    "hotspots": "the hot points, ranked by score (with the Gi* check at each, when it ran)",
    "hotspot_areas": "the ground each hot point draws from",
    "gi_star_cells": "the Gi* grid: each cell's z-score, p-value and whether it is a significant hot cluster",
    "bike_nodes": "the key nodes, on the streets",
    "bike_links": "each link's route along the streets, with its length and detour factor",
    "bike_network": "the whole network as one line",
    "bike_links_mesh": "the links GNG2D's mesh would give, to compare",
    "bike_links_mst": "the links of the shortest tree joining the key nodes, to compare",
    "bike_links_greedy_triangulation": "the links of the greedy triangulation, to compare",
    "wifi_aps": "the access points, with the buildings, dwellings and load each serves",
    "wifi_coverage": "the ground within reach of an access point",
}


def layer_description(name: str) -> str:
    """What layer ``name`` shows (a case study's repeat ``density_nodes_2`` as ``density_nodes``)."""
    import re

    return LAYERS.get(name) or LAYERS.get(re.sub(r"_\d+$", "", name), "")
