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
