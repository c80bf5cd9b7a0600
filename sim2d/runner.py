"""The headless run loop of the simulated TurtleBot3: physics, sensors, SLAM, a task.

One call, :func:`run`, builds the pymunk world from a floor plan, spawns the Burger,
and steps the physics at ``physics_hz`` (50 Hz). Every LIDAR period (5 Hz) it takes a
scan at the true pose, feeds the wheel odometry, the scan and any camera landmarks
to the SLAM (:class:`sim2d.slam.Slam`), records the true, odometry and estimated
poses, and asks the task's controller for the next velocity command. The camera
(rendered by :mod:`workbench.scene`) and the ACF detector run at their own rate
(off by default).

Tasks
-----
``explore``
    Frontier exploration (Yamauchi, "A frontier-based approach for autonomous
    exploration", CIRA 1997): drive to the reachable frontier between free and unknown
    cells on the SLAM map with the most not-yet-mapped area in view per metre of
    planned travel (:func:`sim2d.navigation.score_frontiers`), re-plan, until none is
    left; then drive back to the spawn point.
``goto``
    Drive to a goal: map coordinates ``"x,y"`` (metres, map frame) or a landmark
    by plate text (``"Room 3"``, "the door with plate 'Room 3'"): the landmark must
    have been seen (camera on); until it is, the robot explores (thesis 6.4.2).
``wander``
    Reactive wandering on the LIDAR alone (no planner); for tests and benchmarks.
``patrol``
    Drive a route of waypoints (``goal="x,y; x,y; ..."`` or the world's
    :data:`workbench.scene.worlds.ROUTES` entry) for ``RunOptions.patrol_laps`` laps:
    the revisits that landmark loop closure needs (thesis 6.4).

Frames: the SLAM map frame is the world frame (the first odometry pose handed to
the SLAM is the spawn pose, as when an initial pose is given in RViz), so goals,
trajectories and maps compare directly with the plan.
"""

from __future__ import annotations

import re
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from sim2d.camera import CameraOptions
from sim2d.lidar import Lidar, LidarOptions
from sim2d.robot import OdometryNoise, SimBase, compose, inverse, wrap_angle
from sim2d.scan import LaserScan
from sim2d.world import World
from workbench.errors import WorkbenchError
from workbench.scene.plan import FloorPlan

__all__ = ["RunOptions", "GoalOutcome", "SimResult", "run", "parse_goal", "parse_route",
           "TASKS"]

TASKS = ("explore", "goto", "wander", "patrol")


@dataclass(frozen=True)
class RunOptions:
    """Options of a simulated run.

    Attributes
    ----------
    physics_hz : float
        Physics steps per simulated second.
    lidar : LidarOptions
        The LDS-01 (5 Hz, 360 beams, 0.12-3.5 m, sigma 0.01 m).
    camera : CameraOptions
        The camera; ``rate_hz=0`` (default) turns camera and landmarks off.
    slam : bool
        Run the SLAM (default); False uses wheel odometry as the estimate.
    odometry_noise : OdometryNoise
        Encoder slip and wheel-radius errors.
    spawn : (float, float, float) or None
        Spawn pose ``(x_m, y_m, yaw_rad)``; None uses the world's default.
    goal_tolerance_m : float
        Distance at which a goal counts as reached, metres.
    replan_s : float
        Recompute the frontiers this often, seconds; a goal the planner could not
        reach is retried every ``4 * replan_s`` (the navigator re-plans its path every
        2 s by itself).
    stop_when_done : bool
        End the run when the task is finished (else idle until ``seconds``).
    landmark_standoff_m : float
        Distance in front of a landmark the robot drives to, metres.
    return_home : bool
        ``explore``: when no frontier is left, drive back to the spawn point before
        stopping (default; the way back re-observes the map and closes loops).
    active_loop_closure : bool
        ``explore``: when no frontier is left, first revisit the places the map has
        twice but the pose graph has not joined (:meth:`sim2d.slam.Slam.unclosed_loops`:
        near in the map, more than ``loop_revisit_graph_m`` apart through the graph):
        it drives to the keyframe 2-4 m further along the old pass with the most
        constraining scan, re-driving the old pass so that a scan closure can join
        the two (active loop closing, Stachniss et al. 2004). Default on.
    loop_revisit_graph_m : float
        Graph distance (metres of odometry between the two passes, closures
        counting zero) above which two passes of a place count as not joined.
    max_loop_revisits : int
        At most this many revisits per run.
    landmarks : LandmarkCameraOptions or None
        Options of the camera landmarks (:mod:`sim2d.landmarks_camera`); None = defaults.
    patrol_laps : int
        Laps of the ``patrol`` task's route.
    slam_options : SlamOptions or None
        Options of the SLAM (:class:`sim2d.slam.SlamOptions`); None = defaults.
    """

    physics_hz: float = 50.0
    lidar: LidarOptions = field(default_factory=LidarOptions)
    camera: CameraOptions = field(default_factory=lambda: CameraOptions(rate_hz=0.0))
    slam: bool = True
    odometry_noise: OdometryNoise = field(default_factory=OdometryNoise)
    spawn: tuple[float, float, float] | None = None
    goal_tolerance_m: float = 0.3
    replan_s: float = 2.0
    stop_when_done: bool = True
    landmark_standoff_m: float = 0.8
    return_home: bool = True
    active_loop_closure: bool = True
    loop_revisit_graph_m: float = 10.0
    max_loop_revisits: int = 4
    landmarks: Any = None
    patrol_laps: int = 2
    slam_options: Any = None

    def __post_init__(self) -> None:
        if not 5.0 <= self.physics_hz <= 1000.0:
            raise WorkbenchError(f"RunOptions: physics_hz must be in [5, 1000], got "
                                 f"{self.physics_hz}")
        if self.physics_hz < self.lidar.rate_hz:
            raise WorkbenchError("RunOptions: physics_hz must be >= the LIDAR rate")
        if not (np.isfinite(self.loop_revisit_graph_m) and self.loop_revisit_graph_m > 0):
            raise WorkbenchError(f"RunOptions: loop_revisit_graph_m must be > 0, got "
                                 f"{self.loop_revisit_graph_m}")
        if self.max_loop_revisits < 0:
            raise WorkbenchError(f"RunOptions: max_loop_revisits must be >= 0, got "
                                 f"{self.max_loop_revisits}")


