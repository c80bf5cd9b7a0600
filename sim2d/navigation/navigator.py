"""Goal-directed navigation: global plan, DWA control, replanning and recovery.

The ROS ``move_base`` loop in one class: a goal (map coordinates, or a mapped
landmark such as "the door with plate 'Room 3'", the thesis's scenario of 6.4.2)
is planned with A* on a costmap built from the SLAM grid plus the current scan,
followed with the DWA local planner, replanned every ``replan_period_s`` or when
the local planner finds no safe command, and rescued by recovery behaviours when
the robot is blocked or makes no progress: clear the costmap (forget live
obstacles), rotate in place, back off. A goal the planner cannot reach on the
map gives the status "unreachable" and the robot stops; recoveries that run out
give "failed".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from sim2d.navigation.astar import PlanOptions, plan
from sim2d.navigation.costmap import NO_INFORMATION, Costmap, inflation_cost
from sim2d.navigation.dwa import DWAOptions, DWAPlanner
from sim2d.slam.grid import OccupancyGrid
from sim2d.slam.landmarks import Landmark, normalize_text
from sim2d.slam.se2 import wrap_angle
from workbench.errors import WorkbenchError

__all__ = ["NavigatorOptions", "NavCommand", "Navigator", "STATUSES", "landmark_goal"]

STATUSES = ("idle", "active", "recovering", "reached", "unreachable", "failed")


@dataclass(frozen=True)
class NavigatorOptions:
    """Settings of :class:`Navigator` (lengths in metres, times in seconds).

    Attributes
    ----------
    goal_tolerance_m : float
        Distance to the goal that counts as reached.
    replan_period_s : float
        Global replanning period (ROS ``planner_frequency`` 0.5 Hz -> 2 s).
    progress_timeout_s, progress_min_m : float
        Start a recovery when the distance to the goal has not dropped by
        ``progress_min_m`` for ``progress_timeout_s``.
    max_recoveries : int
        Recoveries in a row before the status becomes "failed".
    rotate_speed_radps, backoff_m, backoff_speed_mps : float
        Recovery behaviours.
    landmark_standoff_m : float
        Distance in front of a landmark (towards where it was seen from) to stop.
    inflation_radius_m, cost_scaling_factor, robot_radius_m : float
        Costmap inflation (TurtleBot3 defaults).
    unknown_cost : int
        Costmap cost of unknown cells (255: not planned through).
    plan : PlanOptions
    dwa : DWAOptions
    plan_with_dwa_clearance : bool
        Plan paths that keep the clearance the DWA accepts (its robot radius + safety
        margin + raster error, about 0.15 m) where such a path exists, falling back to
        the inscribed radius (default True; False plans at the inscribed radius only,
        as ROS does).
    dwa_map_obstacles_m : float
        The DWA also avoids the map's occupied cells within this distance, metres
        (0 = the scan points only). The LIDAR is blind below 0.12 m.
    """

    goal_tolerance_m: float = 0.15
    replan_period_s: float = 2.0
    progress_timeout_s: float = 10.0
    progress_min_m: float = 0.1
    max_recoveries: int = 4
    rotate_speed_radps: float = 1.0
    backoff_m: float = 0.15
    backoff_speed_mps: float = 0.1
    landmark_standoff_m: float = 0.5
    inflation_radius_m: float = 1.0
    cost_scaling_factor: float = 3.0
    robot_radius_m: float = 0.105
    unknown_cost: int = NO_INFORMATION
    plan: PlanOptions = field(default_factory=PlanOptions)
    dwa: DWAOptions = field(default_factory=lambda: DWAOptions(xy_goal_tolerance_m=0.05))
    plan_with_dwa_clearance: bool = True
    dwa_map_obstacles_m: float = 0.8


@dataclass
class NavCommand:
    """One tick's output.

    Attributes
    ----------
    v, w : float
        Velocity command, m/s and rad/s (0 when stopped).
    status : str
        One of :data:`STATUSES`.
    reason : str
        Why (e.g. the planner's reason for "unreachable").
    path : (N, 2) ndarray or None
        Current global plan.
    """

    v: float
    w: float
    status: str
    reason: str = ""
    path: np.ndarray | None = None


def landmark_goal(landmark: Landmark, standoff_m: float = 0.5) -> np.ndarray:
    """A goal ``standoff_m`` in front of a landmark, on the side it was seen from."""
    d = landmark.observer_xy - landmark.position
    n = float(np.hypot(*d))
    u = d / n if n > 1e-9 else np.zeros(2)
    return landmark.position + min(standoff_m, n) * u


class Navigator:
    """Drive a TurtleBot3 to a goal on a SLAM map.

    Examples
    --------
    >>> g = OccupancyGrid.from_occupancy(np.zeros((40, 40), bool), free=np.ones((40, 40), bool),
    ...                                  resolution_m=0.05)
    >>> nav = Navigator()
    >>> nav.set_goal((1.5, 1.0))
    >>> cmd = nav.step([0.5, 1.0, 0.0], [0.0, 0.0], g, np.zeros((0, 2)), time_s=0.0)
    >>> cmd.status, cmd.v > 0
    ('active', True)
    """

    def __init__(self, options: NavigatorOptions | None = None) -> None:
        self.options = options or NavigatorOptions()
        self.dwa = DWAPlanner(self.options.dwa)
        self.status = "idle"
        self.reason = ""
        self.goal: np.ndarray | None = None
        self.path: np.ndarray | None = None
        self.costmap: Costmap | None = None
        self.n_recoveries = 0
        self.n_replans = 0
        self._last_plan_t = -np.inf
        self._best_dist = np.inf
        self._best_t = 0.0
        self._recovery: list[tuple[str, float]] = []
        self._recovery_ref: np.ndarray | None = None
        self._recovery_progress = 0.0
        self._consecutive = 0

    # ------------------------------------------------------------ goals
    def set_goal(self, goal_xy: Sequence[float]) -> None:
        """Navigate to ``goal_xy`` (map frame, metres)."""
        g = np.asarray(goal_xy, dtype=float).reshape(-1)
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise WorkbenchError(f"Navigator.set_goal: goal must be a finite (x, y), "
                                 f"got {goal_xy!r}")
        self.goal = g
        self.status, self.reason = "active", ""
        self.path = None
        self.n_recoveries = self._consecutive = 0
        self._last_plan_t = -np.inf
        self._best_dist = np.inf
        self._recovery = []

    def set_goal_landmark(
        self, landmarks: Sequence[Landmark], *, text: str | None = None, kind: str | None = None
    ) -> Landmark | None:
        """Navigate to a mapped landmark by plate text and/or kind.

        Returns the landmark chosen (the most observed match), or None: then the
        status is "unreachable" with the reason, and the robot stays put.
        """
        t = normalize_text(text)
        match = [lm for lm in landmarks if lm.observations
                 and (kind is None or lm.kind == kind)
                 and (t is None or normalize_text(lm.text) == t)]
        if not match:
            self.goal = None
            self.status = "unreachable"
            self.reason = f"no mapped landmark with kind={kind!r} text={text!r}"
            return None
        lm = max(match, key=lambda m: m.n_observations)
        self.set_goal(landmark_goal(lm, self.options.landmark_standoff_m))
        return lm

    def cancel(self) -> None:
        """Drop the goal and stop."""
        self.goal, self.path = None, None
        self.status, self.reason = "idle", "cancelled"

    # ------------------------------------------------------------ control
    def _stop(self, status: str, reason: str) -> NavCommand:
        self.status, self.reason = status, reason
        return NavCommand(0.0, 0.0, status, reason, self.path)

    def _replan(self, pose, grid, obstacles, t) -> bool:
        o = self.options
        kw = dict(inflation_radius_m=o.inflation_radius_m,
                  cost_scaling_factor=o.cost_scaling_factor,
                  robot_radius_m=o.robot_radius_m, unknown_cost=o.unknown_cost)
        self.costmap = Costmap.from_grid(grid, obstacles_xy=obstacles if len(obstacles) else None,
                                         **kw)
        res = self._plan(pose)
        if not res.found and len(obstacles):
            # Maybe only the live obstacles block it: try the static map.
            self.costmap = Costmap.from_grid(grid, **kw)
            res = self._plan(pose)
        self._last_plan_t = t
        self.n_replans += 1
        if res.found:
            self.path = res.path
            return True
        self.path = None
        self.reason = res.reason
        return False

    def _local_obstacles(self, pose, grid: OccupancyGrid, obstacles: np.ndarray) -> np.ndarray:
        """The DWA's obstacles: the scan points plus the map's occupied cells within
        ``dwa_map_obstacles_m`` (ROS's local costmap has the static map too). The
        LDS-01 sees nothing nearer than 0.12 m -- a door leaf's tip touching the
        0.105 m robot is invisible to the scan, but it is in the map."""
        reach = self.options.dwa_map_obstacles_m
        if reach <= 0:
            return obstacles
        rc = grid.world_to_cell(np.asarray(pose[:2], dtype=float))
        n = int(np.ceil(reach / grid.resolution_m))
        r0, c0 = max(int(rc[0]) - n, 0), max(int(rc[1]) - n, 0)
        occ = grid.occupied()[r0:int(rc[0]) + n + 1, c0:int(rc[1]) + n + 1]
        cells = np.argwhere(occ)
        if not len(cells):
            return obstacles
        xy = grid.cell_to_world(cells + [r0, c0])
        xy = xy[np.hypot(*(xy - pose[:2]).T) <= reach]
        return np.vstack([obstacles, xy]) if len(obstacles) else xy

    def _plan(self, pose):
        """A* keeping the clearance the local planner needs, else the inscribed radius.

        The DWA rejects rollouts nearer than its robot radius + safety margin + the
        half-diagonal error of its obstacle raster; a global path squeezed closer than
        that (past a door leaf's tip, say) is one the DWA cannot follow -- the robot
        stops in front of the squeeze. So paths are planned with that clearance first,
        and only when none exists (the robot is already closer to a wall, or the gap is
        narrower) with the costmap's inscribed radius.
        """
        o = self.options
        d = o.dwa
        clearance = d.robot_radius_m + d.safety_margin_m + 0.02 * np.sqrt(2.0)
        lethal = int(inflation_cost(np.array([clearance]), inscribed_radius_m=o.robot_radius_m,
                                    inflation_radius_m=o.inflation_radius_m,
                                    cost_scaling_factor=o.cost_scaling_factor)[0])
        if o.plan_with_dwa_clearance and 0 < lethal < o.plan.lethal_cost:
            res = plan(self.costmap, pose[:2], self.goal, options=replace(o.plan,
                                                                          lethal_cost=lethal))
            if res.found:
                return res
        return plan(self.costmap, pose[:2], self.goal, options=o.plan)

    def _start_recovery(self, pose, reason: str) -> NavCommand:
        o = self.options
        self._consecutive += 1
        self.n_recoveries += 1
        if self._consecutive > o.max_recoveries:
            return self._stop("failed", f"blocked: {reason}; recoveries exhausted")
        # ROS move_base order: clear costmap (replan), rotate in place, back off.
        self._recovery = [("rotate", 2 * np.pi), ("backoff", o.backoff_m)]
        self._recovery_ref = np.asarray(pose, dtype=float).copy()
        self._recovery_progress = 0.0
        self._last_plan_t = -np.inf  # clearing: next plan uses a fresh costmap
        self.status, self.reason = "recovering", reason
        return NavCommand(0.0, 0.0, "recovering", reason, self.path)

    def step(self, pose, velocity, grid: OccupancyGrid, obstacles_xy=None, *,
             time_s: float) -> NavCommand:
        """One control tick.

        Parameters
        ----------
        pose : (3,) array_like
            Robot pose in the map frame (e.g. :attr:`sim2d.slam.Slam.pose`).
        velocity : (2,) array_like
            Current ``(v, w)``.
        grid : OccupancyGrid
            The map.
        obstacles_xy : (M, 2) array_like, optional
            Current obstacle points (scan returns in the map frame), metres.
        time_s : float
            Clock, seconds (simulated or real).
        """
        o = self.options
        pose = np.asarray(pose, dtype=float).reshape(-1)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise WorkbenchError(f"Navigator.step: `pose` must be a finite (3,), got {pose}")
        obstacles = (np.zeros((0, 2)) if obstacles_xy is None
                     else np.asarray(obstacles_xy, dtype=float).reshape(-1, 2))
        if self.status in ("idle", "reached", "unreachable", "failed") or self.goal is None:
            return NavCommand(0.0, 0.0, self.status, self.reason, self.path)
        dist = float(np.hypot(*(pose[:2] - self.goal)))
        if dist <= o.goal_tolerance_m:
            return self._stop("reached", f"within {dist:.2f} m of the goal")
        if dist < self._best_dist - o.progress_min_m or not np.isfinite(self._best_dist):
            self._best_dist, self._best_t = dist, time_s
        if self.status == "recovering" and self._recovery:
            return self._recover(pose, obstacles, time_s)
        if self.status == "recovering":
            self.status = "active"
            self._best_dist, self._best_t = dist, time_s
        if self.path is None or time_s - self._last_plan_t >= o.replan_period_s:
            if not self._replan(pose, grid, obstacles, time_s):
                if self.reason in ("start in an obstacle",):
                    return self._start_recovery(pose, self.reason)
                return self._stop("unreachable", self.reason)
        local = self._local_obstacles(pose, grid, obstacles)
        r = self.dwa.evaluate(pose, velocity, self.path, local)
        if not r.valid:
            if not self._replan(pose, grid, obstacles, time_s):
                return self._stop("unreachable", self.reason)
            r = self.dwa.evaluate(pose, velocity, self.path, local)
            if not r.valid:
                return self._start_recovery(pose, "no collision-free command")
        if time_s - self._best_t > o.progress_timeout_s:
            self._best_t = time_s
            return self._start_recovery(pose, "no progress")
        if r.goal_reached:
            return self._stop("reached", "local planner at the goal")
        self._consecutive = 0 if dist < self._best_dist else self._consecutive
        self.status = "active"
        return NavCommand(r.v, r.w, "active", "", self.path)

    def _recover(self, pose, obstacles, time_s) -> NavCommand:
        o = self.options
        kind, amount = self._recovery[0]
        ref = self._recovery_ref
        if kind == "rotate":
            self._recovery_progress += abs(float(wrap_angle(pose[2] - ref[2])))
            self._recovery_ref = pose.copy()
            if self._recovery_progress >= amount:
                self._recovery.pop(0)
                self._recovery_ref, self._recovery_progress = pose.copy(), 0.0
            return NavCommand(0.0, o.rotate_speed_radps, "recovering", "rotate in place",
                              self.path)
        # Back off, unless something is right behind.
        behind = pose[:2] - 0.2 * np.array([np.cos(pose[2]), np.sin(pose[2])])
        blocked = len(obstacles) and np.min(np.hypot(*(obstacles - behind).T)) < o.robot_radius_m
        if blocked or np.hypot(*(pose[:2] - ref[:2])) >= amount:
            self._recovery.pop(0)
            return NavCommand(0.0, 0.0, "recovering", "back off done", self.path)
        return NavCommand(-o.backoff_speed_mps, 0.0, "recovering", "back off", self.path)
