"""Small generated detection data: door-like and sign-like patterns on clutter.

For tests, doctests and the teaching notebook when the scene renderer is not
wanted: each image is smooth random clutter (blurred noise plus random
rectangles and lines) with a few objects pasted in. A ``door`` is a tall panel
with a frame, a darker leaf and a handle (w/h drawn from ``door_aspects``); a
``sign`` is a small bright green plate with a white pictogram bar.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from workbench.annotation import Annotation, Box
from workbench.datasets.base import ListDataset
from workbench.errors import WorkbenchError

__all__ = ["toy_dataset"]


def _clutter(h: int, w: int, r: np.random.Generator) -> np.ndarray:
    base = r.integers(60, 200, 3).astype(np.float32)
    noise = cv2.GaussianBlur(r.normal(0, 40, (h, w, 3)).astype(np.float32), (0, 0), 3)
    img = base + noise
    for _ in range(int(r.integers(3, 9))):
        x0, y0 = int(r.integers(0, w)), int(r.integers(0, h))
        x1, y1 = x0 + int(r.integers(5, w // 2)), y0 + int(r.integers(5, h // 2))
        cv2.rectangle(img, (x0, y0), (x1, y1), r.integers(0, 255, 3).tolist(),
                      -1 if r.random() < 0.5 else 2)
    for _ in range(int(r.integers(2, 6))):
        p0 = (int(r.integers(0, w)), int(r.integers(0, h)))
        p1 = (int(r.integers(0, w)), int(r.integers(0, h)))
        cv2.line(img, p0, p1, r.integers(0, 255, 3).tolist(), int(r.integers(1, 4)))
    return img


def _door(img: np.ndarray, x: int, y: int, w: int, h: int, r: np.random.Generator) -> None:
    frame = r.integers(150, 255, 3).tolist()
    leaf = r.integers(20, 110, 3).tolist()
    t = max(2, w // 10)
    cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), frame, -1)
    cv2.rectangle(img, (x + t, y + t), (x + w - 1 - t, y + h - 1), leaf, -1)
    hx = x + w - 1 - t - max(2, w // 6)
    hy = y + h // 2
    cv2.rectangle(img, (hx, hy), (hx + max(1, w // 12), hy + max(2, h // 30)),
                  (230, 230, 230), -1)


def _sign(img: np.ndarray, x: int, y: int, w: int, h: int, r: np.random.Generator) -> None:
    cv2.rectangle(img, (x, y), (x + w - 1, y + h - 1), (20, 170, 60), -1)
    cv2.rectangle(img, (x + w // 5, y + h // 3), (x + 4 * w // 5, y + 2 * h // 3),
                  (250, 250, 250), -1)


def toy_dataset(
    n: int,
    *,
    classes: Sequence[str] = ("door",),
    size: tuple[int, int] = (120, 160),
    door_aspects: tuple[float, float] = (0.3, 0.6),
    per_image: tuple[int, int] = (1, 2),
    rng: int | np.random.Generator | None = 0,
) -> ListDataset:
    """``n`` generated images ``size = (H, W)`` with ``door`` and/or ``sign`` boxes.

    Examples
    --------
    >>> ds = toy_dataset(2, classes=("door", "sign"))
    >>> len(ds), ds[0].image.shape, sorted({b.label for a in ds.annotations() for b in a.boxes})
    (2, (120, 160, 3), ['door', 'sign'])
    """
    unknown = set(classes) - {"door", "sign"}
    if unknown:
        raise WorkbenchError(f"toy_dataset draws 'door' and 'sign', got {sorted(unknown)}")
    r = np.random.default_rng(rng)
    h, w = size
    images, anns = [], []
    for i in range(n):
        img = _clutter(h, w, r)
        boxes: list[Box] = []
        k = int(r.integers(per_image[0], per_image[1] + 1))
        for j in range(k):
            label = classes[(i + j) % len(classes)]
            for _ in range(20):
                if label == "door":
                    bh = int(r.uniform(0.35, 0.8) * h)
                    bw = max(8, int(bh * r.uniform(*door_aspects)))
                else:
                    bw = int(r.uniform(0.18, 0.3) * w)
                    bh = max(8, int(bw * r.uniform(0.45, 0.6)))
                if bw >= w or bh >= h:
                    continue
                x, y = int(r.integers(0, w - bw)), int(r.integers(0, h - bh))
                b = Box(x, y, bw, bh, label)
                if all(_iou(b, o) == 0 for o in boxes):
                    break
            else:
                continue
            (_door if label == "door" else _sign)(img, x, y, bw, bh, r)
            boxes.append(b)
        images.append(np.clip(img, 0, 255).astype(np.uint8))
        anns.append(Annotation(f"toy_{i:04d}.png", w, h, boxes))
    return ListDataset(anns, images, name=f"toy:{n}")


def _iou(a: Box, b: Box) -> float:
    ix = max(0.0, min(a.x + a.w, b.x + b.w) - max(a.x, b.x))
    iy = max(0.0, min(a.y + a.h, b.y + b.h) - max(a.y, b.y))
    return ix * iy
