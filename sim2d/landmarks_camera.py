"""Camera landmarks: doors, text plates and signs seen by the ACF detector, located by LIDAR.

For each camera frame (thesis 6.4.3):

1. the ACF detector (:func:`workbench.acf.load_detector`) returns boxes
   ``(x, y, w, h)`` with a class and a score;
2. the bearing of a box is the bearing of its centre column through the pinhole
   model, ``atan2(cx - u, fx)`` (counter-clockwise, 0 ahead);
3. its range comes from the LIDAR beams spanning the box (+-``beam_window``): their
   median when most of them return; when most pass through (an open door), the wall
   line fitted through the returns beside the gap, intersected with the bearing.
   The LDS-01 and the camera look the same way from nearly the same point;
4. its identity is the plate's text -- as reported by the detector in
   ``box.extra["text"]`` if it reads text (the oracle does), else read by Tesseract
   (through ``pytesseract``, when installed) -- otherwise an appearance descriptor of
   the box: a normalised 8 x 4 grey thumbnail and a 12-bin hue histogram, compared
   by cosine similarity.

The result is a list of :class:`sim2d.slam.landmarks.LandmarkObservation` for the
SLAM back end, which uses re-observed landmarks as loop closure candidates
(thesis 4.6: doors, text and signs as the places a robot can recognise).

If the detector model is missing, the camera landmarks are off: :attr:`enabled`
is False and :attr:`message` says why and how to train one.
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim2d.camera import bearing_of_column
from sim2d.scan import LaserScan
from workbench.errors import WorkbenchError

__all__ = ["LandmarkCameraOptions", "LandmarkCamera", "OracleDetector", "appearance_descriptor",
           "read_text"]

#: Detector class names -> landmark kinds.
KIND_OF_LABEL = {"door": "door", "plate": "plate", "text": "plate", "textplate": "plate",
                 "text_plate": "plate", "text-plate": "plate", "sign": "sign", "exit": "sign"}


@dataclass(frozen=True)
class LandmarkCameraOptions:
    """Options of the landmark camera.

    Attributes
    ----------
    min_score : float
        Detections below this score are dropped (detector units).
    beam_window : int
        Half-width of the LIDAR beam window around the bearing, beams.
    ocr : bool
        Read plate text with Tesseract when pytesseract and the tesseract binary exist.
    min_plate_width_px : int
        Narrower plates are not read (too few pixels for OCR), whoever reads them
        (Tesseract or a detector reporting text); they get a descriptor.
    max_range_m : float
        Landmarks farther than this are dropped, metres.
    """

    min_score: float = 0.0
    beam_window: int = 2
    ocr: bool = True
    min_plate_width_px: int = 40
    max_range_m: float = 3.5


def appearance_descriptor(image: np.ndarray, box: Sequence[float]) -> np.ndarray:
    """A unit-norm descriptor ``(44,)`` of an image box: grey thumbnail + hue histogram.

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB
    box : (x, y, w, h), pixels

    Examples
    --------
    >>> img = np.zeros((40, 40, 3), np.uint8); img[10:30, 10:30] = (200, 30, 30)
    >>> d = appearance_descriptor(img, (5, 5, 30, 30))
    >>> d.shape, round(float(np.linalg.norm(d)), 6)
    ((44,), 1.0)
    """
    import cv2

    h, w = image.shape[:2]
    x, y, bw, bh = box
    x0, y0 = int(np.clip(np.floor(x), 0, w - 1)), int(np.clip(np.floor(y), 0, h - 1))
    x1, y1 = int(np.clip(np.ceil(x + bw), x0 + 1, w)), int(np.clip(np.ceil(y + bh), y0 + 1, h))
    crop = np.ascontiguousarray(image[y0:y1, x0:x1])
    grey = cv2.cvtColor(crop, cv2.COLOR_RGB2GRAY).astype(np.float32)
    thumb = cv2.resize(grey, (4, 8), interpolation=cv2.INTER_AREA).ravel()
    thumb -= thumb.mean()
    thumb /= max(float(np.linalg.norm(thumb)), 1e-6)
    hsv = cv2.cvtColor(crop, cv2.COLOR_RGB2HSV)
    hist = np.bincount((hsv[..., 0].astype(int) * 12 // 180).ravel(),
                       weights=(hsv[..., 1].astype(float) / 255).ravel(), minlength=12)[:12]
    hist = hist / max(float(np.linalg.norm(hist)), 1e-6)
    d = np.concatenate([thumb, hist])
    return d / max(float(np.linalg.norm(d)), 1e-12)


def _tesseract_available() -> bool:
    try:
        import pytesseract  # noqa: F401
    except ImportError:
        return False
    return shutil.which("tesseract") is not None


def read_text(image: np.ndarray, box: Sequence[float]) -> str | None:
    """Plate text in ``box`` read by Tesseract (single line), or None if nothing legible.

    The crop is enlarged to about 48 px high, converted to grey and Otsu-binarised
    (dark text on light, as Tesseract prefers) before recognition.
    """
    import cv2
    import pytesseract

    h, w = image.shape[:2]
    x, y, bw, bh = box
    x0, y0 = max(int(x), 0), max(int(y), 0)
    x1, y1 = min(int(np.ceil(x + bw)), w), min(int(np.ceil(y + bh)), h)
    if x1 - x0 < 4 or y1 - y0 < 4:
        return None
    grey = cv2.cvtColor(np.ascontiguousarray(image[y0:y1, x0:x1]), cv2.COLOR_RGB2GRAY)
    scale = max(1.0, 48.0 / grey.shape[0])
    grey = cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
    _, bw_img = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    if bw_img.mean() < 128:  # light text on a dark plate: invert
        bw_img = 255 - bw_img
    bw_img = cv2.copyMakeBorder(bw_img, 10, 10, 10, 10, cv2.BORDER_CONSTANT, value=255)
    text = pytesseract.image_to_string(bw_img, config="--psm 7")
    text = re.sub(r"[^A-Za-z0-9 ]+", "", text).strip()
    text = re.sub(r"\s+", " ", text)
    return text if len(text) >= 2 else None


class LandmarkCamera:
    """Turns camera frames and LIDAR scans into landmark observations.

    Parameters
    ----------
    fx, cx : float
        Camera focal length and principal point column, pixels.
    detector : object, optional
        Anything with ``detect(image) -> boxes`` (boxes with ``x, y, w, h, label,
        score``). By default :func:`workbench.acf.load_detector` is tried; if no model
        is found, landmarks are off (:attr:`enabled` False, :attr:`message` says why).
    options : LandmarkCameraOptions, optional
    """

    def __init__(self, fx: float, cx: float, *, detector: Any | None = None,
                 options: LandmarkCameraOptions | None = None) -> None:
        self.fx, self.cx = float(fx), float(cx)
        self.options = options or LandmarkCameraOptions()
        self.message = ""
        self.detector = detector
        if detector is None:
            self.detector, self.message = _load_default_detector()
        self.enabled = self.detector is not None
        self.ocr = self.options.ocr and _tesseract_available()
        self.last_boxes: list[Any] = []

    def detect(self, image: np.ndarray) -> list[Any]:
        """Run the detector; boxes of the known kinds above ``min_score``."""
        if not self.enabled:
            return []
        boxes = list(self.detector.detect(image))
        out = []
        for b in boxes:
            kind = KIND_OF_LABEL.get(str(getattr(b, "label", "")).lower())
            score = getattr(b, "score", None)
            if kind is None or (score is not None and score < self.options.min_score):
                continue
            out.append(b)
        self.last_boxes = out
        return out

    def observe(self, image: np.ndarray, scan: LaserScan, *, stamp_s: float = 0.0,
                boxes: Sequence[Any] | None = None) -> list[Any]:
        """Landmark observations in the robot frame for one frame and the latest scan.

        Parameters
        ----------
        image : (H, W, 3) uint8 ndarray, RGB
        scan : LaserScan
            A scan taken from (nearly) the same pose.
        stamp_s : float
            Time of the frame, seconds.
        boxes : sequence, optional
            Detections already computed for ``image`` (else :meth:`detect` runs).

        Returns
        -------
        list of LandmarkObservation
        """
        from sim2d.slam.landmarks import LandmarkObservation

        if boxes is None:
            boxes = self.detect(image)
        out = []
        n = len(scan.ranges)
        for b in boxes:
            kind = KIND_OF_LABEL.get(str(getattr(b, "label", "")).lower())
            if kind is None:
                continue
            bearing = float(bearing_of_column(b.x + b.w / 2, self.cx, self.fx))
            # beams across the box (+- beam_window): an open door lets the centre beams
            # through, its jambs still return the wall's distance
            left = float(bearing_of_column(b.x, self.cx, self.fx))
            right = float(bearing_of_column(b.x + b.w, self.cx, self.fx))
            k0 = int(np.floor((right - scan.angle_min) / scan.angle_increment))
            k1 = int(np.ceil((left - scan.angle_min) / scan.angle_increment))
            w = self.options.beam_window
            idx = np.arange(k0 - w, k1 + w + 1) % n
            rng = _range_along(scan, idx, bearing)
            if rng is None:
                continue
            if rng > self.options.max_range_m:
                continue
            text = None
            legible = kind == "plate" and b.w >= self.options.min_plate_width_px
            given = (getattr(b, "extra", None) or {}).get("text") if legible else None
            if given:  # the detector read it (e.g. the oracle's ground truth)
                text = str(given)
            elif legible and self.ocr:
                text = read_text(image, (b.x, b.y, b.w, b.h))
            desc = None if text else appearance_descriptor(image, (b.x, b.y, b.w, b.h))
            score = getattr(b, "score", None)
            conf = 1.0 if score is None else float(1.0 / (1.0 + np.exp(-float(score))))
            out.append(LandmarkObservation(kind=kind, bearing_rad=bearing, range_m=rng,
                                           text=text, descriptor=desc, confidence=conf,
                                           stamp_s=float(stamp_s)))
        return out


def _range_along(scan: LaserScan, idx: np.ndarray, bearing: float) -> float | None:
    """Range of a box at ``bearing`` from the scan beams ``idx`` spanning it.

    Most beams return: their median. Most pass through (an open door): the wall line
    fitted (total least squares) through the returns -- the jambs and the wall beside
    them -- intersected with the bearing ray; if they are not on a line, the return
    nearest in angle to the bearing.
    """
    r = scan.ranges[idx]
    ok = np.isfinite(r)
    if not ok.any():
        return None
    if 2 * ok.sum() > len(idx):
        return float(np.median(r[ok]))
    ang = scan.angles[idx][ok]
    r = r[ok]
    nearest = float(r[np.argmin(np.abs(np.angle(np.exp(1j * (ang - bearing)))))])
    if len(r) < 2:
        return nearest
    pts = r[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    mu = pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(pts - mu)
    if sv[-1] / np.sqrt(len(pts)) > 0.03:  # not a line
        return nearest
    e = vt[0]                                # line direction
    u = np.array([np.cos(bearing), np.sin(bearing)])
    den = u[0] * e[1] - u[1] * e[0]
    if abs(den) < 1e-6:
        return nearest
    t = (mu[0] * e[1] - mu[1] * e[0]) / den
    return float(t) if 0 < t < 1.5 * float(r.max()) + 1.0 else nearest


def _load_default_detector() -> tuple[Any | None, str]:
    try:
        from workbench.acf import load_detector
    except ImportError as e:
        return None, (f"camera landmarks off: the ACF detector is not available ({e})")
    try:
        return load_detector(), ""
    except (WorkbenchError, FileNotFoundError, OSError) as e:
        return None, f"camera landmarks off: no ACF detector model ({e})"


class OracleDetector:
    """A perfect "detector": the renderer's ground-truth boxes of the latest frame.

    For ablations (how well does the SLAM close loops when perception is perfect?)
    and for demos before a detector model is trained. Plate boxes carry their true
    text in ``extra["text"]`` (perfect OCR). It is *not* a vision result: anything
    measured with it says nothing about the ACF detector or Tesseract.

    Parameters
    ----------
    camera : SimCamera
        The camera whose :attr:`~sim2d.camera.SimCamera.last` frame is "detected".
    min_visible_fraction : float
        Boxes less visible than this (occluded or truncated) are skipped.
    """

    def __init__(self, camera: Any, *, min_visible_fraction: float = 0.6) -> None:
        self.camera = camera
        self.min_visible_fraction = float(min_visible_fraction)

    def detect(self, image: np.ndarray) -> list[Any]:
        last = getattr(self.camera, "last", None)
        if last is None:
            return []
        return [b for b in last.boxes
                if b.visible_fraction >= self.min_visible_fraction and not b.ignore]
