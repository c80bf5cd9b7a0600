"""The one interface every TurtleBot3 base implements: simulated or physical.

Navigation, SLAM and the notebooks talk only to a :class:`Base`, so switching
from the pymunk world to the real robot (dynamixel-sdk) is a one-line change.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

__all__ = ["Base", "Odometry", "BURGER"]


@dataclass(frozen=True)
class BurgerSpec:
    """TurtleBot3 Burger parameters (ROBOTIS e-Manual)."""

    wheel_radius_m: float = 0.033
    wheel_separation_m: float = 0.160
    max_linear_mps: float = 0.22
    max_angular_radps: float = 2.84
    footprint_radius_m: float = 0.105
    ticks_per_rev: int = 4096
    max_linear_accel_mps2: float = 2.5
    max_angular_accel_radps2: float = 3.2


BURGER = BurgerSpec()


@dataclass(frozen=True)
class Odometry:
    """Pose and velocity estimated from the wheel encoders.

    Attributes
    ----------
    x_m, y_m : float
        Position in the odometry frame, metres.
    theta_rad : float
        Heading, radians, in (-pi, pi].
    v_mps : float
        Linear velocity, m/s.
    w_radps : float
        Angular velocity, rad/s.
    stamp_s : float
        Time of the reading, seconds (simulated or monotonic clock).
    """

    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0
    v_mps: float = 0.0
    w_radps: float = 0.0
    stamp_s: float = 0.0


class Base(ABC):
    """A differential-drive base.

    Implementations clamp commands to the Burger's limits (:data:`BURGER`).
    """

    @abstractmethod
    def drive(self, v_mps: float, w_radps: float) -> None:
        """Command linear velocity ``v_mps`` (m/s) and angular velocity ``w_radps`` (rad/s)."""

    @abstractmethod
    def odometry(self) -> Odometry:
        """The latest wheel odometry."""

    @abstractmethod
    def stop(self) -> None:
        """Stop the wheels now."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources (ports, servers); the base must be stopped first."""

    def __enter__(self) -> Base:
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.stop()
        finally:
            self.close()
