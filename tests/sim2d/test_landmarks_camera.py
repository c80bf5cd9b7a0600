"""Camera landmarks: bearing from the box column, range from the LIDAR, text by OCR."""

from __future__ import annotations

import shutil
from dataclasses import dataclass

import numpy as np
import pytest

from sim2d.landmarks_camera import LandmarkCamera, appearance_descriptor, read_text
from sim2d.scan import LaserScan


@dataclass
class FakeBox:
    x: float
    y: float
    w: float
    h: float
    label: str
    score: float = 5.0


class FakeDetector:
    def __init__(self, boxes):
        self.boxes = boxes

    def detect(self, image):
        return list(self.boxes)


def scan_with(range_at: dict[int, float]) -> LaserScan:
    r = np.full(360, np.inf)
    for k, v in range_at.items():
        r[k] = v
    return LaserScan(0.0, np.deg2rad(1.0), 0.12, 3.5, r)


def test_bearing_from_column_and_range_from_the_beam():
    # 90 degree camera, fx = cx = 320: column 0 is 45 degrees to the left
    fx = cx = 320.0
    u = cx - fx * np.tan(np.deg2rad(20.0))      # 20 degrees left
    box = FakeBox(u - 10, 100, 20, 40, "door")
    cam = LandmarkCamera(fx, cx, detector=FakeDetector([box]))
    # a wall facing the robot across the bearing, 2.1 m away
    scan = scan_with({k: 2.1 / np.cos(np.deg2rad(k - 20.0)) for k in range(16, 25)})
    image = np.full((480, 640, 3), 128, np.uint8)
    (obs,) = cam.observe(image, scan, stamp_s=3.0)
    assert obs.kind == "door"
    assert obs.bearing_rad == pytest.approx(np.deg2rad(20.0), abs=1e-3)
    assert obs.range_m == pytest.approx(2.1, abs=5e-3)
    assert obs.descriptor is not None and obs.stamp_s == 3.0


def test_boxes_without_a_lidar_return_or_of_unknown_class_are_dropped():
    boxes = [FakeBox(310, 100, 20, 40, "door"), FakeBox(310, 100, 20, 40, "person")]
    cam = LandmarkCamera(320.0, 320.0, detector=FakeDetector(boxes))
    assert cam.observe(np.zeros((480, 640, 3), np.uint8), scan_with({})) == []


def test_missing_detector_model_turns_landmarks_off_with_a_message(monkeypatch):
    import workbench.acf as acf
    from workbench.errors import WorkbenchError

    def missing(*a, **k):
        raise WorkbenchError("no detector model found", path="models/acf_default.npz")

    monkeypatch.setattr(acf, "load_detector", missing, raising=False)
    cam = LandmarkCamera(320.0, 320.0)
    assert not cam.enabled
    assert "landmarks off" in cam.message and "acf_default.npz" in cam.message
    assert cam.observe(np.zeros((48, 64, 3), np.uint8), scan_with({0: 1.0})) == []


def test_descriptor_tells_different_plates_apart():
    a = np.zeros((40, 80, 3), np.uint8)
    a[:, :40] = (30, 60, 140)
    b = np.zeros((40, 80, 3), np.uint8)
    b[:, 40:] = (0, 140, 60)
    da = appearance_descriptor(a, (0, 0, 80, 40))
    db = appearance_descriptor(b, (0, 0, 80, 40))
    assert float(da @ da) == pytest.approx(1.0)
    assert float(da @ db) < 0.5


@pytest.mark.skipif(shutil.which("tesseract") is None, reason="tesseract not installed")
def test_ocr_reads_a_plate():
    pytest.importorskip("pytesseract")
    import cv2

    plate = np.zeros((60, 200, 3), np.uint8)
    plate[:] = (30, 60, 140)
    cv2.putText(plate, "Room 3", (15, 42), cv2.FONT_HERSHEY_SIMPLEX, 1.2, (255, 255, 255), 2)
    assert read_text(plate, (0, 0, 200, 60)) == "Room 3"


def test_camera_frames_and_missing_model_message_in_a_run(monkeypatch):
    pytest.importorskip("workbench.scene.render")
    import workbench.acf as acf
    from sim2d.camera import CameraOptions
    from sim2d.runner import RunOptions, run
    from workbench.errors import WorkbenchError

    def missing(*a, **k):
        raise WorkbenchError("detector file not found", path="default.npz")

    monkeypatch.setattr(acf, "load_detector", missing, raising=False)
    opts = RunOptions(slam=False, camera=CameraOptions(rate_hz=2.5, width=160, height=120))
    res = run("house", "wander", seconds=2.0, seed=0, options=opts)
    assert res.camera_frames == 5
    assert res.landmark_observations == 0
    assert any("landmarks off" in m for m in res.messages)


def test_oracle_detector_locates_a_door_seen_down_the_corridor():
    pytest.importorskip("workbench.scene.render")
    from sim2d.camera import SimCamera
    from sim2d.landmarks_camera import OracleDetector
    from sim2d.lidar import Lidar, LidarOptions
    from sim2d.world import World
    from workbench.scene.worlds import house

    plan = house()
    cam = SimCamera(plan)
    lidar = Lidar(World(plan).edges, options=LidarOptions(noise_sigma_m=0.0))
    pose = (4.5, 5.5, -0.45)  # looking at the open door of Room 2, centred at (7.5, 4.0)
    image = cam.capture(pose)
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    lc = LandmarkCamera(cam.camera.fx, cam.camera.cx, detector=OracleDetector(cam))
    doors = [o for o in lc.observe(image, lidar.scan(pose)) if o.kind == "door"]
    assert doors
    o = doors[0]
    a = pose[2] + o.bearing_rad
    xy = np.array(pose[:2]) + o.range_m * np.array([np.cos(a), np.sin(a)])
    assert np.hypot(*(xy - [7.5, 4.0])) < 0.5  # within the door's half width


def test_text_reported_by_the_detector_is_used_as_the_identity():
    box = FakeBox(300, 100, 40, 16, "text")
    box.extra = {"text": "Room 3"}
    tiny = FakeBox(315, 100, 10, 4, "text")
    tiny.extra = {"text": "Room 4"}
    cam = LandmarkCamera(320.0, 320.0, detector=FakeDetector([box, tiny]))
    big, small = cam.observe(np.zeros((480, 640, 3), np.uint8), scan_with({0: 2.0, 1: 2.0}))
    assert big.kind == "plate" and big.text == "Room 3" and big.descriptor is None
    assert small.text is None and small.descriptor is not None  # 10 px: not legible
