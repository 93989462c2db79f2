"""Default QGIS styles (QML) for the layers urbangng writes.

Every layer gets a style chosen by its name (:data:`RULES`): graduated colours
for ranks, scores and loads (five quantile classes, colour-blind-safe ramps),
line widths for networks, translucent fills for catchments and coverage; any
other layer a plain style for its geometry type. A planning use's domain
module adds the rules of its own layers (:func:`add_rules`) beside the code
that makes them. Each field is shown by its
label with its unit (:mod:`urbangng.output.labels`: "Dwellings per ha" for
``dwellings_per_ha``), as a QGIS alias. The colours are the maps'
(:mod:`urbangng.output.palette`): a thing looks the same in QGIS and in the
figures. :mod:`urbangng.output.export` stores them in the GeoPackage's
``layer_styles`` table (QGIS applies the default one when the layer is opened)
and beside GeoJSON files as ``.qml`` sidecars.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np

from urbangng.output.palette import NODES, ORIGINAL, SIMPLIFIED, WEIGHT_RAMP, Z_RAMP

if TYPE_CHECKING:
    import geopandas as gpd

__all__ = ["RULES", "Style", "add_rules", "qml"]


@dataclass(frozen=True)
class Style:
    """How one layer is drawn: a colour, or a ramp over a field; opacity; a size or line width (mm).

    With a ``field``, ``color`` is the colour used when the field does not vary.
    """

    color: str = ORIGINAL
    field: str | None = None
    ramp: tuple[str, ...] = WEIGHT_RAMP
    opacity: float = 1.0
    size: float = 0.6
    outline_only: bool = False
    dashed: bool = False


#: Layer name -> style: the pipeline's own, and each planning use's (:func:`add_rules`). A name not listed gets a
#: plain style for its geometry.
RULES: dict[str, Style] = {
    "nodes": Style(color=NODES, field="weight", size=2.0),
    "edges": Style(color=SIMPLIFIED, size=0.4),
    "triangles": Style(color=SIMPLIFIED, outline_only=True, size=0.3),
    "outline_vertices": Style(color=SIMPLIFIED, size=1.0),
    "vertices": Style(color=ORIGINAL, size=1.0),
    "mesh_vertices": Style(color=ORIGINAL, size=0.8),
    "mesh_triangles": Style(color=ORIGINAL, outline_only=True, size=0.15),
}


def add_rules(rules: Mapping[str, Style]) -> None:
    """Add a planning use's layer styles to :data:`RULES`.

    Raises
    ------
    ValueError
        If a layer already has another style (two uses would write one name two ways).
    """
    clash = sorted(name for name, style in rules.items() if RULES.get(name, style) != style)
    if clash:
        raise ValueError(f"layers {', '.join(map(repr, clash))} already have another style: give the new layers "
                         "other names")
    RULES.update(rules)


_KIND = {"Point": "marker", "MultiPoint": "marker", "LineString": "line", "MultiLineString": "line",
         "Polygon": "fill", "MultiPolygon": "fill"}


def qml(name: str, gdf: gpd.GeoDataFrame) -> str | None:
    """The QML style of layer ``name``, or None for a layer without geometry."""
    kinds = {_KIND.get(t) for t in gdf.geom_type.dropna().unique()} - {None}
    if not kinds:
        return None
    kind = sorted(kinds)[0]
    # A case study's second analysis of a kind writes density_nodes_2, ...: styled as density_nodes.
    style = RULES.get(name) or RULES.get(re.sub(r"_\d+$", "", name)) or \
        Style(color=NODES if kind == "marker" else SIMPLIFIED)
    breaks = _breaks(gdf, style.field, centred=style.ramp is Z_RAMP) if style.field else None
    if breaks is None:
        renderer = (f'<renderer-v2 type="singleSymbol" symbollevels="0" enableorderby="0" forceraster="0">'
                    f'<symbols>{_symbol(kind, "0", style.color, style)}</symbols></renderer-v2>')
    else:
        colors = _pick(style.ramp, len(breaks) - 1)
        ranges = "".join(
            f'<range render="true" symbol="{i}" lower="{float(lo)!r}" upper="{float(hi)!r}" '
            f'label={quoteattr(f"{lo:.4g} – {hi:.4g}")}/>'
            for i, (lo, hi) in enumerate(zip(breaks[:-1], breaks[1:], strict=True)))
        symbols = "".join(_symbol(kind, str(i), c, style) for i, c in enumerate(colors))
        renderer = (f'<renderer-v2 type="graduatedSymbol" attr={quoteattr(style.field)} '
                    f'graduatedMethod="GraduatedColor" symbollevels="0" enableorderby="0" forceraster="0">'
                    f'<ranges>{ranges}</ranges><symbols>{symbols}</symbols></renderer-v2>')
    return ("<!DOCTYPE qgis PUBLIC 'http://mrcc.com/qgis.dtd' 'SYSTEM'>\n"
            f'<qgis version="3.28.0" styleCategories="Symbology|Rendering|Fields">{renderer}'
            f'<layerOpacity>{style.opacity:g}</layerOpacity>{_aliases(gdf)}</qgis>\n')


def _aliases(gdf: gpd.GeoDataFrame) -> str:
    """QGIS's field aliases: each field shown by its label (:mod:`urbangng.output.labels`), "Dwellings per ha"."""
    from urbangng.output.labels import field_label

    names = [c for c in gdf.columns if c != gdf.geometry.name]
    # A GeoPackage layer's field 0 is its fid; QGIS matches an alias by its field's name.
    aliases = "".join(f'<alias field={quoteattr(str(c))} index="{i}" name={quoteattr(field_label(str(c)))}/>'
                      for i, c in enumerate(names, start=1))
    return f"<aliases>{aliases}</aliases>"


