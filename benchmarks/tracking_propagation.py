"""Propagation quality and speed of the KLT point tracker per corner detector.

Boxes of the fully visible doors of the first frame of each synthetic corridor
walk are propagated through the walk with :func:`workbench.tracking.propagate_boxes`
and compared with the renderer's exact boxes (matched by instance id). Prints, per
detector: mean IoU over all (box, frame) pairs (a lost track counts 0), the share
of lost box-frames, and the time per frame relative to ``mineigen`` measured in the
same run.

Usage::

    python benchmarks/tracking_propagation.py [--sequences 3] [--frames 10]
        [--step-m 0.05] [--width 320]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from workbench.datasets import load
from workbench.tracking import DETECTORS, box_iou, propagate_boxes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=3)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--step-m", type=float, default=0.05)
    ap.add_argument("--width", type=int, default=320)
    args = ap.parse_args()
    w, h, f = args.width, args.width * 3 // 4, args.frames
    ds = load(f"synth:corridor?n={args.sequences * f}&seed=0&width={w}&height={h}"
              f"&step_m={args.step_m}&frames_per_sequence={f}")
    ious = {d: [] for d in DETECTORS}
    lost = dict.fromkeys(DETECTORS, 0)
    secs = dict.fromkeys(DETECTORS, 0.0)
    n_frames = 0
    for seq in range(args.sequences):
        idx = range(seq * f, (seq + 1) * f)
        frames = [ds.image(i) for i in idx]
        anns = [ds.annotation(i) for i in idx]
        first = [b for b in anns[0].boxes if not b.partial and b.w * b.h >= 200]
        n_frames += len(frames) - 1
        for d in DETECTORS:
            t0 = time.perf_counter()
            out = propagate_boxes(frames, first, detector=d)
            secs[d] += time.perf_counter() - t0
            for t, a in enumerate(anns[1:], 1):
                truth = {b.extra.get("instance_id"): b for b in a.boxes}
                for k, b in enumerate(first):
                    g = truth.get(b.extra.get("instance_id"))
                    if g is None:
                        continue
                    p = out[t][k]
                    if p.extra.get("lost"):
                        lost[d] += 1
                        ious[d].append(0.0)
                    else:
                        ious[d].append(box_iou(p, g))
    print(f"corridor walks: {args.sequences} x {f} frames, {w}x{h}, step {args.step_m} m")
    print(f"{'detector':10s} {'mean IoU':>8s} {'lost':>7s} {'ms/frame':>9s} {'vs mineigen':>11s}")
    for d in DETECTORS:
        n = max(len(ious[d]), 1)
        ms = 1000 * secs[d] / max(n_frames, 1)
        ratio = secs[d] / max(secs["mineigen"], 1e-9)
        print(f"{d:10s} {np.mean(ious[d]) if ious[d] else 0:8.3f} {lost[d] / n:7.1%} "
              f"{ms:9.2f} {ratio:10.2f}x")


if __name__ == "__main__":
    main()