@dataclass
class GoalOutcome:
    """What became of one goal.

    Attributes
    ----------
    goal : str
        The goal as given.
    target_xy : (float, float) or None
        Where the robot drove to (map frame, metres); None if never resolved.
    reached : bool
    reason : str
        ``"reached"``, ``"unreachable: ..."``, ``"landmark not found"``, ``"timeout"``.
    time_s : float
        Simulated time when it was decided.
    final_distance_m : float
        True distance of the robot from ``target_xy`` at the end, metres.
    """

    goal: str
    target_xy: tuple[float, float] | None
    reached: bool
    reason: str
    time_s: float
    final_distance_m: float = float("nan")


@dataclass
class SimResult:
    """A finished run.

    Attributes
    ----------
    world : str
    task : str
    seed : int
    sim_time_s : float
        Simulated seconds.
    wall_time_s : float
        Real seconds the loop took.
    stamps : (N,) float ndarray
        Times of the LIDAR scans, seconds.
    truth, odometry, estimate : (N, 3) float ndarray
        True, wheel-odometry and SLAM poses ``(x, y, theta)`` at ``stamps`` in the
        world (= map) frame.
    status : str
        How the task ended.
    messages : list of str
        Notes (landmarks off, unreachable goals, ...).
    goals : list of GoalOutcome
    slam : Slam or None
    keyframe_truth : (K, 3) float ndarray
        True poses at the SLAM's keyframes.
    landmark_observations : int
        Camera landmark observations made.
    camera_frames : int
    path : (M, 2) float ndarray or None
        The last planned path.
    plan : FloorPlan
    spawn : (float, float, float)
    """

    world: str
    task: str
    seed: int
    sim_time_s: float
    wall_time_s: float
    stamps: np.ndarray
    truth: np.ndarray
    odometry: np.ndarray
    estimate: np.ndarray
    status: str
    messages: list[str]
    goals: list[GoalOutcome]
    slam: Any
    keyframe_truth: np.ndarray
    landmark_observations: int
    camera_frames: int
    path: np.ndarray | None
    plan: FloorPlan
    spawn: tuple[float, float, float]

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per real second."""
        return self.sim_time_s / max(self.wall_time_s, 1e-9)

    @property
    def grid(self) -> Any:
        return None if self.slam is None else self.slam.grid

    def landmark_map(self) -> list[dict[str, Any]]:
        """Mapped landmarks as ``{"id", "kind", "text", "x", "y", "n_observations"}``."""
        if self.slam is None:
            return []
        return [{"id": int(lm.id), "kind": lm.kind, "text": lm.text,
                 "x": float(lm.position[0]), "y": float(lm.position[1]),
                 "n_observations": int(lm.n_observations)} for lm in self.slam.landmarks()]

    def loop_closures(self) -> list[dict[str, Any]]:
        """Loop closures as dicts with the optimised relative pose of ``i`` seen from ``j``."""
        if self.slam is None:
            return []
        poses = self.slam.keyframe_poses()
        out = []
        for c in self.slam.loop_closures:
            d = {k: v for k, v in asdict(c).items()}
            if 0 <= c.i < len(poses) and 0 <= c.j < len(poses):
                d["relative"] = compose(inverse(poses[c.j]), poses[c.i]).tolist()
            # judged in the j -> i direction
            d["i"], d["j"] = c.j, c.i
            out.append(d)
        return out

    def metrics(self) -> dict[str, Any]:
        """ATE/RPE (SLAM and odometry), map quality, loop closures, goals, speed."""
        from sim2d.sim_metrics import ate, loop_closure_metrics, rpe

        out: dict[str, Any] = {
            "world": self.world, "task": self.task, "seed": self.seed,
            "sim_time_s": round(self.sim_time_s, 3), "wall_time_s": round(self.wall_time_s, 3),
            "realtime_factor": round(self.realtime_factor, 2), "status": self.status,
            "distance_m": float(np.hypot(*np.diff(self.truth[:, :2], axis=0).T).sum())
            if len(self.truth) > 1 else 0.0,
        }
        if len(self.truth):
            e = ate(self.estimate, self.truth)
            o = ate(self.odometry, self.truth)
            delta = max(1, int(round(self.scan_rate_hz)))
            r = rpe(self.estimate, self.truth, delta=delta)
            ro = rpe(self.odometry, self.truth, delta=delta)
            out["ate"] = asdict(e)
            out["ate_odometry"] = asdict(o)
            out["ate_ratio_odometry_over_slam"] = (o.rmse_m / e.rmse_m if e.rmse_m > 0
                                                   else float("inf"))
            out["rpe_1s"] = asdict(r)
            out["rpe_1s_odometry"] = asdict(ro)
        if self.slam is not None:
            out["map"] = self.map_metrics()
            lc = loop_closure_metrics(self.loop_closures(), self.keyframe_truth)
            out["loop_closures"] = asdict(lc)
            out["landmarks_mapped"] = len(self.slam.landmarks())
        out["landmark_observations"] = self.landmark_observations
        out["camera_frames"] = self.camera_frames
        out["goals"] = [asdict(g) for g in self.goals]
        out["goals_reached"] = sum(g.reached for g in self.goals)
        out["messages"] = list(self.messages)
        return out

    scan_rate_hz: float = 5.0

    def map_metrics(self) -> dict[str, Any]:
        """Map quality (:func:`sim2d.sim_metrics.map_metrics`) against the observable free
        space (:func:`sim2d.sim_metrics.observable_free`), the map placed in the world by
        the same rigid SE(2) alignment of the estimated trajectory to the true one that
        the ATE uses (Sturm et al. 2012): the SLAM fixes its frame only by the spawn pose,
        and a small heading error there turns the whole map; ``unaligned`` holds the
        figures in the SLAM's own map frame (= the world frame when nothing drifted)."""
        from sim2d.sim_metrics import map_metrics, observable_free_cached, trajectory_alignment

        world = World(self.plan)
        g = self.slam.grid
        truth = world.ground_truth_grid(resolution_m=g.resolution_m)
        seen = observable_free_cached(truth, world.edges, self.spawn[:2])
        frame = (0.0, 0.0, 0.0)
        if len(self.truth):
            frame = tuple(float(v) for v in trajectory_alignment(self.estimate, self.truth))
        kw = dict(start_xy=self.spawn[:2], observable=seen)
        p = g.probabilities()
        out = asdict(map_metrics(p, tuple(g.origin_xy), g.resolution_m, truth, frame=frame,
                                 **kw))
        out["alignment"] = list(frame)
        out["unaligned"] = asdict(map_metrics(p, tuple(g.origin_xy), g.resolution_m, truth,
                                              **kw))
        out["spawn"] = list(self.spawn)
        out["timeline"] = self.coverage_timeline(truth=truth, observable=seen, frame=frame)
        return out

    def coverage_timeline(self, *, step_s: float = 30.0, truth: Any = None,
                          observable: np.ndarray | None = None,
                          frame: Sequence[float] = (0.0, 0.0, 0.0)) -> list[list[float]]:
        """How the map grew: ``[t_s, coverage, iou]`` every ``step_s`` simulated seconds.

        The map at time ``t`` is rebuilt from the keyframes taken until ``t``, at their
        final (optimised) poses -- the map as the robot would have had it with every
        later loop closure already known -- and scored as :meth:`map_metrics` scores
        the final one. It shows whether the time budget was spent well: a flat
        stretch is time that added nothing to the map.
        """
        from sim2d.sim_metrics import map_metrics, observable_free_cached
        from sim2d.slam.grid import OccupancyGrid

        if self.slam is None or not self.slam.keyframes:
            return []
        if step_s <= 0:
            raise WorkbenchError(f"coverage_timeline: `step_s` must be > 0, got {step_s}")
        g = self.slam.grid
        if truth is None:
            world = World(self.plan)
            truth = world.ground_truth_grid(resolution_m=g.resolution_m)
            observable = observable_free_cached(truth, world.edges, self.spawn[:2])
        grid = OccupancyGrid(resolution_m=g.resolution_m, origin_xy=tuple(g.origin_xy),
                             shape=g.shape, growable=False, sensor_model=g.sensor_model)
        kfs = self.slam.keyframes
        poses = [np.asarray(self.slam.graph.nodes[kf.index], dtype=float) for kf in kfs]
        out: list[list[float]] = []
        k = 0
        for t in np.arange(step_s, self.sim_time_s + step_s, step_s):
            t = min(float(t), self.sim_time_s)
            while k < len(kfs) and kfs[k].scan.stamp_s <= t + 1e-9:
                grid.update(poses[k], kfs[k].scan)
                k += 1
            m = map_metrics(grid.probabilities(), tuple(grid.origin_xy), grid.resolution_m,
                            truth, start_xy=self.spawn[:2], frame=frame, observable=observable)
            out.append([round(t, 1), round(m.coverage, 4), round(m.iou, 4)])
        return out


