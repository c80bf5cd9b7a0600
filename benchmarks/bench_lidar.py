"""LIDAR speed: one vectorised 360-beam scan vs 360 pymunk ``segment_query_first`` calls.

Both run on the same world (``house``) from the same poses in the same process; the
script prints the time per scan of each, their ratio, and the largest range
difference (the target: at least 5x faster, ranges equal within 1 mm).

    python benchmarks/bench_lidar.py [--world house] [--scans 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pymunk

from sim2d.lidar import Lidar, LidarOptions
from sim2d.world import World
from workbench.scene.worlds import SPAWNS, world


def pymunk_scan(space: pymunk.Space, pose, angles: np.ndarray, max_range: float) -> np.ndarray:
    out = np.full(len(angles), np.inf)
    flt = pymunk.ShapeFilter()
    x, y = pose[0], pose[1]
    for k, a in enumerate(angles + pose[2]):
        hit = space.segment_query_first((x, y), (x + max_range * np.cos(a),
                                                 y + max_range * np.sin(a)), 0.0, flt)
        if hit is not None:
            out[k] = hit.alpha * max_range
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="house")
    ap.add_argument("--scans", type=int, default=200)
    args = ap.parse_args()
    w = World(world(args.world))
    lidar = Lidar(w.edges, options=LidarOptions(noise_sigma_m=0.0), closed_polygons=True)
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = w.plan.bounds()
    poses = []
    while len(poses) < args.scans:
        p = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-np.pi, np.pi))
        if w.inside_plan(p[:2]) and w.is_free(p[:2], 0.105):
            poses.append(p)
    poses[0] = SPAWNS.get(args.world, poses[0])
    t = time.perf_counter()
    ours = [lidar.true_ranges(p) for p in poses]
    t_ours = (time.perf_counter() - t) / len(poses)
    t = time.perf_counter()
    ref = [pymunk_scan(w.space, p, lidar.beam_angles, 3.5) for p in poses]
    t_ref = (time.perf_counter() - t) / len(poses)
    a, b = np.concatenate(ours), np.concatenate(ref)
    same_hits = bool(np.array_equal(np.isfinite(a), np.isfinite(b)))
    m = np.isfinite(a) & np.isfinite(b)
    print(f"world {args.world}: {len(w.edges)} edges, {len(poses)} scans of 360 beams")
    print(f"numpy ray casting     : {1e3 * t_ours:8.3f} ms/scan")
    print(f"pymunk segment queries: {1e3 * t_ref:8.3f} ms/scan")
    print(f"speed-up              : {t_ref / t_ours:8.1f}x (target >= 5x)")
    print(f"max |range difference|: {1e3 * np.max(np.abs(a[m] - b[m])):8.4f} mm "
          f"(target < 1 mm); same beams hit: {same_hits}")


if __name__ == "__main__":
    main()
