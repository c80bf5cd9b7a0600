"""Graph SLAM for the TurtleBot3: scan-to-map tracking, keyframes, verified loop closures.

Each :meth:`Slam.update` predicts the pose from wheel odometry, corrects it by
matching the scan against the map (:func:`~sim2d.slam.scan_matching.match_scan`),
and every ``keyframe_distance_m`` / ``keyframe_angle_rad`` of motion adds a
keyframe to an SE(2) pose graph and its scan to the occupancy grid. Loop closures
come from two sources, and both must pass strict tests because a wrong closure
bends the whole map (worse than no closure):

* **scan**: the new keyframe's scan is matched, with a wide window, against a
  submap of an old keyframe that is near in the current estimate but far along
  the path; accepted only for a high score, most points on the map, a small
  covariance (a featureless corridor is rejected: it does not fix motion
  along itself) and a correction within the drift the travelled distance allows.
* **landmark**: a door, plate or sign with the identity (plate text or
  descriptor) of a landmark last seen long ago is a hypothesis; it needs a second
  agreeing observation, a correction within the drift gate, and a scan match
  against the first sighting's submap that passes the same test as above.

After an accepted closure the graph is optimised, the grid is rebuilt from the
optimised keyframes, and the trajectory and landmarks follow (they are stored
relative to keyframes).

References
----------
.. [1] G. Grisetti, R. Kümmerle, C. Stachniss, W. Burgard, "A tutorial on graph-based
   SLAM", IEEE ITS Magazine 2010.
.. [2] W. Hess, D. Kohler, H. Rapp, D. Andor, "Real-time loop closure in 2D LIDAR
   SLAM", ICRA 2016 (submaps, correlative matching for closures).
.. [3] E. Olson, "Recognizing places using spectrally clustered local matches",
   Robotics and Autonomous Systems 2009 (a wrong loop closure is catastrophic).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from sim2d.scan import LaserScan
from sim2d.slam.grid import OccupancyGrid
from sim2d.slam.landmarks import Landmark, LandmarkMap, LandmarkObservation
from sim2d.slam.pose_graph import OptimizeOptions, PoseGraph
from sim2d.slam.scan_matching import LikelihoodField, MatchOptions, MatchResult, match_scan
from sim2d.slam.se2 import compose, relative, transform_points, wrap_angle
from workbench.errors import WorkbenchError

__all__ = ["SlamOptions", "Slam", "LoopClosure", "Keyframe", "UnclosedLoop"]


@dataclass(frozen=True)
class SlamOptions:
    """Settings of :class:`Slam`; every length in metres, every angle in radians.

    Attributes
    ----------
    resolution_m : float
        Grid cell side (gmapping ``delta`` 0.05).
    keyframe_distance_m, keyframe_angle_rad : float
        Motion since the last keyframe that makes a new one (0.2 m, 0.2 rad).
    tracking : MatchOptions
        Scan-to-map window for every update.
    min_tracking_inliers : float
        Below this inlier fraction the match is ignored and odometry is used.
    tracking_range_margin_m : float
        Tracking ignores returns beyond ``range_max - tracking_range_margin_m``.
    motion_noise_m_per_m, motion_noise_rad_per_rad, motion_noise_rad_per_m : float
        Odometry noise growth (standard deviations) for the tracking filter.
    motion_noise_floor_m, motion_noise_floor_rad : float
        Per-update noise floor.
    match_covariance_scale : float
        Inflation of the scan matcher's covariance before it is fused with the
        odometry prediction (the matcher is overconfident). The fusion keeps
        odometry along directions the scan does not constrain (a corridor).
    match_sigma_floor_m, match_sigma_floor_rad : float
        Added to the match's standard deviations: its errors are systematic
        (map built from its own estimates), not independent per point. The heading
        floor is small (0.003 rad): a larger one makes the filter lean on the wheel
        odometry's heading, which drifts steadily (unequal wheel radii), and the
        estimate then lags the truth by a seed-dependent few tenths of a degree
        that every keyframe writes into the map (house seed 0, with per-face
        matching: ATE 0.037 m at 0.01 rad, 0.019 m at 0.003 rad;
        docs/slam_navigation.md).
    odometry_sigma_m, odometry_sigma_rad : float
        Standard deviation of the edge between consecutive keyframes.
    closure : MatchOptions
        Wide window for loop-closure matching (the translation window is the
        smallest a closure searches; see ``loop_max_window_m``).
    loop_max_window_m : float
        A scan closure searches a translation window of half-width
        ``clip(gate, closure.linear_window_m, loop_max_window_m)``: as wide as the
        drift gate allows, so a closure after a long loop (drift of a metre or more)
        is found where it lies rather than matched partially at the window's edge,
        capped to keep the search cheap and to bound the aliasing it admits.
    loop_search_radius_m : float
        Old keyframes nearer than this (in the current estimate) are candidates.
    loop_min_travel_m : float
        ... if at least this much path separates them from the new keyframe.
    loop_min_score, loop_min_inliers : float
        Acceptance: mean likelihood and inlier fraction of the closure match.
    loop_max_sigma_m : float
        Acceptance: largest positional standard deviation of the closure match.
    loop_min_constraint : float
        Acceptance: :attr:`MatchResult.constraint` at least this (degeneracy test).
    loop_gate_base_m, loop_gate_drift_fraction : float
        Acceptance: the correction must be below ``base + fraction * travel``,
        travel being the path length since the matched place or since the last
        accepted closure, whichever is shorter (the drift that can have built up).
    loop_attempt_every : int
        Try a scan closure every this many keyframes.
    loop_cooldown_keyframes : int
        After an accepted scan closure, wait this many keyframes before the next try.
    rebuild_shift_m : float
        Rebuild the grid after an optimisation only if some keyframe moved more
        than this (position plus 3.5 m x heading change, the LIDAR's reach).
    submap_keyframes : int
        Keyframes either side of the matched one in a closure submap (at least).
    submap_travel_m : float
        ... and every keyframe within this much travel of it along the path, so a
        submap covers the same stretch of the world wherever it is taken (the
        keyframes of a turn on the spot all lie in one place: a submap of them
        alone misses the walls a scan from a metre away sees, and the closure
        fails its inlier test).
    landmark_track_gate_m : float
        A re-observation nearer than this to a recently seen landmark of the same
        identity is the same sighting (no closure).
    landmark_revisit_keyframes : int
        Keyframes after which a landmark seen again counts as a revisit.
    landmark_agree_m : float
        Two revisit observations agree if their implied corrections differ by
        less than this.
    landmark_min_confidence : float
        Detections below this score are ignored.
    landmark_scan_agree_m : float
        A landmark closure's verifying scan match must land within this distance of
        the position the landmark implies (two independent witnesses agree).
    optimizer : OptimizeOptions
        Pose-graph solver settings.
    """

    resolution_m: float = 0.05
    keyframe_distance_m: float = 0.2
    keyframe_angle_rad: float = 0.2
    tracking: MatchOptions = field(default_factory=MatchOptions)
    min_tracking_inliers: float = 0.5
    tracking_range_margin_m: float = 0.4
    motion_noise_m_per_m: float = 0.05
    motion_noise_rad_per_rad: float = 0.05
    motion_noise_rad_per_m: float = 0.03
    motion_noise_floor_m: float = 0.002
    motion_noise_floor_rad: float = 0.002
    match_covariance_scale: float = 4.0
    match_sigma_floor_m: float = 0.02
    match_sigma_floor_rad: float = 0.003
    odometry_sigma_m: float = 0.02
    odometry_sigma_rad: float = 0.01
    closure: MatchOptions = field(
        default_factory=lambda: MatchOptions(linear_window_m=0.8, angular_window_rad=0.3,
                                             angular_step_rad=0.01, coarse_factor=4)
    )
    loop_max_window_m: float = 1.6
    loop_search_radius_m: float = 1.5
    loop_min_travel_m: float = 4.0
    loop_min_score: float = 0.75
    loop_min_inliers: float = 0.95
    loop_max_sigma_m: float = 0.03
    loop_min_constraint: float = 0.1
    loop_gate_base_m: float = 0.3
    loop_gate_drift_fraction: float = 0.1
    loop_attempt_every: int = 3
    loop_cooldown_keyframes: int = 10
    rebuild_shift_m: float = 0.025
    submap_keyframes: int = 6
    submap_travel_m: float = 2.0
    landmark_track_gate_m: float = 0.6
    landmark_revisit_keyframes: int = 20
    landmark_agree_m: float = 0.2
    landmark_min_confidence: float = 0.5
    landmark_scan_agree_m: float = 0.6
    optimizer: OptimizeOptions = field(default_factory=lambda: OptimizeOptions(kernel="huber"))

    def __post_init__(self) -> None:
        for name in ("resolution_m", "keyframe_distance_m", "keyframe_angle_rad",
                     "odometry_sigma_m", "odometry_sigma_rad", "loop_search_radius_m",
                     "loop_max_window_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise WorkbenchError(f"SlamOptions: `{name}` must be > 0, got {v}")
        if not (np.isfinite(self.submap_travel_m) and self.submap_travel_m >= 0):
            raise WorkbenchError(f"SlamOptions: `submap_travel_m` must be >= 0, got "
                                 f"{self.submap_travel_m}")


@dataclass
class LoopClosure:
    """A loop-closure hypothesis and its verdict.

    Attributes
    ----------
    i, j : int
        Keyframes: ``i`` the new one, ``j`` the old one it was matched with.
    source : str
        "scan" or "landmark".
    accepted : bool
    reason : str
        Why it was accepted or rejected (scores and thresholds).
    correction_m : float
        How far the closure would move keyframe ``i``.
    landmark_id : int or None
    """

    i: int
    j: int
    source: str
    accepted: bool
    reason: str
    correction_m: float = 0.0
    landmark_id: int | None = None


@dataclass(frozen=True)
class UnclosedLoop:
    """Two keyframes near in the map but far apart in the pose graph
    (:meth:`Slam.unclosed_loops`).

    Attributes
    ----------
    i, j : int
        Keyframes, ``i`` the newer.
    distance_m : float
        Their distance in the map, metres.
    """

    i: int
    j: int
    distance_m: float


@dataclass
class Keyframe:
    """A pose-graph node with the scan taken there."""

    index: int
    scan: LaserScan
    travelled_m: float


class Slam:
    """Online graph SLAM from wheel odometry, LIDAR scans and landmark detections.

    Parameters
    ----------
    options : SlamOptions, optional

    Attributes
    ----------
    grid : OccupancyGrid
        The map (rebuilt from optimised keyframes after each accepted closure).
    graph : PoseGraph
    keyframes : list of Keyframe
    loop_closures : list of LoopClosure
        Every hypothesis tested, accepted or not.
    landmark_map : LandmarkMap
    last_match : MatchResult or None
        The latest tracking match (diagnostics).
    last_prediction : (3,) ndarray or None
        The latest odometry prediction (diagnostics).
    n_tracking_failures, n_rebuilds : int
        Updates that fell back to odometry; grid rebuilds after closures.
    """

    def __init__(self, options: SlamOptions | None = None) -> None:
        self.options = options or SlamOptions()
        self.grid = OccupancyGrid(resolution_m=self.options.resolution_m,
                                  origin_xy=(-5.0, -5.0), shape=(200, 200))
        self.graph = PoseGraph()
        self.keyframes: list[Keyframe] = []
        self.loop_closures: list[LoopClosure] = []
        self.landmark_map = LandmarkMap()
        self.n_updates = 0
        self.n_tracking_failures = 0
        self.n_rebuilds = 0
        self.last_match: MatchResult | None = None
        self.last_prediction: np.ndarray | None = None
        self._pose = np.zeros(3)
        self._cov = np.diag([1e-6, 1e-6, 1e-6])
        self._prev_odom: np.ndarray | None = None
        self._travelled = 0.0
        self._travel_at_last_closure = 0.0
        self._anchors: list[int] = []
        self._rel: list[np.ndarray] = []
        self._field: LikelihoodField | None = None
        self._field_version = -1
        self._field_center: np.ndarray | None = None
        self._pending: dict[int, tuple[np.ndarray, int]] = {}
        self._last_attempt_kf = -(10**9)

    # ------------------------------------------------------------------ public
    @property
    def pose(self) -> np.ndarray:
        """Current estimate ``(x, y, theta)`` in the map frame."""
        return self._pose.copy()

    def update(
        self,
        odom: np.ndarray,
        scan: LaserScan,
        landmarks: Sequence[LandmarkObservation] = (),
    ) -> np.ndarray:
        """Integrate one odometry reading, scan and (optional) landmark detections.

        Parameters
        ----------
        odom : (3,) array_like
            Wheel-odometry pose ``(x, y, theta)`` in the odometry frame; only its
            change since the last call is used. The map frame starts at the first
            odometry pose.
        scan : LaserScan
            The LIDAR sweep taken at ``odom``.
        landmarks : sequence of LandmarkObservation
            Detections at the same instant, in the robot frame.

        Returns
        -------
        (3,) ndarray
            The pose estimate in the map frame.
        """
        odom = np.asarray(odom, dtype=float).reshape(-1)
        if odom.shape != (3,) or not np.all(np.isfinite(odom)):
            raise WorkbenchError(f"Slam.update: `odom` must be a finite (3,) pose, got {odom}")
        if not isinstance(scan, LaserScan):
            raise WorkbenchError(f"Slam.update: `scan` must be a sim2d.scan.LaserScan, "
                                 f"got {type(scan).__name__}")
        opt = self.options
        self.n_updates += 1
        if self._prev_odom is None:
            self._prev_odom = odom.copy()
            self._pose = odom.copy()
            self._add_keyframe(scan)
            self._record_pose()
            self._landmarks(landmarks)
            return self.pose
        delta = relative(self._prev_odom, odom)
        self._prev_odom = odom.copy()
        self._travelled += float(np.hypot(delta[0], delta[1]))
        predicted = compose(self._pose, delta)
        self.last_prediction = predicted
        # Returns near the maximum range come and go with the noise, and the map
        # has them only from nearer keyframes: they bias the match (a drag).
        r = np.asarray(scan.ranges, dtype=float)
        keep = scan.valid() & (r <= scan.range_max - opt.tracking_range_margin_m)
        a = scan.angles[keep]
        pts = np.stack([r[keep] * np.cos(a), r[keep] * np.sin(a)], axis=1)
        m = match_scan(self._likelihood(), pts, predicted, options=opt.tracking)
        self.last_match = m
        dist = float(np.hypot(delta[0], delta[1]))
        s_xy = opt.motion_noise_floor_m + opt.motion_noise_m_per_m * dist
        s_th = (opt.motion_noise_floor_rad + opt.motion_noise_rad_per_rad * abs(delta[2])
                + opt.motion_noise_rad_per_m * dist)
        P = self._cov + np.diag([s_xy**2, s_xy**2, s_th**2])
        if m.ok and m.inlier_fraction >= opt.min_tracking_inliers:
            # One Kalman step fusing prediction and match (both absolute poses).
            innovation = m.pose - predicted
            innovation[2] = float(wrap_angle(innovation[2]))
            R = opt.match_covariance_scale * m.covariance + np.diag(
                [opt.match_sigma_floor_m**2] * 2 + [opt.match_sigma_floor_rad**2])
            S = P + R
            K = P @ np.linalg.inv(S)
            pose = predicted + K @ innovation
            pose[2] = float(wrap_angle(pose[2]))
            self._pose = pose
            P = (np.eye(3) - K) @ P
        else:
            self._pose = predicted
            self.n_tracking_failures += 1
        self._cov = 0.5 * (P + P.T)
        last = self.graph.nodes[self.keyframes[-1].index]
        d = relative(last, self._pose)
        if np.hypot(d[0], d[1]) >= opt.keyframe_distance_m or abs(d[2]) >= opt.keyframe_angle_rad:
            self._add_keyframe(scan)
            self._try_scan_closure()
        self._record_pose()
        self._landmarks(landmarks)
        return self.pose

    def trajectory(self) -> np.ndarray:
        """Estimated pose at every update, ``(N, 3)``, with the optimised keyframes applied."""
        if not self._rel:
            return np.zeros((0, 3))
        kf = self.graph.poses[np.asarray(self._anchors)]
        return compose(kf, np.asarray(self._rel))

    def keyframe_poses(self) -> np.ndarray:
        """Optimised keyframe poses, ``(K, 3)``."""
        return self.graph.poses

    def unclosed_loops(self, *, max_distance_m: float | None = None,
                       min_graph_distance_m: float = 10.0) -> list[UnclosedLoop]:
        """Places the map has twice but the pose graph does not know are one place.

        Two keyframes whose optimised positions lie within ``max_distance_m`` (default
        ``loop_search_radius_m``) of each other, while the shortest path between them
        through the pose graph -- odometry edges weighted by their length, loop-closure
        edges by nothing -- is longer than ``min_graph_distance_m``, are the two ends
        of a loop that no closure joined: the drift accumulated along that path is
        still in the map. Revisiting the place (active loop closing, Stachniss et al.
        2004) gives the scan matcher another chance to join them.

        Parameters
        ----------
        max_distance_m : float, optional
            Largest distance between the two keyframes in the map, metres.
        min_graph_distance_m : float
            Shortest graph path above which the pair counts as not joined, metres.

        Returns
        -------
        list of UnclosedLoop
            One per newer keyframe ``i`` (with its nearest unjoined partner ``j``),
            the oldest ``j`` first.
        """
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra
        from scipy.spatial import cKDTree

        radius = self.options.loop_search_radius_m if max_distance_m is None else max_distance_m
        if not (np.isfinite(radius) and radius > 0 and min_graph_distance_m > 0):
            raise WorkbenchError("Slam.unclosed_loops: `max_distance_m` and "
                                 "`min_graph_distance_m` must be > 0")
        n = len(self.graph.nodes)
        if n < 2:
            return []
        poses = self.graph.poses
        pairs = cKDTree(poses[:, :2]).query_pairs(radius, output_type="ndarray")
        if len(pairs) == 0:
            return []
        e = self.graph.edges
        w = np.array([np.hypot(ed.z[0], ed.z[1]) + 0.1 * abs(ed.z[2])
                      if ed.kind == "odometry" else 1e-6 for ed in e])
        m = coo_matrix((w, ([ed.i for ed in e], [ed.j for ed in e])), shape=(n, n)).tocsr()
        lo, hi = pairs.min(axis=1), pairs.max(axis=1)
        src = np.unique(hi)
        dist = dijkstra(m, directed=False, indices=src, limit=min_graph_distance_m)
        row = np.searchsorted(src, hi)
        gd = dist[row, lo]
        far = gd > min_graph_distance_m
        best: dict[int, UnclosedLoop] = {}
        for a, b in zip(hi[far], lo[far]):
            d_map = float(np.hypot(*(poses[a, :2] - poses[b, :2])))
            cur = best.get(int(a))
            if cur is None or d_map < cur.distance_m:
                best[int(a)] = UnclosedLoop(int(a), int(b), d_map)
        return sorted(best.values(), key=lambda u: (u.j, u.i))

    def landmarks(self) -> list[Landmark]:
        """Mapped landmarks (with at least one observation), world positions current."""
        self.landmark_map.refresh(self.graph.poses)
        return [lm for lm in self.landmark_map.landmarks if lm.observations]

    # ------------------------------------------------------------------ internals
    def _likelihood(self) -> LikelihoodField:
        # A window around the robot: LIDAR range plus the search window plus a margin
        # for the motion until the next keyframe rebuilds it.
        moved = (self._field_center is None
                 or np.hypot(*(self._pose[:2] - self._field_center)) > 1.0)
        if self._field is None or self._field_version != self.grid.version or moved:
            self._field_center = self._pose[:2].copy()
            self._field = LikelihoodField.from_grid(self.grid, center_xy=self._field_center,
                                                    half_width_m=5.0)
            self._field_version = self.grid.version
        return self._field

    def _record_pose(self) -> None:
        k = len(self.keyframes) - 1
        self._anchors.append(self.keyframes[k].index)
        self._rel.append(relative(self.graph.nodes[self.keyframes[k].index], self._pose))

    def _add_keyframe(self, scan: LaserScan) -> None:
        opt = self.options
        idx = self.graph.add_node(self._pose)
        if self.keyframes:
            prev = self.keyframes[-1].index
            z = relative(self.graph.nodes[prev], self._pose)
            info = np.diag([opt.odometry_sigma_m**-2] * 2 + [opt.odometry_sigma_rad**-2])
            self.graph.add_edge(prev, idx, z, info, "odometry")
        self.keyframes.append(Keyframe(idx, scan, self._travelled))
        self.grid.update(self._pose, scan)

    def _submap(self, j: int) -> OccupancyGrid:
        """Grid of keyframes ``j +- submap_keyframes`` and those within ``submap_travel_m``
        of travel of ``j``, at their current poses."""
        opt = self.options
        lo = max(0, j - opt.submap_keyframes)
        hi = min(len(self.keyframes), j + opt.submap_keyframes + 1)
        t_j = self.keyframes[j].travelled_m
        while lo > 0 and t_j - self.keyframes[lo - 1].travelled_m <= opt.submap_travel_m:
            lo -= 1
        while (hi < len(self.keyframes)
               and self.keyframes[hi].travelled_m - t_j <= opt.submap_travel_m):
            hi += 1
        centre = self.graph.nodes[self.keyframes[j].index][:2]
        g = OccupancyGrid(resolution_m=opt.resolution_m, origin_xy=tuple(centre - 4.0),
                          shape=(160, 160))
        for k in range(lo, hi):
            kf = self.keyframes[k]
            g.update(self.graph.nodes[kf.index], kf.scan)
        return g

    def _verify(self, i: int, j: int, guess: np.ndarray, source: str,
                landmark_id: int | None = None, expect_tol_m: float | None = None) -> bool:
        """Match keyframe ``i``'s scan against keyframe ``j``'s submap; accept or reject.

        With ``expect_tol_m`` (landmark hypotheses) the matched position must also lie
        within that distance of ``guess``: scan and landmark are two independent
        witnesses of the same correction, and must agree.
        """
        opt = self.options
        kf_i = self.keyframes[i]
        current = self.graph.nodes[kf_i.index]
        travel = min(kf_i.travelled_m - self.keyframes[j].travelled_m,
                     kf_i.travelled_m - self._travel_at_last_closure)
        gate = opt.loop_gate_base_m + opt.loop_gate_drift_fraction * travel
        match_opt = opt.closure
        if expect_tol_m is None:  # a scan closure: search as far as the drift can reach
            window = float(np.clip(gate, opt.closure.linear_window_m,
                                   max(opt.loop_max_window_m, opt.closure.linear_window_m)))
            match_opt = replace(opt.closure, linear_window_m=window)
        m = match_scan(LikelihoodField.from_grid(self._submap(j)), kf_i.scan.points(), guess,
                       options=match_opt)
        correction = float(np.hypot(*(m.pose[:2] - current[:2])))
        sigma = float(np.sqrt(max(np.linalg.eigvalsh(m.covariance[:2, :2]).max(), 0.0)))
        checks = [
            (m.ok, "too few points"),
            (m.score >= opt.loop_min_score, f"score {m.score:.2f} < {opt.loop_min_score}"),
            (m.inlier_fraction >= opt.loop_min_inliers,
             f"inliers {m.inlier_fraction:.2f} < {opt.loop_min_inliers}"),
            (m.constraint >= opt.loop_min_constraint,
             f"constraint {m.constraint:.3f} < {opt.loop_min_constraint} (degenerate geometry)"),
            (sigma <= opt.loop_max_sigma_m,
             f"position sigma {sigma:.3f} m > {opt.loop_max_sigma_m} (degenerate geometry)"),
            (correction <= gate, f"correction {correction:.2f} m > gate {gate:.2f} m"),
        ]
        if expect_tol_m is not None:
            off = float(np.hypot(*(m.pose[:2] - guess[:2])))
            checks.append((off <= expect_tol_m, f"scan match {off:.2f} m from the landmark's "
                                                f"correction > {expect_tol_m} m"))
        failed = [why for ok, why in checks if not ok]
        if failed:
            self.loop_closures.append(LoopClosure(i, j, source, False, "; ".join(failed),
                                                  correction, landmark_id))
            return False
        self.loop_closures.append(LoopClosure(
            i, j, source, True,
            f"score {m.score:.2f}, inliers {m.inlier_fraction:.2f}, sigma {sigma:.3f} m",
            correction, landmark_id))
        self._travel_at_last_closure = kf_i.travelled_m
        z = relative(self.graph.nodes[self.keyframes[j].index], m.pose)
        cov = m.covariance.copy()
        cov[:2, :2] += np.eye(2) * opt.odometry_sigma_m**2
        cov[2, 2] += opt.odometry_sigma_rad**2
        self.graph.add_edge(self.keyframes[j].index, kf_i.index, z, np.linalg.inv(cov), source)
        self._optimize()
        return True

    def _optimize(self) -> None:
        last = self.keyframes[-1].index
        rel_now = relative(self.graph.nodes[last], self._pose)
        before = self.graph.poses
        self.graph.optimize(self.options.optimizer)
        self._pose = compose(self.graph.nodes[last], rel_now)
        self._cov = np.diag([1e-6, 1e-6, 1e-6])
        moved = self.graph.poses - before
        shift = np.hypot(moved[:, 0], moved[:, 1]) + 3.5 * np.abs(wrap_angle(moved[:, 2]))
        if float(shift.max(initial=0.0)) > self.options.rebuild_shift_m:
            self.grid = self.grid.empty_like()
            for kf in self.keyframes:
                self.grid.update(self.graph.nodes[kf.index], kf.scan)
            self.n_rebuilds += 1
            self._field = None
        self.landmark_map.refresh(self.graph.poses)

    def _try_scan_closure(self) -> None:
        opt = self.options
        i = len(self.keyframes) - 1
        if i - self._last_attempt_kf < opt.loop_attempt_every:
            return
        here = self.graph.nodes[self.keyframes[i].index]
        poses = self.graph.poses[[kf.index for kf in self.keyframes[:i]]]
        if len(poses) == 0:
            return
        travel = self.keyframes[i].travelled_m - np.array(
            [kf.travelled_m for kf in self.keyframes[:i]])
        dist = np.hypot(*(poses[:, :2] - here[:2]).T)
        ok = (dist < opt.loop_search_radius_m) & (travel >= opt.loop_min_travel_m)
        if not ok.any():
            return
        j = int(np.flatnonzero(ok)[np.argmin(dist[ok])])
        self._last_attempt_kf = i
        if self._verify(i, j, here, "scan"):
            self._last_attempt_kf = i + opt.loop_cooldown_keyframes - opt.loop_attempt_every

    def _landmarks(self, observations: Sequence[LandmarkObservation]) -> None:
        if not observations:
            return
        opt = self.options
        lmap = self.landmark_map
        k = len(self.keyframes) - 1
        kf_pose = self.graph.nodes[self.keyframes[k].index]
        rel = relative(kf_pose, self._pose)
        lmap.refresh(self.graph.poses)
        for obs in observations:
            if not isinstance(obs, LandmarkObservation):
                raise WorkbenchError("Slam.update: `landmarks` must hold LandmarkObservation, "
                                     f"got {type(obs).__name__}")
            if obs.confidence < opt.landmark_min_confidence:
                continue
            local_kf = transform_points(rel, obs.local_xy()[None])[0]
            world = transform_points(kf_pose, local_kf[None])[0]
            cands = [lm for lm in lmap.candidates(obs) if lm.observations]
            target = None
            for lm in sorted(cands, key=lambda c: np.hypot(*(c.position - world))):
                recent = k - lm.last_seen_keyframe < opt.landmark_revisit_keyframes
                if recent and np.hypot(*(lm.position - world)) <= opt.landmark_track_gate_m:
                    target = lm
                    break
                if not recent:
                    verdict = self._landmark_revisit(lm, obs, world, k)
                    if verdict == "accepted":
                        # The map moved: recompute this observation's pose frame.
                        kf_pose = self.graph.nodes[self.keyframes[k].index]
                        rel = relative(kf_pose, self._pose)
                        local_kf = transform_points(rel, obs.local_xy()[None])[0]
                        target = lm
                        break
                    if verdict == "pending":
                        target = "skip"
                        break
            if target == "skip":
                continue
            if target is None:
                target = lmap.add(obs)
            lmap.observe(target, self.keyframes[k].index, local_kf, self._travelled)
        lmap.refresh(self.graph.poses)

    def _landmark_revisit(self, lm: Landmark, obs: LandmarkObservation, world: np.ndarray,
                          k: int) -> str:
        """Test a revisit hypothesis; returns "accepted", "pending" or "rejected"."""
        opt = self.options
        correction = lm.position - world
        travel = min(self._travelled - lm.travelled_at_last_seen_m,
                     self._travelled - self._travel_at_last_closure)
        gate = opt.loop_gate_base_m + opt.loop_gate_drift_fraction * travel
        j = next(n for n, kf in enumerate(self.keyframes)
                 if kf.index == lm.observations[0][0])
        dist = float(np.hypot(*correction))
        if dist > gate:
            self.loop_closures.append(LoopClosure(
                k, j, "landmark", False,
                f"same identity but correction {dist:.2f} m > gate {gate:.2f} m "
                "(a different place with the same text)", dist, lm.id))
            self._pending.pop(lm.id, None)
            return "rejected"
        prev = self._pending.get(lm.id)
        if prev is None or prev[1] == k:
            self._pending[lm.id] = (correction, k)
            return "pending"
        del self._pending[lm.id]
        if np.hypot(*(prev[0] - correction)) > opt.landmark_agree_m:
            self.loop_closures.append(LoopClosure(
                k, j, "landmark", False,
                f"two sightings disagree by {np.hypot(*(prev[0] - correction)):.2f} m "
                f"> {opt.landmark_agree_m} m", dist, lm.id))
            return "rejected"
        here = self.graph.nodes[self.keyframes[k].index]
        guess = np.array([here[0] + correction[0], here[1] + correction[1], here[2]])
        guess[2] = float(wrap_angle(guess[2]))
        ok = self._verify(k, j, guess, "landmark", lm.id,
                          expect_tol_m=opt.landmark_scan_agree_m)
        return "accepted" if ok else "rejected"