# ---------------------------------------------------------------------------- goals
_XY = re.compile(r"^\s*\(?\s*(-?\d+(?:\.\d*)?)\s*[, ]\s*(-?\d+(?:\.\d*)?)\s*\)?\s*$")


def parse_goal(goal: str | Sequence[float]) -> tuple[str, Any]:
    """Parse a goal: ``("xy", (x, y))`` or ``("landmark", {"text": ..., "kind": ...})``.

    Examples
    --------
    >>> parse_goal("3.5, -1")
    ('xy', (3.5, -1.0))
    >>> parse_goal("the door with plate 'Room 3'")
    ('landmark', {'text': 'Room 3', 'kind': 'door'})
    >>> parse_goal("Kitchen")
    ('landmark', {'text': 'Kitchen', 'kind': None})
    """
    if not isinstance(goal, str):
        xy = tuple(float(v) for v in goal)
        if len(xy) != 2 or not all(np.isfinite(xy)):
            raise WorkbenchError(f"goal must be (x, y) in metres, got {goal!r}")
        return "xy", xy
    m = _XY.match(goal)
    if m:
        return "xy", (float(m.group(1)), float(m.group(2)))
    q = re.search(r"['\"]([^'\"]+)['\"]", goal)
    text = (q.group(1) if q else goal).strip()
    if not text:
        raise WorkbenchError(f"goal {goal!r} is empty; give 'x,y' or a plate text")
    kind = None
    for k in ("door", "plate", "sign"):
        if q and re.search(rf"\b{k}\b", goal[:q.start()], re.IGNORECASE):
            kind = k
            break
    return "landmark", {"text": text, "kind": kind}


# ---------------------------------------------------------------------------- control
class _Wander:
    """Reactive wandering: go ahead, turn towards the most open side when blocked."""

    done = False
    status = "wandering"

    def __init__(self, rng: np.random.Generator) -> None:
        self.turn = 1.0
        self.rng = rng

    def control(self, t: float, pose: np.ndarray, scan: LaserScan) -> tuple[float, float]:
        r = np.where(np.isfinite(scan.ranges), scan.ranges, scan.range_max)
        r = np.where(np.isnan(scan.ranges), scan.range_min, r)
        a = wrap_angle(scan.angles)
        front = r[np.abs(a) < np.deg2rad(30)]
        left = r[(a > np.deg2rad(20)) & (a < np.deg2rad(90))].mean()
        right = r[(a < -np.deg2rad(20)) & (a > -np.deg2rad(90))].mean()
        if front.min() < 0.45:
            self.turn = 1.0 if left >= right else -1.0
            return 0.0, 1.5 * self.turn
        w = float(np.clip(0.8 * (left - right), -0.8, 0.8))
        v = float(np.clip(0.22 * (front.min() - 0.35) / 0.6, 0.05, 0.22))
        return v, w


