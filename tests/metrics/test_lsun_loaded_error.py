"""LSUN and Hedau pixel errors on a layout read by the LSUN reader."""

from __future__ import annotations

import json

import numpy as np

from workbench.annotation import FACE_CODES
from workbench.datasets.lsun import load_lsun
from workbench.metrics.layout import hedau_pixel_error, lsun_pixel_error

W, H = 320, 240
#: An LSUN type 0 record: key points in the toolkit's 1-based pixels.
POINTS = [[101, 71], [1, 21], [101, 171], [1, 226], [221, 166], [320, 231], [221, 76],
          [320, 16]]


def test_lsun_error_on_an_lsun_loaded_layout(tmp_path):
    (tmp_path / "v.json").write_text(json.dumps([{"image": "a", "type": 0, "point": POINTS,
                                                  "resolution": [H, W]}]))
    gt = load_lsun(tmp_path / "v.json").annotation(0).layout.face_map(W, H)
    assert lsun_pixel_error(gt.copy(), gt).error == 0.0
    assert hedau_pixel_error(gt.copy(), gt).error == 0.0
    left, right = gt == FACE_CODES["left"], gt == FACE_CODES["right"]
    swapped = gt.copy()
    swapped[left], swapped[right] = FACE_CODES["right"], FACE_CODES["left"]
    area = (left.sum() + right.sum()) / gt.size
    # Hedau's error counts the swapped walls; LSUN's matches faces one-to-one first
    # (the toolkit's pixelwiseAccuracy.m, Hungarian), so a pure renaming costs nothing
    r = lsun_pixel_error(swapped, gt)
    assert r.error == 0.0 and r.mapping["right"] == "left"
    assert np.isclose(hedau_pixel_error(swapped, gt).error, area) and area > 0.2
    # naming the left wall "middle" cannot be matched away: the smaller face is lost
    merged = gt.copy()
    merged[left] = FACE_CODES["middle"]
    lost = min(left.sum(), (gt == FACE_CODES["middle"]).sum()) / gt.size
    assert np.isclose(lsun_pixel_error(merged, gt).error, lost)
