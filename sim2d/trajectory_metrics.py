"""Trajectory and map accuracy: ATE, RPE, map IoU, mean occupied-cell distance.

References
----------
.. [1] J. Sturm, N. Engelhard, F. Endres, W. Burgard, D. Cremers, "A benchmark for the
   evaluation of RGB-D SLAM systems", IROS 2012 (ATE and RPE).
.. [2] S. Umeyama, "Least-squares estimation of transformation parameters between two
   point patterns", PAMI 13(4), 1991.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from sim2d.slam.grid import OccupancyGrid
from sim2d.slam.se2 import compose, inverse, wrap_angle
from workbench.errors import WorkbenchError

__all__ = [
    "ATEResult",
    "RPEResult",
    "align_se2",
    "ate",
    "rpe",
    "map_iou",
    "mean_occupied_distance",
]


@dataclass
class ATEResult:
    """Absolute trajectory error.

    Attributes
    ----------
    rmse_m, mean_m, median_m, max_m : float
        Statistics of the position errors, metres.
    rotation_rmse_rad : float
        RMS heading error, radians.
    errors_m : (N,) ndarray
        Position error per pose, metres.
    alignment : (3,) ndarray
        The SE(2) transform ``(x, y, theta)`` applied to the estimate.
    """

    rmse_m: float
    mean_m: float
    median_m: float
    max_m: float
    rotation_rmse_rad: float
    errors_m: np.ndarray
    alignment: np.ndarray


@dataclass
class RPEResult:
    """Relative pose error over a fixed step.

    Attributes
    ----------
    translation_rmse_m, rotation_rmse_rad : float
    translation_mean_m, rotation_mean_rad : float
    delta : int
        Step between the compared poses (in samples).
    n_pairs : int
    """

    translation_rmse_m: float
    rotation_rmse_rad: float
    translation_mean_m: float
    rotation_mean_rad: float
    delta: int
    n_pairs: int


def _check_traj(name: str, a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise WorkbenchError(f"`{name}` must be a finite (N, 3) trajectory, got shape {a.shape}")
    return a


def align_se2(gt: np.ndarray, est: np.ndarray) -> np.ndarray:
    """Least-squares rigid transform (no scale) taking ``est`` positions onto ``gt``.

    Umeyama (1991) in 2D: returns ``(x, y, theta)`` such that ``compose(T, est)``
    best matches ``gt`` in position.

    Examples
    --------
    >>> gt = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]])
    >>> est = compose([2.0, 3.0, 0.5], gt)
    >>> np.allclose(compose(align_se2(gt, est), est), gt)
    True
    """
    p, q = est[:, :2], gt[:, :2]
    mp, mq = p.mean(axis=0), q.mean(axis=0)
    pc, qc = p - mp, q - mq
    th = np.arctan2(np.sum(pc[:, 0] * qc[:, 1] - pc[:, 1] * qc[:, 0]),
                    np.sum(pc[:, 0] * qc[:, 0] + pc[:, 1] * qc[:, 1]))
    c, s = np.cos(th), np.sin(th)
    t = mq - np.array([c * mp[0] - s * mp[1], s * mp[0] + c * mp[1]])
    return np.array([t[0], t[1], th])


def ate(gt: np.ndarray, est: np.ndarray, align: bool = True) -> ATEResult:
    """Absolute trajectory error of ``est`` against ``gt`` (both ``(N, 3)``, same stamps).

    Parameters
    ----------
    gt, est : (N, 3) array_like
        Poses ``(x, y, theta)``, metres and radians, sample ``k`` of both at the
        same time.
    align : bool
        First move ``est`` by the best rigid transform (Umeyama); SLAM's map
        frame is arbitrary, so this is the usual setting.

    Examples
    --------
    >>> gt = np.column_stack([np.linspace(0, 3, 20), np.sin(np.linspace(0, 3, 20)),
    ...                       np.zeros(20)])
    >>> round(ate(gt, compose([1.0, -2.0, 0.7], gt)).rmse_m, 9)
    0.0
    """
    gt, est = _check_traj("gt", gt), _check_traj("est", est)
    if gt.shape != est.shape or len(gt) == 0:
        raise WorkbenchError(f"`gt` {gt.shape} and `est` {est.shape} must have the same "
                             "non-zero length; resample them to common stamps")
    T = align_se2(gt, est) if align else np.zeros(3)
    e = compose(T, est)
    err = np.hypot(*(e[:, :2] - gt[:, :2]).T)
    rot = wrap_angle(e[:, 2] - gt[:, 2])
    return ATEResult(
        rmse_m=float(np.sqrt(np.mean(err**2))),
        mean_m=float(err.mean()),
        median_m=float(np.median(err)),
        max_m=float(err.max()),
        rotation_rmse_rad=float(np.sqrt(np.mean(rot**2))),
        errors_m=err,
        alignment=T,
    )


def rpe(gt: np.ndarray, est: np.ndarray, delta: int = 1) -> RPEResult:
    """Relative pose error between poses ``delta`` samples apart.

    ``E_k = (gt_k^-1 gt_{k+d})^-1 (est_k^-1 est_{k+d})``; reports the RMS and mean of
    its translation (metres) and rotation (radians). Independent of the frames.

    Examples
    --------
    >>> gt = np.column_stack([np.arange(5.0), np.zeros(5), np.zeros(5)])
    >>> est = gt * [1.1, 1, 1]
    >>> round(rpe(gt, est, 1).translation_rmse_m, 6)
    0.1
    """
    gt, est = _check_traj("gt", gt), _check_traj("est", est)
    if gt.shape != est.shape:
        raise WorkbenchError(f"`gt` {gt.shape} and `est` {est.shape} must have the same length")
    if not (isinstance(delta, (int, np.integer)) and 1 <= delta < len(gt)):
        raise WorkbenchError(f"`delta` must be an int in [1, {len(gt) - 1}], got {delta}")
    dg = compose(inverse(gt[:-delta]), gt[delta:])
    de = compose(inverse(est[:-delta]), est[delta:])
    E = compose(inverse(dg), de)
    tr = np.hypot(E[:, 0], E[:, 1])
    rot = np.abs(wrap_angle(E[:, 2]))
    return RPEResult(float(np.sqrt(np.mean(tr**2))), float(np.sqrt(np.mean(rot**2))),
                     float(tr.mean()), float(rot.mean()), int(delta), len(E))


def _sample(est: OccupancyGrid, gt: OccupancyGrid):
    """``est``'s free / occupied masks sampled at the centres of ``gt``'s cells."""
    rows, cols = gt.shape
    rc = np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), axis=-1)
    erc = est.world_to_cell(gt.cell_to_world(rc))
    inside = est.contains(erc)
    free = np.zeros(gt.shape, dtype=bool)
    occ = np.zeros(gt.shape, dtype=bool)
    ef, eo = est.free(), est.occupied()
    free[inside] = ef[erc[inside][:, 0], erc[inside][:, 1]]
    occ[inside] = eo[erc[inside][:, 0], erc[inside][:, 1]]
    return free, occ


def map_iou(est_grid: OccupancyGrid, gt_occupancy: OccupancyGrid, *, kind: str = "free") -> float:
    """Intersection over union of a map class against the ground truth.

    Parameters
    ----------
    est_grid : OccupancyGrid
        The SLAM map (in the ground-truth frame, e.g. after aligning the start pose).
    gt_occupancy : OccupancyGrid
        The true grid, e.g. from :func:`sim2d.slam.grid.rasterize_segments` with a
        free seed; the IoU is computed on its cells.
    kind : {"free", "occupied", "known"}
        Which set: free space (default; robust to the one-cell ambiguity of thin
        walls), occupied cells, or all observed cells.

    Examples
    --------
    >>> from sim2d.slam.grid import rasterize_segments
    >>> gt = rasterize_segments([[0, 0, 2, 0], [2, 0, 2, 2], [2, 2, 0, 2], [0, 2, 0, 0]],
    ...                         free_seed_xy=(1, 1))
    >>> map_iou(gt, gt), map_iou(gt, gt, kind="occupied")
    (1.0, 1.0)
    """
    if kind not in ("free", "occupied", "known"):
        raise WorkbenchError(f"`kind` must be 'free', 'occupied' or 'known', got {kind!r}")
    ef, eo = _sample(est_grid, gt_occupancy)
    gf, go = gt_occupancy.free(), gt_occupancy.occupied()
    a, b = {"free": (ef, gf), "occupied": (eo, go), "known": (ef | eo, gf | go)}[kind]
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 1.0


def mean_occupied_distance(
    est_grid: OccupancyGrid, gt_occupancy: OccupancyGrid, *, symmetric: bool = False
) -> float:
    """Mean distance (metres) from each occupied cell of the map to the nearest true one.

    With ``symmetric=True``, the average of that and the reverse direction (so
    missing walls count too). ``inf`` if either map has no occupied cell.
    """
    e = est_grid.cell_to_world(np.argwhere(est_grid.occupied()))
    g = gt_occupancy.cell_to_world(np.argwhere(gt_occupancy.occupied()))
    if len(e) == 0 or len(g) == 0:
        return float("inf")
    d = float(cKDTree(g).query(e)[0].mean())
    if symmetric:
        d = 0.5 * (d + float(cKDTree(e).query(g)[0].mean()))
    return d
