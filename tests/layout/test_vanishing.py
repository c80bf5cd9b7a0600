import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from layout_testkit import manhattan_segments, rotation

from workbench.errors import WorkbenchError
from workbench.layout.vanishing import (
    VanishingOptions,
    directions_to_image,
    estimate_vanishing_points,
    segment_vp_sines,
)
from workbench.metrics.vp import vp_angular_errors

PP = (320.0, 240.0)


def _truth(rot):
    return rot.T  # rows: world axes in the camera frame


def test_recovers_rotated_triplet_and_focal():
    rot = rotation(30, 12)
    segs = manhattan_segments(rot, 500.0, PP)
    vp = estimate_vanishing_points(segs, (480, 640))
    assert vp.found
    assert np.nanmax(vp_angular_errors(vp.directions, _truth(rot)).errors_deg) < 0.5
    assert abs(vp.focal - 500.0) / 500.0 < 0.03


def test_robust_to_forty_percent_outliers():
    rot = rotation(-25, 8)
    segs = manhattan_segments(rot, 600.0, PP, n=10, outliers=20, rng=3)
    vp = estimate_vanishing_points(segs, (480, 640))
    assert np.nanmax(vp_angular_errors(vp.directions, _truth(rot)).errors_deg) < 1.5


def test_known_focal_is_kept():
    rot = rotation(20, 5)
    vp = estimate_vanishing_points(manhattan_segments(rot, 450.0, PP), (480, 640), focal=450.0)
    assert vp.focal == 450.0
    assert np.nanmax(vp_angular_errors(vp.directions, _truth(rot)).errors_deg) < 0.5


def test_vanishing_points_at_infinity_are_found():
    rot = rotation(0, 0)  # vertical and lateral VPs at infinity
    vp = estimate_vanishing_points(manhattan_segments(rot, 500.0, PP), (480, 640), focal=500.0)
    assert vp.found
    assert np.nanmax(vp_angular_errors(vp.directions, np.eye(3)).errors_deg) < 0.5
    assert vp.vp_image[0, 2] == 0.0 and vp.vp_image[1, 2] == 0.0


def test_order_is_vertical_lateral_depth():
    rot = rotation(35, 10)
    vp = estimate_vanishing_points(manhattan_segments(rot, 500.0, PP), (480, 640))
    assert np.argmax(np.abs(vp.directions[0])) == 1
    assert abs(vp.directions[2, 2]) >= abs(vp.directions[1, 2])
    assert vp.directions[0, 1] > 0 and vp.directions[2, 2] > 0


def test_membership_labels_segments_by_direction():
    rot = rotation(30, 12)
    segs = manhattan_segments(rot, 500.0, PP, n=8)
    vp = estimate_vanishing_points(segs, (480, 640))
    groups = [set(vp.membership[k * 8:(k + 1) * 8]) for k in range(3)]
    assert all(len(g) == 1 and -1 not in g for g in groups)
    assert len(set.union(*groups)) == 3


def test_too_few_segments_is_not_found():
    vp = estimate_vanishing_points(np.zeros((0, 4)), (480, 640))
    assert not vp.found and "no usable lines" in vp.reason


def test_bad_inputs_raise():
    with pytest.raises(WorkbenchError, match="segments must be"):
        estimate_vanishing_points(np.full((5, 4), np.nan), (480, 640))
    with pytest.raises(WorkbenchError, match="focal"):
        estimate_vanishing_points(np.ones((9, 4)), (480, 640), focal=-1.0)
    with pytest.raises(WorkbenchError, match="image_shape"):
        estimate_vanishing_points(np.ones((9, 4)), (0, 640))


def test_sine_is_zero_for_a_segment_pointing_at_the_point():
    seg = np.array([[100.0, 100.0, 200.0, 150.0]])
    assert segment_vp_sines(seg, np.array([300.0, 200.0, 1.0]))[0] == pytest.approx(0, abs=1e-12)
    assert segment_vp_sines(seg, np.array([300.0, 100.0, 1.0]))[0] > 0.3


