"""Wi-Fi access points over the inhabited buildings: its entry, measures, layers, summary lines and findings."""

from __future__ import annotations

import math

from urbangng.analyses.model import Analysis, AnalysisRun, Library
from urbangng.analyses.parameters import STUDY_AREA
from urbangng.analyses.wording import (
    Figure,
    Findings,
    amount_of,
    change_words,
    count_of,
    figure_of,
    is_footprint,
    is_plural,
    noun_of,
    place,
    times_of,
)
from urbangng.output.labels import Measure, add_vocabulary, format_measure, format_value

#: What this use's measures and layers are called and mean (:mod:`urbangng.output.labels`).
MEASURES = {
    "method": Measure("Method", "text", "how the access points were placed"),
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
}
LAYERS = {
    "wifi_aps": "the access points, with the buildings, dwellings and load each serves",
    "wifi_coverage": "the ground within reach of an access point",
}
add_vocabulary(measures=MEASURES, layers=LAYERS)


def _amount(x: float, weight: str | None, run: AnalysisRun) -> str:
    """An amount of the run's weight with its unit: ``"12.5 dwellings"``, ``"1,234 m² of floor area"``."""
    from urbangng.output.labels import format_value

    sources = run.sources
    return format_value(x, "weight", weight=weight, footprint=sources is not None and sources.floor_area_is_footprint)


def wifi_findings(run: AnalysisRun, suffix: str = "") -> Findings:
    """The access points, what they cover against the target, their loads, and what is left out."""
    wifi = run.result
    r = wifi.metrics
    weight = None if r["weight"] == "buildings" else r["weight"]
    noun = noun_of(weight, "buildings", is_footprint(run))
    many = is_plural(noun)
    radius, n = r["radius_m"], r["n_aps"]
    capacity = run.params.get("capacity")
    target = (f"the target was {format_measure('target_coverage', r['target_coverage'])}: "
              + ("met" if r["target_met"] else "not met"))
    aps = f"{count_of(n, 'access points')} of {format_value(radius, 'm')} reach"
    if capacity is None:
        head = (f"{aps} {'covers' if n == 1 else 'cover'} {format_measure('weight_covered', r['weight_covered'])} "
                f"of the {noun} ({target}).")
    else:
        head = (f"{aps}, each with a capacity of {amount_of(capacity, weight, noun)}, serve "
                f"{format_measure('weight_within_capacity', r['weight_within_capacity'])} of the {noun} within their "
                f"capacity ({target}); {format_measure('weight_covered', r['weight_covered'])} of the {noun} "
                f"{'lie' if many else 'lies'} within their reach.")
    # A planner's rule of thumb to compare with: a regular hexagonal layout that covers the whole study area.
    regular = math.ceil(wifi.study_area.area / (1.5 * math.sqrt(3) * radius**2))
    fewer = change_words(n, regular, "fewer", "more", lower_is_better=True)
    layout = f"a regular hexagonal layout over the whole study area ({regular})"
    if r["target_met"]:
        head += (f" A regular layout covering the whole study area would need about {regular}"
                 + (f"; these are {fewer}." if fewer else ": as many as these."))
        versus = f"{fewer} than {layout}" if fewer else f"as many as {layout}"
    else:  # fewer access points that miss the target are no saving
        head += f" A regular layout of about {regular} would reach the whole study area."
        versus = f"{layout} would reach all of it"
    figures = [
        figure_of(r, "n_aps", versus),
        figure_of(r, "radius_m"),
        figure_of(r, "weight_covered", "" if capacity is not None else
                f"the target was {format_measure('target_coverage', r['target_coverage'])}",
                meaning=f"of the {noun} {'lie' if many else 'lies'} within reach of an access point",
                label=f"{noun[0].upper()}{noun[1:]} covered"),
    ]
    if capacity is not None:
        figures += [Figure("Capacity", amount_of(capacity, weight, noun), "the most an access point may serve"),
                    figure_of(r, "weight_within_capacity", f"the target was "
                            f"{format_measure('target_coverage', r['target_coverage'])}",
                            meaning=f"of the {noun} {'are' if many else 'is'} served by an access point within its "
                                    "capacity")]
    if weight is not None:
        figures.append(figure_of(r, "buildings_covered"))
    if "dwellings_covered" in r and weight != "dwellings":
        figures.append(figure_of(r, "dwellings_covered"))
    over = int(wifi.aps["over_capacity"].sum()) if capacity is not None and "over_capacity" in wifi.aps else 0
    if over:
        head += (f" {count_of(over, 'access points')} {'is' if over == 1 else 'are'} over capacity, the busiest at "
                 f"{times_of(r['max_load'], capacity)} it.")
    busiest = (f"{times_of(r['max_load'], capacity)} the capacity" if over else
               "within the capacity" if capacity else
               f"{times_of(r['max_load'], r['mean_load'])} the mean" if r["mean_load"] > 0 else "")
    figures += [
        figure_of(r, "aps_per_km2"),
        Figure("Mean load", amount_of(r["mean_load"], weight, noun), f"the {noun} an access point serves, on average"),
        Figure("Largest load", amount_of(r["max_load"], weight, noun), f"the {noun} the busiest access point serves",
               busiest),
    ]
    uncovered = r["uncovered_buildings"]
    if uncovered:
        head += (f" {count_of(uncovered, 'inhabited buildings')} {'is' if uncovered == 1 else 'are'} out of reach, "
                 f"at most {format_measure('uncovered_max_m', r['uncovered_max_m'])} from an access point.")
        figures += [figure_of(r, "uncovered_buildings"),
                    figure_of(r, "uncovered_max_m", meaning="how far the farthest of them lies from an access point")]
        out = wifi.buildings[~wifi.buildings["covered"].to_numpy(bool) & wifi.inhabited]
        far = out.sort_values("distance_m", ascending=False).iloc[0]
        which = ("The building out of reach (purple on the map), at" if uncovered == 1 else
                 f"The {uncovered:,} buildings out of reach (purple on the map); the farthest, at")
        look = (f"{which} {place(far.geometry, out.crs)}, is {format_value(far['distance_m'], 'm')} from an access "
                "point.")
    else:
        top = wifi.aps.sort_values("load", ascending=False).iloc[0]
        look = (f"Access point {int(top['ap_id'])}, the busiest, at {place(top.geometry, wifi.aps.crs)}: it "
                f"serves {amount_of(top['load'], weight, noun)}.")
    look += f" The access points are in the layer wifi_aps{suffix}, the ground they reach in wifi_coverage{suffix}."
    caption = ("The buildings, covered (dark grey), out of reach (purple) or with nothing to serve (light grey), under "
               "the ground the access points reach (sky blue) and the access points (vermilion).")
    return Findings("Wi-Fi access points", head, tuple(figures), look, caption)


