"""Time one SLAM step (scan-to-map match + grid update) on a 360-beam scan.

Prints updates per second of the step, of the whole ``Slam.update`` on a corridor
loop, and the ratio of the step to one ``scipy.spatial.cKDTree.query`` of the
same 360 points against the map's occupied cells (the inner loop of a KD-tree
ICP iteration), all measured in this run.

Run: ``python benchmarks/bench_slam.py``
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from sim2d.scan import LaserScan
from sim2d.slam import LikelihoodField, OccupancyGrid, Slam, match_scan


def raycast(pose, seg, n=360, rmax=3.5, sigma=0.01, rng=0):
    ang = -np.pi + 2 * np.pi / n * np.arange(n)
    th = pose[2] + ang
    d = np.stack([np.cos(th), np.sin(th)], 1)[:, None]
    a, e = seg[None, :, :2], (seg[:, 2:] - seg[:, :2])[None]
    ap = a - pose[None, None, :2]
    den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ap[..., 0] * e[..., 1] - ap[..., 1] * e[..., 0]) / den
        u = (ap[..., 0] * d[..., 1] - ap[..., 1] * d[..., 0]) / den
    t = np.where((np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1), t, np.inf)
    r = t.min(1) + np.random.default_rng(rng).normal(0, sigma, n)
    return LaserScan(float(ang[0]), 2 * np.pi / n, 0.12, rmax, np.where(r > rmax, np.inf, r))


def rect(x0, y0, x1, y1):
    return [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]


def main() -> None:
    world = np.array(rect(0, 0, 8, 6) + rect(1, 1, 7, 5) + rect(3, 0, 3.2, 0.25), float)
    pose = np.array([0.5, 0.5, 0.2])
    grid = OccupancyGrid()
    for k in range(5):
        grid.update(pose, raycast(pose, world, rng=k))
    scans = [raycast(pose + [0.02 * k, 0.0, 0.0], world, rng=10 + k) for k in range(50)]
    field = LikelihoodField.from_grid(grid)
    match_scan(field, scans[0].points(), pose)  # compile
    n = 200
    t0 = time.perf_counter()
    for k in range(n):
        s = scans[k % len(scans)]
        m = match_scan(field, s.points(), pose + [0.03, -0.02, 0.01])
        grid.update(m.pose, s)
    step = (time.perf_counter() - t0) / n
    tree = cKDTree(grid.cell_to_world(np.argwhere(grid.occupied())))
    pts = scans[0].points()
    t0 = time.perf_counter()
    for _ in range(n):
        tree.query(pts)
    kd = (time.perf_counter() - t0) / n
    # Whole Slam.update along a straight run (field rebuilds at keyframes included).
    slam = Slam()
    path = [np.array([0.5 + 0.04 * k, 0.5, 0.0]) for k in range(150)]
    ss = [raycast(p, world, rng=100 + k) for k, p in enumerate(path)]
    slam.update(path[0], ss[0])
    t0 = time.perf_counter()
    for p, s in zip(path[1:], ss[1:]):
        slam.update(p, s)
    full = (time.perf_counter() - t0) / (len(path) - 1)
    print(f"match+grid update: {step * 1e3:.3f} ms  ({1 / step:.0f} updates/s)")
    print(f"cKDTree query of the 360-beam scan: {kd * 1e3:.3f} ms")
    print(f"ratio match+update / one cKDTree query: {step / kd:.2f}")
    print(f"Slam.update (tracking, keyframes, no closures): {full * 1e3:.3f} ms "
          f"({1 / full:.0f} updates/s; LIDAR at 5 Hz -> {1 / full / 5:.0f}x real time)")


if __name__ == "__main__":
    main()
