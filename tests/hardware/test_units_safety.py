"""Unit conversions, kinematics, limits and the watchdog, against hand-worked values."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim2d.hardware.control_tables import OPENCR_TURTLEBOT3, XL430_W250_T
from sim2d.hardware.safety import Limits, Watchdog, clamp_twist, ramp_twist
from sim2d.hardware.units import (
    body_twist,
    mps_to_raw_velocity,
    raw_velocity_to_mps,
    tick_delta,
    ticks_to_m,
    to_int32,
    wheel_speeds,
)
from workbench.errors import WorkbenchError


def test_burger_top_speed_in_xl430_units():
    # 0.22 m/s / (2 pi 0.033 m) = 1.0610 rev/s = 63.66 rpm = 278.0 units of 0.229 rpm
    assert mps_to_raw_velocity(0.22) == pytest.approx(278.0, abs=0.05)


def test_one_unit_of_velocity_in_mps():
    # 0.229 rpm * 2 pi / 60 * 0.033 m = 7.9137e-4 m/s
    assert raw_velocity_to_mps(1) == pytest.approx(7.9137e-4, rel=1e-4)


@given(st.floats(-1.0, 1.0))
def test_velocity_conversion_round_trip(v):
    assert raw_velocity_to_mps(mps_to_raw_velocity(v)) == pytest.approx(v, abs=1e-12)


def test_ticks_to_metres_hand_worked():
    assert ticks_to_m(4096) == pytest.approx(2 * math.pi * 0.033)
    assert ticks_to_m(1024) == pytest.approx(0.0518363, rel=1e-6)  # a quarter turn
    assert ticks_to_m(-2048) == pytest.approx(-0.1036726, rel=1e-6)


def test_tick_delta_across_the_int32_wrap():
    assert tick_delta(-(2**31) + 99, 2**31 - 1) == 100
    assert tick_delta(2**31 - 1, -(2**31) + 99) == -100
    assert tick_delta(500, 200) == 300
    assert to_int32(2**31) == -(2**31)


@given(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**30), 2**30))
def test_tick_delta_recovers_any_step_below_half_range(start, step):
    assert tick_delta(to_int32(start + step), start) == step


def test_turn_in_place_wheel_speeds():
    # w = 1 rad/s, separation 0.16 m: wheels at -/+ 0.08 m/s
    assert wheel_speeds(0.0, 1.0) == (-0.08, 0.08)


@given(st.floats(-0.3, 0.3), st.floats(-3.0, 3.0))
def test_kinematics_round_trip(v, w):
    vl, vr = wheel_speeds(v, w)
    v2, w2 = body_twist(vl, vr)
    assert v2 == pytest.approx(v, abs=1e-9) and w2 == pytest.approx(w, abs=1e-9)


def test_clamp_to_burger_velocity_limits():
    assert clamp_twist(0.5, 5.0) == (0.22, 2.84)
    assert clamp_twist(-0.5, -5.0) == (-0.22, -2.84)
    assert clamp_twist(0.1, -1.0) == (0.1, -1.0)
    assert clamp_twist(float("nan"), 1.0) == (0.0, 1.0)


def test_ramp_respects_acceleration_limits():
    # 2.5 m/s^2 and 3.2 rad/s^2 over 0.1 s: +0.25 capped by the target 0.22; +0.32 rad/s
    assert ramp_twist((0.22, 2.84), (0.0, 0.0), 0.1) == (0.22, 0.32)
    assert ramp_twist((0.0, 0.0), (0.22, 0.0), 0.02) == (0.17, 0.0)
    assert ramp_twist((0.22, 0.0), (0.0, 0.0), 0.0) == (0.0, 0.0)


@given(st.floats(-1, 1), st.floats(-5, 5), st.floats(-0.22, 0.22), st.floats(-2.84, 2.84),
       st.floats(0, 0.2))
def test_ramp_never_exceeds_either_limit(tv, tw, cv, cw, dt):
    lim = Limits()
    v, w = ramp_twist((tv, tw), (cv, cw), dt, lim)
    assert abs(v) <= lim.max_linear_mps + 1e-9 and abs(w) <= lim.max_angular_radps + 1e-9
    assert abs(v - cv) <= lim.max_linear_accel_mps2 * dt + 1e-9
    assert abs(w - cw) <= lim.max_angular_accel_radps2 * dt + 1e-9


def test_limits_reject_non_positive_values():
    with pytest.raises(ValueError, match="max_linear_mps"):
        Limits(max_linear_mps=0.0)


def test_watchdog_expires_after_timeout():
    t = [10.0]
    wd = Watchdog(0.5, clock=lambda: t[0])
    assert wd.expired  # never kicked: stopped
    wd.kick()
    t[0] = 10.49
    assert not wd.expired
    t[0] = 10.51
    assert wd.expired


def test_watchdog_rejects_bad_timeout():
    with pytest.raises(ValueError, match="timeout_s"):
        Watchdog(0.0)


def test_control_tables_hold_the_documented_addresses():
    xl = XL430_W250_T
    assert (xl["model_number"].address, xl["model_number"].default) == (0, 1060)
    assert xl["operating_mode"].address == 11 and xl["torque_enable"].address == 64
    assert (xl["goal_velocity"].address, xl["goal_velocity"].size) == (104, 4)
    assert xl["present_velocity"].address == 128 and xl["present_position"].address == 132
    cr = OPENCR_TURTLEBOT3
    assert cr["model_number"].default == 0x5000
    assert cr["motor_torque_enable"].address == 149
    assert cr["cmd_velocity_linear_x"].address == 150
    assert cr["cmd_velocity_angular_z"].address == 170
    assert cr["present_position_left"].address == 136


def test_unknown_control_item_suggests_the_name():
    with pytest.raises(WorkbenchError, match="did you mean 'goal_velocity'"):
        XL430_W250_T["goal_velocty"]
