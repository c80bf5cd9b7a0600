"""Frontier pricing: the Dijkstra cost field, the visibility gain, reachability."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim2d.navigation import (
    Costmap,
    FrontierOptions,
    Navigator,
    NavigatorOptions,
    PlanOptions,
    cost_field,
    frontier_clusters,
    plan,
    score_frontiers,
)
from sim2d.navigation._gain_kernel import count_visible_unknown
from sim2d.slam.grid import OccupancyGrid
from workbench.errors import WorkbenchError


def _grid(free: np.ndarray, occ: np.ndarray | None = None, res: float = 0.1) -> OccupancyGrid:
    g = OccupancyGrid(resolution_m=res, origin_xy=(0.0, 0.0), shape=free.shape, growable=False)
    g.log_odds[free] = -2.0
    if occ is not None:
        g.log_odds[occ] = 3.0
    return g


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_cost_field_equals_the_a_star_cost_of_every_goal(seed):
    rng = np.random.default_rng(seed)
    occ = rng.random((24, 30)) < 0.12
    occ[2, 2] = False
    g = _grid(~occ, occ)
    cm = Costmap.from_grid(g, inflation_radius_m=0.3, robot_radius_m=0.05)
    start = cm.cell_to_world(np.array([2, 2]))
    field = cost_field(cm, start)
    for rc in rng.integers(0, [24, 30], size=(8, 2)):
        res = plan(cm, start, cm.cell_to_world(rc))
        if res.found:
            assert field[rc[0], rc[1]] == pytest.approx(res.cost, rel=1e-9)
        elif res.reason == "no path":
            assert np.isinf(field[rc[0], rc[1]])


def test_cost_field_is_infinite_behind_a_closed_wall_and_from_inside_an_obstacle():
    occ = np.zeros((20, 40), bool)
    occ[:, 20] = True  # a wall without a door
    g = _grid(~occ, occ)
    cm = Costmap.from_grid(g, inflation_radius_m=0.3, robot_radius_m=0.05)
    f = cost_field(cm, (0.5, 1.0))
    assert np.isfinite(f[10, 5]) and np.isinf(f[10, 30])
    assert np.isinf(cost_field(cm, (2.05, 1.0))).all()  # start in the wall
    with pytest.raises(WorkbenchError, match="Costmap"):
        cost_field(g, (0.5, 1.0))


def test_visible_unknown_counts_a_disc_and_stops_at_walls():
    state = np.zeros((81, 81), np.uint8)
    n = count_visible_unknown(state, 40.5, 40.5, 720, 20.0, np.zeros((81, 81), np.int64), 1)
    assert n == pytest.approx(np.pi * 20.5 ** 2, rel=0.08)
    state[:, 45] = 2  # a wall 4.5 cells east: the circular segment beyond it is hidden
    n_wall = count_visible_unknown(state, 40.5, 40.5, 720, 20.0,
                                   np.zeros((81, 81), np.int64), 1)
    r, d = 20.5, 4.5
    segment = r * r * np.arccos(d / r) - d * np.sqrt(r * r - d * d)
    assert n_wall == pytest.approx(n - segment - 2 * np.sqrt(r * r - d * d), rel=0.05)


def _two_rooms(door_open: bool = True):
    """0.1 m cells, 6 x 7 m. A wall at x = 3.0-3.2 m with a door at its north end
    (y 5.0-5.9 m). Known: the west room except its north-west corner (x < 1, y > 4),
    and a strip x < 4 m of the east room; the rest of the east room is unknown.
    The robot stands at (2.5, 0.5), just west of the wall's south end."""
    occ = np.zeros((60, 70), bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[:50, 30:32] = True
    if not door_open:
        occ[50:59, 30:32] = True
    free = ~occ
    free[:, 40:69] = False          # east room unknown beyond x = 4 m
    free[40:59, 1:10] = False       # west room's north-west corner unknown
    return _grid(free, occ)


START = (2.5, 0.5)


def _frontier_on(scored, east: bool):
    return [f for f in scored if (f.target_xy[0] > 3.2) == east]


def test_frontier_behind_a_wall_is_priced_by_the_way_round():
    g = _two_rooms()
    cm = Costmap.from_grid(g, inflation_radius_m=0.3, robot_radius_m=0.1)
    scored = score_frontiers(g, cm, START)
    east, west = _frontier_on(scored, True)[0], _frontier_on(scored, False)[0]
    d_east = np.hypot(*(east.target_xy - START))
    d_west = np.hypot(*(west.target_xy - START))
    assert d_east < d_west                  # nearer in a straight line ...
    assert east.cost_m > 2 * d_east         # ... but the way round is through the door
    assert east.cost_m > west.cost_m
    for f in scored:
        assert f.utility == pytest.approx(f.gain_m2 / (f.cost_m + 1.0))


def test_unreachable_and_gainless_frontiers_are_left_out():
    g = _two_rooms(door_open=False)
    cm = Costmap.from_grid(g, inflation_radius_m=0.3, robot_radius_m=0.1)
    scored = score_frontiers(g, cm, START)
    assert scored and not _frontier_on(scored, True)  # the east room cannot be reached
    # a free room whose 3-cell thick wall was never hit in four cells of its face: the
    # free cells before them are frontier cells, but behind them is the wall
    occ = np.zeros((30, 30), bool)
    occ[0:3, :] = occ[-3:, :] = True
    occ[:, 0:3] = occ[:, -3:] = True
    box = _grid(~occ, occ)
    box.log_odds[10:14, 2] = 0.0        # the never-hit patch of the west wall's face
    cmb = Costmap.from_grid(box, inflation_radius_m=0.3, robot_radius_m=0.1)
    opts = FrontierOptions(min_size_cells=3, approach_m=0.3)
    assert len(frontier_clusters(box, min_size_cells=3)) == 1
    assert score_frontiers(box, cmb, (1.5, 1.5), options=opts) == []
    box.log_odds[10:14, 0:2] = 0.0      # ... unless the wall is unknown behind the patch
    assert score_frontiers(box, cmb, (1.5, 1.5), options=replace(opts, min_gain_m2=0.05))


def test_blacklisted_frontiers_are_not_offered():
    g = _two_rooms()
    cm = Costmap.from_grid(g, inflation_radius_m=0.3, robot_radius_m=0.1)
    first = score_frontiers(g, cm, START)
    again = score_frontiers(g, cm, START, blacklist=[f.target_xy for f in first])
    assert first and again == []


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(min_size_cells=0), "min_size_cells"),
    (dict(cost_offset_m=0.0), "cost_offset_m"),
    (dict(gain_rays=2), "gain_rays"),
])
def test_bad_frontier_options_raise(kwargs, match):
    with pytest.raises(WorkbenchError, match=match):
        FrontierOptions(**kwargs)


