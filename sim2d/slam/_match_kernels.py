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
