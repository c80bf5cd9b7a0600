import cv2
import numpy as np
import pytest

from workbench.errors import WorkbenchError
from workbench.layout import lines as lines_mod
from workbench.layout.lines import LineOptions, detect_lines


def _square(h=120, w=160):
    im = np.zeros((h, w, 3), np.uint8)
    im[30:90, 40:120] = 255
    return im


def test_detect_lines_finds_the_edges_of_a_square():
    segs = detect_lines(_square())
    assert len(segs) >= 4
    d = segs.segments[:, 2:] - segs.segments[:, :2]
    angles = np.degrees(np.arctan2(np.abs(d[:, 1]), np.abs(d[:, 0])))
    assert np.all((angles < 3) | (angles > 87))


def test_detect_lines_accepts_gray_images():
    gray = _square()[..., 0]
    assert len(detect_lines(gray)) >= 4


def test_hough_fallback_finds_segments():
    segs = detect_lines(_square(), options=LineOptions(method="hough"))
    assert segs.method == "hough" and len(segs) >= 4


def test_lsd_missing_falls_back_to_hough(monkeypatch):
    monkeypatch.delattr(cv2, "createLineSegmentDetector", raising=False)
    segs = detect_lines(_square())
    assert segs.method == "hough" and len(segs) >= 4


def test_lsd_output_shape_of_opencv4_is_handled(monkeypatch):
    class Fake:
        def detect(self, gray):
            return (np.array([[[10, 10, 100, 10]], [[10, 10, 10, 100]]], np.float32), None,
                    None, None)

    monkeypatch.setattr(cv2, "createLineSegmentDetector", lambda: Fake(), raising=False)
    segs = detect_lines(_square())
    assert segs.method == "lsd"
    assert segs.segments.shape == (2, 4)


def test_lsd_that_raises_on_creation_falls_back(monkeypatch):
    def broken():
        raise cv2.error("removed")

    monkeypatch.setattr(cv2, "createLineSegmentDetector", broken, raising=False)
    assert detect_lines(_square()).method == "hough"
    assert not lines_mod.lsd_available()


def test_downscaled_detection_returns_input_pixels():
    im = cv2.resize(_square(), (1600, 1200), interpolation=cv2.INTER_NEAREST)
    segs = detect_lines(im, options=LineOptions(max_side_px=400))
    assert segs.segments.max() > 1000  # in input pixels, not working pixels


def test_bad_image_shape_raises():
    with pytest.raises(WorkbenchError, match="image must be"):
        detect_lines(np.zeros((10, 10, 4), np.uint8))


def test_unknown_method_raises():
    with pytest.raises(WorkbenchError, match="method"):
        detect_lines(_square(), options=LineOptions(method="canny"))
