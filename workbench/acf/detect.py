"""Sliding-window detection over the channel pyramid (``acfDetect``) and greedy NMS.

All class and aspect models are evaluated on one shared pyramid per image; each
window runs through its model's trees with a constant soft cascade
(``casc_thr``), the survivors are mapped back to image boxes, calibrated to a
confidence in [0, 1] (a logistic fit of the training scores), gated by the layout
in ``prior`` mode and suppressed per class by greedy NMS over the smaller area
(``bbNms`` type ``maxg``, overlap 0.65, ``ovrDnm`` ``min``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from workbench.acf._kernels import scan_level_models, scan_level_models_deep
from workbench.acf.boosting import BoostedTrees
from workbench.acf.fusion import fuse_members
from workbench.acf.ldcf import check_filters, decorrelate
from workbench.acf.options import AcfOptions
from workbench.acf.prior import (
    N_LINE_CHANNELS,
    N_PRIOR_CHANNELS,
    gate_mask,
    layout_confidences,
    overlay_image,
    prior_stack,
    recover_confidences,
)
from workbench.acf.pyramid import Pyramid, chns_pyramid
from workbench.acf.regression import clip_boxes
from workbench.acf.shapes import ShapeSpec
from workbench.annotation import Box
from workbench.errors import WorkbenchError
from workbench.imageio import as_rgb_uint8

__all__ = ["ShapeModel", "Detector", "nms", "scan_pyramid", "scan_pyramid_models"]


@dataclass
class ShapeModel:
    """One boosted classifier: a class, an aspect window and its trees.

    Attributes
    ----------
    spec : ShapeSpec
    trees : BoostedTrees
    calibration : (2,) float, confidence = 1 / (1 + exp(-(a * score + b)))
    n_pos, n_neg : training windows of the last stage
    regressor : BoxRegressor or None, box regression of the windows
        (:mod:`workbench.acf.regression`); None = the model window as is
    rejection : (n_weak,) float32 ndarray or None, the soft cascade's rejection trace:
        a window is dropped after tree ``t`` when its running score is at most
        ``min(casc_thr, rejection[t])`` (:mod:`workbench.acf.cascade`);
        None = the constant ``casc_thr`` of the toolbox
    member : int, the ensemble member the model was trained in (0 .. n_ensemble - 1;
        :func:`workbench.acf.train.pooled_detector`), for ``ensemble_fusion``
    """

    spec: ShapeSpec
    trees: BoostedTrees
    calibration: tuple[float, float] = (1.0, 0.0)
    n_pos: int = 0
    n_neg: int = 0
    regressor: Any = None  # workbench.acf.regression.BoxRegressor, applied before NMS
    rejection: np.ndarray | None = None
    member: int = 0


def nms(boxes_xywh: np.ndarray, scores: np.ndarray, *, overlap: float = 0.65,
        max_keep: int | None = None) -> np.ndarray:
    """Greedy NMS with overlap = intersection over the smaller area.

    Parameters
    ----------
    boxes_xywh : (n, 4) ndarray, (x, y, w, h) pixels
    scores : (n,) ndarray
    overlap : suppress a box whose overlap with a kept higher-scoring box exceeds this
    max_keep : stop after this many boxes are kept (None = all); the boxes are kept
        best first, so the result is the first ``max_keep`` of the full run

    Returns
    -------
    (k,) int ndarray, indices kept, best first

    Examples
    --------
    >>> b = np.array([[0, 0, 10, 10], [1, 1, 8, 8], [20, 0, 10, 10]], float)
    >>> nms(b, np.array([0.9, 0.8, 0.7])).tolist()
    [0, 2]
    """
    b = np.asarray(boxes_xywh, float).reshape(-1, 4)
    order = np.argsort(-np.asarray(scores, float), kind="stable")
    x0, y0 = b[:, 0], b[:, 1]
    x1, y1 = b[:, 0] + b[:, 2], b[:, 1] + b[:, 3]
    area = b[:, 2] * b[:, 3]
    keep = []
    alive = np.ones(len(b), bool)
    for i in order:
        if not alive[i]:
            continue
        keep.append(i)
        if max_keep is not None and len(keep) >= max_keep:
            break
        alive[i] = False
        rest = np.nonzero(alive)[0]
        if rest.size == 0:
            break
        iw = np.minimum(x1[i], x1[rest]) - np.maximum(x0[i], x0[rest])
        ih = np.minimum(y1[i], y1[rest]) - np.maximum(y0[i], y0[rest])
        inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
        ov = inter / np.minimum(area[i], area[rest])
        alive[rest[ov > overlap]] = False
    return np.array(keep, np.int64)


def scan_pyramid(
    pyr: Pyramid, model: ShapeModel, *, stride: int, casc_thr: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Windows of one model over all levels that pass the soft cascade.

    Returns
    -------
    boxes : (K, 4) float ndarray, (x, y, w, h) in image pixels of the object window
    scores : (K,) float32 raw boosted scores
    where : (K, 3) int ndarray, (level, row, col) of each window in cells
    """
    return scan_pyramid_models(pyr, [model], stride=stride, casc_thr=casc_thr)[0]


