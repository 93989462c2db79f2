"""Progress a program can follow: stages as events, a JSON stream, a profile, and the command line's flags."""

from __future__ import annotations

import io
import json
import subprocess
import sys

import geopandas as gpd
import numpy as np
import pytest

from urbangng import GNG2D
from urbangng._support.progress import Profile, json_lines, listening, stage


def test_stages_nest_and_say_where_a_run_is():
    seen = []
    with listening(seen.append):
        with stage("outer"):
            with stage("counted", total=4) as advance:
                advance(1)
                advance(3)
    assert [(e.stage, e.event, e.done, e.total, e.depth) for e in seen] == [
        ("outer", "start", 0, 1, 0), ("counted", "start", 0, 4, 1), ("counted", "step", 1, 4, 1),
        ("counted", "step", 4, 4, 1), ("counted", "end", 4, 4, 1), ("outer", "end", 1, 1, 0)]


def test_a_stage_that_fails_has_no_end_and_no_listener_costs_nothing():
    seen = []
    with listening(seen.append), pytest.raises(ValueError), stage("doomed"):
        raise ValueError("no")
    assert [e.event for e in seen] == ["start"]
    with stage("unheard") as advance:  # nobody listens: nothing to tell, nothing raised
        advance(10)


def test_the_json_stream_is_one_object_per_line_about_a_hundred_per_stage():
    out = io.StringIO()
    with listening(json_lines(out)), stage("training", total=1_000_000) as advance:
        for _ in range(10_000):
            advance(100)
    lines = [json.loads(line) for line in out.getvalue().splitlines()]
    assert lines[0] == {"stage": "training", "event": "start", "done": 0, "total": 1_000_000, "depth": 0}
    assert lines[-1]["event"] == "end" and lines[-1]["done"] == 1_000_000
    assert 50 <= len(lines) <= 105
    assert [x["done"] for x in lines] == sorted(x["done"] for x in lines)


def test_a_fit_reports_its_start_training_and_polish():
    seen = []
    points = np.random.default_rng(0).random((3000, 2))
    with listening(seen.append):
        GNG2D(30, random_state=0, lloyd_iter=2).fit(points)
    starts = [e.stage for e in seen if e.event == "start"]
    assert starts == ["initial nodes", "training", "polish"]
    training = [e for e in seen if e.stage == "training"]
    assert training[-1].done == training[-1].total == 90_000 and len(training) > 3


def test_the_profile_times_each_stage_nested_under_the_one_it_ran_in():
    profile = Profile()
    with listening(profile):
        with stage("study"):
            with stage("a"):
                pass
            with stage("b"):
                pass
    assert [(d, n) for d, n, _, _ in profile.rows] == [(0, "study"), (1, "a"), (1, "b")]
    assert all(sec >= 0 and peak > 0 for _, _, sec, peak in profile.rows)
    assert profile.lines()[2].startswith("  a ")
    # A stage that raised inside one that caught it has no time; the one around it still gets its own.
    caught = Profile()
    with listening(caught), stage("outer"):
        with pytest.raises(ValueError), stage("failed"):
            raise ValueError("no")
    assert caught.rows[0][1] == "outer" and caught.rows[0][2] >= 0
    assert caught.rows[1][1] == "failed" and np.isnan(caught.rows[1][2])


@pytest.fixture(scope="module")
def points_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("progress") / "points.gpkg"
    xy = np.random.default_rng(0).random((3000, 2)) * 2000
    gpd.GeoDataFrame(geometry=gpd.points_from_xy(*xy.T), crs=32633).to_file(path)
    return path


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "urbangng.faces.cli", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_the_command_line_streams_its_stages_as_json(points_file, tmp_path):
    done = _cli("simplify", str(points_file), "-n", "40", "-o", str(tmp_path / "a.gpkg"), "--progress", "json")
    assert done.returncode == 0, done.stderr
    events = [json.loads(line) for line in done.stderr.splitlines() if line.startswith("{")]
    starts = [e["stage"] for e in events if e["event"] == "start"]
    assert starts == ["read", "simplify", "mesh", "initial nodes", "training", "polish", "reconstruction", "write",
                      "summary"]
    assert [e["depth"] for e in events if e["event"] == "start" and e["stage"] in ("read", "mesh")] == [0, 1]
    end = next(e for e in events if e["stage"] == "training" and e["event"] == "end")
    assert end["done"] == end["total"] > 0
    assert "written:" in done.stdout and "{" not in done.stdout  # the summary is untouched


@pytest.mark.slow
def test_the_command_line_profiles_a_run_and_takes_a_bare_progress_before_input(points_file, tmp_path):
    done = _cli("simplify", "--progress", str(points_file), "-n", "40", "-o", str(tmp_path / "b.gpkg"), "--profile")
    assert done.returncode == 0, done.stderr
    table = done.stdout.split("profile:\n", 1)[1].splitlines()
    assert table[0].split() == ["stage", "seconds", "peak", "MB"]
    names = [line.split()[0] for line in table[1:]]
    assert names[:3] == ["read", "simplify", "mesh"] and names[-2:] == ["write", "summary"]
    assert float(table[1].split()[-2]) >= 0.0
    bad = _cli("simplify", str(points_file), "-n", "40", "-o", str(tmp_path / "c.gpkg"), "--progress=loud")
    assert bad.returncode != 0 and bad.stderr.count("\n") == 1 and "loud" in bad.stderr
