"""Wi-Fi access points over inhabited areas, closer together where houses are denser.

GNG2D over the mesh of the buildings weighted by dwellings (or floor area)
places the access points: node density grows with about the square root of
the weight's density, so the points end closer together where housing is
denser. A building is covered when its centroid lies within ``radius_m`` of
an access point, and served by the nearest one.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from urbangng._errors import DataError
from urbangng._validation import check_integer, check_number, warn, weight_spec
from urbangng.domains._catchments import (
    Service,
    check_gng_run,
    check_study_area,
    feature_layer,
    numeric_column,
    optional_column,
    serve,
    with_weight_column,
)
from urbangng.results import LayeredResult

if TYPE_CHECKING:
    import geopandas as gpd
    from matplotlib.axes import Axes
    from numpy.typing import ArrayLike

    from urbangng.simplification import Simplification

__all__ = ["AccessPoints", "site_access_points", "check_access_point_parameters"]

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
        dissolved, clipped to the study area, with ``area_m2``.
    buildings : GeoDataFrame
        The buildings with ``ap_id`` (the nearest access point), ``distance_m``
        and ``covered``.
    metrics : dict
        See :func:`site_access_points`.
    search : list of dict
        With ``n_aps=None``: every number of access points tried, with the
        coverage it reached.
    simplification : Simplification
        The GNG2D run behind the access points.
    study_area : shapely Geometry
        The area the coverage is clipped to.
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

    def plot(self, ax: Axes | None = None) -> Axes:
        """Coverage translucent, buildings covered or not, access points on top; north up, in metres."""
        from urbangng.palette import COVERAGE, FEATURES, NODES, SIMPLIFIED, UNSERVED
        from urbangng.plot import get_axes, metric_axes, plot_mesh

        ax = get_axes(ax)
        plot_mesh(self.simplification.original, ax, linewidth=0.2, alpha=0.5)  # the input, faint
        self.coverage.plot(ax=ax, color=COVERAGE, alpha=0.3, edgecolor=SIMPLIFIED, linewidth=0.6)
        covered = self.buildings["covered"].to_numpy(bool)
        self.buildings[covered].plot(ax=ax, color=FEATURES, linewidth=0)
        if (~covered).any():
            self.buildings[~covered].plot(ax=ax, color=UNSERVED, linewidth=0)
        self.aps.plot(ax=ax, color=NODES, markersize=30, edgecolor="black", linewidth=0.5, zorder=3)
        metric_axes(ax, self.aps.crs.name)
        m = self.metrics
        ax.set_title(f"{m['n_aps']} access points of {m['radius_m']:.0f} m: "
                     f"{100 * m['weight_covered']:.1f}% of the {m['weight']} covered")
        return ax


def site_access_points(
    buildings: gpd.GeoDataFrame,
    *,
    radius_m: float,
    n_aps: int | None = None,
    target_coverage: float = 0.95,
    weight: str | ArrayLike | None = "dwellings",
    capacity: float | None = None,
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
        Number of access points (>= 3). None: the smallest number found that
        covers ``target_coverage`` of the weight (and keeps every load within
        ``capacity``). The search doubles from 3 until the target is met, then
        bisects between the last number that failed and the first that met
        it, each number a GNG2D run with the same seed. Coverage grows with
        the number of access points but not strictly (each run places them
        anew), so this is the smallest number the search met, not a proven
        minimum; ``search`` lists every number tried. The most is one fewer
        than the distinct centroids of buildings of positive weight.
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
        Most weight one access point may serve (e.g. dwellings per AP). An
        access point's load is the weight of the covered buildings nearest to
        it (no building is moved to another point in range to balance loads).
        With ``n_aps=None`` the search also requires every load within the
        capacity; with a fixed ``n_aps`` the overloaded points are flagged
        (``over_capacity``).
    study_area : (Multi)Polygon or polygon GeoDataFrame, optional
        As in :func:`urbangng.domains.concentration_nodes`; the coverage layer
        is clipped to it.
    random_state : int, Generator or None
        Seed: the same seed gives the same access points.
    progress : bool
        Show a progress bar during training.
    **gng_params
        Other :class:`urbangng.GNG2D` parameters.

    Every parameter is checked first, before the buildings are looked at
    (:func:`check_access_point_parameters`).

    Returns
    -------
    AccessPoints
        Its ``metrics``: ``n_aps``, ``radius_m``, ``weight`` (the column),
        ``weight_covered``, ``buildings_covered`` and ``dwellings_covered``
        (shares; dwellings when known; the building figures count the
        buildings of positive weight only), ``mean_load`` and ``max_load`` (weight
        per access point), ``aps_per_km2`` (over the study area),
        ``uncovered_buildings``, ``uncovered_mean_m`` and ``uncovered_max_m``
        (distance from an uncovered building to the nearest access point),
        ``target_coverage``, ``target_met``.

    Examples
    --------
    >>> from urbangng import datasets, load_buildings
    >>> from urbangng.domains import site_access_points
    >>> homes = load_buildings(datasets.get_path("catastro-tenerife"))
    >>> wifi = site_access_points(homes, radius_m=150, random_state=0)
    >>> wifi.metrics["weight_covered"] >= 0.95
    True
    """
    check_access_point_parameters(radius_m=radius_m, n_aps=n_aps, target_coverage=target_coverage, weight=weight,
                                  capacity=capacity, study_area=study_area, random_state=random_state,
                                  progress=progress, **gng_params)
    buildings, weight = with_weight_column(buildings, weight)
    layer = feature_layer(buildings, "buildings")
    values = numeric_column(layer, weight)
    if capacity is not None and values.max() > capacity:
        raise DataError(f"one building alone weighs {values.max():g}, more than capacity={capacity:g}: no number "
                        "of access points keeps every load within it; raise the capacity")
    if isinstance(random_state, np.random.Generator):
        # Every number of access points tried runs from the same seed, as with an integer.
        random_state = int(random_state.integers(2**63))

    def run(n: int) -> tuple[Service, dict[str, Any]]:
        s = serve(layer, values, n, study_area=study_area, random_state=random_state, progress=progress,
                  gng_params=gng_params, count_name="n_aps")
        return s, _coverage(s, radius_m, capacity)

    search: list[dict[str, float]] = []
    if n_aps is not None:
        s, cover = run(int(n_aps))
        if cover["weight_covered"] < target_coverage:
            # Floored, so that a shortfall never prints as the target itself (94.96% is not "95.0%").
            reached = math.floor(1000 * cover["weight_covered"]) / 10
            warn(f"{len(s.nodes)} access points of {radius_m:g} m cover {reached:.1f}% of "
                 f"the {weight or 'buildings'}, short of the {100 * target_coverage:.1f}% asked: give more "
                 "access points or a larger radius", logger=log)
        if capacity is not None and cover["max_load"] > capacity:
            warn(f"{len(s.nodes)} access points leave a load of {cover['max_load']:g}, more than "
                 f"capacity={capacity:g} (the overloaded ones are flagged over_capacity): give more access "
                 "points, or n_aps=None to search for enough", logger=log)
    else:
        from urbangng._validation import count_distinct

        centroids = shapely.get_coordinates(shapely.centroid(np.asarray(layer.geometry.values)))
        most = count_distinct(centroids[values > 0]) - 1  # GNG2D needs fewer nodes than distinct points
        s, cover = _search(run, target_coverage, capacity, most, search)
    return _result(s, cover, radius_m, weight, target_coverage, capacity, search)