def parse_route(route: str | Sequence[Sequence[float]]) -> list[tuple[float, float]]:
    """Waypoints of a patrol route: ``"x,y; x,y; ..."`` or a sequence of ``(x, y)``, metres.

    Examples
    --------
    >>> parse_route("18.9,1; 18.9,11")
    [(18.9, 1.0), (18.9, 11.0)]
    """
    items = [w for w in route.split(";") if w.strip()] if isinstance(route, str) else route
    out = []
    for w in items:
        kind, xy = parse_goal(w) if isinstance(w, str) else ("xy", parse_goal(w)[1])
        if kind != "xy":
            raise WorkbenchError(f"patrol route waypoint {w!r} must be 'x,y' in metres "
                                 "(route: 'x,y; x,y; ...')")
        out.append((float(xy[0]), float(xy[1])))
    if len(out) < 2:
        raise WorkbenchError(f"a patrol route needs at least two waypoints, got {route!r}")
    return out


class _Patrol:
    """Drive a route of waypoints, lap after lap: the revisits of loop closure (thesis 6.4).

    A security or delivery robot drives the same corridors again and again; the second
    lap sees the landmarks of the first from the same side, which is when a robot can
    recognise them. Each waypoint is planned to on the SLAM map (unknown space allowed)
    with the :class:`sim2d.navigation.Navigator`; a waypoint it cannot reach or fails
    on is skipped (counted in :attr:`skipped`). Ends ``"patrolled"`` after ``laps``
    laps and the return to the first waypoint.
    """

    LEG_STEP_M = 2.0
    RETRIES = 25

    def __init__(self, run: _Loop, route: list[tuple[float, float]], laps: int) -> None:
        from sim2d import navigation

        o = run.options
        dwa = navigation.DWAOptions(controller_frequency_hz=o.lidar.rate_hz, vx_samples=11,
                                    vth_samples=21, lookahead_m=0.5, xy_goal_tolerance_m=0.05,
                                    min_vel_x=0.0)
        self.nav = navigation.Navigator(navigation.NavigatorOptions(
            goal_tolerance_m=max(o.goal_tolerance_m, 0.5), dwa=dwa,
            plan=navigation.PlanOptions(allow_unknown=True)))
        self.run = run
        corners = [np.asarray(run.spawn[:2], dtype=float)] + [
            np.asarray(w, dtype=float) for w in route] * int(laps) + [
            np.asarray(route[0], dtype=float)]
        # waypoints every <= 2 m along the legs: each lies within the LIDAR's reach of
        # mapped space, so the planner has a map to plan on
        self.route = [corners[0]]
        for a, b in zip(corners[:-1], corners[1:]):
            n = max(1, int(np.ceil(np.hypot(*(b - a)) / self.LEG_STEP_M)))
            self.route += [a + (b - a) * (i / n) for i in range(1, n + 1)]
        self.k = -1
        self.skipped = 0
        self.retries = 0
        self.done = False
        self.status = "patrolling"

    def control(self, t: float, pose: np.ndarray, scan: LaserScan) -> tuple[float, float]:
        if self.done:
            return 0.0, 0.0
        st = self.nav.status if self.k >= 0 else "reached"
        if st in ("unreachable", "failed") and self.retries < self.RETRIES:
            self.retries += 1            # the map may not reach it yet: turn and retry
            self.nav.set_goal(self.route[self.k])
            return 0.0, 0.5
        if st in ("reached", "unreachable", "failed"):
            self.skipped += st != "reached"
            self.retries = 0
            self.k += 1
            if self.k >= len(self.route):
                self.done, self.status = True, "patrolled"
                self.run.base.stop()
                return 0.0, 0.0
            self.nav.set_goal(self.route[self.k])
        cmd = self.nav.step(pose, self.run.velocity(), self.run.slam.grid,
                            _scan_world_points(pose, scan), time_s=t)
        self.run.path = cmd.path
        self.status = f"patrolling: waypoint {self.k + 1} of {len(self.route)}"
        return float(cmd.v), float(cmd.w)


