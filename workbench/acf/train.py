"""Training of the ACF detector (``acfTrain``): stages with hard-negative mining.

For each class the training boxes are clustered into aspect models
(:mod:`workbench.acf.shapes`). Positives are the boxes cropped with context to
``model_ds_pad`` (and mirrored); negatives are random windows of the shared
pyramid at stage 0 and, from then on, the highest-scoring false windows of the
current detector (hard negatives), accumulated up to ``n_acc_neg``. Both are
cropped from the image and turned into channels the same way (``sampleWins`` of
``acfTrain``), so that boosting cannot separate them by how they were sampled. Each stage
trains real AdaBoost afresh with ``n_weak[stage]`` depth-2 trees; the leaves of
the last stage are shifted by ``casc_cal`` and a logistic calibration of the
scores is fitted so that all aspect models of a class speak the same
confidence.

References
----------
.. [1] P. Dollár, R. Appel, S. Belongie, P. Perona, "Fast Feature Pyramids for
   Object Detection", IEEE TPAMI 36(8), 2014.
.. [2] MathWorks, ``trainACFObjectDetector`` (NumStages, ObjectTrainingSize,
   NegativeSamplesFactor, MaxWeakLearners), used by the thesis (5.3.2).
"""

from __future__ import annotations

import os
import tempfile
import time
import warnings
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

import cv2
import numpy as np

from workbench.acf.boosting import BoostedTrees, train_boosted
from workbench.acf.channels import compute_channels, conv_tri
from workbench.acf.detect import Detector, ShapeModel, nms, scan_pyramid
from workbench.acf.layout_cache import layout_model_fingerprint
from workbench.acf.ldcf import (
    context_cells,
    decorrelate_window,
    filters_from_covariance,
    patch_covariance,
    variance_kept,
)
from workbench.acf.options import PRIOR_MODES, AcfOptions
from workbench.acf.prior import (
    annotated_layout,
    layout_confidences,
    layout_model_provenance,
    overlay_image,
    prior_stack,
    recover_confidences,
)
from workbench.acf.pyramid import Pyramid, estimate_lambdas
from workbench.acf.shapes import ShapeSpec, assign_shapes, shape_specs
from workbench.acf.thin import StretchedDataset, add_thin_models, stretch_image
from workbench.annotation import Annotation
from workbench.datasets.base import Dataset
from workbench.datasets.folds import dataset_groups
from workbench.errors import WorkbenchError
from workbench.imageio import as_rgb_uint8

__all__ = ["train_detector", "calibrate_cascade", "fit_box_regression", "crop_window",
           "window_crops", "box_iou", "member_seeds", "pooled_detector", "prepared_budget_mb"]


