"""Maps and figures: static maps (matplotlib), web maps (folium, extra ``[maps]``), training convergence.

The colours are the house palette (:mod:`urbangng.output.palette`), shared with the
QGIS styles. A result's own ``plot`` method draws on :func:`get_axes` and
finishes with :func:`metric_axes`, as the functions here do.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from urbangng.output.palette import CMAPS, CONTEXT, NODES, ORIGINAL, SIMPLIFIED, WEIGHT_RAMP

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping

    import folium
    import geopandas as gpd
    from matplotlib.axes import Axes


__all__ = ["plot_mesh", "plot_simplification", "plot_convergence", "plot_context", "context_kind", "explore",
           "clear_corner", "colorbar", "finish_map", "get_axes", "legend", "map_axes", "marker_size", "marker_sizes",
           "metric_axes",
           "fit", "points_per_metre", "tiny"]


class DrawnMesh(Protocol):
    """What a map draws of a mesh (a :class:`urbangng.TriangleMesh` is one): the toolkit knows no pipeline type."""

    points: Any
    triangles: Any
    crs: Any

    @property
    def n_triangles(self) -> int: ...

    @property
    def n_vertices(self) -> int: ...


class DrawnSimplification(Protocol):
    """What a map draws of a simplification (a :class:`urbangng.Simplification` is one)."""

    original: DrawnMesh
    simplified: DrawnMesh
    nodes: Any


def get_axes(ax: Axes | None = None, figsize: tuple[float, float] | None = None) -> Axes:
    """``ax``; else the axes of a new map (:func:`map_axes`), or of a plain figure of ``figsize`` inches."""
    if ax is not None:
        return ax
    if figsize is None:
        return map_axes()
    import matplotlib.pyplot as plt

    # Constrained layout: a legend below the plot stays inside the saved or shown figure.
    _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


#: The label of the axes of a map figure (:func:`map_axes`), whose layout :func:`metric_axes` fits to its data.
MAP = "urbangng-map"
#: A map figure's width (inches), and at most its map's height.
MAP_WIDTH_IN, MAP_HEIGHT_IN = 7.5, 8.0
#: A map figure's margins (inches): left (the northings), right, right with a colour bar, top (the title),
#: bottom (the eastings), and each row of the legend below.
_LEFT, _RIGHT, _RIGHT_BAR, _TOP, _BOTTOM, _LEGEND_ROW = 1.0, 0.3, 1.2, 0.5, 0.65, 0.24
#: The shapes a map keeps: from three times as wide as tall (a coast) to 1.6 times as tall as wide (a valley).
_ASPECTS = (1 / 3, 1.6)


def map_axes(fig: Any = None) -> Axes:
    """The axes of a map: alone in its figure (a new pyplot figure when ``fig`` is None), sized to its data later.

    A result's ``plot`` ends with :func:`metric_axes`, which then gives the
    figure the shape of the area drawn (so the map fills it, with no blank
    band), the title above, the legend below (:func:`legend`) and the colour
    bar (:func:`colorbar`) at the right, no taller than the map.
    """
    if fig is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(MAP_WIDTH_IN, MAP_WIDTH_IN))
    ax = fig.add_axes((0.1, 0.1, 0.8, 0.8), label=MAP)
    return ax


def _layout(bounds: Any, colorbar: bool, legend_rows: int) -> tuple[tuple[float, float], tuple[float, ...]]:
    """A map figure's size (inches) and its map's box (figure fractions)."""
    dx, dy = (bounds[2] - bounds[0], bounds[3] - bounds[1]) if bounds is not None else (1.0, 1.0)
    aspect = float(np.clip(dy / dx, *_ASPECTS)) if dx > 0 and dy > 0 else 1.0
    right = _RIGHT_BAR if colorbar else _RIGHT
    room = MAP_WIDTH_IN - _LEFT - right
    width, height = room, room * aspect
    if height > MAP_HEIGHT_IN:
        width, height = MAP_HEIGHT_IN / aspect, MAP_HEIGHT_IN
    below = _BOTTOM + (legend_rows * _LEGEND_ROW + 0.1 if legend_rows else 0.0)
    total = height + _TOP + below
    left = _LEFT + (room - width) / 2
    return (MAP_WIDTH_IN, total), (left / MAP_WIDTH_IN, below / total, width / MAP_WIDTH_IN, height / total)


def _fit_map(ax: Axes) -> None:
    """Give a map figure the shape of its axes' data (and room for its colour bar and legend)."""
    fig = ax.figure
    x0, y0, w, h = ax.dataLim.bounds
    bars = [c for c in ax.child_axes if c.get_gid() == "urbangng-colorbar"]
    legend = ax.get_legend()
    rows = int(np.ceil(len(legend.legend_handles) / 2)) if legend is not None else 0
    size, box = _layout((x0, y0, x0 + w, y0 + h), bool(bars), rows)
    fig.set_size_inches(*size)
    ax.set_position(box)
    if legend is not None:
        legend.set_bbox_to_anchor((0.5, 0.01), transform=fig.transFigure)


