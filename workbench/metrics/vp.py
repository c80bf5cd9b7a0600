"""Vanishing-point errors: angular error of directions, horizon error, AUC.

Directions are unit 3D vectors in the camera frame (x right, y down, z
forward), rows of a ``(3, 3)`` array with the vertical first, as in
``LayoutAnnotation.vp``. A direction ``d`` and its image point ``v`` relate by
``v ~ K d`` with ``K = [[f, 0, px], [0, f, py], [0, 0, 1]]``.

Angular error
    Predicted and ground-truth directions are matched one-to-one by least total
    angle (Hungarian), sign-agnostic (``d`` and ``-d`` are the same vanishing
    point): ``angle = arccos(|d_pred . d_gt|)`` in degrees.
Horizon error
    The horizon is the vanishing line of planes orthogonal to the vertical
    direction, ``l ~ K^-T d_vertical``. The error is the largest vertical distance
    between the predicted and true horizon over the image width (at ``x = 0``
    and ``x = W``, where a difference of two lines is extreme) divided by the
    image height (Barinova et al. 2010; Lezama et al. 2014).
Cumulative AUC
    Area under the curve "fraction of images with error <= e" for e in
    [0, 0.25], divided by 0.25 (so 1 is perfect).

References
----------
O. Barinova, V. Lempitsky, E. Tretiak, P. Kohli, "Geometric Image Parsing in
Man-Made Environments", ECCV 2010. P. Denis, J. Elder, F. Estrada, ECCV 2008.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from workbench.errors import WorkbenchError

__all__ = ["VPError", "vp_angular_errors", "directions_from_points", "horizon_line",
           "horizon_error", "cumulative_auc"]


@dataclass
class VPError:
    """Angular errors of vanishing directions.

    Attributes
    ----------
    errors_deg : (M,) ndarray
        Error of each ground-truth direction (in its order), degrees; NaN when
        it has no predicted partner.
    matched_pred : (M,) int ndarray
        Predicted direction index matched to each ground-truth one (-1 if none).
    """

    errors_deg: np.ndarray
    matched_pred: np.ndarray

    @property
    def mean_deg(self) -> float:
        return float(np.nanmean(self.errors_deg)) if np.any(np.isfinite(self.errors_deg)) \
            else float("nan")


def _unit_rows(a: np.ndarray, name: str) -> np.ndarray:
    d = np.asarray(a, float)
    if d.ndim != 2 or d.shape[1] != 3 or not np.all(np.isfinite(d)):
        raise WorkbenchError(f"`{name}` must be a finite (N, 3) array of directions, got "
                             f"shape {d.shape}")
    n = np.linalg.norm(d, axis=1, keepdims=True)
    if np.any(n == 0):
        raise WorkbenchError(f"`{name}` has a zero direction")
    return d / n


def vp_angular_errors(pred: np.ndarray, gt: np.ndarray) -> VPError:
    """Sign-agnostic angular error of each ground-truth direction, Hungarian-matched.

    Parameters
    ----------
    pred : (N, 3) ndarray
        Predicted directions (any length, any sign).
    gt : (M, 3) ndarray
        Ground-truth directions.

    Returns
    -------
    VPError

    Examples
    --------
    >>> e = vp_angular_errors(np.array([[0, 0, -1.0], [1, 0, 0], [0, 1, 0]]), np.eye(3))
    >>> e.errors_deg.round(6).tolist(), e.matched_pred.tolist()
    ([0.0, 0.0, 0.0], [1, 2, 0])
    """
    P, G = _unit_rows(pred, "pred"), _unit_rows(gt, "gt")
    ang = np.degrees(np.arccos(np.clip(np.abs(G @ P.T), 0.0, 1.0)))  # (M, N)
    rows, cols = linear_sum_assignment(ang)
    err = np.full(len(G), np.nan)
    match = -np.ones(len(G), int)
    err[rows] = ang[rows, cols]
    match[rows] = cols
    return VPError(err, match)


def directions_from_points(points: np.ndarray, focal: float, pp: tuple[float, float]
                           ) -> np.ndarray:
    """Unit directions ``K^-1 [x, y, 1]`` of image points (finite vanishing points).

    Parameters
    ----------
    points : (N, 2) ndarray
        Image points ``(x, y)`` in pixels.
    focal : float
        Focal length in pixels.
    pp : (2,) sequence
        Principal point ``(x, y)`` in pixels.

    Examples
    --------
    >>> directions_from_points(np.array([[10.0, 20.0]]), 10.0, (10.0, 10.0)).round(4)
    array([[0.    , 0.7071, 0.7071]])
    """
    p = np.asarray(points, float).reshape(-1, 2)
    if focal <= 0:
        raise WorkbenchError(f"`focal` must be > 0, got {focal}")
    d = np.column_stack([(p[:, 0] - pp[0]) / focal, (p[:, 1] - pp[1]) / focal,
                         np.ones(len(p))])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def horizon_line(vertical: np.ndarray, focal: float, pp: tuple[float, float]) -> np.ndarray:
    """The horizon ``(a, b, c)`` with ``a x + b y + c = 0``: ``K^-T d_vertical``.

    Examples
    --------
    >>> horizon_line(np.array([0.0, 1.0, 0.0]), 500.0, (320.0, 240.0)).round(4).tolist()
    [0.0, 0.002, -0.48]
    """
    d = np.asarray(vertical, float).reshape(3)
    if focal <= 0:
        raise WorkbenchError(f"`focal` must be > 0, got {focal}")
    Kinv_T = np.array([[1 / focal, 0, 0], [0, 1 / focal, 0],
                       [-pp[0] / focal, -pp[1] / focal, 1.0]])
    return Kinv_T @ d


def horizon_error(pred_line: np.ndarray, gt_line: np.ndarray, width: int, height: int) -> float:
    """Largest vertical distance between two horizons across the width, over the height.

    Parameters
    ----------
    pred_line, gt_line : (3,) ndarray
        Lines ``(a, b, c)``, ``a x + b y + c = 0``; must not be vertical (``b != 0``).
    width, height : int
        Image size in pixels.

    Examples
    --------
    >>> horizon_error(np.array([0, 1.0, -100]), np.array([0.01, 1.0, -100]), 100, 200)
    0.005
    """
    if width <= 0 or height <= 0:
        raise WorkbenchError(f"width and height must be > 0, got {width}x{height}")
    xs = np.array([0.0, float(width)])
    ys = []
    for name, line in (("pred_line", pred_line), ("gt_line", gt_line)):
        a, b, c = np.asarray(line, float).reshape(3)
        if abs(b) < 1e-12 * max(abs(a), abs(c), 1e-300):
            raise WorkbenchError(f"`{name}` is vertical (b = 0): not a horizon")
        ys.append(-(a * xs + c) / b)
    return float(np.max(np.abs(ys[0] - ys[1])) / height)


def cumulative_auc(errors: np.ndarray, *, max_error: float = 0.25) -> float:
    """Normalised area under the cumulative error curve up to ``max_error``.

    Parameters
    ----------
    errors : (N,) ndarray
        One error per image (NaN counts as a failure, beyond ``max_error``).
    max_error : float

    Returns
    -------
    float
        ``(1 / max_error) * integral_0^max_error F(e) de`` with ``F`` the fraction
        of images whose error is <= e; 1 when every error is 0.

    Examples
    --------
    >>> cumulative_auc(np.array([0.0, 0.125, 1.0]))
    0.5
    """
    e = np.asarray(errors, float).ravel()
    if e.size == 0:
        raise WorkbenchError("cumulative_auc needs at least one error")
    if max_error <= 0:
        raise WorkbenchError(f"`max_error` must be > 0, got {max_error}")
    e = np.where(np.isfinite(e), e, np.inf)
    if np.any(e < 0):
        raise WorkbenchError("errors must be >= 0")
    inside = e[e < max_error]
    return float(np.sum(max_error - inside) / (e.size * max_error))
