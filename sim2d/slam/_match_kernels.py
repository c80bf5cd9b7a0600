"""Numba kernels of the correlative scan matcher (trust their inputs)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["score_shifts", "bilinear_with_gradient", "field_from_transform", "icp_refine",
           "nearest_by_normal"]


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
    nearest_bn: np.ndarray,
    ox: float,
    oy: float,
    res: float,
    pts: np.ndarray,
    normals: np.ndarray,
    pose: np.ndarray,
    iterations: int,
    huber: float,
    outlier: float,
) -> np.ndarray:  # pragma: no cover - compiled
    """Point-to-line ICP by Gauss-Newton with Huber weights.

    Residual of point ``k``: ``n_k . (p_k - q_k)``, with ``p_k`` the scan point in
    the map, ``n_k`` the scan's surface normal there (zero = unused, oriented
    towards the sensor) and ``q_k`` the mean return *of the same face direction*
    near the nearest occupied cell (``nearest_bn`` (rows, cols, B, 2), NaN = no such
    face: the point is left out); with an empty ``nearest_bn`` (shape (0, 0, B, 2))
    the cell's plain mean return (``nearest_xy``). Motion along a wall leaves the
    residual unchanged, so the end of a mapped wall does not pull the scan back (no
    drag in corridors), and a face seen for the first time is not paired with the
    other face of its corner (no drag at door jambs and furniture).
    """
    n_rows, n_cols = nearest_xy.shape[0], nearest_xy.shape[1]
    by_normal = nearest_bn.shape[0] == n_rows and nearest_bn.shape[1] == n_cols
    n_bins = nearest_bn.shape[2]
    bin_w = 2.0 * np.pi / n_bins
    x0, y0, t0 = pose[0], pose[1], pose[2]
    n = pts.shape[0]
    for _ in range(iterations):
        c, s = np.cos(t0), np.sin(t0)
        H = np.zeros((3, 3))
        g = np.zeros(3)
        used = 0
        for k in range(n):
            if normals[k, 0] == 0.0 and normals[k, 1] == 0.0:
                continue
            px = x0 + c * pts[k, 0] - s * pts[k, 1]
            py = y0 + s * pts[k, 0] + c * pts[k, 1]
            i = int(np.floor((py - oy) / res))
            j = int(np.floor((px - ox) / res))
            if i < 0 or i >= n_rows or j < 0 or j >= n_cols:
                continue
            nx = c * normals[k, 0] - s * normals[k, 1]
            ny = s * normals[k, 0] + c * normals[k, 1]
            if by_normal:
                b = int(np.floor((np.arctan2(ny, nx) + 0.5 * bin_w) / bin_w)) % n_bins
                qx = nearest_bn[i, j, b, 0]
                qy = nearest_bn[i, j, b, 1]
            else:
                qx = nearest_xy[i, j, 0]
                qy = nearest_xy[i, j, 1]
            if not (np.isfinite(qx) and np.isfinite(qy)):
                continue
            if np.hypot(px - qx, py - qy) >= outlier:
                continue
            r = nx * (px - qx) + ny * (py - qy)
            w = 1.0 if abs(r) <= huber else huber / abs(r)
            # d p / d theta = (-s sx - c sy, c sx - s sy); n rotates too, but the
            # usual point-to-plane linearisation keeps n fixed.
            j0, j1 = nx, ny
            j2 = nx * (-s * pts[k, 0] - c * pts[k, 1]) + ny * (c * pts[k, 0] - s * pts[k, 1])
            J = (j0, j1, j2)
            for a in range(3):
                g[a] += w * J[a] * r
                for b in range(3):
                    H[a, b] += w * J[a] * J[b]
            used += 1
        if used < 3:
            break
        for a in range(3):
            H[a, a] += 1e-6 + 1e-3 * H[a, a]
        d = -np.linalg.solve(H, g)
        step_max = res
        if abs(d[0]) > step_max:
            d = d * (step_max / abs(d[0]))
        if abs(d[1]) > step_max:
            d = d * (step_max / abs(d[1]))
        x0 += d[0]
        y0 += d[1]
        t0 += d[2]
        if abs(d[0]) < 1e-5 and abs(d[1]) < 1e-5 and abs(d[2]) < 1e-6:
            break
    out = np.empty(3)
    out[0], out[1] = x0, y0
    out[2] = (t0 + np.pi) % (2 * np.pi) - np.pi
    return out


@njit(cache=True)
def field_from_transform(
    dist_cells: np.ndarray,
    ir: np.ndarray,
    ic: np.ndarray,
    hit_n: np.ndarray,
    hit_sum: np.ndarray,
    resolution_m: float,
    ox: float,
    oy: float,
    sigma_m: float,
    max_distance_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (m, capped), likelihood and nearest-hit fields from a feature transform.

    ``dist_cells``, ``ir``, ``ic`` are ``ndimage.distance_transform_edt``'s distance (in
    cells) and nearest-occupied indices; the nearest hit is the mean of the hits
    averaged in that cell, or its centre when none was.
    """
    rows, cols = dist_cells.shape
    d = np.empty((rows, cols))
    lik = np.empty((rows, cols), dtype=np.float32)
    nearest = np.empty((rows, cols, 2))
    for r in range(rows):
        for c in range(cols):
            dm = min(dist_cells[r, c] * resolution_m, max_distance_m)
            d[r, c] = dm
            z = dm / sigma_m
            lik[r, c] = np.exp(-0.5 * z * z)
            rr, cc = ir[r, c], ic[r, c]
            n = hit_n[rr, cc]
            if n > 0:
                nearest[r, c, 0] = hit_sum[rr, cc, 0] / n
                nearest[r, c, 1] = hit_sum[rr, cc, 1] / n
            else:
                nearest[r, c, 0] = ox + (cc + 0.5) * resolution_m
                nearest[r, c, 1] = oy + (rr + 0.5) * resolution_m
    return d, lik, nearest


