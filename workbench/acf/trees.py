"""Decision trees on quantised single-pixel channel features.

The weak learner of ACF (``binaryTreeTrain``): features are quantised to
``n_bins`` levels per feature; each node picks the feature and threshold of
least weighted Gini impurity from per-feature class histograms; leaves hold
half the log-ratio of the positive and negative weights, clipped to [-4, 4]
(real AdaBoost, Friedman, Hastie, Tibshirani 2000).

A tree of depth ``d`` is stored complete, in heap order: ``2**d - 1`` node
features ``fids`` and thresholds ``thrs`` in raw feature units (``x < thr`` goes
left; node ``k`` has children ``2k + 1`` and ``2k + 2``) and ``2**d`` leaves
``hs``, leaf ``node - (2**d - 1)``. For the default depth 2 that is node 0 the
root, nodes 1 and 2 its left and right children, leaf ``2 * right0 +
right_child``. A node that does not split (pure, or under ``min_weight``) has
threshold ``+inf``: everything goes left and the leaves below repeat its value.
The toolbox's INRIA detector uses depth 2, its Caltech detectors depth 4-5 with
more data (``acfDemoCal``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["Quantizer", "fit_quantizer", "train_tree", "tree_depth", "tree_leaves"]


@dataclass(frozen=True)
class Quantizer:
    """Per-feature linear quantisation ``bin = floor((x - x_min) / x_step)``.

    Attributes
    ----------
    x_min, x_step : (F,) float32 ndarray
    n_bins : int
    """

    x_min: np.ndarray
    x_step: np.ndarray
    n_bins: int

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Quantise ``x (n, F)`` to ``(F, n)`` uint8 (feature-major for the histograms)."""
        x = np.asarray(x)
        if (x.ndim == 2 and x.dtype == np.float32 and self.x_min.dtype == np.float32
                and self.x_step.dtype == np.float32 and self.n_bins <= 256):
            # one compiled pass, same float32 arithmetic as below (equal bytes)
            return _quantize_t(x, self.x_min, self.x_step, self.n_bins)
        q = np.floor((x - self.x_min) / self.x_step)
        q = np.clip(q, 0, self.n_bins - 1).astype(np.uint8)
        return np.ascontiguousarray(q.T)

    def threshold(self, fid: int, t: int) -> float:
        """Raw threshold equivalent to ``bin <= t`` going left (``x < thr``)."""
        return float(self.x_min[fid] + self.x_step[fid] * (t + 1))


@njit(cache=True, nogil=True)
def _quantize_t(x, x_min, x_step, n_bins):  # pragma: no cover - compiled
    """``clip(floor((x - x_min) / x_step), 0, n_bins - 1)`` of (n, F) float32 -> (F, n) uint8."""
    n, n_f = x.shape
    out = np.empty((n_f, n), np.uint8)
    top = np.float32(n_bins - 1)
    for i in range(n):
        for f in range(n_f):
            q = np.floor((x[i, f] - x_min[f]) / x_step[f])
            if q < 0:
                q = np.float32(0)
            elif q > top:
                q = top
            out[f, i] = np.uint8(q)
    return out


def fit_quantizer(x: np.ndarray, n_bins: int = 256) -> Quantizer:
    """Quantiser spanning each feature's range over the training data ``x (n, F)``.

    Examples
    --------
    >>> q = fit_quantizer(np.array([[0.0], [1.0]]), n_bins=4)
    >>> q(np.array([[0.0], [0.5], [1.0]])).tolist()
    [[0, 1, 2]]
    """
    x_min = x.min(axis=0).astype(np.float64) - 0.01
    x_max = x.max(axis=0).astype(np.float64) + 0.01
    step = (x_max - x_min) / (n_bins - 1)
    return Quantizer(x_min.astype(np.float32), step.astype(np.float32), int(n_bins))


@njit(cache=True, nogil=True)
def _histograms(xt, w, y, idx, fids, n_bins):  # pragma: no cover - compiled
    """Weighted positive and negative histograms of features ``fids`` over samples ``idx``.

    Four features share one pass over the samples (four independent chains of
    additions, the sample's weight and label read once); each bin still sums its
    samples in index order, so the histograms are the same bit for bit.
    """
    k = fids.shape[0]
    hp = np.zeros((k, n_bins), np.float64)
    hn = np.zeros((k, n_bins), np.float64)
    m = idx.shape[0]
    j = 0
    while j + 4 <= k:
        r0 = xt[fids[j]]
        r1 = xt[fids[j + 1]]
        r2 = xt[fids[j + 2]]
        r3 = xt[fids[j + 3]]
        for ii in range(m):
            i = idx[ii]
            wi = w[i]
            if y[i]:
                hp[j, r0[i]] += wi
                hp[j + 1, r1[i]] += wi
                hp[j + 2, r2[i]] += wi
                hp[j + 3, r3[i]] += wi
            else:
                hn[j, r0[i]] += wi
                hn[j + 1, r1[i]] += wi
                hn[j + 2, r2[i]] += wi
                hn[j + 3, r3[i]] += wi
        j += 4
    for jj in range(j, k):
        f = fids[jj]
        for ii in range(m):
            i = idx[ii]
            b = xt[f, i]
            if y[i]:
                hp[jj, b] += w[i]
            else:
                hn[jj, b] += w[i]
    return hp, hn


