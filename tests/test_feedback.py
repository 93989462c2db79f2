"""Feedback where it is read: warnings a caller can act on reach the caller; a study logs one line, not every run's."""

from __future__ import annotations

import logging

import geopandas as gpd
import numpy as np
import pytest
import shapely
from conftest import UTM33N, grid_centres, square_footprints

from urbangng import TriangleMesh, UrbanGNGWarning, load_roads, reconstruct, simplify
from urbangng._support.feedback import info_as_debug
from urbangng.domains import concentration_nodes, design_network, hotspot_stability, site_access_points

#: A short training: these tests are about what is said, not about the nodes.
QUICK = dict(n_iter=20_000)


@pytest.fixture(scope="module")
def blocks():
    """900 buildings on a regular grid, one to five floors."""
    return square_footprints(grid_centres(), levels=np.random.default_rng(0).integers(1, 6, 900).astype(float))


def grid_lines(n: int, step: float, x0: float = 0.0) -> list[shapely.LineString]:
    lines = []
    for i in range(n):
        for j in range(n - 1):
            lines.append(shapely.LineString([(x0 + i * step, j * step), (x0 + i * step, (j + 1) * step)]))
            lines.append(shapely.LineString([(x0 + j * step, i * step), (x0 + (j + 1) * step, i * step)]))
    return lines


def info_messages(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name.startswith("urbangng") and r.levelno == logging.INFO]


# ------------------------------------------------------------------ warnings
def test_a_fixed_number_of_access_points_short_of_the_target_warns_at_the_callers_line(town):
    with pytest.warns(UrbanGNGWarning, match=r"5 access points of 50 m cover .* short of the 95\.0% asked: "
                                             r"give more access points or a larger radius") as record:
        wifi = site_access_points(town, radius_m=50, n_aps=5, random_state=0, **QUICK)
    assert not wifi.metrics["target_met"]
    assert record[0].filename == __file__


def test_a_fixed_number_of_access_points_over_capacity_warns(town):
    with pytest.warns(UrbanGNGWarning, match=r"4 access points leave a load of .* more than capacity=200 .*"
                                             r"give more access points, or n_aps=None"):
        wifi = site_access_points(town, radius_m=150, n_aps=4, capacity=200, random_state=0, **QUICK)
    assert wifi.aps["over_capacity"].any()


def test_access_points_within_capacity_do_not_warn_of_it(town):
    with pytest.warns(UrbanGNGWarning) as record:  # short of the target (a small radius), but not overloaded
        site_access_points(town, radius_m=50, n_aps=5, capacity=10_000, random_state=0, **QUICK)
    assert not any("capacity" in str(w.message) for w in record)


def test_a_planar_reconstruction_that_keeps_no_triangle_warns():
    # Two separate squares, two nodes in one and one in the other: the only
    # triangle of the nodes would join the parts.
    xs, ys = np.meshgrid(np.arange(11.0), np.arange(11.0))
    square = np.column_stack([xs.ravel(), ys.ravel()])
    mesh = TriangleMesh.from_points(np.concatenate([square, square + [100.0, 0.0]]), crs=UTM33N, max_edge=5)
    with pytest.warns(UrbanGNGWarning, match="kept no triangle: the 3 nodes are too sparse .* use more nodes, "
                                             "or method='paper'"):
        rec = reconstruct(mesh, [[2, 3], [8, 6], [105, 2]], method="planar")
    assert rec.mesh.n_triangles == 0


def test_a_dwellings_column_that_is_not_numeric_warns_that_it_is_not_reported(blocks):
    with pytest.warns(UrbanGNGWarning, match="column 'dwellings' is not numeric: not reported; convert it"):
        result = concentration_nodes(blocks.assign(dwellings="many"), 5, random_state=0, **QUICK)
    assert "dwellings" not in result.nodes


def test_key_nodes_cut_off_from_the_largest_street_part_warn():
    # A large grid and a small one 3 km away: no street joins them.
    lines = grid_lines(8, 100.0) + grid_lines(4, 100.0, x0=3000.0)
    roads = load_roads(gpd.GeoDataFrame({"highway": ["residential"] * len(lines)}, geometry=lines, crs=UTM33N))
    with pytest.warns(UrbanGNGWarning, match=r"key node\(s\) lie in a part of the street graph cut off from its "
                                             r"largest part: .* give a street network whose parts join"):
        net = design_network(roads, 10, random_state=0, **QUICK)
    assert not net.nodes.main_component.all()


# ------------------------------------------------------------------ logging
def test_a_stability_study_logs_one_summary_at_info_not_every_run(blocks, caplog):
    with caplog.at_level(logging.INFO, logger="urbangng"):
        report = hotspot_stability(blocks, 12, runs=4, random_state=0, **QUICK)
    info = info_messages(caplog)
    assert len(info) <= 5
    summaries = [m for m in info if m.startswith("stability of the top 3 of 12 hot points over 4 runs")]
    assert len(summaries) == 1 and f"{100 * report.same_set:.0f}% of the pairs" in summaries[0]
    assert not any(m.startswith("GNG2D:") for m in info)


def test_the_runs_of_a_stability_study_are_logged_at_debug(blocks, caplog):
    with caplog.at_level(logging.DEBUG, logger="urbangng"):
        hotspot_stability(blocks, 12, runs=4, random_state=0, **QUICK)
    training = [r for r in caplog.records if r.getMessage().startswith("GNG2D:")]
    assert len(training) == 4 and {r.levelno for r in training} == {logging.DEBUG}
    assert {r.levelname for r in training} == {"DEBUG"}
    assert len(info_messages(caplog)) == 1  # the summary


def test_a_single_simplify_logs_its_training_and_reconstruction_at_info(caplog):
    mesh = TriangleMesh.from_points(np.random.default_rng(7).random((2000, 2)) * 1000.0, crs=UTM33N)
    with caplog.at_level(logging.INFO, logger="urbangng"):
        simplify(mesh, 30, random_state=0, **QUICK)
    info = info_messages(caplog)
    assert any(m.startswith("GNG2D: 30 nodes from 2000 points") for m in info)
    assert any(m.startswith("simplified 2000 vertices") for m in info)


@pytest.mark.parametrize("level", [logging.INFO, logging.DEBUG, logging.WARNING])
def test_info_as_debug_restores_the_loggers_as_they_were(level, caplog):
    package, child = logging.getLogger("urbangng"), logging.getLogger("urbangng.simplification")
    with caplog.at_level(level, logger="urbangng"):
        before = (package.level, list(package.filters), list(child.filters))
        with info_as_debug():
            child.info("inner")
            child.warning("still a warning")
        assert (package.level, list(package.filters), list(child.filters)) == before
        child.info("outer")
    messages = {r.getMessage(): r.levelno for r in caplog.records}
    assert messages.get("still a warning") == logging.WARNING
    assert messages.get("inner") == (logging.DEBUG if level == logging.DEBUG else None)
    assert ("outer" in messages) == (level <= logging.INFO)


def test_info_as_debug_drops_inner_info_for_a_root_level_configuration(caplog):
    # The usual script setup, logging.basicConfig(level=INFO): the level is the root's, not urbangng's.
    with caplog.at_level(logging.INFO):
        with info_as_debug():
            logging.getLogger("urbangng.mesh.triangles").info("inner")
        logging.getLogger("urbangng.mesh.triangles").info("outer")
    assert [r.getMessage() for r in caplog.records] == ["outer"]