@njit(cache=True)
def nearest_by_normal(
    dist_cells: np.ndarray,
    max_cells: float,
    ir: np.ndarray,
    ic: np.ndarray,
    occupied: np.ndarray,
    bin_n: np.ndarray,
    bin_sum: np.ndarray,
    resolution_m: float,
    ox: float,
    oy: float,
) -> np.ndarray:  # pragma: no cover - compiled
    """Per cell and face direction, the mean return of that face near the nearest
    occupied cell: ``(rows, cols, B, 2)``, NaN where there is none.

    ``ir``, ``ic`` (rows, cols) are the nearest occupied cell of each cell (the distance
    transform's indices); ``bin_n`` (rows, cols, B) and ``bin_sum`` (rows, cols, B, 2)
    the grid's returns per face direction. The face's mean is taken in the nearest
    occupied cell, else in the occupied cell of its 3 x 3 neighbourhood whose mean of
    that face lies nearest to the cell's centre (a corner's two faces often fall in
    neighbouring cells). Cells farther than ``max_cells`` (``dist_cells``, the
    distance transform) from every occupied cell are left NaN.
    """
    rows, cols = ir.shape
    nb = bin_n.shape[2]
    out = np.full((rows, cols, nb, 2), np.nan)
    for r in range(rows):
        yc = oy + (r + 0.5) * resolution_m
        for c in range(cols):
            if dist_cells[r, c] > max_cells:
                continue
            xc = ox + (c + 0.5) * resolution_m
            rr, cc = ir[r, c], ic[r, c]
            if not occupied[rr, cc]:
                continue
            for b in range(nb):
                n = bin_n[rr, cc, b]
                if n > 0:
                    out[r, c, b, 0] = bin_sum[rr, cc, b, 0] / n
                    out[r, c, b, 1] = bin_sum[rr, cc, b, 1] / n
                    continue
                best = np.inf
                for dr in range(-1, 2):
                    r2 = rr + dr
                    if r2 < 0 or r2 >= rows:
                        continue
                    for dc in range(-1, 2):
                        c2 = cc + dc
                        if c2 < 0 or c2 >= cols or not occupied[r2, c2]:
                            continue
                        n2 = bin_n[r2, c2, b]
                        if n2 <= 0:
                            continue
                        qx = bin_sum[r2, c2, b, 0] / n2
                        qy = bin_sum[r2, c2, b, 1] / n2
                        d = (qx - xc) ** 2 + (qy - yc) ** 2
                        if d < best:
                            best = d
                            out[r, c, b, 0] = qx
                            out[r, c, b, 1] = qy
    return out
