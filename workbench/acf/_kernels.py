"""Compiled kernels of the detector: boosted trees over all windows of a level."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["scan_level", "scan_level_models", "scan_level_models_deep", "window_features"]


@njit(cache=True, nogil=True)
def scan_level(chns, fids, thrs, hs, mh, mw, step, casc_thr):  # pragma: no cover - compiled
    """Soft-cascade scores of every window of one pyramid level (``acfDetect1``).

    Parameters
    ----------
    chns : (C, H, W) float32, padded channels of one level
    fids : (T, 3) int32, feature index into a flattened (C, mh, mw) window
    thrs : (T, 3) float32, hs : (T, 4) float32
    mh, mw : int, window size in cells (``model_ds_pad / shrink``)
    step : int, window step in cells (``stride / shrink``)
    casc_thr : float, a window is dropped as soon as its running score < casc_thr

    Returns
    -------
    rows, cols : (K,) int64 window top-left cells; scores : (K,) float32
    """
    c_n, h, w = chns.shape
    n_t = fids.shape[0]
    flat = chns.ravel()
    offs = np.empty((n_t, 3), np.int64)
    for t in range(n_t):
        for k in range(3):
            f = fids[t, k]
            c = f // (mh * mw)
            r = (f % (mh * mw)) // mw
            q = f % mw
            offs[t, k] = c * h * w + r * w + q
    n_r = (h - mh) // step + 1
    n_c = (w - mw) // step + 1
    if n_r <= 0 or n_c <= 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.float32)
    cap = 1024
    rows = np.empty(cap, np.int64)
    cols = np.empty(cap, np.int64)
    scores = np.empty(cap, np.float32)
    n = 0
    for i in range(n_r):
        for j in range(n_c):
            base = i * step * w + j * step
            score = np.float32(0.0)
            for t in range(n_t):
                if flat[base + offs[t, 0]] < thrs[t, 0]:
                    leaf = 0 if flat[base + offs[t, 1]] < thrs[t, 1] else 1
                else:
                    leaf = 2 if flat[base + offs[t, 2]] < thrs[t, 2] else 3
                score += hs[t, leaf]
                if score <= casc_thr:
                    break
            if score > casc_thr:
                if n == cap:
                    cap *= 2
                    rows2 = np.empty(cap, np.int64)
                    cols2 = np.empty(cap, np.int64)
                    scores2 = np.empty(cap, np.float32)
                    rows2[:n] = rows[:n]
                    cols2[:n] = cols[:n]
                    scores2[:n] = scores[:n]
                    rows, cols, scores = rows2, cols2, scores2
                rows[n] = i * step
                cols[n] = j * step
                scores[n] = score
                n += 1
    return rows[:n], cols[:n], scores[:n]


@njit(cache=True, nogil=True)
def window_features(chns, rows, cols, mh, mw):  # pragma: no cover - compiled
    """Flattened (C, mh, mw) windows at top-left cells ``rows, cols`` -> (K, C*mh*mw)."""
    c_n = chns.shape[0]
    k = rows.shape[0]
    out = np.empty((k, c_n * mh * mw), np.float32)
    for n in range(k):
        p = 0
        for c in range(c_n):
            for r in range(mh):
                for q in range(mw):
                    out[n, p] = chns[c, rows[n] + r, cols[n] + q]
                    p += 1
    return out


@njit(cache=True, nogil=True, inline="always")
def _tree_params(thrs, hs, t):  # pragma: no cover - compiled
    """Node thresholds and leaf values of depth-2 tree ``t`` as scalars (inlined)."""
    return thrs[t, 0], thrs[t, 1], thrs[t, 2], hs[t, 0], hs[t, 1], hs[t, 2], hs[t, 3]


@njit(cache=True, nogil=True, inline="always")
def _n_windows(h, w, mh, mw, step):  # pragma: no cover - compiled
    """Windows of all models (sizes ``mh, mw`` in cells) on an (h, w) level at ``step``."""
    n = 0
    for m in range(mh.shape[0]):
        n_r, n_c = _grid(h, w, mh[m], mw[m], step)
        if n_r > 0 and n_c > 0:
            n += n_r * n_c
    return n


@njit(cache=True, nogil=True, inline="always")
def _grid(h, w, mh, mw, step):  # pragma: no cover - compiled
    """Rows and columns of windows of ``mh x mw`` cells on an (h, w) level at ``step``."""
    return (h - mh) // step + 1, (w - mw) // step + 1


@njit(cache=True, nogil=True, inline="always")
def _window_lists(n):  # pragma: no cover - compiled
    """Room for ``n`` windows' model, row, column (int64) and score (float32)."""
    return (np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64),
            np.empty(n, np.float32))


