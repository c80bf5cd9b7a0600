"""Real AdaBoost over decision trees, and the boosted classifier (``adaBoostTrain``).

References
----------
.. [1] J. Friedman, T. Hastie, R. Tibshirani, "Additive logistic regression: a
   statistical view of boosting", Annals of Statistics 28(2), 2000.
.. [2] P. Dollár, R. Appel, S. Belongie, P. Perona, "Fast Feature Pyramids for
   Object Detection", IEEE TPAMI 36(8), 2014 (the soft cascade of section 5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.acf.trees import fit_quantizer, train_tree, tree_depth, tree_leaves
from workbench.errors import WorkbenchError

__all__ = ["BoostedTrees", "train_boosted"]


@dataclass
class BoostedTrees:
    """A sum of trees ``H(x) = sum_t hs[t, leaf_t(x)]``, complete trees of depth ``d``.

    Attributes
    ----------
    fids : (T, 2**d - 1) int32, node feature indices into the flattened (C, h, w)
        window, in heap order (:mod:`workbench.acf.trees`; (T, 3) for depth 2)
    thrs : (T, 2**d - 1) float32, node thresholds (``x < thr`` goes left)
    hs : (T, 2**d) float32, leaf values
    losses : (T,) float64, training exponential loss after each tree
    """

    fids: np.ndarray
    thrs: np.ndarray
    hs: np.ndarray
    losses: np.ndarray

    @property
    def n_weak(self) -> int:
        return int(self.fids.shape[0])

    @property
    def depth(self) -> int:
        return tree_depth(self.fids)

    def leaf_values(self, x: np.ndarray) -> np.ndarray:
        """Each tree's leaf value for raw features ``x (n, F)`` -> (n, n_weak)."""
        leaves = tree_leaves(x, self.fids, self.thrs)
        return self.hs[np.arange(self.n_weak)[None, :], leaves]

    def scores(self, x: np.ndarray) -> np.ndarray:
        """Full (no cascade) scores of raw features ``x (n, F)`` -> (n,)."""
        return self.leaf_values(x).sum(axis=1)


def train_boosted(
    x_pos: np.ndarray,
    x_neg: np.ndarray,
    *,
    n_weak: int,
    depth: int = 2,
    n_bins: int = 256,
    frac_ftrs: float = 1.0,
    rng: int | np.random.Generator | None = 0,
    min_loss: float = 1e-40,
) -> BoostedTrees:
    """Real AdaBoost of ``n_weak`` trees of ``depth`` levels (2, ACF's default).

    Parameters
    ----------
    x_pos : (n_pos, F) float32 ndarray, positive windows' features
    x_neg : (n_neg, F) float32 ndarray, negative windows' features
    n_weak : number of trees
    depth : tree depth (``pTree.maxDepth``)
    n_bins, frac_ftrs : quantisation bins and fraction of features per node
    rng : seed or Generator for the feature subsets

    Returns
    -------
    BoostedTrees (stops early when the loss falls under ``min_loss``)

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> pos = rng.normal(1.0, 1.0, (200, 5)); neg = rng.normal(-1.0, 1.0, (200, 5))
    >>> clf = train_boosted(pos, neg, n_weak=8)
    >>> bool((clf.scores(pos) > 0).mean() > 0.9 and (clf.scores(neg) < 0).mean() > 0.9)
    True
    """
    x_pos = np.asarray(x_pos, np.float32)
    x_neg = np.asarray(x_neg, np.float32)
    if x_pos.ndim != 2 or x_neg.ndim != 2 or x_pos.shape[1] != x_neg.shape[1]:
        raise WorkbenchError(f"x_pos and x_neg must be (n, F) with the same F, got "
                             f"{x_pos.shape} and {x_neg.shape}")
    if len(x_pos) == 0 or len(x_neg) == 0:
        raise WorkbenchError(f"boosting needs positives and negatives, got {len(x_pos)} "
                             f"positives and {len(x_neg)} negatives")
    gen = np.random.default_rng(rng)
    x = np.concatenate([x_pos, x_neg])
    y = np.r_[np.ones(len(x_pos), bool), np.zeros(len(x_neg), bool)]
    quant = fit_quantizer(x, n_bins)
    xt = quant(x)
    w0 = np.where(y, 0.5 / len(x_pos), 0.5 / len(x_neg))
    ys = np.where(y, 1.0, -1.0)
    h = np.zeros(len(x))
    fids, thrs, hs, losses = [], [], [], []
    w = w0.copy()
    for _ in range(n_weak):
        f, t, leaf_vals, leaf = train_tree(xt, w, y, quant, depth=depth, frac_ftrs=frac_ftrs,
                                          rng=gen)
        h += leaf_vals[leaf]
        w = w0 * np.exp(-ys * h)
        loss = float(w.sum())
        w /= loss
        fids.append(f)
        thrs.append(t)
        hs.append(leaf_vals)
        losses.append(loss)
        if loss < min_loss:
            break
    return BoostedTrees(np.array(fids, np.int32), np.array(thrs, np.float32),
                        np.array(hs, np.float32), np.array(losses))