class _Navigate:
    """Exploration or a goal, driven by :class:`sim2d.navigation.Navigator`.

    The robot first turns once in place to map its surroundings. For ``explore``
    the target is then the reachable frontier with the best information gain per
    weighted metre of planned travel (:func:`sim2d.navigation.score_frontiers`) not
    yet given up; a frontier that proves unreachable, on which the navigator fails,
    that stays a frontier once reached, or that takes much longer than its travel
    time, is blacklisted, and frontiers are recomputed every ``replan_s``. When none
    is left, the robot returns to its spawn point (``RunOptions.return_home``).
    For ``goto`` the goal is planned through known and unknown space; while the
    planner cannot reach it (the goal lies beyond the map, or behind unexplored
    walls) the robot explores the frontier nearest to the goal and retries. The goal
    is *unreachable* -- the robot stops and says why -- when it lies in a mapped
    obstacle, or when no frontier is left and there is still no path.
    """

    SPIN_RADPS = 1.0
    FRONTIER_TIMEOUT_S = 60.0

    def __init__(self, run: _Loop, task: str, goal: str | None) -> None:
        from sim2d import navigation

        self.nav = navigation
        self.run = run
        self.task = task
        self.goal = goal
        self.goal_kind, self.goal_value = parse_goal(goal) if goal is not None else ("", None)
        o = run.options
        # the DWA runs at the scan rate; a coarser window (11 x 21 samples instead of
        # 20 x 40), forward speeds only (the recovery backs off) and a shorter look-ahead
        # keep it fast and close to the path in doors
        dwa = navigation.DWAOptions(controller_frequency_hz=o.lidar.rate_hz, vx_samples=11,
                                    vth_samples=21, lookahead_m=0.5, xy_goal_tolerance_m=0.05,
                                    min_vel_x=0.0)
        nav_opts = navigation.NavigatorOptions(goal_tolerance_m=o.goal_tolerance_m,
                                               landmark_standoff_m=o.landmark_standoff_m,
                                               dwa=dwa)
        self.explorer = navigation.Navigator(
            replace(nav_opts, plan=navigation.PlanOptions(goal_tolerance_m=0.4)))
        self.driver = navigation.Navigator(
            replace(nav_opts, plan=navigation.PlanOptions(allow_unknown=True)))
        self.done = False
        self.status = "running"
        self.target: np.ndarray | None = None   # current frontier
        self.goal_xy: np.ndarray | None = None  # resolved goal
        self.mode = "spin"
        self.spun = 0.0
        self.last_theta: float | None = None
        self.blacklist: list[np.ndarray] = []
        self.revisited: list[np.ndarray] = []
        self.revisit_done = False
        self.revisit_checked_t = -1e9
        self.outcome: GoalOutcome | None = None
        self.last_frontier_t = -1e9
        self.frontier_options = navigation.FrontierOptions(min_size_cells=8, approach_m=0.4)
        self.frontier_scored: list[Any] = []
        self.frontier_cells = np.zeros((0, 2))
        self.target_timeout_s = self.FRONTIER_TIMEOUT_S
        self.target_t = 0.0
        self.retry_goal_t = -1e9

    def _goal_target(self) -> np.ndarray | None:
        if self.task != "goto":
            return None
        if self.goal_kind == "xy":
            return np.asarray(self.goal_value, dtype=float)
        lm = self.run.find_landmark(self.goal_value["text"], self.goal_value["kind"])
        return None if lm is None else self.run.standoff(lm)

    def _frontiers(self, t: float, pose: np.ndarray, *, max_age_s: float | None = None) -> list:
        """Reachable frontiers priced from ``pose`` (:func:`sim2d.navigation.score_frontiers`),
        recomputed when older than ``max_age_s`` (default ``replan_s``)."""
        age = self.run.options.replan_s if max_age_s is None else max_age_s
        if t - self.last_frontier_t >= age:
            self.last_frontier_t = t
            # cells neither confidently free nor occupied count as unknown: otherwise
            # a band of weak evidence at the end of the beams hides the frontier
            grid = self.run.slam.grid
            fgrid = grid.copy()
            fgrid.log_odds[~(fgrid.free() | fgrid.occupied())] = 0.0
            o = self.explorer.options
            cm = self.nav.Costmap.from_grid(grid, inflation_radius_m=o.inflation_radius_m,
                                            cost_scaling_factor=o.cost_scaling_factor,
                                            robot_radius_m=o.robot_radius_m)
            fr = self.nav.score_frontiers(grid, cm, pose[:2], frontier_grid=fgrid,
                                          blacklist=self.blacklist, options=self.frontier_options)
            self.frontier_scored = fr
            self.frontier_cells = (np.vstack([grid.cell_to_world(f.frontier.cells) for f in fr])
                                   if fr else np.zeros((0, 2)))
        return self.frontier_scored

    def _still_frontier(self, xy: np.ndarray, t: float, pose: np.ndarray) -> bool:
        """True if a reachable frontier cell lies within 0.5 m of ``xy`` (still useful)."""
        self._frontiers(t, pose)
        cells = self.frontier_cells
        return bool(len(cells)) and float(np.min(np.hypot(*(cells - xy).T))) < 0.5

    def _pick_frontier(self, pose: np.ndarray, t: float,
                       towards: np.ndarray | None = None) -> np.ndarray | None:
        r = self.frontier_options.blacklist_radius_m
        cands = [f for f in self._frontiers(t, pose, max_age_s=1.0)
                 if all(np.hypot(*(f.target_xy - b)) > r for b in self.blacklist)]
        if not cands:
            return None
        if towards is not None:
            best = min(cands, key=lambda f: float(np.hypot(*(f.target_xy - towards))))
        else:
            # utility: frontier length per metre of planned travel (score_frontiers)
            best = max(cands, key=lambda f: f.utility)
        # give up a frontier that takes much longer than driving there at full speed
        self.target_timeout_s = min(self.FRONTIER_TIMEOUT_S,
                                    15.0 + 2.0 * best.cost_m / self.explorer.options.dwa.max_vel_x)
        return np.asarray(best.target_xy, dtype=float).copy()

    def _goal_in_mapped_obstacle(self, goal: np.ndarray) -> bool:
        g = self.run.slam.grid
        rc = g.world_to_cell(goal)
        if not bool(g.contains(rc)):
            return False
        cm = self.driver.costmap
        if cm is None:
            return False
        return bool(cm.cost_at(goal) >= self.nav.INSCRIBED) and not bool(g.unknown()[rc[0],
                                                                                       rc[1]])

    def _explore_step(self, pose: np.ndarray, t: float, scan: LaserScan,
                      towards: np.ndarray | None) -> tuple[float, float] | None:
        """One exploration tick; None when no frontier is left."""
        nav = self.explorer
        frontier_ok = self.target is not None and self._still_frontier(self.target, t, pose)
        overdue = t - self.target_t > self.target_timeout_s
        if (self.target is None or nav.status not in ("active", "recovering") or overdue
                or not frontier_ok or np.hypot(*(self.target - pose[:2])) < 0.5):
            if self.target is not None and (nav.status in ("unreachable", "failed") or overdue
                                            or np.hypot(*(self.target - pose[:2])) < 0.5):
                # given up, or visited: a frontier that stays one after a visit lies
                # where the LIDAR cannot see (behind furniture, below range_min)
                self.blacklist.append(self.target.copy())
            self.target = self._pick_frontier(pose, t, towards)
            if self.target is None:
                return None
            self.target_t = t
            nav.set_goal(self.target)
        cmd = nav.step(pose, self.run.velocity(), self.run.slam.grid,
                       _scan_world_points(pose, scan), time_s=t)
        self.run.path = cmd.path
        return float(cmd.v), float(cmd.w)

    def control(self, t: float, pose: np.ndarray, scan: LaserScan) -> tuple[float, float]:
        if self.done:
            return 0.0, 0.0
        if self.mode == "spin":
            if self.last_theta is not None:
                self.spun += abs(float(wrap_angle(pose[2] - self.last_theta)))
            self.last_theta = float(pose[2])
            if self.spun < 2 * np.pi:
                return 0.0, self.SPIN_RADPS
            self.mode = "explore"
        goal = self._goal_target()
        if goal is not None and (self.goal_xy is None or np.hypot(*(goal - self.goal_xy)) > 0.3):
            self.goal_xy = goal
            self.driver.set_goal(goal)
            self.mode = "goal"
        if self.mode == "goal":
            cmd = self.driver.step(pose, self.run.velocity(), self.run.slam.grid,
                                   _scan_world_points(pose, scan), time_s=t)
            self.run.path = cmd.path
            if cmd.status == "reached":
                self._finish(t, True, "reached", self.goal_xy)
                return 0.0, 0.0
            if cmd.status not in ("unreachable", "failed"):
                return float(cmd.v), float(cmd.w)
            if self._goal_in_mapped_obstacle(self.goal_xy):
                self._finish(t, False, f"unreachable: {cmd.reason}", self.goal_xy)
                return 0.0, 0.0
            self.mode, self.retry_goal_t = "explore", t
            self.target = None
        # explore: for its own sake, or towards a goal the planner cannot reach yet
        towards = self.goal_xy
        if towards is not None and t - self.retry_goal_t >= 4 * self.run.options.replan_s:
            self.retry_goal_t = t
            self.driver.set_goal(towards)
            self.mode = "goal"
            return 0.0, 0.0
        out = self._explore_step(pose, t, scan, towards)
        if out is not None:
            if self.mode in ("home", "revisit", "revisited"):  # a frontier (re)appeared
                self.mode = "explore"
                self.status = "running"
                self.revisit_done = False
            return out
        if self.task == "explore":
            if self.run.options.active_loop_closure:
                out = self._revisit(pose, t, scan)
                if out is not None:
                    return out
            return self._return_home(pose, t, scan)
        elif self.goal_xy is not None:
            self._finish(t, False, "unreachable: no path, and no frontier left to explore",
                         self.goal_xy)
        else:
            self._finish(t, False, "landmark not found: map explored", None)
        return 0.0, 0.0

    REVISIT_AHEAD_M = (2.0, 4.0)

    def _revisit_target(self) -> np.ndarray | None:
        """Where to close a loop: on the old pass of the oldest unjoined place
        (:meth:`sim2d.slam.Slam.unclosed_loops`), the keyframe 2-4 m further along
        that pass with the most constraining scan (a corner, a door frame), so that
        the robot drives the old pass the way it was driven and the keyframes on
        the way are matched against it; away from the targets already tried. None
        when every loop is joined."""
        from sim2d.slam.scan_matching import scan_constraint

        slam = self.run.slam
        o = self.run.options
        loops = slam.unclosed_loops(min_graph_distance_m=o.loop_revisit_graph_m)
        poses = slam.keyframe_poses()
        kfs = slam.keyframes
        lo, hi = self.REVISIT_AHEAD_M
        for lp in loops:
            t_j = kfs[lp.j].travelled_m
            ahead = [k for k in range(lp.j, lp.i)
                     if lo <= kfs[k].travelled_m - t_j <= hi
                     and all(np.hypot(*(poses[k, :2] - b)) >= 1.5 for b in self.revisited)]
            if not ahead:
                continue
            best = max(ahead, key=lambda k: scan_constraint(kfs[k].scan.points()))
            return poses[best, :2].copy()
        return None

    def _revisit(self, pose: np.ndarray, t: float, scan: LaserScan) -> tuple[float, float] | None:
        """No frontier left: drive to the places where the map has an unjoined loop
        (``RunOptions.active_loop_closure``); None when there is none (left)."""
        nav = self.explorer
        # nothing to revisit: look again every replan_s (new keyframes on the way home
        # can meet an old pass), not on every tick
        if self.revisit_done and t - self.revisit_checked_t < self.run.options.replan_s:
            return None
        for _ in range(2):
            if self.mode == "revisit":
                overdue = t - self.target_t > self.target_timeout_s
                if nav.status in ("active", "recovering") and not overdue:
                    cmd = nav.step(pose, self.run.velocity(), self.run.slam.grid,
                                   _scan_world_points(pose, scan), time_s=t)
                    self.run.path = cmd.path
                    if cmd.status in ("active", "recovering"):
                        return float(cmd.v), float(cmd.w)
                self.mode = "revisited"
            target = (None if len(self.revisited) >= self.run.options.max_loop_revisits
                      else self._revisit_target())
            if target is None:
                self.revisit_done, self.revisit_checked_t = True, t
                return None
            self.revisit_done = False
            self.revisited.append(target)
            self.mode, self.target_t = "revisit", t
            cost = float(np.hypot(*(target - pose[:2])))
            self.target_timeout_s = min(self.FRONTIER_TIMEOUT_S,
                                        15.0 + 3.0 * cost / nav.options.dwa.max_vel_x)
            nav.set_goal(target)
            self.status = "closing loops"
        return None

    def _return_home(self, pose: np.ndarray, t: float, scan: LaserScan) -> tuple[float, float]:
        """No frontier left: drive back to the spawn point (``RunOptions.return_home``),
        re-observing the map on the way (the revisits give loop closures), then stop
        with the status "explored"."""
        nav = self.explorer
        if not self.run.options.return_home:
            self.status, self.done = "explored", True
            return 0.0, 0.0
        if self.mode != "home":
            self.mode = "home"
            nav.set_goal(np.asarray(self.run.spawn[:2], dtype=float))
            self.status = "returning home"
        cmd = nav.step(pose, self.run.velocity(), self.run.slam.grid,
                       _scan_world_points(pose, scan), time_s=t)
        self.run.path = cmd.path
        if cmd.status in ("active", "recovering"):
            return float(cmd.v), float(cmd.w)
        self.status, self.done = "explored", True
        if cmd.status != "reached":
            self.run.messages.append(f"explored; return home {cmd.status}: {cmd.reason}")
        return 0.0, 0.0

    def _finish(self, t: float, reached: bool, reason: str, target: np.ndarray | None) -> None:
        self.done = True
        self.status = "goal reached" if reached else reason
        tx = None if target is None else (float(target[0]), float(target[1]))
        self.outcome = GoalOutcome(str(self.goal), tx, reached, reason, t)
        self.run.base.stop()


