"""A 2D costmap with obstacle inflation, as ROS ``costmap_2d``'s inflation layer.

Costs are uint8: 254 lethal (an obstacle cell), 253 inscribed (the robot's
centre here means a collision), 252 * exp(-cost_scaling_factor * (d - r_inscribed))
out to ``inflation_radius_m``, 0 beyond, and 255 for unknown space (ROS
``NO_INFORMATION``) unless another unknown cost is chosen. ``d`` is the distance
between cell centres, metres. Defaults are the TurtleBot3 Burger's
(``costmap_common_params_burger.yaml``: inflation_radius 1.0, cost_scaling_factor
3.0, footprint radius 0.105).

References
----------
.. [1] D. V. Lu, D. Hershberger, W. D. Smart, "Layered costmaps for context-sensitive
   navigation", IROS 2014; ROS wiki "costmap_2d/hydro/inflation".
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from sim2d.slam.grid import OccupancyGrid
from workbench.errors import WorkbenchError

__all__ = ["Costmap", "inflation_cost", "LETHAL", "INSCRIBED", "NO_INFORMATION", "FREE"]

LETHAL = 254
INSCRIBED = 253
NO_INFORMATION = 255
FREE = 0


def inflation_cost(
    distance_m: np.ndarray,
    *,
    inscribed_radius_m: float = 0.105,
    inflation_radius_m: float = 1.0,
    cost_scaling_factor: float = 3.0,
) -> np.ndarray:
    """ROS inflation cost of cells at ``distance_m`` from the nearest obstacle (uint8).

    Examples
    --------
    >>> inflation_cost(np.array([0.0, 0.1, 0.105, 0.5, 1.0, 1.2])).tolist()
    [254, 253, 253, 77, 17, 0]
    """
    d = np.asarray(distance_m, dtype=float)
    cost = np.zeros(d.shape, dtype=np.uint8)
    band = (d > inscribed_radius_m) & (d <= inflation_radius_m)
    cost[band] = (252.0 * np.exp(-cost_scaling_factor * (d[band] - inscribed_radius_m))).astype(
        np.uint8)
    cost[d <= inscribed_radius_m] = INSCRIBED
    cost[d == 0] = LETHAL
    return cost


@dataclass
class Costmap:
    """Cell costs on the grid of an occupancy map.

    Attributes
    ----------
    costs : (rows, cols) uint8 ndarray
    resolution_m : float
    origin_xy : (2,) ndarray
        Lower-left corner of cell ``(0, 0)``, metres (as :class:`OccupancyGrid`).
    lethal : (rows, cols) bool ndarray
        Obstacle cells (map and added obstacles).
    unknown : (rows, cols) bool ndarray
    inflation_radius_m, cost_scaling_factor, robot_radius_m : float
    unknown_cost : int
    """

    costs: np.ndarray
    resolution_m: float
    origin_xy: np.ndarray
    lethal: np.ndarray
    unknown: np.ndarray
    inflation_radius_m: float = 1.0
    cost_scaling_factor: float = 3.0
    robot_radius_m: float = 0.105
    unknown_cost: int = NO_INFORMATION

    @classmethod
    def from_grid(
        cls,
        grid: OccupancyGrid,
        *,
        inflation_radius_m: float = 1.0,
        cost_scaling_factor: float = 3.0,
        robot_radius_m: float = 0.105,
        unknown_cost: int = NO_INFORMATION,
        occupied_threshold: float = 0.65,
        obstacles_xy: np.ndarray | None = None,
    ) -> Costmap:
        """Inflate the occupied cells of ``grid``.

        Parameters
        ----------
        grid : OccupancyGrid
        inflation_radius_m, cost_scaling_factor, robot_radius_m : float
            ROS inflation-layer parameters (robot radius = inscribed radius).
        unknown_cost : int
            Cost of never-observed cells: 255 (``NO_INFORMATION``, the planner
            treats it as blocked unless told otherwise), or any 0-252 to let the
            planner cross unknown space at that cost.
        obstacles_xy : (M, 2) array_like, optional
            Extra obstacle points (e.g. the current scan), world metres.

        Examples
        --------
        >>> g = OccupancyGrid.from_occupancy(np.eye(1, 21, 10, dtype=bool).reshape(1, 21),
        ...                                  free=~np.eye(1, 21, 10, dtype=bool).reshape(1, 21),
        ...                                  resolution_m=0.1)
        >>> Costmap.from_grid(g).costs[0, 10:16].tolist()
        [254, 253, 189, 140, 104, 77]
        """
        if not isinstance(grid, OccupancyGrid):
            raise WorkbenchError(f"Costmap.from_grid: `grid` must be an OccupancyGrid, "
                                 f"got {type(grid).__name__}")
        if not (0 <= int(unknown_cost) <= 255):
            raise WorkbenchError(f"`unknown_cost` must be in [0, 255], got {unknown_cost}")
        if not (0 <= robot_radius_m <= inflation_radius_m):
            raise WorkbenchError("need 0 <= robot_radius_m <= inflation_radius_m, got "
                                 f"{robot_radius_m}, {inflation_radius_m}")
        cm = cls(
            costs=np.zeros(grid.shape, dtype=np.uint8),
            resolution_m=grid.resolution_m,
            origin_xy=grid.origin_xy.copy(),
            lethal=grid.occupied(occupied_threshold),
            unknown=grid.unknown(),
            inflation_radius_m=float(inflation_radius_m),
            cost_scaling_factor=float(cost_scaling_factor),
            robot_radius_m=float(robot_radius_m),
            unknown_cost=int(unknown_cost),
        )
        if obstacles_xy is not None:
            cm._mark(obstacles_xy)
        cm._inflate()
        return cm

    # -------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        return self.costs.shape  # type: ignore[return-value]

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Cells ``(row, col)`` of world points ``(..., 2)`` (may be outside; see contains)."""
        xy = np.asarray(xy, dtype=float)
        col = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution_m)
        row = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution_m)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def cell_to_world(self, rc: np.ndarray) -> np.ndarray:
        """World ``(x, y)`` of cell centres ``(..., 2)``."""
        rc = np.asarray(rc, dtype=float)
        return np.stack([self.origin_xy[0] + (rc[..., 1] + 0.5) * self.resolution_m,
                         self.origin_xy[1] + (rc[..., 0] + 0.5) * self.resolution_m], axis=-1)

    def contains(self, rc: np.ndarray) -> np.ndarray:
        rc = np.asarray(rc)
        r, c = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < r) & (rc[..., 1] >= 0) & (rc[..., 1] < c)

    def cost_at(self, xy: np.ndarray) -> np.ndarray:
        """Cost at world points ``(..., 2)``; 255 outside the map."""
        rc = self.world_to_cell(xy)
        inside = self.contains(rc)
        out = np.full(inside.shape, NO_INFORMATION, dtype=np.uint8)
        out[inside] = self.costs[rc[inside][..., 0], rc[inside][..., 1]]
        return out

    # -------------------------------------------------------------- edits
    def _mark(self, xy) -> None:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        rc = self.world_to_cell(xy)
        rc = rc[self.contains(rc)]
        self.lethal = self.lethal.copy()
        self.lethal[rc[:, 0], rc[:, 1]] = True
        self.unknown = self.unknown.copy()
        self.unknown[rc[:, 0], rc[:, 1]] = False

    def _inflate(self) -> None:
        if self.lethal.any():
            # Exact Euclidean transform (OpenCV's precise mask, as scipy's to float32
            # precision, ~2.5x faster).
            d = cv2.distanceTransform((~self.lethal).view(np.uint8), cv2.DIST_L2,
                                      cv2.DIST_MASK_PRECISE).astype(float) * self.resolution_m
        else:
            d = np.full(self.shape, np.inf)
        cost = inflation_cost(d, inscribed_radius_m=self.robot_radius_m,
                              inflation_radius_m=self.inflation_radius_m,
                              cost_scaling_factor=self.cost_scaling_factor)
        unk = self.unknown & ~self.lethal
        if self.unknown_cost == NO_INFORMATION:
            cost[unk & (cost < INSCRIBED)] = NO_INFORMATION
        else:
            cost[unk] = np.maximum(cost[unk], np.uint8(self.unknown_cost))
        self.costs = cost

    def with_obstacles(self, obstacles_xy: np.ndarray) -> Costmap:
        """A copy with extra obstacle points ``(M, 2)`` (world metres), re-inflated."""
        cm = Costmap(self.costs.copy(), self.resolution_m, self.origin_xy.copy(),
                     self.lethal.copy(), self.unknown.copy(), self.inflation_radius_m,
                     self.cost_scaling_factor, self.robot_radius_m, self.unknown_cost)
        cm._mark(obstacles_xy)
        cm._inflate()
        return cm

    def cleared(self, center_xy: np.ndarray, radius_m: float, base: Costmap) -> Costmap:
        """ROS ``clear_costmap_recovery``: outside ``radius_m`` of ``center_xy`` revert to
        ``base`` (the static map), inside keep this costmap's obstacles."""
        rows, cols = self.shape
        rc = np.stack(np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij"), axis=-1)
        far = np.hypot(*(self.cell_to_world(rc) - np.asarray(center_xy)).transpose(2, 0, 1)) \
            > radius_m
        lethal = np.where(far, base.lethal, self.lethal)
        cm = Costmap(self.costs.copy(), self.resolution_m, self.origin_xy.copy(), lethal,
                     np.where(far, base.unknown, self.unknown), self.inflation_radius_m,
                     self.cost_scaling_factor, self.robot_radius_m, self.unknown_cost)
        cm._inflate()
        return cm