def _pack_models(models: list[ShapeModel], shrink: int,
                 casc_thr: float = -1.0, casc_margin: float = 0.0) -> tuple[np.ndarray, ...]:
    """Concatenated trees of several models, node features as (channel, row, col).

    The per-tree rejection thresholds are ``casc_thr``, lowered to a model's
    ``rejection`` trace minus ``casc_margin`` where it has one.
    """
    n_nodes = np.shape(models[0].trees.fids)[-1]  # one depth (scan_pyramid_models groups)
    fc, fr, fq, thrs, hs, rej = [], [], [], [], [], []
    mh = np.array([m.spec.model_ds_pad[0] // shrink for m in models], np.int64)
    mw = np.array([m.spec.model_ds_pad[1] // shrink for m in models], np.int64)
    for m, h_, w_ in zip(models, mh, mw, strict=True):
        f = np.asarray(m.trees.fids, np.int64).reshape(-1, n_nodes)
        fc.append(f // (h_ * w_))
        fr.append((f % (h_ * w_)) // w_)
        fq.append(f % w_)
        thrs.append(np.asarray(m.trees.thrs, np.float32).reshape(-1, n_nodes))
        hs.append(np.asarray(m.trees.hs, np.float32).reshape(-1, n_nodes + 1))
        r = np.full(len(f), casc_thr, np.float32)
        if m.rejection is not None:
            trace = np.asarray(m.rejection, np.float32)
            if casc_margin:
                trace = trace - np.float32(casc_margin)
            r = np.minimum(r, trace)
        rej.append(r)
    t_start = np.r_[0, np.cumsum([len(f) for f in fc])].astype(np.int64)
    return (np.concatenate(fc), np.concatenate(fr), np.concatenate(fq),
            np.ascontiguousarray(np.concatenate(thrs)), np.ascontiguousarray(np.concatenate(hs)),
            np.concatenate(rej), t_start, mh, mw)


def _packed_models(models: list[ShapeModel], shrink: int, casc_thr: float,
                   cache: dict | None, casc_margin: float = 0.0) -> tuple[np.ndarray, ...]:
    """:func:`_pack_models`, kept in ``cache`` (one entry) while the models are the same.

    The key is the identity of each model and of its trees; the entry holds
    references to them, so the identities cannot be reused while it is cached.
    """
    if cache is None:
        return _pack_models(models, shrink, casc_thr, casc_margin)
    key = (shrink, float(casc_thr), float(casc_margin), tuple(id(m) for m in models),
           tuple(id(m.trees) for m in models))
    hit = cache.get("packed")
    if hit is not None and hit[0] == key:
        return hit[2]
    packed = _pack_models(models, shrink, casc_thr, casc_margin)
    cache["packed"] = (key, [(m, m.trees) for m in models], packed)
    return packed


def scan_pyramid_models(
    pyr: Pyramid, models: list[ShapeModel], *, stride: int, casc_thr: float,
    cache: dict | None = None, casc_margin: float = 0.0,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`scan_pyramid` of several models, all in one pass over each level.

    Depth-2 trees run breadth first over the windows alive (see
    :func:`workbench.acf._kernels.scan_level_models`); windows and scores equal
    :func:`~workbench.acf._kernels.scan_level` per model bit for bit. Trees of other
    depths run depth first (:func:`~workbench.acf._kernels.scan_level_models_deep`),
    models of different depths in one scan per depth.

    Parameters
    ----------
    cache : dict, optional
        Keeps the models' packed trees between calls (a detector passes its own).
    casc_margin : float
        Subtracted from every model's rejection trace (``AcfOptions.casc_margin``).

    Returns
    -------
    list of (boxes, scores, where) per model, as :func:`scan_pyramid` returns them
    """
    sh = pyr.shrink
    step = max(1, stride // sh)
    if not models:
        return []
    depths = [int(np.shape(m.trees.fids)[-1]) for m in models]
    if len(set(depths)) > 1:  # models of several tree depths: one scan per depth
        out: list = [None] * len(models)
        for d in sorted(set(depths)):
            idx = [k for k, dk in enumerate(depths) if dk == d]
            for k, r in zip(idx, scan_pyramid_models(pyr, [models[k] for k in idx],
                                                     stride=stride, casc_thr=casc_thr,
                                                     casc_margin=casc_margin), strict=True):
                out[k] = r
        return out
    fc, fr, fq, thrs, hs, rej, t_start, mh, mw = _packed_models(models, sh, casc_thr, cache,
                                                                casc_margin)
    found: list[list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]] = [[] for _ in models]
    scan = scan_level_models if fc.shape[1] == 3 else scan_level_models_deep
    for lev, chns in enumerate(pyr.data):
        mods, rows, cols, sc = scan(np.ascontiguousarray(chns, np.float32), fc, fr, fq, thrs,
                                    hs, rej, t_start, mh, mw, step)
        if len(sc) == 0:
            continue
        bounds = np.searchsorted(mods, np.arange(len(models) + 1))
        for k in range(len(models)):
            a, b = bounds[k], bounds[k + 1]
            if b > a:
                found[k].append((lev, rows[a:b], cols[a:b], sc[a:b]))
    out = []
    for m, hits in zip(models, found, strict=True):
        if not hits:
            out.append((np.zeros((0, 4)), np.zeros(0, np.float32), np.zeros((0, 3), np.int64)))
            continue
        off_y = (m.spec.model_ds_pad[0] - m.spec.model_ds[0]) / 2
        off_x = (m.spec.model_ds_pad[1] - m.spec.model_ds[1]) / 2
        all_b, all_s, all_w = [], [], []
        for lev, rows, cols, sc in hits:
            sy, sx = pyr.scaleshw[lev]
            x = (cols * sh - pyr.pad[1] * sh + off_x) / sx
            y = (rows * sh - pyr.pad[0] * sh + off_y) / sy
            w = np.full(len(sc), m.spec.model_ds[1] / sx)
            h = np.full(len(sc), m.spec.model_ds[0] / sy)
            all_b.append(np.stack([x, y, w, h], axis=1))
            all_s.append(sc)
            all_w.append(np.stack([np.full(len(sc), lev), rows, cols], axis=1))
        out.append((np.concatenate(all_b), np.concatenate(all_s), np.concatenate(all_w)))
    return out


def base_channels(options: AcfOptions, prior: str) -> int:
    """Channels of the pyramid before LDCF: Dollár's ten, plus the prior's in ``prior`` mode.

    The prior's are the three face confidences and, with ``options.vp_lines``, the
    three line channels (:func:`workbench.acf.prior.prior_stack`).
    """
    if prior != "prior":
        return options.channels.n_channels
    return (options.channels.n_channels + N_PRIOR_CHANNELS
            + (N_LINE_CHANNELS if options.vp_lines else 0))


@dataclass
class Detector:
    """A multi-class, multi-aspect ACF detector.

    Attributes
    ----------
    classes : list of str
    models : list of ShapeModel (one or more per class)
    options : AcfOptions (with the fitted ``pyramid.lambdas``)
    prior : str, ``raw``, ``overlay`` or ``prior``
    metadata : dict, provenance (data sets, counts, times) saved with the model
    filters : (C, n_filter, w_filter, w_filter) float32 ndarray or None
        Learned LDCF filters (:mod:`workbench.acf.ldcf`), present exactly when
        ``options.filters`` is set: :meth:`pyramid` then returns the decorrelated
        channels (``C * n_filter`` channels at ``2 * shrink``).
    layout_model : LayoutModel or None
        The layout model whose recovered layouts the ``overlay`` / ``prior`` modes
        were trained on, and recover with at detection (``detect`` without a
        ``layout``); None is the shipped model (:func:`workbench.layout.load_model`).
        A model file keeps it (:mod:`workbench.acf.model_io`).
    """

    classes: list[str]
    models: list[ShapeModel]
    options: AcfOptions
    prior: str = "raw"
    metadata: dict[str, Any] = field(default_factory=dict)
    filters: np.ndarray | None = None
    layout_model: Any = field(default=None, repr=False, compare=False)
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        missing = [c for c in self.classes if not any(m.spec.label == c for m in self.models)]
        if missing:
            raise WorkbenchError(f"detector has no model for classes {missing}")
        if self.layout_model is not None:
            from workbench.layout.model_io import LayoutModel

            if not isinstance(self.layout_model, LayoutModel):
                raise WorkbenchError(f"layout_model must be a LayoutModel or None, got "
                                     f"{type(self.layout_model).__name__}")
            if self.prior == "raw":
                raise WorkbenchError("a raw detector sees no layout; layout_model is for the "
                                     "overlay and prior modes")
        want = self.options.filters
        if (want is None) != (self.filters is None):
            raise WorkbenchError(f"AcfOptions.filters is {want!r} but the detector "
                                 f"{'has no' if self.filters is None else 'has'} learned LDCF "
                                 f"filters; filters are learned in training, not switched "
                                 f"at detection")
        if self.filters is not None:
            check_filters(self.filters, n_channels=base_channels(self.options, self.prior))
            if self.filters.shape[1:3] != (want[1], want[0]):
                raise WorkbenchError(f"LDCF filters have shape {self.filters.shape}, not "
                                     f"AcfOptions.filters {want} (n_filter, w_filter); "
                                     f"re-train the model")
            grid = 2 * self.options.channels.shrink
            bad = [m.spec.model_ds_pad for m in self.models
                   if m.spec.model_ds_pad[0] % grid or m.spec.model_ds_pad[1] % grid]
            if bad:
                raise WorkbenchError(f"with LDCF filters model_ds_pad must be multiples of "
                                     f"2 * shrink = {grid}, got {bad}; re-train the model")

    def _group(self, stretch: float) -> list[ShapeModel]:
        """The models scanned on the image stretched by ``stretch`` (1: the image)."""
        return [m for m in self.models if m.spec.stretch == stretch]

    @property
    def stretches(self) -> list[float]:
        """Horizontal stretches of the thin-object models (:mod:`workbench.acf.thin`)."""
        return sorted({m.spec.stretch for m in self.models} - {1.0})

    @property
    def min_ds(self) -> tuple[int, int]:
        """Smallest object window (h, w) over the models of the image, pixels."""
        return self._min_ds(1.0)

    def _min_ds(self, stretch: float) -> tuple[int, int]:
        group = self._group(stretch)
        return (min(m.spec.model_ds[0] for m in group), min(m.spec.model_ds[1] for m in group))

    @property
    def pad(self) -> tuple[int, int]:
        """Pyramid padding (y, x) in pixels: the largest context margin of the models.

        With LDCF filters it is rounded up to a multiple of ``2 * shrink``, so that
        the padding stays whole cells of the decorrelated channels.
        """
        return self._pad(1.0)

    def _pad(self, stretch: float) -> tuple[int, int]:
        group = self._group(stretch)
        py = max((m.spec.model_ds_pad[0] - m.spec.model_ds[0]) // 2 for m in group)
        px = max((m.spec.model_ds_pad[1] - m.spec.model_ds[1]) // 2 for m in group)
        if self.filters is not None:
            g = 2 * self.options.channels.shrink
            py, px = -(-py // g) * g, -(-px // g) * g
        return (py, px)

    def prepare(self, image: np.ndarray, layout: Any = None
                ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The image the channels see, the prior channels and the face confidences."""
        image = as_rgb_uint8(image)
        if self.prior == "raw":
            return image, None, None
        if layout is None:
            conf = recover_confidences(image, model=self.layout_model)
        else:
            conf = layout_confidences(layout, image.shape[:2])
        if self.prior == "overlay":
            return overlay_image(image, conf), None, conf
        return image, prior_stack(image, conf, self.options.vp_lines), conf

    def pyramid(self, image: np.ndarray, extra: np.ndarray | None = None, *,
                stretch: float = 1.0) -> Pyramid:
        """The shared channel pyramid of a prepared image (decorrelated with LDCF filters).

        With ``stretch`` != 1 it is the pyramid of the thin-object models of that stretch,
        for an image already stretched (:meth:`stretched_pyramids`).
        """
        pyr = chns_pyramid(image, min_ds=self._min_ds(stretch), pad=self._pad(stretch),
                           channel_options=self.options.channels,
                           options=self.options.pyramid, extra=extra)
        return pyr if self.filters is None else decorrelate(pyr, self.filters)

    def stretched_pyramids(self, image: np.ndarray, extra: np.ndarray | None = None
                           ) -> dict[float, Pyramid]:
        """Pyramids of the prepared image stretched for each thin-object stretch."""
        from workbench.acf.thin import stretch_image

        out = {}
        for s in self.stretches:
            img = stretch_image(image, s)
            h, w = img.shape[:2]
            mh, mw = self._min_ds(s)
            if h >= mh and w >= mw:
                out[s] = self.pyramid(img, None if extra is None else stretch_image(extra, s),
                                      stretch=s)
        return out

    def detect(self, image: np.ndarray, *, layout: Any = None,
               min_score: float | None = None) -> list[Box]:
        """Detect every class in an image.

        Parameters
        ----------
        image : (H, W, 3) uint8 ndarray, RGB
        layout : RoomLayout, LayoutAnnotation, (H, W, 6) confidences or (H, W) label
            map; used in ``overlay`` and ``prior`` modes (None: recovered with
            :func:`workbench.layout.recover`, cached per image)
        min_score : drop boxes whose confidence is below this (default: keep all)

        Returns
        -------
        list of Box, ``score`` = calibrated confidence in [0, 1]; ``extra`` holds the
        raw boosted score (``acf_score``) and the aspect model index (``acf_model``)
        """
        img = as_rgb_uint8(image)
        h, w = img.shape[:2]
        if h < self.min_ds[0] or w < self.min_ds[1]:
            return []
        prepared, extra, conf = self.prepare(img, layout)
        pyr = self.pyramid(prepared, extra)
        thin = self.stretched_pyramids(prepared, extra) if self.stretches else None
        if not (self.options.wall_views and self.prior == "prior"):
            return self.detect_pyramid(pyr, conf=conf, min_score=min_score, stretched=thin)
        boxes = (self.detect_pyramid(pyr, conf=conf, stretched=thin)
                 + self.detect_wall_views(img, conf))
        return self._pooled(boxes, min_score)

    def detect_wall_views(self, image: np.ndarray, conf: np.ndarray) -> list[Box]:
        """Detections in the views of the walls the image shows obliquely, in image pixels.

        Each view (:func:`workbench.acf.wall_views.wall_views`, from the face
        confidences ``conf`` and the image's vanishing points) gets the image, the
        face confidences and the line segments re-projected into it, and is detected
        like an image; its boxes are mapped back (``extra["acf_view"]`` names the
        wall). Only the classes of ``options.wall_view_classes`` (None: all) are
        detected there. No vanishing points: no views.
        """
        from workbench.acf.prior import image_lines, line_channels, prior_channels
        from workbench.acf.wall_views import boxes_to_image, map_segments, wall_views, warp_view

        viewer = self._view_detector()
        lines = image_lines(image)
        if lines.directions is None:
            return []
        out: list[Box] = []
        for view in wall_views(lines.directions, lines.focal, lines.principal_point, conf):
            if view.size[1] < self.min_ds[0] or view.size[0] < self.min_ds[1]:
                continue  # smaller than every window
            v_img = warp_view(image, view)
            v_conf = warp_view(conf, view)
            v_extra = prior_channels(v_conf)
            if self.options.vp_lines:
                segs, member = map_segments(lines.segments, lines.membership, view)
                v_extra = np.concatenate(
                    [v_extra, line_channels(segs, member, v_img.shape[:2],
                                            width=max(1, round(2 / lines.scale)))], axis=2)
            found = viewer.detect_pyramid(viewer.pyramid(v_img, v_extra), conf=v_conf)
            if not found:
                continue
            xywh, ok = boxes_to_image(np.array([[b.x, b.y, b.w, b.h] for b in found]), view,
                                      image.shape[:2])
            out += [Box(*xy, label=b.label, score=b.score,
                        extra={**b.extra, "acf_view": view.face})
                    for xy, good, b in zip(xywh, ok, found, strict=True) if good]
        return out

    def _view_detector(self) -> Detector:
        """This detector with only the classes of ``wall_view_classes`` (None: all of them)."""
        wanted = self.options.wall_view_classes
        if wanted is None:
            return self
        unknown = sorted(set(wanted) - set(self.classes))
        if unknown:
            raise WorkbenchError(f"wall_view_classes names {', '.join(unknown)}, which this "
                                 f"detector does not detect (its classes: "
                                 f"{', '.join(self.classes)})")
        key = ("view_detector", wanted)
        if key not in self._cache:  # one per detector: its scan tables are built once
            self._cache[key] = replace(self, classes=[c for c in self.classes if c in wanted],
                                       models=[m for m in self.models if m.spec.label in wanted])
        return self._cache[key]

    def _pooled(self, boxes: list[Box], min_score: float | None) -> list[Box]:
        """Boxes of several detections of one image, NMS per class as in :meth:`detect_pyramid`."""
        o = self.options
        out: list[Box] = []
        for label in self.classes:
            mine = [b for b in boxes if b.label == label]
            if not mine:
                continue
            keep = nms(np.array([[b.x, b.y, b.w, b.h] for b in mine]),
                       np.array([b.score for b in mine]), overlap=o.nms_overlap,
                       max_keep=o.max_detections)
            out += [mine[i] for i in keep if min_score is None or mine[i].score >= min_score]
        return out

    def detect_pyramid(self, pyr: Pyramid, *, conf: np.ndarray | None = None,
                       min_score: float | None = None,
                       stretched: dict[float, Pyramid] | None = None) -> list[Box]:
        """Detections on a computed pyramid (see :meth:`detect`).

        ``stretched`` holds the pyramids of the thin-object models by stretch
        (:meth:`stretched_pyramids`); without it those models are not scanned.
        """
        o = self.options
        out: list[Box] = []
        pyramids = {1.0: pyr, **(stretched or {})}
        scans: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        for s, p in pyramids.items():
            idx = [k for k, m in enumerate(self.models) if m.spec.stretch == s]
            cache = self._cache if s == 1.0 else self._cache.setdefault(("stretch", s), {})
            found = scan_pyramid_models(p, [self.models[k] for k in idx], stride=o.stride,
                                        casc_thr=o.casc_thr, cache=cache,
                                        casc_margin=o.casc_margin)
            scans.update(zip(idx, found, strict=True))
        members = np.array([m.member for m in self.models], np.int64)  # per model, once
        n_members = 1 + int(members.max(initial=0))
        for label in self.classes:
            boxes, raw, conf_s, which = [], [], [], []
            for k, m in enumerate(self.models):
                if m.spec.label != label or k not in scans:
                    continue
                b, s, where = scans[k]
                p = pyramids[m.spec.stretch]
                if m.regressor is not None and len(b):
                    b = clip_boxes(m.regressor.refine(p, m.spec, b, where), p.image_size)
                if m.spec.stretch != 1.0:  # back to the pixels of the image
                    b = b / np.array([m.spec.stretch, 1.0, m.spec.stretch, 1.0])
                a, c = m.calibration
                boxes.append(b)
                raw.append(s)
                conf_s.append(1.0 / (1.0 + np.exp(-(a * s.astype(float) + c))))
                which.append(np.full(len(s), k))
            b = np.concatenate(boxes)
            if len(b) == 0:
                continue
            s = np.concatenate(raw)
            p = np.concatenate(conf_s)
            k_idx = np.concatenate(which)
            if self.prior == "prior" and conf is not None and o.gate:
                g = gate_mask(b, conf, label)
                if o.gate_factor == 0:
                    b, s, p, k_idx = b[g], s[g], p[g], k_idx[g]
                else:  # the soft gate: outside it a window's confidence counts less
                    p = np.where(g, p, p * o.gate_factor)
            keep, fused = fuse_members(b, p, members[k_idx], n_members, fusion=o.ensemble_fusion,
                                       overlap=o.nms_overlap, max_keep=o.max_detections)
            for i, score in zip(keep, fused, strict=True):
                if min_score is not None and score < min_score:
                    continue
                out.append(Box(*b[i], label=label, score=float(score),
                               extra={"acf_score": float(s[i]), "acf_model": int(k_idx[i])}))
        return out

    @property
    def n_members(self) -> int:
        """The ensemble's size: 1 + the largest :attr:`ShapeModel.member` (1: one training)."""
        return 1 + max((m.member for m in self.models), default=0)

    def save(self, path: str | Path) -> Path:
        """Write ``PATH.npz`` + ``PATH.json`` (see :mod:`workbench.acf.model_io`)."""
        from workbench.acf.model_io import save_detector

        return save_detector(self, path)

    def with_options(self, **changes: Any) -> Detector:
        """A copy with detection options changed (``casc_thr``, ``stride``, ``pyramid``...)."""
        return replace(self, options=replace(self.options, **changes))
