"""The shared ground-truth types: boxes, room layouts, one annotation per image.

Conventions (see docs/architecture.md):

* images are ``(H, W, 3)`` ``uint8`` RGB arrays;
* boxes are ``(x, y, w, h)`` in pixels, floats, top-left origin;
* room faces are named ``floor, left, middle, right, ceiling`` and clutter is
  ``object``; in label maps they have the codes of :data:`FACE_CODES` and 0 means
  unlabelled. Each data set's own numbering is mapped at its loader.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from workbench.errors import WorkbenchError

__all__ = [
    "FACES",
    "FACE_CODES",
    "BOX_FACES",
    "Box",
    "LayoutAnnotation",
    "Annotation",
    "Sample",
]

#: Face names in label-map code order (code = index + 1; 0 = unlabelled).
FACES: tuple[str, ...] = ("floor", "left", "middle", "right", "ceiling", "object")
#: Face name -> label-map code.
FACE_CODES: dict[str, int] = {name: i + 1 for i, name in enumerate(FACES)}
#: The five faces of Hedau's box layout (no ``object``).
BOX_FACES: tuple[str, ...] = FACES[:5]


@dataclass
class Box:
    """An axis-aligned box around an object, in pixels.

    Attributes
    ----------
    x, y : float
        Top-left corner, pixels (x to the right, y down).
    w, h : float
        Width and height, pixels, both > 0.
    label : str
        Class name (``door``, ``text``, ``sign`` or a user class).
    score : float or None
        Detector confidence; ``None`` for ground truth.
    partial : bool
        True when the object is truncated by the image border or occluded.
    visible_fraction : float
        Fraction of the object's area that is visible, in [0, 1].
    ignore : bool
        An ignore region (Caltech/``bbGt`` semantics): matching it is neither a
        true nor a false positive.
    extra : dict
        Fields from other tools that we keep but do not interpret.

    Examples
    --------
    >>> Box(10, 20, 30, 40, "door").xyxy
    (10.0, 20.0, 40.0, 60.0)
    """

    x: float
    y: float
    w: float
    h: float
    label: str
    score: float | None = None
    partial: bool = False
    visible_fraction: float = 1.0
    ignore: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.x, self.y, self.w, self.h = (float(v) for v in (self.x, self.y, self.w, self.h))
        if not all(np.isfinite([self.x, self.y, self.w, self.h])):
            raise WorkbenchError(f"box coordinates must be finite, got {self.xywh}")
        if self.w <= 0 or self.h <= 0:
            raise WorkbenchError(f"box width and height must be > 0, got w={self.w}, h={self.h}")
        if not self.label:
            raise WorkbenchError("box label must be a non-empty class name")
        if self.score is not None:
            self.score = float(self.score)

    @property
    def xywh(self) -> tuple[float, float, float, float]:
        """``(x, y, w, h)`` in pixels."""
        return (self.x, self.y, self.w, self.h)

    @property
    def xyxy(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)`` in pixels."""
        return (self.x, self.y, self.x + self.w, self.y + self.h)

    @property
    def area(self) -> float:
        return self.w * self.h

    def scaled(self, sx: float, sy: float | None = None) -> Box:
        """The same box with all coordinates multiplied by ``sx`` (and ``sy``)."""
        sy = sx if sy is None else sy
        return replace(self, x=self.x * sx, y=self.y * sy, w=self.w * sx, h=self.h * sy)

    def clipped(self, width: int, height: int) -> Box | None:
        """The part of the box inside a ``width`` x ``height`` image, or None if empty."""
        x0, y0 = max(self.x, 0.0), max(self.y, 0.0)
        x1, y1 = min(self.x + self.w, float(width)), min(self.y + self.h, float(height))
        if x1 <= x0 or y1 <= y0:
            return None
        return replace(self, x=x0, y=y0, w=x1 - x0, h=y1 - y0)