@njit(cache=True, nogil=True)
def scan_level_models(chns, fc, fr, fq, thrs, hs, rej, t_start, mh, mw, step,
                      n_dense=2):  # pragma: no cover - compiled
    """:func:`scan_level` of several models on one level, tree by tree.

    The trees of all models are concatenated; model ``m`` owns trees
    ``t_start[m]:t_start[m + 1]``. A node feature is given as (channel, row, col)
    in the window (``fc, fr, fq``). Instead of running each window through its
    trees (depth first), each tree runs over the windows still alive (breadth
    first), in two phases:

    1. *dense*: the first ``n_dense`` trees over every window of a row of windows,
       their features read as contiguous runs of the channels (the loop vectorises;
       a window rejected by the first tree keeps being scored but is no longer alive),
       then the survivors of the row are appended to a list;
    2. *sparse*: each further tree over the list, without branches (the three node
       features are all read, the leaf chosen by selects), then the list compacted.

    Scores are summed in tree order in float32 and a window is dropped as soon as its
    running score after tree ``t`` is ``<= rej[t]`` (the soft cascade's rejection
    trace); with a constant trace ``rej[:] = casc_thr`` this is :func:`scan_level`: the
    same windows and scores bit for bit, in the same (row-major) order (tested).
    Offsets are unsigned so that the compiled indexing needs no negative-index
    wrap-around (which blocks vectorisation).

    Parameters
    ----------
    chns : (C, H, W) float32, padded channels of one level
    fc, fr, fq : (T, 3) int64, channel, row and column of each node's feature
    thrs : (T, 3) float32, hs : (T, 4) float32
    rej : (T,) float32, rejection threshold after each tree (soft cascade)
    t_start : (M + 1,) int64, first tree of each model
    mh, mw : (M,) int64, window sizes in cells
    step : int, window step in cells
    n_dense : int, trees evaluated on every window before the survivors are listed

    Returns
    -------
    model, rows, cols : (K,) int64; scores : (K,) float32
    """
    c_n, h, w = chns.shape
    hw = h * w
    flat = chns.reshape(-1)
    n_m = t_start.shape[0] - 1
    n_max = _n_windows(h, w, mh, mw, step)
    mods, rows, cols, scores = _window_lists(n_max)
    base = np.empty(n_max, np.uint64)
    score = np.empty(n_max, np.float32)
    vals = np.empty(n_max, np.float32)
    srow = np.empty(w, np.float32)
    arow = np.empty(w, np.uint8)
    n_out = 0
    for m in range(n_m):
        n_r, n_c = _grid(h, w, mh[m], mw[m], step)
        if n_r <= 0 or n_c <= 0:
            continue
        t_a = t_start[m]
        t_b = t_start[m + 1]
        n_d = min(n_dense, t_b - t_a)
        n = 0
        for i in range(n_r):  # phase 1: dense rows of windows
            rb = i * step * w
            for j in range(n_c):
                srow[j] = 0.0
                arow[j] = 1
            for t in range(t_a, t_a + n_d):
                o0 = fc[t, 0] * hw + fr[t, 0] * w + fq[t, 0] + rb
                o1 = fc[t, 1] * hw + fr[t, 1] * w + fq[t, 1] + rb
                o2 = fc[t, 2] * hw + fr[t, 2] * w + fq[t, 2] + rb
                ta, tb, tc, h0, h1, h2, h3 = _tree_params(thrs, hs, t)
                thr = rej[t]
                span = (n_c - 1) * step + 1
                r0 = flat[o0:o0 + span]
                r1 = flat[o1:o1 + span]
                r2 = flat[o2:o2 + span]
                if step == 1:  # the default (stride 4 = shrink): contiguous runs
                    for j in range(n_c):
                        f0 = r0[j]
                        va = h0 if r1[j] < tb else h1
                        vb = h2 if r2[j] < tc else h3
                        s = srow[j] + (va if f0 < ta else vb)
                        srow[j] = s
                        arow[j] = arow[j] & (s > thr)
                else:
                    for j in range(n_c):
                        f0 = r0[j * step]
                        va = h0 if r1[j * step] < tb else h1
                        vb = h2 if r2[j * step] < tc else h3
                        s = srow[j] + (va if f0 < ta else vb)
                        srow[j] = s
                        arow[j] = arow[j] & (s > thr)
            for j in range(n_c):
                base[n] = np.uint64(rb + j * step)
                score[n] = srow[j]
                n += arow[j]
        for t in range(t_a + n_d, t_b):  # phase 2: the list of survivors
            if n == 0:
                break
            u0 = np.uint64(fc[t, 0] * hw + fr[t, 0] * w + fq[t, 0])
            u1 = np.uint64(fc[t, 1] * hw + fr[t, 1] * w + fq[t, 1])
            u2 = np.uint64(fc[t, 2] * hw + fr[t, 2] * w + fq[t, 2])
            ta, tb, tc, h0, h1, h2, h3 = _tree_params(thrs, hs, t)
            thr = rej[t]
            for q in range(n):
                b = base[q]
                f0 = flat[b + u0]
                va = h0 if flat[b + u1] < tb else h1
                vb = h2 if flat[b + u2] < tc else h3
                vals[q] = score[q] + (va if f0 < ta else vb)
            k = 0
            for q in range(n):
                s = vals[q]
                base[k] = base[q]
                score[k] = s
                k += s > thr
            n = k
        for q in range(n):
            bq = np.int64(base[q])
            mods[n_out] = m
            rows[n_out] = bq // w
            cols[n_out] = bq % w
            scores[n_out] = score[q]
            n_out += 1
    return mods[:n_out], rows[:n_out], cols[:n_out], scores[:n_out]


