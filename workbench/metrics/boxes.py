"""Detection metrics: IoU matching, average precision (three interpolations),
precision-recall and miss-rate/FPPI curves, log-average miss rate.

Matching (per image and class)
    Detections are visited by descending score (ties keep their input order, a
    stable sort). Each takes the still-unmatched ground-truth box of highest IoU
    if that IoU is >= ``iou`` (a true positive); otherwise, if it overlaps an
    *ignore* box by >= ``iou`` of its own area (intersection over the detection's
    area, as Dollár's ``bbGt`` and COCO's crowd boxes), it is ignored: neither a
    true nor a false positive, and an ignore box can absorb many detections;
    otherwise it is a false positive. Ignore boxes do not count as ground truth.
    This is pycocotools' ``COCOeval.evaluateImg`` at one IoU threshold with
    unlimited detections per image, ``bbGt('evalRes')`` with ``mul=0``, and
    (without ignore regions) MATLAB's ``assignDetectionsToGroundTruth``: the
    first maximum IoU wins, a matched box is removed from consideration.

Ranking
    All detections of a class are concatenated in image order (each image's
    sorted by score) and stably sorted by descending score, giving cumulative
    true- and false-positive counts ``TP_k, FP_k`` over the ``k`` best.
    ``precision_k = TP_k / k``, ``recall_k = TP_k / n_gt``,
    ``fppi_k = FP_k / n_images``, ``miss_rate_k = 1 - recall_k``.

Average precision
    ``ap_voc``: PASCAL VOC 2010+ all-point AP, the area under the precision
    envelope (``p(r) = max precision at recall >= r``).
    ``ap_coco``: COCO's 101-point AP: the envelope sampled at recall
    0, 0.01, ..., 1 (first rank whose recall reaches each point; 0 beyond the
    last), averaged. Equal to pycocotools' AP at IoU 0.5, area "all".
    ``ap_matlab``: what MATLAB's ``evaluateDetectionPrecision`` returns
    (``vision.internal.detector.detectorPrecisionRecall``): the *non-interpolated*
    sum of precision at each true positive divided by the number of ground-truth
    boxes, ``sum_k precision_k [k is TP] / n_gt``; 0 when there are no detections.

Log-average miss rate (Dollár et al. 2012)
    Nine reference points ``f = 10^-2, 10^-1.75, ..., 10^0`` FPPI; at each, the
    recall of the largest rank whose FPPI is <= f (recall 0 if none).
    ``lamr``: ``bbGt``'s ``exp(mean(log(max(1e-10, 1 - recall))))``.
    ``lamr_matlab``: MATLAB's ``evaluateDetectionMissRate``
    (``detectorMissRateFalsePositivesPerImage``): the same samples without the
    1e-10 floor, so any reference point with miss rate 0 gives 0; with no
    detections it is 1 (releases since 2020; the 2016 code returned 0).

Classes without ground truth give NaN for AP and LAMR.

References
----------
M. Everingham et al., "The PASCAL Visual Object Classes Challenge", IJCV 2010.
T.-Y. Lin et al., "Microsoft COCO: Common Objects in Context", ECCV 2014.
P. Dollár, C. Wojek, B. Schiele, P. Perona, "Pedestrian Detection: An
Evaluation of the State of the Art", PAMI 34(4), 2012.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.annotation import Box
from workbench.errors import WorkbenchError

__all__ = [
    "DetectionEval",
    "ImageMatch",
    "iou_matrix",
    "match_image",
    "evaluate_detections",
    "evaluate_class",
    "ap_voc",
    "ap_coco",
    "ap_matlab",
    "log_average_miss_rate",
    "FPPI_REFERENCE",
]

#: The nine FPPI reference points of the log-average miss rate, 10^-2 .. 10^0.
FPPI_REFERENCE: np.ndarray = 10.0 ** np.arange(-2.0, 0.001, 0.25)


def iou_matrix(a: np.ndarray, b: np.ndarray, *, ioa: bool = False) -> np.ndarray:
    """Pairwise intersection over union of boxes.

    Parameters
    ----------
    a : (N, 4) ndarray
        Boxes ``(x, y, w, h)`` in pixels.
    b : (M, 4) ndarray
        Boxes ``(x, y, w, h)`` in pixels.
    ioa : bool
        Divide by the area of the ``a`` box instead of the union (intersection
        over area, used for ignore regions).

    Returns
    -------
    (N, M) ndarray

    Examples
    --------
    >>> iou_matrix(np.array([[0, 0, 2, 2]]), np.array([[1, 0, 2, 2], [5, 5, 1, 1]]))
    array([[0.33333333, 0.        ]])
    """
    a = np.asarray(a, float).reshape(-1, 4)
    b = np.asarray(b, float).reshape(-1, 4)
    ax0, ay0, ax1, ay1 = a[:, 0:1], a[:, 1:2], a[:, 0:1] + a[:, 2:3], a[:, 1:2] + a[:, 3:4]
    bx0, by0, bx1, by1 = b[:, 0], b[:, 1], b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    iw = np.clip(np.minimum(ax1, bx1) - np.maximum(ax0, bx0), 0, None)
    ih = np.clip(np.minimum(ay1, by1) - np.maximum(ay0, by0), 0, None)
    inter = iw * ih
    area_a = a[:, 2:3] * a[:, 3:4]
    denom = area_a if ioa else area_a + (b[:, 2] * b[:, 3])[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(denom > 0, inter / np.where(denom > 0, denom, 1), 0.0)
    return out


@dataclass
class ImageMatch:
    """Matching of one image's detections of one class.

    Attributes
    ----------
    order : (D,) int ndarray
        Detection indices by descending score (stable).
    status : (D,) int ndarray
        Per detection in input order: 1 true positive, 0 false positive,
        -1 ignored (matched an ignore region).
    matched_gt : (D,) int ndarray
        Index of the matched ground-truth box (into the input list), or -1.
    n_gt : int
        Number of non-ignore ground-truth boxes.
    """

    order: np.ndarray
    status: np.ndarray
    matched_gt: np.ndarray
    n_gt: int


def match_image(detections: Sequence[Box], ground_truth: Sequence[Box], *,
                iou: float = 0.5) -> ImageMatch:
    """Greedy matching of one image's detections to its ground truth (one class).

    Parameters
    ----------
    detections : sequence of Box
        With scores.
    ground_truth : sequence of Box
        ``ignore=True`` boxes are ignore regions.
    iou : float
        Overlap threshold in (0, 1].

    Returns
    -------
    ImageMatch

    Examples
    --------
    >>> gt = [Box(0, 0, 10, 10, "door")]
    >>> dt = [Box(0, 0, 10, 10, "door", score=0.5), Box(1, 0, 10, 10, "door", score=0.9)]
    >>> match_image(dt, gt).status.tolist()
    [0, 1]
    """
    if not 0 < iou <= 1:
        raise WorkbenchError(f"`iou` must be in (0, 1], got {iou}")
    scores = np.array([_score(d) for d in detections], float)
    order = np.argsort(-scores, kind="stable")
    status = np.zeros(len(detections), int)
    matched = -np.ones(len(detections), int)
    gt_xywh = np.array([g.xywh for g in ground_truth], float).reshape(-1, 4)
    ign = np.array([g.ignore for g in ground_truth], bool)
    dt_xywh = np.array([d.xywh for d in detections], float).reshape(-1, 4)
    n_gt = int((~ign).sum())
    if len(detections) == 0:
        return ImageMatch(order, status, matched, n_gt)
    ious = iou_matrix(dt_xywh, gt_xywh)
    ioas = iou_matrix(dt_xywh, gt_xywh, ioa=True)
    taken = np.zeros(len(ground_truth), bool)
    real = np.flatnonzero(~ign)
    ignore_idx = np.flatnonzero(ign)
    for d in order:
        if real.size:
            free = real[~taken[real]]
            if free.size:
                v = ious[d, free]
                k = int(np.argmax(v))
                if v[k] >= iou:
                    taken[free[k]] = True
                    status[d] = 1
                    matched[d] = free[k]
                    continue
        if ignore_idx.size:
            v = ioas[d, ignore_idx]
            k = int(np.argmax(v))
            if v[k] >= iou:
                status[d] = -1
                matched[d] = ignore_idx[k]
                continue
        status[d] = 0
    return ImageMatch(order, status, matched, n_gt)


def _score(b: Box) -> float:
    if b.score is None:
        raise WorkbenchError(f"detection {b.label!r} at {b.xywh} has no score; detections "
                             "need a confidence score")
    if not np.isfinite(b.score):
        raise WorkbenchError(f"detection score must be finite, got {b.score}")
    return float(b.score)


# ---------------------------------------------------------------------------
# AP and LAMR from ranked true/false positives


def ap_voc(precision: np.ndarray, recall: np.ndarray) -> float:
    """All-point interpolated AP (PASCAL VOC 2010+): area under the precision envelope.

    Parameters
    ----------
    precision, recall : (K,) ndarray
        At each rank of the score-sorted detections.

    Examples
    --------
    >>> round(ap_voc(np.array([1.0, 0.5, 2 / 3]), np.array([0.5, 0.5, 1.0])), 4)
    0.8333
    """
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    i = np.flatnonzero(mrec[1:] != mrec[:-1])
    return float(np.sum((mrec[i + 1] - mrec[i]) * mpre[i + 1]))


def ap_coco(precision: np.ndarray, recall: np.ndarray, *, n_points: int = 101) -> float:
    """COCO's 101-point interpolated AP (``COCOeval.accumulate``).

    Examples
    --------
    >>> round(ap_coco(np.array([1.0, 0.5, 2 / 3]), np.array([0.5, 0.5, 1.0])), 4)
    0.835
    """
    if len(precision) == 0:
        return 0.0
    env = np.maximum.accumulate(np.asarray(precision, float)[::-1])[::-1]
    thr = np.linspace(0.0, 1.0, n_points)
    idx = np.searchsorted(recall, thr, side="left")
    q = np.where(idx < len(env), env[np.minimum(idx, len(env) - 1)], 0.0)
    return float(q.mean())


def ap_matlab(tp: np.ndarray, n_gt: int) -> float:
    """MATLAB ``evaluateDetectionPrecision``: sum of precision at each TP over ``n_gt``.

    Parameters
    ----------
    tp : (K,) bool ndarray
        True positive flags of the ranked detections (ignored ones removed).
    n_gt : int

    Examples
    --------
    >>> round(ap_matlab(np.array([True, False, True]), 2), 4)
    0.8333
    """
    tp = np.asarray(tp, bool)
    if n_gt <= 0 or tp.size == 0:
        return 0.0
    prec = np.cumsum(tp) / np.arange(1, tp.size + 1)
    return float(prec[tp].sum() / n_gt)


def log_average_miss_rate(fppi: np.ndarray, recall: np.ndarray, *, floor: float = 1e-10,
                          reference: np.ndarray = FPPI_REFERENCE) -> float:
    """Log-average miss rate over FPPI reference points (``bbGt`` semantics).

    Parameters
    ----------
    fppi, recall : (K,) ndarray
        At each rank; fppi non-decreasing.
    floor : float
        Lower bound of the miss rate before the log (``bbGt``: 1e-10; MATLAB: 0).
    reference : (R,) ndarray
        FPPI points (default the nine of :data:`FPPI_REFERENCE`).

    Returns
    -------
    float
        ``exp(mean(log(max(floor, 1 - recall_at_ref))))``; 0 when ``floor`` is 0
        and some miss rate is 0.

    Examples
    --------
    >>> log_average_miss_rate(np.array([0.0]), np.array([0.5]))
    0.5
    >>> log_average_miss_rate(np.array([2.0]), np.array([1.0]))
    1.0
    >>> log_average_miss_rate(np.array([0.0, 0.5]), np.array([0.5, 1.0]), floor=0.0)
    0.0
    """
    f = np.concatenate([[-np.inf], np.asarray(fppi, float)])
    r = np.concatenate([[0.0], np.asarray(recall, float)])
    j = np.searchsorted(f, reference, side="right") - 1
    miss = 1.0 - r[j]
    if floor > 0:
        return float(np.exp(np.mean(np.log(np.maximum(floor, miss)))))
    miss = np.where(miss <= 0, 0.0, miss)
    if np.any(miss == 0):
        return 0.0
    return float(np.exp(np.mean(np.log(miss))))


# ---------------------------------------------------------------------------
# whole evaluations


@dataclass
class DetectionEval:
    """Detection quality of one class over a data set.

    Attributes
    ----------
    label : str
    ap_voc, ap_coco, ap_matlab : float
        Average precision, three interpolations (see the module docstring);
        NaN without ground truth.
    lamr, lamr_matlab : float
        Log-average miss rate, ``bbGt`` and MATLAB variants; NaN without ground truth.
    precision, recall : (K,) ndarray
        At each rank of the K non-ignored detections, by descending score.
    fppi, miss_rate : (K,) ndarray
        False positives per image and ``1 - recall`` at each rank.
    scores : (K,) ndarray
        Score of each ranked detection (the threshold of that curve point).
    tp : (K,) bool ndarray
        Whether each ranked detection is a true positive.
    n_images, n_gt, n_det, n_ignored : int
        Images, non-ignore ground-truth boxes, ranked detections, detections
        that fell in ignore regions.
    iou : float
        The matching threshold.
    image : (K,) int ndarray
        Index of the image of each ranked detection.
    gt_per_image : (N,) int ndarray
        Non-ignore ground-truth boxes of each of the N images.
    counted : (N,) bool ndarray
        Whether each image counts in the false positives per image (it labels the class).

    The last three are what resampling the test images needs
    (:mod:`workbench.metrics.bootstrap`): each ranked detection keeps its rank, and
    an image drawn twice counts its detections and boxes twice.
    """

    label: str
    ap_voc: float
    ap_coco: float
    ap_matlab: float
    lamr: float
    lamr_matlab: float
    precision: np.ndarray
    recall: np.ndarray
    fppi: np.ndarray
    miss_rate: np.ndarray
    n_images: int
    n_gt: int
    n_det: int
    scores: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tp: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    n_ignored: int = 0
    iou: float = 0.5
    image: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    gt_per_image: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    counted: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    def ap_interval(self, *, level: float = 0.95, n_boot: int = 1000,
                    seed: int = 0) -> tuple[float, float]:
        """Percentile interval of ``ap_voc`` over draws of the test images
        (:func:`workbench.metrics.bootstrap.ap_interval`); NaN without ground truth."""
        from workbench.metrics.bootstrap import RankedMatches, ap_interval  # imports this module

        if self.n_gt == 0 or len(self.gt_per_image) == 0:
            return float("nan"), float("nan")
        return ap_interval([RankedMatches.of(self)], n_boot=n_boot, level=level, seed=seed)

    def summary(self) -> dict[str, Any]:
        """The scalar figures as a JSON-ready dict (NaN -> None), with ``ap_voc_95``:
        the 95 % bootstrap interval of ``ap_voc`` over the test images."""
        def num(v: float) -> float | None:
            return None if not np.isfinite(v) else round(float(v), 6)

        lo, hi = self.ap_interval()

        return {"label": self.label, "ap_voc": num(self.ap_voc), "ap_coco": num(self.ap_coco),
                "ap_matlab": num(self.ap_matlab), "lamr": num(self.lamr),
                "lamr_matlab": num(self.lamr_matlab), "n_images": self.n_images,
                "n_gt": self.n_gt, "n_det": self.n_det, "n_ignored": self.n_ignored,
                "iou": self.iou,
                "ap_voc_95": None if not np.isfinite(lo) else [num(lo), num(hi)]}


def evaluate_class(predictions: Sequence[Sequence[Box]], ground_truth: Sequence[Sequence[Box]],
                   label: str, *, iou: float = 0.5) -> DetectionEval:
    """Evaluate one class; boxes of other classes are skipped (see :func:`evaluate_detections`).

    An image whose ground truth holds an ignore box of the class marked
    ``extra["unlabelled"]`` (the image does not label the class) is not counted
    in the false positives per image.
    """
    counted = np.array([not any(b.label == label and b.ignore and b.extra.get("unlabelled")
                                for b in gts) for gts in ground_truth], bool)
    n_images = int(counted.sum())
    status_all, score_all, image_all, gt_per_image = [], [], [], []
    for k, (dts, gts) in enumerate(zip(predictions, ground_truth)):
        d = [b for b in dts if b.label == label]
        g = [b for b in gts if b.label == label]
        m = match_image(d, g, iou=iou)
        gt_per_image.append(m.n_gt)
        status_all.append(m.status[m.order])
        score_all.append(np.array([d[i].score for i in m.order], float))
        image_all.append(np.full(len(d), k, int))
    n_gt = int(sum(gt_per_image))
    status = np.concatenate(status_all) if status_all else np.zeros(0, int)
    scores = np.concatenate(score_all) if score_all else np.zeros(0)
    image = np.concatenate(image_all) if image_all else np.zeros(0, int)
    rank = np.argsort(-scores, kind="stable")
    status, scores, image = status[rank], scores[rank], image[rank]
    n_ignored = int((status == -1).sum())
    keep = status != -1
    tp = status[keep] == 1
    scores, image = scores[keep], image[keep]
    ctp = np.cumsum(tp)
    cfp = np.cumsum(~tp)
    k = np.arange(1, tp.size + 1)
    precision = ctp / np.maximum(k, 1)
    fppi = cfp / max(n_images, 1)
    if n_gt > 0:
        recall = ctp / n_gt
        a_voc, a_coco, a_mat = ap_voc(precision, recall), ap_coco(precision, recall), \
            ap_matlab(tp, n_gt)
        lamr = log_average_miss_rate(fppi, recall)
        lamr_m = 1.0 if tp.size == 0 else log_average_miss_rate(fppi, recall, floor=0.0)
    else:
        recall = np.full(tp.size, np.nan)
        a_voc = a_coco = a_mat = lamr = lamr_m = float("nan")
    return DetectionEval(label=label, ap_voc=a_voc, ap_coco=a_coco, ap_matlab=a_mat, lamr=lamr,
                         lamr_matlab=lamr_m, precision=precision, recall=recall, fppi=fppi,
                         miss_rate=1.0 - recall, n_images=n_images, n_gt=n_gt,
                         n_det=int(tp.size), scores=scores, tp=tp, n_ignored=n_ignored,
                         iou=float(iou), image=image,
                         gt_per_image=np.array(gt_per_image, int).reshape(-1), counted=counted)


def evaluate_detections(
    predictions: Sequence[Sequence[Box]], ground_truth: Sequence[Sequence[Box]], *,
    iou: float = 0.5, classes: Sequence[str] | None = None,
) -> dict[str, DetectionEval]:
    """AP (VOC, COCO, MATLAB), LAMR (bbGt, MATLAB) and curves per class.

    Parameters
    ----------
    predictions : sequence of sequences of Box
        Detections of each image (with scores).
    ground_truth : sequence of sequences of Box
        Ground truth of each image, same order; ``ignore=True`` boxes are ignore
        regions.
    iou : float
        IoU threshold of a true positive, in (0, 1].
    classes : sequence of str, optional
        Classes to evaluate; default: every class in the ground truth or the
        predictions, sorted.

    Returns
    -------
    dict[str, DetectionEval]

    Examples
    --------
    >>> gt = [[Box(0, 0, 10, 10, "door")], [Box(0, 0, 10, 10, "door")]]
    >>> dt = [[Box(0, 0, 10, 10, "door", score=0.9)], [Box(50, 50, 5, 5, "door", score=0.8)]]
    >>> r = evaluate_detections(dt, gt)["door"]
    >>> r.ap_voc, r.ap_matlab, r.n_gt, r.n_det
    (0.5, 0.5, 2, 2)
    """
    if len(predictions) != len(ground_truth):
        raise WorkbenchError(f"{len(predictions)} prediction lists for {len(ground_truth)} "
                             "ground-truth images; give one (possibly empty) list per image")
    if not 0 < iou <= 1:
        raise WorkbenchError(f"`iou` must be in (0, 1], got {iou}")
    if classes is None:
        classes = sorted({b.label for bs in ground_truth for b in bs}
                         | {b.label for bs in predictions for b in bs})
    return {c: evaluate_class(predictions, ground_truth, c, iou=iou) for c in classes}
