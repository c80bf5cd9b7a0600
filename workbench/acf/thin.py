"""Thin-object models: windows scanned on the image stretched horizontally.

A door seen nearly edge-on, at the far end of a corridor's side wall, is 8-15
pixels wide and 60-220 high (w/h 0.04-0.14). With shrink 4 its window is two or
three cells wide, too few features for the boosted trees, and a stride of one cell
moves the window by a third of the door: most of these doors are missed
(docs/acf.md, "Eleventh session"). Stretching the image horizontally by a factor
``s`` gives such a door ``s`` times the cells across and the scan ``s`` times the
horizontal resolution, at ``s`` times the pixels of the channels.

So a second set of aspect models is trained on the training images stretched by
``s``, with the thin boxes (w/h below ``max_aspect``) as positives and every other box
an ignore region (neither positive nor negative), in the detector's own layout mode
(the face confidences and line channels are stretched with the image). At detection
these models scan a pyramid of the stretched image; their boxes are divided back by
``s`` and pooled with the others by the class's NMS (:meth:`Detector.detect`). Their
:class:`~workbench.acf.shapes.ShapeSpec` carries the stretch, so they are saved and
loaded with the rest of the model (``AcfOptions.thin_stretch``, :func:`add_thin_models`).
Their negatives are mined from the stretched training images only, and the wall views
(``AcfOptions.wall_views``) do not scan them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from workbench.annotation import Annotation, Box
from workbench.datasets.base import Dataset
from workbench.errors import WorkbenchError

__all__ = ["StretchedDataset", "stretch_image", "add_thin_models", "thin_box_counts",
           "thin_image_indices"]


def stretch_image(array: np.ndarray, factor: float) -> np.ndarray:
    """An image or channel stack (H, W[, C]) stretched horizontally by ``factor`` (bilinear).

    The width becomes ``round(W * factor)``; the height is kept.

    Examples
    --------
    >>> stretch_image(np.zeros((4, 10, 3), np.uint8), 3.0).shape
    (4, 30, 3)
    """
    import cv2

    a = np.ascontiguousarray(array)
    if a.dtype == np.float16:  # OpenCV does not resize half floats
        return stretch_image(a.astype(np.float32), factor).astype(np.float16)
    w = int(round(a.shape[1] * factor))
    if a.ndim == 3 and a.shape[2] > 4:  # OpenCV resizes at most four channels at a time
        return np.concatenate([stretch_image(a[..., i:i + 4], factor)
                               for i in range(0, a.shape[2], 4)], axis=2)
    out = cv2.resize(a, (w, a.shape[0]), interpolation=cv2.INTER_LINEAR)
    return out[..., None] if a.ndim == 3 and out.ndim == 2 else out


def _is_thin(b: Box, max_aspect: float) -> bool:
    return b.h > 0 and b.w / b.h < max_aspect


@dataclass
class StretchedDataset(Dataset):
    """A data set with every image stretched horizontally and only its thin boxes positive.

    Parameters
    ----------
    source : Dataset
    factor : float, horizontal stretch (> 1)
    max_aspect : float, boxes with w/h below this stay positives (stretched with the
        image); every other box becomes an ignore region
    """

    source: Dataset
    factor: float
    max_aspect: float
    name: str = field(default="")

    def __post_init__(self) -> None:
        if not self.name:
            self.name = f"{self.source.name} stretched x{self.factor:g}"

    def __len__(self) -> int:
        return len(self.source)

    def image(self, index: int) -> np.ndarray:
        return stretch_image(self.source.image(index), self.factor)

    def annotation(self, index: int) -> Annotation:
        a = self.source.annotation(index)
        s = self.factor
        boxes = [Box(b.x * s, b.y, b.w * s, b.h, label=b.label, score=b.score,
                     partial=b.partial, visible_fraction=b.visible_fraction,
                     ignore=b.ignore or not _is_thin(b, self.max_aspect), extra=dict(b.extra))
                 for b in a.boxes]
        return replace(a, width=int(round(a.width * s)), boxes=boxes, layout=None)


def thin_box_counts(dataset: Dataset, classes: list[str], max_aspect: float,
                    min_box_px: float, *, stretch: float = 3.0) -> dict[str, int]:
    """Positives per class that thin-object models of ``stretch`` would train on.

    The training's own rule (:func:`workbench.acf.train._collect_boxes`) on
    ``StretchedDataset(dataset, stretch, max_aspect)``: the thin boxes at least half
    visible, not ignored, and at least ``min_box_px`` wide and high once stretched.
    """
    from workbench.acf.options import AcfOptions
    from workbench.acf.train import _collect_boxes

    gts, _ = _collect_boxes(StretchedDataset(dataset, stretch, max_aspect), classes,
                            AcfOptions(min_box_px=min_box_px))
    return {c: int(sum(len(g.pos[c]) for g in gts)) for c in classes}


def thin_image_indices(dataset: Dataset, classes: list[str], max_aspect: float) -> list[int]:
    """Indices of the images holding a box of ``classes`` with w/h below ``max_aspect``.

    Ignored boxes count too: the training decides which boxes are positives, this only
    picks the images worth stretching.
    """
    wanted = set(classes)
    return [i for i in range(len(dataset))
            if any(b.label in wanted and _is_thin(b, max_aspect)
                   for b in dataset.annotation(i).boxes)]


def add_thin_models(detector: Any, dataset: Dataset, *, stretch: float = 3.0,
                    max_aspect: float = 0.2, min_boxes: int = 8, progress: bool = False,
                    rng: Any = 0, n_jobs: int = 2, layouts: str = "recover",
                    box_regression: bool | Any = True, images: str = "thin",
                    n_shapes: int | None = 2) -> Any:
    """The detector with thin-object models for each class that has thin training boxes.

    The models are trained on ``StretchedDataset(dataset, stretch, max_aspect)`` with the
    detector's options (its pyramid lambdas and octaves, so the stretched pyramid at
    detection is the one they were trained on) and its layout mode, then appended to its
    models with ``spec.stretch = stretch``. Classes with fewer than ``min_boxes`` thin
    boxes get none; when no class has enough the detector is returned unchanged and
    ``metadata["thin"]`` says why. ``images="thin"`` trains on the images that hold a
    thin box of those classes only (their backgrounds give the negatives), ``"all"`` on
    every image (:attr:`AcfOptions.thin_images`). ``n_shapes`` is the number of thin
    aspect models per class (None: the detector's ``n_shapes`` rule;
    :attr:`AcfOptions.thin_shapes`).

    Returns
    -------
    Detector (a new one; ``metadata["thin"]`` records the stretch, the aspect bound, the
    boxes per class and the training time)
    """
    from workbench.acf.train import _layouts_on_disk, _train

    if not np.isfinite(stretch) or stretch <= 1:
        raise WorkbenchError(f"the thin-object stretch must be a number > 1, got {stretch}")
    if not 0 < max_aspect <= 1:
        raise WorkbenchError(f"max_aspect must be in (0, 1], got {max_aspect}")
    if images not in ("thin", "all"):
        raise WorkbenchError(f"images must be 'thin' or 'all', got {images!r}")
    if any(m.spec.stretch != 1 for m in detector.models):
        raise WorkbenchError("the detector already has thin-object models")
    o = detector.options
    counts = thin_box_counts(dataset, list(detector.classes), max_aspect, o.min_box_px,
                             stretch=stretch)
    classes = [c for c in detector.classes if counts[c] >= min_boxes]
    info: dict[str, Any] = {"stretch": stretch, "max_aspect": max_aspect, "boxes": counts}
    if not classes:
        info["skipped"] = f"no class has {min_boxes} boxes with w/h below {max_aspect:g}"
        return replace(detector, metadata={**detector.metadata, "thin": info})
    if images == "thin":
        dataset = dataset.subset(thin_image_indices(dataset, classes, max_aspect))
    info["n_images"] = len(dataset)
    opts = replace(o, thin_stretch=None, auto_upsample=False, n_ensemble=1, wall_views=False,
                   n_shapes=o.n_shapes if n_shapes is None else n_shapes)
    with _layouts_on_disk(detector.prior):  # one layout per image for all stages
        thin = _train(StretchedDataset(dataset, stretch, max_aspect), classes=classes,
                      options=opts, prior=detector.prior, progress=progress, rng=rng,
                      negatives=None, n_jobs=n_jobs, layouts=layouts,
                      box_regression=box_regression, layout_model=detector.layout_model)
    models = [replace(m, spec=replace(m.spec, stretch=float(stretch))) for m in thin.models]
    info.update(n_models=len(models), train_seconds=thin.metadata.get("train_seconds"),
                n_positives=thin.metadata.get("n_positives"))
    return replace(detector, models=list(detector.models) + models,
                   metadata={**detector.metadata, "thin": info})
