"""Numba kernels of the layout stage (inputs trusted; see the public wrappers)."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def label_grid_kernel(lines, ang_c, e, xy, ang_p, codes, middle):  # pragma: no cover - jitted
    """Face codes (C, P) of points ``xy`` under candidates (see ``label_grid``)."""
    c_n = lines.shape[0]
    p_n = xy.shape[0]
    out = np.empty((c_n, p_n), np.uint8)
    two_pi = 2.0 * np.pi
    edge_of_sector = (1, 3, 0, 2)
    for c in range(c_n):
        base = ang_c[c, 1]
        a_c = (ang_c[c, 2] - base) % two_pi
        a_d = (ang_c[c, 3] - base) % two_pi
        a_a = (ang_c[c, 0] - base) % two_pi
        side_e = np.empty(4)
        for k in range(4):
            ln = lines[c, edge_of_sector[k]]
            side_e[k] = ln[0] * e[0] + ln[1] * e[1] + ln[2]
        for p in range(p_n):
            a = (ang_p[p] - base) % two_pi
            if a < a_c:
                s = 0
            elif a < a_d:
                s = 1
            elif a < a_a:
                s = 2
            else:
                s = 3
            ln = lines[c, edge_of_sector[s]]
            sp = ln[0] * xy[p, 0] + ln[1] * xy[p, 1] + ln[2]
            if sp * side_e[s] >= 0:
                out[c, p] = middle
            else:
                out[c, p] = codes[s]
    return out


@numba.njit(cache=True, nogil=True)
def _label_one(lines_c, ang_c_c, e, xy, ang_p, codes, middle, lab):  # pragma: no cover
    two_pi = 2.0 * np.pi
    edge_of_sector = (1, 3, 0, 2)
    base = ang_c_c[1]
    a_c = (ang_c_c[2] - base) % two_pi
    a_d = (ang_c_c[3] - base) % two_pi
    a_a = (ang_c_c[0] - base) % two_pi
    side_e = np.empty(4)
    for k in range(4):
        ln = lines_c[edge_of_sector[k]]
        side_e[k] = ln[0] * e[0] + ln[1] * e[1] + ln[2]
    for p in range(xy.shape[0]):
        a = (ang_p[p] - base) % two_pi
        if a < a_c:
            s = 0
        elif a < a_d:
            s = 1
        elif a < a_a:
            s = 2
        else:
            s = 3
        ln = lines_c[edge_of_sector[s]]
        sp = ln[0] * xy[p, 0] + ln[1] * xy[p, 1] + ln[2]
        lab[p] = middle if sp * side_e[s] >= 0 else codes[s]


@numba.njit(cache=True, nogil=True)
def features_kernel(lines, ang_c, e, xy, ang_p, codes, middle, channels, gh, gw,
                    line_cols):  # pragma: no cover - jitted
    """Candidate features without materialising labels (see ``candidate_features``).

    Per face (codes 1..5 -> blocks 0..4) the channel sums, then the line channels
    ``line_cols`` summed over boundary points and the boundary point fraction.
    """
    c_n = lines.shape[0]
    p_n = xy.shape[0]
    k_n = channels.shape[1]
    nb = line_cols.shape[0]
    out = np.zeros((c_n, 5 * k_n + nb + 1), np.float64)
    lab = np.empty(p_n, np.uint8)
    for c in range(c_n):
        _label_one(lines[c], ang_c[c], e, xy, ang_p, codes, middle, lab)
        count = 0
        for p in range(p_n):
            f = lab[p] - 1
            for k in range(k_n):
                out[c, f * k_n + k] += channels[p, k]
            r = p // gw
            q = p - r * gw
            v = lab[p]
            b = False
            if q > 0 and lab[p - 1] != v:
                b = True
            elif q < gw - 1 and lab[p + 1] != v:
                b = True
            elif r > 0 and lab[p - gw] != v:
                b = True
            elif r < gh - 1 and lab[p + gw] != v:
                b = True
            if b:
                count += 1
                for j in range(nb):
                    out[c, 5 * k_n + j] += channels[p, line_cols[j]]
        out[c, 5 * k_n + nb] = count / p_n
    return out
