"""Metrics of a simulated run: trajectory error, map quality, loop closures, goals.

Trajectory errors follow Sturm et al., "A benchmark for the evaluation of RGB-D SLAM
systems", IROS 2012: the absolute trajectory error (ATE) after the least-squares
rigid alignment of the estimate to the ground truth (Umeyama, PAMI 1991, without
scale, here in SE(2)), and the relative pose error (RPE) over a fixed step.

Map quality compares the estimated occupancy grid with the ground-truth grid
rasterised from the floor plan (:meth:`sim2d.world.World.ground_truth_grid`):

* ``iou`` -- intersection over union of the *free* space: cells the map calls free
  (p < 0.196, gmapping's free threshold) against the true free cells. It is 1 only
  for a map that is complete and has no phantom free space, so it measures coverage
  and accuracy together. Which cells are "true free" is a rule of its own:

  - *observable* (what :meth:`sim2d.runner.SimResult.metrics` uses,
    :func:`observable_free`): the free cells a noise-free LIDAR with the robot's
    range (0.12-3.5 m) sees from some pose the robot's centre can reach -- reachable
    meaning at least the robot radius from every obstacle and connected to the spawn
    point through such poses. Cells behind closed doors, in pockets narrower than the
    robot behind furniture, or more than 3.5 m from anywhere the robot can stand do
    not count: no exploration could map them. Every cell a LIDAR can see does count,
    including corners the robot would have to drive into to see.
  - *connected* (``observable=None``): every free cell 4-connected to the spawn point
    (the rule of the first session, kept as ``iou_connected``); it also counts cells
    no sensor on the robot can ever observe.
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
    "trajectory_alignment",
    "TrajectoryError",
    "ate",
    "rpe",
    "MapMetrics",
    "map_metrics",
    "ObservableOptions",
    "observable_free",
    "observable_free_cached",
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


def trajectory_alignment(est: np.ndarray, gt: np.ndarray, *,
                         min_spread_m: float = 0.5) -> np.ndarray:
    """Pose ``(x, y, theta)`` of the estimate's frame in the true one: the SE(2) that
    :func:`ate` applies (Umeyama on the positions), so that
    ``compose(alignment, est)`` best fits ``gt``.

    A trajectory whose positions spread less than ``min_spread_m`` (RMS distance from
    their mean: a robot turning on the spot) does not fix a rotation; then the
    rotation is the circular mean of the heading differences and the translation
    fits the positions.

    Examples
    --------
    >>> gt = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])  # a spin
    >>> trajectory_alignment(gt - [0.0, 0.0, 0.1], gt).round(6).tolist()
    [0.0, 0.0, 0.1]
    """
    est, gt = _poses(est, "est"), _poses(gt, "gt")
    if est.shape != gt.shape:
        raise WorkbenchError(f"trajectory_alignment: `est` {est.shape} and `gt` {gt.shape} "
                             "must match")
    spread = float(np.sqrt(np.mean(np.sum((gt[:, :2] - gt[:, :2].mean(0)) ** 2, axis=1))))
    if len(est) >= 2 and spread >= min_spread_m:
        ang, t = align_se2(est[:, :2], gt[:, :2])
    else:
        d = wrap_angle(gt[:, 2] - est[:, 2])
        ang = float(np.arctan2(np.sin(d).mean(), np.cos(d).mean()))
        c, s_ = np.cos(ang), np.sin(ang)
        t = gt[:, :2].mean(0) - np.array([[c, -s_], [s_, c]]) @ est[:, :2].mean(0)
    return np.array([float(t[0]), float(t[1]), float(ang)])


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
    rule : str
        Which cells are true free: ``"observable"`` or ``"connected"`` (module docstring).
    iou_connected, coverage_connected : float
        IoU and coverage against every free cell connected to the start (the
        ``"connected"`` rule), whatever ``rule`` is.
    n_free_connected : int
        Free cells connected to the start; ``n_free_connected - n_free_true`` cells
        were left out as unobservable.
    """

    iou: float
    occupied_f1: float
    mean_occupied_distance_m: float
    coverage: float
    n_free_true: int
    n_free_map: int
    n_occupied_map: int
    rule: str = "connected"
    iou_connected: float = float("nan")
    coverage_connected: float = float("nan")
    n_free_connected: int = 0


