"""Run a detector over a data set and measure it (AP in three interpolations, LAMR)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from workbench.acf.detect import Detector
from workbench.acf.prior import annotated_layout
from workbench.annotation import Annotation, Box
from workbench.datasets.base import Dataset
from workbench.errors import WorkbenchError

__all__ = ["detect_dataset", "evaluate_detector", "cross_validate", "cross_validate_detections",
           "CrossValidation", "redetect", "without_regression", "evaluation_boxes",
           "annotation_truth",
           "MIN_EVAL_PX", "MIN_EVAL_VISIBLE"]

#: Ground-truth boxes with a side under this many pixels are ignore regions.
MIN_EVAL_PX = 8.0
#: Ground-truth boxes less visible than this (``Box.visible_fraction``) are ignore regions.
MIN_EVAL_VISIBLE = 0.5


def evaluation_boxes(boxes: Sequence[Box], classes: Sequence[str], *,
                     min_px: float = MIN_EVAL_PX,
                     min_visible: float = MIN_EVAL_VISIBLE) -> list[Box]:
    """The ground truth of one image as the evaluation sees it (bbGt's ignore rule).

    Boxes of ``classes`` are kept; those marked ``ignore``, with a side under
    ``min_px`` pixels (the detector's ``min_box_px``: never trained, under the
    smallest window) or less than ``min_visible`` visible become ignore regions,
    as Dollár's ``bbGt`` does with its height and visibility ranges (``hRng``,
    ``vRng``): a detection on them is neither a true nor a false positive, and
    missing them is no miss. Training uses the same thresholds for positives.

    Examples
    --------
    >>> gt = [Box(0, 0, 40, 90, "door"), Box(50, 0, 5, 60, "door"),
    ...       Box(60, 0, 30, 90, "door", partial=True, visible_fraction=0.3),
    ...       Box(0, 0, 9, 9, "sign")]
    >>> [b.ignore for b in evaluation_boxes(gt, ["door"])]
    [False, True, True]
    """
    out = []
    for b in boxes:
        if b.label not in classes:
            continue
        bad = b.ignore or min(b.w, b.h) < min_px or b.visible_fraction < min_visible
        out.append(Box(b.x, b.y, b.w, b.h, b.label, partial=b.partial,
                       visible_fraction=b.visible_fraction, ignore=bool(bad)))
    return out


def annotation_truth(annotation: Annotation, classes: Sequence[str], *,
                     min_px: float = MIN_EVAL_PX) -> list[Box]:
    """:func:`evaluation_boxes` of an annotation, and its classes it does not label.

    A class the image does not label (:attr:`Annotation.labelled`) becomes one
    ignore region over the whole image, marked ``extra["unlabelled"]``: its
    detections there are neither true nor false positives (an ignore region
    absorbs every detection inside it), and the image does not count for that
    class's false positives per image
    (:func:`workbench.metrics.boxes.evaluate_class`).

    Examples
    --------
    >>> ann = Annotation("a.png", 64, 48, [Box(0, 0, 10, 20, "door")], labelled=["door"])
    >>> [(b.label, b.ignore, b.w) for b in annotation_truth(ann, ["door", "sign"])]
    [('door', False, 10.0), ('sign', True, 64.0)]
    """
    out = evaluation_boxes(annotation.boxes, classes, min_px=min_px)
    out += [Box(0, 0, annotation.width, annotation.height, c, ignore=True,
                extra={"unlabelled": True}) for c in classes if not annotation.labels(c)]
    return out


def detect_dataset(detector: Detector, dataset: Dataset, *, use_layout: bool | None = None,
                   progress: bool = False) -> list[list[Box]]:
    """Detections of every image.

    ``use_layout=True`` passes the annotation's layout (when present) to the
    overlay and prior modes; with ``False`` (or no layout in the annotation) they
    recover it with :func:`workbench.layout.recover`. None (default): the layout
    source the detector was trained with (``metadata["layouts"]``, ``recover``
    unless trained with ``layouts="annotation"``), so test images see the same
    kind of layout as the training images.
    """
    if use_layout is None:
        use_layout = detector.metadata.get("layouts") == "annotation"
    out = []
    it = range(len(dataset))
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc="detect", leave=False)
    for i in it:
        ann = dataset.annotation(i)
        layout = annotated_layout(ann) if (use_layout and detector.prior != "raw") else None
        out.append(detector.detect(dataset.image(i), layout=layout))
    return out


def evaluate_detector(detector: Detector, dataset: Dataset, *, iou: float = 0.5,
                      classes: Sequence[str] | None = None, use_layout: bool | None = None,
                      progress: bool = False):
    """Per-class :class:`~workbench.metrics.DetectionEval` of a detector on a data set.

    Ground-truth boxes of the detector's classes smaller than ``min_box_px``,
    less than half visible or marked ``ignore`` count as ignore regions
    (:func:`evaluation_boxes`).
    """
    from workbench.metrics import evaluate_detections

    classes = list(classes or detector.classes)
    preds = detect_dataset(detector, dataset, use_layout=use_layout, progress=progress)
    gts = [annotation_truth(ann, classes, min_px=detector.options.min_box_px)
           for ann in dataset.annotations()]
    return evaluate_detections(preds, gts, iou=iou, classes=classes)


@dataclass
class CrossValidation:
    """Detections of a k-fold cross-validation, kept so that variants can be re-scored.

    Attributes
    ----------
    preds : list of list of Box, the held-out detections of every image
    gts : list of list of Box, the ground truth (:func:`evaluation_boxes`)
    detectors : list of Detector, one per fold
    folds : list of (n_f,) int ndarray, the held-out images of each fold
    classes : list of str
    """

    preds: list[list[Box]]
    gts: list[list[Box]]
    detectors: list[Detector]
    folds: list[np.ndarray]
    classes: list[str]

    def evaluate(self, *, iou: float = 0.5) -> dict:
        """Per-class :class:`~workbench.metrics.DetectionEval` of the held-out detections."""
        from workbench.metrics import evaluate_detections

        return evaluate_detections(self.preds, self.gts, iou=iou, classes=self.classes)


def cross_validate_detections(dataset: Dataset, *, classes: Sequence[str], k: int = 2,
                              options=None, prior: str = "raw", rng: int = 0,
                              extra_train: Dataset | None = None,
                              **train_kwargs: Any) -> CrossValidation:
    """k-fold cross-validation that keeps the detections and the detectors.

    Parameters
    ----------
    dataset : Dataset, images shuffled with ``rng`` and split in ``k`` folds; with a
        ``group_rule`` (the spec's ``groups=``) every group of related images lies in
        one fold instead (:mod:`workbench.datasets.folds`)
    classes : class names
    k : number of folds
    options : AcfOptions
    prior : layout mode
    rng : seed of the split and of training
    extra_train : Dataset, optional
        Images added to the training set of every fold and never tested (e.g.
        synthetic doors, ``synth:doors?...``).
    **train_kwargs : passed to :func:`~workbench.acf.train.train_detector`
        (``box_regression``, ``negatives``, ``n_jobs``, ...)

    Returns
    -------
    CrossValidation
    """
    from workbench.acf.train import train_detector
    from workbench.datasets.base import ListDataset
    from workbench.datasets.folds import dataset_groups, group_kfold_indices

    if not 2 <= k <= len(dataset):
        raise WorkbenchError(f"k must be in 2..{len(dataset)}, got {k}", path=dataset.name)
    groups = dataset_groups(dataset)
    if groups is None:
        folds = np.array_split(np.random.default_rng(rng).permutation(len(dataset)), k)
    else:
        folds = [np.array(test, int) for _, test in group_kfold_indices(groups, k)]
    preds: list[list[Box]] = [[] for _ in range(len(dataset))]
    detectors = []
    for f in range(k):
        train_idx = np.concatenate([folds[j] for j in range(k) if j != f]).tolist()
        train = dataset.subset(train_idx)
        if extra_train is not None:
            parts = [(train, i) for i in range(len(train))] + [
                (extra_train, i) for i in range(len(extra_train))]
            train = ListDataset([d.annotation(i) for d, i in parts],
                                lambda j, parts=parts: parts[j][0].image(parts[j][1]),
                                name=f"{dataset.name} + {extra_train.name}")
        det = train_detector(train, classes=classes, options=options, prior=prior,
                             progress=False, rng=rng, **train_kwargs)
        detectors.append(det)
        for i, p in zip(folds[f], detect_dataset(det, dataset.subset(folds[f].tolist())),
                        strict=True):
            preds[int(i)] = p
    gts = [annotation_truth(a, classes) for a in dataset.annotations()]
    return CrossValidation(preds, gts, detectors, folds, list(classes))


def redetect(cv: CrossValidation, dataset: Dataset, detectors: Sequence[Detector]
             ) -> CrossValidation:
    """The same folds detected again by other detectors (e.g. without box regression)."""
    preds: list[list[Box]] = [[] for _ in range(len(dataset))]
    for fold, det in zip(cv.folds, detectors, strict=True):
        for i, p in zip(fold, detect_dataset(det, dataset.subset(fold.tolist())), strict=True):
            preds[int(i)] = p
    return replace(cv, preds=preds, detectors=list(detectors))


def without_regression(detector: Detector) -> Detector:
    """The detector with its box regressors removed (model windows as they are)."""
    return replace(detector, models=[replace(m, regressor=None) for m in detector.models])


def cross_validate(dataset: Dataset, *, classes: Sequence[str], k: int = 2,
                   options=None, prior: str = "raw", rng: int = 0, iou: float = 0.5,
                   **train_kwargs: Any):
    """k-fold cross-validated :class:`~workbench.metrics.DetectionEval` per class.

    Images are shuffled with ``rng`` and split in ``k`` folds; each fold is detected
    by a detector trained on the others, and the detections of all folds are
    evaluated together (see :func:`cross_validate_detections` for the options).
    """
    cv = cross_validate_detections(dataset, classes=classes, k=k, options=options,
                                   prior=prior, rng=rng, **train_kwargs)
    return cv.evaluate(iou=iou)
