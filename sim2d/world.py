"""The pymunk world built from a :class:`~workbench.scene.plan.FloorPlan`.

Every solid stretch of wall (``plan.solid_segments()``: walls cut at openings and at
doors that are ajar or open) becomes a static box of the wall's thickness, every
piece of furniture (:class:`~workbench.scene.plan.Clutter`) a static rotated box, and
the leaf of every ajar or open door a 4 cm thick box turned about its hinge exactly
as the renderer draws it (:func:`door_leaves`), so camera and LIDAR see one world. The
boundary edges of those boxes are kept as one ``(M, 4)`` array, :attr:`World.edges`,
which the LIDAR ray-casts against and from which the ground-truth occupancy grid is
rasterised, so physics, sensor and metrics see the same geometry.

pymunk's defaults are tuned for pixels; the world is in metres, so the collision
slop is set to 1 mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymunk

from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan

__all__ = ["World", "WorldOptions", "box_corners", "door_leaves", "rasterise_edges"]

LEAF_THICKNESS_M = 0.04

#: Collision category bits: walls and furniture vs the robot.
STATIC_CATEGORY = 0b01
ROBOT_CATEGORY = 0b10


@dataclass(frozen=True)
class WorldOptions:
    """Physics options.

    Attributes
    ----------
    collision_slop_m : float
        Allowed overlap of shapes, metres (pymunk's default of 0.1 is for pixels).
    iterations : int
        Solver iterations per step.
    friction : float
        Friction of walls and furniture.
    """

    collision_slop_m: float = 0.001
    iterations: int = 20
    friction: float = 0.5


#: Leaf angles of doors that are not closed, degrees (as :mod:`workbench.scene.render`).
LEAF_ANGLE_DEG = {"ajar": 25.0, "open": 85.0}


def door_leaves(plan: FloorPlan) -> list[tuple[np.ndarray, np.ndarray]]:
    """Floor-plane segments ``(hinge, tip)`` of the leaves of ajar and open doors, metres.

    The same geometry the renderer draws: a leaf turns about the hinge on the side
    opposite the handle (both sides for ``double`` doors) towards the door's ``side``.
    """
    out = []
    for d in plan.doors:
        if d.state == "closed":
            continue
        w = plan.walls[d.wall]
        s = 1 if d.side >= 0 else -1
        n_s, r_v = s * w.normal, -s * w.direction
        c = w.point_at(d.offset_m)
        th = np.deg2rad(LEAF_ANGLE_DEG[d.state])
        hinges = (["left", "right"] if d.style == "double"
                  else ["left" if d.handle_side == "right" else "right"])
        lw = d.width_m / len(hinges)
        for hinge in hinges:
            if hinge == "left":
                hp = c - r_v * d.width_m / 2
                dirn = np.cos(th) * r_v + np.sin(th) * n_s
            else:
                hp = c + r_v * d.width_m / 2
                dirn = -np.cos(th) * r_v + np.sin(th) * n_s
            out.append((hp, hp + dirn * lw))
    return out


def box_corners(center: np.ndarray, half: np.ndarray, yaw: float) -> np.ndarray:
    """Corners ``(4, 2)`` of a rotated rectangle, counter-clockwise, metres."""
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * half
    rot = np.array([[c, -s], [s, c]])
    return np.asarray(center, dtype=float) + local @ rot.T


class World:
    """A pymunk :class:`~pymunk.Space` with the plan's walls and furniture as static boxes.

    Parameters
    ----------
    plan : FloorPlan
        The floor plan (validated here).
    options : WorldOptions, optional
        Physics options.

    Attributes
    ----------
    plan : FloorPlan
    space : pymunk.Space
        The physics space; the robot adds its bodies to it.
    edges : (M, 4) float ndarray
        Obstacle boundary segments ``(x0, y0, x1, y1)``, metres.
    polygons : list of (K, 2) ndarray
        The obstacle boxes, metres.

    Examples
    --------
    >>> from workbench.scene.plan import FloorPlan
    >>> w = World(FloorPlan.box_room(4.0, 3.0))
    >>> w.edges.shape
    (16, 4)
    >>> w.is_free((2.0, 1.5), 0.105), w.is_free((0.05, 1.5), 0.105)
    (True, False)
    """

    def __init__(self, plan: FloorPlan, *, options: WorldOptions | None = None) -> None:
        if not isinstance(plan, FloorPlan):
            raise WorkbenchError(f"World: plan must be a FloorPlan, got {type(plan).__name__}")
        plan.validate()
        if not plan.walls:
            raise WorkbenchError("World: the floor plan has no walls; add walls to the plan")
        self.plan = plan
        self.options = options or WorldOptions()
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.collision_slop = self.options.collision_slop_m
        self.space.iterations = self.options.iterations
        self.polygons: list[np.ndarray] = []
        for a, b, wi in plan.solid_segments():
            wall = plan.walls[wi]
            d = np.subtract(b, a)
            length = float(np.hypot(*d))
            center = (np.asarray(a) + np.asarray(b)) / 2
            half = np.array([length / 2, wall.thickness_m / 2])
            self.polygons.append(box_corners(center, half, float(np.arctan2(d[1], d[0]))))
        for c in plan.clutter:
            half = np.array(c.size_m[:2], dtype=float) / 2
            self.polygons.append(box_corners(np.asarray(c.center), half, c.yaw_rad))
        for a, b in door_leaves(plan):  # open leaves stand in the room: they collide
            d = b - a
            # offset the leaf 3 cm off the wall line so it does not merge with the jamb
            u = d / np.hypot(*d)
            a2 = a + 0.03 * u
            center = (a2 + b) / 2
            half = np.array([np.hypot(*(b - a2)) / 2, LEAF_THICKNESS_M / 2])
            self.polygons.append(box_corners(center, half, float(np.arctan2(d[1], d[0]))))
        flt = pymunk.ShapeFilter(categories=STATIC_CATEGORY)
        edges = []
        for poly in self.polygons:
            shape = pymunk.Poly(self.space.static_body, [tuple(p) for p in poly.tolist()])
            shape.friction = self.options.friction
            shape.filter = flt
            self.space.add(shape)
            edges.append(np.hstack([poly, np.roll(poly, -1, axis=0)]))
        self.edges = np.vstack(edges)

    def is_free(self, xy: tuple[float, float], radius_m: float) -> bool:
        """True if a disc of ``radius_m`` at ``xy`` (metres) touches no wall or furniture."""
        hit = self.space.point_query_nearest(
            (float(xy[0]), float(xy[1])), float(radius_m),
            pymunk.ShapeFilter(mask=STATIC_CATEGORY))
        if hit is not None:
            return False
        return not self._inside_obstacle(np.asarray(xy, dtype=float))

    def _inside_obstacle(self, p: np.ndarray) -> bool:
        for poly in self.polygons:
            e = np.roll(poly, -1, axis=0) - poly
            r = p - poly
            if np.all(e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0] >= 0):
                return True
        return False

    def inside_plan(self, xy: tuple[float, float]) -> bool:
        """True if ``xy`` lies inside one of the plan's rooms (or its bounds if it has none)."""
        from matplotlib.path import Path as MplPath

        if self.plan.rooms:
            return any(MplPath(np.asarray(r.polygon)).contains_point(xy)
                       for r in self.plan.rooms)
        x0, y0, x1, y1 = self.plan.bounds()
        return x0 < xy[0] < x1 and y0 < xy[1] < y1

    def check_spawn(self, pose: tuple[float, float, float], radius_m: float) -> None:
        """Raise :class:`WorkbenchError` if a robot of ``radius_m`` cannot stand at ``pose``."""
        x, y = float(pose[0]), float(pose[1])
        if not self.inside_plan((x, y)):
            raise WorkbenchError(
                f"spawn pose ({x:.2f}, {y:.2f}) is outside the rooms of world "
                f"{self.plan.name!r} (bounds {self.plan.bounds()}); choose a pose inside")
        if not self.is_free((x, y), radius_m):
            raise WorkbenchError(
                f"spawn pose ({x:.2f}, {y:.2f}) is inside or within {radius_m} m of a wall or "
                f"furniture in world {self.plan.name!r}; move it into free space")

    def ground_truth_grid(self, *, resolution_m: float = 0.05,
                          margin_m: float = 0.5) -> GroundTruthGrid:
        """Rasterise the obstacles into an occupancy grid.

        A cell is occupied if an obstacle edge passes through it
        (:func:`rasterise_edges`) or its centre lies inside an obstacle box.
        """
        from skimage import draw

        x0, y0, x1, y1 = self.plan.bounds()
        for poly in self.polygons:
            x0, y0 = min(x0, poly[:, 0].min()), min(y0, poly[:, 1].min())
            x1, y1 = max(x1, poly[:, 0].max()), max(y1, poly[:, 1].max())
        origin = (x0 - margin_m, y0 - margin_m)
        shape = (int(np.ceil((y1 - y0 + 2 * margin_m) / resolution_m)),
                 int(np.ceil((x1 - x0 + 2 * margin_m) / resolution_m)))
        occ = rasterise_edges(self.edges, origin, resolution_m, shape)
        for poly in self.polygons:  # fill the solid interiors too
            cols = (poly[:, 0] - origin[0]) / resolution_m - 0.5
            rows = (poly[:, 1] - origin[1]) / resolution_m - 0.5
            rr, cc = draw.polygon(rows, cols, shape=shape)
            occ[rr, cc] = True
        return GroundTruthGrid(occ, origin, resolution_m)


@dataclass
class GroundTruthGrid:
    """A boolean occupancy grid of the true obstacles.

    Attributes
    ----------
    occupied : (H, W) bool ndarray
        Row ``r``, column ``c`` covers ``x in origin_x + [c, c+1) * res``,
        ``y in origin_y + [r, r+1) * res`` (rows go north).
    origin : (float, float)
        World ``(x, y)`` of the lower-left corner of cell (0, 0), metres.
    resolution_m : float
        Cell size, metres.
    """

    occupied: np.ndarray
    origin: tuple[float, float]
    resolution_m: float

    def cell_centers(self) -> np.ndarray:
        """World ``(x, y)`` of every cell centre, shape ``(H, W, 2)``."""
        h, w = self.occupied.shape
        xs = self.origin[0] + (np.arange(w) + 0.5) * self.resolution_m
        ys = self.origin[1] + (np.arange(h) + 0.5) * self.resolution_m
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)

    def world_to_cell(self, xy: np.ndarray) -> np.ndarray:
        """``(..., 2)`` world points to integer ``(row, col)``."""
        xy = np.asarray(xy, dtype=float)
        col = np.floor((xy[..., 0] - self.origin[0]) / self.resolution_m).astype(int)
        row = np.floor((xy[..., 1] - self.origin[1]) / self.resolution_m).astype(int)
        return np.stack([row, col], axis=-1)

    def free_from(self, xy: tuple[float, float]) -> np.ndarray:
        """Free cells connected to ``xy`` (the space a robot there could see), bool (H, W)."""
        from scipy import ndimage

        labels, _ = ndimage.label(~self.occupied)
        r, c = self.world_to_cell(np.asarray(xy))
        if not (0 <= r < labels.shape[0] and 0 <= c < labels.shape[1]) or labels[r, c] == 0:
            return np.zeros_like(self.occupied)
        return labels == labels[r, c]


