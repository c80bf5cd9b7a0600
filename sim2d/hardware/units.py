"""Unit conversions and differential-drive kinematics of the TurtleBot3 Burger.

Conventions: wheel linear speeds ``(v_left, v_right)`` in m/s, positive forward; body twist
``(v, w)`` with ``v`` in m/s along x and ``w`` in rad/s counter-clockwise; raw DYNAMIXEL
velocity in units of 0.229 rpm; encoder positions in ticks, 4096 per wheel revolution.

References
----------
ROBOTIS e-Manual, XL430-W250-T "Goal Velocity (104)" and "Present Position (132)";
the OpenCR firmware's ``VELOCITY_CONSTANT_VALUE = 1263.632956882`` (raw units per m/s for
``r = 0.033`` m, with 2 pi / 60 rounded to 0.10472) in ``turtlebot3_motor_driver.cpp``.
"""

from __future__ import annotations

import math

from sim2d.base import BURGER

__all__ = [
    "RPM_PER_UNIT",
    "mps_to_raw_velocity",
    "raw_velocity_to_mps",
    "ticks_to_m",
    "tick_delta",
    "wheel_speeds",
    "body_twist",
    "to_int32",
]

#: One Goal/Present Velocity count of an XL430, in rev/min.
RPM_PER_UNIT = 0.229


def mps_to_raw_velocity(v_mps: float, *, wheel_radius_m: float = BURGER.wheel_radius_m) -> float:
    """Wheel rim speed (m/s) to XL430 velocity units (0.229 rpm), unrounded.

    Examples
    --------
    >>> round(mps_to_raw_velocity(1.0), 3)  # firmware: 1263.633 (it rounds 2 pi / 60 to 0.10472)
    1263.636
    """
    rpm = v_mps / (2.0 * math.pi * wheel_radius_m) * 60.0
    return rpm / RPM_PER_UNIT


def raw_velocity_to_mps(raw: float, *, wheel_radius_m: float = BURGER.wheel_radius_m) -> float:
    """XL430 velocity units (0.229 rpm) to wheel rim speed in m/s.

    Examples
    --------
    >>> round(raw_velocity_to_mps(265), 4)  # the XL430 default Velocity Limit
    0.2097
    """
    return raw * RPM_PER_UNIT / 60.0 * 2.0 * math.pi * wheel_radius_m


def ticks_to_m(
    ticks: float,
    *,
    wheel_radius_m: float = BURGER.wheel_radius_m,
    ticks_per_rev: int = BURGER.ticks_per_rev,
) -> float:
    """Encoder ticks to distance rolled by the wheel, metres.

    Examples
    --------
    >>> round(ticks_to_m(4096), 6)  # one revolution = 2 pi 0.033 m
    0.207345
    """
    return ticks * 2.0 * math.pi * wheel_radius_m / ticks_per_rev


def to_int32(value: int) -> int:
    """Wrap an integer into the int32 range, as a 4-byte register does."""
    return (int(value) + 2**31) % 2**32 - 2**31


def tick_delta(new: int, old: int) -> int:
    """Signed change of an int32 position register, across the wrap-around.

    Examples
    --------
    >>> tick_delta(-2**31 + 5, 2**31 - 5)  # rolled over +2**31
    10
    """
    return to_int32(new - old)


def wheel_speeds(
    v_mps: float, w_radps: float, *, wheel_separation_m: float = BURGER.wheel_separation_m
) -> tuple[float, float]:
    """Body twist to wheel speeds ``(v_left, v_right)`` in m/s.

    Examples
    --------
    >>> wheel_speeds(0.1, 1.0)
    (0.02, 0.18)
    """
    half = w_radps * wheel_separation_m / 2.0
    return (round(v_mps - half, 12), round(v_mps + half, 12))


def body_twist(
    v_left_mps: float, v_right_mps: float, *, wheel_separation_m: float = BURGER.wheel_separation_m
) -> tuple[float, float]:
    """Wheel speeds to body twist ``(v_mps, w_radps)``.

    Examples
    --------
    >>> body_twist(0.02, 0.18)
    (0.1, 1.0)
    """
    return (
        round((v_left_mps + v_right_mps) / 2.0, 12),
        round((v_right_mps - v_left_mps) / wheel_separation_m, 12),
    )
