"""What each planning use's run found, for a planner: a headline, the figures that matter, what to look at first.

Each function takes an :class:`urbangng.analyses.AnalysisRun` and returns its
:class:`Findings`; the registry names them (``Analysis.findings``), as it
names the summary lines (:mod:`urbangng.summaries`), and the case-study
report (:mod:`urbangng.report`) opens with them. Every figure is a measure
of :data:`urbangng.labels.MEASURES` shown by its label, rounded for its unit,
with its meaning; where the run has a baseline the figure says how the
result compares with it ("68% better balanced than an even spread").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from urbangng.labels import format_measure, format_value, measure, weight_noun

if TYPE_CHECKING:
    from urbangng.analyses import AnalysisRun

__all__ = ["Figure", "Findings", "bike_findings", "density_findings", "hotspot_findings", "mesh_findings",
           "place", "simplify_findings", "wifi_findings"]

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


def _figure(metrics: dict[str, Any], name: str, compared: str = "", *, weight: str | None = None,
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


def _times(ours: float, base: float) -> str:
    """``ours`` as a multiple of ``base`` ("1.5 times"), for figures above it."""
    return f"{ours / base:.1f} times" if base > 0 else "more than"


def _change(ours: float, base: float, better: str, worse: str, *, lower_is_better: bool) -> str:
    """``"68% better balanced"``: how far ``ours`` is from ``base``, in the words of its direction; "" if alike."""
    if base == 0 or math.isclose(ours, base, rel_tol=5e-3):
        return ""
    change = (base - ours) / base if lower_is_better else (ours - base) / base
    return f"{100 * abs(change):.0f}% {better if change > 0 else worse}"


def _compare(ours: float, base: float, better: str, worse: str, what: str, *, lower_is_better: bool) -> str:
    """``"68% better balanced than an even spread"``, or ``"the same as an even spread"``."""
    change = _change(ours, base, better, worse, lower_is_better=lower_is_better)
    return f"{change} than {what}" if change else f"the same as {what}"


def _share_against(ours: float, base: float, what: str) -> str:
    """A share against the baseline's, in percentage points: ``"6.4 points more than an even spread (80.5%)"``."""
    diff = 100 * (ours - base)
    if abs(diff) < 0.05:
        return f"the same as {what} ({format_value(base, 'share')})"
    return f"{abs(diff):.1f} points {'more' if diff > 0 else 'fewer'} than {what} ({format_value(base, 'share')})"


def mesh_findings(run: AnalysisRun) -> Findings:
    """A mesh's size and the ground it covers."""
    mesh = run.result
    area = format_value(mesh.area, "m2")
    return Findings(
        "The triangle mesh",
        f"The {run.kind} were triangulated into a mesh of {mesh.n_vertices:,} vertices and {mesh.n_triangles:,} "
        f"triangles covering {area}.",
        (Figure("Mesh vertices", f"{mesh.n_vertices:,}", "the points of the mesh"),
         Figure("Triangles", f"{mesh.n_triangles:,}", "the triangles between them"),
         Figure("Area covered", area, "the ground the mesh covers")),
        "Open the layer triangles over the input in QGIS: the mesh is what every analysis starts from.",
        "The triangle mesh of the input.")


_SIMPLIFY_CAPTION = "The input mesh (grey) under the simplified mesh (blue) and GNG2D's nodes (vermilion)."