@dataclass(frozen=True)
class ObservableOptions:
    """How :func:`observable_free` decides what a LIDAR on the robot can see.

    Attributes
    ----------
    robot_radius_m : float
        The robot's centre stays at least this far from every obstacle (Burger 0.105).
    range_min_m, range_max_m : float
        LIDAR range (LDS-01: 0.12-3.5 m); cells up to ``range_max_m`` along a beam
        with no return count as seen, as the SLAM's inverse sensor model clears them.
    viewpoint_step_m : float
        Spacing of the lattice of reachable viewpoints the LIDAR is cast from, metres.
    n_beams : int
        Beams per viewpoint (720 = 0.5 deg; denser than the LDS-01 so that no cell
        between two beams is missed).
    """

    robot_radius_m: float = 0.105
    range_min_m: float = 0.12
    range_max_m: float = 3.5
    viewpoint_step_m: float = 0.3
    n_beams: int = 720

    def __post_init__(self) -> None:
        if not (self.robot_radius_m >= 0 and 0 <= self.range_min_m < self.range_max_m
                and self.viewpoint_step_m > 0 and self.n_beams >= 8):
            raise WorkbenchError(
                "ObservableOptions: need robot_radius_m >= 0, 0 <= range_min_m < range_max_m, "
                f"viewpoint_step_m > 0 and n_beams >= 8, got {self}")