def rasterise_edges(edges: np.ndarray, origin: tuple[float, float], resolution_m: float,
                    shape: tuple[int, int]) -> np.ndarray:
    """Mark every grid cell a segment passes through.

    Parameters
    ----------
    edges : (M, 4) float ndarray
        Segments ``(x0, y0, x1, y1)``, metres.
    origin : (float, float)
        World ``(x, y)`` of the lower-left corner of cell (0, 0), metres.
    resolution_m : float
        Cell size, metres.
    shape : (int, int)
        Grid ``(rows, cols)``; rows go north.

    Returns
    -------
    (rows, cols) bool ndarray

    Examples
    --------
    >>> g = rasterise_edges(np.array([[0.0, 0.05, 0.5, 0.05]]), (0.0, 0.0), 0.1, (2, 6))
    >>> g.astype(int).tolist()
    [[1, 1, 1, 1, 1, 1], [0, 0, 0, 0, 0, 0]]
    """
    grid = np.zeros(shape, dtype=bool)
    for x0, y0, x1, y1 in np.asarray(edges, dtype=float):
        n = int(np.ceil(np.hypot(x1 - x0, y1 - y0) / (0.25 * resolution_m))) + 1
        t = np.linspace(0.0, 1.0, n)
        xs, ys = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        cols = np.floor((xs - origin[0]) / resolution_m).astype(int)
        rows = np.floor((ys - origin[1]) / resolution_m).astype(int)
        ok = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
        grid[rows[ok], cols[ok]] = True
    return grid