@njit(cache=True)
def _split_search(hp, hn):  # pragma: no cover - compiled
    """Row and bin of least Gini impurity ``2 p n / (p + n)`` summed over both sides."""
    k, n_bins = hp.shape
    best_g = np.inf
    best_j = 0
    best_t = n_bins - 1
    for j in range(k):
        tp = 0.0
        tn = 0.0
        for b in range(n_bins):
            tp += hp[j, b]
            tn += hn[j, b]
        cp = 0.0
        cn = 0.0
        for b in range(n_bins - 1):
            cp += hp[j, b]
            cn += hn[j, b]
            rp = tp - cp
            rn = tn - cn
            g = 0.0
            if cp + cn > 0:
                g += 2 * cp * cn / (cp + cn)
            if rp + rn > 0:
                g += 2 * rp * rn / (rp + rn)
            if g < best_g:
                best_g = g
                best_j = j
                best_t = b
    return best_j, best_t, best_g


def train_tree(
    xt: np.ndarray,
    w: np.ndarray,
    y: np.ndarray,
    quant: Quantizer,
    *,
    depth: int = 2,
    frac_ftrs: float = 1.0,
    rng: np.random.Generator | None = None,
    min_weight: float = 0.01,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Train one tree of ``depth`` levels of splits on weighted samples.

    Parameters
    ----------
    xt : (F, n) uint8 ndarray, quantised features (feature-major)
    w : (n,) float64 ndarray, sample weights (sum 1)
    y : (n,) bool ndarray, True for positives
    quant : Quantizer used to make ``xt``
    depth : levels of splits (2, ACF's default; 1 = stumps)
    frac_ftrs : fraction of features tried at each node
    rng : Generator for the feature subsets
    min_weight : a node below the second level splits only when it holds at least
        this share of the weight (``binaryTreeTrain``'s ``minWeight``), so that deep
        leaves are not fitted to a handful of samples; the first two levels are not
        limited, as in the depth-2 trees (which split even pure nodes; the other
        depths leave pure nodes unsplit)

    Returns
    -------
    fids : (2**depth - 1,) int32, thrs : (2**depth - 1,) float32,
    hs : (2**depth,) float32, leaf : (n,) int8 (int16 for other depths than 2) leaf
    index of each training sample
    """
    rng = rng or np.random.default_rng(0)
    if depth == 2:
        return _train_depth2(xt, w, y, quant, frac_ftrs, rng)
    return _train_deep(xt, w, y, quant, depth, frac_ftrs, rng, min_weight)


def _pick_features(n_f: int, frac_ftrs: float, rng: np.random.Generator) -> np.ndarray:
    """The features a node tries: all, or a sorted random ``frac_ftrs`` of them."""
    if frac_ftrs >= 1:
        return np.arange(n_f, dtype=np.int64)
    k = max(1, int(round(n_f * frac_ftrs)))
    return np.sort(rng.choice(n_f, k, replace=False)).astype(np.int64)


def _leaf_values(leaf: np.ndarray, w: np.ndarray, y: np.ndarray, n_leaves: int) -> np.ndarray:
    """Real AdaBoost leaf outputs ``0.5 log(w+ / w-)``, clipped to [-4, 4]."""
    wp = np.bincount(leaf, weights=w * y, minlength=n_leaves)
    wn = np.bincount(leaf, weights=w * ~y, minlength=n_leaves)
    eps = 1e-10
    return np.clip(0.5 * np.log((wp + eps) / (wn + eps)), -4, 4).astype(np.float32)


def _train_deep(xt, w, y, quant, depth, frac_ftrs, rng, min_weight):
    """A complete tree of ``depth`` levels, grown level by level (any depth but 2)."""
    n_f, n = xt.shape
    n_nodes = 2 ** depth - 1
    fids = np.zeros(n_nodes, np.int32)
    tbin = np.full(n_nodes, quant.n_bins - 1, np.int64)  # bin > tbin goes right: never
    node = np.zeros(n, np.int64)  # the node each sample is at
    cols = np.arange(n)
    for level in range(depth):
        first = 2 ** level - 1
        for k in range(first, 2 * first + 1):
            idx = np.flatnonzero(node == k)
            wk, pk = w[idx].sum(), (w[idx] * y[idx]).sum()
            if pk <= 0 or pk >= wk or (level >= 2 and wk < min_weight):
                continue  # pure or light: no split, everything goes left
            f_node = _pick_features(n_f, frac_ftrs, rng)
            hp, hn = _histograms(xt, w, y, idx, f_node, quant.n_bins)
            j, tbin[k], _ = _split_search(hp, hn)
            fids[k] = f_node[j]
        node = 2 * node + 1 + (xt[fids[node], cols] > tbin[node])
    thrs = np.array([quant.threshold(int(f), int(t)) if t < quant.n_bins - 1 else np.inf
                     for f, t in zip(fids, tbin, strict=True)], np.float32)
    leaf = (node - n_nodes).astype(np.int16)
    return fids, thrs, _leaf_values(leaf, w, y, n_nodes + 1), leaf


def tree_depth(fids: np.ndarray) -> int:
    """Depth of trees stored complete with ``fids (..., 2**d - 1)`` node features.

    Examples
    --------
    >>> tree_depth(np.zeros((5, 3))), tree_depth(np.zeros((5, 15)))
    (2, 4)
    """
    n_nodes = int(np.shape(fids)[-1])
    d = (n_nodes + 1).bit_length() - 1
    if n_nodes < 1 or 2 ** d - 1 != n_nodes:
        raise ValueError(f"{n_nodes} nodes is not a complete binary tree (2**d - 1)")
    return d


def _train_depth2(xt, w, y, quant, frac_ftrs, rng):
    """The depth-2 tree of ACF, with histogram subtraction when all features are tried."""
    n_f = xt.shape[0]

    def pick() -> np.ndarray:
        return _pick_features(n_f, frac_ftrs, rng)

    fids = np.zeros(3, np.int32)
    tbin = np.zeros(3, np.int64)
    n = xt.shape[1]
    all_idx = np.arange(n, dtype=np.int64)
    f_root = pick()
    hp, hn = _histograms(xt, w, y, all_idx, f_root, quant.n_bins)
    j, tbin[0], _ = _split_search(hp, hn)
    fids[0] = f_root[j]
    right0 = xt[fids[0]] > tbin[0]
    if frac_ftrs >= 1:
        # histogram subtraction: count the smaller child, subtract from the parent
        small = 1 if (~right0).sum() <= right0.sum() else 2
        mask = ~right0 if small == 1 else right0
        sp, sn = _histograms(xt, w, y, all_idx[mask], f_root, quant.n_bins)
        child_h = {small: (sp, sn), 3 - small: (hp - sp, hn - sn)}
        for node in (1, 2):
            j, tbin[node], _ = _split_search(*child_h[node])
            fids[node] = f_root[j]
    else:
        for node, mask in ((1, ~right0), (2, right0)):
            f_node = pick()
            cp, cn = _histograms(xt, w, y, all_idx[mask], f_node, quant.n_bins)
            j, tbin[node], _ = _split_search(cp, cn)
            fids[node] = f_node[j]
    child = np.where(right0, xt[fids[2]] > tbin[2], xt[fids[1]] > tbin[1])
    leaf = (2 * right0 + child).astype(np.int8)
    hs = _leaf_values(leaf, w, y, 4)
    thrs = np.array([quant.threshold(int(f), int(t)) for f, t in zip(fids, tbin, strict=True)],
                    np.float32)
    return fids, thrs, hs, leaf


def tree_leaves(x: np.ndarray, fids: np.ndarray, thrs: np.ndarray) -> np.ndarray:
    """Leaf index of raw features ``x (n, F)`` in trees ``fids, thrs (T, 2**d - 1)`` -> (n, T).

    Examples
    --------
    >>> tree_leaves(np.array([[0.0, 5.0]]), np.array([[0, 1, 1]]), np.array([[1.0, 2.0, 9.0]]))
    array([[1]])
    """
    fids = np.asarray(fids)
    thrs = np.asarray(thrs)
    if fids.shape[1] == 3:
        r0 = x[:, fids[:, 0]] >= thrs[:, 0]
        c1 = x[:, fids[:, 1]] >= thrs[:, 1]
        c2 = x[:, fids[:, 2]] >= thrs[:, 2]
        return (2 * r0 + np.where(r0, c2, c1)).astype(np.int64)
    n_nodes = fids.shape[1]
    t = np.arange(fids.shape[0])[None, :]
    node = np.zeros((len(x), fids.shape[0]), np.int64)
    for _ in range(tree_depth(fids)):
        f = fids[t, node]
        node = 2 * node + 1 + (np.take_along_axis(x, f, axis=1) >= thrs[t, node])
    return node - n_nodes
