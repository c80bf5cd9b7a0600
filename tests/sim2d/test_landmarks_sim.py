"""Camera landmarks in the sim: legible corridor plates, OCR clean-up, the sim-camera detector."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from sim2d.landmarks_camera import _confidence, read_text
from sim2d.sim_detector import (
    FrameSetOptions,
    camera_frames,
    default_model_path,
    object_points,
    sample_poses,
)
from workbench.errors import WorkbenchError
from workbench.scene.worlds import corridor_loop, house

needs_tesseract = pytest.mark.skipif(
    shutil.which("tesseract") is None, reason="tesseract binary not installed")

# head-on views of two corridor-end plates, 2.9-3.2 m away (inside the LDS-01's range)
HEAD_ON = {"Library": (16.9, 1.0, 0.0), "Cafe": (3.2, 1.0, np.pi)}


def _render(plan, pose, seed=0):
    from sim2d.camera import SimCamera

    cam = SimCamera(plan, rng=seed)
    image = cam.capture(pose)
    return image, cam.last.boxes


def test_corridor_end_plates_are_distinct_and_seen_head_on_from_three_metres():
    plan = corridor_loop()
    ends = [p for p in plan.plates if not p.text.startswith("Room")]
    assert len(ends) == 8 and len({p.text for p in ends}) == 8
    for text, pose in HEAD_ON.items():
        _, boxes = _render(plan, pose)
        (box,) = [b for b in boxes if b.extra.get("text") == text]
        assert box.visible_fraction == 1.0
        assert box.w >= 80 and box.h >= 30           # big enough to read


@needs_tesseract
@pytest.mark.parametrize("text", sorted(HEAD_ON))
def test_ocr_reads_a_rendered_corridor_plate_from_a_loose_box(text):
    pytest.importorskip("pytesseract")
    image, boxes = _render(corridor_loop(), HEAD_ON[text])
    (b,) = [b for b in boxes if b.extra.get("text") == text]
    # a detector's box is never exact: 8 % larger on every side, frame line and wall inside
    loose = (b.x - 0.08 * b.w, b.y - 0.08 * b.h, 1.16 * b.w, 1.16 * b.h)
    assert read_text(image, loose).casefold() == text.casefold()


@needs_tesseract
def test_ocr_invents_no_text_on_a_blank_wall():
    pytest.importorskip("pytesseract")
    wall = np.full((60, 160, 3), (200, 200, 195), np.uint8)
    wall += np.random.default_rng(0).integers(0, 6, wall.shape, dtype=np.uint8)
    assert read_text(wall, (0, 0, 160, 60)) is None


def test_calibrated_scores_are_kept_and_raw_margins_squashed():
    assert _confidence(0.42) == 0.42
    assert _confidence(None) == 1.0
    assert _confidence(5.0) == pytest.approx(1 / (1 + np.exp(-5.0)))
    assert _confidence(-3.0) < 0.05


def test_object_points_lie_in_front_of_their_walls():
    pts = object_points(house())
    plan = house()
    assert len(pts) == len(plan.doors) + len(plan.plates) + len(plan.signs)
    # the first door is on the corridor's south wall (y = 4), seen from the corridor
    assert pts[0] == pytest.approx([2.5, 4.1], abs=1e-6)


def test_sampled_poses_are_reachable_free_space_and_repeatable():
    plan = corridor_loop()
    a = sample_poses(plan, 60, rng=3)
    assert np.array_equal(a, sample_poses(plan, 60, rng=3))
    inside_block = (a[:, 0] > 2.0) & (a[:, 0] < 18.0) & (a[:, 1] > 2.0) & (a[:, 1] < 10.0)
    assert not inside_block.any()
    assert (a[:, 0] > 0.3).all() and (a[:, 0] < 19.7).all()


def test_sample_poses_rejects_a_bad_count():
    with pytest.raises(WorkbenchError, match="`n` must be >= 1"):
        sample_poses(house(), 0)


def test_training_frames_ignore_boxes_no_landmark_can_use():
    ds = camera_frames([corridor_loop()], 3, texture_seeds=(5,), rng=0,
                       options=FrameSetOptions(aimed_fraction=1.0))
    assert len(ds) == 3 and ds[0].image.shape == (480, 640, 3)
    o = FrameSetOptions()
    for ann in ds.annotations():
        for b in ann.boxes:
            small = b.w < o.min_box_px or b.h < o.min_box_px
            grazing = b.label == "door" and b.w < o.min_door_aspect * b.h
            if small or grazing or b.visible_fraction < o.min_visible_fraction:
                assert b.ignore


@pytest.mark.skipif(not default_model_path().exists(), reason="sim-camera model not built "
                    "(python -m sim2d.sim_detector)")
def test_shipped_sim_model_finds_the_head_on_plate_on_unseen_textures():
    from workbench.acf import load_detector

    det = load_detector(default_model_path())
    image, boxes = _render(corridor_loop(), HEAD_ON["Library"], seed=0)  # training: 11-13
    (gt,) = [b for b in boxes if b.extra.get("text") == "Library"]
    found = [d for d in det.detect(image) if d.label == "text"]

    def iou(a, b):
        x0, y0 = max(a.x, b.x), max(a.y, b.y)
        x1, y1 = min(a.x + a.w, b.x + b.w), min(a.y + a.h, b.y + b.h)
        i = max(0.0, x1 - x0) * max(0.0, y1 - y0)
        return i / (a.w * a.h + b.w * b.h - i)

    assert max((iou(d, gt) for d in found), default=0.0) >= 0.5


def test_detector_runs_on_every_nth_frame_only():
    from sim2d.landmarks_camera import LandmarkCamera, LandmarkCameraOptions

    class Counting:
        calls = 0

        def detect(self, image):
            Counting.calls += 1
            return []

    cam = LandmarkCamera(320.0, 320.0, detector=Counting(),
                         options=LandmarkCameraOptions(detect_every=3))
    for _ in range(7):
        cam.detect(np.zeros((48, 64, 3), np.uint8))
    assert Counting.calls == 3  # frames 1, 4, 7


def test_detect_every_must_be_positive():
    from sim2d.landmarks_camera import LandmarkCameraOptions

    with pytest.raises(WorkbenchError, match="`detect_every` must be >= 1"):
        LandmarkCameraOptions(detect_every=0)


def _slam_helpers():
    import sys
    from pathlib import Path

    here = Path(__file__).resolve().parents[1] / "slam"
    if str(here) not in sys.path:
        sys.path.insert(0, str(here))
    import slam_sim_helpers

    return slam_sim_helpers


def _loop_with_exit_plate(revisit_xy):
    from sim2d.slam import LandmarkObservation, Slam, SlamOptions
    from sim2d.slam.se2 import relative

    h = _slam_helpers()
    world, gt = h.loop_world(), h.loop_path(laps=1.15)
    odom = h.noisy_odometry(gt, rng=1)
    slam = Slam(SlamOptions(loop_search_radius_m=1e-6))  # landmark closures only
    n_lap = len(h.loop_path(laps=1.0))

    def obs(pose, xy):
        d = relative(pose, np.r_[xy, 0.0])
        return LandmarkObservation("plate", float(np.arctan2(d[1], d[0])),
                                   float(np.hypot(d[0], d[1])), text="EXIT")

    for k in range(len(gt)):
        lms = []
        if k in (0, 3, 6):
            lms = [obs(gt[k], (0.05, 1.0))]
        if k in (n_lap + 6, n_lap + 9, n_lap + 12):
            lms = [obs(gt[k], revisit_xy)]
        slam.update(odom[k], h.raycast(gt[k], world, sigma_m=0.01, rng=k), lms)
    return [c for c in slam.loop_closures if c.source == "landmark"]


def test_landmark_closure_whose_scan_match_disagrees_with_the_landmark_is_rejected():
    # the second lap's sightings put the plate 0.8 m along the wall from the first
    # lap's: within the drift gate, but the verifying scan match lands where the scans
    # fit, far from the landmark's correction -- the two witnesses disagree
    closures = _loop_with_exit_plate((0.05, 1.8))
    assert closures and not any(c.accepted for c in closures)
    assert any("landmark's correction" in c.reason for c in closures)


def test_consistent_landmark_sightings_still_close_the_loop():
    closures = _loop_with_exit_plate((0.05, 1.0))
    assert [c.accepted for c in closures] == [True]


def test_oblique_wall_object_is_located_at_its_centre_not_its_near_end():
    from sim2d.landmarks_camera import LandmarkCamera
    from sim2d.scan import LaserScan

    # a wall along y = 1 m; a 0.9 m door centred at x = 3 m, seen from the origin
    fx = cx = 320.0
    x0, x1 = 2.55, 3.45
    u0, u1 = cx - fx * 1.0 / x0, cx - fx * 1.0 / x1   # columns of the door's ends
    box = type("B", (), dict(x=u0, y=0.0, w=u1 - u0, h=200.0, label="door", score=0.9))()
    ang = np.deg2rad(np.arange(360.0))
    r = np.where((ang > 0.05) & (ang < 1.5), 1.0 / np.maximum(np.sin(ang), 1e-9), np.inf)
    scan = LaserScan(0.0, np.deg2rad(1.0), 0.12, 3.5, np.where(r <= 3.5, r, np.inf))
    (o,) = LandmarkCamera(fx, cx, detector=type("D", (), {"detect": lambda s, im: [box]})()
                          ).observe(np.zeros((480, 640, 3), np.uint8), scan)
    xy = o.range_m * np.array([np.cos(o.bearing_rad), np.sin(o.bearing_rad)])
    assert xy == pytest.approx([3.0, 1.0], abs=0.03)


def test_patrol_route_parsing_and_bad_routes():
    from sim2d.runner import parse_route

    assert parse_route("1,2; 3,4") == [(1.0, 2.0), (3.0, 4.0)]
    with pytest.raises(WorkbenchError, match="at least two waypoints"):
        parse_route("1,2")
    with pytest.raises(WorkbenchError, match="must be 'x,y'"):
        parse_route("1,2; Room 3")


def test_patrol_needs_a_route_where_the_world_has_none():
    from sim2d.runner import run

    with pytest.raises(WorkbenchError, match="needs a route"):
        run("turtlebot3-world", "patrol", seconds=1.0)


def test_patrol_drives_along_the_corridor_loop_route():
    from sim2d.runner import run

    res = run("corridor-loop", "patrol", seconds=30.0, seed=0)
    assert res.status.startswith("patrolling: waypoint")
    # heading east along the south corridor, towards the first corner (18.9, 1)
    assert res.truth[-1, 0] > 6.0 and abs(res.truth[-1, 1] - 1.0) < 0.4


def test_landmark_goal_moves_off_an_obstacle_in_front_of_the_plate():
    from types import SimpleNamespace

    from sim2d.runner import RunOptions, _Loop

    loop = _Loop(house(), RunOptions(), 0, None)
    grid = loop.slam.grid
    lm = SimpleNamespace(position=np.array([1.0, 0.0]), observer_xy=np.array([1.0, 2.0]))
    straight = loop.standoff(lm)
    assert straight == pytest.approx([1.0, 0.8])            # free map: straight in front
    # an obstacle (an open door leaf) where the straight standoff would be
    rc = grid.world_to_cell(np.array([[1.0, 0.8], [1.05, 0.8], [0.95, 0.8]]))
    grid.log_odds[rc[:, 0], rc[:, 1]] = 5.0
    moved = loop.standoff(lm)
    assert np.hypot(*(moved - [1.0, 0.8])) > 0.3
    r, c = grid.world_to_cell(moved)
    k = int(np.ceil(0.3 / grid.resolution_m))
    assert not grid.occupied()[r - k:r + k + 1, c - k:c + k + 1].any()


def test_detector_rate_is_capped_by_the_frame_stamps():
    from sim2d.landmarks_camera import LandmarkCamera, LandmarkCameraOptions

    class Counting:
        calls = 0

        def detect(self, image):
            Counting.calls += 1
            return []

    cam = LandmarkCamera(320.0, 320.0, detector=Counting(),
                         options=LandmarkCameraOptions(max_detect_hz=1.0))
    for k in range(11):                      # 5 Hz frames over 2 s
        cam.detect(np.zeros((48, 64, 3), np.uint8), stamp_s=0.2 * k)
    assert Counting.calls == 3               # at 0, 1 and 2 s
    with pytest.raises(WorkbenchError, match="`max_detect_hz` must be >= 0"):
        LandmarkCameraOptions(max_detect_hz=-1.0)


def test_run_options_pass_the_slam_options_through():
    from sim2d.camera import CameraOptions
    from sim2d.landmarks_camera import LandmarkCameraOptions
    from sim2d.runner import RunOptions, run
    from sim2d.slam import SlamOptions

    opts = RunOptions(slam_options=SlamOptions(keyframe_distance_m=0.5),
                      camera=CameraOptions(rate_hz=1.0, width=160, height=120),
                      landmarks=LandmarkCameraOptions(min_plate_width_px=20))
    res = run("house", "wander", seconds=1.0, seed=0, options=opts, detector="oracle")
    assert res.slam.options.keyframe_distance_m == 0.5
    assert res.camera_frames == 1