@dataclass
class _Gt:
    """Training boxes of one image: positives per class and everything to avoid."""

    pos: dict[str, np.ndarray]  # label -> (n, 4) xywh used as positives
    avoid: dict[str, np.ndarray]  # label -> (m, 4) xywh never sampled as negatives
    unlabelled: frozenset[str] = frozenset()  # classes the image does not label: no negatives


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Intersection over union of boxes ``a (n, 4)`` and ``b (m, 4)`` (x, y, w, h) -> (n, m).

    Examples
    --------
    >>> box_iou(np.array([[0, 0, 2, 2]]), np.array([[1, 0, 2, 2], [5, 5, 1, 1]])).round(3)
    array([[0.333, 0.   ]])
    """
    a = np.asarray(a, float).reshape(-1, 4)
    b = np.asarray(b, float).reshape(-1, 4)
    iw = (np.minimum(a[:, None, 0] + a[:, None, 2], b[None, :, 0] + b[None, :, 2])
          - np.maximum(a[:, None, 0], b[None, :, 0]))
    ih = (np.minimum(a[:, None, 1] + a[:, None, 3], b[None, :, 1] + b[None, :, 3])
          - np.maximum(a[:, None, 1], b[None, :, 1]))
    inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
    union = (a[:, None, 2] * a[:, None, 3]) + (b[None, :, 2] * b[None, :, 3]) - inter
    return inter / np.maximum(union, 1e-12)


def crop_window(
    image: np.ndarray,
    box_xywh: Sequence[float],
    spec: ShapeSpec,
    *,
    extra: np.ndarray | None = None,
    options: AcfOptions | None = None,
    flip: bool = False,
    photometric: tuple[float, float, np.ndarray] | None = None,
    shear: float = 0.0,
    filters: np.ndarray | None = None,
    rotate: float = 0.0,
) -> np.ndarray:
    """Channels of a box cropped with context to the model window (a positive).

    The box is reshaped to the model's aspect (same centre and area), grown by
    ``model_ds_pad / model_ds``, cut from the image (replicated border), resized
    to ``model_ds_pad`` and turned into smoothed channels, exactly as level 0 of a
    pyramid without padding.

    ``shear`` (a fraction of the object window's height, sign = direction) then
    maps the object's rectangle onto a parallelogram with vertical sides inscribed
    in the object window, its top edge falling by ``|shear|`` of the height from
    one side to the other: how a plate or sign on a wall seen at an angle fills its
    bounding box (``AcfOptions.jitter_shear``).

    ``rotate`` (degrees) first turns the image about the box centre and takes the
    axis-aligned box around the turned box (``AcfOptions.jitter_rotate``).

    ``filters`` (the detector's learned LDCF filters, :mod:`workbench.acf.ldcf`) crops
    :func:`~workbench.acf.ldcf.context_cells` more cells on each side, computes the
    channels of the larger crop, filters and downsamples them and keeps the window's
    cells: a window of the decorrelated pyramid, without the zeros a filter would see
    at the edge of a tight crop (``acfTrain`` crops ``modelDsBig`` for the same reason).

    Returns
    -------
    (C * h * w,) float32 ndarray, the flattened (C, h, w) window (with ``filters``:
    ``(C * n_filter, h / 2, w / 2)``)
    """
    o = options or AcfOptions()
    if rotate:
        image, extra, box_xywh = _turned_about_box(image, extra, box_xywh, spec, rotate)
    if filters is None:
        chns = _crop_channels(image, box_xywh, spec, extra, o, flip, photometric, shear)
        return np.ascontiguousarray(chns, np.float32).ravel()
    sh = o.channels.shrink
    if spec.model_ds_pad[0] % (2 * sh) or spec.model_ds_pad[1] % (2 * sh):
        raise WorkbenchError(f"with LDCF filters model_ds_pad must be multiples of 2 * shrink "
                             f"= {2 * sh}, got {spec.model_ds_pad}; make the specs with "
                             f"shape_specs(..., ldcf=True)")
    m = context_cells(filters.shape[-1])
    big = replace(spec, model_ds_pad=(spec.model_ds_pad[0] + 2 * m * sh,
                                      spec.model_ds_pad[1] + 2 * m * sh))
    chns = _crop_channels(image, box_xywh, big, extra, o, flip, photometric, shear)
    return decorrelate_window(np.ascontiguousarray(chns, np.float32), filters, m).ravel()


def _turned_about_box(image: np.ndarray, extra: np.ndarray | None, box_xywh: Sequence[float],
                      spec: ShapeSpec, degrees: float
                      ) -> tuple[np.ndarray, np.ndarray | None, tuple[float, ...]]:
    """The patch around a box turned by ``degrees`` about its centre, and the box in it.

    The box returned is the axis-aligned box around the turned box. The patch is
    square, centred on the box, large enough for the padded window of
    :func:`crop_window` (and its LDCF context) around that box; outside the image
    the border is replicated.
    """
    x, y, w, h = (float(v) for v in box_xywh)
    t = np.deg2rad(degrees)
    c, s = abs(np.cos(t)), abs(np.sin(t))
    w2, h2 = w * c + h * s, w * s + h * c
    pad = max(spec.model_ds_pad[0] / spec.model_ds[0], spec.model_ds_pad[1] / spec.model_ds[1])
    # the padded window of the new box, at the model's aspect, plus LDCF context
    reach = 1.5 * pad * np.sqrt(w2 * h2) * max(np.sqrt(spec.aspect), 1 / np.sqrt(spec.aspect))
    r = int(np.ceil(reach + 2))
    cx, cy = x + w / 2, y + h / 2
    x0, y0 = int(np.floor(cx)) - r, int(np.floor(cy)) - r
    # OpenCV's pixel i has its centre at i, a box's pixel i spans [i, i + 1)
    rot = cv2.getRotationMatrix2D((cx - x0 - 0.5, cy - y0 - 0.5), float(degrees), 1.0)

    def turn(a: np.ndarray) -> np.ndarray:
        patch = _cut(a, x0, y0, x0 + 2 * r, y0 + 2 * r)
        out = cv2.warpAffine(patch, rot, (2 * r, 2 * r), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
        return out.reshape(out.shape[:2] + patch.shape[2:])

    box = (cx - x0 - w2 / 2, cy - y0 - h2 / 2, w2, h2)
    return turn(image), None if extra is None else turn(extra), box


def _crop_channels(image: np.ndarray, box_xywh: Sequence[float], spec: ShapeSpec,
                   extra: np.ndarray | None, o: AcfOptions, flip: bool,
                   photometric: tuple[float, float, np.ndarray] | None,
                   shear: float) -> np.ndarray:
    """(C, h, w) smoothed channels of the crop of :func:`crop_window` (see there)."""
    x, y, w, h = (float(v) for v in box_xywh)
    cx, cy = x + w / 2, y + h / 2
    area = w * h
    hh = np.sqrt(area / spec.aspect)
    ww = hh * spec.aspect
    ph = hh * spec.model_ds_pad[0] / spec.model_ds[0]
    pw = ww * spec.model_ds_pad[1] / spec.model_ds[1]
    src = np.array([[cx - pw / 2, cy - ph / 2], [cx + pw / 2, cy - ph / 2],
                    [cx - pw / 2, cy + ph / 2]], np.float32)
    out_h, out_w = spec.model_ds_pad
    dst = np.array([[0, 0], [out_w, 0], [0, out_h]], np.float32)
    m = cv2.getAffineTransform(src, dst)
    interp = cv2.INTER_AREA if pw > out_w * 1.5 else cv2.INTER_LINEAR
    if interp == cv2.INTER_AREA:
        # area resampling: cut the padded region first, then resize
        x0, y0 = int(np.floor(cx - pw / 2)), int(np.floor(cy - ph / 2))
        x1, y1 = int(np.ceil(cx + pw / 2)), int(np.ceil(cy + ph / 2))
        crop = _cut(image, x0, y0, x1, y1)
        img = cv2.resize(crop, (out_w, out_h), interpolation=cv2.INTER_AREA)
        ex = None if extra is None else _resize_area(_cut(extra, x0, y0, x1, y1), out_w, out_h)
    else:
        img = cv2.warpAffine(image, m, (out_w, out_h), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
        ex = None if extra is None else cv2.warpAffine(
            extra, m, (out_w, out_h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if ex is not None and ex.ndim == 2:
        ex = ex[..., None]
    if shear:
        img, ex = _shear_window(img, ex, spec, shear)
    if flip:
        img = np.ascontiguousarray(img[:, ::-1])
        ex = None if ex is None else np.ascontiguousarray(ex[:, ::-1])
    if photometric is not None:
        img = apply_photometric(img, *photometric)
    chns = compute_channels(img, options=o.channels, extra=ex)
    if o.pyramid.smooth > 0:
        c = conv_tri(np.ascontiguousarray(chns.transpose(1, 2, 0)), o.pyramid.smooth)
        chns = c.reshape(c.shape[0], c.shape[1], -1).transpose(2, 0, 1)
    return chns


def _shear_window(img: np.ndarray, ex: np.ndarray | None, spec: ShapeSpec, shear: float
                  ) -> tuple[np.ndarray, np.ndarray | None]:
    """The object rectangle of a ``model_ds_pad`` crop mapped onto a slanted parallelogram."""
    out_h, out_w = spec.model_ds_pad
    oh, ow = spec.model_ds
    px, py = (out_w - ow) / 2, (out_h - oh) / 2
    f = abs(float(shear)) * oh
    # corners top-left, top-right, bottom-left of the object; the falling side is
    # the left one for shear > 0, the right one for shear < 0
    src = np.array([[px, py], [px + ow, py], [px, py + oh]], np.float32)
    if shear > 0:
        dst = np.array([[px, py + f], [px + ow, py], [px, py + oh]], np.float32)
    else:
        dst = np.array([[px, py], [px + ow, py + f], [px, py + oh - f]], np.float32)
    m = cv2.getAffineTransform(src, dst)

    def warp(a: np.ndarray) -> np.ndarray:
        w = cv2.warpAffine(a, m, (out_w, out_h), flags=cv2.INTER_LINEAR,
                           borderMode=cv2.BORDER_REPLICATE)
        return w[..., None] if w.ndim == 2 else w

    return warp(img), None if ex is None else warp(ex)


def _share_shapes(specs: list[ShapeSpec], wh: np.ndarray, share: float) -> list[np.ndarray]:
    """Aspect models each box trains: its nearest one and all within ``share`` x its aspect.

    Examples
    --------
    >>> from workbench.acf.shapes import ShapeSpec
    >>> sp = [ShapeSpec("door", a, (40, 20), (48, 24)) for a in (0.2, 0.3, 0.6)]
    >>> [k.tolist() for k in _share_shapes(sp, np.array([[25.0, 100.0], [90.0, 100.0]]), 1.5)]
    [[0, 1], [2]]
    """
    nearest = assign_shapes(specs, wh)
    wh = np.asarray(wh, float).reshape(-1, 2)
    off = np.abs(np.log(wh[:, 0] / wh[:, 1])[:, None] - np.log([s.aspect for s in specs]))
    within = off <= np.log(max(share, 1.0)) + 1e-9
    within[np.arange(len(wh)), nearest] = True
    return [np.flatnonzero(row) for row in within]


def _small_fraction(specs: list[ShapeSpec], gts: list[_Gt], classes: Sequence[str]) -> float:
    """Largest fraction, over the classes, of positives under 0.8x their model's size.

    A box is small when ``sqrt(w h)`` is under 0.8 ``sqrt`` of its nearest aspect
    model's area: at scale 1 (no upsampling) its window is larger than the object.
    """
    worst = 0.0
    for c in classes:
        wh = np.concatenate([g.pos[c][:, 2:] for g in gts]).reshape(-1, 2)
        mine = [sp for sp in specs if sp.label == c]
        if len(wh) == 0 or not mine:
            continue
        k = assign_shapes(mine, wh)
        side = np.array([np.sqrt(sp.model_ds[0] * sp.model_ds[1]) for sp in mine])[k]
        worst = max(worst, float(np.mean(np.sqrt(wh[:, 0] * wh[:, 1]) < 0.8 * side)))
    return worst


def _jittered(box: np.ndarray, amount: float, r: np.random.Generator) -> np.ndarray:
    """The box shifted by up to ``amount`` of its size and scaled by up to ``1 +- amount``."""
    x, y, w, h = box
    s = np.exp(r.uniform(-amount, amount, 2))
    cx = x + w / 2 + r.uniform(-amount, amount) * w
    cy = y + h / 2 + r.uniform(-amount, amount) * h
    w2, h2 = w * s[0], h * s[1]
    return np.array([cx - w2 / 2, cy - h2 / 2, w2, h2])


def photometric_jitter(amount: float, r: np.random.Generator
                       ) -> tuple[float, float, np.ndarray]:
    """Random (contrast, brightness, (3,) colour gains) of ``AcfOptions.photometric``.

    Contrast ``exp(U(-a, a))``, brightness ``U(-a, a) * 128`` grey levels, gains
    ``exp(U(-a/2, a/2))`` per RGB channel, ``a = amount``.
    """
    c = float(np.exp(r.uniform(-amount, amount)))
    b = float(r.uniform(-amount, amount) * 128.0)
    g = np.exp(r.uniform(-amount / 2, amount / 2, 3))
    return c, b, g


def apply_photometric(img: np.ndarray, contrast: float, brightness: float,
                      gains: np.ndarray) -> np.ndarray:
    """``(img - mean) * contrast + mean + brightness``, times per-channel ``gains``.

    Parameters
    ----------
    img : (h, w, 3) uint8 RGB (or float in [0, 1], kept in its dtype and range)

    Examples
    --------
    >>> im = np.full((2, 2, 3), 100, np.uint8)
    >>> int(apply_photometric(im, 2.0, 10.0, np.ones(3))[0, 0, 0])
    110
    """
    scale = 255.0 if img.dtype == np.uint8 else 1.0
    f = img.astype(np.float32)
    mean = f.mean(axis=(0, 1), keepdims=True)
    f = ((f - mean) * contrast + mean + brightness * scale / 255.0) * gains.astype(np.float32)
    f = np.clip(f, 0.0, scale)
    return (np.rint(f).astype(np.uint8) if img.dtype == np.uint8 else f.astype(img.dtype))


def _resize_area(a: np.ndarray, w: int, h: int) -> np.ndarray:
    """``cv2.resize(a, (w, h), INTER_AREA)`` for any number of channels.

    OpenCV's area resampling takes at most 4 channels at non-integer factors, so
    wider stacks of extra channels go in groups of 4 (one call, as before, for 4 or
    fewer).
    """
    if a.ndim == 2 or a.shape[2] <= 4:
        return cv2.resize(a, (w, h), interpolation=cv2.INTER_AREA)
    parts = [cv2.resize(np.ascontiguousarray(a[..., k:k + 4]), (w, h),
                        interpolation=cv2.INTER_AREA).reshape(h, w, -1)
             for k in range(0, a.shape[2], 4)]
    return np.concatenate(parts, axis=2)


def _cut(image: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    h, w = image.shape[:2]
    px0, py0 = max(0, -x0), max(0, -y0)
    px1, py1 = max(0, x1 - w), max(0, y1 - h)
    sub = image[max(y0, 0):min(y1, h), max(x0, 0):min(x1, w)]
    if sub.size == 0:
        sub = image[:1, :1]
    if px0 or py0 or px1 or py1:
        sub = cv2.copyMakeBorder(np.ascontiguousarray(sub), py0, py1, px0, px1,
                                 cv2.BORDER_REPLICATE)
    return np.ascontiguousarray(sub)


def _collect_boxes(
    dataset: Dataset, classes: Sequence[str], options: AcfOptions
) -> tuple[list[_Gt], dict[str, int]]:
    gts: list[_Gt] = []
    n_small = 0
    for i in range(len(dataset)):
        ann: Annotation = dataset.annotation(i)
        pos: dict[str, list[tuple[float, ...]]] = {c: [] for c in classes}
        avoid: dict[str, list[tuple[float, ...]]] = {c: [] for c in classes}
        for b in ann.boxes:
            if b.label not in pos:
                continue
            avoid[b.label].append(b.xywh)
            if b.ignore or b.visible_fraction < 0.5:
                continue
            if min(b.w, b.h) < options.min_box_px:
                n_small += 1
                continue
            pos[b.label].append(b.xywh)
        gts.append(_Gt({c: np.array(v, float).reshape(-1, 4) for c, v in pos.items()},
                       {c: np.array(v, float).reshape(-1, 4) for c, v in avoid.items()},
                       frozenset(c for c in classes if not ann.labels(c))))
    return gts, {"small": n_small}


def prepared_budget_mb() -> float:
    """Memory for the training images with their mode applied: 2 GB, or an eighth of
    the machine's memory when that is less. In ``prior`` mode with the line channels a
    640 x 480 image's channels take 3.7 MB in float16: 2 GB hold about 550 of them."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (AttributeError, ValueError, OSError):  # not a POSIX system: a safe size
        return 1024.0
    return float(min(2048.0, total / 8))


class _Images:
    """Prepared training images (mode applied), decoded on demand in two threads."""

    def __init__(self, dataset: Dataset, prior: str, n_jobs: int = 2,
                 cache_mb: float = 1024, layouts: str = "recover",
                 vp_lines: bool = False, prepared_mb: float | None = None,
                 layout_model: Any = None) -> None:
        self.dataset = dataset
        self.layout_model = layout_model
        self.prior = prior
        self.n_jobs = n_jobs
        self.layouts = layouts
        self.vp_lines = vp_lines
        self.cache: dict[int, np.ndarray] = {}
        self.prepared: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}
        self.budget = int(cache_mb * 2**20)
        # the mode's images and layout channels: a stage's pass over 900 images in
        # prior mode would otherwise make them again (about 20 ms per image)
        self.prepared_budget = int((prepared_budget_mb() if prepared_mb is None
                                    else prepared_mb) * 2**20)

    def image(self, i: int) -> np.ndarray:
        """The decoded (or rendered) image, kept in memory while the budget allows."""
        img = self.cache.get(i)
        if img is not None:
            return img
        try:
            img = as_rgb_uint8(self.dataset.image(i))
        except WorkbenchError:
            raise
        except Exception as e:  # a loader's own error: name the sample
            raise WorkbenchError(f"cannot read image {i} of {self.dataset.name}: {e}") from e
        if img.nbytes <= self.budget:
            self.cache[i] = img
            self.budget -= img.nbytes
        return img

    def prepare(self, i: int) -> tuple[np.ndarray, np.ndarray | None]:
        """The image the channels see and the prior channels (float16 in the cache)."""
        if self.prior == "raw":
            return self.image(i), None
        hit = self.prepared.get(i)
        if hit is not None:
            return hit[0], None if hit[1] is None else hit[1].astype(np.float32)
        stretched = isinstance(self.dataset, StretchedDataset)
        if stretched:
            # the layout and line channels of the image itself, stretched with it
            source, factor = self.dataset.source, self.dataset.factor
            out = self._apply_mode(as_rgb_uint8(source.image(i)), source.annotation(i))
            out = (stretch_image(out[0], factor),
                   None if out[1] is None else stretch_image(out[1], factor))
        else:
            out = self._apply_mode(self.image(i), self.dataset.annotation(i))
        # the decoded image the prior mode passes on is counted in the image cache
        size = sum(a.nbytes for a in out if a is not None and a is not self.cache.get(i))
        if size <= self.prepared_budget:
            self.prepared[i] = out
            self.prepared_budget -= size
            if self.prior == "overlay":  # the blend replaces the decoded image for good
                raw = self.cache.pop(i, None)
                self.budget += 0 if raw is None else raw.nbytes
        return out[0], None if out[1] is None else out[1].astype(np.float32)

    def _apply_mode(self, img: np.ndarray, ann: Any) -> tuple[np.ndarray, np.ndarray | None]:
        """The image the channels see and the prior channels (float16) of the mode."""
        layout = annotated_layout(ann) if self.layouts == "annotation" else None
        if layout is not None:
            conf = layout_confidences(layout, img.shape[:2])
        else:
            # the layout detect() uses when none is given: train and test alike
            conf = recover_confidences(img, model=self.layout_model)
        if self.prior == "overlay":
            return overlay_image(img, conf), None
        return img, prior_stack(img, conf, self.vp_lines).astype(np.float16)

    def map(self, fn, indices: Sequence[int]) -> Iterator[Any]:
        """``fn(i, image, extra)`` over indices, two images in flight."""
        def job(i: int) -> Any:
            img, ex = self.prepare(i)
            return fn(i, img, ex)

        if self.n_jobs <= 1:
            for i in indices:
                yield job(i)
            return
        with ThreadPoolExecutor(self.n_jobs) as pool:
            yield from pool.map(job, indices)


def _progress(it, total: int, desc: str, enabled: bool):
    if not enabled:
        return it
    from tqdm.auto import tqdm

    return tqdm(it, total=total, desc=desc, leave=False)


def train_detector(
    dataset: Dataset,
    *,
    classes: Sequence[str],
    options: AcfOptions | None = None,
    prior: str = "raw",
    progress: bool = True,
    rng: int | np.random.Generator | None = 0,
    negatives: Dataset | None = None,
    n_jobs: int = 2,
    layouts: str = "recover",
    box_regression: bool | Any = True,
    layout_model: Any = None,
) -> Detector:
    """Train a multi-class, multi-aspect ACF detector.

    Parameters
    ----------
    dataset : Dataset
        Training images with boxes; boxes of other classes are ignored (their
        windows may be negatives), ``ignore`` boxes are never negatives. An image
        whose annotation does not label a class (:attr:`Annotation.labelled`, set
        by ``classes=`` in a spec) gives that class no negatives.
    classes : sequence of str
        Class names to detect, e.g. ``("door", "text", "sign")``.
    options : AcfOptions
        Defaults: Dollár's (:class:`~workbench.acf.options.AcfOptions`); see
        :meth:`AcfOptions.from_matlab` for the thesis's MATLAB options.
    prior : {"raw", "overlay", "prior"}
        How the room layout is used (:mod:`workbench.acf.prior`); layouts come
        from the annotations when present, else :func:`workbench.layout.recover`.
    progress : bool
        A tqdm progress bar per stage.
    rng : seed or Generator
    negatives : Dataset, optional
        Extra images without the classes, for negatives only.
    n_jobs : int
        Images prepared in parallel (threads).
    layouts : {"recover", "annotation"}
        Layouts of the training images in ``overlay`` / ``prior`` modes:
        ``recover`` (default) runs :func:`workbench.layout.recover`, exactly what
        :meth:`Detector.detect` does when no layout is given, so training and
        test images see the same kind of layout; ``annotation`` uses the
        annotated layouts when present (then pass ``layout=`` to ``detect``).
    box_regression : bool or RegressionOptions
        Fit a box regressor per aspect model after the last stage
        (:mod:`workbench.acf.regression`; True = default options, False = none).
    layout_model : LayoutModel or path, optional
        The layout model that recovers the layouts in ``overlay`` / ``prior`` modes
        (:func:`workbench.layout.load_model`; e.g. one trained with ``workbench
        train-layout`` on rooms like the training images). None: the shipped model.
        The detector keeps it and recovers its test images' layouts with it.

    Returns
    -------
    Detector, with ``metadata`` holding the counts, times and data provenance.

    Raises
    ------
    WorkbenchError
        No classes, an unknown prior mode, a class without positives, an empty
        negative set, no negative window could be sampled, or a layout model
        given for ``raw`` mode or not loadable.
    """
    opts = AcfOptions() if options is None else options
    layout_model = _layout_model(layout_model, prior)
    members = []
    with _layouts_on_disk(prior):
        for seed in member_seeds(rng, opts.n_ensemble):
            members.append(_train(dataset, classes=classes, options=opts, prior=prior,
                                  progress=progress, rng=seed, negatives=negatives,
                                  n_jobs=n_jobs, layouts=layouts, box_regression=box_regression,
                                  layout_model=layout_model))
            opts = members[0].options  # one pyramid: the first member's lambdas for all
        detector = members[0] if len(members) == 1 else pooled_detector(members)
        if opts.thin_stretch is not None:
            detector = add_thin_models(detector, dataset, stretch=opts.thin_stretch,
                                       max_aspect=opts.thin_aspect,
                                       min_boxes=opts.min_shape_boxes, progress=progress,
                                       rng=member_seeds(rng, 1)[0], n_jobs=n_jobs,
                                       layouts=layouts, box_regression=box_regression,
                                       images=opts.thin_images, n_shapes=opts.thin_shapes)
    return detector


def _layout_model(model: Any, prior: str) -> Any:
    """The LayoutModel to train with: None (the shipped one), a model, or a path to load."""
    if model is None:
        return None
    if prior == "raw":
        raise WorkbenchError("a layout model is used by the overlay and prior modes only; "
                             "prior='raw' sees no layout")
    from workbench.layout.model_io import LayoutModel, load_model

    return model if isinstance(model, LayoutModel) else load_model(model)


def member_seeds(rng: int | np.random.Generator | None, n: int) -> list[Any]:
    """The random seeds of the ``n`` members of an ensemble (:attr:`AcfOptions.n_ensemble`).

    One member trains with ``rng`` itself, so ``n_ensemble`` 1 is the plain
    training; an integer seed ``s`` gives ``s, s + 1, ...``; a Generator or None
    draws the seeds.

    Examples
    --------
    >>> member_seeds(7, 3)
    [7, 8, 9]
    >>> len(set(member_seeds(None, 4)))
    4
    """
    if n == 1:
        return [rng]
    if isinstance(rng, (int, np.integer)):
        return [int(rng) + j for j in range(n)]
    seeds = np.random.default_rng(rng).choice(2**31, n, replace=False)
    return [int(s) for s in seeds]


def pooled_detector(members: Sequence[Detector]) -> Detector:
    """One detector holding the aspect models of every member of an ensemble.

    Detection scans all of them on the one channel pyramid, and
    ``AcfOptions.ensemble_fusion`` makes one set of boxes per class from the members'
    windows (:mod:`workbench.acf.fusion`: the members vote, or NMS keeps the best window
    of any; each member's confidences are calibrated on its own training scores, so they
    compare). Each model records its member (``ShapeModel.member``). The options,
    pyramid lambdas and provenance are the first member's; ``metadata["ensemble"]``
    lists each member's seed, models and training time, and ``train_seconds`` is their
    sum. Thin-object models added after pooling (``thin_stretch``) are one training
    shared by the members and count as member 0's.

    Raises
    ------
    WorkbenchError
        No members, or members of other classes, layout modes or channels than the
        first's (they could not share its pyramid).
    """
    if not members:
        raise WorkbenchError("an ensemble needs at least one trained detector")
    first = members[0]
    for m in members[1:]:
        if (list(m.classes) != list(first.classes) or m.prior != first.prior
                or m.options.channels != first.options.channels
                or m.options.vp_lines != first.options.vp_lines or m.filters is not None
                or first.filters is not None
                or layout_model_fingerprint(m.layout_model)
                != layout_model_fingerprint(first.layout_model)):
            raise WorkbenchError(
                f"ensemble members must share classes, layout mode, layout model and channels "
                f"(no LDCF "
                f"filters): {first.classes} / {first.prior} against {m.classes} / {m.prior}")
    metadata = dict(first.metadata)
    metadata["ensemble"] = [{"rng": m.metadata.get("rng"), "n_models": len(m.models),
                             "train_seconds": m.metadata.get("train_seconds")}
                            for m in members]
    metadata["train_seconds"] = round(sum(float(m.metadata.get("train_seconds") or 0)
                                          for m in members), 1)
    models = [replace(s, member=j) for j, m in enumerate(members) for s in m.models]
    return Detector(list(first.classes), models, first.options,
                    prior=first.prior, metadata=metadata, filters=first.filters,
                    layout_model=first.layout_model)


@contextmanager
def _layouts_on_disk(prior: str) -> Iterator[None]:
    """A temporary layout disk cache for one training, when no folder is set.

    Training prepares its images again at every stage once they exceed the memory
    budget of :class:`_Images` (900 images of 640 x 480 do), and the memory cache of
    :func:`~workbench.acf.prior.recover_confidences` holds 32 images: without a disk
    cache each layout would be recovered once per stage. The entries are float16
    either way, so the trained detector is the same with and without it.
    """
    from workbench.acf import layout_cache

    if prior == "raw" or layout_cache.directory() is not None:
        yield
        return
    with tempfile.TemporaryDirectory(prefix="workbench-layouts-") as folder:
        layout_cache.set_directory(folder)
        try:
            yield
        finally:
            layout_cache.set_directory(None)


def _train(dataset: Dataset, classes: Sequence[str], options: AcfOptions | None, prior: str,
           progress: bool, rng: int | np.random.Generator | None, negatives: Dataset | None,
           n_jobs: int, layouts: str, box_regression: bool | Any,
           layout_model: Any = None) -> Detector:
    """:func:`train_detector` without the temporary layout cache."""
    t_start = time.perf_counter()
    opts = options or AcfOptions()
    gen = np.random.default_rng(rng)
    classes = [str(c) for c in classes]
    if not classes:
        raise WorkbenchError("classes must name at least one class, e.g. classes=['door']")
    if prior not in PRIOR_MODES:
        raise WorkbenchError(f"prior must be one of {PRIOR_MODES}, got {prior!r}")
    if layouts not in ("recover", "annotation"):
        raise WorkbenchError(f"layouts must be 'recover' or 'annotation', got {layouts!r}")
    if len(dataset) == 0:
        raise WorkbenchError(f"training set {dataset.name!r} has no images", path=dataset.name)
    if negatives is not None and len(negatives) == 0:
        raise WorkbenchError(f"negative set {negatives.name!r} is empty; pass images without "
                             f"the classes or leave negatives=None", path=negatives.name)
    gts, counts = _collect_boxes(dataset, classes, opts)
    if counts["small"]:
        warnings.warn(f"{dataset.name}: skipped {counts['small']} boxes smaller than "
                      f"{opts.min_box_px:g} px", stacklevel=3)  # the caller of train_detector
    # ---- aspect models per class
    specs: list[ShapeSpec] = []
    for c in classes:
        wh = np.concatenate([g.pos[c][:, 2:] for g in gts])
        if len(wh) == 0:
            raise WorkbenchError(f"class {c!r} has no positive boxes (>= {opts.min_box_px:g} px) "
                                 f"in {dataset.name}; label some or drop the class",
                                 path=dataset.name)
        s, _ = shape_specs(c, wh, shrink=opts.channels.shrink,
                           object_training_size=opts.object_training_size,
                           model_ds=opts.model_ds, pad_frac=opts.model_ds_pad_frac,
                           n_shapes=1 if opts.model_ds is not None else opts.n_shapes,
                           cover=opts.window_cover, min_per_shape=opts.min_shape_boxes,
                           ldcf=opts.filters is not None)
        specs.extend(s)
    small = _small_fraction(specs, gts, classes)
    if opts.auto_upsample and opts.pyramid.n_oct_up == 0 and small > 0.1:
        # objects under the smallest window are found only on an upsampled octave
        # (the toolbox's nOctUp): without it the recall is capped at 1 - small
        opts = replace(opts, pyramid=replace(opts.pyramid, n_oct_up=1))
    if opts.vp_lines and prior != "prior":  # line channels are part of the prior mode
        opts = replace(opts, vp_lines=False)
    if opts.wall_views and prior != "prior":  # so are the wall views
        opts = replace(opts, wall_views=False)
    images = _Images(dataset, prior, n_jobs, layouts=layouts, vp_lines=opts.vp_lines,
                     layout_model=layout_model)
    # ---- lambdas (chnsScaling) on a few training images
    if opts.pyramid.lambdas is None:
        pick = gen.choice(len(dataset), min(6, len(dataset)), replace=False)
        prepared = [images.prepare(int(i)) for i in pick]
        lam = estimate_lambdas([p[0] for p in prepared], channel_options=opts.channels,
                               extra=None if prior != "prior" else [p[1] for p in prepared])
        opts = replace(opts, pyramid=replace(opts.pyramid, lambdas=tuple(round(v, 4)
                                                                          for v in lam)))
    # ---- positives
    pos_feats: list[list[np.ndarray]] = [[] for _ in specs]
    with_pos = [i for i, g in enumerate(gts) if any(len(v) for v in g.pos.values())]
    # ---- LDCF filters (acfTrain's chnsCorrelation), on the unjittered positives
    filters = None
    if opts.filters is not None:
        filters, ldcf_report = _learn_filters(images, gts, with_pos, specs, classes, opts,
                                              progress)

    jitter_seeds = gen.integers(0, 2**31, len(gts))

    def positives(i: int, img: np.ndarray, ex: np.ndarray | None) -> list[tuple[int, np.ndarray]]:
        out = []
        r = np.random.default_rng(jitter_seeds[i])
        for c in classes:
            bx = gts[i].pos[c]
            if len(bx) == 0:
                continue
            photometric = opts.photometric if (opts.photometric_classes is None
                                               or c in opts.photometric_classes) else 0.0
            idx = [k for k, s in enumerate(specs) if s.label == c]
            for b, ks in zip(bx, _share_shapes([specs[k] for k in idx], bx[:, 2:],
                                               opts.shape_share), strict=True):
                for j in ks:
                    k = idx[int(j)]
                    out.append((k, crop_window(img, b, specs[k], extra=ex, options=opts,
                                               filters=filters)))
                    if opts.flip:
                        out.append((k, crop_window(img, b, specs[k], extra=ex, options=opts,
                                                   flip=True, filters=filters)))
                    for _ in range(opts.n_jitter):
                        jb = _jittered(b, opts.jitter, r)
                        fl = bool(opts.flip and r.random() < 0.5)
                        pm = (photometric_jitter(photometric, r) if photometric > 0
                              else None)
                        sh = (float(r.uniform(-opts.jitter_shear, opts.jitter_shear))
                              if opts.jitter_shear > 0 else 0.0)
                        rot = (float(r.uniform(-opts.jitter_rotate, opts.jitter_rotate))
                               if opts.jitter_rotate > 0 else 0.0)
                        out.append((k, crop_window(img, jb, specs[k], extra=ex, options=opts,
                                                   flip=fl, photometric=pm, shear=sh,
                                                   filters=filters, rotate=rot)))
        return out

    for res in _progress(images.map(positives, with_pos), len(with_pos), "positives", progress):
        for k, f in res:
            pos_feats[k].append(f)
    x_pos = []
    for k, spec in enumerate(specs):
        if not pos_feats[k]:
            raise WorkbenchError(f"aspect model {k} of class {spec.label!r} got no positives; "
                                 f"set n_shapes=1")
        xp = np.stack(pos_feats[k])
        if opts.n_pos is not None and len(xp) > opts.n_pos:
            xp = xp[gen.choice(len(xp), opts.n_pos, replace=False)]
        x_pos.append(xp)
    # ---- stages
    detector = Detector(classes, [ShapeModel(s, _empty_trees(opts.tree_depth)) for s in specs],
                        opts, prior, filters=filters, layout_model=layout_model)
    neg_source = ConcatDatasetIndex(dataset, negatives)
    sets = [images] + ([_Images(negatives, prior, 1, cache_mb=256, layouts=layouts,
                                vp_lines=opts.vp_lines, prepared_mb=512,
                                layout_model=layout_model)]
                       if negatives is not None
                       else [])
    x_neg: list[np.ndarray] = [np.zeros((0, len(x_pos[k][0])), np.float32) for k in
                               range(len(specs))]
    stage_log = []
    for stage, n_weak in enumerate(opts.n_weak):
        t0 = time.perf_counter()
        new = _sample_negatives(detector, neg_source, sets, gts, stage, opts, gen, progress,
                                n_jobs)
        for k in range(len(specs)):
            if len(new[k]):
                x_neg[k] = np.concatenate([new[k], x_neg[k]])[: opts.n_acc_neg]
        if stage == 0 and any(len(x) == 0 for x in x_neg):
            raise WorkbenchError(f"no negative windows could be sampled from {dataset.name}: "
                                 f"images are too small for the model or fully covered by boxes;"
                                 f" add images without objects (negatives=)")
        models = []
        for k, spec in enumerate(specs):
            if len(x_neg[k]) == 0:  # nothing left to mine: keep the model of the last stage
                models.append(detector.models[k])
                continue
            trees = train_boosted(x_pos[k], x_neg[k], n_weak=n_weak, depth=opts.tree_depth,
                                  n_bins=opts.n_bins, frac_ftrs=opts.frac_ftrs, rng=gen)
            models.append(ShapeModel(spec, trees, n_pos=len(x_pos[k]), n_neg=len(x_neg[k])))
        detector = replace(detector, models=models)
        stage_log.append({"stage": stage, "n_weak": n_weak,
                          "n_new_neg": [int(len(v)) for v in new],
                          "seconds": round(time.perf_counter() - t0, 2)})
    # ---- casc_cal and calibration
    models = []
    for k, m in enumerate(detector.models):
        t = m.trees
        trees = BoostedTrees(t.fids, t.thrs, t.hs + np.float32(opts.casc_cal), t.losses)
        sp = trees.scores(x_pos[k])
        sn = trees.scores(x_neg[k])
        models.append(replace(m, trees=trees, calibration=_calibrate(sp, sn)))
    detector = replace(detector, models=models)
    # ---- rejection traces (workbench.acf.cascade), on the training images' pyramids
    if opts.casc_recall is not None:
        from workbench.acf.cascade import fit_rejection_traces

        detector = fit_rejection_traces(detector, images, gts, with_pos,
                                        recall=opts.casc_recall, rng=gen)
    # ---- box regression (workbench.acf.regression), on the final model's pyramid windows
    if box_regression is not False and box_regression is not None:
        from workbench.acf.regression import RegressionOptions, fit_detector_regressors

        reg_opts = box_regression if isinstance(box_regression, RegressionOptions) else None
        detector = fit_detector_regressors(detector, images, gts, with_pos, options=reg_opts,
                                           rng=gen, image_groups=dataset_groups(dataset))
    detector.metadata.update({
        "training_data": [dataset.name] + ([negatives.name] if negatives is not None else []),
        "n_images": len(dataset),
        "n_positives": {s.label + f"/{k}": int(len(x_pos[k])) for k, s in enumerate(specs)},
        "n_skipped_small": counts["small"],
        "stages": stage_log,
        "train_seconds": round(time.perf_counter() - t_start, 1),
        "rng": rng if isinstance(rng, int) else None,
        "layouts": layouts if prior != "raw" else None,
        "layout_model": layout_model_provenance(layout_model) if prior != "raw" else None,
        "small_positive_fraction": round(small, 4),
    })
    if filters is not None:
        detector.metadata["ldcf"] = ldcf_report
    return detector


def _learn_filters(images: _Images, gts: list[_Gt], with_pos: list[int],
                   specs: list[ShapeSpec], classes: Sequence[str], opts: AcfOptions,
                   progress: bool) -> tuple[np.ndarray, dict[str, Any]]:
    """LDCF filters from the channels of every training box's crop (no flips, no jitter).

    Each box is cropped once, to its nearest aspect model's ``model_ds_pad`` (the
    toolbox's ``IsOrig1``); the filters are shared by all models and classes, since
    they share the pyramid.
    """
    w_filter, n_filter = opts.filters

    def crops(i: int, img: np.ndarray, ex: np.ndarray | None) -> list[np.ndarray]:
        out = []
        for c in classes:
            bx = gts[i].pos[c]
            idx = [k for k, s in enumerate(specs) if s.label == c]
            if len(bx) == 0:
                continue
            for b, j in zip(bx, assign_shapes([specs[k] for k in idx], bx[:, 2:]), strict=True):
                spec = specs[idx[int(j)]]
                f = crop_window(img, b, spec, extra=ex, options=opts)
                out.append(f.reshape(-1, spec.model_ds_pad[0] // opts.channels.shrink,
                                     spec.model_ds_pad[1] // opts.channels.shrink))
        return out

    windows = [w for res in _progress(images.map(crops, with_pos), len(with_pos),
                                      "LDCF filters", progress) for w in res]
    cov = patch_covariance(windows, w_filter)
    filters = filters_from_covariance(cov, n_filter)
    kept = variance_kept(cov, n_filter)
    report = {"w_filter": int(w_filter), "n_filter": int(n_filter),
              "n_windows": len(windows), "shape": list(filters.shape),
              "variance_kept": [round(float(v), 4) for v in kept]}
    return filters, report


def calibrate_cascade(detector: Detector, dataset: Dataset, *, recall: float = 0.98,
                      layouts: str = "recover", n_jobs: int = 2,
                      rng: int | np.random.Generator | None = 0) -> Detector:
    """Fit the soft-cascade rejection traces of a trained detector on a data set.

    The step ``train_detector`` runs when ``casc_recall`` is set
    (:func:`workbench.acf.cascade.fit_rejection_traces`), for a detector trained
    without it: pass its training set (or a labelled set like it); the trees are
    unchanged, only where the cascade stops evaluating a window.

    Parameters
    ----------
    detector : Detector
    dataset : Dataset with boxes of the detector's classes
    recall : fraction of the boxes whose windows the cascade must keep, in (0, 1]
    layouts, n_jobs : as in :func:`train_detector`
    rng : seed or Generator

    Returns
    -------
    Detector with ``rejection`` on every model and ``options.casc_recall = recall``
    """
    from workbench.acf.cascade import fit_rejection_traces

    if not 0 < recall <= 1:
        raise WorkbenchError(f"casc_recall must be in (0, 1], got {recall}")
    if detector.stretches:
        raise WorkbenchError("calibrate_cascade does not fit thin-object models (their "
                             "pyramid is of the stretched image); train the detector with "
                             "casc_recall instead")
    gts, with_pos, images = _fitting_images(detector, dataset, layouts, n_jobs, "the cascade")
    out = fit_rejection_traces(detector, images, gts, with_pos, recall=recall, rng=rng)
    out.metadata["rejection"]["data"] = dataset.name
    return replace(out, options=replace(out.options, casc_recall=recall))


def _fitting_images(detector: Detector, dataset: Dataset, layouts: str, n_jobs: int,
                    what: str) -> tuple[list[_Gt], list[int], _Images]:
    """The boxes, the images holding one, and the prepared images a trained detector's
    post-training step (``what``: its cascade, its box regressors) fits on."""
    gts, _ = _collect_boxes(dataset, detector.classes, detector.options)
    with_pos = [i for i, g in enumerate(gts) if any(len(v) for v in g.pos.values())]
    if not with_pos:
        raise WorkbenchError(f"{dataset.name} has no boxes of {detector.classes} to fit "
                             f"{what} on", path=dataset.name)
    images = _Images(dataset, detector.prior, n_jobs, layouts=layouts,
                     vp_lines=detector.options.vp_lines, layout_model=detector.layout_model)
    return gts, with_pos, images


class ConcatDatasetIndex:
    """(dataset, index) pairs over the training set and the optional negative set."""

    def __init__(self, dataset: Dataset, negatives: Dataset | None) -> None:
        self.parts = [dataset] + ([negatives] if negatives is not None else [])

    def pairs(self) -> list[tuple[int, int]]:
        return [(p, i) for p, d in enumerate(self.parts) for i in range(len(d))]


def _empty_trees(depth: int = 2) -> BoostedTrees:
    n_nodes = 2 ** depth - 1
    return BoostedTrees(np.zeros((0, n_nodes), np.int32), np.zeros((0, n_nodes), np.float32),
                        np.zeros((0, n_nodes + 1), np.float32), np.zeros(0))


def _sample_negatives(detector: Detector, source: ConcatDatasetIndex, sets: list[_Images],
                      gts: list[_Gt], stage: int, opts: AcfOptions, gen: np.random.Generator,
                      progress: bool, n_jobs: int) -> list[np.ndarray]:
    """Random windows (stage 0) or hard negatives (later stages) for every model."""
    n_models = len(detector.models)
    want = opts.n_neg
    got: list[list[np.ndarray]] = [[] for _ in range(n_models)]
    counts = np.zeros(n_models, int)
    pairs = source.pairs()
    order = gen.permutation(len(pairs))
    seeds = gen.integers(0, 2**31, len(pairs))
    # few images: take more windows from each so that a stage still gets ~n_neg
    per_image = max(opts.n_per_neg, int(np.ceil(want / max(len(pairs), 1))))

    def job(j: int) -> list[np.ndarray]:
        part, i = pairs[j]
        img, ex = sets[part].prepare(i)
        if img.shape[0] < detector.min_ds[0] or img.shape[1] < detector.min_ds[1]:
            return [np.zeros((0, 0), np.float32)] * n_models
        pyr = detector.pyramid(img, ex)
        r = np.random.default_rng(seeds[j])
        out = []
        for _k, m in enumerate(detector.models):
            if part == 0 and m.spec.label in gts[i].unlabelled:
                # its objects are not boxed here (Annotation.labelled): any window may be one
                out.append(np.zeros((0, 0), np.float32))
                continue
            avoid = gts[i].avoid[m.spec.label] if part == 0 else np.zeros((0, 4))
            if stage == 0:
                b, where = _random_windows(pyr, m.spec, pyr.shrink, per_image * 4, r)
                score = r.random(len(b))
            else:
                b, score, where = scan_pyramid(pyr, m, stride=opts.stride,
                                               casc_thr=opts.casc_thr)
            if len(b) and len(avoid):
                ok = box_iou(b, avoid).max(axis=1) < 0.3
                b, score, where = b[ok], score[ok], where[ok]
            if len(b) == 0:
                out.append(np.zeros((0, 0), np.float32))
                continue
            keep = nms(b, score, overlap=opts.nms_overlap)[:per_image]
            # features of a window cropped from the image exactly like a positive
            # (acfTrain's sampleWins): windows read from the (approximated, zero-padded)
            # pyramid differ systematically from the crops, and boosting learns that
            # difference instead of the object
            out.append(window_crops(img, b[keep], m.spec, extra=ex, options=opts,
                                    filters=detector.filters))
        return out

    chunk = max(2, 2 * n_jobs)
    done = 0
    bar = _progress(iter(()), len(pairs), f"stage {stage} negatives", progress)
    with ThreadPoolExecutor(max(1, n_jobs)) as pool:
        while done < len(order) and counts.min() < want:
            batch = order[done: done + chunk]
            done += len(batch)
            for res in pool.map(job, batch):
                for k, f in enumerate(res):
                    if len(f) and counts[k] < want:
                        got[k].append(f[: want - counts[k]])
                        counts[k] += len(got[k][-1])
            if hasattr(bar, "update"):
                bar.update(len(batch))
    if hasattr(bar, "close"):
        bar.close()
    return [np.concatenate(g) if g else np.zeros((0, 0), np.float32) for g in got]


def window_crops(image: np.ndarray, boxes_xywh: np.ndarray, spec: ShapeSpec, *,
                 extra: np.ndarray | None = None,
                 options: AcfOptions | None = None,
                 filters: np.ndarray | None = None) -> np.ndarray:
    """Features of object windows cropped from an image like positives -> (n, F) float32.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB (the prepared image of the prior mode)
    boxes_xywh : (n, 4) ndarray, object windows (x, y, w, h) in pixels
    spec : ShapeSpec of the model
    extra : (H, W, K) float32 prior channels, optional
    filters : the detector's LDCF filters, optional (:func:`crop_window`)
    """
    b = np.asarray(boxes_xywh, float).reshape(-1, 4)
    if len(b) == 0:
        return np.zeros((0, 0), np.float32)
    return np.stack([crop_window(image, box, spec, extra=extra, options=options,
                                 filters=filters) for box in b])


def _random_windows(pyr: Pyramid, spec: ShapeSpec, sh: int, n: int,
                    r: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    mh, mw = spec.model_ds_pad[0] // sh, spec.model_ds_pad[1] // sh
    levels = [k for k, d in enumerate(pyr.data) if d.shape[1] >= mh and d.shape[2] >= mw]
    if not levels:
        return np.zeros((0, 4)), np.zeros((0, 3), np.int64)
    # levels weighted by their number of windows
    sizes = np.array([(pyr.data[k].shape[1] - mh + 1) * (pyr.data[k].shape[2] - mw + 1)
                      for k in levels], float)
    lev = r.choice(levels, n, p=sizes / sizes.sum())
    rows = np.array([r.integers(0, pyr.data[k].shape[1] - mh + 1) for k in lev])
    cols = np.array([r.integers(0, pyr.data[k].shape[2] - mw + 1) for k in lev])
    off_y = (spec.model_ds_pad[0] - spec.model_ds[0]) / 2
    off_x = (spec.model_ds_pad[1] - spec.model_ds[1]) / 2
    sy, sx = pyr.scaleshw[lev, 0], pyr.scaleshw[lev, 1]
    b = np.stack([(cols * sh - pyr.pad[1] * sh + off_x) / sx,
                  (rows * sh - pyr.pad[0] * sh + off_y) / sy,
                  spec.model_ds[1] / sx, spec.model_ds[0] / sy], axis=1)
    return b, np.stack([lev, rows, cols], axis=1).astype(np.int64)


def _calibrate(scores_pos: np.ndarray, scores_neg: np.ndarray) -> tuple[float, float]:
    """Logistic fit ``P(object | score)`` on the training scores (Platt scaling)."""
    from sklearn.linear_model import LogisticRegression

    x = np.r_[scores_pos, scores_neg].reshape(-1, 1)
    y = np.r_[np.ones(len(scores_pos)), np.zeros(len(scores_neg))]
    if len(np.unique(y)) < 2:
        return (1.0, 0.0)
    lr = LogisticRegression(C=1.0, class_weight="balanced").fit(x, y)
    a, b = float(lr.coef_[0, 0]), float(lr.intercept_[0])
    # training scores are nearly separable: an unbounded slope squashes every
    # confidence to 0 or 1 (ties that destroy the ranking a PR curve needs). Keep
    # |a * s + b| <= 12 over the training scores so the confidence stays strictly
    # monotone in the boosted score (float64 resolves sigmoid(z) up to z ~ 36).
    span = float(np.abs(x).max()) if len(x) else 1.0
    a_max = 12.0 / max(span, 1e-6)
    if a > a_max:
        b *= a_max / a
        a = a_max
    return (max(a, 1e-6), b)


def fit_box_regression(detector: Detector, dataset: Dataset, *, options: Any = None,
                       layouts: str = "recover", n_jobs: int = 2,
                       rng: int | np.random.Generator | None = 0) -> Detector:
    """Fit (again) the box regressors of a trained detector on a data set.

    The step ``train_detector`` ends with
    (:func:`workbench.acf.regression.fit_detector_regressors`), on its own: the trees
    and cascade stay, each aspect model's regressor is chosen anew by the
    cross-validation of ``options`` (the data set's ``groups=`` rule groups its
    folds). Pass the detector's training set: a model trained before a change of the
    criterion (``RegressionOptions.criterion``) is brought up to date without
    training its trees again. Thin-object models are fit on the images stretched as
    in their training (:class:`~workbench.acf.thin.StretchedDataset` of the images
    holding thin boxes).

    Parameters
    ----------
    detector : Detector
    dataset : Dataset with boxes of the detector's classes
    options : RegressionOptions or None (the defaults)
    layouts, n_jobs : as in :func:`train_detector`
    rng : seed or Generator

    Returns
    -------
    Detector with new ``regressor`` on every model (None where none was kept) and
    ``metadata["box_regression"]`` describing the choice, with the data set's name
    """
    from workbench.acf.thin import StretchedDataset, thin_image_indices

    gen = np.random.default_rng(rng)
    new: dict[int, tuple[ShapeModel, dict]] = {}
    for s in [1.0, *detector.stretches]:
        # thin-object models (stretch > 1) fit on the images stretched as in their training
        which = [k for k, m in enumerate(detector.models) if m.spec.stretch == s]
        models = [replace(detector.models[k], spec=replace(detector.models[k].spec, stretch=1.0))
                  for k in which]
        classes = [c for c in detector.classes if any(m.spec.label == c for m in models)]
        part = dataset
        if s != 1:
            max_aspect = float(detector.metadata.get("thin", {}).get("max_aspect", 0.2))
            part = StretchedDataset(dataset.subset(thin_image_indices(dataset, classes,
                                                                      max_aspect)), s, max_aspect)
        fit = _refit_regressors(replace(detector, classes=classes, models=models), part,
                                options, layouts, n_jobs, gen)
        info = fit.metadata["box_regression"]
        for k, m, rep in zip(which, fit.models, info["models"], strict=True):
            new[k] = (replace(m, spec=replace(m.spec, stretch=s)), rep)
    models = [new[k][0] for k in range(len(detector.models))]
    meta = {**detector.metadata, "box_regression": {
        **info, "models": [new[k][1] for k in range(len(models))], "data": dataset.name,
        "n_train": [0 if m.regressor is None else int(m.regressor.n_train) for m in models]}}
    return replace(detector, models=models, metadata=meta)


def _refit_regressors(detector: Detector, dataset: Dataset, options: Any, layouts: str,
                      n_jobs: int, gen: np.random.Generator) -> Detector:
    """:func:`fit_box_regression` of the models of one stretch."""
    from workbench.acf.regression import fit_detector_regressors

    gts, with_pos, images = _fitting_images(detector, dataset, layouts, n_jobs,
                                            "box regressors")
    return fit_detector_regressors(detector, images, gts, with_pos, options=options, rng=gen,
                                   image_groups=dataset_groups(dataset))