def colorbar(ax: Axes, mappable: Any, label: str) -> Any:
    """A colour bar of ``mappable`` with ``label``: on a map, beside it, four fifths of its height; numbers short."""
    from matplotlib.ticker import FuncFormatter

    if ax.get_label() == MAP:
        cax = ax.inset_axes((1.03, 0.1, 0.03, 0.8))
        cax.set_gid("urbangng-colorbar")
        bar = ax.figure.colorbar(mappable, cax=cax)
    else:
        bar = ax.figure.colorbar(mappable, ax=ax, shrink=0.6)
    bar.set_label(label, fontsize=9)
    bar.ax.tick_params(labelsize=8)
    bar.formatter = FuncFormatter(lambda v, _: _short(v))
    bar.update_ticks()
    return bar


def _short(x: float) -> str:
    """A tick's number, short: 1.6M, 250k, 12, 0.5."""
    size = abs(x)
    if size >= 1e6:
        return f"{x / 1e6:.3g}M"
    if size >= 1e4:
        return f"{x / 1e3:.3g}k"
    return f"{x:,.0f}" if size >= 100 else f"{x:.3g}"


def marker_size(n: int, ax: Axes, *, largest: float = 9.0, smallest: float = 2.0, share: float = 0.3) -> float:
    """The area (points²) of each of ``n`` markers spread over ``ax``: a ``share`` of their mean spacing across.

    Ten nodes get large markers, five thousand access points small ones, so
    that the markers never blanket the map: at most about a tenth of it lies
    under a marker.
    """
    fit(ax)
    box = ax.get_position()
    w, h = ax.figure.get_size_inches()
    area_pt2 = (box.width * w * 72) * (box.height * h * 72)
    across = np.clip(share * np.sqrt(area_pt2 / max(n, 1)), smallest, largest)
    return float(across**2)


def marker_sizes(xy: np.ndarray, ax: Axes, *, largest: float = 12.0, smallest: float = 2.0,
                 scale: np.ndarray | None = None) -> np.ndarray:
    """Each marker's area (points²) at ``xy``: :func:`marker_size`, never wider than most of the gap to its nearest.

    So clustered nodes (a city centre's) stay apart; ``scale`` (0-1) sizes
    them from a third to the whole.
    """
    from scipy.spatial import cKDTree

    xy = np.asarray(xy, dtype=float)
    across = np.full(len(xy), np.sqrt(marker_size(len(xy), ax, largest=largest, smallest=smallest)))
    if len(xy) > 1:
        gap = cKDTree(xy).query(xy, k=2)[0][:, 1] * points_per_metre(ax)
        across = np.minimum(across, np.maximum(0.8 * gap, smallest))
    area = across**2
    return area if scale is None else area * (0.3 + 0.7 * np.asarray(scale, dtype=float))


def fit(ax: Axes) -> Axes:
    """On a map figure, its layout fitted to what is drawn so far (sizes read from it then hold); ``ax``."""
    if ax.get_label() == MAP and ax.dataLim.width > 0:
        _fit_map(ax)
    return ax


def points_per_metre(ax: Axes) -> float:
    """How many typographic points a metre of the map takes across, as it will be drawn (equal scale, margins)."""
    fit(ax)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.apply_aspect()
    lo, hi = ax.get_xlim()
    width_pt = ax.get_position().width * ax.figure.get_size_inches()[0] * 72
    return width_pt / max(hi - lo, 1e-9)


def tiny(layer: gpd.GeoDataFrame, ax: Axes, *, pixels: float = 2.5) -> bool:
    """Whether the polygons of ``layer`` draw smaller than ``pixels`` across on ``ax`` (a city's buildings)."""
    if not len(layer):
        return False
    size = float(np.median(np.sqrt(np.abs(layer.geometry.area.to_numpy()))))
    return size * points_per_metre(ax) * ax.figure.dpi / 72 < pixels


def metric_axes(ax: Axes, crs_name: str) -> None:
    """North up, equal scale, metres on both axes, and a scale bar where it hides least (one, however often called).

    On a map figure (:func:`map_axes`), the figure first takes the shape of
    the data, so the map fills its box.
    """
    ax.set_xlabel(f"Easting (m) — {crs_name}")
    ax.set_ylabel("Northing (m)")
    ax.ticklabel_format(style="plain", useOffset=False)
    ax.tick_params(labelsize=8)
    finish_map(ax)


