"""The run loop: determinism, tasks, goals, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from sim2d.runner import RunOptions, parse_goal, run
from workbench.errors import WorkbenchError


def test_same_seed_gives_the_same_trajectory():
    a = run("turtlebot3-world", "wander", seconds=6.0, seed=3)
    b = run("turtlebot3-world", "wander", seconds=6.0, seed=3)
    np.testing.assert_array_equal(a.truth, b.truth)
    np.testing.assert_array_equal(a.estimate, b.estimate)
    np.testing.assert_array_equal(a.odometry, b.odometry)


def test_different_seeds_give_different_odometry():
    a = run("turtlebot3-world", "wander", seconds=6.0, seed=1, options=RunOptions(slam=False))
    b = run("turtlebot3-world", "wander", seconds=6.0, seed=2, options=RunOptions(slam=False))
    assert not np.allclose(a.odometry, b.odometry)


def test_records_one_pose_per_scan_in_the_world_frame():
    res = run("house", "wander", seconds=4.0, seed=0, options=RunOptions(slam=False))
    assert res.truth.shape == res.estimate.shape == (20, 3)
    np.testing.assert_allclose(res.stamps[:3], [0.2, 0.4, 0.6])
    np.testing.assert_allclose(res.truth[0, :2], [1.0, 5.0], atol=0.02)  # the house spawn


def test_slam_beats_odometry_on_a_short_wander():
    res = run("turtlebot3-world", "wander", seconds=30.0, seed=0)
    m = res.metrics()
    assert m["ate"]["rmse_m"] < m["ate_odometry"]["rmse_m"]
    assert 0.0 < m["map"]["iou"] <= 1.0


def test_goto_reaches_a_map_coordinate():
    res = run("turtlebot3-world", "goto", seconds=60.0, seed=0, goal="0.55,-1.5")
    assert res.status == "goal reached", res.messages
    assert res.goals[0].reached
    assert res.goals[0].final_distance_m < 0.4


def test_unreachable_goal_stops_the_robot_and_says_why():
    res = run("house", "goto", seconds=40.0, seed=0, goal="0.0,5.0")  # inside the west wall
    assert res.status.startswith("unreachable")
    assert not res.goals[0].reached and "unreachable" in res.goals[0].reason
    assert res.sim_time_s < 20.0                        # decided, not timed out
    assert np.hypot(*(res.truth[-1, :2] - res.truth[0, :2])) < 0.3  # it did not drive off


def test_explore_moves_and_reports_metrics():
    res = run("turtlebot3-world", "explore", seconds=25.0, seed=0)
    m = res.metrics()
    assert m["distance_m"] > 0.5
    assert {"ate", "rpe_1s", "map", "loop_closures", "goals_reached"} <= set(m)


def test_parse_goal_reads_coordinates_and_plate_texts():
    assert parse_goal("1.5,2") == ("xy", (1.5, 2.0))
    assert parse_goal((1, 2)) == ("xy", (1.0, 2.0))
    assert parse_goal('door with plate "Room 3"') == ("landmark", {"text": "Room 3",
                                                                   "kind": "door"})


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(task="fly"), "unknown task"),
    (dict(task="goto"), "needs a goal"),
    (dict(seconds=0.0), "seconds must be > 0"),
    (dict(task="goto", goal="Room 3"), "turn the camera on"),
    (dict(task="explore", options=RunOptions(slam=False)), "slam=True"),
    (dict(options=RunOptions(spawn=(0.0, 5.0, 0.0))), "inside or within"),
])
def test_bad_run_arguments_raise(kwargs, match):
    args = dict(world="house", task="wander", seconds=1.0)
    args.update(kwargs)
    with pytest.raises(WorkbenchError, match=match):
        run(**args)


def test_missing_world_file_is_named(tmp_path):
    with pytest.raises(WorkbenchError, match="nowhere.json"):
        run(str(tmp_path / "nowhere.json"), "wander", seconds=1.0)
