"""Straight line segments of an image: the raw evidence for vanishing points.

The detector is OpenCV's LSD (von Gioi et al. 2010) when the installed OpenCV
provides ``cv2.createLineSegmentDetector`` (its output shape differs between
OpenCV 4 and 5, and some builds raise on creation); otherwise a scikit-image
fallback runs a probabilistic Hough transform on Canny edges.

References
----------
R. Grompone von Gioi, J. Jakubowicz, J.-M. Morel, G. Randall, "LSD: a fast line
segment detector with a false detection control", IEEE TPAMI 32(4), 2010.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from workbench.errors import WorkbenchError

__all__ = ["LineOptions", "LineSegments", "detect_lines", "lsd_available"]


@dataclass(frozen=True)
class LineOptions:
    """Options of :func:`detect_lines`.

    Attributes
    ----------
    max_side_px : int
        The image is downscaled so its longer side is at most this many pixels
        before detection (segments are returned in input pixels). Default 640.
    min_length_frac : float
        Segments shorter than this fraction of the image diagonal are dropped
        (Hedau used a fixed 30 px at about 640 px). Default 0.025.
    method : str
        ``"auto"`` (LSD if available, else Hough), ``"lsd"`` or ``"hough"``.
    """

    max_side_px: int = 640
    min_length_frac: float = 0.025
    method: str = "auto"


@dataclass
class LineSegments:
    """Detected segments.

    Attributes
    ----------
    segments : (N, 4) float64 ndarray
        ``(x0, y0, x1, y1)`` in input-image pixels, top-left origin, y down.
    method : str
        The detector that produced them (``"lsd"`` or ``"hough"``).
    """

    segments: np.ndarray
    method: str

    @property
    def lengths(self) -> np.ndarray:
        """(N,) float64 segment lengths in pixels."""
        d = self.segments[:, 2:4] - self.segments[:, 0:2]
        return np.hypot(d[:, 0], d[:, 1])

    def __len__(self) -> int:
        return int(self.segments.shape[0])


def lsd_available() -> bool:
    """Whether this OpenCV build provides a working LSD detector."""
    return _make_lsd() is not None


def _make_lsd():
    factory = getattr(cv2, "createLineSegmentDetector", None)
    if factory is None:
        return None
    try:
        return factory()
    except cv2.error:  # some 4.x builds removed LSD for licence reasons
        return None


def _lsd(gray: np.ndarray) -> np.ndarray | None:
    lsd = _make_lsd()
    if lsd is None:
        return None
    try:
        out = lsd.detect(gray)
    except cv2.error:
        return None
    lines = out[0] if isinstance(out, tuple) else out
    if lines is None:
        return np.zeros((0, 4))
    return np.asarray(lines, dtype=np.float64).reshape(-1, 4)


def _hough(gray: np.ndarray) -> np.ndarray:
    from skimage.feature import canny
    from skimage.transform import probabilistic_hough_line

    edges = canny(gray.astype(np.float64) / 255.0, sigma=1.5)
    min_len = max(10, int(0.03 * max(gray.shape)))
    segs = probabilistic_hough_line(
        edges, threshold=10, line_length=min_len, line_gap=3, rng=0
    )
    if not segs:
        return np.zeros((0, 4))
    return np.array([[a[0], a[1], b[0], b[1]] for a, b in segs], dtype=np.float64)


def detect_lines(image: np.ndarray, *, options: LineOptions | None = None) -> LineSegments:
    """Detect straight line segments.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB or (H, W) uint8 ndarray
        The image.
    options : LineOptions, optional
        Detector options; defaults to ``LineOptions()``.

    Returns
    -------
    LineSegments
        Segments in input pixels, shorter ones removed.

    Examples
    --------
    >>> im = np.zeros((120, 160, 3), np.uint8)
    >>> im[30:90, 40:120] = 255
    >>> segs = detect_lines(im)
    >>> len(segs) >= 4
    True
    """
    opts = options or LineOptions()
    if opts.method not in ("auto", "lsd", "hough"):
        raise WorkbenchError("LineOptions.method must be 'auto', 'lsd' or 'hough', "
                             f"got {opts.method!r}")
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 3:
        gray = cv2.cvtColor(np.ascontiguousarray(image, dtype=np.uint8), cv2.COLOR_RGB2GRAY)
    elif image.ndim == 2:
        gray = np.ascontiguousarray(image, dtype=np.uint8)
    else:
        raise WorkbenchError(f"image must be (H, W, 3) RGB or (H, W) gray, got shape {image.shape}")
    h, w = gray.shape
    scale = min(1.0, opts.max_side_px / max(h, w))
    if scale < 1.0:
        gray = cv2.resize(gray, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    segs = None
    method = "hough"
    if opts.method in ("auto", "lsd"):
        segs = _lsd(gray)
        method = "lsd"
        if segs is None and opts.method == "lsd":
            raise WorkbenchError("this OpenCV build has no LSD; use LineOptions(method='hough')")
    if segs is None:
        segs = _hough(gray)
        method = "hough"
    segs = segs / scale
    d = segs[:, 2:4] - segs[:, 0:2]
    keep = np.hypot(d[:, 0], d[:, 1]) >= opts.min_length_frac * np.hypot(h, w)
    return LineSegments(segments=segs[keep], method=method)