def simplify_findings(run: AnalysisRun) -> Findings:
    """How few nodes stand for the mesh, and how faithfully the simplified mesh keeps its ground and outline."""
    result = run.result
    n, v = len(result.nodes), result.original.n_vertices
    head = (f"{n:,} nodes stand for the {v:,} vertices of the {run.kind}' mesh ({v / n:.1f} times fewer), joined "
            f"into {result.simplified.n_triangles:,} triangles.")
    figures = [Figure("Mesh vertices to nodes", f"{v:,} to {n:,}", "how much GNG2D simplified the input",
                      f"{v / n:.1f} times fewer")]
    quality = run.quality() if run.params.get("evaluate", True) else {"not_measured": "evaluate off"}
    if "not_measured" in quality:
        return Findings("The simplified mesh", head + f" Its quality was not measured ({quality['not_measured']}).",
                        tuple(figures), "Open the layer triangles over the input in QGIS.", _SIMPLIFY_CAPTION)
    q = quality
    head += (f" The simplified mesh covers {format_value(q['area_iou'], 'share')} of the same ground (area overlap, "
             f"IoU {format_measure('area_iou', q['area_iou'])}), its outline strays at most "
             f"{format_measure('hausdorff_m', q['hausdorff_m'])} from the input's, and a vertex lies typically "
             f"{format_measure('quantization_rms_m', q['quantization_rms_m'])} from its node.")
    same_topology = ((q["components_simplified"], q["holes_simplified"])
                     == (q["components_original"], q["holes_original"]))
    figures += [_figure(q, "quantization_rms_m"), _figure(q, "area_iou"), _figure(q, "hausdorff_m"),
                *(_figure(q, key, f"{format_value(q[key] / q['area_original_m2'], 'share')} of the input's area"
                          if q["area_original_m2"] > 0 else "") for key in ("area_bridged_m2", "area_missed_m2")),
                Figure("Pieces and holes", f"{q['components_simplified']} and {q['holes_simplified']}",
                       "separate pieces of ground and holes in it",
                       "as in the input" if same_topology else
                       f"the input has {q['components_original']} and {q['holes_original']}"),
                _figure(q, "density_spearman"),
                Figure("Folded or degenerate triangles",
                       f"{(q['n_inverted'] or 0) + q['n_degenerate']:,}", "triangles turned over or with no area")]
    return Findings(
        "The simplified mesh", head, tuple(figures),
        "Open the layer triangles over the input in QGIS: where the two differ, the simplification bridged "
        f"{format_measure('area_bridged_m2', q['area_bridged_m2'])} and left out "
        f"{format_measure('area_missed_m2', q['area_missed_m2'])}.", _SIMPLIFY_CAPTION)


def density_findings(run: AnalysisRun) -> Findings:
    """The nodes, how evenly they share the weight and how near it they lie, each against an even spread."""
    r, result = run.result.metrics, run.result
    weight = r["weight"]
    noun = weight_noun(weight, "buildings")
    even = "an even spread"
    balance = _compare(r["load_cv"], r["baseline_load_cv"], "better balanced", "less balanced", even,
                       lower_is_better=True)
    nearer = _compare(r["mean_distance_m"], r["baseline_mean_distance_m"], "shorter", "longer", even,
                      lower_is_better=True)
    head = (f"{r['n_nodes']} nodes where {noun} should concentrate, over {r['n_buildings']:,} {run.kind} in "
            f"{format_measure('study_area_m2', r['study_area_m2'])}. Each node serves about the same amount of "
            f"{noun}: the load is {balance} of as many points. "
            f"{format_measure('share_within_400m', r['share_within_400m'])} of the {noun} lies within 400 m of its "
            "node.")
    top = result.nodes.sort_values("rank").iloc[0]
    figures = [
        _figure(r, "n_nodes"),
        _figure(r, "total_weight", weight=weight, meaning=f"the {noun} the nodes share between them",
                label=f"Total {noun}"),
        _figure(r, "load_cv", f"{balance} ({r['baseline_load_cv']:.2f})"),
        Figure("Largest node's share", format_value(result.nodes["share"].max(), "share"),
               f"of the {noun} is served by the busiest node",
               f"an equal share is {format_value(1 / len(result.nodes), 'share')}"),
        _figure(r, "mean_distance_m", f"{nearer} ({format_measure('mean_distance_m', r['baseline_mean_distance_m'])})"),
        _figure(r, "share_within_400m", _share_against(r["share_within_400m"], r["baseline_share_within_400m"], even)),
    ]
    if "share_within_400m_walk" in r:
        figures.append(_figure(r, "share_within_400m_walk", _share_against(
            r["share_within_400m_walk"], r["baseline_share_within_400m_walk"], even)))
    catchments = result.catchments
    for column, label, meaning in (("dwellings_per_ha", "Dwellings per ha, by catchment", "the net density of "
                                    "housing around each node"),
                                   ("far", "Floor area ratio, by catchment", "floor area over the catchment's area")):
        values = catchments[column].dropna() if column in catchments else []
        if len(values):
            figures.append(Figure(label, f"{values.min():,.1f} to {values.max():,.1f}", meaning))
    served = catchments.loc[catchments["node_id"] == top["node_id"]]
    density = (f", {served['dwellings_per_ha'].iloc[0]:,.0f} dwellings per ha in its catchment"
               if len(served) and "dwellings_per_ha" in served and served["dwellings_per_ha"].notna().iloc[0] else "")
    look = (f"Node {int(top['node_id'])}, ranked 1, at {place(top.geometry, result.nodes.crs)}: it serves "
            f"{format_value(top['share'], 'share')} of the {noun}{density}. The nodes are in the layer density_nodes "
            "(rank 1 serves the most) and the ground each serves in density_catchments.")
    caption = (f"The buildings (light grey) under the catchments, shaded by the {noun} each node serves, and the "
               "nodes (vermilion, sized by their share).")
    return Findings("Where density should concentrate", head, tuple(figures), look, caption)


