"""Rendering speed: 640x480 frames of the house plan, against one cv2.remap.

Prints frames/s on one core for three uses of the renderer, and the ratio of one
frame's time to one ``cv2.remap`` of a 640x480 RGB image measured in the same run.
Times are CPU seconds of this process (``time.process_time``, single-threaded), so
other jobs sharing the machine do not inflate them; wall-clock figures are printed
beside them.

* ``sim camera``   -- image + door/plate/sign boxes, no layout (``realism="fast"``,
  ``layout=False``): what the simulated TurtleBot3 camera needs;
* ``ground truth`` -- image + every ground truth incl. the empty-room layout (fast);
* ``full realism`` -- as above with exposure, blur, noise and JPEG (data sets).

Run: ``nice -n 10 python benchmarks/bench_render.py [--frames 60]``
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402


def _timed(fn, repeats: int) -> tuple[float, float]:
    """Mean CPU seconds and mean wall seconds of one call."""
    c, w = time.process_time(), time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.process_time() - c) / repeats, (time.perf_counter() - w) / repeats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    from workbench.scene.camera import Camera
    from workbench.scene.render import Renderer
    from workbench.scene.worlds import house

    plan = house()
    # a walk along the corridor (y = 5) and into the rooms' doorways
    poses = [(1.0 + 13.0 * k / max(args.frames - 1, 1), 5.0 + 0.4 * math.sin(k / 5),
              0.3 * math.sin(k / 7)) for k in range(args.frames)]
    cams = [Camera.turtlebot3(x, y, yaw) for x, y, yaw in poses]

    img = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float32)
    mx, my = xx * 0.98 + 3.0, yy * 0.98 + 2.0
    cv2.remap(img, mx, my, cv2.INTER_LINEAR)
    remap_s, remap_wall = _timed(lambda: cv2.remap(img, mx, my, cv2.INTER_LINEAR), 500)

    t = time.perf_counter()
    fast = Renderer(plan, rng=0, realism="fast")
    full = Renderer(plan, rng=0, realism="full")
    build_s = (time.perf_counter() - t) / 2
    fast.render(cams[0])
    full.render(cams[0])  # compile / warm up

    rows = []
    for name, fn in (
        ("sim camera", lambda c: fast.render(c, layout=False)),
        ("ground truth", lambda c: fast.render(c)),
        ("full realism", lambda c: full.render(c, rng=1)),
    ):
        cpu, wall = np.mean([_timed(lambda c=c, fn=fn: fn(c), 1) for c in cams], axis=0)
        rows.append((name, 1.0 / cpu, cpu / remap_s, 1.0 / wall))
    print(f"house plan: {len(fast._q['o'])} quads, {len(fast._lights)} lights; "
          f"Renderer build {build_s * 1e3:.0f} ms; {args.frames} frames 640x480, one core")
    print(f"cv2.remap 640x480 RGB: {remap_s * 1e3:.3f} ms CPU ({remap_wall * 1e3:.3f} ms wall)")
    print(f"{'mode':<14} {'frames/s':>9} {'x remap':>9} {'wall fps':>9}")
    for name, fps, ratio, wall_fps in rows:
        print(f"{name:<14} {fps:9.1f} {ratio:9.1f} {wall_fps:9.1f}")


if __name__ == "__main__":
    main()
