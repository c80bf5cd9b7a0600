"""Occupancy grid mapping with log-odds and an inverse sensor model.

Cells are indexed ``(row, col)``: ``row`` grows with world ``y`` (north), ``col``
with world ``x`` (east); cell ``(0, 0)`` has its lower-left corner at ``origin_xy``.
This is the ROS ``map_server`` convention (its image is the same array flipped
upside down, see :mod:`sim2d.slam.map_io`).

References
----------
.. [1] H. Moravec, A. Elfes, "High resolution maps from wide angle sonar", ICRA 1985.
.. [2] S. Thrun, W. Burgard, D. Fox, *Probabilistic Robotics*, MIT Press 2005,
   ch. 9 (log-odds occupancy grid mapping, inverse sensor model).
.. [3] J. E. Bresenham, "Algorithm for computer control of a digital plotter",
   IBM Systems Journal 4(1), 1965.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sim2d.scan import LaserScan
from sim2d.slam._raycast import insert_beams
from sim2d.slam.normals import N_NORMAL_BINS, normal_bins, surface_normals
from workbench.errors import WorkbenchError

__all__ = ["SensorModel", "OccupancyGrid", "rasterize_segments", "logit"]


def logit(p: float) -> float:
    """Log-odds ``log(p / (1 - p))`` of a probability."""
    return float(np.log(p / (1.0 - p)))


@dataclass(frozen=True)
class SensorModel:
    """Inverse sensor model of a range finder, as probabilities of occupancy.

    Attributes
    ----------
    p_hit : float
        Occupancy probability of the cell a beam ends in (default 0.7).
    p_miss : float
        Occupancy probability of a cell a beam passes through (default 0.4).
    p_min, p_max : float
        Clamping bounds of the cell probability (0.12, 0.97), so the map can
        still change its mind about a cell.
    mark_free_without_return : bool
        Whether a beam without a return (``inf``) clears cells up to
        ``free_range_m`` (default True).
    free_range_m : float or None
        How far a beam without a return clears, metres; None means the scan's
        ``range_max``.
    """

    p_hit: float = 0.7
    p_miss: float = 0.4
    p_min: float = 0.12
    p_max: float = 0.97
    mark_free_without_return: bool = True
    free_range_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("p_hit", "p_miss", "p_min", "p_max"):
            v = getattr(self, name)
            if not 0.0 < v < 1.0:
                raise WorkbenchError(f"SensorModel: `{name}` must be in (0, 1), got {v}")
        if not self.p_miss < 0.5 < self.p_hit:
            raise WorkbenchError(
                f"SensorModel: need p_miss < 0.5 < p_hit, got {self.p_miss}, {self.p_hit}"
            )


class OccupancyGrid:
    """A 2D occupancy grid in log-odds.

    Parameters
    ----------
    resolution_m : float
        Cell side, metres (default 0.05, as gmapping's ``delta``).
    origin_xy : (float, float)
        World position of the lower-left corner of cell ``(0, 0)``, metres.
    shape : (int, int)
        ``(rows, cols)``.
    growable : bool
        If True, :meth:`update` extends the grid (in steps of ``grow_step_m``) to
        hold every beam; if False, beams are clipped to the fixed extent.
    sensor_model : SensorModel
        The inverse sensor model used by :meth:`update`.

    Attributes
    ----------
    log_odds : (rows, cols) float32 ndarray
        Log-odds of occupancy, 0 where unknown.
    version : int
        Incremented at every change (for caches such as likelihood fields).

    Examples
    --------
    >>> g = OccupancyGrid(resolution_m=0.5, origin_xy=(-1.0, -1.0), shape=(4, 4))
    >>> g.world_to_cell([0.2, -0.7]).tolist()
    [0, 2]
    >>> g.cell_to_world([0, 2]).tolist()
    [0.25, -0.75]
    >>> bool(g.contains([4, 0]))
    False
    """

    def __init__(
        self,
        *,
        resolution_m: float = 0.05,
        origin_xy: tuple[float, float] = (-5.0, -5.0),
        shape: tuple[int, int] = (200, 200),
        growable: bool = True,
        grow_step_m: float = 2.0,
        sensor_model: SensorModel | None = None,
    ) -> None:
        if not (np.isfinite(resolution_m) and resolution_m > 0):
            raise WorkbenchError(f"OccupancyGrid: `resolution_m` must be > 0, got {resolution_m}")
        if len(shape) != 2 or min(shape) < 1:
            raise WorkbenchError(f"OccupancyGrid: `shape` must be (rows, cols) >= 1, got {shape}")
        self.resolution_m = float(resolution_m)
        self.origin_xy = np.array(origin_xy, dtype=float).reshape(2)
        self.log_odds = np.zeros((int(shape[0]), int(shape[1])), dtype=np.float32)
        self._stamp = np.zeros(self.log_odds.shape, dtype=np.int64)
        self._hit_sum = np.zeros(self.log_odds.shape + (2,), dtype=np.float64)
        self._hit_n = np.zeros(self.log_odds.shape, dtype=np.float64)
        # the same per face direction (surface normal bin, sim2d.slam.normals)
        self._bin_sum = np.zeros(self.log_odds.shape + (N_NORMAL_BINS, 2), dtype=np.float64)
        self._bin_n = np.zeros(self.log_odds.shape + (N_NORMAL_BINS,), dtype=np.float64)
        self._scan_id = 0
        self.growable = bool(growable)
        self.grow_step_m = float(grow_step_m)
        self.sensor_model = sensor_model or SensorModel()
        self.version = 0

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return self.log_odds.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` in metres (matplotlib ``extent`` order)."""
        r, c = self.shape
        x0, y0 = self.origin_xy
        return (x0, x0 + c * self.resolution_m, y0, y0 + r * self.resolution_m)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Cells ``(row, col)`` (int, shape ``(..., 2)``) holding world points ``(..., 2)``.

        The result may lie outside the grid; check with :meth:`contains`.
        """
        xy = np.asarray(xy, dtype=float)
        col = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution_m)
        row = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution_m)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """World ``(x, y)`` of the centres of cells ``(..., 2)`` given as ``(row, col)``."""
        rc = np.asarray(rc, dtype=float)
        x = self.origin_xy[0] + (rc[..., 1] + 0.5) * self.resolution_m
        y = self.origin_xy[1] + (rc[..., 0] + 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def contains(self, rc: np.ndarray) -> np.ndarray:
        """Whether cells ``(..., 2)`` ``(row, col)`` lie inside the grid (bool array)."""
        rc = np.asarray(rc)
        r, c = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < r) & (rc[..., 1] >= 0) & (rc[..., 1] < c)

    # ------------------------------------------------------------------ values
    def probabilities(self) -> np.ndarray:
        """Occupancy probability per cell, ``(rows, cols)`` float, 0.5 where unknown."""
        return 1.0 / (1.0 + np.exp(-self.log_odds.astype(np.float64)))

    def occupied(self, threshold: float = 0.65) -> np.ndarray:
        """Cells with probability above ``threshold`` (map_server ``occupied_thresh``)."""
        return self.log_odds > logit(threshold)

    def free(self, threshold: float = 0.196) -> np.ndarray:
        """Cells with probability below ``threshold`` (map_server ``free_thresh``)."""
        return self.log_odds < logit(threshold)

    def unknown(self) -> np.ndarray:
        """Cells never observed (log-odds exactly 0)."""
        return self.log_odds == 0.0

    def hit_counts(self) -> np.ndarray:
        """Number of returns recorded in each cell, ``(rows, cols)`` float (a copy)."""
        return self._hit_n.copy()

    def hit_points(self) -> np.ndarray:
        """Mean world position of the returns that fell in each cell, ``(rows, cols, 2)``.

        Cells without a recorded return give their centre. Scan matching uses
        these to place walls below cell size.
        """
        rows, cols = self.shape
        rc = np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), axis=-1)
        centres = self.cell_to_world(rc)
        n = self._hit_n[..., None]
        return np.where(n > 0, self._hit_sum / np.maximum(n, 1.0), centres)

    def hit_points_by_normal(self) -> np.ndarray:
        """Mean world position of the returns in each cell per face direction,
        ``(rows, cols, N_NORMAL_BINS, 2)``, NaN where a cell has no return of that face.

        Returns are binned by their surface normal (:func:`sim2d.slam.normals.normal_bins`,
        oriented towards the sensor that saw them), so the two faces of a corner in one
        cell keep separate means, each on its face.
        """
        n = self._bin_n[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, self._bin_sum / n, np.nan)

    def add_hits(self, xy: np.ndarray, normals: np.ndarray | None = None) -> None:
        """Record world points ``(K, 2)`` as returns for :meth:`hit_points` (outside: ignored).

        With ``normals`` ``(K, 2)`` (unit surface normals towards the sensor, zero where
        unknown) the returns are also recorded per face direction
        (:meth:`hit_points_by_normal`).
        """
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        rc = self.world_to_cell(xy)
        inside = self.contains(rc)
        rc, xy = rc[inside], xy[inside]
        np.add.at(self._hit_sum, (rc[:, 0], rc[:, 1]), xy)
        np.add.at(self._hit_n, (rc[:, 0], rc[:, 1]), 1.0)
        if normals is None:
            return
        nrm = np.asarray(normals, dtype=float).reshape(-1, 2)[inside]
        has = np.any(nrm != 0.0, axis=1)
        rc, xy, b = rc[has], xy[has], normal_bins(nrm[has])
        np.add.at(self._bin_sum, (rc[:, 0], rc[:, 1], b), xy)
        np.add.at(self._bin_n, (rc[:, 0], rc[:, 1], b), 1.0)

    def copy(self) -> OccupancyGrid:
        """An independent copy."""
        g = OccupancyGrid(
            resolution_m=self.resolution_m,
            origin_xy=tuple(self.origin_xy),
            shape=self.shape,
            growable=self.growable,
            grow_step_m=self.grow_step_m,
            sensor_model=self.sensor_model,
        )
        g.log_odds[...] = self.log_odds
        g._hit_sum[...] = self._hit_sum
        g._hit_n[...] = self._hit_n
        g._bin_sum[...] = self._bin_sum
        g._bin_n[...] = self._bin_n
        g.version = self.version
        return g

    def empty_like(self) -> OccupancyGrid:
        """A grid of the same geometry and options with every cell unknown."""
        g = self.copy()
        g.log_odds[...] = 0.0
        g._hit_sum[...] = 0.0
        g._hit_n[...] = 0.0
        g._bin_sum[...] = 0.0
        g._bin_n[...] = 0.0
        g.version = 0
        return g

    @classmethod
    def from_occupancy(
        cls,
        occupied: np.ndarray,
        *,
        free: np.ndarray | None = None,
        resolution_m: float = 0.05,
        origin_xy: tuple[float, float] = (0.0, 0.0),
    ) -> OccupancyGrid:
        """A fixed grid from boolean masks ``(rows, cols)``; cells in neither are unknown."""
        occupied = np.asarray(occupied, dtype=bool)
        if occupied.ndim != 2:
            raise WorkbenchError(f"`occupied` must be a 2D mask, got shape {occupied.shape}")
        g = cls(resolution_m=resolution_m, origin_xy=origin_xy, shape=occupied.shape,
                growable=False)
        sm = g.sensor_model
        if free is not None:
            free = np.asarray(free, dtype=bool)
            if free.shape != occupied.shape:
                raise WorkbenchError(
                    f"`free` shape {free.shape} differs from `occupied` shape {occupied.shape}"
                )
            g.log_odds[free] = logit(sm.p_min)
        g.log_odds[occupied] = logit(sm.p_max)
        g.version = 1
        return g

    # ------------------------------------------------------------------ update
    def _grow_to(self, cells: np.ndarray) -> None:
        """Extend the arrays so every ``(row, col)`` in ``cells`` (K, 2) is inside."""
        rmin, cmin = cells.min(axis=0)
        rmax, cmax = cells.max(axis=0)
        rows, cols = self.shape
        step = max(1, int(round(self.grow_step_m / self.resolution_m)))
        pad_lo_r = step * int(np.ceil(-rmin / step)) if rmin < 0 else 0
        pad_lo_c = step * int(np.ceil(-cmin / step)) if cmin < 0 else 0
        pad_hi_r = step * int(np.ceil((rmax - rows + 1) / step)) if rmax >= rows else 0
        pad_hi_c = step * int(np.ceil((cmax - cols + 1) / step)) if cmax >= cols else 0
        if not (pad_lo_r or pad_lo_c or pad_hi_r or pad_hi_c):
            return
        pads = ((pad_lo_r, pad_hi_r), (pad_lo_c, pad_hi_c))
        self.log_odds = np.pad(self.log_odds, pads)
        self._stamp = np.pad(self._stamp, pads)
        self._hit_sum = np.pad(self._hit_sum, pads + ((0, 0),))
        self._hit_n = np.pad(self._hit_n, pads)
        self._bin_sum = np.pad(self._bin_sum, pads + ((0, 0), (0, 0)))
        self._bin_n = np.pad(self._bin_n, pads + ((0, 0),))
        self.origin_xy = self.origin_xy - self.resolution_m * np.array([pad_lo_c, pad_lo_r])

    def update(self, pose: np.ndarray, scan: LaserScan) -> None:
        """Integrate one scan taken at ``pose``.

        Parameters
        ----------
        pose : (3,) array_like
            Sensor pose ``(x, y, theta)`` in the map frame, metres and radians.
        scan : LaserScan
            The sweep. Returns inside ``[range_min, range_max]`` mark their end
            cell occupied and the cells before it free; beams without a return
            clear up to ``free_range_m`` when the sensor model says so.
        """
        pose = np.asarray(pose, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise WorkbenchError(f"OccupancyGrid.update: `pose` must be finite (3,), got {pose}")
        ranges = np.asarray(scan.ranges, dtype=float)
        angles = scan.angles
        hit = scan.valid()
        sm = self.sensor_model
        free_r = sm.free_range_m if sm.free_range_m is not None else scan.range_max
        no_return = np.isposinf(ranges) if sm.mark_free_without_return else np.zeros_like(hit)
        use = hit | no_return
        r = np.where(hit, ranges, free_r)[use]
        a = angles[use] + pose[2]
        end = np.stack([pose[0] + r * np.cos(a), pose[1] + r * np.sin(a)], axis=1)
        h = hit[use]
        normals = np.zeros_like(end)
        normals[h] = surface_normals(end[h], origin_xy=pose[:2])[0]
        self.insert_rays(pose[:2], end, h, normals=normals)

    def insert_rays(self, origin_xy: np.ndarray, end_xy: np.ndarray, hit: np.ndarray, *,
                    normals: np.ndarray | None = None) -> None:
        """Integrate rays from ``origin_xy`` (2,) to ``end_xy`` (K, 2), world metres.

        ``hit`` (K,) bool says which rays end on an obstacle (others only clear);
        ``normals`` (K, 2), optional, the surface normals of the returns
        (:meth:`add_hits`).
        """
        end_xy = np.asarray(end_xy, dtype=float).reshape(-1, 2)
        hit = np.asarray(hit, dtype=bool).reshape(-1)
        if len(end_xy) == 0:
            return
        start = self.world_to_cell(np.asarray(origin_xy, dtype=float))
        cells = self.world_to_cell(end_xy)
        if self.growable:
            self._grow_to(np.vstack([cells, start[None]]))
            start = self.world_to_cell(np.asarray(origin_xy, dtype=float))
            cells = self.world_to_cell(end_xy)
        self._scan_id += 1
        sm = self.sensor_model
        insert_beams(
            self.log_odds, self._stamp, self._scan_id, int(start[0]), int(start[1]),
            np.ascontiguousarray(cells[:, 0]), np.ascontiguousarray(cells[:, 1]), hit,
            logit(sm.p_miss), logit(sm.p_hit), logit(sm.p_min), logit(sm.p_max),
        )
        self.add_hits(end_xy[hit], None if normals is None
                      else np.asarray(normals, dtype=float).reshape(-1, 2)[hit])
        self.version += 1


def rasterize_segments(
    segments: np.ndarray,
    *,
    resolution_m: float = 0.05,
    bounds: tuple[float, float, float, float] | None = None,
    free_seed_xy: tuple[float, float] | None = None,
    margin_m: float = 0.5,
) -> OccupancyGrid:
    """A ground-truth grid: cells on wall segments occupied, reachable space free.

    Parameters
    ----------
    segments : (K, 4) array_like
        Walls ``(x0, y0, x1, y1)``, metres.
    resolution_m : float
        Cell side, metres.
    bounds : (x_min, x_max, y_min, y_max), optional
        Extent; default the segments' bounding box plus ``margin_m``.
    free_seed_xy : (x, y), optional
        A point in free space; the cells 4-connected to it (not crossing a wall)
        are marked free, everything else not occupied stays unknown. Without a
        seed only walls are marked.

    Returns
    -------
    OccupancyGrid
        A fixed grid (``growable=False``).

    Examples
    --------
    >>> box = [[0, 0, 1, 0], [1, 0, 1, 1], [1, 1, 0, 1], [0, 1, 0, 0]]
    >>> g = rasterize_segments(box, resolution_m=0.1, free_seed_xy=(0.5, 0.5))
    >>> int(g.free().sum()), int(g.occupied().sum()) > 0
    (81, True)
    """
    seg = np.asarray(segments, dtype=float)
    if seg.ndim != 2 or seg.shape[1] != 4 or not np.all(np.isfinite(seg)):
        raise WorkbenchError(f"`segments` must be a finite (K, 4) array, got shape {seg.shape}")
    if bounds is None:
        xs, ys = seg[:, [0, 2]], seg[:, [1, 3]]
        bounds = (xs.min() - margin_m, xs.max() + margin_m, ys.min() - margin_m,
                  ys.max() + margin_m)
    x0, x1, y0, y1 = bounds
    shape = (int(np.ceil((y1 - y0) / resolution_m)), int(np.ceil((x1 - x0) / resolution_m)))
    g = OccupancyGrid(resolution_m=resolution_m, origin_xy=(x0, y0), shape=shape,
                      growable=False)
    occ = np.zeros(shape, dtype=bool)
    for sx0, sy0, sx1, sy1 in seg:
        n = int(np.ceil(np.hypot(sx1 - sx0, sy1 - sy0) / (0.25 * resolution_m))) + 1
        t = np.linspace(0.0, 1.0, n)
        pts = np.stack([sx0 + t * (sx1 - sx0), sy0 + t * (sy1 - sy0)], axis=1)
        rc = g.world_to_cell(pts)
        rc = rc[g.contains(rc)]
        occ[rc[:, 0], rc[:, 1]] = True
        g.add_hits(pts)
    free = None
    if free_seed_xy is not None:
        seed = g.world_to_cell(np.asarray(free_seed_xy, dtype=float))
        if not g.contains(seed) or occ[seed[0], seed[1]]:
            raise WorkbenchError(
                f"`free_seed_xy` {free_seed_xy} must be inside the bounds and not on a wall"
            )
        labels, _ = ndimage.label(~occ)
        free = labels == labels[seed[0], seed[1]]
    sm = g.sensor_model
    if free is not None:
        g.log_odds[free] = logit(sm.p_min)
    g.log_odds[occ] = logit(sm.p_max)
    g.version = 1
    return g
