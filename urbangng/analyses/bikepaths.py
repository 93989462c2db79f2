"""A bike network along the streets: its entry, measures, layers, summary lines and findings."""

from __future__ import annotations

from urbangng.analyses.model import Analysis, AnalysisRun, Library
from urbangng.analyses.parameters import Parameter
from urbangng.analyses.wording import (
    LINK_RULES,
    Figure,
    Findings,
    change_words,
    compared_with,
    count_of,
    crs_text,
    figure_of,
    place,
)
from urbangng.output.labels import Measure, add_vocabulary, format_measure, format_value, measure

#: What this use's measures and layers are called and mean (:mod:`urbangng.output.labels`).
MEASURES = {
    "link": Measure("Link rule", "text", "how the key nodes were joined into a network"),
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
}
LAYERS = {
    "bike_nodes": "the key nodes, on the streets",
    "bike_links": "each link's route along the streets, with its length and detour factor",
    "bike_network": "the whole network as one line",
    "bike_links_mesh": "the links GNG2D's mesh would give, to compare",
    "bike_links_mst": "the links of the shortest tree joining the key nodes, to compare",
    "bike_links_greedy_triangulation": "the links of the greedy triangulation, to compare",
}
add_vocabulary(measures=MEASURES, layers=LAYERS)

LINKS = ("mesh", "mst", "greedy_triangulation")


BASELINES = Parameter("baselines", bool, False, "also write the links of the other two rules", group="run")


def bike_findings(run: AnalysisRun, suffix: str = "") -> Findings:
    """The network's size, connection and directness, beside the other link rules on the same key nodes."""
    net = run.result
    r, table = net.metrics, net.comparison
    chosen = r["link"]
    others = [name for name in table.index if name != chosen]
    caption = "The streets (grey) under the bike network's links (blue) and the key nodes (vermilion, sized by weight)."
    if not r["n_links"]:
        return Findings(
            "A bike network along the streets",
            f"No link could be made between the {r['n_nodes']} key nodes along the streets with "
            f"{LINK_RULES.get(chosen, chosen)}: there is no network to show.",
            (figure_of(r, "n_nodes"), figure_of(r, "n_links"), figure_of(r, "n_unrouted")),
            f"The key nodes in the layer bike_nodes{suffix}, and the street network: check that its streets are "
            "open to bikes and that the longest link allowed is long enough to join them.",
            "The streets (grey) and the key nodes (vermilion, sized by weight), with no link between them.")
    pieces = "one connected network" if r["n_components"] == 1 else f"{r['n_components']} separate pieces"
    head = (f"A bike network of {count_of(r['n_links'], 'links')} and {format_measure('length_km', r['length_km'])} "
            f"along the streets, joining {r['n_nodes']} key nodes that GNG2D placed where the weighted streets are "
            f"dense, in {pieces}. The links follow {LINK_RULES.get(chosen, chosen)}.")

    def against(column: str, better: str, worse: str, *, unit: str) -> str:
        return "; ".join(compared_with(table.loc[chosen, column], table.loc[o, column], better, worse,
                                  f"{LINK_RULES.get(o, o).split(' (')[0]} ({format_value(table.loc[o, column], unit)})",
                                  lower_is_better=False) for o in others)

    if "mst" in others:
        tree = table.loc["mst"]
        longer = change_words(r["length_km"], tree["length_km"], "longer", "shorter", lower_is_better=False)
        efficient = change_words(r["efficiency"], tree["efficiency"], "more efficient", "less efficient",
                            lower_is_better=False)
        if longer and efficient:
            head += (f" Against the shortest tree joining the same nodes ({format_value(tree['length_km'], 'km')}), "
                     f"it is {longer} and {efficient} at joining every pair of key nodes.")
    figures = [
        figure_of(r, "n_nodes", meaning="the points the network joins, placed by GNG2D on the streets"),
        figure_of(r, "n_links"),
        figure_of(r, "length_km", against("length_km", "longer", "shorter", unit="km")),
        Figure("Separate pieces", f"{r['n_components']}", measure("n_components").meaning),
        figure_of(r, "directness", against("directness", "more direct", "less direct", unit="ratio")),
        figure_of(r, "efficiency", against("efficiency", "more efficient", "less efficient", unit="ratio")),
        figure_of(r, "coverage_km2", against("coverage_km2", "more", "less", unit="km2")),
    ]
    if "buildings_within_300m" in r:
        figures.append(figure_of(r, "buildings_within_300m"))
    if r["n_unrouted"]:
        figures.append(figure_of(r, "n_unrouted"))
    worst = net.links.sort_values("detour", ascending=False).iloc[0]
    look = (f"The link between key nodes {int(worst['from'])} and {int(worst['to'])}, near "
            f"{place(worst.geometry, net.links.crs)}: its route is {worst['detour']:.1f} times the straight line "
            f"({format_value(worst['length_m'], 'm')} against {format_value(worst['straight_m'], 'm')}), where a "
            f"more direct street or a new crossing would help most. The links are in the layer bike_links{suffix} "
            f"(sort by the detour factor), the whole network in bike_network{suffix}.")
    return Findings("A bike network along the streets", head, tuple(figures), look, caption)