def test_score_frontiers_rejects_mismatched_grids():
    g = _two_rooms()
    cm = Costmap.from_grid(g)
    other = OccupancyGrid(resolution_m=0.1, origin_xy=(0, 0), shape=(10, 10), growable=False)
    with pytest.raises(WorkbenchError, match="same shape"):
        score_frontiers(g, cm, START, frontier_grid=other)


def _clearance_of(path, pts):
    return min(np.min(np.hypot(*(pts - p).T)) for p in path)


def test_navigator_plans_the_clearance_its_local_planner_needs():
    # a door leaf (a thin wall from y = 1 m northwards, tip at y = 1 m) to turn round,
    # from just west of it to just east of it
    res = 0.05
    occ = np.zeros((60, 60), bool)
    occ[20:, 30] = True
    g = _grid(~occ, occ, res=res)
    pts = g.cell_to_world(np.argwhere(occ))
    start, goal = (1.2, 1.6), (1.8, 1.6)
    tight = Navigator(NavigatorOptions(plan_with_dwa_clearance=False))
    loose = Navigator(NavigatorOptions())
    for nav in (tight, loose):
        nav.set_goal(goal)
        nav.step([*start, -np.pi / 2], [0.0, 0.0], g, None, time_s=0.0)
    d = loose.options.dwa
    need = d.robot_radius_m + d.safety_margin_m
    assert _clearance_of(tight.path, pts) < need          # the inscribed radius only
    assert _clearance_of(loose.path, pts) >= need         # what the DWA accepts


def test_navigator_falls_back_to_the_inscribed_radius_in_a_narrow_gap():
    res = 0.05
    occ = np.zeros((40, 60), bool)
    occ[:, 30] = True
    occ[18:22, 30] = False  # a 0.2 m gap... too narrow for the DWA clearance
    g = _grid(~occ, occ, res=res)
    nav = Navigator(NavigatorOptions(robot_radius_m=0.05,
                                     plan=PlanOptions(lethal_cost=254)))
    nav.set_goal((2.5, 1.0))
    cmd = nav.step([0.5, 1.0, 0.0], [0.0, 0.0], g, None, time_s=0.0)
    assert cmd.status == "active" and nav.path is not None


def test_dwa_drives_out_when_it_is_already_too_close_to_a_wall():
    from sim2d.navigation import DWAOptions, DWAPlanner

    wall = np.column_stack([np.linspace(-1, 1, 81), np.full(81, 0.11)])  # 0.11 m north
    planner = DWAPlanner(DWAOptions(controller_frequency_hz=5.0))
    path = np.array([[0.0, 0.0], [0.0, -1.0]])                          # leads south
    r = planner.evaluate([0.0, 0.0, -np.pi / 2], [0.0, 0.0], path, wall)
    assert r.valid and r.v > 0
    end = r.trajectory[-1]
    assert 0.11 - end[1] > 0.11  # moved away from the wall
