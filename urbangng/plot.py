"""Maps and figures: static maps (matplotlib), web maps (folium, extra ``[maps]``), training convergence.

The colours are the house palette (:mod:`urbangng.palette`), shared with the
QGIS styles. A result's own ``plot`` method draws on :func:`get_axes` and
finishes with :func:`metric_axes`, as the functions here do.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from urbangng.palette import CMAPS, CONTEXT, NODES, ORIGINAL, SIMPLIFIED, WEIGHT_RAMP

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping

    import folium
    import geopandas as gpd
    from matplotlib.axes import Axes

    from urbangng.mesh import TriangleMesh
    from urbangng.simplification import Simplification

__all__ = ["plot_mesh", "plot_simplification", "plot_convergence", "plot_context", "context_kind", "explore",
           "get_axes", "legend", "metric_axes"]


def get_axes(ax: Axes | None = None, figsize: tuple[float, float] = (8.0, 8.0)) -> Axes:
    """``ax``, or the axes of a new figure of ``figsize`` inches when it is None."""
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    # Constrained layout: a legend below the map (see legend) stays inside the saved or shown figure.
    _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def metric_axes(ax: Axes, crs_name: str) -> None:
    """North up, equal scale, metres on both axes, and a scale bar (one, however often it is called)."""
    ax.set_aspect("equal")
    ax.set_xlabel(f"Easting (m) — {crs_name}")
    ax.set_ylabel("Northing (m)")
    ax.ticklabel_format(style="plain", useOffset=False)
    ax.tick_params(labelsize=8)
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
    length = _nice_length(hi - lo)
    label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
    bar = AnchoredSizeBar(ax.transData, length, label, "lower left", pad=0.6, borderpad=0.8, sep=4,
                          frameon=True, size_vertical=(ax.get_ylim()[1] - ax.get_ylim()[0]) / 250,
                          fontproperties={"size": 8})
    bar.patch.set_alpha(0.8)
    bar.set_gid("urbangng-scale-bar")
    ax.add_artist(bar)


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


def plot_mesh(mesh: TriangleMesh, ax: Axes | None = None, *, color: str = ORIGINAL, linewidth: float = 0.3,
              alpha: float = 1.0, label: str | None = None) -> Axes:
    """Draw the edges of a triangle mesh, north up, in metres."""
    ax = get_axes(ax)
    if mesh.n_triangles:
        ax.triplot(mesh.points[:, 0], mesh.points[:, 1], mesh.triangles, color=color, linewidth=linewidth,
                   alpha=alpha, label=label)
    metric_axes(ax, mesh.crs.name)
    return ax


def plot_simplification(result: Simplification, ax: Axes | None = None, *, show_original: bool = True,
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
    from urbangng._errors import ParameterError

    try:
        import folium
    except ImportError:
        raise ParameterError("explore() needs folium: pip install 'urbangng[maps]'") from None
    if not layers:
        raise ParameterError("no layers to explore")
    m = None
    for name, gdf in layers.items():
        column = next((c for c in ("score", "weight", "load", "rank") if c in gdf.columns), None)
        style = {"cmap": CMAPS[WEIGHT_RAMP], "column": column} if column else {"color": SIMPLIFIED}
        m = gdf.explore(m=m, name=name, tiles=tiles if m is None else None, legend=column is not None, **style)
    folium.LayerControl().add_to(m)
    return m
