"""Metrics of a simulated run: trajectory error, map quality, loop closures, goals.

Trajectory errors follow Sturm et al., "A benchmark for the evaluation of RGB-D SLAM
systems", IROS 2012: the absolute trajectory error (ATE) after the least-squares
rigid alignment of the estimate to the ground truth (Umeyama, PAMI 1991, without
scale, here in SE(2)), and the relative pose error (RPE) over a fixed step.

Map quality compares the estimated occupancy grid with the ground-truth grid
rasterised from the floor plan (:meth:`sim2d.world.World.ground_truth_grid`):

* ``iou`` -- intersection over union of the *free* space: cells the map calls free
  (p < 0.196, gmapping's free threshold) against the true free cells reachable from
  the spawn point. It is 1 only for a map that is complete and has no phantom free
  space, so it measures coverage and accuracy together.
* ``occupied_f1`` -- F1 of the occupied cells with a one-cell tolerance.
* ``mean_occupied_distance_m`` -- mean distance from each cell the map calls
  occupied (p > 0.65) to the nearest true obstacle cell.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from sim2d.robot import compose, inverse, wrap_angle
from sim2d.world import GroundTruthGrid
from workbench.errors import WorkbenchError

__all__ = [
    "align_se2",
    "TrajectoryError",
    "ate",
    "rpe",
    "MapMetrics",
    "map_metrics",
    "LoopClosureMetrics",
    "loop_closure_metrics",
]


def _poses(a: Any, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or len(a) < 1:
        raise WorkbenchError(f"`{name}` must be an (N, 3) array of (x, y, theta), "
                             f"got shape {a.shape}")
    return a


def align_se2(est_xy: np.ndarray, gt_xy: np.ndarray) -> tuple[float, np.ndarray]:
    """Rotation angle and translation minimising ``sum |R est + t - gt|^2`` (Umeyama).

    Parameters
    ----------
    est_xy, gt_xy : (N, 2) float ndarray
        Corresponding positions, metres.

    Returns
    -------
    angle_rad : float
    t : (2,) float ndarray, metres

    Examples
    --------
    >>> gt = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    >>> est = (gt - [0.5, 0.0]) @ np.array([[0.0, 1.0], [-1.0, 0.0]])  # rotated by +90 deg
    >>> ang, t = align_se2(est, gt)
    >>> round(float(np.rad2deg(ang)), 6), t.round(6).tolist()
    (-90.0, [0.5, 0.0])
    """
    mu_e, mu_g = est_xy.mean(0), gt_xy.mean(0)
    h = (est_xy - mu_e).T @ (gt_xy - mu_g)
    ang = float(np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1]))
    c, s = np.cos(ang), np.sin(ang)
    t = mu_g - np.array([[c, -s], [s, c]]) @ mu_e
    return ang, t


@dataclass
class TrajectoryError:
    """Error statistics of a trajectory.

    Attributes
    ----------
    rmse_m, mean_m, max_m : float
        Translation error statistics, metres.
    rot_rmse_rad : float
        Heading error RMS, radians.
    n : int
        Number of poses (ATE) or pose pairs (RPE) compared.
    """

    rmse_m: float
    mean_m: float
    max_m: float
    rot_rmse_rad: float
    n: int


def ate(est: np.ndarray, gt: np.ndarray, *, align: bool = True) -> TrajectoryError:
    """Absolute trajectory error after SE(2) alignment.

    Parameters
    ----------
    est, gt : (N, 3) float ndarray
        Estimated and true poses ``(x_m, y_m, theta_rad)`` at the same stamps.
    align : bool
        Align ``est`` to ``gt`` first (default); otherwise compare as given.

    Examples
    --------
    >>> gt = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    >>> round(ate(gt + [5.0, 0.0, 0.0], gt).rmse_m, 9)
    0.0
    >>> ate(gt + [[0, 0.1, 0], [0, -0.1, 0], [0, 0.1, 0]], gt, align=False).rmse_m
    0.1
    """
    est, gt = _poses(est, "est"), _poses(gt, "gt")
    if est.shape != gt.shape:
        raise WorkbenchError(f"ate: `est` {est.shape} and `gt` {gt.shape} must match")
    if align and len(est) >= 2:
        ang, t = align_se2(est[:, :2], gt[:, :2])
        est = compose(np.array([t[0], t[1], ang]), est)
    d = np.hypot(*(est[:, :2] - gt[:, :2]).T)
    dth = wrap_angle(est[:, 2] - gt[:, 2])
    return TrajectoryError(float(np.sqrt(np.mean(d ** 2))), float(d.mean()), float(d.max()),
                           float(np.sqrt(np.mean(np.square(dth)))), len(d))


def rpe(est: np.ndarray, gt: np.ndarray, *, delta: int = 5) -> TrajectoryError:
    """Relative pose error over pose pairs ``delta`` samples apart.

    The error of pair ``(i, i + delta)`` is ``(gt_i^-1 gt_j)^-1 (est_i^-1 est_j)``;
    reported are its translation (metres) and rotation (radians) statistics.

    Examples
    --------
    >>> gt = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    >>> est = np.array([[0.0, 0, 0], [1.1, 0, 0], [2.2, 0, 0]])
    >>> round(rpe(est, gt, delta=1).rmse_m, 6)
    0.1
    """
    est, gt = _poses(est, "est"), _poses(gt, "gt")
    if est.shape != gt.shape:
        raise WorkbenchError(f"rpe: `est` {est.shape} and `gt` {gt.shape} must match")
    if delta < 1:
        raise WorkbenchError(f"rpe: `delta` must be >= 1, got {delta}")
    if len(est) <= delta:
        return TrajectoryError(0.0, 0.0, 0.0, 0.0, 0)
    rel_e = compose(inverse(est[:-delta]), est[delta:])
    rel_g = compose(inverse(gt[:-delta]), gt[delta:])
    err = compose(inverse(rel_g), rel_e)
    d = np.hypot(err[:, 0], err[:, 1])
    return TrajectoryError(float(np.sqrt(np.mean(d ** 2))), float(d.mean()), float(d.max()),
                           float(np.sqrt(np.mean(np.square(err[:, 2])))), len(d))


@dataclass
class MapMetrics:
    """Map quality against the ground truth (see the module docstring).

    Attributes
    ----------
    iou : float
        Free-space IoU.
    occupied_f1 : float
        F1 score of the occupied cells with a one-cell tolerance: precision is the
        fraction of mapped obstacle cells within one cell of a true one, recall the
        fraction of true obstacle cells bordering the reachable free space that
        have a mapped one within one cell.
    mean_occupied_distance_m : float
        Mean distance of mapped obstacle cells to the true obstacles, metres.
    coverage : float
        Fraction of the true free cells the map calls free.
    n_free_true, n_free_map, n_occupied_map : int
        Cell counts.
    """

    iou: float
    occupied_f1: float
    mean_occupied_distance_m: float
    coverage: float
    n_free_true: int
    n_free_map: int
    n_occupied_map: int


def map_metrics(probabilities: np.ndarray, origin_xy: Sequence[float], resolution_m: float,
                truth: GroundTruthGrid, *, start_xy: Sequence[float],
                frame: Sequence[float] = (0.0, 0.0, 0.0), free_threshold: float = 0.196,
                occupied_threshold: float = 0.65) -> MapMetrics:
    """Compare an estimated occupancy grid with the true one.

    Parameters
    ----------
    probabilities : (H, W) float ndarray
        Occupancy probabilities of the estimated map, 0.5 where unknown; rows go
        north, ``(row, col)`` covers ``origin + (col, row) * resolution_m``.
    origin_xy : (float, float)
        Lower-left corner of the map's cell (0, 0) in the *map* frame, metres.
    resolution_m : float
        Map cell size, metres.
    truth : GroundTruthGrid
        True obstacles in the world frame.
    start_xy : (float, float)
        A world point in the free space the robot can reach (its spawn point); the
        true free space is what is connected to it.
    frame : (float, float, float)
        Pose of the map frame in the world frame (identity when the map is built in
        the world frame; the spawn pose when it is built in the odometry frame).

    Examples
    --------
    >>> from sim2d.world import World
    >>> from workbench.scene.plan import FloorPlan
    >>> truth = World(FloorPlan.box_room(2.0, 1.0)).ground_truth_grid(resolution_m=0.1)
    >>> p = np.where(truth.occupied, 0.9, 0.1)
    >>> m = map_metrics(p, truth.origin, 0.1, truth, start_xy=(1.0, 0.5))
    >>> round(m.occupied_f1, 3), round(m.mean_occupied_distance_m, 3)
    (1.0, 0.0)
    """
    p = np.asarray(probabilities, dtype=float)
    if p.ndim != 2:
        raise WorkbenchError(f"map_metrics: `probabilities` must be 2D, got shape {p.shape}")
    res_t = truth.resolution_m
    centers = truth.cell_centers().reshape(-1, 2)
    # true cell centres in the map frame
    pose = np.asarray(frame, dtype=float)
    inv = inverse(pose)
    c, s = np.cos(inv[2]), np.sin(inv[2])
    local = centers @ np.array([[c, s], [-s, c]]) + inv[:2]
    col = np.floor((local[:, 0] - origin_xy[0]) / resolution_m).astype(int)
    row = np.floor((local[:, 1] - origin_xy[1]) / resolution_m).astype(int)
    inside = (row >= 0) & (row < p.shape[0]) & (col >= 0) & (col < p.shape[1])
    sampled = np.full(len(centers), 0.5)
    sampled[inside] = p[row[inside], col[inside]]
    sampled = sampled.reshape(truth.occupied.shape)
    true_free = truth.free_from((float(start_xy[0]), float(start_xy[1])))
    if not true_free.any():
        true_free = ~truth.occupied
    map_free = sampled < free_threshold
    map_occ = sampled > occupied_threshold
    inter = np.count_nonzero(map_free & true_free)
    union = np.count_nonzero(map_free | true_free)
    iou = inter / union if union else 0.0
    one = ndimage.generate_binary_structure(2, 2)
    occ_t = truth.occupied
    # only obstacles bordering the reachable free space can ever be seen
    visible_t = occ_t & ndimage.binary_dilation(true_free, one)
    hit_t = visible_t & ndimage.binary_dilation(map_occ, one)
    hit_m = map_occ & ndimage.binary_dilation(occ_t, one)
    n_vis, n_map = np.count_nonzero(visible_t), np.count_nonzero(map_occ)
    precision = np.count_nonzero(hit_m) / n_map if n_map else 0.0
    recall = np.count_nonzero(hit_t) / n_vis if n_vis else 0.0
    occ_f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    # distance of each mapped obstacle cell (its own centre) to the true obstacles
    dist = ndimage.distance_transform_edt(~occ_t) * res_t
    rows, cols = np.nonzero(p > occupied_threshold)
    if len(rows):
        mc = np.stack([origin_xy[0] + (cols + 0.5) * resolution_m,
                       origin_xy[1] + (rows + 0.5) * resolution_m], axis=1)
        cw, sw = np.cos(pose[2]), np.sin(pose[2])
        world = mc @ np.array([[cw, sw], [-sw, cw]]) + pose[:2]
        rc = truth.world_to_cell(world)
        r = np.clip(rc[:, 0], 0, occ_t.shape[0] - 1)
        cc = np.clip(rc[:, 1], 0, occ_t.shape[1] - 1)
        mean_d = float(dist[r, cc].mean())
    else:
        mean_d = float("nan")
    n_true = int(np.count_nonzero(true_free))
    return MapMetrics(
        iou=float(iou), occupied_f1=float(occ_f1), mean_occupied_distance_m=mean_d,
        coverage=float(inter / n_true) if n_true else 0.0, n_free_true=n_true,
        n_free_map=int(np.count_nonzero(map_free)), n_occupied_map=int(len(rows)))


@dataclass
class LoopClosureMetrics:
    """Loop closures judged against the ground truth.

    A closure claims the relative pose between two keyframes; it is *correct* when
    that claim is within ``tol_m`` and ``tol_rad`` of the true relative pose.

    Attributes
    ----------
    accepted, rejected : int
        Closures the back end accepted / rejected.
    accepted_correct : int
        Accepted closures that are correct.
    precision : float
        ``accepted_correct / accepted`` (1.0 when nothing was accepted).
    by_source : dict
        The same counts per source (``"scan"``, ``"landmark"``).
    """

    accepted: int = 0
    rejected: int = 0
    accepted_correct: int = 0
    precision: float = 1.0
    by_source: dict[str, dict[str, float]] = field(default_factory=dict)


def loop_closure_metrics(closures: Sequence[Any], keyframe_truth: np.ndarray, *,
                         tol_m: float = 0.3, tol_rad: float = 0.15) -> LoopClosureMetrics:
    """Count and check loop closures.

    Parameters
    ----------
    closures : sequence
        Objects (or dicts) with ``i``, ``j`` (keyframe indices), ``relative``
        (the claimed pose of keyframe ``j`` in the frame of ``i``, ``(3,)``),
        ``accepted`` (bool) and ``source`` (str). Items without ``relative`` or
        indices are counted but not judged correct.
    keyframe_truth : (K, 3) float ndarray
        True poses of the keyframes.

    Examples
    --------
    >>> kf = np.array([[0.0, 0, 0], [1, 0, 0], [0.1, 0, 0]])
    >>> good = dict(i=0, j=2, relative=[0.1, 0.0, 0.0], accepted=True, source="scan")
    >>> bad = dict(i=0, j=1, relative=[0.0, 0.0, 0.0], accepted=True, source="landmark")
    >>> m = loop_closure_metrics([good, bad], kf)
    >>> m.accepted, m.accepted_correct, m.precision
    (2, 1, 0.5)
    """
    kf = np.asarray(keyframe_truth, dtype=float).reshape(-1, 3)

    def get(c: Any, name: str, default: Any = None) -> Any:
        return c.get(name, default) if isinstance(c, dict) else getattr(c, name, default)

    out = LoopClosureMetrics()
    src: dict[str, dict[str, float]] = {}
    for c in closures:
        s = str(get(c, "source", "scan"))
        d = src.setdefault(s, {"accepted": 0, "rejected": 0, "accepted_correct": 0})
        if not bool(get(c, "accepted", False)):
            out.rejected += 1
            d["rejected"] += 1
            continue
        out.accepted += 1
        d["accepted"] += 1
        i, j, rel = get(c, "i"), get(c, "j"), get(c, "relative")
        if i is None or j is None or rel is None or not (0 <= i < len(kf) and 0 <= j < len(kf)):
            continue
        true_rel = compose(inverse(kf[int(i)]), kf[int(j)])
        err = compose(inverse(true_rel), np.asarray(rel, dtype=float))
        if np.hypot(err[0], err[1]) <= tol_m and abs(err[2]) <= tol_rad:
            out.accepted_correct += 1
            d["accepted_correct"] += 1
    out.precision = out.accepted_correct / out.accepted if out.accepted else 1.0
    for d in src.values():
        d["precision"] = d["accepted_correct"] / d["accepted"] if d["accepted"] else 1.0
    out.by_source = src
    return out