def bike_lines(run: AnalysisRun) -> list[str]:
    """The streets, the key nodes and the three link rules side by side (the chosen one starred)."""
    net, with_buildings = run.result, run.params.get("buildings") is not None
    network_type = run.params.get("network_type") or getattr(run.data, "network_type", None)
    lines = [f"streets:     {run.data.describe()}" + (f", {network_type} network" if network_type else "")
             + f" ({crs_text(run.data)})", f"key nodes:   {len(net.nodes)}",
             f"{'':22s}{'links':>6s} {'km':>7s} {'parts':>5s} {'cover km²':>9s} {'directness':>10s} "
             f"{'efficiency':>10s}" + (f" {'bldgs 300 m':>11s}" if with_buildings else "")]
    for name, row in net.comparison.iterrows():
        mark = "*" if name == run.params["link"] else " "
        line = (f"{mark}{name:21s}{int(row['n_links']):6d} {row['length_km']:7.2f} {int(row['n_components']):5d} "
                f"{row['coverage_km2']:9.2f} {row['directness']:10.3f} {row['efficiency']:10.3f}")
        if with_buildings:
            line += f" {100 * row['buildings_within_300m']:10.1f}%"
        lines.append(line)
    if net.metrics["n_unrouted"]:
        lines.append(f"unrouted:    {net.metrics['n_unrouted']} link(s) found no street path open to bikes")
    if net.metrics["n_street_parts"] > 1:
        lines.append(f"parts:       the key nodes lie in {net.metrics['n_street_parts']} parts of the street graph "
                     "that no bikeable street joins; links stay within a part")
    return lines


def _library() -> Library:
    from urbangng.domains.bikepaths import check_network_parameters, design_network

    return Library((design_network,), (check_network_parameters,))


ENTRY = Analysis(
    "bikepaths", "a bike network: GNG2D key nodes over the weighted streets, links routed along them",
    library=_library, kinds=("roads",), count="n_nodes", extra=(BASELINES,),
    layers=lambda p: ["bike_nodes", "bike_links", "bike_network"] + (
        [f"bike_links_{o}" for o in LINKS if o != p.get("link", "mesh")] if p.get("baselines") else []),
    summary=bike_lines, findings=bike_findings,
    gdfs=lambda run: run.result.to_gdfs(baselines=run.params["baselines"]),
    overrides={"n_nodes": {"aliases": ("nodes",)}, "link": {"value_aliases": {"greedy": "greedy_triangulation"}},
               "max_link_m": {"aliases": ("max_link",), "metavar": "METRES"},
               "buildings": {"type": str, "reference": "buildings", "metavar": "FILE",
                             "help": "buildings, for the share within 300 m of the network"},
               "weight": {"metavar": "COLUMN", "help": "importance of a street for the key nodes: road_class "
                          "(motorway 6 ... residential 1, paths 0.5), a numeric column of the streets, or none "
                          "(every junction alike)"}},
    key_metrics=("n_links", "length_km", "coverage_share"))
