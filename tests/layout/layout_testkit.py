"""Helpers of the layout tests: exact synthetic box rooms and Manhattan segments."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from workbench.annotation import FACE_CODES


def data_root() -> Path:
    env = os.environ.get("SCENE_WORKBENCH_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "data"


def rotation(yaw_deg: float, pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """Camera-from-world rotation (camera frame x right, y down, z forward)."""
    y, p, r = np.deg2rad([yaw_deg, pitch_deg, roll_deg])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    rz = np.array([[np.cos(r), -np.sin(r), 0], [np.sin(r), np.cos(r), 0], [0, 0, 1]])
    return rz @ rx @ ry


def manhattan_segments(rot, focal, pp, *, n=12, rng=0, outliers=0, size=(480, 640)):
    """Segments of camera-frame 3D lines along the world axes ``rot[:, k]``, projected."""
    g = np.random.default_rng(rng)
    segs = []
    for k in range(3):
        for _ in range(n):
            x = g.uniform([-2, -1.5, 3], [2, 1.5, 6])
            pts = np.array([x, x + 0.8 * rot[:, k]])
            p = focal * pts[:, :2] / pts[:, 2:3] + np.asarray(pp)
            segs.append(p.ravel())
    h, w = size
    for _ in range(outliers):  # clutter: short segments at random angles
        m = g.uniform([0, 0], [w, h])
        a = g.uniform(0, np.pi)
        half = 0.5 * g.uniform(20, 80) * np.array([np.cos(a), np.sin(a)])
        segs.append(np.concatenate([m - half, m + half]))
    return np.array(segs)


def render_room(*, yaw=8.0, pitch=7.0, focal=280.0, size=(240, 320), room=(4.0, 2.6, 6.0),
                cam=(2.1, 1.4, 0.6)):
    """Ray-cast a textured empty box room.

    Returns ``(image, fields, rot)``: (H, W, 3) uint8 RGB, (H, W) uint8 face codes
    (floor, left, middle, right, ceiling; the wall behind the camera is 0) and
    the camera-from-world rotation. World: x right, y down, z forward; the room
    spans x in [0, W], y in [0, H] (ceiling y=0, floor y=H), z in [0, D]; the
    camera stands at ``cam``.
    """
    h, w = size
    rot = rotation(yaw, pitch)
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    rays_c = np.stack([(xx - w / 2) / focal, (yy - h / 2) / focal, np.ones_like(xx)], -1)
    rays = rays_c @ rot  # world directions (rot.T @ r for each ray)
    c = np.asarray(cam, float)
    bounds = [(0, 0.0, "left"), (0, room[0], "right"), (1, 0.0, "ceiling"),
              (1, room[1], "floor"), (2, 0.0, "back"), (2, room[2], "middle")]
    best_t = np.full((h, w), np.inf)
    face = np.zeros((h, w), np.uint8)
    hit = np.zeros((h, w, 3))
    for axis, val, name in bounds:
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (val - c[axis]) / rays[..., axis]
        ok = (t > 0) & (t < best_t)
        best_t = np.where(ok, t, best_t)
        face = np.where(ok, FACE_CODES.get(name, 0), face)
    hit = c + best_t[..., None] * rays
    colours = {1: (170, 130, 90), 2: (200, 200, 185), 3: (185, 195, 210), 4: (205, 190, 180),
               5: (235, 235, 235), 0: (120, 120, 120)}
    img = np.zeros((h, w, 3))
    for code, col in colours.items():
        img[face == code] = col
    # grid lines every 0.5 m on each face (in-plane coordinates)
    frac = np.abs(((hit / 0.5) + 0.5) % 1.0 - 0.5)
    for code, axes in ((1, (0, 2)), (5, (0, 2)), (3, (0, 1)), (2, (1, 2)), (4, (1, 2))):
        m = face == code
        line = (frac[..., axes[0]] < 0.03) | (frac[..., axes[1]] < 0.03)
        img[m & line] *= 0.6
    return img.clip(0, 255).astype(np.uint8), face, rot