def hotspot_findings(run: AnalysisRun) -> Findings:
    """The hot points' pull against an even share, and whether Gi* finds them in significant clusters."""
    r, result = run.result.metrics, run.result
    value = None if r["value"] == "features" else r["value"]
    noun = weight_noun(value, run.kind)
    k = r["n_points"]
    top_n = min(3, k)
    even_top = top_n / k
    points = result.points.sort_values("rank")
    first = points.iloc[0]
    head = (f"The {k} hot points of {noun} across {r['n_features']:,} {run.kind} in "
            f"{format_measure('study_area_m2', r['study_area_m2'])}. The top {top_n} draw "
            f"{format_measure('top3_share', r['top3_share'])} of the {noun}, {_times(r['top3_share'], even_top)} "
            f"what {top_n} of {k} points would draw if each drew alike.")
    figures = [
        _figure(r, "n_points"),
        _figure(r, "top3_share",
                f"{_times(r['top3_share'], even_top)} an even share ({format_value(even_top, 'share')})",
                meaning=f"of the {noun} is drawn by the three hottest points"),
        Figure("Score of the hottest point", f"{first['score']:.2f}", "what it draws over an even share of the "
               f"{noun}", "1 is an even share"),
        _figure(r, "load_gini"),
    ]
    if "gi_hot_share" in r:
        figures += [
            Figure("Significant hot cells", f"{r['gi_hot_cells']:,} of {r['gi_cells']:,}",
                   f"cells of {format_measure('gi_cell_m', r['gi_cell_m'])} whose surroundings hold markedly more "
                   f"{noun} than the average (Gi*, false-discovery rate 5%)"),
            _figure(r, "gi_hot_share"), _figure(r, "gi_hot_share_top3"),
        ]
        head += (f" Gi* finds significant hot clusters in {r['gi_hot_cells']} of {r['gi_cells']} cells, and "
                 f"{format_measure('gi_hot_share_top3', r['gi_hot_share_top3'])} of the top {top_n} lie in one."
                 if r["gi_hot_cells"] else
                 f" Gi* finds no significant hot cluster: the {noun} is not markedly concentrated, so weigh the "
                 "ranking with care.")
    for key, study in run.extras.items():
        if key.startswith("stability_drop_"):
            what = "from run to run" if study.drop == 0 else f"with {100 * study.drop:.0f}% of the features dropped"
            figures.append(Figure(f"Stable top {study.top_k}, {what}", format_value(study.same_set, "share"),
                                  f"of the pairs of {study.runs} runs give the same top {study.top_k} (within "
                                  f"{study.match_m:.0f} m)",
                                  f"they move {study.match_distance_median_m:.0f} m (median)"))
    cluster = ""
    if "gi_hot" in points and "gi_hot_share" in r:
        cluster = " It lies in a significant hot cluster." if bool(first["gi_hot"]) else \
            " It lies in no significant hot cluster."
    look = (f"Hot point 1 at {place(first.geometry, result.points.crs)}: it draws "
            f"{format_value(first['share'], 'share')} of the {noun}, {first['score']:.2f} times an even share, from "
            f"{int(first['features']):,} {run.kind}.{cluster} The points are in the layer hotspots (numbered by rank "
            "on the map), the ground each draws from in hotspot_areas"
            + (", the Gi* cells in gi_star_cells." if "gi_hot_share" in r else "."))
    caption = (f"The {run.kind} (dark grey) over the ground each hot point draws from, shaded by score; the hot "
               "points are numbered by rank"
               + ("; the dashed outline marks Gi*'s significant hot clusters." if r.get("gi_hot_cells") else "."))
    return Findings("Hot points for urban acupuncture", head, tuple(figures), look, caption)


