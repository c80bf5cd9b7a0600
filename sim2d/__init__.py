"""TurtleBot3 world in pymunk, sensors, SLAM, navigation, meshcat overlay, hardware base."""

from sim2d.base import Base, Odometry

__all__ = ["Base", "Odometry"]