@dataclass
class LayoutAnnotation:
    """Ground truth of a room's box layout (Hedau's ``gtPolyg`` / ``fields`` / ``labels``).

    Attributes
    ----------
    polygons : dict[str, (N, 2) ndarray]
        Face name (one of :data:`BOX_FACES`) -> polygon vertices ``(x, y)`` in
        pixels of the face as if the room were empty. Faces not visible are absent.
    corners : (K, 2) ndarray
        Image points ``(x, y)`` where three faces meet (may lie outside the image).
    fields : (H, W) uint8 ndarray or None
        Empty-room face map with :data:`FACE_CODES` (0 = none).
    label_map : (H, W) uint8 ndarray or None
        Visible surface labels with :data:`FACE_CODES` (``object`` = clutter,
        0 = unlabelled).
    room_type : int or None
        LSUN room-layout type (0..10) when known.
    vp : (3, 3) ndarray or None
        Vanishing directions, rows are unit 3D directions in the camera frame
        (x right, y down, z forward), vertical first.
    focal : float or None
        Focal length in pixels.
    """

    polygons: dict[str, np.ndarray] = field(default_factory=dict)
    corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    fields: np.ndarray | None = None
    label_map: np.ndarray | None = None
    room_type: int | None = None
    vp: np.ndarray | None = None
    focal: float | None = None

    def __post_init__(self) -> None:
        for name, poly in list(self.polygons.items()):
            if name not in BOX_FACES:
                raise WorkbenchError(f"unknown layout face {name!r}; expected one of {BOX_FACES}")
            poly = np.asarray(poly, dtype=float).reshape(-1, 2)
            self.polygons[name] = poly
        self.corners = np.asarray(self.corners, dtype=float).reshape(-1, 2)

    def face_map(self, width: int, height: int) -> np.ndarray:
        """Rasterise the polygons to an ``(height, width)`` uint8 face map (``fields``).

        Uses :attr:`fields` when present; otherwise fills each polygon with its
        :data:`FACE_CODES` value.
        """
        if self.fields is not None:
            return self.fields
        import cv2

        out = np.zeros((height, width), np.uint8)
        for name in BOX_FACES:
            poly = self.polygons.get(name)
            if poly is None or len(poly) < 3:
                continue
            pts = np.round(poly * 16).astype(np.int32).reshape(-1, 1, 2)
            cv2.fillPoly(out, [pts], FACE_CODES[name], lineType=cv2.LINE_8, shift=4)
        return out


@dataclass
class Annotation:
    """Everything known about one image: boxes, room layout, scene tags.

    Attributes
    ----------
    file_name : str
        Image file name (relative to the data set root).
    width, height : int
        Image size in pixels.
    boxes : list of Box
    layout : LayoutAnnotation or None
    tags : list of str
        Scene labels (``corridor``, ``room``, ...).
    extra : dict
        Fields from other tools that we keep but do not interpret.
    labelled : list of str or None
        The classes whose every instance in the image is boxed. None (default): the
        image is labelled exhaustively, for every class. A data set loaded with
        ``classes=door`` labels doors only: a door-photo set says nothing about the
        exit signs in its pictures, so its images are no negatives for ``sign`` in
        training and no false positives for ``sign`` in evaluation (LVIS's
        ``not_exhaustive_category_ids`` serve the same purpose).
    """

    file_name: str
    width: int
    height: int
    boxes: list[Box] = field(default_factory=list)
    layout: LayoutAnnotation | None = None
    tags: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    labelled: list[str] | None = None

    def labels(self, label: str) -> bool:
        """Whether every instance of class ``label`` in the image is boxed."""
        return self.labelled is None or label in self.labelled

    def boxes_of(self, label: str) -> list[Box]:
        """The boxes of one class."""
        return [b for b in self.boxes if b.label == label]


@dataclass
class Sample:
    """An image with its annotation.

    Attributes
    ----------
    image : (H, W, 3) uint8 ndarray, RGB
    annotation : Annotation
    extras : dict[str, ndarray]
        Optional dense ground truth from the renderer: ``depth`` (H, W) float32
        metres, ``wall_id`` (H, W) int32, ...
    """

    image: np.ndarray
    annotation: Annotation
    extras: dict[str, np.ndarray] = field(default_factory=dict)
