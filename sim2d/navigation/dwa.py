"""Local planner: the Dynamic Window Approach with the TurtleBot3 Burger's parameters.

Each control period the planner samples velocities ``(v, w)`` reachable within
one period under the acceleration limits (the dynamic window), rolls each out
for ``sim_time_s`` on the unicycle model, drops those that come within the robot
radius of an obstacle, and picks the one minimising (as ROS
``dwa_local_planner``)::

    path_distance_bias * path_dist + goal_distance_bias * goal_dist
        + occdist_scale * obstacle_cost

with ``path_dist`` the distance (in cells) of the rollout's end to the global
path, ``goal_dist`` the distance of the forward point (``forward_point_distance``
ahead of the end pose) to the local goal (the farthest path point within reach),
and ``obstacle_cost`` the inflation cost at the closest approach.

References
----------
.. [1] D. Fox, W. Burgard, S. Thrun, "The dynamic window approach to collision
   avoidance", IEEE Robotics & Automation Magazine 4(1), 1997.
.. [2] ROBOTIS, turtlebot3_navigation ``dwa_local_planner_params_burger.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from sim2d.navigation.costmap import inflation_cost
from workbench.errors import WorkbenchError

__all__ = ["DWAOptions", "DWAResult", "DWAPlanner"]


@dataclass(frozen=True)
class DWAOptions:
    """DWA settings; defaults from turtlebot3 ``dwa_local_planner_params_burger.yaml``.

    Attributes
    ----------
    max_vel_x, min_vel_x : float
        Linear velocity bounds, m/s (0.22, -0.22: backing up allowed).
    max_vel_theta : float
        Angular speed bound, rad/s (2.84, the Burger's limit).
    acc_lim_x, acc_lim_theta : float
        Accelerations, m/s^2 and rad/s^2 (2.5, 3.2).
    sim_time_s : float
        Rollout horizon, seconds (1.5).
    sim_granularity_m : float
        Step between rollout points, metres (0.025).
    vx_samples, vth_samples : int
        Samples of the dynamic window (20, 40).
    controller_frequency_hz : float
        Control rate (10 Hz): the window spans one period.
    path_distance_bias, goal_distance_bias, occdist_scale : float
        Cost weights (32.0, 20.0, 0.02).
    forward_point_distance_m : float
        Point ahead of the rollout end used for goal alignment (0.325).
    robot_radius_m : float
        Collision radius (0.105) plus ``safety_margin_m``.
    safety_margin_m : float
    xy_goal_tolerance_m : float
        Within this of the final goal the planner stops (0.05).
    lookahead_m : float
        How far along the path the local goal is taken (at least the farthest
        forward point a rollout reaches, ``max_vel_x * sim_time_s +
        forward_point_distance_m`` + 0.1 m, whatever is set here).
    resolution_m : float
        Distances are counted in cells of this size, as ROS does.
    """

    max_vel_x: float = 0.22
    min_vel_x: float = -0.22
    max_vel_theta: float = 2.84
    acc_lim_x: float = 2.5
    acc_lim_theta: float = 3.2
    sim_time_s: float = 1.5
    sim_granularity_m: float = 0.025
    vx_samples: int = 20
    vth_samples: int = 40
    controller_frequency_hz: float = 10.0
    path_distance_bias: float = 32.0
    goal_distance_bias: float = 20.0
    occdist_scale: float = 0.02
    forward_point_distance_m: float = 0.325
    robot_radius_m: float = 0.105
    safety_margin_m: float = 0.02
    xy_goal_tolerance_m: float = 0.05
    lookahead_m: float = 1.0
    resolution_m: float = 0.05

    def __post_init__(self) -> None:
        if self.vx_samples < 1 or self.vth_samples < 1:
            raise WorkbenchError("DWAOptions: `vx_samples` and `vth_samples` must be >= 1")
        if not (self.max_vel_x > 0 and self.max_vel_theta > 0 and self.sim_time_s > 0):
            raise WorkbenchError("DWAOptions: velocity limits and `sim_time_s` must be > 0")


@dataclass
class DWAResult:
    """Outcome of :meth:`DWAPlanner.evaluate`.

    Attributes
    ----------
    v, w : float
        Chosen command, m/s and rad/s (0, 0 if nothing is valid or the goal is reached).
    valid : bool
        Whether any sampled trajectory was collision-free.
    n_valid : int
    cost : float
    trajectory : (T, 3) ndarray
        Rollout of the chosen command.
    goal_reached : bool
    """

    v: float
    w: float
    valid: bool
    n_valid: int
    cost: float
    trajectory: np.ndarray
    goal_reached: bool = False


class DWAPlanner:
    """Dynamic Window Approach local planner.

    Examples
    --------
    >>> p = DWAPlanner()
    >>> v, w = p.control([0, 0, 0], [0, 0], np.array([[0, 0], [1.0, 0]]), np.zeros((0, 2)))
    >>> v > 0, abs(w) < 0.2
    (True, True)
    """

    def __init__(self, options: DWAOptions | None = None) -> None:
        self.options = options or DWAOptions()

    def control(self, pose, velocity, path, obstacles) -> tuple[float, float]:
        """``(v, w)`` command for one control period; see :meth:`evaluate`."""
        r = self.evaluate(pose, velocity, path, obstacles)
        return r.v, r.w

    def evaluate(self, pose, velocity, path, obstacles) -> DWAResult:
        """Score the dynamic window.

        Parameters
        ----------
        pose : (3,) array_like
            Robot pose ``(x, y, theta)``, world metres / radians.
        velocity : (2,) array_like
            Current ``(v, w)``, m/s and rad/s.
        path : (N, 2) array_like
            Global path, world metres; its last point is the goal.
        obstacles : (M, 2) array_like
            Obstacle points (e.g. LIDAR returns in the world frame), metres.
        """
        o = self.options
        pose = np.asarray(pose, dtype=float).reshape(-1)
        vel = np.asarray(velocity, dtype=float).reshape(-1)
        path = np.asarray(path, dtype=float).reshape(-1, 2)
        obs = np.asarray(obstacles, dtype=float).reshape(-1, 2)
        if pose.shape != (3,) or vel.shape != (2,) or len(path) == 0:
            raise WorkbenchError("DWAPlanner: need pose (3,), velocity (2,) and a path (N>=1, 2)")
        goal = path[-1]
        # Only the stretch near the robot matters; densify that part.
        k_near = int(np.argmin(np.hypot(*(path - pose[:2]).T)))
        along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path[k_near:], axis=0).T))]
        k_far = k_near + int(np.searchsorted(along, o.lookahead_m + 2.0)) + 1
        path = _densify(path[k_near : k_far + 1], o.resolution_m)
        if np.hypot(*(pose[:2] - goal)) <= o.xy_goal_tolerance_m:
            return DWAResult(0.0, 0.0, True, 0, 0.0, pose[None], True)
        dt = 1.0 / o.controller_frequency_hz
        v_lo = max(o.min_vel_x, vel[0] - o.acc_lim_x * dt)
        v_hi = min(o.max_vel_x, vel[0] + o.acc_lim_x * dt)
        w_lo = max(-o.max_vel_theta, vel[1] - o.acc_lim_theta * dt)
        w_hi = min(o.max_vel_theta, vel[1] + o.acc_lim_theta * dt)
        vs = np.linspace(v_lo, v_hi, o.vx_samples)
        ws = np.linspace(w_lo, w_hi, o.vth_samples)
        V, W = (a.ravel() for a in np.meshgrid(vs, ws, indexing="ij"))
        if not np.any(np.isclose(W, 0.0)) and w_lo < 0 < w_hi:
            V, W = np.r_[V, vs], np.r_[W, np.zeros_like(vs)]
        n_steps = max(2, int(np.ceil(o.max_vel_x * o.sim_time_s / o.sim_granularity_m)))
        t = np.linspace(0.0, o.sim_time_s, n_steps + 1)[1:]
        # Closed-form unicycle arcs, shape (K, T).
        th = pose[2] + W[:, None] * t
        small = np.abs(W) < 1e-6
        Wsafe = np.where(small, 1.0, W)[:, None]
        x = np.where(small[:, None], pose[0] + V[:, None] * t * np.cos(pose[2]),
                     pose[0] + V[:, None] / Wsafe * (np.sin(th) - np.sin(pose[2])))
        y = np.where(small[:, None], pose[1] + V[:, None] * t * np.sin(pose[2]),
                     pose[1] - V[:, None] / Wsafe * (np.cos(th) - np.cos(pose[2])))
        radius = o.robot_radius_m + o.safety_margin_m
        # the robot's own position rides along as one more one-point "rollout"
        clear = _clearance(np.vstack([x, np.full((1, x.shape[1]), pose[0])]),
                           np.vstack([y, np.full((1, y.shape[1]), pose[1])]), obs, reach_m=1.0)
        min_clear, here = clear[:-1], float(clear[-1])
        # Already closer than the radius (pushed there by a turn, or by a pose error)?
        # Then every rollout starts in collision and none would be valid: the robot
        # could only wait for a recovery. Accept the rollouts that do not bring it any
        # closer, so it can turn and drive out.
        valid = min_clear > min(radius, here - 1e-3)
        # Local goal: the farthest path point within the lookahead of the nearest one.
        d_path = np.hypot(*(path - pose[:2]).T)
        k0 = int(np.argmin(d_path))
        along = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path[k0:], axis=0).T))]
        # The local goal must lie beyond the farthest forward point a rollout can
        # reach, else passing it costs more than creeping towards it.
        lookahead = max(o.lookahead_m, o.max_vel_x * o.sim_time_s + o.forward_point_distance_m
                        + 0.1)
        k1 = k0 + int(np.searchsorted(along, lookahead, side="right")) - 1
        local_goal = path[min(max(k1, k0), len(path) - 1)]
        seg = path[k0 : k1 + 1] if k1 > k0 else path[k0 : k0 + 1]
        end = np.stack([x[:, -1], y[:, -1]], axis=1)
        fwd = end + o.forward_point_distance_m * np.stack([np.cos(th[:, -1]),
                                                           np.sin(th[:, -1])], axis=1)
        path_tree = cKDTree(seg)
        path_dist = path_tree.query(end)[0] / o.resolution_m
        goal_dist = np.hypot(*(fwd - local_goal).T) / o.resolution_m
        if np.hypot(*(goal - pose[:2])) < o.forward_point_distance_m + o.lookahead_m * 0.25:
            goal_dist = np.hypot(*(end - goal).T) / o.resolution_m
        occ = inflation_cost(np.maximum(min_clear - o.safety_margin_m, 0.0),
                             inscribed_radius_m=o.robot_radius_m).astype(float)
        cost = (o.path_distance_bias * path_dist + o.goal_distance_bias * goal_dist
                + o.occdist_scale * occ)
        # Backing up is a last resort (ROS forbids it by default, min_vel_x >= 0 there).
        cost = cost + np.where(V < 0, 50.0 * o.goal_distance_bias, 0.0)
        cost = np.where(valid, cost, np.inf)
        if not np.any(valid):
            return DWAResult(0.0, 0.0, False, 0, float("inf"), pose[None])
        k = int(np.argmin(cost))
        traj = np.stack([x[k], y[k], th[k]], axis=1)
        return DWAResult(float(V[k]), float(W[k]), True, int(valid.sum()), float(cost[k]), traj)


def _clearance(x: np.ndarray, y: np.ndarray, obs: np.ndarray, *, reach_m: float,
               cell_m: float = 0.02) -> np.ndarray:
    """Smallest distance of each rollout (rows of ``x``, ``y``) to the obstacle points.

    Obstacles within ``reach_m`` of the rollouts' bounding box are rasterised on a
    local ``cell_m`` grid and a Euclidean distance transform is read at every
    rollout point: O(1) per point instead of a KD-tree query. The value is made
    conservative by the rasterisation error (half a cell diagonal) and capped at
    ``reach_m``.
    """
    if len(obs) == 0:
        return np.full(x.shape[0], reach_m)
    lo = np.array([x.min(), y.min()]) - reach_m
    hi = np.array([x.max(), y.max()]) + reach_m
    near = obs[np.all((obs >= lo) & (obs <= hi), axis=1)]
    if len(near) == 0:
        return np.full(x.shape[0], reach_m)
    shape = np.ceil((hi - lo) / cell_m).astype(int) + 1
    occ = np.zeros((shape[1], shape[0]), dtype=bool)
    ij = np.floor((near - lo) / cell_m).astype(int)
    occ[ij[:, 1], ij[:, 0]] = True
    # OpenCV's DIST_MASK_PRECISE is the exact Euclidean transform (Felzenszwalb &
    # Huttenlocher), same values as scipy's to float32 precision and ~2.5x faster.
    d = cv2.distanceTransform((~occ).view(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    d = d.astype(float) * cell_m
    ci = np.floor((x - lo[0]) / cell_m).astype(int)
    ri = np.floor((y - lo[1]) / cell_m).astype(int)
    clear = d[ri, ci] - cell_m * np.sqrt(2.0)
    return np.minimum(clear.min(axis=1), reach_m)


def _densify(path: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` metres or closer along a polyline ``(N, 2)`` (vectorised)."""
    if len(path) < 2:
        return path
    seg = np.diff(path, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step).astype(int))
    idx = np.repeat(np.arange(len(seg)), n)
    frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + 1) / np.repeat(n, n)
    return np.vstack([path[:1], path[idx] + frac[:, None] * seg[idx]])
