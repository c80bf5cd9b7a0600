"""Shared fixtures of the labelling tests; registers the ``browser`` marker."""

from __future__ import annotations

import cv2
import numpy as np
import pytest


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "browser: real-browser test (JupyterLab + Playwright + /usr/bin/chromium); "
        "select with -m browser, skip with -m 'not browser'",
    )


def textured(height: int = 120, width: int = 160, seed: int = 0) -> np.ndarray:
    """A (H, W, 3) uint8 RGB image of random discs and rectangles (corner-rich)."""
    rng = np.random.default_rng(seed)
    img = np.full((height, width, 3), 128, np.uint8)
    n = max(20, height * width // 500)
    for _ in range(n):
        c = tuple(int(v) for v in rng.integers(0, 255, 3))
        x, y = int(rng.integers(0, width)), int(rng.integers(0, height))
        r = int(rng.integers(3, 12))
        if rng.random() < 0.5:
            cv2.circle(img, (x, y), r, c, -1)
        else:
            cv2.rectangle(img, (x, y), (x + int(r * 1.5), y + r), c, -1)
    return cv2.GaussianBlur(img, (0, 0), 1.0)


@pytest.fixture
def frames():
    """Three small textured frames, the scene shifted 2 px right per frame."""
    base = textured()
    return [np.roll(base, 2 * t, axis=1) for t in range(3)]


@pytest.fixture
def make_textured():
    """The :func:`textured` image maker."""
    return textured