def check_access_point_parameters(
    *,
    radius_m: float,
    n_aps: int | None = None,
    target_coverage: float = 0.95,
    weight: str | ArrayLike | None = "dwellings",
    capacity: float | None = None,
    study_area: Any = None,
    random_state: int | np.random.Generator | None = None,
    progress: bool = False,
    **gng_params: Any,
) -> None:
    """Check every parameter of :func:`site_access_points` without the buildings.

    Takes its keywords (all but ``buildings``), so a caller can check them
    before it reads any data: ``radius_m`` (a positive distance), ``n_aps``
    (an integer >= 3 or None), ``target_coverage`` (a share in (0, 1]),
    ``weight``, ``capacity`` (a positive weight or None), the kind of
    ``study_area``, ``random_state``, ``progress`` and the GNG2D parameters
    (for the search, ``n_aps=None``, at its smallest count, 3).

    Raises
    ------
    ParameterError
        Naming the parameter, its value and what it must be.
    """
    check_number("radius_m", radius_m, low=0.0, low_open=True, what="a positive distance in metres")
    check_integer("n_aps", n_aps, low=3, none=True)
    check_number("target_coverage", target_coverage, low=0.0, high=1.0, low_open=True, what="a share in (0, 1]")
    check_number("capacity", capacity, low=0.0, low_open=True, none=True,
                 what="a positive weight per access point")
    weight_spec("weight", weight)
    check_study_area(study_area)
    check_gng_run("n_aps", 3 if n_aps is None else n_aps, random_state=random_state, progress=progress,
                  gng_params=gng_params)


