"""The house colours: one table for the maps and the QGIS styles.

The maps (:mod:`urbangng.output.plot`) and the styles (:mod:`urbangng.output.styles`) both read it.

A thing has one colour wherever it is drawn: the input is grey, GNG2D's mesh
and networks blue, nodes (density nodes, hotspots, access points) vermilion,
Wi-Fi coverage sky blue. The single colours are Okabe-Ito's, told apart with
every common colour-vision deficiency; a layer coloured by a value uses one of
the colour-blind-safe ramps below, in QGIS (five classes) as in matplotlib
(the colormap of the same name, :data:`CMAPS`).

Examples
--------
>>> from urbangng.output import palette
>>> palette.NODES, palette.CMAPS[palette.WEIGHT_RAMP]
('#D55E00', 'viridis')
"""

from __future__ import annotations

__all__ = [
    "BLUE",
    "BLUE_RED",
    "CIVIDIS",
    "CMAPS",
    "CONTEXT",
    "COVERAGE",
    "FEATURES",
    "GREY",
    "NODES",
    "ORIGINAL",
    "REDDISH_PURPLE",
    "SCORE_RAMP",
    "SIMPLIFIED",
    "SKY",
    "UNSERVED",
    "VERMILION",
    "VIRIDIS",
    "WEIGHT_RAMP",
    "Z_RAMP",
]

# ------------------------------------------------------------ Okabe-Ito colours
GREY = "#999999"
BLUE = "#0072B2"
SKY = "#56B4E9"
VERMILION = "#D55E00"
REDDISH_PURPLE = "#CC79A7"

# ----------------------------------------------------------- what they stand for
#: The input: the original mesh, its vertices, the road network under a result.
ORIGINAL = GREY
#: GNG2D's simplified mesh, and the links and networks built on it.
SIMPLIFIED = BLUE
#: Nodes: a simplification's, density nodes, hotspots, Wi-Fi access points.
NODES = VERMILION
#: The area Wi-Fi access points cover.
COVERAGE = SKY
#: The buildings or streets drawn under a map, for where things are.
CONTEXT = "#CCCCCC"
#: The features a result is about (buildings, points), drawn under it.
FEATURES = "#444444"
#: Features a result leaves out (buildings no access point covers).
UNSERVED = REDDISH_PURPLE

# ------------------------------------------------------------------------ ramps
#: Sequential, five stops of matplotlib's viridis.
VIRIDIS = ("#440154", "#3b528b", "#21918c", "#5ec962", "#fde725")
#: Sequential, five stops of matplotlib's cividis.
CIVIDIS = ("#00224e", "#414d6b", "#7c7b78", "#bcaf6f", "#fee838")
#: Diverging blue-white-red (ColorBrewer RdBu, reversed): white in the middle, at 0.
BLUE_RED = ("#2166ac", "#92c5de", "#f7f7f7", "#f4a582", "#b2182b")
#: The matplotlib colormap each ramp samples.
CMAPS = {VIRIDIS: "viridis", CIVIDIS: "cividis", BLUE_RED: "RdBu_r"}

#: Weights, loads, anything a node serves: more is brighter.
WEIGHT_RAMP = VIRIDIS
#: Hotspot scores.
SCORE_RAMP = CIVIDIS
#: Gi* z-scores, centred on 0.
Z_RAMP = BLUE_RED
