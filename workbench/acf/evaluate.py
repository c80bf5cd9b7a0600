"""Run a detector over a data set and measure it (AP in three interpolations, LAMR)."""

from __future__ import annotations

from collections.abc import Sequence

from workbench.acf.detect import Detector
from workbench.annotation import Box
from workbench.datasets.base import Dataset

__all__ = ["detect_dataset", "evaluate_detector", "cross_validate"]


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
        layout = ann.layout if (use_layout and detector.prior != "raw") else None
        out.append(detector.detect(dataset.image(i), layout=layout))
    return out


def evaluate_detector(detector: Detector, dataset: Dataset, *, iou: float = 0.5,
                      classes: Sequence[str] | None = None, use_layout: bool | None = None,
                      progress: bool = False):
    """Per-class :class:`~workbench.metrics.DetectionEval` of a detector on a data set.

    Ground-truth boxes of the detector's classes smaller than ``min_box_px`` or
    marked ``ignore`` count as ignore regions.
    """
    from workbench.metrics import evaluate_detections

    classes = list(classes or detector.classes)
    preds = detect_dataset(detector, dataset, use_layout=use_layout, progress=progress)
    gts = []
    for ann in dataset.annotations():
        g = []
        for b in ann.boxes:
            if b.label not in classes:
                continue
            small = min(b.w, b.h) < detector.options.min_box_px
            g.append(Box(b.x, b.y, b.w, b.h, b.label, ignore=b.ignore or small))
        gts.append(g)
    return evaluate_detections(preds, gts, iou=iou, classes=classes)


def cross_validate(dataset: Dataset, *, classes: Sequence[str], k: int = 2,
                   options=None, prior: str = "raw", rng: int = 0, iou: float = 0.5):
    """k-fold cross-validated :class:`~workbench.metrics.DetectionEval` per class.

    Images are shuffled with ``rng`` and split in ``k`` folds; each fold is detected
    by a detector trained on the others, and the detections of all folds are
    evaluated together.
    """
    import numpy as np

    from workbench.acf.train import train_detector
    from workbench.errors import WorkbenchError
    from workbench.metrics import evaluate_detections

    if not 2 <= k <= len(dataset):
        raise WorkbenchError(f"k must be in 2..{len(dataset)}, got {k}")
    idx = np.random.default_rng(rng).permutation(len(dataset))
    folds = np.array_split(idx, k)
    preds: list[list[Box]] = [[] for _ in range(len(dataset))]
    for f in range(k):
        train = np.concatenate([folds[j] for j in range(k) if j != f])
        det = train_detector(dataset.subset(train.tolist()), classes=classes, options=options,
                             prior=prior, progress=False, rng=rng)
        for i, p in zip(folds[f], detect_dataset(det, dataset.subset(folds[f].tolist())),
                        strict=True):
            preds[int(i)] = p
    gts = [[Box(b.x, b.y, b.w, b.h, b.label, ignore=b.ignore or min(b.w, b.h) < 8)
            for b in a.boxes if b.label in classes] for a in dataset.annotations()]
    return evaluate_detections(preds, gts, iou=iou, classes=list(classes))
