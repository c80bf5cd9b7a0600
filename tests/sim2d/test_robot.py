"""The simulated Burger: kinematics, walls, limits, encoders, odometry."""

from __future__ import annotations

import numpy as np
import pytest

from sim2d.base import BURGER
from sim2d.robot import OdometryNoise, SimBase, compose, inverse, wrap_angle
from sim2d.world import World
from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan

EXACT = OdometryNoise(0.0, 0.0)


def room(w=6.0, d=4.0):
    return World(FloorPlan.box_room(w, d))


def test_straight_drive_covers_v_times_t():
    base = SimBase(room(), (1.0, 2.0, 0.0), noise=EXACT)
    base.drive(0.2, 0.0)
    base.advance(5.0)
    x, y, th = base.true_pose()
    # 0.2 m/s for 5 s minus the acceleration ramp (2.5 m/s^2: 0.08 s, 8 mm lost)
    assert x - 1.0 == pytest.approx(1.0 - 0.008, abs=0.01)
    assert abs(y - 2.0) < 1e-3 and abs(th) < 1e-3


def test_turning_in_place_keeps_position():
    base = SimBase(room(), (3.0, 2.0, 0.0), noise=EXACT)
    base.drive(0.0, 1.0)
    base.advance(np.pi / 2)
    x, y, th = base.true_pose()
    assert np.hypot(x - 3.0, y - 2.0) < 0.005
    assert th == pytest.approx(np.pi / 2 - 0.5 * 1.0 ** 2 / 3.2, abs=0.02)


def test_walls_stop_the_robot():
    base = SimBase(room(), (1.0, 2.0, 0.0), noise=EXACT)
    base.drive(0.22, 0.0)
    base.advance(30.0)
    x, _, _ = base.true_pose()
    # the inner face of the east wall is at 5.95; the footprint radius is 0.105
    assert x == pytest.approx(5.95 - 0.105, abs=0.01)


def test_odometry_keeps_counting_against_a_wall():
    base = SimBase(room(), (5.5, 2.0, 0.0), noise=EXACT)
    base.drive(0.2, 0.0)
    base.advance(5.0)
    assert base.odometry().x_m > 0.9  # the wheels spin, the robot does not move
    assert base.true_pose()[0] < 5.85


def test_commands_are_clamped_to_the_burger_limits():
    base = SimBase(room(20, 4), (1.0, 2.0, 0.0), noise=EXACT)
    base.drive(5.0, 0.0)
    base.advance(2.0)
    assert base.true_velocity()[0] == pytest.approx(BURGER.max_linear_mps, rel=0.02)


def test_encoder_ticks_match_the_wheel_travel():
    base = SimBase(room(), (1.0, 2.0, 0.0), noise=EXACT)
    base.drive(0.2, 0.0)
    base.advance(5.0)
    travel = base.odometry().x_m
    expected = travel / (2 * np.pi * BURGER.wheel_radius_m) * BURGER.ticks_per_rev
    assert base.ticks[0] == pytest.approx(expected, abs=2)
    assert base.ticks[0] == base.ticks[1]


def test_exact_odometry_tracks_the_truth():
    base = SimBase(room(), (2.0, 2.0, 0.3), noise=EXACT)
    base.drive(0.15, 0.4)
    base.advance(10.0)
    o = base.odometry()
    odo_world = base.odometry_to_world((o.x_m, o.y_m, o.theta_rad))
    np.testing.assert_allclose(odo_world[:2], base.true_pose()[:2], atol=0.01)


def test_noisy_odometry_drifts_and_is_reproducible():
    def final(seed):
        base = SimBase(room(), (2.0, 2.0, 0.0), rng=seed)
        base.drive(0.15, 0.4)
        base.advance(10.0)
        o = base.odometry()
        return np.array([o.x_m, o.y_m, o.theta_rad])

    a, b, c = final(1), final(1), final(2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_spawn_inside_a_wall_is_an_error():
    with pytest.raises(WorkbenchError, match="inside or within"):
        SimBase(room(), (0.05, 2.0, 0.0))


def test_spawn_outside_the_plan_is_an_error():
    with pytest.raises(WorkbenchError, match="outside the rooms"):
        SimBase(room(), (10.0, 2.0, 0.0))


def test_non_finite_command_is_an_error():
    base = SimBase(room(), (2.0, 2.0, 0.0))
    with pytest.raises(WorkbenchError, match="finite"):
        base.drive(float("nan"), 0.0)


def test_context_manager_stops_the_robot():
    with SimBase(room(), (2.0, 2.0, 0.0)) as base:
        base.drive(0.2, 0.0)
    assert base._cmd == (0.0, 0.0)


def test_se2_inverse_composes_to_identity():
    a = np.array([1.0, -2.0, 2.5])
    np.testing.assert_allclose(compose(a, inverse(a)), 0.0, atol=1e-12)
    assert wrap_angle(3 * np.pi) == pytest.approx(np.pi)


def test_teleop_keys_follow_the_turtlebot3_teleop_key_map():
    from sim2d.teleop import TeleopWidget

    base = SimBase(room(), (2.0, 2.0, 0.0), noise=EXACT)
    tw = TeleopWidget(base)
    for k in ["w"] * 30 + ["a", "a", "ArrowLeft"]:
        tw._on_msg(tw, {"type": "key", "key": k}, [])
    assert tw.v == pytest.approx(BURGER.max_linear_mps)  # clamped at 0.22
    assert tw.w == pytest.approx(0.3)
    assert base._cmd == (tw.v, tw.w)
    tw._on_msg(tw, {"type": "key", "key": " "}, [])
    assert (tw.v, tw.w) == (0.0, 0.0) and base._cmd == (0.0, 0.0)
