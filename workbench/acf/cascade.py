"""Soft-cascade rejection traces fitted by multiple-instance pruning.

Dollár's detector uses a constant soft cascade: a window is dropped as soon as its
running score falls to ``casc_thr`` (-1). A door whose first trees happen to vote
against it is then lost even when its final score would be among the image's
highest (the full-size reproduction's misses are mostly of this kind). A rejection
trace (Bourdev and Brandt 2005) gives a threshold per tree instead; multiple-instance
pruning (Zhang and Viola 2007) fits it so that every object keeps *at least one* of
its windows alive: an object is a bag of the pyramid windows that overlap it, the
bag's demand at tree ``t`` is the highest running score among its windows still
alive, and the threshold after ``t`` is just under the lowest demand. The trace only
*lowers* the constant threshold (the detector uses ``min(casc_thr, trace[t])``), so
the cascade keeps its early rejection of the easy background.

References
----------
.. [1] L. Bourdev, J. Brandt, "Robust object detection via soft cascade", CVPR 2005.
.. [2] C. Zhang, P. Viola, "Multiple-instance pruning for learning efficient cascade
   detectors", NIPS 2007.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from workbench.acf._kernels import window_features
from workbench.acf.boosting import BoostedTrees
from workbench.acf.regression import windows_near
from workbench.errors import WorkbenchError

__all__ = ["running_scores", "mip_trace", "fit_rejection_traces"]


def running_scores(trees: BoostedTrees, x: np.ndarray) -> np.ndarray:
    """Running scores after each tree, summed in tree order in float32 like the scan.

    Parameters
    ----------
    trees : BoostedTrees
    x : (n, F) float32 ndarray, window features

    Returns
    -------
    (n, n_weak) float32 ndarray; the last column is the window's score
    """
    x = np.asarray(x, np.float32).reshape(len(x), -1)
    return np.cumsum(trees.leaf_values(x), axis=1, dtype=np.float32)


def _prune(running: np.ndarray, starts: np.ndarray, alive: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """One pass of multiple-instance pruning over windows sorted by bag.

    ``starts`` are the first rows of the bags. Returns the trace and each bag's
    lowest demand (``inf`` for bags that are not retained).
    """
    alive = alive.copy()
    live = np.maximum.reduceat(alive, starts).astype(bool)
    trace = np.empty(running.shape[1], np.float32)
    lowest = np.full(len(starts), np.inf, np.float32)
    for t in range(running.shape[1]):
        s = np.where(alive, running[:, t], np.float32(-np.inf))
        demand = np.maximum.reduceat(s, starts)[live]
        lowest[live] = np.minimum(lowest[live], demand)
        trace[t] = np.nextafter(demand.min(), np.float32(-np.inf))
        alive &= running[:, t] > trace[t]
    return trace, lowest


def mip_trace(running: np.ndarray, bags: np.ndarray, *, recall: float = 1.0,
              final_thr: float = 0.0) -> np.ndarray:
    """Rejection trace keeping at least one window of ``recall`` of the bags.

    Parameters
    ----------
    running : (n, T) float32 ndarray, running scores of the windows
        (:func:`running_scores`)
    bags : (n,) int ndarray, the object (bag) of each window, 0-based
    recall : fraction of the retained bags to keep, in (0, 1]; the bags set aside
        are those whose best window's running score dips lowest
    final_thr : a window is a positive instance when its final score is above this;
        a bag is retained when it has one

    Returns
    -------
    (T,) float32 ndarray; a kept bag has a window whose running score is above
    ``trace[t]`` after every tree ``t``. All ``-inf`` when no bag is retained.

    Examples
    --------
    Two bags; the second's only window dips to -2 after the first tree:

    >>> running = np.array([[0.5, 1.0], [-0.5, 2.0], [-2.0, 1.5]], np.float32)
    >>> mip_trace(running, np.array([0, 0, 1])).round(3).tolist()
    [-2.0, 1.5]
    >>> mip_trace(running, np.array([0, 0, 1]), recall=0.5).round(3).tolist()
    [0.5, 1.0]
    """
    running = np.asarray(running, np.float32)
    bags = np.asarray(bags, np.int64)
    if running.ndim != 2 or bags.shape != (running.shape[0],):
        raise WorkbenchError(f"running scores must be (n, T) with one bag per row, got "
                             f"{running.shape} and {bags.shape}")
    if not 0 < recall <= 1:
        raise WorkbenchError(f"casc_recall must be in (0, 1], got {recall}")
    if running.shape[1] == 0:
        return np.zeros(0, np.float32)
    alive = running[:, -1] > final_thr
    if not alive.any():
        return np.full(running.shape[1], -np.inf, np.float32)
    order = np.argsort(bags, kind="stable")
    running, bag, alive = running[order], bags[order], alive[order]
    starts = np.r_[0, np.nonzero(np.diff(bag))[0] + 1]
    trace, lowest = _prune(running, starts, alive)
    retained = np.nonzero(np.isfinite(lowest))[0]
    n_drop = len(retained) - int(np.ceil(recall * len(retained)))
    if n_drop > 0:
        drop = np.zeros(len(starts), bool)
        drop[retained[np.argsort(lowest[retained], kind="stable")[:n_drop]]] = True
        trace, _ = _prune(running, starts, alive & ~np.repeat(drop, np.diff(np.r_[starts,
                                                                                  len(bag)])))
    return trace


def _bag_windows(pyr: Any, model: Any, boxes: np.ndarray, *, min_iou: float,
                 n_per_box: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Running scores of a model's pyramid windows over each box: the best per box."""
    _, where, bi = windows_near(pyr, model.spec, boxes, min_iou=min_iou,
                                n_per_box=16 * n_per_box, rng=rng)
    if len(where) == 0:
        return np.zeros((0, model.trees.n_weak), np.float32), np.zeros(0, np.int64)
    sh = pyr.shrink
    mh, mw = model.spec.model_ds_pad[0] // sh, model.spec.model_ds_pad[1] // sh
    feats = np.empty((len(where), pyr.data[0].shape[0] * mh * mw), np.float32)
    for lev in np.unique(where[:, 0]):
        sel = np.nonzero(where[:, 0] == lev)[0]
        feats[sel] = window_features(np.ascontiguousarray(pyr.data[lev], np.float32),
                                     where[sel, 1], where[sel, 2], mh, mw)
    run = running_scores(model.trees, feats)
    keep = []
    for j in np.unique(bi):  # the windows a detection would come from: the best scores
        idx = np.nonzero(bi == j)[0]
        keep.append(idx[np.argsort(-run[idx, -1], kind="stable")[:n_per_box]])
    k = np.concatenate(keep)
    return run[k], bi[k]