@settings(deadline=None, derandomize=True)
@given(st.floats(-80, 80), st.floats(-80, 80), st.floats(1e-3, 1e3))
def test_sine_with_vp_at_infinity_matches_the_direction_angle(dx, dy, length):
    # a segment through the image centre and a point at infinity in direction (1, 0)
    seg = np.array([[320.0, 240.0, 320.0 + dx * length, 240.0 + dy * length]])
    if np.hypot(dx, dy) * length < 1.0:  # segments shorter than a pixel are not detected
        return
    s = segment_vp_sines(seg, np.array([1.0, 0.0, 0.0]))[0]
    assert s == pytest.approx(abs(dy) / np.hypot(dx, dy), abs=1e-9)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(st.floats(20, 40), st.floats(10, 20), st.sampled_from([-1, 1]), st.sampled_from([-1, 1]),
       st.floats(300, 900))
def test_random_cameras_are_recovered(yaw, pitch, sy, sp, focal):
    # the focal length is observable only when two vanishing points are finite
    rot = rotation(sy * yaw, sp * pitch)
    segs = manhattan_segments(rot, focal, PP, n=10, outliers=6, rng=1)
    vp = estimate_vanishing_points(segs, (480, 640))
    assert vp.found
    assert np.nanmax(vp_angular_errors(vp.directions, _truth(rot)).errors_deg) < 2.0


@settings(max_examples=15, deadline=None, derandomize=True)
@given(st.floats(-3, 3), st.floats(-3, 3))
def test_near_frontal_cameras_with_known_focal_are_recovered(yaw, pitch):
    rot = rotation(yaw, pitch)
    segs = manhattan_segments(rot, 500.0, PP, n=10, outliers=6, rng=2)
    vp = estimate_vanishing_points(segs, (480, 640), focal=500.0)
    assert np.nanmax(vp_angular_errors(vp.directions, _truth(rot)).errors_deg) < 1.0


def test_directions_to_image_maps_the_optical_axis_to_the_principal_point():
    v = directions_to_image(np.array([[0, 0, 1.0], [1.0, 0, 0]]), 400.0, np.array(PP))
    assert v[0].tolist() == [320.0, 240.0, 1.0] and v[1].tolist() == [400.0, 0.0, 0.0]


def test_focal_outside_the_plausible_range_is_not_chosen():
    # a 2.6x-side telephoto: outside the default (0.5, 2.0) x side range
    rot = rotation(30, 12)
    segs = manhattan_segments(rot, 2.6 * 640, PP)
    vp = estimate_vanishing_points(segs, (480, 640))
    assert not vp.found or vp.focal <= 2.0 * 640 * (1 + 1e-9)
    wide = estimate_vanishing_points(segs, (480, 640), options=VanishingOptions(
        focal_range=(0.3, 4.0)))
    assert abs(wide.focal - 2.6 * 640) / (2.6 * 640) < 0.1


def test_tilt_limit_keeps_the_vertical_near_the_image_vertical():
    rot = rotation(30, 50)  # the true vertical is 50 degrees from the camera's y axis
    segs = manhattan_segments(rot, 500.0, PP, outliers=10)
    free = estimate_vanishing_points(segs, (480, 640))
    assert np.degrees(np.arccos(abs(free.directions[0, 1]))) > 35
    vp = estimate_vanishing_points(segs, (480, 640), options=VanishingOptions(max_tilt_deg=30))
    if vp.found:
        assert np.degrees(np.arccos(abs(vp.directions[0, 1]))) <= 30 + 1e-6


def test_no_triplet_within_the_tilt_limit_is_not_found():
    segs = manhattan_segments(rotation(30, 50), 500.0, PP)
    vp = estimate_vanishing_points(segs, (480, 640), options=VanishingOptions(max_tilt_deg=1e-3))
    assert not vp.found and "vertical within" in vp.reason


@pytest.mark.parametrize("kw, match", [({"focal_range": (2.0, 0.5)}, "focal_range"),
                                       ({"focal_range": (0.0, 2.0)}, "focal_range"),
                                       ({"max_tilt_deg": 0.0}, "max_tilt_deg")])
def test_bad_prior_options_raise(kw, match):
    segs = manhattan_segments(rotation(30, 12), 500.0, PP)
    with pytest.raises(WorkbenchError, match=match):
        estimate_vanishing_points(segs, (480, 640), options=VanishingOptions(**kw))
