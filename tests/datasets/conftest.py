"""Fixtures for the data-set reader tests: where the real development data is."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def _data_root() -> Path:
    env = os.environ.get("SCENE_WORKBENCH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "data"


@pytest.fixture
def shared_data():
    """A function ``name -> Path`` of a real data set folder, skipping when absent."""

    def get(name: str) -> Path:
        p = _data_root() / name
        if not p.exists():
            pytest.skip(f"real data {p} is absent (set SCENE_WORKBENCH_DATA to the data folder)")
        return p

    return get


@pytest.fixture
def tiny_yolo(tmp_path):
    """A one-image YOLO folder: a door and a cabinet door (DoorDetect's class names)."""
    import numpy as np

    from workbench.imageio import write_image

    write_image(tmp_path / "images" / "a.png", np.zeros((10, 10, 3), np.uint8))
    (tmp_path / "labels").mkdir()
    (tmp_path / "labels" / "a.txt").write_text("0 0.5 0.5 0.2 0.2\n1 0.5 0.5 0.4 0.4\n")
    (tmp_path / "obj.names").write_text("door\ncabinet door\n")
    return tmp_path
