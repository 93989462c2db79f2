"""The report's maps at any scale.

The map fills its figure, the colour bar and the scale bar hide nothing,
markers follow their number, and what a plan misses stays visible.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from conftest import UTM33N, grid_centres, square_footprints  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from urbangng.domains import concentration_nodes, site_access_points  # noqa: E402
from urbangng.output.plot import MAP, clear_corner, map_axes, marker_size  # noqa: E402


def new_map():
    fig = Figure()
    FigureCanvasAgg(fig)
    return map_axes(fig)


def box_aspect(ax) -> float:
    w, h = ax.figure.get_size_inches()
    box = ax.get_position()
    return (box.height * h) / (box.width * w)


def data_aspect(ax) -> float:
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return (y1 - y0) / (x1 - x0)


def strip(width: float, height: float, n: int = 600, seed: int = 0):
    """Buildings over a ``width`` x ``height`` m rectangle, denser at its middle."""
    rng = np.random.default_rng(seed)
    xy = np.column_stack([rng.random(n) * width, rng.random(n) * height]) + (450_000, 5_550_000)
    return square_footprints(xy, size=6, dwellings=rng.integers(1, 9, n).astype(float))


@pytest.mark.parametrize(("width", "height"), [(3000.0, 1000.0), (1000.0, 1000.0), (700.0, 1000.0)])
def test_the_map_takes_the_shape_of_its_area_with_no_blank_band(width, height):
    result = concentration_nodes(strip(width, height), 6, weight="dwellings", random_state=0)
    ax = result.plot(ax=new_map())
    ax.figure.canvas.draw()
    assert box_aspect(ax) == pytest.approx(data_aspect(ax), rel=1e-3)  # the data fill the map's box
    assert data_aspect(ax) == pytest.approx(height / width, rel=0.1)  # and the box has the area's shape
    bar = next(c for c in ax.child_axes if c.get_gid() == "urbangng-colorbar")
    assert bar.get_position().height <= ax.get_position().height  # no taller than the map
    assert not [t for t in bar.get_yticklabels() if "e" in t.get_text()]  # 1.6M, not a "1e6" offset
    legend = ax.get_legend()
    assert legend.get_window_extent().y1 < ax.get_window_extent().y0  # below the map, on no building


def test_the_scale_bar_takes_the_corner_where_least_is_drawn():
    ax = new_map()
    rng = np.random.default_rng(0)
    crowd = rng.random((500, 2)) * [300, 100]  # everything in the lower left
    ax.scatter(*np.r_[crowd, [[1000, 1000]]].T)
    ax.set_xlim(0, 1000)
    ax.set_ylim(0, 1000)
    assert clear_corner(ax) != "lower left"
    # A town whose lower-left corner is full and whose upper-right one is empty: the bar goes where it hides none.
    rng = np.random.default_rng(2)
    xy = rng.random((800, 2)) * 1000
    xy = xy[(xy[:, 0] < 700) | (xy[:, 1] < 700)] + (450_000, 5_550_000)
    town = square_footprints(xy, size=6, dwellings=np.ones(len(xy)))
    ax = concentration_nodes(town, 5, weight="dwellings", random_state=0).plot(ax=new_map())
    bar = next(a for a in ax.artists if a.get_gid() == "urbangng-scale-bar")
    assert bar.loc == 1  # matplotlib's code of "upper right"


def test_markers_shrink_as_they_grow_in_number():
    ax = new_map()
    ax.fill([0, 1000, 1000, 0], [0, 0, 1000, 1000])  # a square kilometre: the map fits it
    sizes = [marker_size(n, ax) for n in (10, 100, 1000, 5000)]
    assert sizes == sorted(sizes, reverse=True) and sizes[0] > 4 * sizes[-1]
    box = ax.get_position()
    width, height = np.array(ax.figure.get_size_inches()) * (box.width, box.height) * 72
    for n, size in zip((100, 1000), sizes[1:3], strict=True):
        assert n * size <= 0.1 * width * height  # a tenth of the map under the markers, at most


@pytest.mark.slow
def test_a_city_of_twenty_thousand_buildings_keeps_its_coverage_and_its_gaps_visible():
    from urbangng.analyses.registry import run_analysis

    rng = np.random.default_rng(1)
    centre = rng.normal(size=(14_000, 2)) * 900
    outskirts = rng.uniform(-5000, 5000, (6_000, 2))
    xy = np.r_[centre, outskirts] + (450_000, 5_550_000)
    city = square_footprints(xy, size=7, dwellings=np.ones(len(xy)))
    run = run_analysis("wifi", city, kind="buildings", random_state=0, radius_m=120.0)
    ax = run.result.plot(ax=new_map())
    aps, out = run.result.aps, run.result.buildings[~run.result.buildings["covered"]]
    assert len(aps) > 300 and len(out) > 100
    drawn = {c.get_zorder(): c for c in ax.collections}
    marker = max(drawn)  # the access points on top
    across = np.sqrt(drawn[marker].get_sizes()[0])
    width_pt = ax.get_position().width * ax.figure.get_size_inches()[0] * 72
    reach = 2 * 120.0 * width_pt / ax.dataLim.width
    assert across <= max(reach / 2, 1.5)  # a marker never hides the disc it stands in
    # The buildings out of reach are marked at their centres, over the coverage, so they show at city scale.
    gaps = [c for c in ax.collections if c.get_zorder() == 4 and len(c.get_offsets()) == len(out)]
    assert gaps and gaps[0].get_facecolor()[0][:3] == pytest.approx(matplotlib.colors.to_rgb("#CC79A7"))


def test_a_map_drawn_on_the_caller_s_own_axes_stays_on_them():
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 5))
    town = square_footprints(grid_centres(400.0, 20.0), size=8, crs=UTM33N, dwellings=np.ones(400))
    wifi = site_access_points(town, radius_m=60, random_state=0)
    box = left.get_position().bounds
    assert wifi.plot(ax=left) is left and left.get_label() != MAP
    assert tuple(fig.get_size_inches()) == (10, 5)  # a caller's figure keeps its size, its axes their place
    assert left.get_position().bounds == box and left.get_legend() is not None and not right.has_data()
    plt.close(fig)
