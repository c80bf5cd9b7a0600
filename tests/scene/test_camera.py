"""Pinhole camera: projection against hand-worked cases, vanishing points, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.errors import WorkbenchError
from workbench.scene.camera import Camera

angles = st.floats(-math.pi, math.pi, allow_nan=False)
tilts = st.floats(-1.2, 1.2, allow_nan=False)
coords = st.floats(-20, 20, allow_nan=False)


def test_from_fov_90_degrees_has_focal_half_the_width():
    cam = Camera.from_fov(640, 480, 90.0)
    assert cam.fx == pytest.approx(320.0)
    assert cam.fy == pytest.approx(320.0)
    assert (cam.cx, cam.cy) == (320.0, 240.0)
    assert cam.hfov_deg == pytest.approx(90.0)


def test_point_45_degrees_right_projects_to_the_right_border():
    cam = Camera.from_fov(640, 480, 90.0, position=(0.0, 0.0, 1.0))
    uv, depth = cam.project([[2.0, -2.0, 1.0], [2.0, 2.0, 1.0], [2.0, 0.0, 3.0]])
    np.testing.assert_allclose(uv[0], [640.0, 240.0], atol=1e-9)   # -y is the camera's right
    np.testing.assert_allclose(uv[1], [0.0, 240.0], atol=1e-9)
    np.testing.assert_allclose(uv[2], [320.0, 240.0 - 320.0], atol=1e-9)  # up is -v
    np.testing.assert_allclose(depth, [2.0, 2.0, 2.0])


def test_point_behind_camera_is_nan_with_negative_depth():
    cam = Camera.from_fov(64, 48, 60.0)
    uv, depth = cam.project([[-1.0, 0.0, 1.5]])
    assert np.all(np.isnan(uv)) and depth[0] < 0


@settings(max_examples=60, deadline=None)
@given(x=coords, y=coords, z=st.floats(0.1, 3), yaw=angles, pitch=tilts, roll=angles,
       dist=st.floats(0.1, 50))
def test_point_on_the_optical_axis_projects_to_the_principal_point(x, y, z, yaw, pitch, roll,
                                                                  dist):
    cam = Camera(320, 240, 300.0, 310.0, 150.5, 122.0, position=(x, y, z), yaw=yaw,
                 pitch=pitch, roll=roll)
    p = cam.center + dist * cam.R[2]
    uv, depth = cam.project(p)
    np.testing.assert_allclose(uv[0], [cam.cx, cam.cy], atol=1e-6)
    assert depth[0] == pytest.approx(dist)


@settings(max_examples=60, deadline=None)
@given(yaw=angles, pitch=tilts, roll=angles, u=st.floats(0, 640), v=st.floats(0, 480),
       d=st.floats(0.05, 100))
def test_project_unproject_round_trip(yaw, pitch, roll, u, v, d):
    cam = Camera.from_fov(640, 480, 70.0, position=(1.0, 2.0, 1.3), yaw=yaw, pitch=pitch,
                          roll=roll)
    world = cam.unproject([[u, v]], [d])
    uv, depth = cam.project(world)
    np.testing.assert_allclose(uv[0], [u, v], atol=1e-6)
    assert depth[0] == pytest.approx(d)


@settings(max_examples=40, deadline=None)
@given(yaw=angles, pitch=tilts, roll=angles)
def test_rotation_is_orthonormal(yaw, pitch, roll):
    R = Camera.from_fov(64, 48, 60.0, yaw=yaw, pitch=pitch, roll=roll).R
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_vanishing_points_of_a_level_camera():
    cam = Camera.from_fov(640, 480, 90.0, yaw=0.0)
    vp = cam.vanishing_points()
    np.testing.assert_allclose(vp, [[0, -1, 0], [0, 0, 1], [-1, 0, 0]], atol=1e-12)
    px = cam.vanishing_pixels()
    assert np.all(np.isinf(px[0])) and np.all(np.isinf(px[2]))  # parallel to the image
    np.testing.assert_allclose(px[1], [320.0, 240.0])


def test_vertical_vanishing_point_of_a_camera_looking_up():
    p = 0.3
    cam = Camera.from_fov(640, 480, 90.0, pitch=p)
    vz = cam.vanishing_pixels([[0.0, 0.0, 1.0]])[0]
    np.testing.assert_allclose(vz, [320.0, 240.0 - 320.0 / math.tan(p)], atol=1e-9)


def test_vanishing_point_of_a_yawed_axis_is_on_the_horizon():
    yaw = math.radians(20)
    cam = Camera.from_fov(640, 480, 90.0, yaw=yaw)
    vx = cam.vanishing_pixels([[1.0, 0.0, 0.0]])[0]
    # +x is 20 degrees to the right of the view direction: u = cx + f tan(20 deg)
    np.testing.assert_allclose(vx, [320.0 + 320.0 * math.tan(yaw), 240.0], atol=1e-9)


def test_roll_rotates_the_image_about_the_principal_point():
    cam0 = Camera.from_fov(640, 480, 90.0)
    cam = Camera.from_fov(640, 480, 90.0, roll=math.pi / 2)
    p = [[2.0, -1.0, 1.5]]                       # right of the axis, level
    uv0 = cam0.project(p)[0][0] - [320, 240]
    uv = cam.project(p)[0][0] - [320, 240]
    assert uv0[0] > 0 and abs(uv0[1]) < 1e-9
    np.testing.assert_allclose(uv, [uv0[1], -uv0[0]], atol=1e-9)  # right of centre -> above


def test_presets():
    m = Camera.michigan(1.0, 2.0, 0.5)
    assert m.position == (1.0, 2.0, 0.47) and m.pitch == 0 and m.roll == 0
    assert (m.width, m.height) == (640, 480)
    t = Camera.turtlebot3(0.0, 0.0, 1.0)
    assert t.hfov_deg == pytest.approx(62.2)
    assert t.position[2] == pytest.approx(0.18) and t.yaw == 1.0


@pytest.mark.parametrize("kw, match", [
    (dict(width=0), "width"),
    (dict(height=2.5), "height"),
    (dict(fx=-1.0), "fx"),
    (dict(fy=float("nan")), "fy"),
    (dict(cx=float("inf")), "cx"),
    (dict(position=(0.0, 1.0)), "position"),
    (dict(yaw="north"), "yaw"),
])
def test_bad_intrinsics_and_pose_raise(kw, match):
    base = dict(width=64, height=48, fx=50.0, fy=50.0, cx=32.0, cy=24.0)
    with pytest.raises(WorkbenchError, match=match):
        Camera(**{**base, **kw})


def test_bad_fov_raises():
    with pytest.raises(WorkbenchError, match="hfov_deg"):
        Camera.from_fov(64, 48, 180.0)
    with pytest.raises(WorkbenchError, match="points_world"):
        Camera.from_fov(64, 48, 60.0).project(np.zeros((3, 2)))


def test_ray_directions_have_unit_camera_depth_and_hit_the_unprojected_points():
    cam = Camera.from_fov(64, 48, 70.0, position=(1.0, 2.0, 1.5), yaw=0.4, pitch=-0.2)
    px = np.array([[0.0, 0.0], [31.5, 20.0], [64.0, 48.0]])
    d = cam.ray_directions(px)
    np.testing.assert_allclose((d @ cam.R.T)[:, 2], 1.0)
    np.testing.assert_allclose(cam.center + 2.5 * d, cam.unproject(px, [2.5, 2.5, 2.5]))


def test_with_pose_keeps_the_intrinsics():
    cam = Camera.michigan(0.0, 0.0, 0.0)
    moved = cam.with_pose(position=(3.0, 1.0, 0.47), yaw=1.0)
    assert (moved.fx, moved.cx, moved.width) == (cam.fx, cam.cx, cam.width)
    assert moved.position == (3.0, 1.0, 0.47) and moved.yaw == 1.0 and moved.pitch == 0.0
    np.testing.assert_allclose(moved.P[:, :3], moved.K @ moved.R)
