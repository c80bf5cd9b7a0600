"""TurtleBot3 world in pymunk, sensors, SLAM, navigation, meshcat overlay, hardware base.

The simulator in one call::

    from sim2d import run
    result = run("house", "explore", seconds=600, seed=0)
    result.metrics()["ate"]

Subpackages and modules: :mod:`sim2d.world` (pymunk world from a floor plan),
:mod:`sim2d.robot` (the Burger and its odometry), :mod:`sim2d.lidar` (LDS-01),
:mod:`sim2d.camera` and :mod:`sim2d.landmarks_camera` (camera and landmarks),
:mod:`sim2d.runner` (the headless loop), :mod:`sim2d.sim_metrics`,
:mod:`sim2d.overlay` (meshcat), :mod:`sim2d.teleop`, :mod:`sim2d.slam`,
:mod:`sim2d.navigation`, :mod:`sim2d.hardware`.
"""

from sim2d.base import Base, Odometry
from sim2d.lidar import Lidar, LidarOptions
from sim2d.robot import OdometryNoise, SimBase
from sim2d.runner import RunOptions, SimResult, run
from sim2d.scan import LaserScan
from sim2d.world import World, WorldOptions

__all__ = [
    "Base",
    "LaserScan",
    "Odometry",
    "Lidar",
    "LidarOptions",
    "OdometryNoise",
    "SimBase",
    "RunOptions",
    "SimResult",
    "run",
    "World",
    "WorldOptions",
]