def _scan_world_points(pose: np.ndarray, scan: LaserScan, *,
                       max_range_m: float = 1.2) -> np.ndarray:
    """Scan returns within ``max_range_m`` in the map frame (the local planner's obstacles;
    farther points cannot be reached within its horizon)."""
    pts = scan.points()
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) <= max_range_m]
    c, s = np.cos(pose[2]), np.sin(pose[2])
    return pts @ np.array([[c, s], [-s, c]]) + pose[:2]


class _Loop:
    """State of one run (internal)."""

    def __init__(self, plan: FloorPlan, options: RunOptions, seed: int,
                 detector: Any | None) -> None:
        from workbench.scene.worlds import SPAWNS

        self.plan = plan
        self.options = options
        self.messages: list[str] = []
        ss = np.random.SeedSequence(seed)
        r_odom, r_lidar, r_task = (np.random.default_rng(s) for s in ss.spawn(3))
        self.world = World(plan)
        spawn = options.spawn or SPAWNS.get(plan.name)
        if spawn is None:
            raise WorkbenchError(f"world {plan.name!r} has no default spawn pose; pass "
                                 "spawn=(x, y, yaw) (CLI: --spawn X,Y,YAW)")
        self.spawn = tuple(float(v) for v in spawn)
        self.base = SimBase(self.world, self.spawn, noise=options.odometry_noise, rng=r_odom,
                            dt_s=1.0 / options.physics_hz)
        self.lidar = Lidar(self.world.edges, options=options.lidar, rng=r_lidar,
                           closed_polygons=True)
        self.rng_task = r_task
        self.slam = None
        if options.slam:
            from sim2d.slam import Slam

            self.slam = Slam(options.slam_options)
        self.camera = None
        self.landmark_camera = None
        if options.camera.rate_hz > 0:
            from sim2d.camera import SimCamera
            from sim2d.landmarks_camera import LandmarkCamera

            self.camera = SimCamera(plan, options=options.camera)
            cam = self.camera.camera
            if detector == "oracle":
                from sim2d.landmarks_camera import OracleDetector

                detector = OracleDetector(self.camera)
            self.landmark_camera = LandmarkCamera(cam.fx, cam.cx, detector=detector,
                                                  options=options.landmarks)
            if not self.landmark_camera.enabled:
                self.messages.append(self.landmark_camera.message)
        self.path: np.ndarray | None = None
        self.last_image: np.ndarray | None = None
        self.last_boxes: list[Any] = []

    def velocity(self) -> tuple[float, float]:
        """``(v, w)`` from the wheel odometry (what the real robot knows)."""
        o = self.base.odometry()
        return (o.v_mps, o.w_radps)

    def find_landmark(self, text: str, kind: str | None) -> Any:
        if self.slam is None:
            return None
        from sim2d.slam import normalize_text

        want = normalize_text(text)
        for lm in self.slam.landmarks():
            if lm.text is not None and normalize_text(lm.text) == want:
                return lm
        return None

    def standoff(self, lm: Any) -> np.ndarray:
        """A free point about ``landmark_standoff_m`` from the landmark, towards where it
        was seen from.

        The straight standoff can fall on an obstacle (an open door leaf beside a
        plate, furniture): then the nearest candidate at 0.6-1.4 x the distance and up
        to +-40 degrees off the viewing direction that has no mapped obstacle within
        0.3 m (robot radius plus margin) is used.
        """
        p = np.asarray(lm.position, dtype=float)
        d = np.asarray(lm.observer_xy, dtype=float) - p
        n = float(np.hypot(*d))
        if n < 1e-6:
            return p
        r0 = min(self.options.landmark_standoff_m, n)
        a0 = float(np.arctan2(d[1], d[0]))
        grid = None if self.slam is None else self.slam.grid
        first = p + d / n * r0
        if grid is None:
            return first
        occ = grid.occupied()
        reach = int(np.ceil(0.3 / grid.resolution_m))
        for scale in (1.0, 1.25, 0.75, 1.5, 0.6, 1.75):
            for da in (0.0, 0.35, -0.35, 0.7, -0.7):
                q = p + r0 * scale * np.array([np.cos(a0 + da), np.sin(a0 + da)])
                r, c = (int(v) for v in grid.world_to_cell(q))
                if not bool(grid.contains(np.array([r, c]))):
                    continue
                win = occ[max(r - reach, 0):r + reach + 1, max(c - reach, 0):c + reach + 1]
                if not win.any():
                    return q
        return first


