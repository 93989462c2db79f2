"""Where a built-up area's density should concentrate: its entry, measures, layers, summary lines and findings."""

from __future__ import annotations

from urbangng.analyses.model import Analysis, AnalysisRun, Library
from urbangng.analyses.parameters import BARRIERS, STUDY_AREA, TILES
from urbangng.analyses.wording import (
    Figure,
    Findings,
    amount_of,
    compared_with,
    count_of,
    crs_text,
    figure_of,
    is_footprint,
    is_plural,
    noun_of,
    place,
    share_against,
)
from urbangng.output.labels import Measure, add_vocabulary, format_measure, format_value

#: What this use's measures and layers are called and mean (:mod:`urbangng.output.labels`).
MEASURES = {
    "balanced": Measure("Balanced", "yes/no", "whether the nodes were moved until each serves about the same"),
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
}
LAYERS = {
    "density_nodes": "the nodes where density should concentrate, ranked by the weight they serve (1: the most)",
    "density_catchments": "the ground each node serves: its buildings, floor area, floor area ratio, dwellings per ha",
}
add_vocabulary(measures=MEASURES, layers=LAYERS)

#: A load spread (coefficient of variation) at most this is "about the same" for every node.
EVEN_CV = 0.3


def density_findings(run: AnalysisRun, suffix: str = "") -> Findings:
    """The nodes, how evenly they share the weight and how near it they lie, each against an even spread."""
    r, result = run.result.metrics, run.result
    weight = r["weight"]
    noun = noun_of(weight, run.kind, is_footprint(run))
    even = "an even spread"
    balance = compared_with(r["load_cv"], r["baseline_load_cv"], "better balanced", "less balanced", even,
                       lower_is_better=True)
    nearer = compared_with(r["mean_distance_m"], r["baseline_mean_distance_m"], "shorter", "longer", even,
                      lower_is_better=True)
    many = is_plural(noun)
    load = (f"Each node serves about the same {'number' if many else 'amount'} of {noun}" if r["load_cv"] <= EVEN_CV
            else f"The nodes' loads differ (load spread CV {r['load_cv']:.2f})")
    if not r["balanced"]:
        load += " (GNG2D's nodes as trained, not balanced)"
    if r.get("n_merged"):
        load += (f" ({r['n_merged']} of the nodes asked merged into a neighbour closer than "
                 f"{format_measure('merge_m', r['merge_m'])}: one place)")
    head = (f"{r['n_nodes']} nodes where {noun} should concentrate, over {count_of(r['n_buildings'], run.kind)} in "
            f"{format_measure('study_area_m2', r['study_area_m2'])}. {load}: the load is {balance} of as many "
            f"points. {format_measure('share_within_400m', r['share_within_400m'])} of the {noun} "
            f"{'lie' if many else 'lies'} within 400 m of {'their' if many else 'its'} node.")
    top = result.nodes.sort_values("rank").iloc[0]
    figures = [
        figure_of(r, "n_nodes"),
        Figure(f"Total {noun}", amount_of(r["total_weight"], weight, noun), "what the nodes share between them"),
        figure_of(r, "load_cv", f"{balance} ({r['baseline_load_cv']:.2f})"),
        Figure("Largest node's share", format_value(result.nodes["share"].max(), "share"),
               f"of the {noun} {'are' if many else 'is'} served by the busiest node",
               f"an equal share is {format_value(1 / len(result.nodes), 'share')}"),
        figure_of(r, "mean_distance_m",
                  f"{nearer} ({format_measure('mean_distance_m', r['baseline_mean_distance_m'])})",
                meaning=f"how far the {noun} {'lie' if many else 'lies'} from the node, on average"),
        figure_of(r, "share_within_400m", share_against(r["share_within_400m"], r["baseline_share_within_400m"], even)),
    ]
    if "share_within_400m_walk" in r:
        figures.append(figure_of(r, "share_within_400m_walk", share_against(
            r["share_within_400m_walk"], r["baseline_share_within_400m_walk"], even)))
    catchments = result.catchments
    sources = run.sources
    guess = (f" (the dwellings of {sources.n_estimated:,} of the {sources.n:,} buildings estimated by their use and "
             "floor area)" if sources is not None and sources.n_estimated else "")
    far = ("floor area over the catchment's area" if not is_footprint(run) else
           "the buildings' footprint over the catchment's area: the data gives no storeys, so this floor area "
           "ratio is the site coverage")
    for column, label, meaning in (("dwellings_per_ha", "Dwellings per ha, by catchment",
                                    "the net density of housing around each node" + guess),
                                   ("far", "Floor area ratio, by catchment", far)):
        values = catchments[column].dropna() if column in catchments else []
        if len(values):
            figures.append(Figure(label, f"{values.min():,.1f} to {values.max():,.1f}", meaning))
    served = catchments.loc[catchments["node_id"] == top["node_id"]]
    density = (f", {served['dwellings_per_ha'].iloc[0]:,.0f} dwellings per ha in its catchment"
               if len(served) and "dwellings_per_ha" in served and served["dwellings_per_ha"].notna().iloc[0] else "")
    look = (f"Node {int(top['node_id'])}, ranked 1, at {place(top.geometry, result.nodes.crs)}: it serves "
            f"{format_value(top['share'], 'share')} of the {noun}{density}. The nodes are in the layer "
            f"density_nodes{suffix} (rank 1 serves the most) and the ground each serves in "
            f"density_catchments{suffix}.")
    caption = (f"The {run.kind} (light grey) under the catchments, shaded by the {noun} each node serves, and the "
               "nodes (vermilion, sized by their share).")
    return Findings("Where density should concentrate", head, tuple(figures), look, caption)


