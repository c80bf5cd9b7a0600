"""The explore task: frontier choice, completion, return home, metrics over time."""

from __future__ import annotations

import numpy as np
import pytest

from sim2d.runner import RunOptions, run
from workbench.scene.plan import Clutter, FloorPlan


def _strip():
    """A 7 x 1.6 m corridor with two cabinets (without them the scan matcher cannot
    tell where along the corridor it is): from its west end the far end is beyond the
    LIDAR's 3.5 m."""
    p = FloorPlan.box_room(7.0, 1.6, name="strip")
    p.clutter = [Clutter((2.2, 1.35), (0.5, 0.3, 0.8)), Clutter((4.8, 0.25), (0.4, 0.5, 0.8))]
    return p


@pytest.fixture(scope="module")
def corridor_run():
    return run(_strip(), "explore", 120.0, seed=0, options=RunOptions(spawn=(0.6, 0.8, 0.0)))


def test_explore_finishes_and_returns_home(corridor_run):
    res = corridor_run
    assert res.status == "explored", res.messages
    assert res.truth[:, 0].max() > 3.5                      # it went to the far end
    assert np.hypot(*(res.truth[-1, :2] - [0.6, 0.8])) < 0.5  # and came back
    assert res.sim_time_s < 120.0


def test_explored_corridor_is_mapped(corridor_run):
    m = corridor_run.metrics()["map"]
    assert m["rule"] == "observable"
    assert m["iou"] > 0.9 and m["unaligned"]["iou"] > 0.9


def test_coverage_timeline_grows_to_the_final_figure(corridor_run):
    m = corridor_run.metrics()["map"]
    tl = np.array(m["timeline"])
    assert tl.shape[1] == 3 and len(tl) >= 2
    assert np.all(np.diff(tl[:, 0]) > 0) and tl[-1, 0] == pytest.approx(
        corridor_run.sim_time_s, abs=0.1)
    assert np.all((tl[:, 1:] >= 0) & (tl[:, 1:] <= 1))
    assert tl[-1, 1] == pytest.approx(m["coverage"], abs=0.02)
    fine = np.array(corridor_run.coverage_timeline(step_s=5.0))
    assert fine[0, 1] < 0.7 < fine[:, 1].max()    # the corridor's far end came later


def test_without_return_home_it_stops_where_exploring_ended():
    res = run(_strip(), "explore", 120.0, seed=0,
              options=RunOptions(spawn=(0.6, 0.8, 0.0), return_home=False))
    assert res.status == "explored"
    assert np.hypot(*(res.truth[-1, :2] - [0.6, 0.8])) > 2.0


def test_same_seed_gives_the_same_exploration():
    a = run("turtlebot3-world", "explore", seconds=15.0, seed=4)
    b = run("turtlebot3-world", "explore", seconds=15.0, seed=4)
    np.testing.assert_array_equal(a.truth, b.truth)
    np.testing.assert_array_equal(a.estimate, b.estimate)
