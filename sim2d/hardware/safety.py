"""Safety of a physical base: limits, the command watchdog, and stopping on every way out.

A robot on a desk must not run away. The pieces, used by
:class:`~sim2d.hardware.driver.DynamixelBase`:

* :func:`clamp_twist` and :func:`ramp_twist`: the Burger's velocity and acceleration limits
  applied to every command;
* :class:`Watchdog`: the control thread stops the wheels when no command has arrived for
  ``timeout_s`` (0.5 s by default), so a crashed notebook cell or a lost Wi-Fi link to a
  Jupyter server cannot leave the robot driving;
* :func:`register` / :func:`unregister`: every open base is stopped and its torque turned
  off at interpreter exit (``atexit``, which a Jupyter kernel shutdown runs) and, inside
  IPython, after any cell that raised (including ``KeyboardInterrupt`` from the stop button).

The device side has its own last line of defence, which the driver enables: the OpenCR
firmware zeroes the command when the heartbeat stops for 0.5 s; the XL430 Bus Watchdog
stops a motor that hears no packet for its set time.
"""

from __future__ import annotations

import atexit
import math
import threading
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass

from sim2d.base import BURGER

__all__ = ["Limits", "clamp_twist", "ramp_twist", "Watchdog", "register", "unregister",
           "stop_all"]


@dataclass(frozen=True)
class Limits:
    """Velocity and acceleration limits of a base (defaults: TurtleBot3 Burger).

    Attributes
    ----------
    max_linear_mps : float
        Largest ``|v|``, m/s.
    max_angular_radps : float
        Largest ``|w|``, rad/s.
    max_linear_accel_mps2 : float
        Largest ``|dv/dt|``, m/s^2.
    max_angular_accel_radps2 : float
        Largest ``|dw/dt|``, rad/s^2.
    """

    max_linear_mps: float = BURGER.max_linear_mps
    max_angular_radps: float = BURGER.max_angular_radps
    max_linear_accel_mps2: float = BURGER.max_linear_accel_mps2
    max_angular_accel_radps2: float = BURGER.max_angular_accel_radps2

    def __post_init__(self) -> None:
        for name in ("max_linear_mps", "max_angular_radps", "max_linear_accel_mps2",
                     "max_angular_accel_radps2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"`{name}` must be a positive number, got {value}")


def clamp_twist(v_mps: float, w_radps: float, limits: Limits = Limits()) -> tuple[float, float]:
    """Clamp a twist to the velocity limits; NaN becomes 0 (never drive on garbage).

    Examples
    --------
    >>> clamp_twist(1.0, -9.0)
    (0.22, -2.84)
    """
    v = 0.0 if math.isnan(v_mps) else float(v_mps)
    w = 0.0 if math.isnan(w_radps) else float(w_radps)
    v = min(max(v, -limits.max_linear_mps), limits.max_linear_mps)
    w = min(max(w, -limits.max_angular_radps), limits.max_angular_radps)
    return v, w


def ramp_twist(
    target: tuple[float, float],
    current: tuple[float, float],
    dt_s: float,
    limits: Limits = Limits(),
) -> tuple[float, float]:
    """One step from ``current`` towards ``target`` within the acceleration limits.

    Parameters
    ----------
    target, current : (float, float)
        ``(v_mps, w_radps)``; ``target`` is clamped to the velocity limits first.
    dt_s : float
        Time since the previous step, seconds (>= 0).

    Examples
    --------
    From rest towards full speed, 20 ms at 2.5 m/s^2 gives 0.05 m/s:

    >>> ramp_twist((0.22, 0.0), (0.0, 0.0), 0.02)
    (0.05, 0.0)
    """
    tv, tw = clamp_twist(*target, limits)
    cv, cw = current
    dv = limits.max_linear_accel_mps2 * max(dt_s, 0.0)
    dw = limits.max_angular_accel_radps2 * max(dt_s, 0.0)
    v = cv + min(max(tv - cv, -dv), dv)
    w = cw + min(max(tw - cw, -dw), dw)
    return round(v, 12), round(w, 12)


class Watchdog:
    """Expires when :meth:`kick` has not been called for ``timeout_s`` seconds.

    Examples
    --------
    >>> t = [0.0]
    >>> wd = Watchdog(0.5, clock=lambda: t[0])
    >>> wd.kick(); t[0] = 0.4; wd.expired
    False
    >>> t[0] = 0.6; wd.expired
    True
    """

    def __init__(self, timeout_s: float = 0.5, *, clock: Callable[[], float] = time.monotonic):
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"`timeout_s` must be a positive number, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self._clock = clock
        self._last = -math.inf

    def kick(self) -> None:
        """A command arrived now."""
        self._last = self._clock()

    @property
    def expired(self) -> bool:
        return self._clock() - self._last > self.timeout_s

    @property
    def since_kick_s(self) -> float:
        """Seconds since the last :meth:`kick` (``inf`` before the first)."""
        return self._clock() - self._last


_OPEN: weakref.WeakSet = weakref.WeakSet()
_LOCK = threading.Lock()
_HOOKS = {"atexit": False, "ipython": False}


def register(base) -> None:
    """Stop ``base`` (``base.safe_shutdown()``) at exit and after an IPython cell that raised."""
    with _LOCK:
        _OPEN.add(base)
        if not _HOOKS["atexit"]:
            atexit.register(stop_all, close=True)
            _HOOKS["atexit"] = True
        if not _HOOKS["ipython"]:
            _HOOKS["ipython"] = _install_ipython_hook()


def unregister(base) -> None:
    """Forget ``base`` (it was closed)."""
    with _LOCK:
        _OPEN.discard(base)


def stop_all(*, close: bool = False) -> int:
    """Stop every open base (and close it if ``close``); returns how many were stopped."""
    with _LOCK:
        bases = list(_OPEN)
    n = 0
    for base in bases:
        try:
            base.safe_shutdown() if close else base.stop()
            n += 1
        except Exception:  # noqa: BLE001 - shutting down: keep going for the others
            pass
    return n


def _install_ipython_hook() -> bool:
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython is installed with jupyterlab
        return False
    ip = get_ipython()
    if ip is None:
        return False

    def _after_cell(result) -> None:
        if getattr(result, "error_in_exec", None) is not None:
            stop_all()

    ip.events.register("post_run_cell", _after_cell)
    return True
