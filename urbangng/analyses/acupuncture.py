"""Urban acupuncture, the hot points: its entry, measures, layers, summary lines and findings."""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from importlib.util import find_spec
from typing import Any

from urbangng._errors import ParameterError
from urbangng.analyses.model import Analysis, AnalysisRun, Library
from urbangng.analyses.parameters import STUDY_AREA, Parameter
from urbangng.analyses.wording import (
    Figure,
    Findings,
    count_of,
    crs_text,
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
    "n_points": Measure("Hot points", "count", "the points where projects should act"),
    "value": Measure("Value", "text", "the column whose amount makes a place hot"),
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
}
LAYERS = {
    "hotspots": "the hot points, ranked by score (with the Gi* check at each, when it ran)",
    "hotspot_areas": "the ground each hot point draws from",
    "gi_star_cells": "the Gi* grid: each cell's z-score, p-value and whether it is a significant hot cluster",
}
add_vocabulary(measures=MEASURES, layers=LAYERS)

STABILITY = Parameter("stability", int, None, "also rerun this many times with other seeds (and with 5% of the "
                       "features dropped) and report how much the top 3 move", nullable=True, group="run",
                       metavar="RUNS", low=2)


def hotspot_findings(run: AnalysisRun, suffix: str = "") -> Findings:
    """The hot points' pull against an even share, and whether Gi* finds them in significant clusters."""
    r, result = run.result.metrics, run.result
    value = None if r["value"] == "features" else r["value"]
    noun = noun_of(value, run.kind, is_footprint(run))
    k = r["n_points"]
    points = result.points.sort_values("rank")
    first = points.iloc[0]
    head = (f"The {k} hot points of {noun} across {count_of(r['n_features'], run.kind)} in "
            f"{format_measure('study_area_m2', r['study_area_m2'])}.")
    figures = [figure_of(r, "n_points")]
    if k > 3:  # the top 3 of more than 3: against what 3 points would draw if each drew alike
        even_top = 3 / k
        head += (f" The top 3 draw {format_measure('top3_share', r['top3_share'])} of the {noun}, "
                 f"{times_of(r['top3_share'], even_top)} what 3 of {k} points would draw if each drew alike.")
        even_share = f"{times_of(r['top3_share'], even_top)} an even share ({format_value(even_top, 'share')})"
        figures.append(figure_of(r, "top3_share", even_share,
                               meaning=f"of the {noun} {'are' if is_plural(noun) else 'is'} drawn by the three "
                                       "hottest points"))
    else:
        head += (f" The hottest draws {format_value(first['share'], 'share')} of the {noun}, "
                 f"{first['score']:.2f} times an even share.")
    figures += [Figure("Score of the hottest point", f"{first['score']:.2f}", "what it draws over an even share of "
                       f"the {noun}", "1 is an even share"),
                figure_of(r, "load_gini")]
    gi = "gi_hot_share" in r  # the Gi* check ran
    if gi:
        figures += [
            Figure("Significant hot cells", f"{r['gi_hot_cells']:,} of {r['gi_cells']:,}",
                   f"cells of {format_measure('gi_cell_m', r['gi_cell_m'])} whose surroundings hold markedly more "
                   f"{noun} than the average (Gi*, false-discovery rate 5%)"),
            figure_of(r, "gi_hot_share"), figure_of(r, "gi_hot_share_top3"),
        ]
        head += (f" Gi* finds significant hot clusters in {r['gi_hot_cells']} of {r['gi_cells']} cells, and "
                 f"{format_measure('gi_hot_share_top3', r['gi_hot_share_top3'])} of the top {min(3, k)} lie in one."
                 if r["gi_hot_cells"] else
                 f" Gi* finds no significant hot cluster: the {noun} {'are' if is_plural(noun) else 'is'} not markedly "
                 "concentrated, so weigh the ranking with care.")
    elif run.params.get("gi_star") is not False:  # asked for or left to the default, but esda is missing
        head += " Gi*'s check of the hot points did not run: it needs esda (pip install \"urbangng[stats]\")."
    for key, study in run.extras.items():
        if key.startswith("stability_drop_"):
            what = "from run to run" if study.drop == 0 else f"with {100 * study.drop:.0f}% of the features dropped"
            figures.append(Figure(f"Stable top {study.top_k}, {what}", format_value(study.same_set, "share"),
                                  f"of the pairs of {study.runs} runs give the same top {study.top_k} (within "
                                  f"{study.match_m:.0f} m)",
                                  f"they move {study.match_distance_median_m:.0f} m (median)"))
    cluster = ""
    if "gi_hot" in points and gi:
        cluster = " It lies in a significant hot cluster." if bool(first["gi_hot"]) else \
            " It lies in no significant hot cluster."
    look = (f"Hot point 1 at {place(first.geometry, result.points.crs)}: it draws "
            f"{format_value(first['share'], 'share')} of the {noun}, {first['score']:.2f} times an even share, from "
            f"{count_of(int(first['features']), run.kind)}.{cluster} The points are in the layer hotspots{suffix} "
            f"(numbered by rank on the map), the ground each draws from in hotspot_areas{suffix}"
            + (f", the Gi* cells in gi_star_cells{suffix}." if gi else "."))
    caption = (f"The {run.kind} (dark grey) over the ground each hot point draws from, shaded by score; the hot "
               "points are numbered by rank"
               + ("; the dashed outline marks Gi*'s significant hot clusters." if r.get("gi_hot_cells") else "."))
    return Findings("Hot points for urban acupuncture", head, tuple(figures), look, caption)


