"""Camera landmarks: doors, text plates and signs seen by the ACF detector, located by LIDAR.

For each camera frame (thesis 6.4.3):

1. the ACF detector (:func:`workbench.acf.load_detector`) returns boxes
   ``(x, y, w, h)`` with a class and a score;
2. the bearing of a box is the bearing of its centre column through the pinhole
   model, ``atan2(cx - u, fx)`` (counter-clockwise, 0 ahead);
3. its range comes from the LIDAR beams spanning the box (+-``beam_window``): when
   their returns lie on one wall line, the box's edge rays are intersected with it
   and the object is the midpoint (foreshortening corrected); else their median when
   most of them return; when most pass through (an open door), the wall line fitted
   through the returns beside the gap, intersected with the bearing.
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
        Detections below this score are dropped (detector units; the ACF models'
        calibrated confidence in [0, 1]). At 0.7 the sim-camera model's plates on
        the corridor-loop route are 0.99 precise (0.92 with all detections).
    beam_window : int
        Half-width of the LIDAR beam window around the bearing, beams.
    ocr : bool
        Read plate text with Tesseract when pytesseract and the tesseract binary exist.
    min_plate_width_px : int
        Narrower plates are not read (too few pixels for OCR), whoever reads them
        (Tesseract or a detector reporting text); they get a descriptor.
    max_range_m : float
        Landmarks farther than this are dropped, metres.
    detect_every : int
        Run the detector on every ``detect_every``-th frame only (1 = all); the
        frames between give no detections.
    max_detect_hz : float
        When frames come with a time stamp (``detect(image, stamp_s=t)``, as in the
        run loop), the detector runs at most this often, Hz (0 = every frame). One
        detection costs several renderings, so a 5 Hz camera loop stays faster than
        real time; the landmarks need no more (a plate stays in view for seconds).
    """

    min_score: float = 0.7
    beam_window: int = 2
    ocr: bool = True
    min_plate_width_px: int = 40
    max_range_m: float = 3.5
    detect_every: int = 1
    max_detect_hz: float = 1.0

    def __post_init__(self) -> None:
        if int(self.detect_every) < 1:
            raise WorkbenchError(f"LandmarkCameraOptions: `detect_every` must be >= 1, got "
                                 f"{self.detect_every}")
        if not (np.isfinite(self.max_detect_hz) and self.max_detect_hz >= 0):
            raise WorkbenchError(f"LandmarkCameraOptions: `max_detect_hz` must be >= 0, got "
                                 f"{self.max_detect_hz}")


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


def read_text(image: np.ndarray, box: Sequence[float], *,
              min_confidence: float = 60.0) -> str | None:
    """Plate text in ``box`` read by Tesseract (single line), or None if nothing legible.

    The crop is enlarged to about 96 px high and Otsu-binarised (no text if the two
    classes differ by less than 40 grey levels); the ink is the
    minority colour (light text on a dark plate or dark on light). Ink components
    that touch the crop's edge (the wall around a loose box), thin outlines (the
    plate's frame line) and components too flat / too tall for a glyph are dropped;
    the rest is cropped to its extent and handed to Tesseract as dark text on white
    (``--psm 7``, one line). On rendered corridor plates seen head-on from
    2.6-3.5 m this read 17 of 19 boxes jittered by +-6 % right and none wrong;
    without the clean-up 3 of 19.

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray, RGB
    box : (x, y, w, h), pixels
    min_confidence : float
        Tesseract's word confidence (0-100) every word must reach; else None.

    Returns
    -------
    str or None
        Letters, digits and single spaces; None when fewer than two characters
        or when Tesseract is unsure of a word.
    """
    import pytesseract

    ink = _plate_ink(image, box)
    if ink is None:
        return None
    data = pytesseract.image_to_data(ink, config="--psm 7",
                                     output_type=pytesseract.Output.DICT)
    words = [(str(w), float(c)) for w, c in zip(data["text"], data["conf"])
             if str(w).strip() and float(c) >= 0]
    if not words or min(c for _, c in words) < min_confidence:
        return None  # a guess: better no identity than a wrong one
    text = re.sub(r"[^A-Za-z0-9 ]+", "", " ".join(w for w, _ in words)).strip()
    text = re.sub(r"\s+", " ", text)
    return text if len(text) >= 2 else None


