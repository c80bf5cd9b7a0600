"""TurtleBot3 world in pymunk, sensors, SLAM, navigation, meshcat overlay, hardware base."""

from sim2d.base import Base, Odometry
from sim2d.scan import LaserScan

__all__ = ["Base", "LaserScan", "Odometry"]
