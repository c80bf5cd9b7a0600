"""Scan-to-map matching: multi-resolution correlative search, then Gauss-Newton.

The map is turned into a *likelihood field* (Thrun et al. 2005, 6.4): the
distance from every cell to the nearest occupied cell. A scan is first placed by
an exhaustive correlative search over a window of poses (Olson 2009) made fast by
branch and bound on a max-pooled coarse field (the bound is exact: a coarse
cell holds the best fine value under it), then refined below cell size by
point-to-line ICP (Chen & Medioni 1992) against the mean return
positions the grid keeps per cell, with correspondences read in O(1) from the
distance transform. The result carries the pose, a covariance from the
Gauss-Newton normal matrix of the point-to-map distances (as Hector SLAM,
Kohlbrecher et al. 2011, uses the interpolated map's gradient) and two scores for
acceptance tests.

References
----------
.. [1] E. Olson, "Real-time correlative scan matching", ICRA 2009.
.. [2] S. Kohlbrecher et al., "A flexible and scalable SLAM system with full 3D
   motion estimation", SSRR 2011.
.. [4] Y. Chen, G. Medioni, "Object modelling by registration of multiple range
   images", Image and Vision Computing 10(3), 1992.
.. [3] W. Hess et al., "Real-time loop closure in 2D LIDAR SLAM", ICRA 2016.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from sim2d.slam._match_kernels import (
    bilinear_with_gradient,
    field_from_transform,
    icp_refine,
    nearest_by_normal,
    score_shifts,
)
from sim2d.slam.grid import OccupancyGrid, logit
from sim2d.slam.normals import N_NORMAL_BINS, surface_normals
from sim2d.slam.se2 import wrap_angle
from workbench.errors import WorkbenchError

__all__ = ["LikelihoodField", "MatchOptions", "MatchResult", "match_scan", "scan_constraint"]


_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


@dataclass
class LikelihoodField:
    """Distance and likelihood fields of an occupancy grid.

    Attributes
    ----------
    distance_m : (rows, cols) float ndarray
        Distance from each cell centre to the nearest occupied cell centre,
        metres, clipped at ``max_distance_m``.
    likelihood : (rows, cols) float32 ndarray
        ``exp(-d^2 / (2 sigma^2))``, in [0, 1].
    nearest_xy : (rows, cols, 2) float ndarray
        World position (mean return, :meth:`OccupancyGrid.hit_points`) of the
        occupied cell nearest to each cell, metres.
    known : (rows, cols) bool ndarray
        Observed cells, grown by two cells. Scan points predicted to fall outside
        are left out of the match: a wall not mapped yet must not pull the scan
        back onto the part that is (the "drag" at the edge of the map).
    resolution_m : float
    origin_xy : (2,) ndarray
        As the grid's.
    sigma_m : float
    max_distance_m : float
    nearest_by_normal : (rows, cols, N_NORMAL_BINS, 2) float ndarray or None
        Per face direction, the mean return of that face at (or beside) the
        nearest occupied cell (:meth:`OccupancyGrid.hit_points_by_normal`), NaN where
        there is none or the cell is farther than ``max_distance_m`` from every
        occupied cell; what the sub-cell refinement pairs each scan point with, by
        the direction of its own surface normal (:mod:`sim2d.slam.normals`).
    """

    distance_m: np.ndarray
    likelihood: np.ndarray
    nearest_xy: np.ndarray
    known: np.ndarray
    resolution_m: float
    origin_xy: np.ndarray
    sigma_m: float
    max_distance_m: float
    nearest_by_normal: np.ndarray | None = None

    @classmethod
    def from_grid(
        cls,
        grid: OccupancyGrid,
        *,
        sigma_m: float = 0.05,
        max_distance_m: float = 0.5,
        occupied_threshold: float = 0.65,
        center_xy: np.ndarray | None = None,
        half_width_m: float | None = None,
    ) -> LikelihoodField:
        """Build the fields from the grid's occupied cells (probability above threshold).

        With ``center_xy`` and ``half_width_m`` only that square window of the grid
        is used (cheaper on a large map; points outside score 0).
        """
        origin = grid.origin_xy.copy()
        log_odds, hit_n, hit_sum = grid.log_odds, grid._hit_n, grid._hit_sum
        bin_n, bin_sum = grid._bin_n, grid._bin_sum
        if center_xy is not None and half_width_m is not None:
            # Window first, threshold after: only the window's cells are touched.
            lo = grid.world_to_cell(np.asarray(center_xy, dtype=float) - half_width_m)
            hi = grid.world_to_cell(np.asarray(center_xy, dtype=float) + half_width_m) + 1
            r0, c0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
            r1, c1 = min(int(hi[0]), log_odds.shape[0]), min(int(hi[1]), log_odds.shape[1])
            if r1 > r0 and c1 > c0:
                log_odds = log_odds[r0:r1, c0:c1]
                hit_n, hit_sum = hit_n[r0:r1, c0:c1], hit_sum[r0:r1, c0:c1]
                bin_n, bin_sum = bin_n[r0:r1, c0:c1], bin_sum[r0:r1, c0:c1]
                origin = origin + grid.resolution_m * np.array([c0, r0])
        occ = log_odds > logit(occupied_threshold)
        known = log_odds != 0
        if occ.any():
            dc, (ir, ic) = ndimage.distance_transform_edt(~occ, return_indices=True)
            # One compiled pass: metres, cap, Gaussian, nearest-hit gather.
            d, lik, nearest = field_from_transform(
                dc, ir, ic, hit_n, hit_sum, float(grid.resolution_m), float(origin[0]),
                float(origin[1]), float(sigma_m), float(max_distance_m))
            by_normal = nearest_by_normal(dc, float(max_distance_m / grid.resolution_m), ir, ic,
                                          occ, bin_n, bin_sum, float(grid.resolution_m),
                                          float(origin[0]), float(origin[1]))
        else:
            d = np.full(occ.shape, max_distance_m)
            nearest = np.full(occ.shape + (2,), np.inf)
            by_normal = np.full(occ.shape + (N_NORMAL_BINS, 2), np.nan)
            lik = np.exp(-0.5 * (d / sigma_m) ** 2).astype(np.float32)
        # Binary dilation by the 4-connected cross, twice (as ndimage.binary_dilation
        # with its default structure; OpenCV's is ~10x faster).
        known = cv2.dilate(known.view(np.uint8), _CROSS, iterations=2).view(bool)
        return cls(d, lik, nearest, known, grid.resolution_m, origin, sigma_m, max_distance_m,
                   by_normal)

    def to_cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float cell coordinates ``(row_f, col_f)`` of world points ``(..., 2)``."""
        fc = (xy[..., 0] - self.origin_xy[0]) / self.resolution_m
        fr = (xy[..., 1] - self.origin_xy[1]) / self.resolution_m
        return fr, fc

    def coarse(self, factor: int) -> np.ndarray:
        """Max-pooled likelihood: cell ``(r, c)`` = max over ``[r, r+f) x [c, c+f)``."""
        if factor <= 1:
            return self.likelihood
        cache = self.__dict__.setdefault("_coarse", {})
        if factor not in cache:
            cache[factor] = self._coarse_uncached(factor)
        return cache[factor]

    def _coarse_uncached(self, factor: int) -> np.ndarray:
        pad = np.pad(self.likelihood, ((0, factor - 1), (0, factor - 1)))
        # maximum_filter centres its window; origin shifts it to start at (r, c).
        m = ndimage.maximum_filter(pad, size=factor, origin=-(factor // 2), mode="constant")
        return np.ascontiguousarray(m[: self.likelihood.shape[0], : self.likelihood.shape[1]])


@dataclass(frozen=True)
class MatchOptions:
    """Search window and refinement settings of :func:`match_scan`.

    Attributes
    ----------
    linear_window_m : float
        Half-width of the translation search window, metres (default 0.15).
    angular_window_rad : float
        Half-width of the rotation search window, radians (default 0.12).
    angular_step_rad : float or None
        Rotation step; None picks ``resolution / max range`` (about one cell of
        motion at the farthest point), as Olson (2009) suggests.
    coarse_factor : int
        Cells per coarse cell for branch and bound (default 4; 1 disables).
    refine_iterations : int
        Sub-cell refinement iterations after the search (default 10; 0 disables).
    huber_m : float
        Huber threshold on point-to-map distances, metres.
    outlier_distance_m : float
        Points farther than this from the map after the search are ignored by
        Gauss-Newton, metres.
    inlier_distance_m : float
        Distance under which a point counts as an inlier for ``inlier_fraction``.
    min_points : int
        Fewer valid points than this make the match fail (``ok=False``).
    known_only : bool
        Match only points whose guessed position falls in observed space
        (default True; see :attr:`LikelihoodField.known`).
    """

    linear_window_m: float = 0.15
    angular_window_rad: float = 0.12
    angular_step_rad: float | None = None
    coarse_factor: int = 4
    refine_iterations: int = 10
    huber_m: float = 0.03
    outlier_distance_m: float = 0.25
    inlier_distance_m: float = 0.1
    min_points: int = 20
    known_only: bool = True

    def __post_init__(self) -> None:
        if self.linear_window_m < 0 or self.angular_window_rad < 0:
            raise WorkbenchError("MatchOptions: search windows must be >= 0")
        if self.coarse_factor < 1:
            raise WorkbenchError(f"MatchOptions: `coarse_factor` must be >= 1, "
                                 f"got {self.coarse_factor}")


@dataclass
class MatchResult:
    """Outcome of :func:`match_scan`.

    Attributes
    ----------
    pose : (3,) ndarray
        Best sensor pose ``(x, y, theta)`` in the map frame.
    covariance : (3, 3) ndarray
        Covariance of ``pose`` from the Gauss-Newton normal matrix (m^2, rad^2).
    score : float
        Mean likelihood of the points at ``pose`` (1 = every point on a wall).
    search_score : float
        Best mean likelihood found by the correlative search.
    inlier_fraction : float
        Fraction of points within ``inlier_distance_m`` of the map.
    n_points : int
        Points used.
    ok : bool
        False if there were too few points or the map was empty.
    constraint : float
        Smallest eigenvalue of ``sum n n^T / N`` over the scan's surface normals
        ``n``, in [0, 0.5]: about the fraction of points that fix the least
        constrained direction (near 0 in a featureless corridor, 0.5 in a
        corner). A degeneracy test (Zhang et al., ICRA 2016).
    """

    pose: np.ndarray
    covariance: np.ndarray
    score: float
    search_score: float
    inlier_fraction: float
    n_points: int
    ok: bool
    constraint: float = 0.0


def _cells_under_rotations(field, pts, guess, thetas):
    c, s = np.cos(guess[2] + thetas)[:, None], np.sin(guess[2] + thetas)[:, None]
    x = guess[0] + c * pts[:, 0] - s * pts[:, 1]
    y = guess[1] + s * pts[:, 0] + c * pts[:, 1]
    fc = (x - field.origin_xy[0]) / field.resolution_m
    fr = (y - field.origin_xy[1]) / field.resolution_m
    return np.floor(fr).astype(np.int64), np.floor(fc).astype(np.int64)


def _search(field: LikelihoodField, pts, guess, opt: MatchOptions, max_range: float):
    res = field.resolution_m
    step = opt.angular_step_rad or max(res / max(max_range, res), 1e-3)
    n_t = int(np.ceil(opt.angular_window_rad / step))
    thetas = step * np.arange(-n_t, n_t + 1)
    rows, cols = _cells_under_rotations(field, pts, guess, thetas)
    w = int(np.ceil(opt.linear_window_m / res))
    k = opt.coarse_factor
    fine = field.likelihood
    # Ties (flat directions: a corridor) go to the smallest motion, not to the
    # first index (np.argmax), which would drag the pose to the window's corner.
    tie = 1e-6 / max(w, 1) ** 2
    ang_pen = tie * (np.arange(-n_t, n_t + 1) * max(w, 1) / max(n_t, 1)) ** 2
    if k <= 1 or w < k:
        sc = score_shifts(fine, rows, cols, -w, -w, 2 * w + 1, 2 * w + 1, 1)
        off = np.arange(-w, w + 1) ** 2
        sc = sc - tie * (off[None, :, None] + off[None, None, :]) - ang_pen[:, None, None]
        t, a, b = np.unravel_index(int(np.argmax(sc)), sc.shape)
        return float(sc[t, a, b]), thetas[t], (-w + a) * res, (-w + b) * res
    coarse = field.coarse(k)
    n_blocks = int(np.ceil((2 * w + 1) / k))
    bound = score_shifts(coarse, rows, cols, -w, -w, n_blocks, n_blocks, k)
    order = np.argsort(bound, axis=None)[::-1]
    best = (-1.0, 0.0, 0, 0)
    for flat in order:
        t, a, b = np.unravel_index(int(flat), bound.shape)
        if bound[t, a, b] <= best[0]:
            break
        di0, dj0 = -w + k * a, -w + k * b
        ni, nj = min(k, w - di0 + 1), min(k, w - dj0 + 1)
        sc = score_shifts(fine, rows[t : t + 1], cols[t : t + 1], di0, dj0, ni, nj, 1)
        sc = sc - tie * ((di0 + np.arange(ni))[None, :, None] ** 2
                         + (dj0 + np.arange(nj))[None, None, :] ** 2) - ang_pen[t]
        _, aa, bb = np.unravel_index(int(np.argmax(sc)), sc.shape)
        if sc[0, aa, bb] > best[0]:
            best = (float(sc[0, aa, bb]), thetas[t], (di0 + aa) * res, (dj0 + bb) * res)
    return best


def _refine(field: LikelihoodField, pts, pose, opt: MatchOptions):
    """Sub-cell refinement, then the covariance.

    Iterates point-to-line Gauss-Newton (Huber weights; Chen & Medioni 1992)
    against the mean returns of the nearest occupied cells, found in O(1) per
    point through the distance transform's indices, with the scan's own normals. The
    covariance comes from the Gauss-Newton normal matrix of the point-to-map
    distances, which (unlike point-to-point residuals) knows that a straight wall
    does not constrain motion along itself.
    """
    res = field.resolution_m
    normals, has_n = surface_normals(pts)
    if opt.refine_iterations > 0:
        bn = field.nearest_by_normal
        if bn is None:
            bn = np.zeros((0, 0, N_NORMAL_BINS, 2))
        pose = icp_refine(field.nearest_xy, bn, float(field.origin_xy[0]),
                          float(field.origin_xy[1]),
                          res, np.ascontiguousarray(pts), np.ascontiguousarray(normals),
                          pose.astype(float), opt.refine_iterations, opt.huber_m,
                          opt.outlier_distance_m)
    # Point-to-line normal matrix at the final pose, with the scan's own surface
    # normals: a straight wall constrains only motion across it, so a corridor
    # gives a (near) singular direction and a large variance along it.
    c, s = np.cos(pose[2]), np.sin(pose[2])
    x = pose[0] + c * pts[:, 0] - s * pts[:, 1]
    y = pose[1] + s * pts[:, 0] + c * pts[:, 1]
    fr, fc = field.to_cells(np.stack([x, y], axis=1))
    r, _, _ = bilinear_with_gradient(field.distance_m, fr, fc, field.max_distance_m)
    n_s = normals
    nx = c * n_s[:, 0] - s * n_s[:, 1]
    ny = s * n_s[:, 0] + c * n_s[:, 1]
    w = ((r < opt.outlier_distance_m) & has_n).astype(float)
    dth = nx * (-s * pts[:, 0] - c * pts[:, 1]) + ny * (c * pts[:, 0] - s * pts[:, 1])
    J = np.stack([nx, ny, dth], axis=1)
    H = (J * w[:, None]).T @ J
    n_in = max(int(w.sum()), 1)
    sigma2 = max(float(np.sum(w * r**2)) / max(n_in - 3, 1), (0.25 * res) ** 2)
    try:
        cov = sigma2 * np.linalg.inv(H + 1e-6 * np.eye(3))
    except np.linalg.LinAlgError:  # pragma: no cover - degenerate geometry
        cov = np.eye(3)
    constraint = float(np.linalg.eigvalsh(normals.T @ normals / len(pts)).min())
    return pose, cov, r, constraint


def scan_constraint(pts: np.ndarray) -> float:
    """How well a scan constrains a pose: the smallest eigenvalue of ``sum n n^T / N``
    over the scan's local surface normals (the constraint figure of :class:`MatchResult`).

    A straight corridor gives about 0 (no constraint along it) and a corner about
    0.5; active loop closing picks the key frame whose scan constrains best.

    Examples
    --------
    >>> t = np.linspace(0, 2, 41)
    >>> corridor = np.r_[np.c_[t, np.full_like(t, 1.0)], np.c_[t, np.full_like(t, -1.0)]]
    >>> corner = np.r_[np.c_[t, np.zeros_like(t)], np.c_[np.zeros_like(t), t]]
    >>> scan_constraint(corridor) < 0.05 < 0.3 < scan_constraint(corner)
    True
    """
    if len(pts) < 3:
        return 0.0
    n, _ = surface_normals(pts)
    return float(np.linalg.eigvalsh(n.T @ n / len(pts)).min())


def match_scan(
    field: LikelihoodField | OccupancyGrid,
    points: np.ndarray,
    initial_pose: np.ndarray,
    *,
    options: MatchOptions | None = None,
) -> MatchResult:
    """Find the pose that lays scan points on the map.

    Parameters
    ----------
    field : LikelihoodField or OccupancyGrid
        The map (a grid is converted with default field settings).
    points : (N, 2) array_like
        Scan returns ``(x, y)`` in the sensor frame, metres
        (:meth:`sim2d.scan.LaserScan.points`).
    initial_pose : (3,) array_like
        Guess ``(x, y, theta)`` of the sensor in the map frame, e.g. from odometry.
    options : MatchOptions, optional

    Returns
    -------
    MatchResult

    Examples
    --------
    >>> from sim2d.slam.grid import rasterize_segments
    >>> g = rasterize_segments([[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3], [0, 3, 0, 0]])
    >>> t = np.linspace(0.1, 0.9, 40)[:, None]
    >>> walls = np.vstack([t * [4, 0], [4, 0] + t * [0, 3], [0, 3] + t * [4, 0],
    ...                    t * [0, 3]])  # points on the room's walls, world frame
    >>> m = match_scan(g, walls - [2.0, 1.5], [2.06, 1.45, 0.02])  # true pose (2, 1.5, 0)
    >>> (np.abs(m.pose - [2.0, 1.5, 0.0]) < [0.02, 0.02, 0.01]).tolist(), m.ok
    ([True, True, True], True)
    """
    opt = options or MatchOptions()
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise WorkbenchError(f"match_scan: `points` must be (N, 2), got shape {pts.shape}")
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    guess = np.asarray(initial_pose, dtype=float)
    if guess.shape != (3,) or not np.all(np.isfinite(guess)):
        raise WorkbenchError(f"match_scan: `initial_pose` must be finite (3,), got {guess}")
    if isinstance(field, OccupancyGrid):
        field = LikelihoodField.from_grid(field)
    if opt.known_only:
        c, s = np.cos(guess[2]), np.sin(guess[2])
        fr, fc = field.to_cells(np.stack([guess[0] + c * pts[:, 0] - s * pts[:, 1],
                                          guess[1] + s * pts[:, 0] + c * pts[:, 1]], axis=1))
        ir, ic = np.floor(fr).astype(np.int64), np.floor(fc).astype(np.int64)
        rows, cols = field.known.shape
        inside = (ir >= 0) & (ir < rows) & (ic >= 0) & (ic < cols)
        keep = np.zeros(len(pts), dtype=bool)
        keep[inside] = field.known[ir[inside], ic[inside]]
        pts = pts[keep]
    fail = MatchResult(guess.copy(), np.eye(3), 0.0, 0.0, 0.0, len(pts), False)
    if len(pts) < max(opt.min_points, 3) or float(field.likelihood.max(initial=0.0)) <= 0.0:
        return fail
    max_range = float(np.max(np.hypot(pts[:, 0], pts[:, 1])))
    search_score, dth, dy, dx = _search(field, pts, guess, opt, max_range)
    pose = np.array([guess[0] + dx, guess[1] + dy, float(wrap_angle(guess[2] + dth))])
    if opt.refine_iterations > 0:
        refined, cov, r, constraint = _refine(field, pts, pose, opt)
        # Refinement must stay inside the cell it started in; else keep the search pose.
        if np.hypot(*(refined[:2] - pose[:2])) <= 1.5 * field.resolution_m:
            pose = refined
        else:  # pragma: no cover - rare
            pose, cov, r, constraint = _refine(field, pts, pose, MatchOptions(refine_iterations=0))
    else:
        pose, cov, r, constraint = _refine(field, pts, pose, opt)
    c, s = np.cos(pose[2]), np.sin(pose[2])
    x = pose[0] + c * pts[:, 0] - s * pts[:, 1]
    y = pose[1] + s * pts[:, 0] + c * pts[:, 1]
    fr, fc = field.to_cells(np.stack([x, y], axis=1))
    lik, _, _ = bilinear_with_gradient(field.likelihood.astype(np.float64), fr, fc, 0.0)
    return MatchResult(
        pose=pose,
        covariance=cov,
        score=float(lik.mean()),
        search_score=float(search_score),
        inlier_fraction=float(np.mean(r < opt.inlier_distance_m)),
        n_points=len(pts),
        ok=True,
        constraint=constraint,
    )