def _plate_ink(image: np.ndarray, box: Sequence[float], *,
               height_px: int = 96) -> np.ndarray | None:
    """The glyphs of a plate crop as a ``(h, w)`` uint8 image, black on white, or None."""
    import cv2

    h, w = image.shape[:2]
    x, y, bw, bh = box
    x0, y0 = max(int(x), 0), max(int(y), 0)
    x1, y1 = min(int(np.ceil(x + bw)), w), min(int(np.ceil(y + bh)), h)
    if x1 - x0 < 4 or y1 - y0 < 4:
        return None
    grey = cv2.cvtColor(np.ascontiguousarray(image[y0:y1, x0:x1]), cv2.COLOR_RGB2GRAY)
    scale = max(1.0, height_px / grey.shape[0])
    grey = cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
    _, bw_img = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    dark = bw_img == 0
    if dark.all() or not dark.any() or grey[~dark].mean() - grey[dark].mean() < 40.0:
        return None  # no contrast: a blank wall, not lettering
    ink = dark if dark.mean() < 0.5 else ~dark
    n, lab, st, _ = cv2.connectedComponentsWithStats(ink.astype(np.uint8), connectivity=8)
    H, W = ink.shape
    cx, cy, cw, ch, area = st[:, 0], st[:, 1], st[:, 2], st[:, 3], st[:, 4]
    frame = (cw > 0.4 * W) & (area < 0.12 * cw * ch)  # a thin outline round the text
    keep = ((cx > 0) & (cy > 0) & (cx + cw < W) & (cy + ch < H) & ~frame
            & (ch >= 0.1 * H) & (ch <= 0.9 * H) & (cw <= 0.9 * W))
    keep[0] = False
    if not keep.any():
        return None
    m = keep[lab]
    ys, xs = np.nonzero(m)
    out = np.full(m.shape, 255, np.uint8)
    out[m] = 0
    out = out[max(ys.min() - 4, 0):ys.max() + 5, max(xs.min() - 4, 0):xs.max() + 5]
    return cv2.copyMakeBorder(out, 12, 12, 12, 12, cv2.BORDER_CONSTANT, value=255)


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
        self.n_frames = 0
        self._last_detect_s = -np.inf

    def detect(self, image: np.ndarray, *, stamp_s: float | None = None) -> list[Any]:
        """Run the detector; boxes of the known kinds above ``min_score``.

        Frames skipped by ``detect_every`` or ``max_detect_hz`` (needs ``stamp_s``,
        seconds) give no boxes.
        """
        if not self.enabled:
            return []
        self.n_frames += 1
        hz = self.options.max_detect_hz
        if (self.n_frames - 1) % int(self.options.detect_every) or (
                stamp_s is not None and hz > 0
                and float(stamp_s) - self._last_detect_s < 1.0 / hz - 1e-6):
            self.last_boxes = []
            return []
        if stamp_s is not None:
            self._last_detect_s = float(stamp_s)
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
            located = _locate_on_wall(scan, idx, left, right)
            if located is not None:
                rng, bearing = located
            else:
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
            conf = _confidence(getattr(b, "score", None))
            out.append(LandmarkObservation(kind=kind, bearing_rad=bearing, range_m=rng,
                                           text=text, descriptor=desc, confidence=conf,
                                           stamp_s=float(stamp_s)))
        return out


def _confidence(score: float | None) -> float:
    """A detection score as a confidence in [0, 1].

    :meth:`workbench.acf.Detector.detect` already returns calibrated confidences in
    [0, 1] (kept as they are); raw margins outside [0, 1] go through a logistic.
    None (the oracle) is 1.
    """
    if score is None:
        return 1.0
    s = float(score)
    if 0.0 <= s <= 1.0:
        return s
    return float(1.0 / (1.0 + np.exp(-s)))


def _locate_on_wall(scan: LaserScan, idx: np.ndarray, left: float,
                    right: float) -> tuple[float, float] | None:
    """Range and bearing of the centre of a flat object on a wall, or None.

    A door or plate seen at an angle is foreshortened: its box's centre column is
    not the image of its centre, and the median range over the box is biased
    towards the near end. When the returns of the beams spanning the box lie on one
    line (the wall, total least squares, RMS residual <= 2 cm), the rays of the
    box's left and right edges are intersected with that line; the object's centre
    is the midpoint of the two points. For a door 3.5 m down a corridor (oracle box)
    this cut the error from 0.64 m to 0.2 m; a plate seen head-on is within 2 cm.
    """
    r = scan.ranges[idx]
    ok = np.isfinite(r)
    if ok.sum() < 4 or 2 * ok.sum() <= len(idx):
        return None
    ang = scan.angles[idx][ok]
    pts = r[ok, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    mu = pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(pts - mu, full_matrices=False)
    if sv[-1] / np.sqrt(len(pts)) > 0.02:
        return None
    e = vt[0]
    ends = []
    for a in (left, right):
        u = np.array([np.cos(a), np.sin(a)])
        den = u[0] * e[1] - u[1] * e[0]
        if abs(den) < 1e-3:
            return None
        t = (mu[0] * e[1] - mu[1] * e[0]) / den
        if not 0.0 < t < 1.5 * float(r[ok].max()) + 0.5:
            return None
        ends.append(t * u)
    c = 0.5 * (ends[0] + ends[1])
    return float(np.hypot(*c)), float(np.arctan2(c[1], c[0]))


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
    """The sim-camera model (:mod:`sim2d.sim_detector`) if shipped, else the ACF default."""
    try:
        from workbench.acf import load_detector
    except ImportError as e:
        return None, (f"camera landmarks off: the ACF detector is not available ({e})")
    from sim2d.sim_detector import default_model_path

    sim_model = default_model_path()
    if sim_model.exists():
        try:
            return load_detector(sim_model), ""
        except (WorkbenchError, FileNotFoundError, OSError):
            pass  # fall back to the workbench fast model below
    try:
        return load_detector("fast"), ""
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
