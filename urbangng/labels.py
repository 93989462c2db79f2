"""What every field urbangng writes is called for a planner: a label with its unit.

One vocabulary for every face that shows a field to a person: the QGIS styles
give each field its label as an alias ("Dwellings per ha" for
``dwellings_per_ha``, "Area (m²)" for ``area_m2``; :mod:`urbangng.styles`).
"""

from __future__ import annotations

__all__ = ["FIELDS", "field_label"]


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
    "score": "Score (0-1)",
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
