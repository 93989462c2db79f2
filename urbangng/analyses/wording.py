"""A planner's words for what a run found: figures, findings, places, counts, amounts and comparisons.

The model of a run (:mod:`urbangng.analyses.model`) builds on these words, so
they take a run duck-typed (its ``sources``) and never import the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from urbangng.output.labels import WEIGHT_UNITS, format_measure, format_number, format_value, measure, weight_noun

__all__ = [
    "Figure",
    "Findings",
    "place",
    "quality_lines",
]


#: The link rules of a bike network, as a planner calls them.
LINK_RULES = {"mesh": "GNG2D's mesh", "mst": "the shortest tree joining the key nodes (minimum spanning tree)",
              "greedy_triangulation": "the greedy triangulation"}


@dataclass(frozen=True)
class Figure:
    """One figure of a run: its label, its value with its unit, how it compares, and what it means."""

    label: str
    value: str
    meaning: str
    compared: str = ""


@dataclass(frozen=True)
class Findings:
    """What a run found, in a planner's words.

    Attributes
    ----------
    title : str
        What the analysis answers ("Where density should concentrate").
    headline : str
        A few plain sentences: what was done on what, and the result.
    figures : tuple of Figure
        The figures that matter, each with its label, unit and meaning.
    look_first : str
        What to look at first, where it is and in which layer.
    caption : str
        What the run's map (``run.plot``) shows, in each colour.
    """

    title: str
    headline: str
    figures: tuple[Figure, ...]
    look_first: str
    caption: str


def figure_of(metrics: dict[str, Any], name: str, compared: str = "", *, weight: str | None = None,
            meaning: str | None = None, label: str | None = None) -> Figure:
    m = measure(name)
    return Figure(label or m.label, format_measure(name, metrics[name], weight=weight), meaning or m.meaning,
                  compared)


def place(geometry: Any, crs: Any) -> str:
    """Where ``geometry`` (its centroid) lies, in latitude and longitude: ``"60.16885° N, 24.94195° E"``."""
    from pyproj import Transformer

    point = geometry.centroid
    lon, lat = Transformer.from_crs(crs, 4326, always_xy=True).transform(point.x, point.y)
    return f"{abs(lat):.5f}° {'N' if lat >= 0 else 'S'}, {abs(lon):.5f}° {'E' if lon >= 0 else 'W'}"


# ------------------------------------------------------------------- words
#: A kind of input, one of it.
ONE = {"buildings": "building", "parcels": "parcel", "features": "feature", "geometries": "geometry",
        "roads": "street"}


def count_of(n: int, many: str, one: str | None = None) -> str:
    """``"1 building"``, ``"3 buildings"``."""
    return f"{n:,} {(one or ONE.get(many) or many.removesuffix('s')) if n == 1 else many}"


def is_plural(noun: str) -> bool:
    """Whether ``noun`` counts things ("dwellings", "buildings") rather than an amount ("floor area")."""
    return noun.endswith("s")


def noun_of(weight: str | None, kind: str, footprint: bool = False) -> str:
    """What a run's weight is of, for its input's ``kind``: "dwellings", "floor area", "parcel area", "buildings".

    With ``footprint`` (no building's storeys known), a floor area is a "footprint area".
    """
    if weight in (None, "", "none"):
        return kind
    if weight == "area_m2":  # the features' own area: a parcel's, a building's footprint
        return f"{ONE.get(kind, 'feature')} area"
    return weight_noun(weight, footprint=footprint)


def is_footprint(run: Any) -> bool:
    """Whether the run's floor areas are footprints: it used buildings none of whose storeys are known."""
    sources = run.sources
    return sources is not None and sources.floor_area_is_footprint


def amount_of(x: float, weight: str | None, noun: str) -> str:
    """An amount of the weight with its unit: ``"298 dwellings"``, ``"1.40 million m² of floor area"``."""
    if weight in (None, "", "none"):
        return f"{format_number(x)} {noun}"
    if WEIGHT_UNITS.get(weight, "").startswith("m² of "):
        return f"{format_number(x)} m² of {noun}"
    return format_value(x, "weight", weight=weight)


def times_of(ours: float, base: float) -> str:
    """``ours`` as a multiple of ``base`` ("1.5 times"); "" when there is no base to multiply."""
    return f"{ours / base:.1f} times" if base > 0 else ""


def change_words(ours: float, base: float, better: str, worse: str, *, lower_is_better: bool) -> str:
    """``"68% better balanced"``: how far ``ours`` is from ``base``, in the words of its direction; "" if alike."""
    if math.isclose(ours, base, rel_tol=5e-3, abs_tol=1e-12):
        return ""
    good = (ours < base) == lower_is_better
    if base == 0:  # no percentage of nothing: only the direction
        return better if good else worse
    return f"{100 * abs(ours - base) / abs(base):.0f}% {better if good else worse}"


def compared_with(ours: float, base: float, better: str, worse: str, what: str, *, lower_is_better: bool) -> str:
    """``"68% better balanced than an even spread"``, or ``"the same as an even spread"``."""
    change = change_words(ours, base, better, worse, lower_is_better=lower_is_better)
    return f"{change} than {what}" if change else f"the same as {what}"


def share_against(ours: float, base: float, what: str) -> str:
    """A share against the baseline's, in percentage points: ``"6.4 points above an even spread (80.5%)"``."""
    diff = 100 * (ours - base)
    if abs(diff) < 0.05:
        return f"the same as {what} ({format_value(base, 'share')})"
    return f"{abs(diff):.1f} points {'above' if diff > 0 else 'below'} {what} ({format_value(base, 'share')})"


def crs_text(data: Any) -> str:
    return data.crs.to_string()


def quality_lines(r: dict[str, Any]) -> list[str]:
    """The quality measures of :func:`urbangng.metrics.evaluate_meshes`, a few lines."""
    if "not_measured" in r:
        return [f"quality:     not measured: {r['not_measured']}"]
    weighted = (f", weighted RMS {r['quantization_rms_weighted_m']:.2f} m"
                if "quantization_rms_weighted_m" in r else "")
    inverted = "unknown" if r["n_inverted"] is None else f"{r['n_inverted']:,}"
    return [
        f"error:       RMS distance vertex -> node {r['quantization_rms_m']:.2f} m "
        f"(mean squared {r['quantization_mse_m2']:.4g} m²){weighted}",
        f"shape:       area IoU {r['area_iou']:.4f}, Hausdorff {r['hausdorff_m']:.1f} m, "
        f"area {r['area_simplified_m2'] / 1e6:.4f} of {r['area_original_m2'] / 1e6:.4f} km² "
        f"({r['area_bridged_m2'] / 1e6:.4f} km² bridged outside it, {r['area_missed_m2'] / 1e6:.4f} km² missed)",
        f"topology:    components {r['components_simplified']} (input {r['components_original']}), "
        f"holes {r['holes_simplified']} (input {r['holes_original']})",
        f"density:     Spearman {r['density_spearman']:.3f} over {r['density_cells']} cells, "
        f"exponent {r['density_exponent']:.3f} (0.5: least-error spacing)",
        f"validity:    {r['n_degenerate']:,} degenerate, {inverted} inverted triangles, "
        f"overlap {100 * r['overlap_fraction']:.3f}% of the covered area",
    ]


def training_line(model: Any) -> str:
    tiled = getattr(model, "tiles_", None)
    if tiled is not None:
        return (f"training:    {model.n_iter_:,} signals on {tiled.plan.n_tiles} tiles (halo {tiled.plan.halo_m:,.0f} "
                f"m; {int(tiled.seam.sum()):,} seam nodes polished), QE {tiled.qe:.4g} m² (urbangng.gng.tiling)")
    settled = " (stopped once the nodes had settled: n_iter auto)" if getattr(model, "converged_", False) else ""
    return (f"training:    {model.n_iter_:,} signals in {model.n_epochs_} epochs{settled}, last-epoch QE "
            f"{model.history_[-1]:.4g} m²"
            + (f"; {model.n_lloyd_iter_} Lloyd iterations after it" if model.n_lloyd_iter_ else ""))