def _meets(cover: dict[str, Any], target: float, capacity: float | None) -> bool:
    return cover["weight_covered"] >= target and (capacity is None or cover["max_load"] <= capacity)


def _search(run, target: float, capacity: float | None, most: int, search: list[dict[str, float]]):
    """Doubling from 3 (capped at ``most``), then bisection: the fewest access points found meeting the target."""
    if most < 3:
        raise DataError(f"the buildings of positive weight have {most + 1} distinct centroids: too few to site "
                        "3 access points")
    # Only the run at ``high`` (the fewest found to meet the target) is kept, not every run tried:
    # each holds a mesh of the buildings and its simplification.
    def attempt(n: int) -> tuple[bool, tuple[Service, dict[str, Any]]]:
        s, cover = result = run(n)
        search.append({"n_aps": n, "weight_covered": cover["weight_covered"], "max_load": cover["max_load"]})
        return _meets(cover, target, capacity), result

    low, n = 2, 3  # low: the largest number known to fail
    met, result = attempt(n)
    while not met:
        if n == most:
            best = result[1]
            load = f", largest load {best['max_load']:g}" if capacity is not None else ""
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


def _coverage(s: Service, radius_m: float, capacity: float | None) -> dict[str, Any]:
    covered = s.distance <= radius_m
    load = np.bincount(s.node[covered], weights=s.values[covered], minlength=len(s.nodes))
    return {"covered": covered, "load": load, "weight_covered": float(s.values[covered].sum() / s.values.sum()),
            "max_load": float(load.max())}


def _result(s: Service, cover: dict[str, Any], radius_m: float, weight: str | None, target: float,
            capacity: float | None, search: list[dict[str, float]]) -> AccessPoints:
    import geopandas as gpd

    covered, load, k = cover["covered"], cover["load"], len(s.nodes)
    # The building figures count inhabited buildings (weight > 0): a shed needs no access point.
    inhabited = s.values > 0
    ap_cols: dict[str, Any] = {"ap_id": s.node_ids,
                               "buildings": np.bincount(s.node[covered & inhabited], minlength=k)}
    dwellings = optional_column(s.layer, "dwellings")
    if dwellings is not None:
        ap_cols["dwellings"] = np.bincount(s.node[covered], weights=dwellings[covered], minlength=k)
    ap_cols["load"] = load
    if capacity is not None:
        ap_cols["over_capacity"] = load > capacity
    aps = gpd.GeoDataFrame(ap_cols, geometry=shapely.points(s.nodes), crs=s.layer.crs)
    # 32 segments a quarter: the drawn disc is within 0.05% of the true radius.
    discs = shapely.intersection(shapely.union_all(shapely.buffer(shapely.points(s.nodes), radius_m, quad_segs=32)),
                                 s.area)
    coverage = gpd.GeoDataFrame({"radius_m": [float(radius_m)], "area_m2": [float(discs.area)]}, geometry=[discs],
                                crs=s.layer.crs)
    served = s.layer.assign(ap_id=s.node_ids[s.node], distance_m=s.distance, covered=covered)
    gap = s.distance[~covered & inhabited]
    metrics: dict[str, Any] = {
        "n_aps": k,
        "radius_m": float(radius_m),
        "weight": weight or "buildings",
        "weight_covered": cover["weight_covered"],
        "buildings_covered": float(covered[inhabited].mean()),
    }
    if dwellings is not None and dwellings.sum() > 0:
        metrics["dwellings_covered"] = float(dwellings[covered].sum() / dwellings.sum())
    metrics.update({
        "mean_load": float(load.mean()),
        "max_load": float(load.max()),
        "aps_per_km2": k / (s.area.area / 1e6),
        "uncovered_buildings": int((~covered & inhabited).sum()),
        "uncovered_mean_m": float(gap.mean()) if len(gap) else 0.0,
        "uncovered_max_m": float(gap.max()) if len(gap) else 0.0,
        "target_coverage": float(target),
        "target_met": _meets(cover, target, capacity),
    })
    return AccessPoints(aps, coverage, served, metrics, search, s.simplification, s.area)