def fit_rejection_traces(detector: Any, images: Any, gts: Any, indices: Any, *, recall: float,
                         min_iou: float = 0.5, n_per_box: int = 8,
                         rng: np.random.Generator | int | None = 0) -> Any:
    """A rejection trace for every aspect model, from the training images' pyramids.

    Each training box is a bag of the windows of the detector's own pyramid
    (approximated levels and window grid included) that overlap it by ``min_iou``;
    its ``n_per_box`` best-scoring windows enter :func:`mip_trace` of every aspect
    model of its class: a box is found when any model keeps a window of it, so each
    model keeps the boxes it scores above 0 (restricting a model to the boxes of its
    own aspect was measured and lost recall, docs/acf.md). Fitting on the
    pyramid rather than on the cropped positives matters: the crops are aligned with
    their boxes and computed exactly, and their running scores hardly ever dip.

    Parameters
    ----------
    detector : Detector, trained
    images : object with ``map(fn, indices)`` calling ``fn(i, image, extra)``
    gts : sequence whose item ``i`` has ``pos[label]``, (m, 4) training boxes
    indices : images with positives
    recall : fraction of the boxes to keep (``AcfOptions.casc_recall``)
    min_iou, n_per_box : the bag of a box
    rng : seed or Generator (sampling of the windows of large boxes)

    Returns
    -------
    Detector whose models carry ``rejection``; ``metadata["rejection"]`` records the
    number of bags per model and the trace's lowest value
    """
    gen = np.random.default_rng(rng)
    indices = [int(i) for i in indices]
    seeds = dict(zip(indices, gen.integers(0, 2**31, len(indices)).tolist(), strict=True))
    models = detector.models

    def job(i: int, img: np.ndarray, ex: np.ndarray | None) -> list[Any]:
        pyr = detector.pyramid(img, ex)
        r = np.random.default_rng(seeds[i])
        out = []
        for m in models:
            gt = np.asarray(gts[i].pos.get(m.spec.label, np.zeros((0, 4))), float).reshape(-1, 4)
            run, bi = (_bag_windows(pyr, m, gt, min_iou=min_iou, n_per_box=n_per_box, rng=r)
                       if len(gt) else (None, None))
            out.append((run, bi, len(gt)))
        return out

    parts: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in models]
    n_seen = np.zeros(len(models), np.int64)  # boxes so far: bag ids unique over images
    for res in images.map(job, indices):
        for k, (run, bi, n_gt) in enumerate(res):
            if run is not None and len(bi):
                parts[k].append((run, bi + n_seen[k]))
            n_seen[k] += n_gt
    new, report = [], []
    for k, m in enumerate(models):
        if not parts[k]:
            new.append(replace(m, rejection=None))
            report.append({"bags": 0})
            continue
        run = np.concatenate([p[0] for p in parts[k]])
        bags = np.concatenate([p[1] for p in parts[k]])
        trace = mip_trace(run, bags, recall=recall)
        new.append(replace(m, rejection=trace))
        report.append({"boxes": int(n_seen[k]), "bags": int(len(np.unique(bags))),
                       "retained": int(len(np.unique(bags[run[:, -1] > 0]))),
                       "lowest": round(float(trace.min()), 3)})
    out = replace(detector, models=new)
    out.metadata["rejection"] = {"recall": recall, "min_iou": min_iou, "n_per_box": n_per_box,
                                 "models": report}
    return out
