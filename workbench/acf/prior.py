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
    "FACE_COLOURS",
    "layout_confidences",
    "prior_channels",
    "overlay_image",
    "gate_mask",
    "Gate",
    "GATES",
    "recover_confidences",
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
    return np.stack([conf[..., 0], conf[..., 1:4].sum(axis=2), conf[..., 4]], axis=2)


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


def recover_confidences(image: np.ndarray, *, cache_size: int = 32) -> np.ndarray:
    """Layout confidences from :func:`workbench.layout.recover`, cached per image.

    Returns
    -------
    (H, W, 6) float32 ndarray in FACES order
    """
    from workbench.acf import layout_cache

    key = layout_cache.key(image)
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    stored = layout_cache.load(key)
    if stored is not None and stored.shape[:2] == image.shape[:2]:
        conf = stored.astype(np.float32)
    else:
        try:
            from workbench.layout import recover
        except ImportError as e:  # pragma: no cover - depends on the layout package
            raise WorkbenchError("the overlay and prior modes need workbench.layout.recover; "
                                 "pass layout= to detect() or use prior='raw'") from e
        conf16 = layout_confidences(recover(image), image.shape[:2]).astype(np.float16)
        layout_cache.save(key, conf16)
        # float16 always, so results do not depend on whether the disk cache is on
        conf = conf16.astype(np.float32)
    _CACHE[key] = conf
    while len(_CACHE) > cache_size:
        _CACHE.popitem(last=False)
    return conf