def bike_findings(run: AnalysisRun) -> Findings:
    """The network's size, connection and directness, beside the other link rules on the same key nodes."""
    net = run.result
    r, table = net.metrics, net.comparison
    chosen = r["link"]
    others = [name for name in table.index if name != chosen]
    pieces = "one connected network" if r["n_components"] == 1 else f"{r['n_components']} separate pieces"
    head = (f"A bike network of {r['n_links']} links and {format_measure('length_km', r['length_km'])} along the "
            f"streets, joining {r['n_nodes']} key nodes that GNG2D placed where the weighted streets are dense, in "
            f"{pieces}. The links follow {LINK_RULES.get(chosen, chosen)}.")

    def against(column: str, better: str, worse: str, *, unit: str) -> str:
        return "; ".join(_compare(table.loc[chosen, column], table.loc[o, column], better, worse,
                                  f"{LINK_RULES.get(o, o).split(' (')[0]} ({format_value(table.loc[o, column], unit)})",
                                  lower_is_better=False) for o in others)

    if "mst" in others:
        tree = table.loc["mst"]
        longer = _change(r["length_km"], tree["length_km"], "longer", "shorter", lower_is_better=False)
        efficient = _change(r["efficiency"], tree["efficiency"], "more efficient", "less efficient",
                            lower_is_better=False)
        if longer and efficient:
            head += (f" Against the shortest tree joining the same nodes ({format_value(tree['length_km'], 'km')}), "
                     f"it is {longer} and {efficient} at joining every pair of key nodes.")
    figures = [
        _figure(r, "n_nodes", meaning="the points the network joins, placed by GNG2D on the streets"),
        _figure(r, "n_links"),
        _figure(r, "length_km", against("length_km", "longer", "shorter", unit="km")),
        Figure("Separate pieces", f"{r['n_components']}", measure("n_components").meaning),
        _figure(r, "directness", against("directness", "more direct", "less direct", unit="ratio")),
        _figure(r, "efficiency", against("efficiency", "more efficient", "less efficient", unit="ratio")),
        _figure(r, "coverage_km2", against("coverage_km2", "more", "less", unit="km2")),
    ]
    if "buildings_within_300m" in r:
        figures.append(_figure(r, "buildings_within_300m"))
    if r["n_unrouted"]:
        figures.append(_figure(r, "n_unrouted"))
    links = net.links
    if len(links):
        worst = links.sort_values("detour", ascending=False).iloc[0]
        look = (f"The link between key nodes {int(worst['from'])} and {int(worst['to'])}, near "
                f"{place(worst.geometry, links.crs)}: its route is {worst['detour']:.1f} times the straight line "
                f"({format_value(worst['length_m'], 'm')} against {format_value(worst['straight_m'], 'm')}), where "
                "a more direct street or a new crossing would help most. The links are in the layer bike_links "
                "(sort by the detour factor), the whole network in bike_network.")
    else:
        look = "No link was found: check the street network and the key nodes in the layer bike_nodes."
    caption = "The streets (grey) under the bike network's links (blue) and the key nodes (vermilion, sized by weight)."
    return Findings("A bike network along the streets", head, tuple(figures), look, caption)


