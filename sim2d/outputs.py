"""Files of a simulated run: map, trajectories, landmark map, 3D scene, metrics.

``write_outputs(result, out_dir)`` writes, atomically:

=====================  =====================================================
``map.pgm``/``.yaml``  the SLAM occupancy grid, ROS ``map_server`` format
``trajectory.csv``     ``t_s, gt_x_m, gt_y_m, gt_theta_rad, est_*, odom_*``
``trajectory.json``    the same as lists, with world and seed
``landmarks.json``     the landmark map: id, kind, text, x, y, observations
``scene.html``         a self-contained meshcat page: world, map, trajectories,
                       landmarks, robot (opens offline, no server)
``metrics.json``       :meth:`sim2d.runner.SimResult.metrics`
=====================  =====================================================
"""

from __future__ import annotations

import io
import json
import math
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from sim2d.runner import SimResult
from workbench.errors import WorkbenchError
from workbench.fileio import atomic_write_json, atomic_write_text

__all__ = ["write_outputs", "build_overlay"]


def _clean(x: Any) -> Any:
    """JSON-safe: numpy to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def build_overlay(result: SimResult) -> Any:
    """A :class:`sim2d.overlay.Overlay` of the finished run (no server)."""
    from sim2d.overlay import Overlay

    ov = Overlay(result.plan)
    if result.grid is not None:
        g = result.grid
        ov.set_map(g.probabilities(), tuple(g.origin_xy), g.resolution_m)
    if len(result.truth):
        ov.set_path(result.truth[:, :2], name="trajectory/truth", color=0x20a020)
        ov.set_path(result.estimate[:, :2], name="trajectory/estimate", color=0xff8000)
        ov.set_path(result.odometry[:, :2], name="trajectory/odometry", color=0xa0a0a0)
        ov.set_robot(result.truth[-1])
    if result.path is not None:
        ov.set_path(result.path, name="path")
    ov.set_landmarks([(d["x"], d["y"], d["kind"]) for d in result.landmark_map()])
    return ov


def write_outputs(result: SimResult, out_dir: str | PathLike[str], *,
                  html: bool = True) -> dict[str, Path]:
    """Write the run's files into ``out_dir`` (created); returns name -> path.

    Raises
    ------
    WorkbenchError
        If ``out_dir`` exists and is not a directory.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise WorkbenchError("output path exists and is not a directory; choose another --out",
                             path=out)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}
    if result.grid is not None:
        from sim2d.slam import save_map

        paths["map_pgm"], paths["map_yaml"] = save_map(result.grid, out / "map")
    cols = np.hstack([result.stamps[:, None], result.truth, result.estimate, result.odometry])
    buf = io.StringIO()
    buf.write("t_s,gt_x_m,gt_y_m,gt_theta_rad,est_x_m,est_y_m,est_theta_rad,"
              "odom_x_m,odom_y_m,odom_theta_rad\n")
    np.savetxt(buf, cols, delimiter=",", fmt="%.6f")
    paths["trajectory_csv"] = atomic_write_text(out / "trajectory.csv", buf.getvalue())
    paths["trajectory_json"] = atomic_write_json(out / "trajectory.json", _clean({
        "world": result.world, "seed": result.seed, "frame": "world (= map), metres, radians",
        "t_s": result.stamps, "truth": result.truth, "estimate": result.estimate,
        "odometry": result.odometry}))
    paths["landmarks_json"] = atomic_write_json(out / "landmarks.json",
                                                _clean({"landmarks": result.landmark_map()}))
    if html:
        ov = build_overlay(result)
        paths["scene_html"] = ov.save_html(out / "scene.html")
        ov.close()
    metrics = _clean(result.metrics())
    metrics["files"] = {k: p.name for k, p in paths.items()}
    paths["metrics_json"] = atomic_write_json(out / "metrics.json", metrics)
    json.dumps(metrics)  # validate serialisable
    return paths
