"""KLT point tracker that propagates box labels through video frames.

The thesis (section 6.2.1) labelled its training data with MATLAB's Ground Truth
Labeler, whose *Point Tracker* automation seeds corners inside each box with a
chosen detector, tracks them with the Kanade-Lucas-Tomasi tracker and moves the
box with the geometric transform of the tracked points. This module does the
same with OpenCV:

1. **Seed** corners inside the box with one of :data:`DETECTORS`:
   ``mineigen`` (Shi-Tomasi minimum eigenvalue, ``cv2.goodFeaturesToTrack``),
   ``harris`` (Harris-Stephens response, same call with ``useHarrisDetector``),
   ``fast`` (Rosten-Drummond FAST), ``orb`` (oriented FAST, Rublee et al.) or
   ``sift`` (difference-of-Gaussian keypoints, Lowe). OpenCV's wheels carry no
   SURF (it is patented and lives only in non-free contrib builds), so the
   thesis's SURF row is reproduced with SIFT, its closest free relative.
2. **Track** the points with pyramidal Lucas-Kanade
   (``cv2.calcOpticalFlowPyrLK``, Bouguet's implementation) and reject those
   whose forward-backward error exceeds ``fb_max_error_px`` (Kalal et al. 2010).
3. **Move the box** with the similarity transform (scale, rotation,
   translation) from the reference points to the tracked points, estimated with
   RANSAC (``cv2.estimateAffinePartial2D``). The box keeps its aspect ratio: its
   centre is mapped by the transform and its sides are multiplied by the scale.
   When fewer than ``min_points`` inliers survive, the box is re-seeded in the
   current frame; when that fails too, the track is *lost*.

References
----------
.. [1] B. D. Lucas, T. Kanade, "An iterative image registration technique with an
   application to stereo vision", IJCAI 1981.
.. [2] J. Shi, C. Tomasi, "Good features to track", CVPR 1994.
.. [3] J.-Y. Bouguet, "Pyramidal implementation of the Lucas Kanade feature
   tracker", Intel Corporation, 2000.
.. [4] Z. Kalal, K. Mikolajczyk, J. Matas, "Forward-backward error: automatic
   detection of tracking failures", ICPR 2010.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from workbench.annotation import Box
from workbench.errors import WorkbenchError

__all__ = [
    "DETECTORS",
    "DETECTOR_NAMES",
    "TrackerOptions",
    "TrackStep",
    "PointTracker",
    "detect_points",
    "propagate_boxes",
    "box_iou",
]

#: Corner detectors that can seed the tracker.
DETECTORS: tuple[str, ...] = ("mineigen", "harris", "fast", "orb", "sift")
#: Display names (as in MATLAB's Point Tracker automation) -> detector key.
DETECTOR_NAMES: dict[str, str] = {
    "Minimum Eigenvalue": "mineigen",
    "Harris": "harris",
    "FAST": "fast",
    "ORB": "orb",
    "SIFT": "sift",
}


@dataclass(frozen=True)
class TrackerOptions:
    """Every tunable of the point tracker, with its default.

    Attributes
    ----------
    max_points : int
        Most corners seeded per box (strongest first). Default 200.
    quality_level : float
        ``mineigen``/``harris``: a corner is kept when its response is at least
        this fraction of the best one in the box. Default 0.01.
    min_distance_px : float
        ``mineigen``/``harris``: smallest distance between two seeded corners,
        pixels. Default 3.
    block_size : int
        ``mineigen``/``harris``: side of the structure-tensor window, pixels.
        Default 5.
    harris_k : float
        Harris-Stephens ``k``. Default 0.04.
    fast_threshold : int
        FAST intensity threshold, grey levels. Default 10.
    win_size_px : int
        Side of the Lucas-Kanade window, pixels. Default 21.
    max_level : int
        Number of pyramid levels above the image (0 = no pyramid). Default 3.
    fb_max_error_px : float
        Largest forward-backward error of a kept point, pixels. Default 2.
    ransac_reproj_px : float
        RANSAC inlier threshold of the similarity fit, pixels. Default 2.
    min_points : int
        Fewest inlier points that still move a box (a similarity needs 2; one
        more gives RANSAC a check); with fewer the track is lost. Default 3.
    min_inlier_fraction : float
        Fewest inliers, as a fraction of the points tracked into the frame,
        that still move a box; fewer means the points agree only by chance (the
        scene changed, the object left) and the track is lost. Default 0.25.
    reseed_fraction : float
        Re-seed the box in the current frame once fewer than this fraction of
        its seeded points survive. Default 0.5.
    max_scale_change : float
        Largest frame-to-frame scale change accepted (a factor); larger jumps
        mark the track lost. Default 1.5.
    normalize : bool
        Give every grey frame zero mean and unit variance before tracking
        (stretched back to 0..255), so exposure and gain changes between frames
        do not break Lucas-Kanade's brightness constancy. Default True.
    presmooth_sigma_px : float
        Gaussian blur applied to every grey frame against sensor noise, pixels
        (0 = none). Default 1.
    """

    max_points: int = 200
    quality_level: float = 0.01
    min_distance_px: float = 3.0
    block_size: int = 5
    harris_k: float = 0.04
    fast_threshold: int = 10
    win_size_px: int = 21
    max_level: int = 3
    fb_max_error_px: float = 2.0
    ransac_reproj_px: float = 2.0
    min_points: int = 3
    min_inlier_fraction: float = 0.25
    reseed_fraction: float = 0.5
    max_scale_change: float = 1.5
    normalize: bool = True
    presmooth_sigma_px: float = 1.0

    def __post_init__(self) -> None:
        if self.max_points < 1:
            raise WorkbenchError(f"max_points must be >= 1, got {self.max_points}")
        if self.win_size_px < 3:
            raise WorkbenchError(f"win_size_px must be >= 3, got {self.win_size_px}")
        if self.min_points < 2:
            raise WorkbenchError(f"min_points must be >= 2, got {self.min_points}")
        if not 0.0 <= self.min_inlier_fraction <= 1.0:
            raise WorkbenchError(
                f"min_inlier_fraction must be in [0, 1], got {self.min_inlier_fraction}")
        if not 0.0 < self.reseed_fraction <= 1.0:
            raise WorkbenchError(
                f"reseed_fraction must be in (0, 1], got {self.reseed_fraction}"
            )
        if self.fb_max_error_px <= 0:
            raise WorkbenchError(f"fb_max_error_px must be > 0, got {self.fb_max_error_px}")
        if self.presmooth_sigma_px < 0:
            raise WorkbenchError(
                f"presmooth_sigma_px must be >= 0, got {self.presmooth_sigma_px}")
        if self.max_scale_change <= 1.0:
            raise WorkbenchError(
                f"max_scale_change must be > 1, got {self.max_scale_change}"
            )


@dataclass
class TrackStep:
    """The state of one tracked box after a frame.

    Attributes
    ----------
    box : Box
        The box in this frame (the last good estimate when ``lost``).
    lost : bool
        True once the track could not be continued.
    n_points : int
        Inlier points that moved the box in this frame.
    points : (N, 2) float32 ndarray
        The tracked points ``(x, y)`` in pixels.
    reseeded : bool
        True when the box was re-seeded with fresh corners in this frame.
    """

    box: Box
    lost: bool
    n_points: int
    points: np.ndarray = field(repr=False)
    reseeded: bool = False


def _gray(frame: np.ndarray, *, name: str = "frame") -> np.ndarray:
    a = np.asarray(frame)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = cv2.cvtColor(np.ascontiguousarray(a[:, :, :3]), cv2.COLOR_RGB2GRAY)
    elif a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim != 2 or a.size == 0:
        raise WorkbenchError(f"{name} must be an (H, W, 3) RGB or (H, W) image, got {a.shape}")
    if a.dtype != np.uint8:
        raise WorkbenchError(f"{name} must be uint8, got {a.dtype}")
    return np.ascontiguousarray(a)


def _prepare(gray: np.ndarray, options: TrackerOptions) -> np.ndarray:
    """Photometric normalisation and pre-smoothing of a grey frame (uint8 out)."""
    g = gray
    if options.presmooth_sigma_px > 0:
        g = cv2.GaussianBlur(g, (0, 0), options.presmooth_sigma_px)
    if options.normalize:
        f = g.astype(np.float32)
        sd = float(f.std())
        if sd > 1e-6:
            f = (f - float(f.mean())) * (48.0 / sd) + 128.0
        g = np.clip(f + 0.5, 0, 255).astype(np.uint8)
    return g


def _check_detector(detector: str) -> str:
    key = DETECTOR_NAMES.get(detector, detector)
    key = str(key).lower()
    if key == "surf":
        raise WorkbenchError(
            "SURF is not available in OpenCV's wheels (patented, non-free contrib only); "
            "use 'sift', its closest free relative"
        )
    if key not in DETECTORS:
        raise WorkbenchError(f"detector must be one of {DETECTORS}, got {detector!r}")
    return key


def detect_points(
    gray: np.ndarray,
    box: Box | tuple[float, float, float, float],
    *,
    detector: str = "mineigen",
    options: TrackerOptions = TrackerOptions(),
) -> np.ndarray:
    """Seed corners inside a box.

    Parameters
    ----------
    gray : (H, W) uint8 ndarray, or (H, W, 3) uint8 RGB
        The frame.
    box : Box or (x, y, w, h)
        Region to seed, pixels.
    detector : {'mineigen', 'harris', 'fast', 'orb', 'sift'}
        Corner detector (display names of :data:`DETECTOR_NAMES` are accepted).
    options : TrackerOptions

    Returns
    -------
    (N, 2) float32 ndarray
        Corner positions ``(x, y)`` in pixels, strongest first, at most
        ``options.max_points``.

    Examples
    --------
    >>> img = np.zeros((40, 40), np.uint8); img[10:30, 10:30] = 255
    >>> pts = detect_points(img, (5, 5, 30, 30))
    >>> len(pts) >= 4
    True
    """
    key = _check_detector(detector)
    g = _gray(gray)
    x, y, w, h = box.xywh if isinstance(box, Box) else tuple(float(v) for v in box)
    H, W = g.shape
    x0, y0 = int(max(np.floor(x), 0)), int(max(np.floor(y), 0))
    x1, y1 = int(min(np.ceil(x + w), W)), int(min(np.ceil(y + h), H))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return np.zeros((0, 2), np.float32)
    mask = np.zeros_like(g)
    mask[y0:y1, x0:x1] = 255
    n = options.max_points
    if key in ("mineigen", "harris"):
        pts = cv2.goodFeaturesToTrack(
            g, maxCorners=n, qualityLevel=options.quality_level,
            minDistance=options.min_distance_px, mask=mask, blockSize=options.block_size,
            useHarrisDetector=key == "harris", k=options.harris_k,
        )
        return np.zeros((0, 2), np.float32) if pts is None else pts.reshape(-1, 2)
    if key == "fast":
        det = cv2.FastFeatureDetector_create(threshold=options.fast_threshold)
    elif key == "orb":
        det = cv2.ORB_create(nfeatures=n, edgeThreshold=15, patchSize=15)
    else:
        det = cv2.SIFT_create(nfeatures=n)
    kps = det.detect(g, mask)
    kps = sorted(kps, key=lambda k: -k.response)[:n]
    if not kps:
        return np.zeros((0, 2), np.float32)
    return np.array([k.pt for k in kps], np.float32).reshape(-1, 2)


def _similarity(src: np.ndarray, dst: np.ndarray, thr: float) -> tuple[np.ndarray | None, int]:
    """Similarity transform ``dst ~ M @ [src, 1]`` by RANSAC, and its inlier count."""
    if len(src) < 2:
        return None, 0
    M, inl = cv2.estimateAffinePartial2D(
        src.reshape(-1, 1, 2), dst.reshape(-1, 1, 2), method=cv2.RANSAC,
        ransacReprojThreshold=thr, maxIters=2000, confidence=0.99, refineIters=10,
    )
    if M is None or inl is None:
        return None, 0
    return M, int(inl.sum())


def _apply(M: np.ndarray, box: Box) -> Box:
    """Map a box through a similarity: centre transformed, sides scaled."""
    s = float(np.sqrt(abs(np.linalg.det(M[:, :2]))))
    cx, cy = box.x + box.w / 2.0, box.y + box.h / 2.0
    ncx, ncy = M @ np.array([cx, cy, 1.0])
    w, h = box.w * s, box.h * s
    return replace(box, x=float(ncx - w / 2.0), y=float(ncy - h / 2.0), w=w, h=h,
                   extra=dict(box.extra))


class PointTracker:
    """Track one box through frames with KLT points (MATLAB's ``vision.PointTracker``).

    Parameters
    ----------
    detector : {'mineigen', 'harris', 'fast', 'orb', 'sift'}
        Corner detector that seeds the points.
    options : TrackerOptions

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> img = cv2.GaussianBlur(rng.integers(0, 255, (80, 80), dtype=np.uint8), (0, 0), 1.5)
    >>> t = PointTracker()
    >>> t.initialize(img, Box(20, 20, 30, 30, "door"))
    >>> step = t.step(np.roll(img, 3, axis=1))
    >>> step.lost, round(step.box.x)
    (False, 23)
    """

    def __init__(self, *, detector: str = "mineigen", options: TrackerOptions = TrackerOptions()):
        self.detector = _check_detector(detector)
        self.options = options
        self._prev: np.ndarray | None = None
        self._ref_pts = np.zeros((0, 2), np.float32)
        self._cur_pts = np.zeros((0, 2), np.float32)
        self._ref_box: Box | None = None
        self._box: Box | None = None
        self._n_seeded = 0
        self.lost = True

    @property
    def box(self) -> Box | None:
        """The current box estimate (None before :meth:`initialize`)."""
        return self._box

    def _seed(self, gray: np.ndarray, box: Box) -> int:
        pts = detect_points(gray, box, detector=self.detector, options=self.options)
        self._ref_pts = pts.copy()
        self._cur_pts = pts.copy()
        self._ref_box = box
        self._n_seeded = len(pts)
        return len(pts)

    def initialize(self, frame: np.ndarray, box: Box) -> None:
        """Seed points inside ``box`` in ``frame``.

        A box in which the detector finds fewer than ``options.min_points``
        corners (a blank wall) starts lost.
        """
        if not isinstance(box, Box):
            raise WorkbenchError(
                f"box must be a workbench.annotation.Box, got {type(box).__name__}")
        g = _prepare(_gray(frame), self.options)
        self._prev = g
        self._box = box
        self.lost = self._seed(g, box) < self.options.min_points

    def step(self, frame: np.ndarray) -> TrackStep:
        """Track the points into ``frame`` and move the box.

        Returns
        -------
        TrackStep
        """
        if self._prev is None or self._box is None:
            raise WorkbenchError("call PointTracker.initialize(frame, box) before step(frame)")
        g = _prepare(_gray(frame), self.options)
        if g.shape != self._prev.shape:
            raise WorkbenchError(
                f"frame size changed from {self._prev.shape[::-1]} to {g.shape[::-1]}; "
                "all frames of a sequence must have the same size"
            )
        o = self.options
        if self.lost or len(self._cur_pts) == 0:
            self.lost = True
            self._prev = g
            return TrackStep(self._box, True, 0, np.zeros((0, 2), np.float32))
        lk = dict(winSize=(o.win_size_px, o.win_size_px), maxLevel=o.max_level,
                  criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
        p0 = self._cur_pts.reshape(-1, 1, 2)
        p1, st, _ = cv2.calcOpticalFlowPyrLK(self._prev, g, p0, None, **lk)
        p0b, stb, _ = cv2.calcOpticalFlowPyrLK(g, self._prev, p1, None, **lk)
        fb = np.linalg.norm(p0b.reshape(-1, 2) - self._cur_pts, axis=1)
        keep = (st.ravel() == 1) & (stb.ravel() == 1) & (fb <= o.fb_max_error_px)
        ref, cur = self._ref_pts[keep], p1.reshape(-1, 2)[keep]
        M, n_in = _similarity(ref, cur, o.ransac_reproj_px)
        prev_box = self._box
        reseeded = False
        if M is None or n_in < max(o.min_points, o.min_inlier_fraction * len(self._cur_pts)):
            self.lost = True
            self._prev = g
            return TrackStep(prev_box, True, n_in, cur)
        new_box = _apply(M, self._ref_box)
        ratio = new_box.w / prev_box.w
        if not (1.0 / o.max_scale_change <= ratio <= o.max_scale_change):
            self.lost = True
            self._prev = g
            return TrackStep(prev_box, True, n_in, cur)
        self._box = new_box
        self._ref_pts, self._cur_pts = ref, cur
        if len(cur) < o.reseed_fraction * self._n_seeded:
            n = self._seed(g, new_box)
            reseeded = True
            if n < o.min_points:
                self.lost = True
        self._prev = g
        return TrackStep(new_box, False, n_in, cur, reseeded)


def propagate_boxes(
    frames: Sequence[np.ndarray],
    boxes: list[Box],
    *,
    detector: str = "mineigen",
    options: TrackerOptions = TrackerOptions(),
) -> list[list[Box]]:
    """Propagate the boxes of the first frame through the following frames.

    Parameters
    ----------
    frames : sequence of (H, W, 3) uint8 RGB ndarray
        The sequence; ``frames[0]`` holds ``boxes``. All frames have one size.
    boxes : list of Box
        Boxes labelled in ``frames[0]``.
    detector : {'mineigen', 'harris', 'fast', 'orb', 'sift'}
        Corner detector seeding each box (display names such as
        ``"Minimum Eigenvalue"`` are accepted). SURF is not offered: OpenCV's
        wheels do not carry it.
    options : TrackerOptions

    Returns
    -------
    list of list of Box
        ``result[t][k]`` is box ``k`` in frame ``t`` (``result[0]`` are copies
        of ``boxes``). Propagated boxes carry ``extra["propagated"] = True`` and
        ``extra["track_id"] = k``; a box whose track was lost keeps its last
        estimate with ``extra["lost"] = True`` (drop those before training).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> img = cv2.GaussianBlur(rng.integers(0, 255, (60, 90, 3), dtype=np.uint8), (0, 0), 1.5)
    >>> seq = [np.roll(img, 2 * t, axis=1) for t in range(3)]
    >>> out = propagate_boxes(seq, [Box(20, 15, 30, 30, "sign")])
    >>> [round(f[0].x) for f in out], out[2][0].extra["propagated"]
    ([20, 22, 24], True)
    """
    if len(frames) == 0:
        raise WorkbenchError("frames must hold at least one image, got an empty sequence")
    for b in boxes:
        if not isinstance(b, Box):
            raise WorkbenchError(f"boxes must be workbench.annotation.Box, got {type(b).__name__}")
    key = _check_detector(detector)
    first = frames[0]
    trackers = []
    for b in boxes:
        t = PointTracker(detector=key, options=options)
        t.initialize(first, b)
        trackers.append(t)
    out: list[list[Box]] = [[replace(b, extra=dict(b.extra)) for b in boxes]]
    for frame in frames[1:]:
        row = []
        for k, t in enumerate(trackers):
            step = t.step(frame)
            extra = {k2: v for k2, v in step.box.extra.items() if k2 != "lost"}
            extra.update(propagated=True, track_id=k, detector=key)
            if step.lost:
                extra["lost"] = True
            row.append(replace(step.box, score=None, extra=extra))
        out.append(row)
    return out


def box_iou(a: Box, b: Box) -> float:
    """Intersection over union of two boxes, in [0, 1].

    Examples
    --------
    >>> box_iou(Box(0, 0, 10, 10, "a"), Box(5, 0, 10, 10, "a"))
    0.3333333333333333
    """
    ax0, ay0, ax1, ay1 = a.xyxy
    bx0, by0, bx1, by1 = b.xyxy
    iw = max(0.0, min(ax1, bx1) - max(ax0, bx0))
    ih = max(0.0, min(ay1, by1) - max(ay0, by0))
    inter = iw * ih
    union = a.area + b.area - inter
    return inter / union if union > 0 else 0.0
