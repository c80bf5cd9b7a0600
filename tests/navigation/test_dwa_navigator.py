import numpy as np
import pytest

from sim2d.navigation import DWAOptions, DWAPlanner, Navigator, NavigatorOptions, frontiers
from sim2d.slam.grid import OccupancyGrid, rasterize_segments
from sim2d.slam.landmarks import Landmark
from workbench.errors import WorkbenchError


def _drive(pose, v, w, dt):
    x, y, t = pose
    return np.array([x + v * np.cos(t) * dt, y + v * np.sin(t) * dt, t + w * dt])


def test_dwa_drives_to_goal_and_stops_before_an_obstacle():
    planner = DWAPlanner()
    wall = np.column_stack([np.full(41, 2.0), np.linspace(-1, 1, 41)])  # wall at x = 2
    path = np.array([[0.0, 0.0], [3.0, 0.0]])  # the path runs into the wall
    pose, vel = np.zeros(3), np.zeros(2)
    min_clear = np.inf
    for _ in range(200):
        v, w = planner.control(pose, vel, path, wall)
        assert abs(v) <= 0.22 + 1e-9 and abs(w) <= 2.84 + 1e-9
        assert abs(v - vel[0]) <= 2.5 * 0.1 + 1e-9
        pose, vel = _drive(pose, v, w, 0.1), np.array([v, w])
        min_clear = min(min_clear, np.min(np.hypot(*(wall - pose[:2]).T)))
    assert pose[0] > 1.5  # it got going towards the goal
    assert min_clear > 0.105  # ... and never touched the wall


def test_dwa_reaches_an_open_goal():
    planner = DWAPlanner(DWAOptions())
    path = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 1.0]])
    pose, vel = np.array([0.0, 0.0, np.pi / 2]), np.zeros(2)
    for _ in range(300):
        r = planner.evaluate(pose, vel, path, np.zeros((0, 2)))
        if r.goal_reached:
            break
        pose, vel = _drive(pose, r.v, r.w, 0.1), np.array([r.v, r.w])
    assert np.hypot(*(pose[:2] - [2.0, 1.0])) <= 0.05 + 1e-9


def _room():
    # 4 x 3 m room split by a wall with a 0.8 m doorway.
    segs = [[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3], [0, 3, 0, 0],
            [2, 0, 2, 1.1], [2, 1.9, 2, 3]]
    return np.array(segs, float), rasterize_segments(segs, free_seed_xy=(1, 1.5))


def _run(nav, grid, pose, seconds=60.0, dt=0.1):
    vel = np.zeros(2)
    cmd = None
    for k in range(int(seconds / dt)):
        cmd = nav.step(pose, vel, grid, None, time_s=k * dt)
        if cmd.status in ("reached", "unreachable", "failed"):
            break
        pose, vel = _drive(pose, cmd.v, cmd.w, dt), np.array([cmd.v, cmd.w])
    return pose, cmd


def test_navigator_goes_through_the_doorway_to_the_goal():
    _, grid = _room()
    nav = Navigator(NavigatorOptions(inflation_radius_m=0.5))
    nav.set_goal((3.3, 1.5))
    pose, cmd = _run(nav, grid, np.array([0.7, 1.5, 0.0]))
    assert cmd.status == "reached", cmd.reason
    assert np.hypot(*(pose[:2] - [3.3, 1.5])) <= nav.options.goal_tolerance_m


def test_unreachable_goal_stops_the_robot_with_a_reason():
    segs, _ = _room()
    closed = np.vstack([segs, [[2, 1.0, 2, 2.0]]])
    grid = rasterize_segments(closed, free_seed_xy=(1, 1.5))
    # The right room is unknown space in this map: mark it free so only the wall blocks.
    right = rasterize_segments(closed, free_seed_xy=(3, 1.5))
    grid.log_odds[right.free()] = right.log_odds[right.free()]
    nav = Navigator()
    nav.set_goal((3.3, 1.5))
    cmd = nav.step([0.7, 1.5, 0.0], [0.1, 0.0], grid, None, time_s=0.0)
    assert (cmd.status, cmd.v, cmd.w) == ("unreachable", 0.0, 0.0)
    assert cmd.reason == "no path"
    assert nav.step([0.7, 1.5, 0.0], [0, 0], grid, None, time_s=0.1).v == 0.0


def test_landmark_goal_by_plate_text():
    _, grid = _room()
    lm = Landmark(0, "door", "Room 3", None, observations=[(0, np.zeros(2))],
                  position=np.array([3.95, 2.0]), observer_xy=np.array([3.0, 2.0]))
    nav = Navigator(NavigatorOptions(inflation_radius_m=0.5))
    assert nav.set_goal_landmark([lm], text="room 3") is lm
    assert np.allclose(nav.goal, [3.45, 2.0])
    assert nav.set_goal_landmark([lm], text="Room 4") is None
    assert nav.status == "unreachable" and "Room 4" in nav.reason
    with pytest.raises(WorkbenchError, match="goal"):
        nav.set_goal((np.inf, 0))


def test_frontiers_of_half_known_grid_lie_on_the_boundary():
    g = OccupancyGrid(resolution_m=0.1, origin_xy=(0, 0), shape=(30, 40), growable=False)
    g.log_odds[:, :15] = -2.0  # known free on the left
    g.log_odds[:, 14] = -2.0
    fr = frontiers(g, min_size_cells=3)
    assert len(fr) == 1
    x, y = fr[0]
    assert x == pytest.approx(1.45) and 0.0 < y < 3.0
    rc = g.world_to_cell([x, y])
    assert g.free()[rc[0], rc[1]] and g.unknown()[rc[0], rc[1] + 1]
    with pytest.raises(WorkbenchError, match="min_size_cells"):
        frontiers(g, min_size_cells=0)
