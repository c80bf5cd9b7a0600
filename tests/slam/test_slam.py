import numpy as np
import pytest
from slam_sim_helpers import loop_path, loop_world, noisy_odometry, raycast

from sim2d.slam import LandmarkObservation, Slam, SlamOptions
from sim2d.slam.se2 import relative
from sim2d.trajectory_metrics import ate
from workbench.errors import WorkbenchError


def _obs(pose, xy, text, kind="plate"):
    d = relative(pose, np.r_[xy, 0.0])
    return LandmarkObservation(kind, float(np.arctan2(d[1], d[0])), float(np.hypot(d[0], d[1])),
                               text=text)


def _loop(options=None):
    world, gt = loop_world(), loop_path(laps=1.15)
    odom = noisy_odometry(gt, rng=1)
    slam = Slam(options)
    exit_xy = np.array([0.05, 1.0])  # a plate on the outer wall near the start
    n_lap = len(loop_path(laps=1.0))
    for k in range(len(gt)):
        lms = []
        if k in (0, 3, 6) or k in (n_lap + 6, n_lap + 9, n_lap + 12):
            lms = [_obs(gt[k], exit_xy, "EXIT")]
        slam.update(odom[k], raycast(gt[k], world, sigma_m=0.01, rng=k), lms)
    return gt, odom, slam


@pytest.fixture(scope="module")
def loop_run():
    return _loop()


def test_landmark_alone_closes_the_loop_when_scan_closures_are_off():
    gt, odom, slam = _loop(SlamOptions(loop_search_radius_m=1e-6))
    lm = [c for c in slam.loop_closures if c.source == "landmark"]
    assert [c.accepted for c in lm] == [True]
    assert not any(c.source == "scan" for c in slam.loop_closures)
    assert ate(gt, slam.trajectory()).rmse_m * 3 < ate(gt, odom).rmse_m


def test_slam_beats_odometry_threefold_on_a_corridor_loop(loop_run):
    gt, odom, slam = loop_run
    est = slam.trajectory()
    assert est.shape == gt.shape
    e_slam, e_odom = ate(gt, est).rmse_m, ate(gt, odom).rmse_m
    assert e_slam < 0.12
    assert e_slam * 3 < e_odom


def test_every_accepted_loop_closure_is_geometrically_correct(loop_run):
    gt, _, slam = loop_run
    accepted = [c for c in slam.loop_closures if c.accepted]
    assert accepted, "the loop was never closed"
    kf_update = [k for k in range(len(slam._anchors))
                 if k == 0 or slam._anchors[k] != slam._anchors[k - 1]]
    for c in accepted:
        true = relative(gt[kf_update[c.j]], gt[kf_update[c.i]])
        est = relative(slam.graph.nodes[c.j], slam.graph.nodes[c.i])
        assert np.hypot(*(true[:2] - est[:2])) < 0.1, c


def test_landmark_is_mapped_once_near_its_true_place(loop_run):
    gt, _, slam = loop_run
    exits = [lm for lm in slam.landmarks() if lm.text == "EXIT"]
    assert len(exits) == 1
    # Map frame = first odometry pose = first true pose here.
    assert np.hypot(*(exits[0].position - [0.05, 1.0])) < 0.15


def test_same_text_at_two_far_places_is_not_a_loop_closure():
    world, gt = loop_world(), loop_path(laps=0.6)
    odom = noisy_odometry(gt, rng=2)
    slam = Slam()
    near_start, far_away = np.array([2.0, 0.02]), np.array([7.98, 4.0])
    for k in range(len(gt)):
        lms = []
        if k in (0, 3):
            lms = [_obs(gt[k], near_start, "Room 3")]
        if k in (len(gt) - 10, len(gt) - 6, len(gt) - 2):
            lms = [_obs(gt[k], far_away, "room  3")]
        slam.update(odom[k], raycast(gt[k], world, sigma_m=0.01, rng=k), lms)
    lm_closures = [c for c in slam.loop_closures if c.source == "landmark"]
    assert lm_closures and not any(c.accepted for c in lm_closures)
    assert "gate" in lm_closures[0].reason
    rooms = [lm for lm in slam.landmarks() if lm.text.lower().split() == ["room", "3"]]
    assert len(rooms) == 2


def test_bad_update_inputs_raise():
    slam = Slam()
    scan = raycast([0.5, 0.5, 0.0], loop_world())
    with pytest.raises(WorkbenchError, match="odom"):
        slam.update([0.0, 0.0], scan)
    with pytest.raises(WorkbenchError, match="LaserScan"):
        slam.update([0.0, 0.0, 0.0], np.ones(360))
    with pytest.raises(WorkbenchError, match="keyframe_distance_m"):
        SlamOptions(keyframe_distance_m=0.0)
