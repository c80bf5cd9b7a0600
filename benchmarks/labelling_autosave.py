"""Cost of the labelling session's autosave per edit, against a bare JSON write.

Every edit of a :class:`labelling.LabelSession` rewrites the whole COCO file
atomically (temp file + fsync + rename, previous version kept as ``.bak``).
Prints milliseconds per edit for sessions of 100, 1000 and 10000 frames (one box
on every tenth frame) and the ratio to ``json.dump`` of the same document to a
plain file, measured in the same run.

Usage::

    python benchmarks/labelling_autosave.py
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

import numpy as np

from labelling import LabelSession
from labelling.sources import Source
from workbench.annotation import Box


class _Frames(Source):
    """``n`` named 1280 x 720 frames that are never decoded."""

    def __init__(self, n: int) -> None:
        self.names = [f"f{i:05d}.jpg" for i in range(n)]
        self.skipped = []
        self.description = f"{n} frames"

    def size(self, index: int) -> tuple[int, int]:
        return (1280, 720)

    def image(self, index: int) -> np.ndarray:
        return np.zeros((720, 1280, 3), np.uint8)


def main() -> None:
    print(f"{'frames':>7s} {'ms/edit':>8s} {'json.dump ms':>13s} {'ratio':>6s} {'file MB':>8s}")
    for n in (100, 1000, 10000):
        with tempfile.TemporaryDirectory() as d:
            s = LabelSession(Path(d) / "labels.json", _Frames(n))
            for i in range(0, n, 10):
                s._frames[i].boxes.append(Box(1, 1, 10, 10, "door"))
            k = 10
            t0 = time.perf_counter()
            for j in range(k):
                s.add_box(j, 5, 5, 20, 20, "door")
            per_edit = (time.perf_counter() - t0) / k
            doc = s._document()
            t0 = time.perf_counter()
            for _ in range(k):
                with open(Path(d) / "plain.json", "w") as f:
                    json.dump(doc, f)
            plain = (time.perf_counter() - t0) / k
            size = (Path(d) / "labels.json").stat().st_size / 1e6
            s.close()
        print(f"{n:7d} {per_edit * 1e3:8.1f} {plain * 1e3:13.1f} {per_edit / plain:6.1f} "
              f"{size:8.2f}")


if __name__ == "__main__":
    main()
