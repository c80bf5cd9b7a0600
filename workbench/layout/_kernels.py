"""Numba kernels of the layout stage (inputs trusted; see the public wrappers)."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _wrap(x, two_pi):  # pragma: no cover - jitted
    """``x % two_pi`` (Python semantics), bit for bit, without ``fmod`` for |x| < 2 pi.

    ``fmod`` is exact and returns ``x`` itself when ``|x| < two_pi``; the Python
    rule then adds ``two_pi`` to a negative remainder. Angle differences of two
    ``arctan2`` values always take this branch; anything else falls back to ``%``.
    """
    if -two_pi < x < two_pi:
        if x < 0.0:
            return x + two_pi
        if x == 0.0:
            return 0.0
        return x
    return x % two_pi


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
        a = _wrap(ang_p[p] - base, two_pi)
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
def label_grid_kernel(lines, ang_c, e, xy, ang_p, codes, middle):  # pragma: no cover - jitted
    """Face codes (C, P) of points ``xy`` under candidates (see ``label_grid``)."""
    out = np.empty((lines.shape[0], xy.shape[0]), np.uint8)
    for c in range(lines.shape[0]):
        _label_one(lines[c], ang_c[c], e, xy, ang_p, codes, middle, out[c])
    return out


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
    base_b = 5 * k_n
    for c in range(c_n):
        _label_one(lines[c], ang_c[c], e, xy, ang_p, codes, middle, lab)
        row = out[c]
        count = 0
        # points in row-major order (p = r * gw + q), as the sums were always taken
        for r in range(gh):
            for q in range(gw):
                p = r * gw + q
                v = lab[p]
                f = (np.int64(v) - 1) * k_n
                for k in range(k_n):
                    row[f + k] += channels[p, k]
                if ((q > 0 and lab[p - 1] != v) or (q < gw - 1 and lab[p + 1] != v)
                        or (r > 0 and lab[p - gw] != v) or (r < gh - 1 and lab[p + gw] != v)):
                    count += 1
                    for j in range(nb):
                        row[base_b + j] += channels[p, line_cols[j]]
        row[base_b + nb] = count / p_n
    return out


@numba.njit(cache=True, nogil=True)
def support_terms_kernel(mid, sd, vp, lengths, thr):  # pragma: no cover - jitted
    """Per hypothesis and segment ``max_k g(sin_k) * length`` (see ``vanishing._support``).

    The same operations as ``segment_vp_sines`` followed by the truncated
    quadratic of ``_support``, element by element, without the (H, 3, N)
    temporaries; the caller sums the rows with NumPy (same pairwise summation).
    """
    h_n = vp.shape[0]
    n = mid.shape[0]
    out = np.empty((h_n, n), np.float64)
    # a cheap, conservative test first: when |cross|^2 clearly exceeds (thr |v|)^2
    # the sine is above thr and g is 0 whatever the rounding, so the exact
    # hypot/division path (kept unchanged) only runs near the threshold
    cut = thr * thr * (1.0 + 1e-6)
    for h in range(h_n):
        for i in range(n):
            best = 0.0
            for k in range(3):
                vx = vp[h, k, 0] - mid[i, 0] * vp[h, k, 2]
                vy = vp[h, k, 1] - mid[i, 1] * vp[h, k, 2]
                cr = sd[i, 0] * vy - sd[i, 1] * vx
                n2 = vx * vx + vy * vy
                if cr * cr > cut * n2 and n2 > 1e-20:
                    continue  # g = 0 (k == 0 leaves best = 0.0 as the exact path would)
                norm = np.hypot(vx, vy)
                if norm > 1e-12:
                    sine = np.abs(sd[i, 0] * vy - sd[i, 1] * vx) / max(norm, 1e-300)
                else:
                    sine = 1.0
                t = sine / thr
                g = 1.0 - t * t
                if g < 0.0:
                    g = 0.0
                if k == 0 or g > best:
                    best = g
            out[h, i] = best * lengths[i]
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _find_root(forest, n):  # pragma: no cover - jitted
    """Root of ``n`` with path halving.

    Every pointer goes to a smaller index (a join keeps the smaller root), so
    pointing a node at its grandparent keeps that invariant and changes no root:
    the merges, and the label maps, are those of scikit-image's loop (which does
    not compress here); only the walks get shorter.
    """
    root = n
    while forest[root] < root:
        parent = forest[root]
        grand = forest[parent]
        forest[root] = grand
        root = grand if grand < parent else parent
    return root


@numba.njit(cache=True, nogil=True, inline="always")
def _set_root(forest, n, root):  # pragma: no cover - jitted
    while forest[n] < n:
        j = forest[n]
        forest[n] = root
        n = j
    forest[n] = root


@numba.njit(cache=True, nogil=True)
def _join_trees(forest, n, m):  # pragma: no cover - jitted
    if n != m:
        root = _find_root(forest, n)
        root_m = _find_root(forest, m)
        if root > root_m:
            root = root_m
        _set_root(forest, n, root)
        _set_root(forest, m, root)


@numba.njit(cache=True, nogil=True)
def felzenszwalb_forest_kernel(edges, costs, scale, n_pix, min_size):  # pragma: no cover
    """Union-find forest of Felzenszwalb's greedy merge, as scikit-image's Cython loop.

    ``edges`` (E, 2) and ``costs`` (E,) sorted by cost; ``scale`` already divided
    by 255. The inner costs are rounded to float32 as in scikit-image
    (``cdef float``), so the merges are the same.
    """
    forest = np.arange(n_pix)
    size = np.ones(n_pix, np.intp)
    cint = np.zeros(n_pix)
    for e in range(costs.shape[0]):
        seg0 = _find_root(forest, edges[e, 0])
        seg1 = _find_root(forest, edges[e, 1])
        if seg0 == seg1:
            continue
        ic0 = np.float32(cint[seg0] + scale / size[seg0])
        ic1 = np.float32(cint[seg1] + scale / size[seg1])
        if costs[e] < min(ic0, ic1):
            _join_trees(forest, seg0, seg1)
            seg_new = _find_root(forest, seg0)
            size[seg_new] = size[seg0] + size[seg1]
            cint[seg_new] = costs[e]
    for e in range(costs.shape[0]):
        seg0 = _find_root(forest, edges[e, 0])
        seg1 = _find_root(forest, edges[e, 1])
        if seg0 == seg1:
            continue
        if size[seg0] < min_size or size[seg1] < min_size:
            _join_trees(forest, seg0, seg1)
            seg_new = _find_root(forest, seg0)
            size[seg_new] = size[seg0] + size[seg1]
    return forest


@numba.njit(cache=True, nogil=True)
def region_sums_kernel(lab, pix, r):  # pragma: no cover - jitted
    """(r, F) float64 per-region column sums of ``pix`` (P, F), in pixel order.

    Each (region, column) sum adds the float64 values in the order of the pixels,
    as ``np.bincount(lab, pix[:, j])`` does, so the sums are the same bit for bit.
    """
    f_n = pix.shape[1]
    out = np.zeros((r, f_n), np.float64)
    for i in range(lab.shape[0]):
        g = lab[i]
        for j in range(f_n):
            out[g, j] += np.float64(pix[i, j])
    return out


@numba.njit(cache=True, nogil=True)
def argmax_last_kernel(a):  # pragma: no cover - jitted
    """``a.argmax(-1)`` of an (H, W, K) array as uint8 (first maximum wins, as NumPy)."""
    h, w, k_n = a.shape
    out = np.empty((h, w), np.uint8)
    for i in range(h):
        for j in range(w):
            best = a[i, j, 0]
            k_best = 0
            for k in range(1, k_n):
                if a[i, j, k] > best:
                    best = a[i, j, k]
                    k_best = k
            out[i, j] = k_best
    return out