def density_lines(run: AnalysisRun) -> list[str]:
    """Input, nodes, load balance and access, each beside the even-spread baseline."""
    r, result = run.result.metrics, run.result
    return [
        f"input:       {r['n_buildings']:,} {run.kind}, weight {run.params['weight'] or 'none (each alike)'}, "
        "study area "
        f"{r['study_area_m2'] / 1e6:.3f} km² ({crs_text(run.data)})",
        f"nodes:       {r['n_nodes']:,}; heaviest serves {100 * result.nodes['share'].max():.1f}% of the weight"
        + (f" ({r['n_merged']} merged into a balanced neighbour closer than {r['merge_m']:.0f} m, a quarter of "
           "the typical spacing)" if r.get("n_merged") else ""),
        f"balance:     load CV {r['load_cv']:.3f}, Gini {r['load_gini']:.3f} "
        f"(as many points spread evenly: CV {r['baseline_load_cv']:.3f}, Gini {r['baseline_load_gini']:.3f})",
        f"             {result.balance_summary}",
        f"access:      {100 * r['share_within_400m']:.1f}% of the weight within 400 m of its node, mean "
        f"{r['mean_distance_m']:.0f} m (even spread: {100 * r['baseline_share_within_400m']:.1f}%, "
        f"{r['baseline_mean_distance_m']:.0f} m)",
    ] + ([f"walking:     {100 * r['share_within_400m_walk']:.1f}% of the weight within a 400 m walk of its node "
          f"along the streets (even spread: {100 * r['baseline_share_within_400m_walk']:.1f}%)"]
         if "share_within_400m_walk" in r else [])


def _library() -> Library:
    from urbangng.domains.density import check_concentration_parameters, concentration_nodes

    return Library((concentration_nodes,), (check_concentration_parameters,))


ENTRY = Analysis(
    "density", "nodes where a built-up area's density should concentrate, with their catchments",
    library=_library, kinds=("buildings", "parcels"), count="n_nodes",
    layers=lambda p: ["density_nodes", "density_catchments"], summary=density_lines, findings=density_findings,
    kind_defaults={"parcels": {"weight": "area_m2"}},
    overrides={"n_nodes": {"aliases": ("nodes",)}, "study_area": STUDY_AREA, "barriers": BARRIERS, **TILES,
               "balance": {"help": "move GNG2D's nodes until each serves about the same weight (the "
                                   "default; --no-balance: GNG2D's nodes as trained)"},
               "streets": {"type": str, "reference": "roads", "metavar": "FILE",
                           "help": "streets (an OSM extract or a line layer), for the share of the weight "
                                   "within a 400 m walk of its node along them"},
               "weight": {"metavar": "COLUMN", "help": "numeric, non-negative column the nodes follow, or none "
                          "(each building alike)"}},
    key_metrics=("n_nodes", "load_cv", "baseline_load_cv", "share_within_400m", "share_within_400m_walk"))
