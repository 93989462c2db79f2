"""Wi-Fi siting against the proven optimum of the partial set covering problem.

Measures, asserts nothing. Results in benchmarks/results/bench_wifi_optimum.json.

The problem: candidate sites are the distinct centroids of the inhabited buildings
(weight > 0), a building is covered by a site within ``radius``, and the fewest
sites must cover ``target`` (95%) of the weight. For every instance:

- urbangng's answer: ``site_access_points(..., method="coverage")`` (the default) and
  ``method="gng"`` (the pure GNG2D placement), the count and the time of each;
- the exact integer programme (ILP), sparse: one binary y_j per site, one z_i in
  [0, 1] per building (covered or not), z_i <= sum of y_j over the sites within the
  radius, sum w_i z_i >= target * W, minimise sum y_j. Solved by HiGHS (highspy,
  ``pip install -e ".[optim]"``) with a time limit (default 600 s); its proven lower
  bound, status and time are recorded, so the optimality gap of urbangng's answer is
  exact where the ILP finishes and an upper bound on the gap where it does not;
- on small instances (--spopt-below demand points), PySAL spopt's dense MCLP with as many
  sites as urbangng's answer (CBC through PuLP), its coverage and time, beside the same
  model built sparse (HiGHS through scipy): maximal coverage with p sites;
- the density rule: Spearman's correlation of access points per km² with dwellings per
  km² over a grid of square cells (at least 50 holding a dwelling).

Instances: the bundled samples with buildings (Catastro Tenerife, dwellings; Helsinki,
floor area; Leeds, buildings alike) and synthetic towns of 2,000, 10,000 and 100,000
buildings (``town``: ``synthetic_city`` shrunk to the density of its 100,000-point city,
10 m square footprints, dwellings from the floor area).

    python benchmarks/bench_wifi_optimum.py [--time-limit 600] [--radius 100] [--sizes 2000 10000 100000]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import geopandas as gpd
import numpy as np
import shapely
from scipy.stats import spearmanr

from urbangng import datasets, load_buildings
from urbangng.domains import site_access_points
from urbangng.domains._covering import coverage_graph

RESULTS = Path(__file__).resolve().parent / "results"
#: Linear scale of a town against synthetic_city of 100,000 points: sqrt(14,600 / 3,000) buildings per km² at the peak.
TOWN_SCALE = 2.2


def town(n: int, seed: int = 0) -> gpd.GeoDataFrame:
    """``synthetic_city(n)`` scaled about its centre to one density at every size, as footprints.

    Every town has the same urban fabric (a dense centre, sub-centres, a sparse
    background, a river and parks) at any size: the scale puts about 3,000 buildings
    per km² at the centre's peak (the 100,000-point city has 14,600, more 10 m squares
    than fit). Buildings are 10 m squares; dwellings one per 100 m² of floor area, at
    least one.
    """
    city = datasets.synthetic_city(n, seed=seed)
    xy = shapely.get_coordinates(city.geometry.values)
    lo, hi = city.total_bounds[:2], city.total_bounds[2:]
    centre = (lo + hi) / 2
    xy = centre + (xy - centre) * TOWN_SCALE * np.sqrt(n / 100_000)
    floor = city["floor_area_m2"].to_numpy()
    return gpd.GeoDataFrame({"floor_area_m2": floor, "dwellings": np.maximum(1, np.round(floor / 100))},
                            geometry=shapely.box(xy[:, 0] - 5, xy[:, 1] - 5, xy[:, 0] + 5, xy[:, 1] + 5),
                            crs=city.crs)


def demand(buildings: gpd.GeoDataFrame, weight: str | None) -> tuple[np.ndarray, np.ndarray]:
    """The inhabited buildings' distinct centroids and their summed weight, as urbangng sites them."""
    w = np.ones(len(buildings)) if weight is None else np.nan_to_num(buildings[weight].to_numpy(dtype=float))
    xy = shapely.get_coordinates(shapely.centroid(np.asarray(buildings.geometry.values)))
    keep = w > 0
    unique, inverse = np.unique(xy[keep], axis=0, return_inverse=True)
    return unique, np.bincount(inverse.ravel(), weights=w[keep])


