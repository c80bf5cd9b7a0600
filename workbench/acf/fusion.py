"""Fusing the detections of an ensemble's members (:attr:`AcfOptions.n_ensemble`).

A pooled ensemble (:func:`workbench.acf.train.pooled_detector`) holds the aspect
models of several boosted classifiers trained on the same boxes with different
random streams. Two ways to turn their windows into one set of boxes:

``pool``
    greedy NMS over every member's windows at once: a box's confidence is that of
    the best window of *any* member (the ninth session's ensemble). A false
    positive that one member scores high survives, whatever the others say.
``mean``
    each member's windows are suppressed on their own (NMS as for one detector);
    then every member box gets the *mean over the members* of each member's best
    confidence among its boxes that overlap it (IoU >= ``match_iou``; a member with
    no such box adds 0), and NMS runs over those fused confidences. This is score
    averaging, the usual way to combine classifiers of one kind (the ensemble's
    members vote); with boxes it is the score rule of weighted boxes fusion
    (Solovyev et al. 2021, "Weighted boxes fusion", divided by the number of
    models) with each box kept where its member put it.

With one member both give the detector's own boxes and confidences.
"""

from __future__ import annotations

import numpy as np

from workbench.errors import WorkbenchError
from workbench.metrics.boxes import iou_matrix

__all__ = ["FUSIONS", "fuse_members"]

FUSIONS = ("pool", "mean")


def fuse_members(boxes_xywh: np.ndarray, scores: np.ndarray, member: np.ndarray,
                 n_members: int, *, fusion: str = "mean", overlap: float = 0.65,
                 max_keep: int | None = None,
                 match_iou: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """The boxes an ensemble keeps from its members' windows of one class.

    Parameters
    ----------
    boxes_xywh : (n, 4) ndarray, the windows of every member (image pixels)
    scores : (n,) ndarray, their calibrated confidences in [0, 1]
    member : (n,) int ndarray, the member (0 .. n_members - 1) each window is from
    n_members : int, the ensemble's size (members without windows count too)
    fusion : ``"pool"`` or ``"mean"`` (module docstring)
    overlap : the greedy NMS overlap over the smaller area (``AcfOptions.nms_overlap``)
    max_keep : at most this many boxes per member and in the end (None: all)
    match_iou : ``mean``: the IoU at which another member's box supports a box

    Returns
    -------
    keep : (k,) int ndarray, indices into ``boxes_xywh`` of the kept boxes, best first
    fused : (k,) float ndarray, their confidences (``pool``: their own)

    Examples
    --------
    Two members agree on the left box; member 1 alone puts a slightly higher one on
    the right. Pooling ranks the right one first, the mean ranks the agreed one first:

    >>> b = np.array([[0, 0, 10, 20], [1, 0, 10, 20], [50, 0, 10, 20]], float)
    >>> s, m = np.array([0.6, 0.6, 0.7]), np.array([0, 1, 1])
    >>> fuse_members(b, s, m, 2, fusion="pool")[0].tolist()
    [2, 0]
    >>> keep, fused = fuse_members(b, s, m, 2, fusion="mean")
    >>> keep.tolist(), fused.round(2).tolist()
    ([0, 2], [0.6, 0.35])
    """
    from workbench.acf.detect import nms

    if fusion not in FUSIONS:
        raise WorkbenchError(f"fusion must be one of {FUSIONS}, got {fusion!r}")
    if n_members < 1:
        raise WorkbenchError(f"an ensemble has at least one member, got n_members={n_members}")
    b = np.asarray(boxes_xywh, float).reshape(-1, 4)
    p = np.asarray(scores, float).reshape(-1)
    member = np.asarray(member, np.int64).reshape(-1)
    if not (len(b) == len(p) == len(member)):
        raise WorkbenchError(f"fuse_members needs one score and member per box, got "
                             f"{len(b)} boxes, {len(p)} scores, {len(member)} members")
    if len(member) and (member.min() < 0 or member.max() >= n_members):
        raise WorkbenchError(f"member indices must be in 0..{n_members - 1}, got "
                             f"{member.min()}..{member.max()}")
    if fusion == "pool" or n_members == 1:
        keep = nms(b, p, overlap=overlap, max_keep=max_keep)
        return keep, p[keep]
    cand = np.concatenate([np.nonzero(member == m)[0][
        nms(b[member == m], p[member == m], overlap=overlap, max_keep=max_keep)]
        for m in range(n_members)]).astype(np.int64)
    if len(cand) == 0:
        return cand, np.zeros(0)
    iou = iou_matrix(b[cand], b[cand])
    pc, mc = p[cand], member[cand]
    support = np.zeros((len(cand), n_members))
    for m in range(n_members):
        of_m = mc == m
        support[:, m] = np.max(np.where(iou[:, of_m] >= match_iou, pc[of_m][None, :], 0.0),
                               axis=1, initial=0.0)
    own = np.arange(len(cand))
    support[own, mc] = np.maximum(support[own, mc], pc)  # a box supports itself
    fused = support.sum(axis=1) / n_members
    order = nms(b[cand], fused, overlap=overlap, max_keep=max_keep)
    return cand[order], fused[order]
