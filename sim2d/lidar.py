"""The LDS-01 LIDAR of the TurtleBot3: vectorised ray casting against the world's edges.

Each beam is the ray ``p + t u`` (``u`` the unit direction, ``t >= 0``); each obstacle
edge the segment ``a + s (b - a)``, ``0 <= s <= 1``. Solving the 2 x 2 system with
cross products gives ``t`` and ``s`` for all beam-edge pairs at once; the range of a
beam is the smallest valid ``t``. Beams are processed in chunks to bound memory
(``chunk`` beams x ``M`` edges), and edges farther than ``range_max`` from the sensor
are dropped before casting; with ``closed_polygons`` the back faces of the
obstacle outlines are dropped too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim2d.scan import LaserScan
from workbench.errors import WorkbenchError

__all__ = ["LidarOptions", "Lidar", "cast_rays"]


@dataclass(frozen=True)
class LidarOptions:
    """LDS-01 parameters (ROBOTIS e-Manual).

    Attributes
    ----------
    n_beams : int
        Beams per sweep (360, one per degree).
    range_min_m, range_max_m : float
        Valid range, metres (0.12 to 3.5).
    rate_hz : float
        Sweeps per second (5).
    noise_sigma_m : float
        Standard deviation of the Gaussian range noise, metres (0.01).
    angle_min_rad : float
        Angle of the first beam in the sensor frame (x forward, counter-clockwise).
    mount_xy_m : (float, float)
        Position of the sensor in the base frame, metres.
    chunk : int
        Beams cast at once (memory bound ``chunk * M`` floats per array).
    """

    n_beams: int = 360
    range_min_m: float = 0.12
    range_max_m: float = 3.5
    rate_hz: float = 5.0
    noise_sigma_m: float = 0.01
    angle_min_rad: float = 0.0
    mount_xy_m: tuple[float, float] = (0.0, 0.0)
    chunk: int = 512

    def __post_init__(self) -> None:
        if self.n_beams < 1:
            raise WorkbenchError(f"LidarOptions: n_beams must be >= 1, got {self.n_beams}")
        if not 0 <= self.range_min_m < self.range_max_m:
            raise WorkbenchError("LidarOptions: need 0 <= range_min_m < range_max_m, got "
                                 f"{self.range_min_m}, {self.range_max_m}")
        if self.noise_sigma_m < 0 or self.rate_hz <= 0 or self.chunk < 1:
            raise WorkbenchError("LidarOptions: noise_sigma_m must be >= 0, rate_hz > 0, "
                                 "chunk >= 1")


def cast_rays(origin: np.ndarray, angles: np.ndarray, edges: np.ndarray, *,
              max_range: float = np.inf, chunk: int = 512) -> np.ndarray:
    """Distance along each ray to the first edge it hits.

    Parameters
    ----------
    origin : (2,) float ndarray
        Ray origin ``(x, y)``, metres.
    angles : (N,) float ndarray
        Ray directions in the world frame, radians.
    edges : (M, 4) float ndarray
        Segments ``(x0, y0, x1, y1)``, metres.
    max_range : float
        Rays hitting nothing within this distance return ``inf``.
    chunk : int
        Rays per batch.

    Returns
    -------
    (N,) float ndarray
        Distances, metres; ``inf`` for no hit.

    Examples
    --------
    >>> e = np.array([[1.0, -1.0, 1.0, 1.0]])
    >>> cast_rays(np.zeros(2), np.array([0.0, np.pi / 4, np.pi]), e).round(4).tolist()
    [1.0, 1.4142, inf]
    """
    origin = np.asarray(origin, dtype=float)
    angles = np.asarray(angles, dtype=float)
    edges = np.asarray(edges, dtype=float).reshape(-1, 4)
    out = np.full(angles.shape, np.inf)
    if np.isfinite(max_range) and len(edges):
        # drop edges whose nearest point is beyond max_range
        a, b = edges[:, :2] - origin, edges[:, 2:] - origin
        d = b - a
        t = np.clip(-(a * d).sum(1) / np.maximum((d * d).sum(1), 1e-18), 0.0, 1.0)
        near = np.hypot(*(a + t[:, None] * d).T) <= max_range
        edges = edges[near]
    if not len(edges):
        return out
    a = edges[:, :2] - origin            # (M, 2) edge start relative to the origin
    e = edges[:, 2:] - edges[:, :2]      # (M, 2) edge direction
    a_x_e = a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]   # a x e, (M,)
    for i in range(0, len(angles), chunk):
        ang = angles[i:i + chunk]
        c, s_ = np.cos(ang)[:, None], np.sin(ang)[:, None]
        denom = c * e[:, 1] - s_ * e[:, 0]          # u x e, (n, M)
        a_x_u = a[:, 0] * s_ - a[:, 1] * c          # a x u, (n, M)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            inv = 1.0 / denom
            t = a_x_e * inv
            s = a_x_u * inv
        ok = (t >= 0) & (s >= 0) & (s <= 1) & (np.abs(denom) > 1e-12)
        out[i:i + chunk] = np.where(ok, t, np.inf).min(axis=1)
    if np.isfinite(max_range):
        out[out > max_range] = np.inf
    return out


class Lidar:
    """A simulated LDS-01 scanning the obstacle edges of a :class:`~sim2d.world.World`.

    Parameters
    ----------
    edges : (M, 4) float ndarray
        Obstacle edges, metres (``World.edges``).
    options : LidarOptions, optional
    rng : int or numpy.random.Generator or None
        Seed or generator of the range noise.
    closed_polygons : bool
        The edges are outlines of counter-clockwise polygons (as ``World.edges``) and
        the sensor is outside them: edges facing away are skipped (about half).

    Examples
    --------
    >>> from sim2d.world import World
    >>> from workbench.scene.plan import FloorPlan
    >>> lidar = Lidar(World(FloorPlan.box_room(4.0, 3.0)).edges,
    ...               options=LidarOptions(noise_sigma_m=0.0))
    >>> s = lidar.scan((2.0, 1.5, 0.0))
    >>> round(float(s.ranges[0]), 3), round(float(s.ranges[90]), 3)
    (1.95, 1.45)
    """

    def __init__(self, edges: np.ndarray, *, options: LidarOptions | None = None,
                 rng: int | np.random.Generator | None = None,
                 closed_polygons: bool = False) -> None:
        edges = np.asarray(edges, dtype=float)
        if edges.ndim != 2 or edges.shape[1] != 4:
            raise WorkbenchError(f"Lidar: edges must be (M, 4), got shape {edges.shape}")
        self.edges = edges
        self.closed_polygons = bool(closed_polygons)
        # outward normals of counter-clockwise polygon outlines (dy, -dx)
        self._normals = np.stack([edges[:, 3] - edges[:, 1], edges[:, 0] - edges[:, 2]], axis=1)
        self.options = options or LidarOptions()
        self.rng = np.random.default_rng(rng)
        o = self.options
        self.beam_angles = o.angle_min_rad + 2 * np.pi / o.n_beams * np.arange(o.n_beams)

    @property
    def period_s(self) -> float:
        return 1.0 / self.options.rate_hz

    def true_ranges(self, pose: tuple[float, float, float]) -> np.ndarray:
        """Noise-free ranges ``(n_beams,)`` from base pose ``(x, y, theta)``; ``inf`` = none."""
        o = self.options
        x, y, th = (float(v) for v in pose)
        c, s = np.cos(th), np.sin(th)
        origin = np.array([x + c * o.mount_xy_m[0] - s * o.mount_xy_m[1],
                           y + s * o.mount_xy_m[0] + c * o.mount_xy_m[1]])
        edges = self.edges
        if self.closed_polygons:  # back faces cannot be the first hit from outside
            front = ((origin - edges[:, :2]) * self._normals).sum(axis=1) > 0
            edges = edges[front]
        return cast_rays(origin, self.beam_angles + th, edges,
                         max_range=o.range_max_m, chunk=o.chunk)

    def scan(self, pose: tuple[float, float, float], *, stamp_s: float = 0.0) -> LaserScan:
        """One sweep from base pose ``(x, y, theta)`` (metres, radians) with range noise.

        Returns ranges beyond ``range_max_m`` as ``inf`` and below ``range_min_m`` as
        ``nan`` (the LDS-01 reports no distance there).
        """
        o = self.options
        r = self.true_ranges(pose)
        if o.noise_sigma_m > 0:
            r = r + self.rng.normal(0.0, o.noise_sigma_m, r.shape)
        r[r > o.range_max_m] = np.inf
        r[r < o.range_min_m] = np.nan
        return LaserScan(angle_min=o.angle_min_rad, angle_increment=2 * np.pi / o.n_beams,
                         range_min=o.range_min_m, range_max=o.range_max_m, ranges=r,
                         stamp_s=float(stamp_s))
