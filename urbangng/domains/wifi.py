"""Wi-Fi access points over inhabited areas, closer together where houses are denser.

A building is covered when its centroid lies within ``radius_m`` of an access
point. Two placements:

- ``method="coverage"`` (the default): GNG2D's density-proportional nodes
  (over the mesh of the buildings weighted by dwellings, or floor area) are
  the start of a local search for the partial set covering problem over the
  inhabited buildings' centroids (:mod:`urbangng.domains._covering`): the
  fewest access points covering the target share of the weight, or the most
  weight with a given number.
- ``method="gng"``: the GNG2D nodes themselves, as the paper places them
  (node density grows with about the square root of the weight's density);
  the count is searched by running GNG2D at several sizes.

With a ``capacity``, loads go to the access points by a min-cost assignment
(the nearest within range with room, a building's weight split if need be);
only the weight no assignment can hold overloads its nearest access point.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import shapely

from urbangng._errors import DataError, ParameterError
from urbangng._support.constraints import Choice, Number, constrained, parameter_check
from urbangng._support.feedback import warn
from urbangng.domains._catchments import (
    STUDY_AREA,
    WEIGHT,
    feature_layer,
    gng_run,
    nearest,
    numeric_column,
    optional_column,
    serve,
    with_weight_column,
)
from urbangng.domains._covering import assign_loads, coverage_of
from urbangng.output.labels import add_vocabulary
from urbangng.output.palette import COVERAGE, NODES
from urbangng.output.styles import Style, add_rules
from urbangng.results import LayeredResult

if TYPE_CHECKING:
    import geopandas as gpd
    from matplotlib.axes import Axes
    from numpy.typing import ArrayLike, NDArray

    from urbangng.simplification import Simplification

__all__ = [
    "AccessPoints",
    "site_access_points",
    "check_access_point_parameters",
]

#: How QGIS draws this use's layers (:mod:`urbangng.output.styles`) and what its fields are called.
STYLES = {"wifi_aps": Style(color=NODES, field="load", size=3.0),
          "wifi_coverage": Style(color=COVERAGE, opacity=0.3)}
FIELDS = {"ap_id": "Access point", "load": "Load served", "over_capacity": "Over capacity", "radius_m": "Radius (m)"}
add_rules(STYLES)
add_vocabulary(fields=FIELDS)

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class AccessPoints(LayeredResult):
    """Result of :func:`site_access_points`.

    Attributes
    ----------
    aps : GeoDataFrame
        Layer ``wifi_aps`` (Point): ``ap_id``, ``buildings`` (covered
        inhabited buildings it serves: within the radius, nearest to it), ``dwellings`` (theirs,
        when known), ``load`` (their weight), ``over_capacity`` (when a
        capacity is given).
    coverage : GeoDataFrame
        Layer ``wifi_coverage`` (Polygon or MultiPolygon): the coverage discs,
        dissolved (clipped to the study area only when one was given), with
        ``area_m2``.
    buildings : GeoDataFrame
        The buildings with ``ap_id`` (the nearest access point; with a
        capacity, the one serving most of the building), ``distance_m`` (to
        that access point) and ``covered`` (within the radius of any).
    metrics : dict
        See :func:`site_access_points`.
    search : list of dict
        With ``method="gng"`` and ``n_aps=None``: every number of access
        points tried, with the coverage it reached (empty otherwise).
    simplification : Simplification
        The GNG2D run behind the access points: the access points themselves
        (``method="gng"``), or the start of the local search.
    study_area : shapely Geometry
        The study area (the one given, or the buildings' own ground), over which ``aps_per_km2`` counts.
    """

    aps: gpd.GeoDataFrame
    coverage: gpd.GeoDataFrame
    buildings: gpd.GeoDataFrame = field(repr=False)
    metrics: dict[str, Any]
    search: list[dict[str, float]] = field(repr=False)
    simplification: Simplification = field(repr=False)
    study_area: shapely.Geometry = field(repr=False)

    def to_gdfs(self) -> dict[str, gpd.GeoDataFrame]:
        """Layers ``wifi_aps`` and ``wifi_coverage``."""
        return {"wifi_aps": self.aps, "wifi_coverage": self.coverage}

    @property
    def inhabited(self) -> np.ndarray:
        """Which of :attr:`buildings` are to be covered: weight > 0 (an empty one out of reach is no gap)."""
        weight = self.metrics["weight"]
        if weight not in self.buildings:  # unweighted: every building alike
            return np.ones(len(self.buildings), bool)
        return self.buildings[weight].fillna(0).to_numpy(float) > 0

    def plot(self, ax: Axes | None = None) -> Axes:
        """Coverage translucent, buildings covered, access points, and the buildings out of reach on top.

        North up, in metres, with a legend and a scale bar.
        """
        from urbangng.output.labels import weight_noun
        from urbangng.output.palette import CONTEXT, COVERAGE, FEATURES, GREY, NODES, SIMPLIFIED, UNSERVED
        from urbangng.output.plot import (
            get_axes,
            legend,
            marker_size,
            metric_axes,
            plot_context,
            points_per_metre,
            tiny,
        )

        ax = get_axes(ax)
        many = len(self.aps) > 300
        self.coverage.plot(ax=ax, color=COVERAGE, alpha=0.45 if many else 0.35, edgecolor=SIMPLIFIED,
                           linewidth=0 if many else 0.6)
        covered = self.buildings["covered"].to_numpy(bool)
        weight, inhabited = self.metrics["weight"], self.inhabited
        # A city's footprints draw smaller than a pixel: the covered ones turn a lighter grey (context under the
        # coverage), and the ones out of reach are marked at their centres, so what the plan misses shows.
        small = tiny(self.buildings, ax)
        shade = GREY if small else FEATURES
        entries = [("within reach", "fill", COVERAGE), ("building covered", "fill", shade)]
        if (~inhabited).any():
            plot_context(self.buildings[~inhabited], ax)
            entries.append((f"building with no {weight_noun(weight)}", "fill", CONTEXT))
        self.buildings[covered & inhabited].plot(ax=ax, color=shade, linewidth=0)
        out = self.buildings[~covered & inhabited]
        if len(out):
            out.plot(ax=ax, color=UNSERVED, linewidth=0, zorder=4)
            if small:
                centres = out.geometry.centroid.get_coordinates().to_numpy()
                ax.scatter(centres[:, 0], centres[:, 1], s=marker_size(len(out), ax, largest=5.0, smallest=1.0),
                           color=UNSERVED, linewidth=0, zorder=4)
            entries.append(("building out of reach", "fill", UNSERVED))
        # The access points last: on top, sized by their number, so they never blanket what they cover.
        reach = 2 * self.metrics["radius_m"] * points_per_metre(ax)  # a disc's width on the map
        across = min(np.sqrt(marker_size(len(self.aps), ax, largest=8.0, smallest=1.5)), max(reach / 2, 1.5))
        self.aps.plot(ax=ax, color=NODES, markersize=across**2, edgecolor="black", linewidth=0.15 if many else 0.5,
                      zorder=5)
        legend(ax, [*entries, ("access point", "point", NODES)])
        metric_axes(ax, self.aps.crs.name)
        m = self.metrics
        ax.set_title(f"{m['n_aps']} access points of {m['radius_m']:.0f} m: "
                     f"{100 * m['weight_covered']:.1f}% of the {weight_noun(m['weight'], 'buildings')} covered")
        return ax


@constrained(
    radius_m=Number(float, low=0.0, low_open=True, what="a positive distance in metres"),
    n_aps=Number(int, low=3, none=True),
    target_coverage=Number(float, low=0.0, high=1.0, low_open=True, what="a share in (0, 1]"),
    capacity=Number(float, low=0.0, low_open=True, none=True, what="a positive weight per access point"),
    method=Choice(("coverage", "gng"), what="'coverage' (the fewest access points for the coverage) or 'gng' "
                                            "(GNG2D's nodes as they are)"),
    weight=WEIGHT, study_area=STUDY_AREA,
    # The search (n_aps=None) trains at its smallest count first, 3.
    after=gng_run("n_aps", count=lambda values: 3 if values["n_aps"] is None else values["n_aps"]))
def site_access_points(
    buildings: gpd.GeoDataFrame,
    *,
    radius_m: float,
    n_aps: int | None = None,
    target_coverage: float = 0.95,
    weight: str | ArrayLike | None = "dwellings",
    capacity: float | None = None,
    method: Literal["coverage", "gng"] = "coverage",
    study_area: Any = None,
    random_state: int | np.random.Generator | None = None,
    progress: bool = False,
    **gng_params: Any,
) -> AccessPoints:
    """Access points over the inhabited buildings, denser where housing is denser.

    Parameters
    ----------
    buildings : GeoDataFrame
        Building footprints, e.g. from :func:`urbangng.load_buildings`.
    radius_m : float
        Range of an access point (m): a building is covered when its centroid
        is within it.
    n_aps : int, optional
        Number of access points (>= 3): with ``method="coverage"``, the
        sites covering the most weight found. None: the fewest found that
        cover ``target_coverage`` of the weight (and, with a ``capacity``,
        serve it within capacity). With ``method="coverage"`` one local
        search finds them (see below); its answer was within 5% of the proven
        optimum on every instance the exact programme solved
        (``benchmarks/bench_wifi_optimum.py``), but it is not itself a proof.
        With ``method="gng"`` the count is searched: doubling from 3 until
        the target is met, then bisecting, each number a GNG2D run with the
        same seed; ``search`` lists every number tried. The most is the
        number of distinct centroids of buildings of positive weight (one
        fewer with ``method="gng"``, as GNG2D needs).
    target_coverage : float
        Share of the weight to cover, in (0, 1]. With a fixed ``n_aps``, a
        shortfall is a warning that says what was reached.
    weight : "dwellings", "floor_area_m2", column, array-like or None
        What the access points follow and what coverage counts; None counts
        buildings. One value per building (a Series aligned to the index, or
        an array in the layer's order) is added to the buildings as a column
        named after the Series, or ``weight``. Buildings of weight 0
        (uninhabited) draw no access point; missing values count as 0, with
        a warning.
    capacity : float, optional
        Most weight one access point may serve (e.g. dwellings per AP). The
        covered weight is assigned to the access points in range by a
        min-cost assignment (a linear programme, HiGHS): as much as the
        capacities hold, each share to the nearest point with room, a
        building's weight split among several when that serves more. What no
        assignment can hold goes to the building's nearest access point,
        which is then flagged ``over_capacity``. With ``n_aps=None`` the
        target counts only the weight served within capacity: access points
        are added (coverage) or the count raised (gng) until it is met; a
        target that the most access points could not serve at full capacity
        is refused at once (without a study area; with one, the search
        warns when it cannot meet it). A building counts whole in ``buildings`` and
        ``dwellings`` of the access point serving most of it; ``load`` is
        the weight as split.
    method : {"coverage", "gng"}
        ``"coverage"`` (default): GNG2D's nodes (as many as a greedy cover
        needs) snapped to the nearest inhabited building's centroid start a
        local search for the partial set covering problem over those
        centroids as candidate sites: greedy completion, dropping the site
        that only covers least, best-improvement swaps, and kicks (a
        neighbourhood emptied and refilled, kept when it covers no less), on
        a sparse neighbour graph (:mod:`urbangng.domains._covering`).
        ``"gng"``: the GNG2D nodes themselves, the paper's placement.
    study_area : (Multi)Polygon or polygon GeoDataFrame, optional
        As in :func:`urbangng.domains.concentration_nodes`; the coverage layer
        is clipped to it (without one, the coverage is the whole discs).
    random_state : int, Generator or None
        Seed of GNG2D and of the local search's kicks: the same seed gives the
        same access points.
    progress : bool
        Show a progress bar during training.
    **gng_params
        Other :class:`urbangng.GNG2D` parameters.

    Every parameter is checked first, before the buildings are looked at
    (:func:`check_access_point_parameters`).

    Returns
    -------
    AccessPoints
        Its ``metrics``: ``n_aps``, ``method``, ``radius_m``, ``weight`` (the
        column), ``weight_covered``, ``buildings_covered`` and
        ``dwellings_covered`` (shares; dwellings when known; the building
        figures count the buildings of positive weight only), ``mean_load``
        and ``max_load`` (weight per access point), ``weight_within_capacity``
        (with a capacity: the share of the weight served within it),
        ``aps_per_km2`` (over the study area), ``uncovered_buildings``,
        ``uncovered_mean_m`` and ``uncovered_max_m`` (distance from an
        uncovered building to the nearest access point), ``target_coverage``,
        ``target_met``.

    Examples
    --------
    >>> from urbangng import datasets, load_buildings
    >>> from urbangng.domains import site_access_points
    >>> homes = load_buildings(datasets.get_path("catastro-tenerife"))
    >>> wifi = site_access_points(homes, radius_m=150, random_state=0)
    >>> wifi.metrics["weight_covered"] >= 0.95
    True
    """
    buildings, weight = with_weight_column(buildings, weight)
    layer = feature_layer(buildings, "buildings")
    values = numeric_column(layer, weight)
    if capacity is not None and n_aps is None and study_area is None:  # (a study area would leave some out)
        _check_capacity_can_serve(layer, values, capacity, target_coverage, weight, method)
    if isinstance(random_state, np.random.Generator):
        # Every number of access points tried runs from the same seed, as with an integer.
        random_state = int(random_state.integers(2**63))
    job = _Siting(layer, values, radius_m, n_aps, target_coverage, capacity,
                  {"study_area": study_area, "random_state": random_state, "progress": progress,
                   "gng_params": gng_params, "count_name": "n_aps"})
    placed, search = (_by_coverage if method == "coverage" else _by_gng)(job)
    if n_aps is not None:  # a count given may fall short of what was asked: say so
        _warn_shortfall(placed, job, weight)
    return _result(placed, radius_m, weight, target_coverage, capacity, method, search,
                   clip=study_area is not None)


def _check_capacity_can_serve(layer: gpd.GeoDataFrame, values: NDArray[np.float64], capacity: float,
                              target: float, weight: str | None, method: str) -> None:
    """Refuse, before any training, a capacity that even an access point at every building could not serve."""
    from urbangng._support.points import count_distinct

    centroids = shapely.get_coordinates(shapely.centroid(np.asarray(layer.geometry.values)))
    most = count_distinct(centroids[values > 0]) - (method == "gng")  # GNG2D needs fewer nodes than points
    if most * capacity < target * values.sum():
        raise DataError(f"a capacity of {capacity:g} cannot serve {100 * target:.1f}% of the "
                        f"{weight or 'buildings'} ({target * values.sum():g}): even {most} access points, the "
                        f"most, serve at most {most * capacity:g}; raise the capacity or lower the target")


def _warn_shortfall(placed: _Placement, job: _Siting, weight: str | None) -> None:
    """Warn when ``n_aps`` access points cover less than the target, or leave one over its capacity."""
    cover, n = placed.cover, len(placed.xy)
    if cover["weight_covered"] < job.target:
        # Floored, so that a shortfall never prints as the target itself (94.96% is not "95.0%").
        reached = math.floor(1000 * cover["weight_covered"]) / 10
        warn(f"{n} access points of {job.radius_m:g} m cover {reached:.1f}% of the {weight or 'buildings'}, "
             f"short of the {100 * job.target:.1f}% asked: give more access points or a larger radius", logger=log)
    if job.capacity is not None and cover["max_load"] > job.capacity * (1 + 1e-9):
        warn(f"{n} access points leave a load of {cover['max_load']:g}, more than capacity={job.capacity:g} "
             "(the overloaded ones are flagged over_capacity): give more access points, or n_aps=None to search "
             "for enough", logger=log)


@dataclass(frozen=True, eq=False)
class _Placement:
    """Access points and who they serve: what :func:`_result` turns into layers."""

    layer: gpd.GeoDataFrame
    values: NDArray[np.float64]
    centroids: NDArray[np.float64]  # of the buildings, as served
    area: shapely.Geometry
    simplification: Simplification
    xy: NDArray[np.float64]  # the access points
    ap_ids: NDArray[np.int64]
    node: NDArray[np.int64]  # each building's access point (the nearest, or the one serving most of it)
    distance: NDArray[np.float64]  # to its nearest access point
    cover: dict[str, Any]


@dataclass(frozen=True)
class _Siting:
    """What one siting is asked: the buildings and their weights, the radius, the count or the target, the capacity.

    ``serving`` holds the keywords of :func:`~urbangng.domains._catchments.serve`
    every GNG2D run of the siting takes (study area, seed, progress, GNG2D's parameters).
    """

    layer: gpd.GeoDataFrame
    values: NDArray[np.float64]
    radius_m: float
    n_aps: int | None
    target: float
    capacity: float | None
    serving: dict[str, Any]


def _by_gng(job: _Siting) -> tuple[_Placement, list[dict[str, float]]]:
    """The GNG2D nodes, at ``n_aps`` or at the fewest found by doubling and bisection."""
    layer, values, radius_m, n_aps, capacity = job.layer, job.values, job.radius_m, job.n_aps, job.capacity

    def run(n: int) -> _Placement:
        s = serve(layer, values, n, **job.serving)
        cover = coverage_of(s.centroids, s.values, s.nodes, s.node, s.distance, radius_m, capacity)
        return _Placement(s.layer, s.values, s.centroids, s.area, s.simplification, s.nodes, s.node_ids,
                          cover.pop("node"), s.distance, cover)

    search: list[dict[str, float]] = []
    if n_aps is not None:
        return run(int(n_aps)), search
    from urbangng._support.points import count_distinct

    centroids = shapely.get_coordinates(shapely.centroid(np.asarray(layer.geometry.values)))
    most = count_distinct(centroids[values > 0]) - 1  # GNG2D needs fewer nodes than distinct points
    return _search(run, job.target, capacity, most, search), search


def _by_coverage(job: _Siting) -> tuple[_Placement, list[dict[str, float]]]:
    """GNG2D's nodes snapped to the candidate sites, then the partial-cover local search."""
    from scipy.spatial import cKDTree

    from urbangng.domains._catchments import given_study_area
    from urbangng.domains._covering import best_k_sites, coverage_graph, fewest_sites

    layer, values, radius_m, n_aps, capacity = job.layer, job.values, job.radius_m, job.n_aps, job.capacity
    study_area, random_state = job.serving["study_area"], job.serving["random_state"]
    centroids = shapely.get_coordinates(shapely.centroid(np.asarray(layer.geometry.values)))
    inside = values > 0
    if study_area is not None:
        area = given_study_area(layer, study_area)
        inside &= shapely.intersects_xy(area, centroids[:, 0], centroids[:, 1])
    if not inside.any():
        raise DataError("no inhabited building (weight > 0) lies in the study area: nothing to cover")
    # The candidate sites and demand points: the distinct inhabited centroids, with their summed weight.
    sites, inverse = np.unique(centroids[inside], axis=0, return_inverse=True)
    demand = np.bincount(inverse.ravel(), weights=values[inside])
    most = len(sites) - 1  # GNG2D needs fewer nodes than distinct points
    if most < 3:
        raise DataError(f"the inhabited buildings have {most + 1} distinct centroids: too few to site access "
                        "points from GNG2D's start (it needs at least 4); give more buildings")
    if n_aps is not None and n_aps > len(sites):
        raise ParameterError(f"n_aps must be at most the number of distinct inhabited buildings, which can "
                             f"each hold one ({len(sites)}), got {n_aps}; ask for fewer access points")
    graph = coverage_graph(sites, radius_m)
    goal = job.target * demand.sum()
    seed = 0 if random_state is None else int(np.random.default_rng(random_state).integers(2**31))
    # GNG2D's density-proportional start, with as many nodes as a quick greedy cover needs.
    k = int(n_aps) if n_aps is not None else len(fewest_sites(graph, demand, goal, kicks_per_site=0, min_kicks=0))
    s = serve(layer, values, min(max(k, 3), most), **job.serving)
    start = np.unique(cKDTree(sites).query(s.nodes)[1])
    if n_aps is None:
        chosen = fewest_sites(graph, demand, goal, start=start, seed=seed)
        if capacity is not None:
            chosen = _add_for_capacity(graph, sites, demand, chosen, goal, radius_m, capacity)
    else:
        chosen = best_k_sites(graph, demand, k, start=start, seed=seed)
    xy = sites[chosen]
    node, distance = nearest(s.centroids, xy)
    cover = coverage_of(s.centroids, s.values, xy, node, distance, radius_m, capacity)
    return _Placement(s.layer, s.values, s.centroids, s.area, s.simplification, xy, np.arange(len(xy)),
                      cover.pop("node"), distance, cover), []


def _add_for_capacity(graph, sites, demand, chosen, goal, radius_m, capacity):
    """Sites added, a few at a time, where the capacities leave the most weight unserved, until ``goal`` is served.

    Each round solves the assignment (:func:`assign_loads`), then opens as many
    new sites as the shortfall fills at full capacity, greedily, each at the
    closed site with the most unserved weight in range.
    """
    from scipy import sparse

    indptr, indices = graph
    near = sparse.csr_matrix((np.ones(len(indices)), indices, indptr), shape=(len(sites), len(sites)))
    chosen = np.asarray(chosen)
    while True:
        served = assign_loads(sites, demand, sites[chosen], radius_m, capacity)[0]
        if demand @ served >= goal * (1 - 1e-9):
            return chosen
        left = demand * (1 - served)
        is_open = np.zeros(len(sites), bool)
        is_open[chosen] = True
        extra = []
        for _ in range(max(1, math.ceil((goal - demand @ served) / capacity))):
            score = np.where(is_open, -1.0, near @ left)
            j = int(np.argmax(score))
            if score[j] <= 0:
                break
            extra.append(j)
            is_open[j] = True
            took = near[j].indices
            left[took] *= max(0.0, 1 - capacity / left[took].sum())  # what the new site can serve
        if not extra:
            warn(f"the capacity of {capacity:g} leaves the target unmet even with {len(chosen)} access points "
                 f"({100 * demand @ served / demand.sum():.1f}% served within it): every site that could add "
                 "capacity has an access point; give a larger capacity, a larger radius or a lower target",
                 logger=log)
            return chosen
        chosen = np.union1d(chosen, extra)


#: Every parameter of :func:`site_access_points` checked without the buildings, as a call would check them.
check_access_point_parameters = parameter_check(site_access_points, "check_access_point_parameters")


def _meets(cover: dict[str, Any], target: float, capacity: float | None) -> bool:
    """The target share covered and, with a capacity, served within it."""
    if capacity is not None:
        return cover["weight_within_capacity"] >= target * (1 - 1e-9)
    return cover["weight_covered"] >= target


def _search(run, target: float, capacity: float | None, most: int, search: list[dict[str, float]]) -> _Placement:
    """Doubling from 3 (capped at ``most``), then bisection: the fewest access points found meeting the target."""
    if most < 3:
        raise DataError(f"the buildings of positive weight have {most + 1} distinct centroids: too few to site "
                        "3 access points")
    # Only the run at ``high`` (the fewest found to meet the target) is kept, not every run tried:
    # each holds a mesh of the buildings and its simplification.
    def attempt(n: int) -> tuple[bool, _Placement]:
        placed = run(n)
        cover = placed.cover
        search.append({"n_aps": n, "weight_covered": cover["weight_covered"], "max_load": cover["max_load"]})
        return _meets(cover, target, capacity), placed

    low, n = 2, 3  # low: the largest number known to fail
    met, result = attempt(n)
    while not met:
        if n == most:
            best = result.cover
            load = (f", {100 * best['weight_within_capacity']:.1f}% within capacity" if capacity is not None
                    else "")
            raise DataError(f"the target coverage {100 * target:.1f}% cannot be reached: {most} access points "
                            f"(the most, one fewer than the distinct inhabited buildings) cover "
                            f"{100 * best['weight_covered']:.1f}%{load}; give a larger radius_m or a lower target")
        low, n = n, min(2 * n, most)
        met, result = attempt(n)
    high, kept = n, result
    while high - low > 1:
        mid = (low + high) // 2
        met, result = attempt(mid)
        if met:
            high, kept = mid, result
        else:
            low = mid
        del result
    return kept


def _result(p: _Placement, radius_m: float, weight: str | None, target: float, capacity: float | None,
            method: str, search: list[dict[str, float]], *, clip: bool) -> AccessPoints:
    import geopandas as gpd

    cover = p.cover
    covered, load, k = cover["covered"], cover["load"], len(p.xy)
    # The building figures count inhabited buildings (weight > 0): a shed needs no access point.
    inhabited = p.values > 0
    ap_cols: dict[str, Any] = {"ap_id": p.ap_ids, "buildings": np.bincount(p.node[covered & inhabited], minlength=k)}
    dwellings = optional_column(p.layer, "dwellings")
    if dwellings is not None:
        ap_cols["dwellings"] = np.bincount(p.node[covered], weights=dwellings[covered], minlength=k)
    ap_cols["load"] = load
    if capacity is not None:
        ap_cols["over_capacity"] = load > capacity * (1 + 1e-9)
    aps = gpd.GeoDataFrame(ap_cols, geometry=shapely.points(p.xy), crs=p.layer.crs)
    # 32 segments a quarter: the drawn disc is within 0.05% of the true radius. The signal reaches as far
    # as the radius whatever the buildings' mesh covers: only a study area the planner gave clips it.
    discs = shapely.union_all(shapely.buffer(shapely.points(p.xy), radius_m, quad_segs=32))
    if clip:
        discs = shapely.intersection(discs, p.area)
    coverage = gpd.GeoDataFrame({"radius_m": [float(radius_m)], "area_m2": [float(discs.area)]}, geometry=[discs],
                                crs=p.layer.crs)
    own = np.hypot(*(p.centroids - p.xy[p.node]).T)  # to the access point serving it (the nearest without capacity)
    served = p.layer.assign(ap_id=p.ap_ids[p.node], distance_m=own, covered=covered)
    gap = p.distance[~covered & inhabited]
    metrics: dict[str, Any] = {
        "n_aps": k,
        "method": method,
        "radius_m": float(radius_m),
        "weight": weight or "buildings",
        "weight_covered": cover["weight_covered"],
        "buildings_covered": float(covered[inhabited].mean()),
    }
    if dwellings is not None and dwellings.sum() > 0:
        metrics["dwellings_covered"] = float(dwellings[covered].sum() / dwellings.sum())
    metrics.update({"mean_load": float(load.mean()), "max_load": float(load.max())})
    if capacity is not None:
        metrics["weight_within_capacity"] = cover["weight_within_capacity"]
    metrics.update({
        "aps_per_km2": k / (p.area.area / 1e6),
        "uncovered_buildings": int((~covered & inhabited).sum()),
        "uncovered_mean_m": float(gap.mean()) if len(gap) else 0.0,
        "uncovered_max_m": float(gap.max()) if len(gap) else 0.0,
        "target_coverage": float(target),
        "target_met": _meets(cover, target, capacity),
    })
    return AccessPoints(aps, coverage, served, metrics, search, p.simplification, p.area)
