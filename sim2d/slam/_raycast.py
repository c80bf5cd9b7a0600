"""Numba kernels for the occupancy grid: Bresenham traversal with a per-scan stamp.

Kernels trust their inputs; :mod:`sim2d.slam.grid` validates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["insert_beams"]


@njit(cache=True)
def insert_beams(
    log_odds: np.ndarray,
    stamp: np.ndarray,
    scan_id: int,
    r0: int,
    c0: int,
    rows: np.ndarray,
    cols: np.ndarray,
    hit: np.ndarray,
    l_free: float,
    l_occ: float,
    l_min: float,
    l_max: float,
) -> None:  # pragma: no cover - compiled
    """Apply one scan's inverse sensor model in place.

    Each cell changes at most once per scan: end cells of hit beams get ``l_occ``;
    cells traversed by any beam (Bresenham, end cell excluded) and not hit get
    ``l_free``. Cells outside the array are skipped (fixed-extent grids).
    """
    n_rows, n_cols = log_odds.shape
    occ_id = 2 * scan_id + 1
    free_id = 2 * scan_id
    for k in range(rows.shape[0]):
        if hit[k]:
            r, c = rows[k], cols[k]
            if 0 <= r < n_rows and 0 <= c < n_cols and stamp[r, c] != occ_id:
                stamp[r, c] = occ_id
                v = log_odds[r, c] + l_occ
                log_odds[r, c] = min(max(v, l_min), l_max)
    for k in range(rows.shape[0]):
        r1, c1 = rows[k], cols[k]
        dr = abs(r1 - r0)
        dc = abs(c1 - c0)
        sr = 1 if r1 > r0 else -1
        sc = 1 if c1 > c0 else -1
        err = dc - dr
        r, c = r0, c0
        while r != r1 or c != c1:
            if 0 <= r < n_rows and 0 <= c < n_cols:
                s = stamp[r, c]
                if s != occ_id and s != free_id:
                    stamp[r, c] = free_id
                    v = log_odds[r, c] + l_free
                    log_odds[r, c] = min(max(v, l_min), l_max)
            e2 = 2 * err
            if e2 >= -dr:
                err -= dr
                c += sc
            if e2 <= dc:
                err += dc
                r += sr
