"""Surface normals of a LIDAR scan, oriented towards the sensor, and their direction bins.

A 2D range scan is an ordered polyline: the tangent at a return is the chord
between its two neighbours in beam order, the normal its perpendicular
(Censi 2008 uses the same local fit for point-to-line ICP). Oriented towards the
sensor, the normal tells the *face* of an obstacle a return lies on: the two faces
of a door jamb or a table corner have normals 90 degrees apart. The occupancy grid
keeps one mean return per face direction and cell (:data:`N_NORMAL_BINS` bins of
90 degrees, so two faces of a right-angled corner never share a bin) and the scan
matcher pairs each return with the mean of its own face: a cell holding returns of
two faces has its plain mean inside the corner, off both faces, and a return on the
face seen last would be pulled towards it -- the drag that made the tracked
distance 0.5-0.7 % short of the truth in the house (see ``docs/slam_navigation.md``).

References
----------
.. [1] A. Censi, "An ICP variant using a point-to-line metric", ICRA 2008.
.. [2] P. Biber, W. Strasser, "The normal distributions transform: a new approach to
   laser scan matching", IROS 2003 (per-cell surface statistics).
"""

from __future__ import annotations

import numpy as np

__all__ = ["N_NORMAL_BINS", "surface_normals", "normal_bins"]

N_NORMAL_BINS = 4


def surface_normals(
    points: np.ndarray, *, origin_xy: np.ndarray | None = None, max_gap_m: float = 0.15
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals ``(N, 2)`` of scan returns in beam order, pointing towards the sensor.

    Parameters
    ----------
    points : (N, 2) ndarray
        Returns ``(x, y)`` in beam order, metres (any frame).
    origin_xy : (2,) array_like, optional
        The sensor position in the same frame (default the origin: points in the
        sensor frame).
    max_gap_m : float
        A return whose neighbours are farther than this (an edge, sparse returns at
        grazing angles) gets no normal.

    Returns
    -------
    normals : (N, 2) float ndarray
        Unit normals with ``n . (p - origin) <= 0``; zero where there is none.
    has_normal : (N,) bool ndarray

    Examples
    --------
    A wall 1 m ahead of the sensor faces it:

    >>> pts = np.array([[1.0, -0.1], [1.0, 0.0], [1.0, 0.1]])
    >>> n, ok = surface_normals(pts)
    >>> n[1].tolist(), ok.tolist()
    ([-1.0, 0.0], [False, True, False])
    """
    pts = np.asarray(points, dtype=float)
    n = np.zeros_like(pts)
    ok = np.zeros(len(pts), dtype=bool)
    if len(pts) < 3:
        return n, ok
    t = pts[2:] - pts[:-2]
    gap = np.maximum(np.hypot(*(pts[1:-1] - pts[:-2]).T), np.hypot(*(pts[2:] - pts[1:-1]).T))
    norm = np.hypot(*t.T)
    ok[1:-1] = (gap < max_gap_m) & (norm > 1e-9)
    n[1:-1] = np.stack([-t[:, 1], t[:, 0]], axis=1) / np.maximum(norm, 1e-12)[:, None]
    n[~ok] = 0.0
    o = np.zeros(2) if origin_xy is None else np.asarray(origin_xy, dtype=float).reshape(2)
    away = np.einsum("ij,ij->i", n, pts - o) > 0
    n[away] *= -1.0
    return n, ok


def normal_bins(normals: np.ndarray) -> np.ndarray:
    """Direction bin ``(N,)`` int in ``[0, N_NORMAL_BINS)`` of unit normals ``(N, 2)``.

    Bin ``k`` holds directions within 45 degrees of ``k * 90`` degrees (east, north,
    west, south).

    Examples
    --------
    >>> normal_bins(np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.1], [0.3, -1.0]])).tolist()
    [0, 1, 2, 3]
    """
    n = np.asarray(normals, dtype=float).reshape(-1, 2)
    a = np.arctan2(n[:, 1], n[:, 0]) + np.pi / 4
    return (np.floor(a / (np.pi / 2)).astype(np.int64)) % N_NORMAL_BINS
