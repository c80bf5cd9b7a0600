"""Short closed-loop drives on wheel odometry, for any :class:`~sim2d.base.Base`.

The first things to run on a robot that has just been connected: a square (four legs and
four quarter turns, closed on the odometry), and a goal on an empty map through the same
:class:`~sim2d.navigation.Navigator` the simulation uses. Both work unchanged on the
simulated base (:class:`sim2d.robot.SimBase`, stepped through ``advance``) and on the
physical one (:class:`~sim2d.hardware.driver.DynamixelBase`, in real time): that is the
point of the shared interface.

Each leg is a proportional controller on the odometry: the speed falls off linearly over the
last ``slow_down_m`` of a leg, and never exceeds the speed from which the base can still stop
on the target (``sqrt(2 a d)``); the heading is held by ``k_heading``. Turns use the same
profile on the remaining angle, down to ``min_turn_radps``, and stop at
``angle_tolerance_rad``.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sim2d.base import BURGER, Base
from workbench.errors import WorkbenchError

__all__ = [
    "SquareOptions",
    "DrillResult",
    "drive_square",
    "navigate_to",
    "plot_trajectory",
    "Background",
    "in_background",
]


@dataclass(frozen=True)
class SquareOptions:
    """Settings of :func:`drive_square` (metres, seconds, radians).

    Attributes
    ----------
    side_m : float
        Length of each side.
    speed_mps : float
        Cruise speed of a leg.
    turn_radps : float
        Cruise turn rate.
    counter_clockwise : bool
        Turn left (positive) at the corners.
    period_s : float
        Control period.
    slow_down_m, slow_down_rad : float
        Distance / angle over which the command falls off at the end of a leg / turn.
    min_speed_mps, min_turn_radps : float
        Smallest command before the target (overcomes deadband and quantisation).
    distance_tolerance_m, angle_tolerance_rad : float
        When a leg / turn counts as done.
    k_heading : float
        Heading-hold gain on a leg, (rad/s) per rad.
    decel_mps2, decel_radps2 : float
        Deceleration the approach plans with (half the base's limit): the command never
        exceeds ``sqrt(2 decel remaining)``, so the ramp-limited base stops on the target.
    timeout_s : float
        Give up (and stop) after this long.
    """

    side_m: float = 0.3
    speed_mps: float = 0.15
    turn_radps: float = 1.0
    counter_clockwise: bool = True
    period_s: float = 0.05
    slow_down_m: float = 0.06
    slow_down_rad: float = 0.4
    min_speed_mps: float = 0.02
    min_turn_radps: float = 0.15
    distance_tolerance_m: float = 0.003
    angle_tolerance_rad: float = 0.01
    k_heading: float = 2.0
    decel_mps2: float = 0.5 * BURGER.max_linear_accel_mps2
    decel_radps2: float = 0.5 * BURGER.max_angular_accel_radps2
    timeout_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("side_m", "speed_mps", "turn_radps", "period_s", "timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise WorkbenchError(f"SquareOptions: `{name}` must be > 0, got {value}")


@dataclass
class DrillResult:
    """What a drill did.

    Attributes
    ----------
    trajectory : (N, 4) ndarray
        ``(t_s, x_m, y_m, theta_rad)`` odometry samples, t from the start of the drill.
    completed : bool
        The drill reached its end (False: timeout, or the navigator gave up).
    reason : str
        How it ended.
    corners : (K, 3) ndarray
        Odometry pose at the end of each leg / turn (square), or the final pose.
    """

    trajectory: np.ndarray
    completed: bool
    reason: str
    corners: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def final_pose(self) -> np.ndarray:
        """Last ``(x_m, y_m, theta_rad)``."""
        return self.trajectory[-1, 1:]


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _ticker(base: Base, tick: Callable[[float], None] | None) -> Callable[[float], None]:
    if tick is not None:
        return tick
    advance = getattr(base, "advance", None)  # simulated bases are stepped, not waited on
    return advance if callable(advance) else time.sleep


class _Recorder:
    def __init__(self, base: Base, tick: Callable[[float], None]) -> None:
        self.base, self.tick, self.t, self.rows = base, tick, 0.0, []
        self.sample()

    def sample(self) -> tuple[float, float, float]:
        o = self.base.odometry()
        self.rows.append((self.t, o.x_m, o.y_m, o.theta_rad))
        return o.x_m, o.y_m, o.theta_rad

    def wait(self, dt: float) -> tuple[float, float, float]:
        self.tick(dt)
        self.t += dt
        return self.sample()

    def array(self) -> np.ndarray:
        return np.asarray(self.rows, dtype=float).reshape(-1, 4)


def drive_square(
    base: Base,
    *,
    options: SquareOptions | None = None,
    tick: Callable[[float], None] | None = None,
) -> DrillResult:
    """Drive a square of side ``options.side_m`` on the wheel odometry and stop.

    Parameters
    ----------
    base : Base
        Any base; a simulated one with ``advance(dt)`` is stepped, others run in real time.
    options : SquareOptions, optional
    tick : callable, optional
        ``tick(dt_s)`` waits one control period (default ``base.advance`` or ``time.sleep``).

    Returns
    -------
    DrillResult
        With the 8 corner poses (after each leg and each turn).

    Examples
    --------
    >>> from sim2d.hardware.emulator import Emulator
    >>> from sim2d.hardware.driver import DynamixelBase, OpenCRBackend
    >>> emu = Emulator.opencr().start()
    >>> with DynamixelBase(emu.port_name, OpenCRBackend(), emulator=emu) as base:
    ...     r = drive_square(base, options=SquareOptions(side_m=0.2))  # doctest: +SKIP
    >>> r.completed, len(r.corners)  # doctest: +SKIP
    (True, 8)
    """
    o = options or SquareOptions()
    rec = _Recorder(base, _ticker(base, tick))
    sign = 1.0 if o.counter_clockwise else -1.0
    corners: list[tuple[float, float, float]] = []
    x, y, th = rec.sample()
    heading = th
    try:
        for _ in range(4):
            x0, y0 = x, y
            while True:  # leg
                along = (x - x0) * math.cos(heading) + (y - y0) * math.sin(heading)
                remaining = o.side_m - along
                if remaining <= o.distance_tolerance_m:
                    break
                if rec.t > o.timeout_s:
                    return _end(base, rec, corners, False, "timeout on a leg")
                v = min(o.speed_mps, o.speed_mps * remaining / o.slow_down_m,
                        math.sqrt(2.0 * o.decel_mps2 * remaining))
                v = max(o.min_speed_mps, v)
                w = o.k_heading * _wrap(heading - th)
                base.drive(v, w)
                x, y, th = rec.wait(o.period_s)
            base.stop()
            x, y, th = rec.wait(o.period_s)
            corners.append((x, y, th))
            heading = _wrap(heading + sign * math.pi / 2)
            while True:  # turn
                err = _wrap(heading - th)
                if abs(err) <= o.angle_tolerance_rad:
                    break
                if rec.t > o.timeout_s:
                    return _end(base, rec, corners, False, "timeout on a turn")
                mag = min(o.turn_radps, o.turn_radps * abs(err) / o.slow_down_rad,
                          math.sqrt(2.0 * o.decel_radps2 * abs(err)))
                mag = max(o.min_turn_radps, mag)
                base.drive(0.0, math.copysign(mag, err))
                x, y, th = rec.wait(o.period_s)
            base.stop()
            x, y, th = rec.wait(o.period_s)
            corners.append((x, y, th))
    except BaseException:
        base.stop()
        raise
    return _end(base, rec, corners, True, "square closed")


def _end(base: Base, rec: _Recorder, corners, completed: bool, reason: str) -> DrillResult:
    base.stop()
    return DrillResult(rec.array(), completed, reason, np.asarray(corners, float).reshape(-1, 3))


def navigate_to(
    base: Base,
    goal_xy: tuple[float, float],
    *,
    navigator=None,
    grid=None,
    period_s: float = 0.1,
    timeout_s: float = 30.0,
    tick: Callable[[float], None] | None = None,
) -> DrillResult:
    """Drive to ``goal_xy`` (odometry frame, metres) with the simulation's navigator.

    The pose is the wheel odometry (this base has no LIDAR); the map is ``grid`` or, by
    default, an all-free :class:`~sim2d.slam.grid.OccupancyGrid` 1 m around start and goal.

    Returns
    -------
    DrillResult
        ``completed`` when the navigator reports "reached"; ``reason`` is its last status
        and reason.
    """
    from sim2d.navigation import Navigator
    from sim2d.slam.grid import OccupancyGrid

    goal = np.asarray(goal_xy, dtype=float).reshape(-1)
    if goal.shape != (2,) or not np.all(np.isfinite(goal)):
        raise WorkbenchError(f"navigate_to: `goal_xy` must be a finite (x, y), got {goal_xy}")
    rec = _Recorder(base, _ticker(base, tick))
    x, y, th = rec.sample()
    if grid is None:
        res = 0.05
        lo = np.minimum([x, y], goal) - 1.0
        hi = np.maximum([x, y], goal) + 1.0
        shape = tuple(int(n) for n in np.ceil((hi - lo) / res)[::-1])
        grid = OccupancyGrid.from_occupancy(np.zeros(shape, bool), free=np.ones(shape, bool),
                                            resolution_m=res, origin_xy=tuple(lo))
    nav = navigator or Navigator()
    nav.set_goal(goal)
    status, reason = "active", ""
    try:
        while rec.t <= timeout_s:
            odo = base.odometry()
            cmd = nav.step([odo.x_m, odo.y_m, odo.theta_rad], [odo.v_mps, odo.w_radps], grid,
                           np.zeros((0, 2)), time_s=rec.t)
            status, reason = cmd.status, cmd.reason
            if status in ("reached", "unreachable", "failed"):
                break
            base.drive(cmd.v, cmd.w)
            rec.wait(period_s)
        else:
            status, reason = "timeout", f"not reached within {timeout_s} s"
    except BaseException:
        base.stop()
        raise
    result = _end(base, rec, [], status == "reached", f"{status}: {reason}".rstrip(": "))
    result.corners = result.trajectory[-1:, 1:]
    return result


def plot_trajectory(result: DrillResult, *, ax=None, label: str = "odometry"):
    """Plot a drill's path (x, y in metres, equal axes) with its corners; returns the axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(4, 4))
    tr = result.trajectory
    ax.plot(tr[:, 1], tr[:, 2], "-", lw=1.5, label=label)
    if len(result.corners):
        ax.plot(result.corners[:, 0], result.corners[:, 1], "o", ms=4, label="corners")
    ax.plot(tr[:1, 1], tr[:1, 2], "k^", label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(result.reason)
    return ax


class Background:
    """A drill running in a thread, so the kernel stays free to handle widget events.

    Jupyter delivers button clicks only between cells: while a cell runs a driving loop, an
    :class:`~sim2d.hardware.widgets.EStopPanel` click waits in the queue. Run the loop with
    :func:`in_background` instead and the click is handled at once; the emergency stop makes
    the drill's next ``drive()`` raise, which ends the drill.

    Attributes
    ----------
    exception : BaseException or None
        What ended the drill early, once it is done.
    """

    def __init__(self, fn: Callable, *args, **kwargs) -> None:
        self._value = None
        self.exception: BaseException | None = None

        def run() -> None:
            try:
                self._value = fn(*args, **kwargs)
            except BaseException as e:  # noqa: BLE001 - handed to result()
                self.exception = e

        self._thread = threading.Thread(target=run, name="drill", daemon=True)
        self._thread.start()

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def result(self, timeout: float | None = None):
        """Wait for the drill; return its result or raise what ended it."""
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise TimeoutError(f"the drill is still running after {timeout} s")
        if self.exception is not None:
            raise self.exception
        return self._value


def in_background(fn: Callable, *args, **kwargs) -> Background:
    """Run ``fn(*args, **kwargs)`` (e.g. :func:`drive_square`) in a thread.

    Examples
    --------
    >>> job = in_background(sum, [1, 2, 3])
    >>> job.result(timeout=5)
    6
    """
    return Background(fn, *args, **kwargs)