def run(world: str | FloorPlan, task: str = "explore", seconds: float = 60.0, seed: int = 0,
        *, goal: str | Sequence[float] | None = None, options: RunOptions | None = None,
        detector: Any | None = None, on_scan: Any | None = None) -> SimResult:
    """Run the simulated TurtleBot3 headless, faster than real time.

    Parameters
    ----------
    world : str or FloorPlan
        A built-in world name (``house``, ``corridor-loop``, ``turtlebot3-world``),
        a floor plan JSON path, or a plan.
    task : {"explore", "goto", "wander"}
    seconds : float
        Simulated time limit, seconds.
    seed : int
        Seeds the odometry and LIDAR noise; the same seed gives the same trajectory.
    goal : str or (x, y), optional
        For ``goto``: ``"x,y"`` in map metres or a plate text (see :func:`parse_goal`).
    options : RunOptions, optional
    detector : object or "oracle", optional
        A detector with ``detect(image) -> boxes`` for the camera landmarks (default:
        :func:`workbench.acf.load_detector`; if none is found, landmarks are off with
        a message in :attr:`SimResult.messages`). ``"oracle"`` uses the renderer's
        ground-truth boxes (:class:`~sim2d.landmarks_camera.OracleDetector`).
    on_scan : callable, optional
        Called as ``on_scan(loop_state, t, true_pose, estimate, scan)`` after each scan
        (e.g. to update a 3D overlay).

    Returns
    -------
    SimResult

    Examples
    --------
    >>> res = run("turtlebot3-world", "wander", seconds=2.0, seed=1,
    ...           options=RunOptions(slam=False))
    >>> res.truth.shape, res.status
    ((10, 3), 'wandering')
    """
    from workbench.scene.worlds import world as load_world

    if task not in TASKS:
        raise WorkbenchError(f"unknown task {task!r}; expected one of {TASKS}")
    if not (np.isfinite(seconds) and seconds > 0):
        raise WorkbenchError(f"seconds must be > 0, got {seconds}")
    if task == "goto" and goal is None:
        raise WorkbenchError("task 'goto' needs a goal: 'x,y' in metres or a plate text")
    options = options or RunOptions()
    plan = world if isinstance(world, FloorPlan) else load_world(str(world))
    if task in ("explore", "goto", "patrol") and not options.slam:
        raise WorkbenchError(f"task {task!r} plans on the SLAM map; run with slam=True")
    loop = _Loop(plan, options, int(seed), detector)
    if task == "goto":
        kind, value = parse_goal(goal)
        if kind == "landmark" and loop.landmark_camera is None:
            raise WorkbenchError(f"goal {goal!r} is a landmark; turn the camera on "
                                 "(CameraOptions(rate_hz=5), CLI: --camera-hz 5)")
    ctrl: Any = _Wander(loop.rng_task) if task == "wander" else _Navigate(loop, task, goal
                                                                          if goal is None
                                                                          else str(goal))
    if task == "goto" and not isinstance(goal, str):
        ctrl = _Navigate(loop, task, f"{float(goal[0])},{float(goal[1])}")
    if task == "patrol":
        from workbench.scene.worlds import ROUTES

        if goal is None and plan.name not in ROUTES:
            raise WorkbenchError(f"task 'patrol' needs a route for world {plan.name!r}: "
                                 "goal='x,y; x,y; ...' (CLI: --goal)")
        ctrl = _Patrol(loop, parse_route(goal) if goal is not None else ROUTES[plan.name],
                       options.patrol_laps)
    base, lidar = loop.base, loop.lidar
    steps_per_scan = max(1, int(round(options.physics_hz / options.lidar.rate_hz)))
    cam_every = (max(1, int(round(options.lidar.rate_hz / options.camera.rate_hz)))
                 if loop.camera is not None else 0)
    n_steps = int(round(seconds * options.physics_hz))
    stamps, truth, odo, est = [], [], [], []
    kf_truth: list[tuple[float, float, float]] = []
    n_obs = n_frames = 0
    spawn = np.asarray(loop.spawn)
    t0 = time.perf_counter()
    scan_i = 0
    status = ctrl.status
    for step in range(1, n_steps + 1):
        base.step()
        if step % steps_per_scan:
            continue
        t = base.time_s
        true = base.true_pose()
        scan = lidar.scan(true, stamp_s=t)
        o = base.odometry()
        odom_w = compose(spawn, np.array([o.x_m, o.y_m, o.theta_rad]))
        obs: list[Any] = []
        if cam_every and scan_i % cam_every == 0:
            image = loop.camera.capture(true)
            n_frames += 1
            loop.last_image = image
            if loop.landmark_camera.enabled:
                boxes = loop.landmark_camera.detect(image, stamp_s=t)
                loop.last_boxes = boxes
                obs = loop.landmark_camera.observe(image, scan, stamp_s=t, boxes=boxes)
                n_obs += len(obs)
        scan_i += 1
        if loop.slam is not None:
            n_kf = len(loop.slam.keyframes)
            e = np.asarray(loop.slam.update(odom_w, scan, obs), dtype=float)
            kf_truth.extend([true] * (len(loop.slam.keyframes) - n_kf))
        else:
            e = odom_w
        stamps.append(t)
        truth.append(true)
        odo.append(odom_w)
        est.append(e)
        if on_scan is not None:
            on_scan(loop, t, true, e, scan)
        v, w = ctrl.control(t, e, scan)
        base.drive(v, w)
        status = ctrl.status
        if ctrl.done and options.stop_when_done:
            break
    wall = time.perf_counter() - t0
    base.stop()
    goals: list[GoalOutcome] = []
    if task == "goto":
        gx = getattr(ctrl, "goal_xy", None)
        out = getattr(ctrl, "outcome", None) or GoalOutcome(
            str(goal), None if gx is None else (float(gx[0]), float(gx[1])), False,
            "timeout" if gx is not None else "timeout: landmark not found yet", base.time_s)
        if out.target_xy is not None:
            tp = base.true_pose()
            out.final_distance_m = float(np.hypot(tp[0] - out.target_xy[0],
                                                  tp[1] - out.target_xy[1]))
        goals.append(out)
        if not out.reached:
            loop.messages.append(f"goal {goal!r}: {out.reason}")
        status = "goal reached" if out.reached else out.reason
    elif task == "explore" and status == "running":
        status = "timeout"
    elif task == "explore" and status == "returning home":
        status = "timeout (explored, returning home)"
    elif task == "explore" and status == "closing loops":
        status = "timeout (explored, closing loops)"
    estimate = np.asarray(est).reshape(-1, 3)
    if loop.slam is not None and len(est):
        traj = np.asarray(loop.slam.trajectory(), dtype=float)
        if traj.shape == estimate.shape:
            estimate = traj  # optimised (smoothed) trajectory
    return SimResult(
        world=plan.name, task=task, seed=int(seed), sim_time_s=base.time_s, wall_time_s=wall,
        stamps=np.asarray(stamps), truth=np.asarray(truth).reshape(-1, 3),
        odometry=np.asarray(odo).reshape(-1, 3), estimate=estimate, status=status,
        messages=loop.messages, goals=goals, slam=loop.slam,
        keyframe_truth=np.asarray(kf_truth).reshape(-1, 3), landmark_observations=n_obs,
        camera_frames=n_frames, path=loop.path, plan=plan, spawn=loop.spawn,
        scan_rate_hz=options.lidar.rate_hz)