def wifi_findings(run: AnalysisRun) -> Findings:
    """The access points, what they cover against the target, their loads, and what is left out."""
    wifi = run.result
    r = wifi.metrics
    weight = r["weight"]
    noun = weight_noun(weight, "buildings")
    radius = r["radius_m"]
    # A planner's rule of thumb to compare with: a regular hexagonal layout that covers the whole study area.
    regular = math.ceil(wifi.study_area.area / (1.5 * math.sqrt(3) * radius**2))
    fewer = _change(r["n_aps"], regular, "fewer", "more", lower_is_better=True)
    target = f"the target was {format_measure('target_coverage', r['target_coverage'])}: " + (
        "met" if r["target_met"] else "not met")
    head = (f"{r['n_aps']} access points of {format_value(radius, 'm')} reach cover "
            f"{format_measure('weight_covered', r['weight_covered'])} of the {noun} ({target}). A regular layout "
            f"covering the whole study area would need about {regular}"
            + (f"; these are {fewer}." if fewer else ", as many."))
    figures = [
        _figure(r, "n_aps", f"{fewer or 'as many as'}{' than' if fewer else ''} a regular hexagonal layout over "
                f"the whole study area ({regular})"),
        _figure(r, "radius_m"),
        _figure(r, "weight_covered", f"the target was {format_measure('target_coverage', r['target_coverage'])}",
                meaning=f"of the {noun} lies within reach of an access point"),
    ]
    if weight != "buildings":
        figures.append(_figure(r, "buildings_covered"))
    if "dwellings_covered" in r and weight != "dwellings":
        figures.append(_figure(r, "dwellings_covered"))
    figures += [
        _figure(r, "aps_per_km2"),
        _figure(r, "mean_load", weight=weight, meaning=f"the {noun} an access point serves, on average"),
        _figure(r, "max_load", f"{_times(r['max_load'], r['mean_load'])} the mean", weight=weight,
                meaning=f"the {noun} the busiest access point serves"),
    ]
    if "weight_within_capacity" in r:
        figures.append(_figure(r, "weight_within_capacity"))
    if r["uncovered_buildings"]:
        head += (f" {r['uncovered_buildings']:,} inhabited buildings are out of reach, at most "
                 f"{format_measure('uncovered_max_m', r['uncovered_max_m'])} from an access point.")
        figures += [_figure(r, "uncovered_buildings"),
                    _figure(r, "uncovered_max_m", meaning="how far the farthest of them lies from an access point")]
        out = wifi.buildings[~wifi.buildings["covered"].to_numpy(bool)]
        if weight in out:  # the inhabited ones: an empty building needs no access point
            out = out[out[weight].fillna(0).to_numpy(float) > 0]
        far = out.sort_values("distance_m", ascending=False).iloc[0]
        look = (f"The {r['uncovered_buildings']:,} buildings out of reach (purple on the map); the farthest, at "
                f"{place(far.geometry, out.crs)}, is {format_value(far['distance_m'], 'm')} from an access point. "
                "The access points are in the layer wifi_aps, the ground they reach in wifi_coverage.")
    else:
        busiest = wifi.aps.sort_values("load", ascending=False).iloc[0]
        look = (f"Access point {int(busiest['ap_id'])}, the busiest, at {place(busiest.geometry, wifi.aps.crs)}: it "
                f"serves {format_value(busiest['load'], 'weight', weight=weight)}. The access points are in the "
                "layer wifi_aps, the ground they reach in wifi_coverage.")
    caption = ("The buildings, covered (dark grey), out of reach (purple) or with nothing to serve (light grey), under "
               "the ground the access points reach (sky blue) and the access points (vermilion).")
    return Findings("Wi-Fi access points", head, tuple(figures), look, caption)