def _breaks(gdf: gpd.GeoDataFrame, field: str, centred: bool = False) -> np.ndarray | None:
    """Five quantile classes of ``field`` (fewer where values repeat); None if it does not vary.

    ``centred`` (a diverging ramp, e.g. Gi* z): five equal classes symmetric about 0 instead, so
    the middle colour means 0.
    """
    if field not in gdf.columns:
        return None
    import pandas as pd

    values = pd.to_numeric(gdf[field], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    values = values[np.isfinite(values)]
    if len(values) == 0 or values.min() == values.max():
        return None
    if centred:
        reach = float(np.abs(values).max())
        return np.linspace(-reach, reach, 6)
    return np.unique(np.quantile(values, np.linspace(0, 1, 6)))


def _pick(ramp: tuple[str, ...], n: int) -> list[str]:
    """``n`` colours spread over the ramp, its ends included."""
    return [ramp[i] for i in np.round(np.linspace(0, len(ramp) - 1, n)).astype(int)]


def _rgba(color: str, alpha: float = 1.0) -> str:
    r, g, b = (int(color[i:i + 2], 16) for i in (1, 3, 5))
    return f"{r},{g},{b},{round(255 * alpha)}"


def _option(name: str, value: str) -> str:
    return f'<Option type="QString" name="{name}" value={quoteattr(value)}/>'


def _symbol(kind: str, name: str, color: str, style: Style) -> str:
    if kind == "marker":
        layer = ("SimpleMarker", [("name", "circle"), ("color", _rgba(color)), ("outline_color", "35,35,35,255"),
                                  ("outline_width", "0.2"), ("size", f"{style.size:g}")])
    elif kind == "line":
        layer = ("SimpleLine", [("line_color", _rgba(color)), ("line_width", f"{style.size:g}"),
                                ("line_style", "dash" if style.dashed else "solid"), ("capstyle", "round")])
    else:
        layer = ("SimpleFill", [("color", _rgba(color)), ("style", "no" if style.outline_only else "solid"),
                                ("outline_color", _rgba(color if style.outline_only else "#ffffff")),
                                ("outline_width", f"{style.size if style.outline_only else 0.2:g}")])
    cls, props = layer
    options = "".join(_option(k, v) for k, v in props)
    # Both forms of the properties: <Option> (QGIS >= 3.26) and <prop> (the releases before).
    legacy = "".join(f"<prop k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in props)
    return (f'<symbol type="{kind}" name="{name}" alpha="1" clip_to_extent="1" force_rhr="0">'
            f'<layer class="{cls}" enabled="1" locked="0" pass="0"><Option type="Map">{options}</Option>{legacy}'
            f'</layer></symbol>')