@njit(cache=True, nogil=True)
def scan_level_models_deep(chns, fc, fr, fq, thrs, hs, rej, t_start, mh, mw,
                           step):  # pragma: no cover - compiled
    """:func:`scan_level_models` for complete trees of any depth, depth first.

    Each window runs through its model's trees in order (``acfDetect1``), each tree
    from the root: node ``k`` goes to ``2k + 1`` when its feature is ``< thr``, else
    to ``2k + 2``, until a leaf ``node - (2**d - 1)``; the window is dropped as soon
    as its running float32 score after tree ``t`` is ``<= rej[t]``. The same windows
    and scores as :func:`scan_level_models` for depth-2 trees, in the same order
    (tested); used for the other depths.

    Parameters
    ----------
    fc, fr, fq : (T, 2**d - 1) int64, channel, row and column of each node's feature
    thrs : (T, 2**d - 1) float32, hs : (T, 2**d) float32
    (the rest as :func:`scan_level_models`)
    """
    c_n, h, w = chns.shape
    hw = h * w
    flat = chns.reshape(-1)
    n_t, n_nodes = fc.shape
    offs = np.empty((n_t, n_nodes), np.int64)
    for t in range(n_t):
        for k in range(n_nodes):
            offs[t, k] = fc[t, k] * hw + fr[t, k] * w + fq[t, k]
    n_m = t_start.shape[0] - 1
    n_max = _n_windows(h, w, mh, mw, step)
    mods, rows, cols, scores = _window_lists(n_max)
    n_out = 0
    for m in range(n_m):
        n_r, n_c = _grid(h, w, mh[m], mw[m], step)
        if n_r <= 0 or n_c <= 0:
            continue
        for i in range(n_r):
            for j in range(n_c):
                b = i * step * w + j * step
                score = np.float32(0.0)
                alive = True
                for t in range(t_start[m], t_start[m + 1]):
                    k = 0
                    while k < n_nodes:
                        if flat[b + offs[t, k]] < thrs[t, k]:
                            k = 2 * k + 1
                        else:
                            k = 2 * k + 2
                    score += hs[t, k - n_nodes]
                    if score <= rej[t]:
                        alive = False
                        break
                if alive:
                    mods[n_out] = m
                    rows[n_out] = i * step
                    cols[n_out] = j * step
                    scores[n_out] = score
                    n_out += 1
    return mods[:n_out], rows[:n_out], cols[:n_out], scores[:n_out]