def wifi_lines(run: AnalysisRun) -> list[str]:
    """Access points, what they cover, their loads and the buildings left out."""
    wifi = run.result
    r = wifi.metrics
    target = f"fewest found for {100 * run.params['target_coverage']:.0f}%"
    how = ("asked" if run.params.get("n_aps") else
           f"{target}, {len(wifi.search)} GNG2D runs" if r["method"] == "gng" else f"{target} by the covering search")
    dw = (f", dwellings {100 * r['dwellings_covered']:.1f}%" if "dwellings_covered" in r and r["weight"] != "dwellings"
          else "")
    buildings = "" if r["weight"] == "buildings" else f", buildings {100 * r['buildings_covered']:.1f}%"
    lines = [f"access pts:  {r['n_aps']} of {r['radius_m']:.0f} m ({how}), {r['aps_per_km2']:.1f} per km²",
             f"covered:     {r['weight']} {100 * r['weight_covered']:.1f}%{buildings}{dw}",
             f"load:        mean {_amount(r['mean_load'], r['weight'], run)}, max "
             f"{_amount(r['max_load'], r['weight'], run)} per access point"]
    if r["uncovered_buildings"]:
        lines.append(f"uncovered:   {r['uncovered_buildings']} buildings, {r['uncovered_mean_m']:.0f} m from an access "
                     f"point on average (at most {r['uncovered_max_m']:.0f} m)")
    return lines


def _library() -> Library:
    from urbangng.domains.wifi import check_access_point_parameters, site_access_points

    return Library((site_access_points,), (check_access_point_parameters,))


ENTRY = Analysis(
    "wifi", "Wi-Fi access points over the inhabited buildings, denser where housing is denser",
    library=_library, kinds=("buildings",), count=None,
    layers=lambda p: ["wifi_aps", "wifi_coverage"], summary=wifi_lines, findings=wifi_findings,
    overrides={"radius_m": {"aliases": ("radius",), "metavar": "METRES"},
               "n_aps": {"aliases": ("aps",), "metavar": "M"},
               "target_coverage": {"aliases": ("coverage",), "metavar": "SHARE"},
               "capacity": {"metavar": "LOAD"}, "study_area": STUDY_AREA,
               "method": {"help": "coverage (the default): the fewest access points for the coverage, by a "
                                  "local search from GNG2D's nodes; gng: GNG2D's nodes as the paper places them"},
               "weight": {"metavar": "COLUMN", "help": "numeric, non-negative column the access points follow and "
                          "the coverage counts (dwellings, floor_area_m2, a population column), or none (every "
                          "building alike)"}},
    key_metrics=("n_aps", "weight_covered", "aps_per_km2", "target_met"))
