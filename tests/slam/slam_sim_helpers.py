"""Test helpers for SLAM: an analytic 360-beam LIDAR against wall segments, and drives."""

from __future__ import annotations

import numpy as np

from sim2d.scan import LaserScan
from sim2d.slam.se2 import compose, relative


def raycast(pose, segments, *, n_beams=360, range_min=0.12, range_max=3.5, sigma_m=0.0,
            rng=None) -> LaserScan:
    """Exact ray-segment intersection (numpy), ranges ``inf`` beyond ``range_max``."""
    pose = np.asarray(pose, dtype=float)
    seg = np.asarray(segments, dtype=float)
    angles = -np.pi + 2 * np.pi / n_beams * np.arange(n_beams)
    th = pose[2] + angles
    d = np.stack([np.cos(th), np.sin(th)], axis=1)[:, None, :]  # (B, 1, 2)
    a, e = seg[None, :, :2], (seg[:, 2:] - seg[:, :2])[None]
    ap = a - pose[None, None, :2]
    den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (ap[..., 0] * e[..., 1] - ap[..., 1] * e[..., 0]) / den
        u = (ap[..., 0] * d[..., 1] - ap[..., 1] * d[..., 0]) / den
    t = np.where((np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1), t, np.inf)
    r = t.min(axis=1)
    if sigma_m > 0:
        r = r + np.random.default_rng(rng).normal(0.0, sigma_m, r.shape)
    r = np.where(r > range_max, np.inf, r)
    return LaserScan(float(angles[0]), 2 * np.pi / n_beams, range_min, range_max, r)


def rectangle(x0, y0, x1, y1):
    return [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]


def loop_world():
    """A corridor loop: outer 8 x 6 m box, inner 6 x 4 m block, corridors 1 m wide,
    with a few pillars so the corridors are not featureless."""
    segs = rectangle(0, 0, 8, 6) + rectangle(1, 1, 7, 5)
    segs += rectangle(3.0, 0.0, 3.2, 0.25) + rectangle(7.75, 2.5, 8.0, 2.8)
    segs += rectangle(5.0, 5.75, 5.3, 6.0) + rectangle(0.0, 3.5, 0.2, 3.8)
    return np.array(segs, dtype=float)


def loop_path(step_m=0.04, laps=1.0):
    """Poses along the corridor centre line (0.5 m from the outer wall), counter-clockwise."""
    corners = np.array([[0.5, 0.5], [7.5, 0.5], [7.5, 5.5], [0.5, 5.5], [0.5, 0.5]])
    pts = []
    for a, b in zip(corners[:-1], corners[1:]):
        n = int(round(np.hypot(*(b - a)) / step_m))
        t = np.arange(n)[:, None] / n
        pts.append(a + t * (b - a))
    pts = np.vstack(pts)
    n_total = int(len(pts) * laps)
    pts = np.vstack([pts] * int(np.ceil(laps)))[:n_total]
    heading = np.arctan2(*np.diff(np.vstack([pts, pts[:1]]), axis=0)[:, ::-1].T)
    # Smooth the heading change at the corners over a few steps.
    return np.column_stack([pts, heading])


def noisy_odometry(gt, *, scale_error=0.02, yaw_drift_rad_per_m=0.02, sigma=0.002, rng=0):
    """Wheel odometry from a true trajectory: scale error, heading drift, white noise."""
    rng = np.random.default_rng(rng)
    odom = [gt[0].copy()]
    for k in range(1, len(gt)):
        d = relative(gt[k - 1], gt[k])
        dist = np.hypot(d[0], d[1])
        d = d * np.array([1 + scale_error, 1 + scale_error, 1.0])
        d[2] += yaw_drift_rad_per_m * dist + rng.normal(0, sigma)
        d[:2] += rng.normal(0, sigma, 2) * dist
        odom.append(compose(odom[-1], d))
    return np.array(odom)
