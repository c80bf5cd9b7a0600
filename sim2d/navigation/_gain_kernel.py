"""Numba kernel of the frontier information gain (trusts its inputs; see
:mod:`sim2d.navigation.exploration`)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["count_visible_unknown"]


@njit(cache=True)
def count_visible_unknown(state: np.ndarray, r0: float, c0: float, n_rays: int,
                          max_cells: float, stamp: np.ndarray,
                          stamp_id: int) -> int:  # pragma: no cover - compiled
    """Not-yet-mapped cells (``state == 0``) a sensor at ``(r0, c0)`` (fractional cells) would
    see: ``n_rays`` rays traverse the grid cell by cell (Amanatides & Woo 1987) up to
    ``max_cells``; a ray stops at a blocking cell (``state == 2``), passes free or
    not-yet-mapped ones (``state == 0``, each counted once via ``stamp``)."""
    rows, cols = state.shape
    count = 0
    for k in range(n_rays):
        a = 2.0 * np.pi * k / n_rays
        dr, dc = np.sin(a), np.cos(a)
        r, c = int(np.floor(r0)), int(np.floor(c0))
        step_r = 1 if dr > 0 else -1
        step_c = 1 if dc > 0 else -1
        inv_r = abs(1.0 / dr) if dr != 0.0 else np.inf
        inv_c = abs(1.0 / dc) if dc != 0.0 else np.inf
        t_r = ((r + 1 - r0) if dr > 0 else (r0 - r)) * inv_r
        t_c = ((c + 1 - c0) if dc > 0 else (c0 - c)) * inv_c
        t = 0.0
        while t <= max_cells:
            if r < 0 or r >= rows or c < 0 or c >= cols:
                break
            s = state[r, c]
            if s == 2:
                break
            if s == 0 and stamp[r, c] != stamp_id:
                stamp[r, c] = stamp_id
                count += 1
            if t_r < t_c:
                t = t_r
                t_r += inv_r
                r += step_r
            else:
                t = t_c
                t_c += inv_c
                c += step_c
    return count
