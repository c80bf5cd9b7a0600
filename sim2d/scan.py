"""Laser scans shaped like ROS ``sensor_msgs/LaserScan``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LaserScan"]


@dataclass
class LaserScan:
    """One LIDAR sweep in the sensor frame (x forward, y left, angles counter-clockwise).

    Attributes
    ----------
    angle_min : float
        Angle of the first beam, radians.
    angle_increment : float
        Angle between beams, radians.
    range_min, range_max : float
        Valid range interval, metres (LDS-01: 0.12 to 3.5).
    ranges : (N,) float ndarray
        Ranges in metres; ``inf`` where nothing was hit within ``range_max``,
        ``nan`` for an invalid return.
    stamp_s : float
        Time of the sweep, seconds.

    Examples
    --------
    >>> s = LaserScan(0.0, np.pi / 2, 0.12, 3.5, np.array([1.0, np.inf, 2.0, 0.5]))
    >>> (s.points().round(3) + 0.0).tolist()
    [[1.0, 0.0], [-2.0, 0.0], [0.0, -0.5]]
    """

    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray
    stamp_s: float = 0.0

    @property
    def angles(self) -> np.ndarray:
        """Beam angles, radians, shape (N,)."""
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))

    def valid(self) -> np.ndarray:
        """Mask of beams with a return inside ``[range_min, range_max]``."""
        r = self.ranges
        return np.isfinite(r) & (r >= self.range_min) & (r <= self.range_max)

    def points(self) -> np.ndarray:
        """Valid returns as ``(M, 2)`` points ``(x, y)`` in the sensor frame, metres."""
        m = self.valid()
        a, r = self.angles[m], self.ranges[m]
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