def exact(xy: np.ndarray, w: np.ndarray, radius: float, target: float, time_limit: float) -> dict:
    """The sparse partial set covering ILP by HiGHS: count, proven bound, status and time."""
    import highspy
    from scipy import sparse

    n = len(xy)
    indptr, indices = coverage_graph(xy, radius)  # the very graph urbangng's siting searches
    rows, cols = np.repeat(np.arange(n), np.diff(indptr)), indices
    # Columns: y_0..y_{n-1} (sites), z_0..z_{n-1} (buildings covered). Rows: z_i - sum y_j <= 0; sum w z >= T.
    cover = sparse.coo_matrix((-np.ones(len(rows)), (rows, cols)), shape=(n, n))
    a = sparse.vstack([sparse.hstack([cover, sparse.identity(n)]),
                       sparse.hstack([sparse.csr_matrix((1, n)), sparse.csr_matrix(w[None, :])])]).tocsc()
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("time_limit", float(time_limit))
    h.setOptionValue("threads", 1)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = 2 * n, n + 1
    lp.col_cost_ = np.r_[np.ones(n), np.zeros(n)]
    lp.col_lower_, lp.col_upper_ = np.zeros(2 * n), np.ones(2 * n)
    lp.row_lower_ = np.r_[np.full(n, -highspy.kHighsInf), target * w.sum()]
    lp.row_upper_ = np.r_[np.zeros(n), highspy.kHighsInf]
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = a.indptr, a.indices, a.data
    lp.integrality_ = [highspy.HighsVarType.kInteger] * n + [highspy.HighsVarType.kContinuous] * n
    h.passModel(lp)
    t = time.perf_counter()
    h.run()
    seconds = time.perf_counter() - t
    info, status = h.getInfo(), h.modelStatusToString(h.getModelStatus())
    solved = info.primal_solution_status == 2  # a feasible integer solution was found
    return {"status": status, "optimal": status == "Optimal", "seconds": seconds,
            "count": int(round(info.objective_function_value)) if solved else None,
            "bound": int(np.ceil(info.mip_dual_bound - 1e-6)), "pairs": int((len(indices) - n) // 2)}


def sparse_mclp(xy: np.ndarray, w: np.ndarray, radius: float, p: int) -> dict:
    """The same MCLP as spopt's, sparse (only the pairs within the radius), by HiGHS: coverage and time."""
    from scipy import sparse
    from scipy.optimize import LinearConstraint, milp

    n = len(xy)
    indptr, indices = coverage_graph(xy, radius)
    cover = sparse.csr_matrix((-np.ones(len(indices)), indices, indptr), shape=(n, n))
    a = sparse.vstack([sparse.hstack([cover, sparse.identity(n)]),
                       sparse.hstack([sparse.csr_matrix(np.ones((1, n))), sparse.csr_matrix((1, n))])])
    t = time.perf_counter()
    res = milp(np.r_[np.zeros(n), -w], integrality=np.r_[np.ones(n), np.zeros(n)], bounds=(0, 1),
               constraints=LinearConstraint(a, np.r_[np.full(n, -np.inf), 0], np.r_[np.zeros(n), p]))
    return {"coverage": float(-res.fun / w.sum()), "seconds": time.perf_counter() - t, "status": int(res.status)}


def spopt_mclp(xy: np.ndarray, w: np.ndarray, radius: float, p: int) -> dict:
    """Spopt's dense MCLP with p sites (CBC): coverage and time."""
    import pulp
    from scipy.spatial.distance import cdist
    from spopt.locate import MCLP

    t = time.perf_counter()
    model = MCLP.from_cost_matrix(cdist(xy, xy), w, service_radius=radius, p_facilities=p)
    model.solve(pulp.PULP_CBC_CMD(msg=False))
    seconds = time.perf_counter() - t
    sites = [f for f, clients in enumerate(model.fac2cli) if len(clients)]
    covered = (cdist(xy, xy[sites]) <= radius).any(axis=1)
    return {"coverage": float(w[covered].sum() / w.sum()), "seconds": seconds}


def density_rule(result, buildings: gpd.GeoDataFrame, dwellings: str | None, n_cells: int = 100) -> dict:
    """Spearman of APs per km² with dwellings per km² over square cells holding dwellings."""
    from urbangng.domains._cells import square_grid

    area = result.study_area
    grid = square_grid(area, n_cells=n_cells)
    w = np.ones(len(buildings)) if dwellings is None else np.nan_to_num(buildings[dwellings].to_numpy(float))
    bxy = shapely.get_coordinates(shapely.centroid(np.asarray(buildings.geometry.values)))
    cell_w = np.bincount(np.maximum(grid.locate(bxy), 0), weights=w * (grid.locate(bxy) >= 0),
                         minlength=len(grid.cells))
    aps = grid.locate(shapely.get_coordinates(result.aps.geometry.values))
    cell_aps = np.bincount(aps[aps >= 0], minlength=len(grid.cells))
    km2 = shapely.area(grid.cells) / 1e6
    used = cell_w > 0
    rho = spearmanr(cell_aps[used] / km2[used], cell_w[used] / km2[used]).statistic
    return {"cells": int(used.sum()), "spearman": float(rho), "cell_m": float(grid.side)}


def instances(sizes: list[int]) -> list[tuple[str, gpd.GeoDataFrame, str | None, str | None]]:
    """(name, buildings, weight, dwellings column for the density rule)."""
    get = datasets.get_path
    cases = [("Catastro Tenerife (dwellings)", load_buildings(get("catastro-tenerife")), "dwellings", "dwellings"),
             ("Helsinki (floor area)", load_buildings(get("helsinki")), "floor_area_m2", "floor_area_m2"),
             ("Leeds (buildings alike)", load_buildings(get("leeds")), None, None)]
    for n in sizes:
        cases.append((f"town of {n:,} (dwellings)", town(n), "dwellings", "dwellings"))
    return cases


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--radius", type=float, default=100.0)
    parser.add_argument("--target", type=float, default=0.95)
    parser.add_argument("--time-limit", type=float, default=600.0, help="seconds for each exact solve")
    parser.add_argument("--sizes", type=int, nargs="*", default=[2_000, 10_000, 100_000])
    parser.add_argument("--spopt-below", type=int, default=1_500, help="run spopt's dense MCLP on instances "
                        "with fewer demand points than this")
    parser.add_argument("--no-gng", action="store_true", help="skip the pure GNG2D placement")
    parser.add_argument("--no-exact", action="store_true", help="skip the exact programme (timing runs)")
    parser.add_argument("--repeat", type=int, default=1, help="time urbangng's answer this many times (median)")
    parser.add_argument("--out", default="bench_wifi_optimum.json", help="file name under benchmarks/results")
    args = parser.parse_args()
    report: dict = {"machine": f"{platform.processor() or platform.machine()}, python {platform.python_version()}",
                    "radius_m": args.radius, "target": args.target, "time_limit_s": args.time_limit, "cases": {}}
    head = (f"{'instance':32s} {'demand':>7s} {'ours':>5s} {'s':>6s} {'gng':>5s} {'ILP':>5s} {'bound':>5s} "
            f"{'ILP s':>7s} {'gap':>6s} {'rho':>5s}")
    print(head)
    for name, buildings, weight, dwellings in instances(args.sizes):
        xy, w = demand(buildings, weight)
        runs = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            ours = site_access_points(buildings, radius_m=args.radius, target_coverage=args.target, weight=weight,
                                      random_state=0)
            runs.append(time.perf_counter() - t)
        ours_s = float(np.median(runs))
        row: dict = {"demand_points": len(xy), "ours": ours.metrics["n_aps"], "ours_s": ours_s, "ours_runs_s": runs,
                     "ours_coverage": ours.metrics["weight_covered"],
                     "density_rule": density_rule(ours, buildings, dwellings)}
        if not args.no_gng:
            t = time.perf_counter()
            gng = site_access_points(buildings, radius_m=args.radius, target_coverage=args.target, weight=weight,
                                     method="gng", random_state=0)
            row.update(gng=gng.metrics["n_aps"], gng_s=time.perf_counter() - t,
                       gng_density_rule=density_rule(gng, buildings, dwellings))
        ilp = {"count": None, "bound": 0, "seconds": 0.0, "optimal": False}
        if not args.no_exact:
            row["exact"] = ilp = exact(xy, w, args.radius, args.target, args.time_limit)
        best = ilp["count"] if ilp["optimal"] else max(ilp["bound"], 1)
        row["ratio_to_optimum" if ilp["optimal"] else "ratio_to_bound"] = row["ours"] / best
        if len(xy) < args.spopt_below:
            row["spopt_mclp_same_p"] = spopt_mclp(xy, w, args.radius, row["ours"])
            row["sparse_mclp_same_p"] = sparse_mclp(xy, w, args.radius, row["ours"])
        report["cases"][name] = row
        gap = f"{row['ours'] / best:.3f}" + ("" if ilp["optimal"] else "+")
        print(f"{name:32s} {len(xy):7,d} {row['ours']:5d} {ours_s:6.1f} {row.get('gng', 0):5d} "
              f"{ilp['count'] or 0:5d} {ilp['bound']:5d} {ilp['seconds']:7.1f} {gap:>6s} "
              f"{row['density_rule']['spearman']:5.2f}", flush=True)
        RESULTS.mkdir(exist_ok=True)  # written after every instance: a long run keeps what it measured
        (RESULTS / args.out).write_text(json.dumps(report, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
