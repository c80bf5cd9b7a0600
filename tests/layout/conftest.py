"""Fixtures of the layout tests; helpers live in ``layout_testkit.py`` beside this file."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from layout_testkit import data_root  # noqa: E402


@pytest.fixture
def hedau_root() -> Path:
    root = data_root() / "hedau"
    if not (root / "Images").is_dir():
        pytest.skip(f"Hedau data not found at {root} (set SCENE_WORKBENCH_DATA)")
    return root


ROOM_CAMERAS = [(8, 7), (-15, 5), (25, 9), (-5, 11), (15, 4), (-25, 8), (3, 6), (-10, 10)]


@pytest.fixture(scope="session")
def room_samples():
    """Rendered rooms ``(name, image, fields, labels)`` with exact ground truth."""
    from layout_testkit import render_room

    out = []
    for i, (yaw, pitch) in enumerate(ROOM_CAMERAS):
        im, fields, _ = render_room(yaw=yaw, pitch=pitch, cam=(1.6 + 0.15 * i, 1.4, 0.5))
        out.append((f"room{i}", im, fields, fields))
    return out


@pytest.fixture(scope="session")
def room_model(room_samples):
    """A small layout model trained on the first six rendered rooms."""
    from workbench.layout.train import TrainOptions, train_layout_model

    return train_layout_model(room_samples[:6], train=TrainOptions(
        n_estimators=20, max_regions=4000, candidates_per_image=200, svm_epochs=150))