def hotspot_lines(run: AnalysisRun) -> list[str]:
    """Input, the hot points' pull, the Gi* check and the stability study when one ran."""
    r, top = run.result.metrics, run.result.points.iloc[:3]
    lines = [
        f"input:       {r['n_features']:,} {run.kind}, "
        f"{'counted' if r['value'] == 'features' else 'value ' + str(r['value'])}, study area "
        f"{r['study_area_m2'] / 1e6:.3f} km² ({crs_text(run.data)})",
        f"hot points:  {r['n_points']}; the top 3 attract {100 * r['top3_share']:.1f}% of the weight "
        f"(scores {', '.join(f'{v:.2f}' for v in top['score'])}; 1 = an even share), load Gini "
        f"{r['load_gini']:.3f}",
    ]
    if "gi_hot_share" in r:
        lines.append(f"Gi*:         {r['gi_hot_cells']} of {r['gi_cells']} cells of {r['gi_cell_m']:.0f} m are "
                     f"significant hot clusters (FDR 0.05); {100 * r['gi_hot_share']:.0f}% of the hot points and "
                     f"{100 * r['gi_hot_share_top3']:.0f}% of the top 3 lie in one")
    elif run.params.get("gi_star") is not False:
        lines.append("Gi*:         not checked: install esda (pip install 'urbangng[stats]')")
    for key, study in run.extras.items():
        if key.startswith("stability_drop_"):
            what = "as given" if study.drop == 0 else f"{100 * study.drop:.0f}% dropped"
            lines.append(f"stability:   {what}: the top {study.top_k} are the same set in {100 * study.same_set:.0f}% "
                         f"of the pairs of {study.runs} runs (within {study.match_m:.0f} m), move "
                         f"{study.match_distance_median_m:.0f} m (median), share "
                         f"{100 * study.feature_jaccard_mean:.0f}% of their features")
    return lines


def _gi_star_cells(params: Mapping[str, Any]) -> list[str]:
    """The Gi* layer, when the check runs: asked for, or left to the default and esda installed."""
    gi_star = params.get("gi_star")
    return ["gi_star_cells"] if gi_star or (gi_star is None and find_spec("esda") is not None) else []


def _run_hotspots(run: AnalysisRun, data: Any, call: dict[str, Any], *, random_state: Any, progress: bool) -> Any:
    from urbangng.domains import hotspot_stability, hotspots

    runs = run.params.get("stability")
    result = hotspots(data, call.pop("n_points"), random_state=random_state, progress=progress, **call)
    if runs:
        top_k = min(3, result.metrics["n_points"])
        keep = {k: v for k, v in call.items() if k in inspect.signature(hotspot_stability).parameters
                or k in run.analysis.gng_names}
        for drop in (0.0, 0.05):
            run.extras[f"stability_drop_{drop:g}"] = hotspot_stability(
                data, result.metrics["n_points"], top_k=top_k, runs=runs, drop=drop,
                random_state=random_state or 0, **keep)
    return result


def _check_stability(n_points: int, *, stability: int | None = None, value: Any = None,
                     random_state: Any = None, **gng_params: Any) -> None:
    """The stability study's parameters (``hotspots --stability RUNS``), checked like the study checks them."""
    from urbangng.domains import check_stability_parameters

    if stability is not None:
        try:
            check_stability_parameters(n_points, top_k=min(3, n_points), runs=stability, drop=0.05, value=value,
                                       random_state=random_state or 0, **gng_params)
        except ParameterError as exc:  # the study's runs are this run's stability
            text = str(exc)
            raise ParameterError("stability" + text[len("runs"):] if text.startswith("runs ") else text) from None


def _library() -> Library:
    from urbangng.domains.acupuncture import check_hotspot_parameters, hotspots

    return Library((hotspots,), (check_hotspot_parameters, _check_stability))


ENTRY = Analysis(
    "hotspots", "the few hot points where projects should act (urban acupuncture), checked with Gi*",
    library=_library, kinds=("features", "buildings", "parcels"), count="n_points", extra=(STABILITY,),
    layers=lambda p: ["hotspots", "hotspot_areas", *_gi_star_cells(p)],
    summary=hotspot_lines, findings=hotspot_findings,
    overrides={"n_points": {"aliases": ("points",)}, "study_area": STUDY_AREA,
               "gi_star": {"aliases": ("gi",)},
               "gi_cell_m": {"aliases": ("gi_cell",), "metavar": "METRES"},
               "gi_permutations": {"metavar": "N"},
               "value": {"metavar": "COLUMN", "help": "numeric, non-negative column calling for intervention "
                         "(vacancy, deprivation, dwellings), or none (the default: each feature alike, so the "
                         "hot points follow building density)"},
               "n_iter": {"help": "It, total signals (default here: 30000 * n_points)"},
               "schedule": {"help": "step schedule (default here: exponential)"}},
    runner=_run_hotspots, key_metrics=("n_points", "top3_share", "load_gini"), buildings_by_schema=True)