def _segment_distance(points: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Distance from each point ``(N, 2)`` to the nearest segment ``(M, 4)``, metres."""
    a, b = edges[None, :, :2], edges[None, :, 2:]
    d = b - a
    rel = points[:, None, :] - a
    t = np.clip((rel * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-18), 0.0, 1.0)
    return np.hypot(*(rel - t[..., None] * d).transpose(2, 0, 1)).min(axis=1)


_OBSERVABLE_CACHE: dict[tuple, np.ndarray] = {}


def observable_free_cached(truth: GroundTruthGrid, edges: np.ndarray, start_xy: Sequence[float],
                           *, options: ObservableOptions | None = None) -> np.ndarray:
    """:func:`observable_free`, remembered for the last few worlds (it costs about a
    second per world; every run's metrics of the same world and spawn reuse it)."""
    o = options or ObservableOptions()
    e = np.ascontiguousarray(edges, dtype=float)
    key = (e.tobytes(), truth.occupied.shape, tuple(map(float, truth.origin)),
           float(truth.resolution_m), tuple(map(float, start_xy)), o)
    hit = _OBSERVABLE_CACHE.get(key)
    if hit is None:
        hit = observable_free(truth, e, start_xy, options=o)
        if len(_OBSERVABLE_CACHE) >= 8:
            _OBSERVABLE_CACHE.pop(next(iter(_OBSERVABLE_CACHE)))
        _OBSERVABLE_CACHE[key] = hit
    return hit.copy()


def observable_free(truth: GroundTruthGrid, edges: np.ndarray, start_xy: Sequence[float], *,
                    options: ObservableOptions | None = None) -> np.ndarray:
    """True free cells a LIDAR on the robot can observe from the space it can reach.

    The robot's reachable space is the set of cells whose centre is more than the
    robot radius (plus half a cell diagonal, for the rasterisation) from every true
    obstacle cell, 8-connected to ``start_xy``. From a lattice of viewpoints in it
    (every ``viewpoint_step_m``, each at least the robot radius from every obstacle
    edge) ``n_beams`` noise-free beams are cast against ``edges`` up to
    ``range_max_m``; every free cell a beam passes through (or ends in, at
    ``range_max_m`` without a return) is observable.

    Parameters
    ----------
    truth : GroundTruthGrid
        True obstacles (``World.ground_truth_grid``).
    edges : (M, 4) float ndarray
        Obstacle outline segments ``(x0, y0, x1, y1)`` the LIDAR sees (``World.edges``),
        metres, world frame.
    start_xy : (float, float)
        Where the robot starts (its spawn point), metres.
    options : ObservableOptions, optional

    Returns
    -------
    (H, W) bool ndarray
        Observable free cells on ``truth``'s grid; all False if the start is not in
        reachable space.

    Examples
    --------
    A 3 x 2 m room with a 1 x 1 m box in its corner (1.5 m from the start): every
    free cell is observable, so the rule agrees with the connected free space.

    >>> from sim2d.world import World
    >>> from workbench.scene.plan import FloorPlan
    >>> w = World(FloorPlan.box_room(3.0, 2.0))
    >>> truth = w.ground_truth_grid(resolution_m=0.1)
    >>> obs = observable_free(truth, w.edges, (1.5, 1.0))
    >>> bool((obs == truth.free_from((1.5, 1.0))).all())
    True
    """
    from sim2d.lidar import cast_rays
    from sim2d.slam.grid import OccupancyGrid

    o = options or ObservableOptions()
    edges = np.asarray(edges, dtype=float).reshape(-1, 4)
    res = float(truth.resolution_m)
    occ = truth.occupied
    free = truth.free_from((float(start_xy[0]), float(start_xy[1])))
    out = np.zeros_like(occ)
    if not free.any():
        return out
    clear = ndimage.distance_transform_edt(~occ) * res
    room = clear > o.robot_radius_m + res / np.sqrt(2.0)
    labels, _ = ndimage.label(room, structure=np.ones((3, 3), dtype=bool))
    r0, c0 = truth.world_to_cell(np.asarray(start_xy, dtype=float))
    if not (0 <= r0 < occ.shape[0] and 0 <= c0 < occ.shape[1]):
        return out
    if labels[r0, c0] == 0:  # start hugging a wall: take the nearest reachable component
        rr, cc = np.nonzero(labels)
        if not len(rr):
            return out
        k = int(np.argmin((rr - r0) ** 2 + (cc - c0) ** 2))
        r0, c0 = rr[k], cc[k]
    reach = labels == labels[r0, c0]
    # lattice of viewpoints in the reachable space, plus the start itself
    step = max(1, int(round(o.viewpoint_step_m / res)))
    vr, vc = np.nonzero(reach[::step, ::step])
    centers = truth.cell_centers()
    views = np.vstack([np.asarray(start_xy, dtype=float)[None],
                       centers[vr * step, vc * step]])
    if len(edges):
        views = views[_segment_distance(views, edges) >= o.robot_radius_m]
    # beam passes on a fixed grid of the truth's extent: every ray is inserted as a
    # clearing ray (its end cell -- the obstacle -- not marked), so a cell any beam
    # crossed ends with negative log-odds
    grid = OccupancyGrid(resolution_m=res, origin_xy=tuple(truth.origin), shape=occ.shape,
                         growable=False)
    ang = np.linspace(0.0, 2 * np.pi, o.n_beams, endpoint=False)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    for v in views:
        r = cast_rays(v, ang, edges, max_range=o.range_max_m)
        seen = ~(r < o.range_min_m)
        r = np.where(np.isfinite(r), r, o.range_max_m)[seen]
        grid.insert_rays(v, v + r[:, None] * u[seen], np.zeros(len(r), dtype=bool))
    return (grid.log_odds < 0) & free


def map_metrics(probabilities: np.ndarray, origin_xy: Sequence[float], resolution_m: float,
                truth: GroundTruthGrid, *, start_xy: Sequence[float],
                frame: Sequence[float] = (0.0, 0.0, 0.0), free_threshold: float = 0.196,
                occupied_threshold: float = 0.65,
                observable: np.ndarray | None = None) -> MapMetrics:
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
    observable : (H, W) bool ndarray, optional
        The true free cells to score against (:func:`observable_free` on ``truth``);
        None scores against every free cell connected to ``start_xy``.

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
    connected = truth.free_from((float(start_xy[0]), float(start_xy[1])))
    if not connected.any():
        connected = ~truth.occupied
    if observable is None:
        true_free, rule = connected, "connected"
    else:
        observable = np.asarray(observable, dtype=bool)
        if observable.shape != truth.occupied.shape:
            raise WorkbenchError(f"map_metrics: `observable` must have the truth's shape "
                                 f"{truth.occupied.shape}, got {observable.shape}")
        true_free, rule = observable & ~truth.occupied, "observable"
    map_free = sampled < free_threshold
    map_occ = sampled > occupied_threshold
    inter = np.count_nonzero(map_free & true_free)
    union = np.count_nonzero(map_free | true_free)
    iou = inter / union if union else 0.0
    inter_c = np.count_nonzero(map_free & connected)
    union_c = np.count_nonzero(map_free | connected)
    n_conn = int(np.count_nonzero(connected))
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
        n_free_map=int(np.count_nonzero(map_free)), n_occupied_map=int(len(rows)), rule=rule,
        iou_connected=float(inter_c / union_c) if union_c else 0.0,
        coverage_connected=float(inter_c / n_conn) if n_conn else 0.0,
        n_free_connected=n_conn)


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
