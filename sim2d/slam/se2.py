"""SE(2) pose algebra: poses as ``(x, y, theta)`` arrays, metres and radians.

A pose ``p = (x, y, theta)`` maps points from its own frame to the parent frame:
``p ⊕ q`` is the pose ``q`` (given in the frame of ``p``) expressed in the parent
frame. All functions broadcast over leading axes.

References
----------
.. [1] R. Smith, M. Self, P. Cheeseman, "Estimating uncertain spatial relationships
   in robotics", Autonomous Robot Vehicles, 1990 (the ⊕ / ⊖ compounding operators).
"""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_angle", "compose", "inverse", "relative", "transform_points", "to_matrix"]


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to ``(-pi, pi]``, radians (the convention of :class:`sim2d.Odometry`).

    Examples
    --------
    >>> float(np.round(wrap_angle(3 * np.pi / 2), 6))
    -1.570796
    >>> float(wrap_angle(-np.pi)) == np.pi
    True
    """
    if type(a) is float:  # scalar fast path; Python's % is np.mod's floor modulo
        w = (a + np.pi) % (2 * np.pi) - np.pi
        return np.pi if w == -np.pi else w
    w = np.mod(np.asarray(a, dtype=float) + np.pi, 2 * np.pi) - np.pi
    w = np.where(w == -np.pi, np.pi, w)
    return float(w) if np.ndim(w) == 0 else w


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a ⊕ b``: pose ``b`` (in the frame of ``a``) in the parent frame of ``a``.

    Parameters
    ----------
    a, b : (..., 3) array_like
        Poses ``(x, y, theta)``, metres and radians.

    Returns
    -------
    (..., 3) ndarray

    Examples
    --------
    >>> compose([1.0, 0.0, np.pi / 2], [1.0, 0.0, 0.0]).round(6).tolist()
    [1.0, 1.0, 1.570796]
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap_angle(a[..., 2] + b[..., 2])], axis=-1)


def inverse(a: np.ndarray) -> np.ndarray:
    """``⊖ a``, the inverse pose, so that ``a ⊕ (⊖ a) = 0``.

    Examples
    --------
    >>> p = np.array([1.0, 2.0, 0.5])
    >>> np.allclose(compose(p, inverse(p)), 0.0)
    True
    """
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -c * a[..., 0] - s * a[..., 1]
    y = s * a[..., 0] - c * a[..., 1]
    return np.stack([x, y, wrap_angle(-a[..., 2])], axis=-1)


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``⊖ a ⊕ b``: pose ``b`` expressed in the frame of pose ``a``."""
    return compose(inverse(a), b)


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map ``(N, 2)`` points from the frame of ``pose`` (3,) to its parent frame, metres."""
    pose = np.asarray(pose, dtype=float)
    points = np.asarray(points, dtype=float)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    out = np.empty_like(points)
    out[:, 0] = pose[0] + c * points[:, 0] - s * points[:, 1]
    out[:, 1] = pose[1] + s * points[:, 0] + c * points[:, 1]
    return out


def to_matrix(pose: np.ndarray) -> np.ndarray:
    """The 3 x 3 homogeneous matrix of a pose (3,)."""
    x, y, t = np.asarray(pose, dtype=float)
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])
