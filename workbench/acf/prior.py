"""The room layout as prior knowledge for the detector (thesis 5.3.2, 6.3).

Three modes, one option ``prior``:

``raw``
    The thesis's baseline: the detector sees the image only.
``overlay``
    The thesis's method: the image blended 50/50 with the colours of the
    surface labels (floor, walls, ceiling) before channels are computed.
``prior``
    Ours: the surface-label confidences (floor, walls = left + middle + right,
    ceiling) as three extra channels aggregated like the others, and windows
    gated to where the class can be: doors with their centre on a wall and their
    bottom near the floor, text plates on walls, nothing of these on the ceiling.
    With ``AcfOptions.vp_lines`` three more channels hold the line segments of
    each vanishing direction (vertical, lateral, depth; Hedau's first step):
    a door's frame is two vertical lines and a lintel toward a horizontal
    vanishing point, whatever its colour and texture (:func:`line_channels`).

Layouts come as a ``RoomLayout`` of :mod:`workbench.layout` (``.confidences``
(H, W, 6) in :data:`~workbench.annotation.FACES` order), a
:class:`~workbench.annotation.LayoutAnnotation` (its label map, fields or
polygons, one-hot), an (H, W, 6) array of confidences or an (H, W) label map.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.annotation import FACES, LayoutAnnotation
from workbench.errors import WorkbenchError

__all__ = [
    "N_PRIOR_CHANNELS",
    "N_LINE_CHANNELS",
    "FACE_COLOURS",
    "layout_confidences",
    "annotated_layout",
    "prior_channels",
    "line_channels",
    "recover_line_channels",
    "image_lines",
    "ImageLines",
    "prior_stack",
    "overlay_image",
    "gate_mask",
    "Gate",
    "GATES",
    "recover_confidences",
    "layout_model_provenance",
]

#: RGB colour of each face in FACES order for the ``overlay`` mode.
FACE_COLOURS: np.ndarray = np.array(
    [[255, 0, 0],  # floor
     [0, 255, 0],  # left
     [0, 0, 255],  # middle
     [255, 255, 0],  # right
     [0, 255, 255],  # ceiling
     [255, 0, 255]],  # object
    np.float32,
)


def layout_confidences(layout: Any, shape: tuple[int, int]) -> np.ndarray:
    """Per-pixel face confidences of a layout in any of the accepted forms.

    Parameters
    ----------
    layout : RoomLayout, LayoutAnnotation, (H, W, 6) ndarray or (H, W) label map
    shape : (H, W) of the image in pixels

    Returns
    -------
    (H, W, 6) float32 ndarray in FACES order, rows sum to <= 1

    Examples
    --------
    >>> lm = np.array([[5, 5], [2, 1]], np.uint8)
    >>> layout_confidences(lm, (2, 2))[1, 1].tolist()
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    """
    h, w = shape
    conf = getattr(layout, "confidences", None)
    if conf is None and isinstance(layout, LayoutAnnotation):
        lm = layout.label_map
        if lm is None:
            lm = layout.face_map(w, h)
        conf = _one_hot(np.asarray(lm))
    elif conf is None and isinstance(layout, np.ndarray):
        conf = layout if layout.ndim == 3 else _one_hot(layout)
    elif conf is None and getattr(layout, "label_map", None) is not None:
        conf = _one_hot(np.asarray(layout.label_map))  # a RoomLayout without confidences
    if conf is None:
        raise WorkbenchError(f"layout must be a RoomLayout, LayoutAnnotation, (H, W, 6) "
                             f"confidences or (H, W) label map, got {type(layout).__name__}")
    conf = np.asarray(conf, np.float32)
    if conf.ndim != 3 or conf.shape[2] != len(FACES):
        raise WorkbenchError(f"layout confidences must be (H, W, {len(FACES)}), got {conf.shape}")
    if conf.shape[:2] != (h, w):
        import cv2

        conf = cv2.resize(conf, (w, h), interpolation=cv2.INTER_LINEAR).reshape(h, w, -1)
    return conf


def annotated_layout(annotation: Any) -> LayoutAnnotation | None:
    """An annotation's layout when it holds one (a label map, fields or polygons), else None.

    A rendered scene carries its exact label map; a photo's annotation usually has no
    layout, or an empty one, and then the layout must be recovered.
    """
    lay = getattr(annotation, "layout", None)
    if lay is None or (lay.label_map is None and lay.fields is None and not lay.polygons):
        return None
    return lay


def _one_hot(label_map: np.ndarray) -> np.ndarray:
    lm = np.asarray(label_map).astype(np.int64)
    if lm.ndim != 2:
        raise WorkbenchError(f"label map must be (H, W), got {lm.shape}")
    out = np.zeros(lm.shape + (len(FACES),), np.float32)
    valid = (lm >= 1) & (lm <= len(FACES))
    rr, cc = np.nonzero(valid)
    out[rr, cc, lm[valid] - 1] = 1.0
    return out


#: Channels :func:`prior_channels` adds to Dollár's ten in ``prior`` mode.
N_PRIOR_CHANNELS: int = 3


def prior_channels(conf: np.ndarray) -> np.ndarray:
    """Floor, wall (left + middle + right) and ceiling confidences, (H, W, 3) float32."""
    # the wall sum written out: the same additions as ``sum(axis=2)``, twice as fast
    return np.stack([conf[..., 0], conf[..., 1] + conf[..., 2] + conf[..., 3], conf[..., 4]],
                    axis=2)


#: Channels :func:`line_channels` adds in ``prior`` mode with ``AcfOptions.vp_lines``.
N_LINE_CHANNELS: int = 3

#: Longest image side (pixels) at which the segments of the line channels are found.
LINE_SIDE_PX: int = 640


def line_channels(segments: np.ndarray, membership: np.ndarray, shape: tuple[int, int], *,
                  width: int = 2) -> np.ndarray:
    """Line segments of each vanishing direction drawn into their own channel.

    Parameters
    ----------
    segments : (S, 4) ndarray, ``(x0, y0, x1, y1)`` in pixels of an image of ``shape``
    membership : (S,) int ndarray, vanishing direction of each segment: 0 vertical,
        1 lateral, 2 depth, -1 none (not drawn)
    shape : (H, W) of the image
    width : line width in pixels

    Returns
    -------
    (H, W, 3) float32 ndarray, 1 on the segments of that direction, else 0

    Examples
    --------
    >>> ch = line_channels(np.array([[2, 1, 2, 8], [0, 5, 9, 5]]), np.array([0, -1]), (10, 10),
    ...                    width=1)
    >>> float(ch[..., 0].sum()), float(ch[..., 1:].sum())
    (8.0, 0.0)
    """
    import cv2

    h, w = shape
    out = np.zeros((N_LINE_CHANNELS, h, w), np.float32)
    for (x0, y0, x1, y1), m in zip(np.asarray(segments, float), np.asarray(membership),
                                   strict=True):
        if 0 <= m < N_LINE_CHANNELS:
            cv2.line(out[int(m)], (int(round(x0)), int(round(y0))),
                     (int(round(x1)), int(round(y1))), 1.0, int(width))
    return out.transpose(1, 2, 0)


@dataclass(frozen=True)
class ImageLines:
    """The segments of an image and its vanishing points, in pixels of the full image.

    Attributes
    ----------
    segments : (S, 4) float64 ndarray, ``(x0, y0, x1, y1)``
    membership : (S,) int ndarray, vanishing direction of each segment (-1 none)
    directions : (3, 3) ndarray or None, unit vanishing directions in the camera
        frame (vertical, lateral, depth); None when no vanishing points were found
    focal : float, focal length in pixels (0 when not found)
    principal_point : (2,) ndarray, ``(cx, cy)`` in pixels
    scale : float, the scale at which they were found (:data:`LINE_SIDE_PX`)
    """

    segments: np.ndarray
    membership: np.ndarray
    directions: np.ndarray | None
    focal: float
    principal_point: np.ndarray
    scale: float


#: Per image: its segments and vanishing points (:class:`ImageLines`).
_SEGMENT_CACHE: OrderedDict[str, ImageLines] = OrderedDict()


def _recall(cache: OrderedDict, key: str) -> Any:
    """The entry of ``key`` in a per-image memory cache (now the most recent), or None."""
    if key not in cache:
        return None
    cache.move_to_end(key)
    return cache[key]


def _remember(cache: OrderedDict, key: str, value: Any, size: int) -> None:
    """Keep ``value`` under ``key``, dropping the least recent entries beyond ``size``."""
    cache[key] = value
    while len(cache) > size:
        cache.popitem(last=False)


def image_lines(image: np.ndarray, *, cache_size: int = 4096) -> ImageLines:
    """The segments and vanishing points of an image, found once and cached per image.

    The segments (:func:`workbench.layout.lines.detect_lines`) and their vanishing
    directions (:func:`workbench.layout.vanishing.estimate_vanishing_points`) are
    found with the image's longer side scaled to :data:`LINE_SIDE_PX` (the scale of
    the layout recovery) and given in pixels of the full image. They are a few kB per
    image and kept for the last ``cache_size`` images.
    """
    import cv2

    from workbench.acf import layout_cache
    from workbench.layout.lines import detect_lines
    from workbench.layout.vanishing import estimate_vanishing_points

    h, w = image.shape[:2]
    s = min(1.0, LINE_SIDE_PX / max(h, w))
    key = layout_cache.key(image)
    hit = _recall(_SEGMENT_CACHE, key)
    if hit is None:
        small = image if s == 1 else cv2.resize(image, (round(w * s), round(h * s)),
                                                interpolation=cv2.INTER_AREA)
        segs = detect_lines(small).segments
        vps = estimate_vanishing_points(segs, small.shape[:2])
        membership = vps.membership if vps.found else np.full(len(segs), -1)
        hit = ImageLines(np.asarray(segs, float).reshape(-1, 4) / s, np.asarray(membership),
                         vps.directions if vps.found else None,
                         float(vps.focal) / s if vps.found else 0.0,
                         np.asarray(vps.principal_point, float) / s if vps.found
                         else np.array([w / 2, h / 2]), s)
        _remember(_SEGMENT_CACHE, key, hit, cache_size)
    return hit


def recover_line_channels(image: np.ndarray, *, cache_size: int = 4096) -> np.ndarray:
    """:func:`line_channels` of an image from its :func:`image_lines`.

    The segments are drawn 2 px wide at the scale they were found at into the full
    image. Without vanishing points every channel is 0. Only the segments are
    cached, and drawn again on each call (about 1 ms): training prepares its images
    once per stage, and the drawn channels of 900 images would not fit in memory.

    Returns
    -------
    (H, W, 3) float32 ndarray (vertical, lateral, depth)
    """
    hit = image_lines(image, cache_size=cache_size)
    return line_channels(hit.segments, hit.membership, image.shape[:2],
                         width=max(1, round(2 / hit.scale)))


def prior_stack(image: np.ndarray, conf: np.ndarray, vp_lines: bool = False) -> np.ndarray:
    """The extra channels of ``prior`` mode: :func:`prior_channels`, then the line channels.

    Returns
    -------
    (H, W, N_PRIOR_CHANNELS [+ N_LINE_CHANNELS]) float32 ndarray
    """
    base = prior_channels(conf)
    if not vp_lines:
        return base
    return np.concatenate([base, recover_line_channels(image)], axis=2)


def overlay_image(image: np.ndarray, conf: np.ndarray, *, alpha: float = 0.5) -> np.ndarray:
    """The image blended with the surface-label colours (thesis figure 5.9).

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB
    conf : (H, W, 6) float32 confidences
    alpha : weight of the image (0.5 = 50/50)

    Returns
    -------
    (H, W, 3) uint8 RGB; where no face is labelled the image is kept.
    """
    colour = conf @ FACE_COLOURS
    mass = conf.sum(axis=2, keepdims=True)
    blend = alpha * image.astype(np.float32) + (1 - alpha) * colour
    blend += (1 - np.minimum(mass, 1)) * (1 - alpha) * image.astype(np.float32)
    return np.clip(blend + 0.5, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class Gate:
    """Where a class can be, in face confidences (``prior`` mode's gating).

    Attributes
    ----------
    min_wall : float, minimum confidence of a wall or of an object in front of one
        (left + middle + right + object) at the box centre
    max_ceiling : float, maximum ceiling confidence at the box centre
    min_floor_bottom : float or None, minimum floor confidence somewhere in the band of
        +-15 % of the box height around its bottom edge (None = no floor rule)
    max_ceiling_mean : float, maximum mean ceiling confidence over the box
    max_floor_mean : float, maximum mean floor confidence over the upper 2/3 of the box
    """

    min_wall: float = 0.3
    max_ceiling: float = 0.5
    min_floor_bottom: float | None = None
    max_ceiling_mean: float = 0.3
    max_floor_mean: float = 0.3


#: Gating rule per class; classes without a rule (signs hang anywhere) are not gated.
GATES: dict[str, Gate] = {
    "door": Gate(min_floor_bottom=0.2),
    "text": Gate(),
}


def gate_mask(boxes_xywh: np.ndarray, conf: np.ndarray, label: str) -> np.ndarray:
    """Which boxes of class ``label`` lie where the class can be (``prior`` mode).

    Doors: the centre on a wall (wall or object confidence >= 0.3 — the surface
    labeller often calls a door leaf or frame an object standing before the
    wall — and ceiling < 0.5), mostly off the ceiling (mean ceiling confidence over
    the box < 0.3) and off the floor (mean floor confidence over the upper 2/3 of
    the box < 0.3), and floor
    confidence >= 0.2 somewhere in the band of +-15 % of the height around the
    bottom edge (doors stand on the floor line; a box cut by the image bottom
    passes). Text plates: the same without the floor-line rule. Other classes
    (signs hang anywhere, exit signs from ceilings) are not gated (:data:`GATES`).
    Nor is anything in an image whose confidences are all the same: a layout that
    was not found (:func:`workbench.layout.recover` returns 1/6 for every face and
    pixel) says nothing about where a door can be, and its floor confidence of
    1/6 would otherwise fail every door's floor-line rule.

    Parameters
    ----------
    boxes_xywh : (n, 4) ndarray, (x, y, w, h) pixels
    conf : (H, W, 6) float32 confidences

    Returns
    -------
    (n,) bool ndarray

    Examples
    --------
    >>> lm = np.full((60, 80), 3, np.uint8); lm[:10] = 5; lm[45:] = 1
    >>> conf = layout_confidences(lm, lm.shape)
    >>> gate_mask(np.array([[10, 15, 10, 32], [10, 2, 10, 20], [10, 40, 8, 18.]]), conf,
    ...           "door").tolist()
    [True, False, False]
    >>> gate_mask(np.array([[10, 40, 8, 18.]]), np.full((60, 80, 6), 1 / 6), "door").tolist()
    [True]
    """
    n = len(boxes_xywh)
    rule = GATES.get(label)
    if rule is None or n == 0 or _uninformative(conf):
        return np.ones(n, bool)
    h, w = conf.shape[:2]
    b = np.asarray(boxes_xywh, float).reshape(-1, 4)
    cx = np.clip((b[:, 0] + b[:, 2] / 2).astype(int), 0, w - 1)
    cy = np.clip((b[:, 1] + b[:, 3] / 2).astype(int), 0, h - 1)
    wall = conf[cy, cx, 1:4].sum(axis=1) + conf[cy, cx, 5]  # walls and objects before them
    ceil = conf[cy, cx, 4]
    keep = (wall >= rule.min_wall) & (ceil < rule.max_ceiling)
    x0, x1 = _span(b[:, 0], b[:, 0] + b[:, 2], w)
    y0, y1 = _span(b[:, 1], b[:, 1] + b[:, 3], h)
    keep &= _box_mean(conf[..., 4], x0, y0, x1, y1) < rule.max_ceiling_mean
    _, y_up = _span(b[:, 1], b[:, 1] + b[:, 3] * 2 / 3, h)
    keep &= _box_mean(conf[..., 0], x0, y0, x1, y_up) < rule.max_floor_mean
    if rule.min_floor_bottom is not None:
        floor = conf[..., 0]
        for i in np.nonzero(keep)[0]:
            fy0 = int(np.clip(b[i, 1] + 0.85 * b[i, 3], 0, h - 1))
            fy1 = int(np.clip(b[i, 1] + 1.15 * b[i, 3], 0, h - 1)) + 1
            # a door cut by the image bottom keeps its chance
            at_border = b[i, 1] + b[i, 3] >= h - 2
            keep[i] = at_border or floor[fy0:fy1, x0[i]:x1[i]].max() >= rule.min_floor_bottom
    return keep


def _uninformative(conf: np.ndarray) -> bool:
    """Whether every confidence of every face and pixel is the same (1/6 from a layout
    that was not found, or 0 where nothing is labelled): nothing to gate on."""
    return bool(conf.max() - conf.min() < 1e-3)


def _span(lo: np.ndarray, hi: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Integer pixel ranges [a, b) of the intervals clipped to the image, never empty."""
    a = np.clip(np.floor(lo), 0, size - 1).astype(np.int64)
    c = np.clip(np.ceil(hi), 1, size).astype(np.int64)
    return a, np.maximum(c, a + 1)


def _box_mean(channel: np.ndarray, x0: np.ndarray, y0: np.ndarray, x1: np.ndarray,
              y1: np.ndarray) -> np.ndarray:
    """Mean of a (H, W) channel over boxes [x0, x1) x [y0, y1) by an integral image."""
    ii = np.zeros((channel.shape[0] + 1, channel.shape[1] + 1))
    ii[1:, 1:] = np.cumsum(np.cumsum(channel, axis=0, dtype=np.float64), axis=1)
    total = ii[y1, x1] - ii[y0, x1] - ii[y1, x0] + ii[y0, x0]
    return total / ((x1 - x0) * (y1 - y0))


_CACHE: OrderedDict[str, np.ndarray] = OrderedDict()


def layout_model_provenance(model: Any = None) -> dict[str, Any]:
    """What a detector's metadata records of the layout model it was trained with.

    ``{"source": "shipped" | "own", "fingerprint": ...}`` and, for an own model, its
    training data and command (from its metadata).
    """
    from workbench.acf import layout_cache

    out: dict[str, Any] = {"source": "shipped" if model is None else "own",
                           "fingerprint": layout_cache.layout_model_fingerprint(model)}
    if model is not None:
        out.update({k: model.meta[k] for k in ("data", "command", "n_train_images")
                    if k in model.meta})
    return out


def recover_confidences(image: np.ndarray, *, model: Any = None,
                        cache_size: int = 32) -> np.ndarray:
    """Layout confidences from :func:`workbench.layout.recover`, cached per image.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB ndarray
    model : LayoutModel, optional
        The layout model to recover with; None is the shipped one. A detector
        passes its own (:attr:`Detector.layout_model`), so its training and test
        images see layouts of the same model. The caches key by the model.

    Returns
    -------
    (H, W, 6) float32 ndarray in FACES order
    """
    from workbench.acf import layout_cache

    key = layout_cache.key(image, model)
    hit = _recall(_CACHE, key)
    if hit is not None:
        return hit
    stored = layout_cache.load(key)
    if stored is not None and stored.shape[:2] == image.shape[:2]:
        conf = stored.astype(np.float32)
    else:
        try:
            from workbench.layout import recover
        except ImportError as e:  # pragma: no cover - depends on the layout package
            raise WorkbenchError("the overlay and prior modes need workbench.layout.recover; "
                                 "pass layout= to detect() or use prior='raw'") from e
        conf16 = layout_confidences(recover(image, model=model),
                                    image.shape[:2]).astype(np.float16)
        layout_cache.save(key, conf16)
        # float16 always, so results do not depend on whether the disk cache is on
        conf = conf16.astype(np.float32)
    _remember(_CACHE, key, conf, cache_size)
    return conf
