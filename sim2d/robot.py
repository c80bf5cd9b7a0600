"""The simulated TurtleBot3 Burger: a pymunk body driven like a tank, and wheel odometry.

The robot is a dynamic circle (footprint radius 0.105 m) pulled by a kinematic
*control body* through a :class:`pymunk.PivotJoint` (position) and a
:class:`pymunk.GearJoint` (heading) with bounded forces — pymunk's "tank" pattern —
so the commanded velocity moves it in free space and walls stop it.

Odometry integrates simulated wheel encoders (4096 ticks per revolution). The wheels
turn at the commanded (acceleration-limited) speed, so when the robot is pushed
against a wall they keep turning and the odometry keeps counting, as on the real
robot. Two error sources make the odometry drift:

* a per-run wheel radius error per wheel (``radius_error_sigma``, systematic), and
* per-step slip, the wheel's travel scaled by ``1 + N(0, slip_sigma)``.

The integration is the usual differential-drive update (Siegwart & Nourbakhsh,
*Introduction to Autonomous Mobile Robots*, 5.2.4) using the midpoint heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymunk

from sim2d.base import BURGER, Base, BurgerSpec, Odometry
from sim2d.slam.se2 import compose, inverse, wrap_angle
from sim2d.world import ROBOT_CATEGORY, STATIC_CATEGORY, World
from workbench.errors import WorkbenchError

__all__ = ["OdometryNoise", "SimBase", "compose", "inverse", "wrap_angle"]


@dataclass(frozen=True)
class OdometryNoise:
    """Encoder and wheel error model.

    Attributes
    ----------
    slip_sigma : float
        Relative standard deviation of each wheel's travel per physics step.
    radius_error_sigma : float
        Relative standard deviation of each wheel's true radius from the nominal
        0.033 m, drawn once per run (systematic drift).
    """

    slip_sigma: float = 0.02
    radius_error_sigma: float = 0.002


class SimBase(Base):
    """A TurtleBot3 Burger in a :class:`~sim2d.world.World`.

    Parameters
    ----------
    world : World
        The world to drive in.
    pose : (float, float, float)
        Spawn pose ``(x_m, y_m, yaw_rad)`` in the world frame.
    spec : BurgerSpec, optional
        Robot parameters (default :data:`~sim2d.base.BURGER`).
    noise : OdometryNoise, optional
        Odometry error model; ``OdometryNoise(0, 0)`` gives exact odometry up to
        encoder quantisation.
    rng : int or numpy.random.Generator or None
        Seed of the odometry noise.
    dt_s : float
        Physics step, seconds (default 0.02, 50 Hz).

    Notes
    -----
    :meth:`odometry` reports poses in the odometry frame, which starts at
    ``(0, 0, 0)`` at the spawn pose, as on the real robot. :meth:`true_pose` is the
    ground truth in the world frame.

    Examples
    --------
    >>> from workbench.scene.plan import FloorPlan
    >>> base = SimBase(World(FloorPlan.box_room(4.0, 3.0)), (1.0, 1.5, 0.0),
    ...                noise=OdometryNoise(0.0, 0.0))
    >>> base.drive(0.2, 0.0)
    >>> base.advance(2.0)
    >>> x, y, th = base.true_pose()
    >>> round(x, 1), round(y, 2), round(base.odometry().x_m, 1)
    (1.4, 1.5, 0.4)
    """

    def __init__(self, world: World, pose: tuple[float, float, float], *,
                 spec: BurgerSpec = BURGER, noise: OdometryNoise | None = None,
                 rng: int | np.random.Generator | None = None, dt_s: float = 0.02) -> None:
        if dt_s <= 0 or dt_s > 0.1:
            raise WorkbenchError(f"SimBase: dt_s must be in (0, 0.1] s, got {dt_s}")
        world.check_spawn(pose, spec.footprint_radius_m)
        self.world = world
        self.spec = spec
        self.noise = noise or OdometryNoise()
        self.rng = np.random.default_rng(rng)
        self.dt_s = float(dt_s)
        self.time_s = 0.0
        x, y, th = (float(v) for v in pose)
        self.spawn = (x, y, th)
        r = spec.footprint_radius_m
        mass = 1.0
        self.body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0.0, r))
        self.body.position = (x, y)
        self.body.angle = th
        self.shape = pymunk.Circle(self.body, r)
        self.shape.friction = 0.0  # the body slides along walls (no wedging on jambs)
        self.shape.filter = pymunk.ShapeFilter(categories=ROBOT_CATEGORY, mask=STATIC_CATEGORY)
        self.control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.control.position = (x, y)
        self.control.angle = th
        pivot = pymunk.PivotJoint(self.control, self.body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0          # no positional correction: velocity only
        pivot.max_force = 20.0        # N: what the motors can push
        gear = pymunk.GearJoint(self.control, self.body, 0.0, 1.0)
        gear.error_bias = 0.0
        gear.max_bias = 2 * spec.max_angular_radps
        gear.max_force = 5.0          # N m
        world.space.add(self.body, self.shape, self.control, pivot, gear)
        self._cmd = (0.0, 0.0)
        self._wheel_v = np.zeros(2)   # current (left, right) wheel rim speeds, m/s
        e = self.noise.radius_error_sigma
        self._radius_scale = 1.0 + (self.rng.normal(0.0, e, 2) if e > 0 else np.zeros(2))
        self._wheel_angle = np.zeros(2)   # true wheel rotation, rad
        self._ticks = np.zeros(2, dtype=np.int64)
        self._odom = np.zeros(3)
        self._odom_v = (0.0, 0.0)

    # ------------------------------------------------------------------ Base API
    def drive(self, v_mps: float, w_radps: float) -> None:
        """Command ``v_mps`` (m/s) and ``w_radps`` (rad/s), clamped to the Burger's limits."""
        if not (np.isfinite(v_mps) and np.isfinite(w_radps)):
            raise WorkbenchError(f"drive: velocities must be finite, got {v_mps}, {w_radps}")
        s = self.spec
        self._cmd = (float(np.clip(v_mps, -s.max_linear_mps, s.max_linear_mps)),
                     float(np.clip(w_radps, -s.max_angular_radps, s.max_angular_radps)))

    def stop(self) -> None:
        """Command zero velocity (the wheels decelerate within the acceleration limits)."""
        self._cmd = (0.0, 0.0)

    def odometry(self) -> Odometry:
        x, y, th = self._odom
        return Odometry(float(x), float(y), float(th), self._odom_v[0], self._odom_v[1],
                        self.time_s)

    # ------------------------------------------------------------------ simulation
    def true_pose(self) -> tuple[float, float, float]:
        """Ground-truth pose ``(x_m, y_m, yaw_rad)`` in the world frame."""
        p = self.body.position
        return (float(p.x), float(p.y), float(wrap_angle(self.body.angle)))

    def true_velocity(self) -> tuple[float, float]:
        """Ground-truth ``(v_mps, w_radps)`` of the body."""
        th = self.body.angle
        v = self.body.velocity
        return (float(v.x * np.cos(th) + v.y * np.sin(th)), float(self.body.angular_velocity))

    def step(self) -> None:
        """Advance the physics and the encoders by one step of ``dt_s``."""
        s, dt = self.spec, self.dt_s
        half = s.wheel_separation_m / 2
        v_cmd, w_cmd = self._cmd
        # acceleration-limited body velocity from the current wheel speeds
        v_now = self._wheel_v.mean()
        w_now = (self._wheel_v[1] - self._wheel_v[0]) / s.wheel_separation_m
        v = v_now + np.clip(v_cmd - v_now, -s.max_linear_accel_mps2 * dt,
                            s.max_linear_accel_mps2 * dt)
        w = w_now + np.clip(w_cmd - w_now, -s.max_angular_accel_radps2 * dt,
                            s.max_angular_accel_radps2 * dt)
        self._wheel_v = np.array([v - w * half, v + w * half])
        # the wheels' true radius differs from nominal: the body moves at the true speed
        rims = self._wheel_v * self._radius_scale
        v_true = rims.mean()
        w_true = (rims[1] - rims[0]) / s.wheel_separation_m
        th = self.body.angle
        self.control.velocity = (v_true * np.cos(th), v_true * np.sin(th))
        self.control.angular_velocity = w_true
        self.world.space.step(dt)
        self.time_s += dt
        # encoders count the rotation of the motors: nominal rim speed / nominal radius
        travel = self._wheel_v * dt
        if self.noise.slip_sigma > 0 and np.any(travel != 0):
            travel = travel * (1.0 + self.rng.normal(0.0, self.noise.slip_sigma, 2))
        self._wheel_angle += travel / s.wheel_radius_m
        ticks = np.floor(self._wheel_angle / (2 * np.pi) * s.ticks_per_rev).astype(np.int64)
        d_ticks = ticks - self._ticks
        self._ticks = ticks
        self._integrate(d_ticks)

    def _integrate(self, d_ticks: np.ndarray) -> None:
        s = self.spec
        d = d_ticks * (2 * np.pi * s.wheel_radius_m / s.ticks_per_rev)  # wheel travel, m
        ds = d.mean()
        dth = (d[1] - d[0]) / s.wheel_separation_m
        x, y, th = self._odom
        mid = th + dth / 2
        self._odom = np.array([x + ds * np.cos(mid), y + ds * np.sin(mid),
                               wrap_angle(th + dth)])
        self._odom_v = (float(ds / self.dt_s), float(dth / self.dt_s))

    def advance(self, seconds: float) -> None:
        """Step the physics for ``seconds`` (rounded to whole steps)."""
        for _ in range(int(round(seconds / self.dt_s))):
            self.step()

    @property
    def ticks(self) -> tuple[int, int]:
        """Cumulative encoder ticks ``(left, right)``."""
        return int(self._ticks[0]), int(self._ticks[1])

    def odometry_to_world(self, pose: tuple[float, float, float] | np.ndarray) -> np.ndarray:
        """Map poses ``(..., 3)`` from the odometry (start) frame to the world frame."""
        return compose(np.asarray(self.spawn), np.asarray(pose, dtype=float))
