"""Speed of the whole layout recovery against one LSD pass on the same image.

Prints the median wall time of ``workbench.layout.recover`` on a 640x480 image
(a Hedau image resized, or a synthetic room when the data is absent), the
median time of one OpenCV LSD pass on the same image, their ratio (target
<= 10x), each stage's share, and the process's peak resident memory.

The recovery is timed with the model's own options (the shipped model: single
pass) and, when the model has the re-estimation stage, also with
``reestimate=True`` in the same run.

Usage::

    python benchmarks/bench_layout.py [--image PATH] [--model M.npz] [--repeats 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from workbench.imageio import read_image
from workbench.layout import load_model, recover


def _image(path: str | None) -> tuple[np.ndarray, str]:
    root = Path(os.environ.get("SCENE_WORKBENCH_DATA",
                               Path(__file__).resolve().parents[1].parent / "shared" / "data"))
    if path is None:
        cands = sorted((root / "hedau" / "Images").glob("*.jpg"))
        path = str(cands[0]) if cands else None
    if path is None:
        from workbench.datasets import load

        return load("synth:rooms?n=1")[0].image, "synth:rooms (no Hedau data)"
    im = read_image(path)
    return cv2.resize(im, (640, 480), interpolation=cv2.INTER_AREA), path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--image", default=None)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--model", default=None, help="layout model .npz (default: shipped)")
    args = ap.parse_args()
    image, source = _image(args.image)
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    lsd = cv2.createLineSegmentDetector()
    model = load_model(args.model)
    has_re = model.surface2 is not None
    other = dataclasses.replace(model.options, reestimate=not model.options.reestimate)
    recover(image, model=model)  # warm up (numba compilation, imports)
    recover(image, model=model, options=other)
    t_lsd, t_all, t_one, stages = [], [], [], []
    for _ in range(args.repeats):
        t = time.perf_counter()
        lsd.detect(gray)
        t_lsd.append(time.perf_counter() - t)
        t = time.perf_counter()
        r = recover(image, model=model)
        t_all.append(time.perf_counter() - t)
        stages.append(r.timings)
        if has_re:
            t = time.perf_counter()
            recover(image, model=model, options=other)
            t_one.append(time.perf_counter() - t)
    lsd_s, all_s = float(np.median(t_lsd)), float(np.median(t_all))
    print(f"image: {source} at 640x480; found={r.found}; load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"one LSD pass       {1000 * lsd_s:8.1f} ms")
    on = has_re and model.options.reestimate
    print(f"whole recovery     {1000 * all_s:8.1f} ms   ratio {all_s / lsd_s:6.1f}x LSD "
          f"(target <= 10x; model options, re-estimation {'on' if on else 'off'})")
    if has_re:
        one_s = float(np.median(t_one))
        print(f"re-estimation {'off' if on else 'on '} {1000 * one_s:8.1f} ms   ratio "
              f"{one_s / lsd_s:6.1f}x LSD")
    keys = [k for k in stages[0] if k != "total"]
    total = np.median([s["total"] for s in stages])
    for k in keys:
        v = float(np.median([s.get(k, 0.0) for s in stages]))
        print(f"  {k:12s} {1000 * v:8.1f} ms  {100 * v / total:5.1f} %")
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory {peak_mb:.0f} MB (target < 1024 MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
