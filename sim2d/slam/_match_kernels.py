"""Numba kernels of the correlative scan matcher (trust their inputs)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["score_shifts", "bilinear_with_gradient"]


@njit(cache=True)
def score_shifts(
    field: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    di0: int,
    dj0: int,
    ni: int,
    nj: int,
    step: int,
) -> np.ndarray:  # pragma: no cover - compiled
    """Mean field value of points shifted by whole cells.

    ``rows``/``cols`` (T, N) int cells of N points under T rotations. Returns
    (T, ni, nj): the mean of ``field[rows + di0 + step*a, cols + dj0 + step*b]``
    (0 outside the field).
    """
    n_rows, n_cols = field.shape
    T, N = rows.shape
    out = np.zeros((T, ni, nj))
    for t in range(T):
        for a in range(ni):
            di = di0 + step * a
            for b in range(nj):
                dj = dj0 + step * b
                s = 0.0
                for k in range(N):
                    r = rows[t, k] + di
                    c = cols[t, k] + dj
                    if 0 <= r < n_rows and 0 <= c < n_cols:
                        s += field[r, c]
                out[t, a, b] = s / N
    return out


@njit(cache=True)
def bilinear_with_gradient(
    field: np.ndarray, fr: np.ndarray, fc: np.ndarray, outside: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Bilinear value and gradient (d/d row, d/d col, per cell) at float cells.

    Cell ``(i, j)`` holds the value at its centre, i.e. at float coordinate
    ``(i + 0.5, j + 0.5)``. Points whose 2 x 2 neighbourhood leaves the field get
    ``outside`` and zero gradient.
    """
    n_rows, n_cols = field.shape
    n = fr.shape[0]
    val = np.empty(n)
    gr = np.zeros(n)
    gc = np.zeros(n)
    for k in range(n):
        y = fr[k] - 0.5
        x = fc[k] - 0.5
        i = int(np.floor(y))
        j = int(np.floor(x))
        if i < 0 or j < 0 or i + 1 >= n_rows or j + 1 >= n_cols:
            val[k] = outside
            continue
        u = y - i
        v = x - j
        f00 = field[i, j]
        f01 = field[i, j + 1]
        f10 = field[i + 1, j]
        f11 = field[i + 1, j + 1]
        val[k] = (1 - u) * ((1 - v) * f00 + v * f01) + u * ((1 - v) * f10 + v * f11)
        gr[k] = (1 - v) * (f10 - f00) + v * (f11 - f01)
        gc[k] = (1 - u) * (f01 - f00) + u * (f11 - f10)
    return val, gr, gc


@njit(cache=True)
def icp_refine(
    nearest_xy: np.ndarray,
    ox: float,
    oy: float,
    res: float,
    pts: np.ndarray,
    pose: np.ndarray,
    iterations: int,
    huber: float,
    outlier: float,
) -> np.ndarray:  # pragma: no cover - compiled
    """Point-to-point ICP with Huber weights; correspondences from ``nearest_xy``."""
    n_rows, n_cols = nearest_xy.shape[0], nearest_xy.shape[1]
    x0, y0, t0 = pose[0], pose[1], pose[2]
    n = pts.shape[0]
    px = np.empty(n)
    py = np.empty(n)
    qx = np.empty(n)
    qy = np.empty(n)
    w = np.empty(n)
    for _ in range(iterations):
        c, s = np.cos(t0), np.sin(t0)
        sw = 0.0
        for k in range(n):
            px[k] = x0 + c * pts[k, 0] - s * pts[k, 1]
            py[k] = y0 + s * pts[k, 0] + c * pts[k, 1]
            i = int(np.floor((py[k] - oy) / res))
            j = int(np.floor((px[k] - ox) / res))
            w[k] = 0.0
            if 0 <= i < n_rows and 0 <= j < n_cols:
                qx[k] = nearest_xy[i, j, 0]
                qy[k] = nearest_xy[i, j, 1]
                e = np.hypot(px[k] - qx[k], py[k] - qy[k])
                if e < outlier:
                    w[k] = 1.0 if e <= huber else huber / e
            sw += w[k]
        if sw <= 0.0:
            break
        mpx = mpy = mqx = mqy = 0.0
        for k in range(n):
            if w[k] > 0:
                mpx += w[k] * px[k]
                mpy += w[k] * py[k]
                mqx += w[k] * qx[k]
                mqy += w[k] * qy[k]
        mpx /= sw
        mpy /= sw
        mqx /= sw
        mqy /= sw
        sxx = sxy = 0.0
        for k in range(n):
            if w[k] > 0:
                ax, ay = px[k] - mpx, py[k] - mpy
                bx, by = qx[k] - mqx, qy[k] - mqy
                sxx += w[k] * (ax * bx + ay * by)
                sxy += w[k] * (ax * by - ay * bx)
        dth = np.arctan2(sxy, sxx)
        cd, sd = np.cos(dth), np.sin(dth)
        tx = mqx - (cd * mpx - sd * mpy)
        ty = mqy - (sd * mpx + cd * mpy)
        nx = cd * x0 - sd * y0 + tx
        ny = sd * x0 + cd * y0 + ty
        step = np.hypot(nx - x0, ny - y0)
        x0, y0 = nx, ny
        t0 = t0 + dth
        if step < 1e-5 and abs(dth) < 1e-6:
            break
    out = np.empty(3)
    out[0], out[1] = x0, y0
    out[2] = (t0 + np.pi) % (2 * np.pi) - np.pi
    return out
