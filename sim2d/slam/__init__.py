"""SLAM for the TurtleBot3: occupancy grid, scan matching, pose graph, landmarks, map files."""

from sim2d.slam.grid import OccupancyGrid, SensorModel, rasterize_segments
from sim2d.slam.landmarks import Landmark, LandmarkMap, LandmarkObservation, normalize_text
from sim2d.slam.map_io import load_map, save_map
from sim2d.slam.pose_graph import Edge, OptimizeOptions, OptimizeResult, PoseGraph
from sim2d.slam.scan_matching import LikelihoodField, MatchOptions, MatchResult, match_scan
from sim2d.slam.se2 import compose, inverse, relative, transform_points, wrap_angle
from sim2d.slam.slam import Keyframe, LoopClosure, Slam, SlamOptions, UnclosedLoop

__all__ = [
    "OccupancyGrid",
    "SensorModel",
    "rasterize_segments",
    "Landmark",
    "LandmarkMap",
    "LandmarkObservation",
    "normalize_text",
    "load_map",
    "save_map",
    "Edge",
    "OptimizeOptions",
    "OptimizeResult",
    "PoseGraph",
    "LikelihoodField",
    "MatchOptions",
    "MatchResult",
    "match_scan",
    "compose",
    "inverse",
    "relative",
    "transform_points",
    "wrap_angle",
    "Keyframe",
    "LoopClosure",
    "Slam",
    "SlamOptions",
    "UnclosedLoop",
]
