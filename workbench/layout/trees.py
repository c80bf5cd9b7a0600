"""Boosted decision trees as plain arrays, evaluated with numpy.

scikit-learn's :class:`~sklearn.ensemble.GradientBoostingClassifier` is used to
*fit*; its trees (``estimator.tree_.children_left/right, feature, threshold,
value``) are exported to flat arrays so a model file is ``.npz`` + JSON and
loading it runs no code (no pickle). Prediction walks all trees at once,
vectorised over samples and trees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BoostedTrees"]


@dataclass
class BoostedTrees:
    """A multi-class gradient-boosted tree ensemble in array form.

    Attributes
    ----------
    left, right : (M,) int32 ndarray
        Child node indices into the concatenated node arrays (-1 at leaves).
    feature : (M,) int32 ndarray
        Split feature per node (-2 at leaves).
    threshold : (M,) float64 ndarray
        Go left when ``x[feature] <= threshold``.
    value : (M,) float64 ndarray
        Leaf output (raw score increment, already multiplied by the learning rate).
    roots : (T,) int32 ndarray
        Root node of each tree.
    tree_class : (T,) int32 ndarray
        The class column each tree adds to.
    init : (K,) float64 ndarray
        Initial raw score per class.
    classes : (K,) int64 ndarray
        Class labels in column order.
    max_depth : int
        Depth bound used for the fixed number of descent steps.
    """

    left: np.ndarray
    right: np.ndarray
    feature: np.ndarray
    threshold: np.ndarray
    value: np.ndarray
    roots: np.ndarray
    tree_class: np.ndarray
    init: np.ndarray
    classes: np.ndarray
    max_depth: int

    @classmethod
    def from_sklearn(cls, clf) -> BoostedTrees:
        """Export a fitted multi-class ``GradientBoostingClassifier`` (K > 2 classes)."""
        est = clf.estimators_
        if est.shape[1] < 3:
            raise ValueError("BoostedTrees.from_sklearn needs at least 3 classes")
        lr = float(clf.learning_rate)
        parts = {k: [] for k in ("left", "right", "feature", "threshold", "value")}
        roots, tree_class, offset, depth = [], [], 0, 0
        for i in range(est.shape[0]):
            for k in range(est.shape[1]):
                t = est[i, k].tree_
                n = t.node_count
                leaf = t.children_left == -1
                parts["left"].append(np.where(leaf, -1, t.children_left + offset))
                parts["right"].append(np.where(leaf, -1, t.children_right + offset))
                parts["feature"].append(t.feature)
                parts["threshold"].append(t.threshold)
                parts["value"].append(lr * t.value[:, 0, 0])
                roots.append(offset)
                tree_class.append(k)
                offset += n
                depth = max(depth, int(t.max_depth))
        arr = {k: np.concatenate(v) for k, v in parts.items()}
        out = cls(
            left=arr["left"].astype(np.int32), right=arr["right"].astype(np.int32),
            feature=arr["feature"].astype(np.int32), threshold=arr["threshold"].astype(np.float64),
            value=arr["value"].astype(np.float64), roots=np.array(roots, np.int32),
            tree_class=np.array(tree_class, np.int32), init=np.zeros(est.shape[1]),
            classes=np.asarray(clf.classes_).astype(np.int64), max_depth=depth,
        )
        # the initial raw prediction: decision_function minus the trees, at one point
        x0 = np.zeros((1, clf.n_features_in_))
        out.init = clf.decision_function(x0)[0] - out._tree_sum(x0)[0]
        return out

    def _tree_sum(self, x: np.ndarray) -> np.ndarray:
        n = x.shape[0]
        node = np.broadcast_to(self.roots, (n, len(self.roots))).copy()
        rows = np.arange(n)[:, None]
        for _ in range(self.max_depth):
            f = self.feature[node]
            leaf = self.left[node] < 0
            go_left = x[rows, np.where(leaf, 0, f)] <= self.threshold[node]
            nxt = np.where(go_left, self.left[node], self.right[node])
            node = np.where(leaf, node, nxt)
        leaf_val = self.value[node]  # (n, T)
        k = len(self.classes)
        out = np.zeros((n, k))
        for c in range(k):
            out[:, c] = leaf_val[:, self.tree_class == c].sum(axis=1)
        return out

    def decision_function(self, x: np.ndarray) -> np.ndarray:
        """Raw scores ``(n, K)`` of samples ``x`` ``(n, n_features)``."""
        # sklearn compares float32 features against its thresholds; do the same
        x = np.asarray(x, dtype=np.float32).astype(np.float64)
        return self.init[None, :] + self._tree_sum(x)

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        """Class probabilities ``(n, K)`` (softmax of the raw scores), columns as ``classes``."""
        raw = self.decision_function(x)
        raw = raw - raw.max(axis=1, keepdims=True)
        p = np.exp(raw)
        return p / p.sum(axis=1, keepdims=True)

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Arrays for an ``.npz`` file, keys prefixed with ``prefix``."""
        names = ("left", "right", "feature", "threshold", "value", "roots", "tree_class",
                 "init", "classes")
        out = {f"{prefix}{k}": getattr(self, k) for k in names}
        out[f"{prefix}max_depth"] = np.array(self.max_depth)
        return out

    @classmethod
    def from_arrays(cls, arrays, prefix: str) -> BoostedTrees:
        """Inverse of :meth:`to_arrays`."""
        names = ("left", "right", "feature", "threshold", "value", "roots", "tree_class",
                 "init", "classes")
        kw = {k: np.asarray(arrays[f"{prefix}{k}"]) for k in names}
        return cls(**kw, max_depth=int(arrays[f"{prefix}max_depth"]))
