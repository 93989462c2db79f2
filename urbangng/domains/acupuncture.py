"""Urban acupuncture: the few hot points of a district where specific projects should act.

GNG2D over the mesh of the layer's features (one point per feature), with
signals weighted by the value that calls for intervention — vacancy,
deprivation, activity — or, with no value, by the features themselves, so the
nodes follow building density. With a handful of nodes each one gathers a
part of the district, and the ones gathering the most weight are the hot
points.

Validation against the field's standard statistic, Getis-Ord Gi* (through
PySAL's ``esda``, extra ``[stats]``), shows whether the hot points fall in the
clusters Gi* finds significant. :func:`hotspot_stability` reports how much the
top hot points move between seeds and under small changes of the input.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely

from urbangng._support import resources
from urbangng._support.constraints import Flag, Number, Rule, Seed, constrained, parameter_check
from urbangng._support.feedback import info_as_debug, warn
from urbangng._support.progress import staged
from urbangng._support.validation import check_integer
from urbangng._support.weights import weight_spec
from urbangng.domains._balance import gini
from urbangng.domains._catchments import (
    POINT_RADIUS_M,
    POLYGONAL,
    PUNCTUAL,
    STUDY_AREA,
    feature_layer,
    given_study_area,
    gng_run,
    numeric_column,
    serve,
    with_weight_column,
)
from urbangng.domains._gistar import (
    GI_ALPHA,
    GI_MAX_CELLS,
    GI_MAX_PERMUTATIONS,
    check_gi_cells,
    gi_available,
    gi_star_grid,
    inside_study_area,
)
from urbangng.output.labels import add_vocabulary
from urbangng.output.palette import NODES, SCORE_RAMP, Z_RAMP
from urbangng.output.styles import Style, add_rules
from urbangng.results import LayeredResult
from urbangng.simplification import Simplification

if TYPE_CHECKING:
    import geopandas as gpd
    from matplotlib.axes import Axes
    from numpy.typing import ArrayLike, NDArray

    from urbangng.domains._catchments import Service

__all__ = [
    "HotspotResult",
    "StabilityReport",
    "hotspots",
    "hotspot_stability",
    "check_hotspot_parameters",
    "check_stability_parameters",
    "HOTSPOT_GNG",
    "STABILITY_MAX_RUNS",
    "GI_ALPHA",
    "GI_MAX_CELLS",
    "GI_MAX_PERMUTATIONS",
]

#: How QGIS draws this use's layers (:mod:`urbangng.output.styles`) and what its fields are called.
STYLES = {"hotspots": Style(color=NODES, field="score", ramp=SCORE_RAMP, size=3.5),
          "hotspot_areas": Style(field="score", ramp=SCORE_RAMP, opacity=0.55),
          "gi_star_cells": Style(field="gi_z", ramp=Z_RAMP, opacity=0.5)}
FIELDS = {"point_id": "Hot point", "score": "Score (1 = an even share)", "intensity_per_ha": "Weight per ha",
          "gi_z": "Gi* z-score", "gi_p": "Gi* p-value", "gi_hot": "Gi* hot spot", "cell_id": "Cell"}
add_rules(STYLES)
add_vocabulary(fields=FIELDS)

log = logging.getLogger(__name__)

#: Most runs of :func:`hotspot_stability`: each is a full GNG2D training, and
#: every pair of runs is compared (a thousand runs are half a million pairs).
STABILITY_MAX_RUNS = 1_000
#: The hot points checked in ``gi_hot_share_top3``: the few a planner acts on first.
TOP = 3
#: GNG2D settings :func:`hotspots` starts from (any can be overridden): steps
#: that decay to 1% (``schedule="exponential"``) over 30,000 signals per point.
#: With GNG2D's general defaults (constant steps, 3,000 signals per node) the
#: few nodes never settle: the top three of 8 points were the same for 31%,
#: 11%, 22% and 100% of the pairs of 10 seeds on the Helsinki, Bubeneč
#: buildings, Bubeneč plots and Catastro samples; with these, for 100%, 31%,
#: 64% and 100% (``benchmarks/bench_domains.py``), for about 0.1 s more.
HOTSPOT_GNG = {"schedule": "exponential", "signals_per_point": 30_000}


@dataclass(frozen=True, eq=False)
class HotspotResult(LayeredResult):
    """Result of :func:`hotspots`.

    Attributes
    ----------
    points : GeoDataFrame
        Layer ``hotspots`` (Point), one row per hot point, sorted by ``rank``:
        ``point_id``, ``rank``, ``score``, ``weight``, ``share``,
        ``features``, ``intensity_per_ha`` (see :func:`hotspots`); with Gi*,
        ``gi_z``, ``gi_p`` and ``gi_hot`` of the grid cell the point lies in.
        Every point lies in the study area: a node that training left outside
        it (in a gap between two districts) is shown at the nearest centroid
        of a feature it serves.
    areas : GeoDataFrame
        Layer ``hotspot_areas`` (Polygon or MultiPolygon): each hot point's catchment (its
        Voronoi cell clipped to the study area) with ``point_id``, ``rank``,
        ``score``, ``area_m2``, ``features``, ``weight``, ``intensity_per_ha``.
    features : GeoDataFrame
        The input features that were used, with ``hotspot_id`` (the point
        serving each) and ``hotspot_rank``.
    gi_cells : GeoDataFrame or None
        Layer ``gi_star_cells`` (Polygon or MultiPolygon): the grid Gi* was computed on, with
        ``weight`` (summed value), ``gi_z``, ``gi_p`` (two-sided p-value) and
        ``gi_hot`` (a significant hot cluster); None without Gi*.
    metrics : dict
        See :func:`hotspots`.
    simplification : Simplification
        The GNG2D run behind the points.
    study_area : shapely Geometry
        The area the hot-point areas tile.
    """

    points: gpd.GeoDataFrame
    areas: gpd.GeoDataFrame
    features: gpd.GeoDataFrame = field(repr=False)
    gi_cells: gpd.GeoDataFrame | None = field(repr=False)
    metrics: dict[str, Any]
    simplification: Simplification = field(repr=False)
    study_area: shapely.Geometry = field(repr=False)

    def to_gdfs(self) -> dict[str, gpd.GeoDataFrame]:
        """Layers ``hotspots``, ``hotspot_areas`` and, with Gi*, ``gi_star_cells``."""
        layers = {"hotspots": self.points, "hotspot_areas": self.areas}
        if self.gi_cells is not None:
            layers["gi_star_cells"] = self.gi_cells
        return layers

    def plot(self, ax: Axes | None = None, *, label: int = 10, features: str = "features") -> Axes:
        """The features under the hot-point areas shaded by score, Gi* hot clusters outlined, the top points numbered.

        North up, in metres, with a legend and a scale bar; ``label`` top points are numbered by rank, and
        ``features`` names the input in the legend (buildings).
        """
        from matplotlib import patheffects

        from urbangng.output.palette import CMAPS, FEATURES, NODES, SCORE_RAMP
        from urbangng.output.plot import (
            colorbar,
            context_kind,
            get_axes,
            legend,
            marker_sizes,
            metric_axes,
            plot_context,
        )

        ax = get_axes(ax)
        self.areas.plot(ax=ax, column="score", cmap=CMAPS[SCORE_RAMP], alpha=0.6, edgecolor="white", linewidth=0.6)
        colorbar(ax, ax.collections[-1], "score (1 = an even share)")
        plot_context(self.features, ax, color=FEATURES, alpha=0.45)
        entries = [(f"{features} drawn from", context_kind(self.features), FEATURES),
                   ("ground drawn from, by score", "fill", SCORE_RAMP[3])]
        hot = self.gi_cells is not None and bool(self.gi_cells["gi_hot"].any())
        if hot:
            self.gi_cells[self.gi_cells["gi_hot"]].dissolve().boundary.plot(
                ax=ax, color="black", linewidth=1.0, linestyle="--")
            entries.append(("significant hot cluster (Gi*)", "dashed", "black"))
        xy = self.points.get_coordinates().to_numpy()
        share = (self.points["share"] / self.points["share"].max()).to_numpy()
        ax.scatter(xy[:, 0], xy[:, 1], s=marker_sizes(xy, ax, largest=15.0, scale=share),
                   color=NODES, edgecolor="black", linewidth=0.5, zorder=3)
        entries.append(("hot point, numbered by rank", "point", NODES))
        halo = [patheffects.withStroke(linewidth=2.5, foreground="white")]  # readable over any fill
        for (x, y), r in zip(xy[:label], self.points["rank"].to_numpy()[:label], strict=False):
            ax.annotate(str(r), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=9, weight="bold",
                        path_effects=halo, zorder=4)
        legend(ax, entries)
        metric_axes(ax, self.points.crs.name)
        gi = " (dashed: Gi* hot clusters)" if hot else ""
        ax.set_title(f"{len(self.points)} hot points, numbered by rank{gi}")
        return ax


def _hotspot_after(values: dict[str, Any]) -> None:
    """The permutations' memory, the node count with GNG2D's parameters, and esda when Gi* is asked for."""
    permutations = int(values["gi_permutations"])
    fit = int(resources.memory_budget() // resources.GI_BYTES_PER_PERMUTATION)
    resources.require_memory(
        permutations * resources.GI_BYTES_PER_PERMUTATION,
        subject=f"gi_permutations={permutations} would make esda keep {resources.format_count(permutations)} "
                "permuted Gi* neighbourhoods",
        fix=f"use at most {fit:,} permutations (999 is usual)",
    )
    gng_run("n_points", gng_params=lambda v: _hotspot_gng(v["n_points"], v["gng_params"]))(values)
    if values["gi_star"]:
        gi_available(True)


@constrained(
    value=Rule(weight_spec, str), study_area=STUDY_AREA, gi_star=Flag(none=True),
    gi_cell_m=Number(float, low=0.0, low_open=True, none=True, what="a positive cell side in metres"),
    gi_permutations=Number(int, low=0, high=GI_MAX_PERMUTATIONS, hint=f"pseudo p-values from "
                           f"{GI_MAX_PERMUTATIONS - 1:,} permutations resolve 1e-5 already (999 is usual)"),
    after=_hotspot_after)
def hotspots(
    layer: gpd.GeoDataFrame,
    n_points: int,
    *,
    value: str | ArrayLike | None = None,
    study_area: Any = None,
    gi_star: bool | None = None,
    gi_cell_m: float | None = None,
    gi_permutations: int = 0,
    random_state: int | np.random.Generator | None = None,
    progress: bool = False,
    **gng_params: Any,
) -> HotspotResult:
    """The hot points of a district, ranked, with their areas, and checked against Gi*.

    GNG2D runs with ``n_points`` nodes over the mesh of the features (one
    point per feature, its centroid), with signals weighted by ``value``. Each
    feature is then served by its nearest node — the node that wins its
    signals in training — and the hot points are the nodes ranked by the
    weight they attract:

    - ``weight``: the summed ``value`` of the features a point serves (their
      number when ``value`` is None);
    - ``rank``: 1 for the largest ``weight``, ties by node order;
    - ``score``: ``weight`` over the even share, total weight / ``n_points``;
      1 means an ordinary node, 2 one that attracts twice its share;
    - ``share``: ``weight`` over the total weight;
    - ``intensity_per_ha``: ``weight`` per hectare of the point's area.

    GNG2D spreads nodes closer together where the weight is denser, but less
    than in proportion (node density goes with about the square root of the
    signal density), so a node in a denser part attracts more weight: the
    ranking follows the density of the value, measured at the scale of the
    nodes' own spacing.

    Parameters
    ----------
    layer : GeoDataFrame
        Polygons (buildings, parcels, blocks) or points (activities,
        incidents), e.g. from :func:`urbangng.load_buildings`.
    n_points : int
        Number of hot points, 3 <= n_points < the number of distinct centroids
        of features with a positive value (inside the study area). A few, as
        the paper intends (e.g. 5-20 for a historic centre). Points GNG2D puts
        on the very spot of another are merged, with a warning.
    value : str, array-like or None
        Numeric, non-negative column calling for intervention, or one such
        value per feature (a Series aligned to the index, or an array in the
        layer's order: it is added to the features as a column named after
        the Series, or ``value``). None counts features, so the hot points
        follow building density. Missing values count as 0, with a warning.
    study_area : (Multi)Polygon or polygon GeoDataFrame, optional
        The area the hot-point areas tile; features whose centroid lies
        outside it are left out (on its edge counts as in). A shapely polygon
        is in the CRS of ``layer``; a GeoDataFrame is reprojected from its
        own. Default: the region the features' mesh
        covers together with their own ground.
    gi_star : bool or None
        Validate with Getis-Ord Gi* (needs ``esda``: ``pip install
        urbangng[stats]``). None (default): when ``esda`` is installed.
    gi_cell_m : float, optional
        Side of the square cells Gi* works on (at most 250,000 cells over the
        study area's bounds, checked before training). Default:
        the side of ``clip(25 * n_points, 100, 2500)`` squares of the study
        area's size (the cells that meet the area are kept, so about as many), so
        a cell's Gi* neighbourhood (itself and its 8 neighbours) spans about
        0.6 of a hot point's area across.
    gi_permutations : int
        0 (default): Gi*'s p-values from its normal approximation, as Getis
        and Ord define them. More, e.g. 999: pseudo p-values from that many
        conditional permutations (more robust for very skewed values; the
        first call in a process compiles esda's kernels, about half a minute).
        At most :data:`GI_MAX_PERMUTATIONS` (100,000), and within the memory
        (about 256 bytes each).
    random_state : int, Generator or None
        Seed of GNG2D and of Gi*'s permutations: the same seed gives the same
        result.
    progress : bool
        Show a progress bar during training.
    **gng_params
        Other :class:`urbangng.GNG2D` parameters. The defaults differ from
        GNG2D's for so few nodes: ``schedule="exponential"`` and
        ``n_iter=30_000 * n_points`` (:data:`HOTSPOT_GNG`).

    Every parameter is checked first, before the layer is looked at
    (:func:`check_hotspot_parameters`).

    Returns
    -------
    HotspotResult
        Its ``metrics``: ``n_points``, ``n_features``, ``value``,
        ``total_weight``, ``study_area_m2``, ``top3_share`` (weight share of
        the three hottest), ``load_gini``. With Gi*, the value is summed over
        the square cells of the study area and Gi* computed on those sums
        (``esda.G_Local``, binary queen weights, the cell included), so it
        measures the same thing as the score, the density of the value. Its
        p-values are made two-sided (twice esda's one-sided value, as the
        usual hot-spot maps report them); a cell is a significant hot cluster
        when its z is positive and its p-value passes the false discovery rate
        correction at 0.05 (``esda.fdr``). Reported: ``gi_cell_m``,
        ``gi_cells``, ``gi_hot_cells``, ``gi_fdr_p`` (the corrected
        threshold), ``gi_hot_share`` (share of the hot points lying in a
        significant hot cluster) and ``gi_hot_share_top3`` (the same for the
        three hottest).

    Examples
    --------
    >>> from urbangng import datasets, load_buildings
    >>> from urbangng.domains import hotspots
    >>> homes = load_buildings(datasets.get_path("catastro-tenerife"))
    >>> result = hotspots(homes, 8, value="dwellings", gi_star=False, random_state=0)
    >>> list(result.points["rank"])
    [1, 2, 3, 4, 5, 6, 7, 8]
    """
    import geopandas as gpd

    use_gi = gi_available(gi_star)
    layer, value = with_weight_column(layer, value, role="value")
    features = feature_layer(layer, "layer", POLYGONAL + PUNCTUAL)
    values = numeric_column(features, value, role="value")
    params = _hotspot_gng(n_points, gng_params)
    if use_gi and gi_cell_m is not None:  # before training: the study area's bounds are known already
        check_gi_cells(_study_bounds(features, study_area), gi_cell_m)
    s = serve(features, values, n_points, study_area=study_area, random_state=random_state, progress=progress,
              gng_params=params, count_name="n_points")
    xy = inside_study_area(s)
    k, total = len(s.nodes), float(s.values.sum())
    area_m2 = shapely.area(s.cells)
    with np.errstate(divide="ignore", invalid="ignore"):
        intensity = s.load / (area_m2 / 1e4)
    common = {"point_id": s.node_ids, "rank": s.rank, "score": s.load / (total / k)}
    points = {**common, "weight": s.load, "share": s.load / total, "features": s.count,
              "intensity_per_ha": intensity}
    metrics: dict[str, Any] = {
        "n_points": k,
        "n_features": int(len(s.layer)),
        "value": value or "features",
        "total_weight": total,
        "study_area_m2": float(s.area.area),
        "top3_share": float(np.sort(s.load)[::-1][:TOP].sum() / total),
        "load_gini": gini(s.load),
    }
    gi_cells = None
    if use_gi:
        gi_cells, gi_at_points, gi_metrics = _gi_check(s, xy, metrics["value"], gi_cell_m, gi_permutations,
                                                       random_state)
        points.update(gi_at_points)
        metrics.update(gi_metrics)
    order = np.argsort(s.rank)
    points_gdf = gpd.GeoDataFrame(points, geometry=shapely.points(xy), crs=s.layer.crs).iloc[order]
    areas = gpd.GeoDataFrame({**common, "area_m2": area_m2, "features": s.count, "weight": s.load,
                              "intensity_per_ha": intensity}, geometry=s.cells, crs=s.layer.crs).iloc[order]
    served = s.served_layer().rename(columns={"node_id": "hotspot_id", "node_rank": "hotspot_rank"})
    return HotspotResult(points_gdf.reset_index(drop=True), areas.reset_index(drop=True), served, gi_cells,
                         metrics, s.simplification, s.area)


#: Every parameter of :func:`hotspots` checked without the layer, as a call would check them.
check_hotspot_parameters = parameter_check(hotspots, "check_hotspot_parameters")


def _study_bounds(features: gpd.GeoDataFrame, study_area: Any) -> NDArray[np.float64]:
    """The bounds of the study area :func:`serve` will use, known before training: the Gi* grid's extent."""
    if study_area is not None:
        return np.asarray(given_study_area(features, study_area).bounds)
    pad = POINT_RADIUS_M if features.geom_type.iloc[0] in PUNCTUAL else 0.0
    return features.total_bounds + np.array([-pad, -pad, pad, pad])


@staged("Gi*")
def _gi_check(s: Service, xy: NDArray[np.float64], value: str, gi_cell_m: float | None, permutations: int,
              random_state: Any) -> tuple[gpd.GeoDataFrame, dict[str, Any], dict[str, Any]]:
    """The Gi* grid, its fields at each hot point and its measures, with the share of hot points in a hot cluster.

    Warns when Gi* finds no significant hot cluster: the ranking is then weak.
    """
    cells, at_points, metrics = gi_star_grid(s, xy, gi_cell_m, permutations, random_state)
    metrics["gi_hot_share"] = float(np.mean(at_points["gi_hot"]))
    metrics["gi_hot_share_top3"] = float(np.mean(at_points["gi_hot"][s.rank <= TOP]))
    if metrics["gi_hot_cells"] == 0:
        warn(f"Gi* finds no significant hot cluster of {value}: the value is not markedly concentrated, so the "
             "ranking of the hot points is weak (check hotspot_stability)", logger=log)
    return cells, at_points, metrics


def _hotspot_gng(n_points: Any, gng_params: dict[str, Any]) -> dict[str, Any]:
    """The GNG2D parameters of a hot-point run: :data:`HOTSPOT_GNG`'s defaults under the caller's."""
    params = {"schedule": HOTSPOT_GNG["schedule"], **gng_params}
    if "n_iter" not in params and isinstance(n_points, (int, np.integer)) and not isinstance(n_points, bool):
        params["n_iter"] = HOTSPOT_GNG["signals_per_point"] * int(n_points)
    return params


@dataclass(frozen=True, eq=False)
class StabilityReport:
    """How much the top hot points move between runs (:func:`hotspot_stability`).

    Attributes
    ----------
    top_k, runs, drop : int, int, float
        What was compared: the ``top_k`` hottest points of ``runs`` runs, each
        with its own seed and, when ``drop`` > 0, without that share of the
        features (drawn at random per run).
    match_m : float
        Two top points match when they lie within this distance: half the
        mean spacing of the hot points, ``sqrt(study area / n_points) / 2``.
    same_set : float
        Share of the pairs of runs whose top-k sets match: every top point of
        each run has a top point of the other within ``match_m``.
    feature_jaccard_mean, feature_jaccard_min : float
        Jaccard index of the features inside the top-k areas, over the pairs
        of runs (features present in both runs only).
    match_distance_median_m, match_distance_max_m : float
        Distance from each top point to the nearest top point of the other
        run, over every pair of runs.
    points : GeoDataFrame
        Every run's top points: ``run``, ``seed``, ``rank``, ``score``.
    """

    top_k: int
    runs: int
    drop: float
    match_m: float
    same_set: float
    feature_jaccard_mean: float
    feature_jaccard_min: float
    match_distance_median_m: float
    match_distance_max_m: float
    points: gpd.GeoDataFrame = field(repr=False)

    def summary(self) -> dict[str, float]:
        """The figures as a flat dict (for a table)."""
        return {k: getattr(self, k) for k in ("top_k", "runs", "drop", "match_m", "same_set",
                                              "feature_jaccard_mean", "feature_jaccard_min",
                                              "match_distance_median_m", "match_distance_max_m")}


def _stability_after(values: dict[str, Any]) -> None:
    """The top hot points among the runs' points, and the node count with GNG2D's parameters."""
    m = int(values["n_points"])
    check_integer("top_k", values["top_k"], low=1, high=m, what=f"an integer from 1 to n_points ({m})")
    gng_run("n_points", gng_params=lambda v: _hotspot_gng(v["n_points"], v["gng_params"]))(
        {**values, "random_state": None, "progress": False})


@constrained(
    n_points=Number(int, low=3),
    runs=Number(int, low=2, high=STABILITY_MAX_RUNS, hint="each run trains GNG2D anew and every pair of runs is "
                "compared"),
    drop=Number(float, low=0.0, high=0.5, high_open=True, what="a share of the features from 0 to below 0.5"),
    value=Rule(weight_spec, str), study_area=STUDY_AREA, random_state=Seed(none=False), after=_stability_after)
@staged("stability")
def hotspot_stability(
    layer: gpd.GeoDataFrame,
    n_points: int,
    *,
    top_k: int = TOP,
    runs: int = 10,
    drop: float = 0.0,
    value: str | ArrayLike | None = None,
    study_area: Any = None,
    random_state: int | np.random.Generator = 0,
    **gng_params: Any,
) -> StabilityReport:
    """Run :func:`hotspots` ``runs`` times and measure how much the ``top_k`` hot points move.

    Run ``i`` uses its own seed (drawn from ``random_state``, so the report is
    itself reproducible) and, with ``drop`` > 0, leaves out that share of the
    features at random: a small perturbation of the input. Gi* is not run.

    Parameters
    ----------
    layer, n_points, value, study_area, **gng_params
        As for :func:`hotspots`.
    top_k : int
        How many of the hottest points to compare, 1 <= top_k <= n_points.
    runs : int
        Number of runs, from 2 to :data:`STABILITY_MAX_RUNS` (1,000); the
        feature sets and distances kept for every pair of runs must fit the
        memory (checked before the first run).
    drop : float
        Share of the features each run leaves out, 0 <= drop < 0.5.
    random_state : int or Generator
        Seed of the seeds (the report is reproducible with an integer).

    Every parameter is checked first, before the layer is looked at
    (:func:`check_stability_parameters`).

    Returns
    -------
    StabilityReport
    """
    import geopandas as gpd
    import pandas as pd

    layer, value = with_weight_column(layer, value, role="value")
    features = feature_layer(layer, "layer", POLYGONAL + PUNCTUAL)
    _check_stability_memory(runs, top_k, len(features))
    if value is not None:  # checked (and missing values reported) once, not in every run
        features = features.assign(**{value: numeric_column(features, value, role="value")})
    features = features.assign(_fid=np.arange(len(features)))
    if isinstance(random_state, np.random.Generator):
        seeds = random_state.integers(2**32, size=runs, dtype=np.uint64)
    else:
        seeds = np.random.SeedSequence(int(random_state)).generate_state(runs)
    tops, sets, present, frames, area = [], [], [], [], None
    for run, seed in enumerate(seeds):
        subset = features
        if drop > 0:
            rng = np.random.default_rng(seed)
            subset = features.iloc[np.sort(rng.choice(len(features), round(len(features) * (1 - drop)),
                                                      replace=False))]
        log.debug("stability run %d of %d (seed %d)", run + 1, runs, int(seed))
        with info_as_debug():  # every run's CRS, mesh and training lines: the study logs one summary instead
            r = hotspots(subset, n_points, value=value, study_area=study_area, gi_star=False,
                         random_state=int(seed), **gng_params)
        area = area or r.study_area.area
        top = r.points.iloc[:top_k]
        tops.append(top.get_coordinates().to_numpy())
        sets.append(set(r.features["_fid"][r.features["hotspot_rank"] <= top_k]))
        present.append(set(r.features["_fid"]))
        frames.append(top[["rank", "score", "geometry"]].assign(run=run, seed=int(seed)))
    match_m = float(np.sqrt(area / n_points) / 2)
    same, jaccard, distances = [], [], []
    for a in range(runs):
        for b in range(a + 1, runs):
            d_ab = np.hypot(*(tops[a][:, None, :] - tops[b][None, :, :]).transpose(2, 0, 1))
            nearest_ab, nearest_ba = d_ab.min(axis=1), d_ab.min(axis=0)
            same.append(bool((nearest_ab <= match_m).all() and (nearest_ba <= match_m).all()))
            distances.extend([*nearest_ab, *nearest_ba])
            both = present[a] & present[b]
            sa, sb = sets[a] & both, sets[b] & both
            jaccard.append(len(sa & sb) / len(sa | sb) if sa | sb else 1.0)
    pts = gpd.GeoDataFrame(pd.concat(frames, ignore_index=True), crs=features.crs)
    report = StabilityReport(
        top_k=int(top_k), runs=int(runs), drop=float(drop), match_m=match_m, same_set=float(np.mean(same)),
        feature_jaccard_mean=float(np.mean(jaccard)), feature_jaccard_min=float(np.min(jaccard)),
        match_distance_median_m=float(np.median(distances)), match_distance_max_m=float(np.max(distances)),
        points=pts[["run", "seed", "rank", "score", "geometry"]],
    )
    log.info("stability of the top %d of %d hot points over %d runs (drop %g): the same set in %.0f%% of the pairs "
             "of runs, feature Jaccard %.2f mean, %.2f min; matched within %.1f m median, %.1f m max",
             report.top_k, n_points, report.runs, report.drop, 100 * report.same_set, report.feature_jaccard_mean,
             report.feature_jaccard_min, report.match_distance_median_m, report.match_distance_max_m)
    return report


#: Every parameter of :func:`hotspot_stability` checked without the layer, as a call would check them.
check_stability_parameters = parameter_check(hotspot_stability, "check_stability_parameters")


def _stability_bytes(runs: int, top_k: int, n_features: int) -> int:
    """The feature sets of every run and the matching distances of every pair of runs."""
    return (2 * runs * n_features * resources.STABILITY_BYTES_PER_FEATURE
            + runs * (runs - 1) * top_k * resources.STABILITY_BYTES_PER_DISTANCE)


def _check_stability_memory(runs: int, top_k: int, n_features: int) -> None:
    fit = resources.most_that_fit(lambda n: _stability_bytes(n, top_k, n_features), int(runs))
    resources.require_memory(
        _stability_bytes(runs, top_k, n_features),
        subject=f"runs={runs} would keep the top-{top_k} feature sets of {runs:,} runs over {n_features:,} "
                f"features and {resources.format_count(runs * (runs - 1) * top_k)} matching distances",
        fix=f"use fewer runs (at most {fit:,})" if fit >= 2 else "use fewer runs, or fewer features",
    )
