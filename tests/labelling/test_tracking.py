"""KLT point tracker: propagation IoU against known transforms, detectors, bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import Box
from workbench.errors import WorkbenchError
from workbench.tracking import (
    DETECTORS,
    PointTracker,
    TrackerOptions,
    box_iou,
    detect_points,
    propagate_boxes,
)


def _sequence(base, b0, n, *, scale=1.0, tx=0.0, ty=0.0):
    """Frames warped by similarity ``scale**t``, ``(tx, ty) * t`` and the true boxes."""
    H, W = base.shape[:2]
    frames, truth = [], []
    for t in range(n):
        s = scale ** t
        M = np.array([[s, 0, tx * t], [0, s, ty * t]], float)
        frames.append(cv2.warpAffine(base, M, (W, H), borderMode=cv2.BORDER_REFLECT))
        cx, cy = M @ [b0.x + b0.w / 2, b0.y + b0.h / 2, 1.0]
        truth.append(Box(cx - b0.w * s / 2, cy - b0.h * s / 2, b0.w * s, b0.h * s, b0.label))
    return frames, truth


@pytest.mark.parametrize("detector", DETECTORS)
def test_every_detector_tracks_a_translating_and_zooming_scene(detector, make_textured):
    base = make_textured(240, 320, seed=0)
    b0 = Box(100, 80, 60, 90, "door")
    frames, truth = _sequence(base, b0, 8, scale=1.02, tx=3.0, ty=-1.5)
    out = propagate_boxes(frames, [b0], detector=detector)
    ious = [box_iou(out[t][0], truth[t]) for t in range(len(frames))]
    assert min(ious) > 0.9, ious
    assert all(out[t][0].extra["propagated"] for t in range(1, len(frames)))
    assert not any(out[t][0].extra.get("lost") for t in range(len(frames)))


def test_first_frame_boxes_are_copies_without_propagated_flag(make_textured):
    base = make_textured()
    b = Box(30, 30, 40, 40, "sign", extra={"note": 1})
    out = propagate_boxes([base, base], [b])
    assert out[0][0] == b and out[0][0] is not b
    assert "propagated" not in out[0][0].extra
    assert out[1][0].extra["note"] == 1 and out[1][0].extra["track_id"] == 0


def test_identical_frames_keep_the_box_exactly(make_textured):
    base = make_textured()
    b = Box(40, 30, 50, 40, "door")
    out = propagate_boxes([base] * 4, [b])
    for row in out:
        assert np.allclose(row[0].xywh, b.xywh, atol=0.05)


def test_box_on_a_blank_wall_is_lost(make_textured):
    img = make_textured()
    img[20:80, 20:80] = 128  # no corners here
    out = propagate_boxes([img, img], [Box(30, 30, 40, 40, "door")])
    assert out[1][0].extra["lost"] is True


def test_box_is_lost_when_the_scene_changes_completely(make_textured):
    a, b = make_textured(seed=1), make_textured(seed=2)
    out = propagate_boxes([a, b], [Box(40, 30, 60, 50, "door")])
    assert out[1][0].extra.get("lost") is True


def test_several_boxes_are_tracked_independently(make_textured):
    base = make_textured(240, 320, seed=3)
    b1, b2 = Box(30, 40, 50, 60, "door"), Box(200, 120, 60, 50, "sign")
    frames, t1 = _sequence(base, b1, 5, tx=2.0)
    _, t2 = _sequence(base, b2, 5, tx=2.0)
    out = propagate_boxes(frames, [b1, b2])
    assert box_iou(out[-1][0], t1[-1]) > 0.9 and box_iou(out[-1][1], t2[-1]) > 0.9
    assert [b.extra["track_id"] for b in out[-1]] == [0, 1]


@settings(max_examples=15, deadline=None)
@given(dx=st.integers(-6, 6), dy=st.integers(-6, 6))
def test_integer_shifts_are_recovered_within_half_a_pixel(dx, dy):
    rng = np.random.default_rng(5)
    base = cv2.GaussianBlur(rng.integers(0, 255, (120, 160), dtype=np.uint8), (0, 0), 1.5)
    shifted = np.roll(np.roll(base, dy, axis=0), dx, axis=1)
    t = PointTracker()
    t.initialize(base, Box(50, 40, 50, 40, "door"))
    step = t.step(shifted)
    assert not step.lost
    assert abs(step.box.x - (50 + dx)) < 0.5 and abs(step.box.y - (40 + dy)) < 0.5


def test_detect_points_lie_inside_the_box(make_textured):
    g = cv2.cvtColor(make_textured(), cv2.COLOR_RGB2GRAY)
    for d in DETECTORS:
        pts = detect_points(g, (20, 30, 60, 50), detector=d)
        assert len(pts) > 0, d
        assert (pts[:, 0] >= 19).all() and (pts[:, 0] <= 81).all(), d
        assert (pts[:, 1] >= 29).all() and (pts[:, 1] <= 81).all(), d


def test_display_names_are_accepted(make_textured):
    g = make_textured()
    assert len(detect_points(g, (20, 20, 60, 60), detector="Minimum Eigenvalue")) > 0


def test_box_iou_hand_cases():
    a = Box(0, 0, 10, 10, "a")
    assert box_iou(a, a) == 1.0
    assert box_iou(a, Box(20, 20, 5, 5, "a")) == 0.0
    assert box_iou(a, Box(0, 0, 10, 5, "a")) == pytest.approx(0.5)


def test_surf_is_refused_with_the_reason():
    with pytest.raises(WorkbenchError, match="SURF is not available"):
        propagate_boxes([np.zeros((10, 10, 3), np.uint8)], [], detector="surf")


def test_unknown_detector_is_refused():
    with pytest.raises(WorkbenchError, match="detector must be one of"):
        PointTracker(detector="kaze")


def test_empty_sequence_is_refused():
    with pytest.raises(WorkbenchError, match="at least one image"):
        propagate_boxes([], [])


def test_frames_of_different_sizes_are_refused(make_textured):
    t = PointTracker()
    t.initialize(make_textured(), Box(40, 40, 40, 40, "door"))
    with pytest.raises(WorkbenchError, match="frame size changed"):
        t.step(make_textured(100, 100))


def test_step_before_initialize_is_refused():
    with pytest.raises(WorkbenchError, match="initialize"):
        PointTracker().step(np.zeros((10, 10), np.uint8))


def test_bad_options_are_refused():
    with pytest.raises(WorkbenchError, match="min_points"):
        TrackerOptions(min_points=1)
    with pytest.raises(WorkbenchError, match="reseed_fraction"):
        TrackerOptions(reseed_fraction=0.0)


def test_non_uint8_frames_are_refused():
    with pytest.raises(WorkbenchError, match="uint8"):
        detect_points(np.zeros((10, 10), np.float32), (0, 0, 5, 5))


def test_doors_of_a_synthetic_corridor_walk_are_followed():
    from workbench.datasets import load

    ds = load("synth:corridor?n=6&seed=0&width=320&height=240&step_m=0.05"
              "&frames_per_sequence=6")
    frames = [ds.image(i) for i in range(6)]
    anns = [ds.annotation(i) for i in range(6)]
    first = [b for b in anns[0].boxes if not b.partial and b.w * b.h >= 200]
    assert first, "the walk should start with a fully visible door"
    out = propagate_boxes(frames, first, detector="fast")
    ious = []
    for t in range(1, 6):
        truth = {b.extra["instance_id"]: b for b in anns[t].boxes}
        for k, b in enumerate(first):
            if b.extra["instance_id"] in truth:
                assert not out[t][k].extra.get("lost")
                ious.append(box_iou(out[t][k], truth[b.extra["instance_id"]]))
    assert np.mean(ious) > 0.6, ious