def finish_map(ax: Axes) -> None:
    """Fit a map figure to its data, legend and colour bar (:func:`map_axes`), keep the scale, place the scale bar.

    Called again after more is drawn (a legend entry added), it fits anew.
    """
    fit(ax)
    ax.set_aspect("equal", adjustable="datalim")
    _scale_bar(ax)


def _nice_length(span: float) -> float:
    """About a fifth of ``span``, rounded down to 1, 2 or 5 times a power of ten."""
    target = span / 5
    power = 10 ** np.floor(np.log10(target))
    return float(max(m for m in (1, 2, 5) if m * power <= target) * power)


def _scale_bar(ax: Axes) -> None:
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    for artist in list(ax.artists):
        if artist.get_gid() == "urbangng-scale-bar":
            artist.remove()
    ax.autoscale_view()
    lo, hi = ax.get_xlim()
    if not np.isfinite(hi - lo) or hi <= lo:
        return
    ax.apply_aspect()  # the limits as drawn: the bar's length and its corner are read from them
    lo, hi = ax.get_xlim()
    length = _nice_length(hi - lo)
    label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
    bar = AnchoredSizeBar(ax.transData, length, label, clear_corner(ax), pad=0.6, borderpad=0.8, sep=4,
                          frameon=True, size_vertical=(ax.get_ylim()[1] - ax.get_ylim()[0]) / 250,
                          fontproperties={"size": 8})
    bar.patch.set_alpha(0.8)
    bar.set_gid("urbangng-scale-bar")
    ax.add_artist(bar)


#: The corners a scale bar may take, the first preferred where two hide as little.
CORNERS = ("lower left", "lower right", "upper left", "upper right")


def clear_corner(ax: Axes, *, box: tuple[float, float] = (0.3, 0.12)) -> str:
    """The corner of ``ax`` where the least is drawn (a box of ``box`` of the axes): where a scale bar hides least."""
    ink = _ink(ax)
    if not len(ink):
        return CORNERS[0]
    frac = ax.transLimits.transform(ink)
    bw, bh = box
    counts = [int(((frac[:, 0] <= bw) & (frac[:, 1] <= bh)).sum()),
              int(((frac[:, 0] >= 1 - bw) & (frac[:, 1] <= bh)).sum()),
              int(((frac[:, 0] <= bw) & (frac[:, 1] >= 1 - bh)).sum()),
              int(((frac[:, 0] >= 1 - bw) & (frac[:, 1] >= 1 - bh)).sum())]
    return CORNERS[int(np.argmin(counts))]


def _ink(ax: Axes) -> np.ndarray:
    """The data coordinates of what ``ax`` draws: its collections' vertices (polygons, lines) and markers, its lines."""
    parts = [line.get_xydata() for line in ax.lines]
    for c in ax.collections:
        if c.get_transform() is ax.transData:
            parts += [p.vertices for p in c.get_paths()]
        elif c.get_offset_transform() is ax.transData:  # markers: their offsets are where they stand
            parts.append(np.asarray(c.get_offsets()))
    parts = [np.asarray(p, dtype=float).reshape(-1, 2) for p in parts if len(p)]
    return np.concatenate(parts) if parts else np.empty((0, 2))


def legend(ax: Axes, entries: list[tuple[str, str, str]], *, more: Iterable[tuple[Any, str]] = (),
           loc: str = "below") -> None:
    """A legend of ``(label, kind, colour)`` entries, then the ``(handle, label)`` pairs of ``more``.

    ``kind`` is ``"fill"``, ``"line"``, ``"dashed"`` or ``"point"``. The maps
    draw many layers in one call each, so the legend says what each colour is
    rather than relying on matplotlib's automatic handles. By default it sits
    below the axes, where it hides no building (a figure of
    :func:`get_axes` makes room for it); any matplotlib ``loc`` puts it in
    the axes.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = []
    for label, kind, color in entries:
        if kind == "fill":
            handles.append(Patch(facecolor=color, edgecolor="none", alpha=0.7, label=label))
        elif kind in ("line", "dashed"):
            handles.append(Line2D([], [], color=color, linewidth=2 if kind == "line" else 1,
                                  linestyle="-" if kind == "line" else "--", label=label))
        elif kind == "point":
            handles.append(Line2D([], [], marker="o", linestyle="none", markerfacecolor=color,
                                  markeredgecolor="black", markersize=7, label=label))
        else:
            raise ValueError(f"unknown legend kind {kind!r}")
    for handle, label in more:
        handle.set_label(label)
        handles.append(handle)
    if loc != "below":
        ax.legend(handles=handles, loc=loc, fontsize=8, framealpha=0.9)
        return
    if ax.get_label() == MAP:  # a map figure: in its own band at the figure's foot, placed by metric_axes
        ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 0.01),
                  bbox_transform=ax.figure.transFigure, ncol=2, fontsize=8, frameon=False)
        return
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8, frameon=False)


def context_kind(layer: gpd.GeoDataFrame) -> str:
    """How a layer drawn by :func:`plot_context` shows in a legend: ``"point"``, ``"line"`` or ``"fill"``."""
    kinds = set(layer.geometry.geom_type.str.removeprefix("Multi"))
    return "point" if kinds <= {"Point"} else "line" if kinds <= {"LineString", "LinearRing"} else "fill"


def plot_context(layer: gpd.GeoDataFrame, ax: Axes, *, color: str = CONTEXT, alpha: float = 1.0,
                 linewidth: float = 0.5) -> Axes:
    """Draw the buildings, streets or features a result is about under it: polygons filled, lines, points."""
    kinds = layer.geometry.geom_type.str.removeprefix("Multi")
    for kind, part in layer.groupby(kinds.to_numpy()):
        if kind == "Polygon":
            part.plot(ax=ax, color=color, alpha=alpha, linewidth=0)
        elif kind == "LineString":
            part.plot(ax=ax, color=color, alpha=alpha, linewidth=linewidth)
        else:
            part.plot(ax=ax, color=color, alpha=alpha, markersize=6, linewidth=0)
    return ax


def plot_mesh(mesh: DrawnMesh, ax: Axes | None = None, *, color: str = ORIGINAL, linewidth: float = 0.3,
              alpha: float = 1.0, label: str | None = None) -> Axes:
    """Draw the edges of a triangle mesh, north up, in metres."""
    ax = get_axes(ax)
    if mesh.n_triangles:
        ax.triplot(mesh.points[:, 0], mesh.points[:, 1], mesh.triangles, color=color, linewidth=linewidth,
                   alpha=alpha, label=label)
    metric_axes(ax, mesh.crs.name)
    return ax


def plot_simplification(result: DrawnSimplification, ax: Axes | None = None, *, show_original: bool = True,
                        title: str | None = None) -> Axes:
    """The original mesh (faint grey) under the simplified mesh (blue) and its nodes (vermilion)."""
    ax = get_axes(ax)
    if show_original:
        plot_mesh(result.original, ax, color=ORIGINAL, linewidth=0.25, alpha=0.6,
                  label=f"original: {result.original.n_vertices} vertices")
    plot_mesh(result.simplified, ax, color=SIMPLIFIED, linewidth=0.9,
              label=f"GNG2D: {result.simplified.n_triangles} triangles")
    ax.scatter(result.nodes[:, 0], result.nodes[:, 1], s=9, color=NODES, zorder=3,
               label=f"{len(result.nodes)} nodes")
    legend(ax, [], more=zip(*ax.get_legend_handles_labels(), strict=True))
    ax.set_title(title or f"GNG2D simplification: {result.original.n_vertices} → {len(result.nodes)} nodes")
    return ax


def plot_convergence(result, ax: Axes | None = None) -> Axes:
    """Training convergence: GNG2D's quantization-error estimate per epoch (``model.history_``), log scale.

    ``result`` is a :class:`~urbangng.Simplification` or any planning result (its ``simplification``).
    """
    ax = get_axes(ax, figsize=(7.0, 4.0))
    result = getattr(result, "simplification", result)
    history = result.model.history_
    ax.plot(range(1, len(history) + 1), history, color=SIMPLIFIED, linewidth=1.2, marker="o", markersize=2.5)
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("quantization error (m², online estimate)")
    ax.set_title(f"GNG2D training: {len(result.nodes)} nodes, {len(history)} epochs")
    ax.grid(True, which="both", alpha=0.3)
    return ax


def explore(layers: Mapping[str, gpd.GeoDataFrame], *, tiles: str | None = "OpenStreetMap") -> folium.Map:
    """An interactive web map of the layers, one toggle each (geopandas ``explore``; needs ``urbangng[maps]``).

    Layers are drawn in order, so give the background first. A layer with a
    ``rank``, ``score``, ``weight`` or ``load`` column is coloured by it
    (viridis); the others in the house colours.
    """
    from urbangng._errors import ParameterError, missing_extra

    try:
        import folium
    except ImportError:
        raise missing_extra("explore()", "maps", "folium") from None
    if not layers:
        raise ParameterError("no layers to explore")
    m = None
    for name, gdf in layers.items():
        column = next((c for c in ("score", "weight", "load", "rank") if c in gdf.columns), None)
        style = {"cmap": CMAPS[WEIGHT_RAMP], "column": column} if column else {"color": SIMPLIFIED}
        m = gdf.explore(m=m, name=name, tiles=tiles if m is None else None, legend=column is not None, **style)
    folium.LayerControl().add_to(m)
    return m
