"""One call to get a TurtleBot3 base: the robot if one is attached, else the emulator.

``connect()`` looks for the robot (``$TURTLEBOT3_PORT``, then ``/dev/ttyACM*`` and
``/dev/ttyUSB*``), works out the wiring (OpenCR or bare XL430 motors) by pinging, and returns
a :class:`~sim2d.hardware.driver.DynamixelBase`. With no robot and ``emulator_fallback=True``
it starts a Protocol 2.0 :class:`~sim2d.hardware.emulator.Emulator` on a pseudo-terminal and
connects to that instead, and says so (an :class:`EmulatorFallbackWarning`, and
``base.connection_note``). The returned base drives the real dynamixel-sdk either way.
"""

from __future__ import annotations

import logging
import os
import warnings

from sim2d.hardware.discovery import candidate_ports, probe
from sim2d.hardware.driver import (
    Backend,
    DirectMotorsBackend,
    DriverOptions,
    DynamixelBase,
    OpenCRBackend,
)
from sim2d.hardware.emulator import Emulator
from sim2d.hardware.errors import HardwareError, NoPortError, NoStatusError

__all__ = ["connect", "EmulatorFallbackWarning", "PORT_ENV"]

#: Environment variable naming the robot's serial port.
PORT_ENV = "TURTLEBOT3_PORT"

_BACKENDS = ("auto", "opencr", "motors")
_log = logging.getLogger(__name__)


class EmulatorFallbackWarning(UserWarning):
    """No robot was found; the base drives the emulator."""


def _make_backend(name: str) -> Backend:
    return OpenCRBackend() if name == "opencr" else DirectMotorsBackend()


def connect(
    port: str | None = None,
    *,
    backend: str = "auto",
    emulator_fallback: bool = True,
    scan: bool = True,
    options: DriverOptions | None = None,
) -> DynamixelBase:
    """Connect to the TurtleBot3, or to the emulator when none is attached.

    Parameters
    ----------
    port : str, optional
        Serial port. Default: ``$TURTLEBOT3_PORT`` if set, else every candidate port.
        A port given here or in the environment is used as is: its errors are raised,
        never replaced by the emulator.
    backend : {"auto", "opencr", "motors"}
        ``"opencr"``: stock TurtleBot3 (OpenCR, ID 200); ``"motors"``: U2D2 + two XL430
        (IDs 1, 2); ``"auto"``: whichever answers (the emulator emulates an OpenCR).
    emulator_fallback : bool
        With no port given and no robot found, use the emulator (and warn) instead of
        raising.
    scan : bool
        Probe the candidate ports when no port is named. ``False`` touches no serial
        device at all (CI, notebooks under test): the emulator unless a port is named.
    options : DriverOptions, optional
        Limits, watchdog and timing of the base.

    Returns
    -------
    DynamixelBase
        ``base.is_emulated`` tells which; ``base.connection_note`` says why.

    Raises
    ------
    NoPortError, PortPermissionError, NoStatusError, WrongModelError
        From the port that was named, or when nothing was found and ``emulator_fallback``
        is false.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore")
    ...     base = connect(port=None, emulator_fallback=True)  # no robot in CI
    >>> base.is_emulated, base.backend.name
    (True, 'opencr')
    >>> base.close()
    """
    if backend not in _BACKENDS:
        raise ValueError(f"`backend` must be one of {_BACKENDS}, got {backend!r}")
    options = options or DriverOptions()
    named = port or os.environ.get(PORT_ENV) or None
    if named:
        name = backend
        if name == "auto":
            found = probe(named, baudrate=options.baudrate, margin_ms=options.timeout_margin_ms)
            if found.backend is None:
                raise NoStatusError(found.reason, path=named)
            name = found.backend
        base = DynamixelBase(named, _make_backend(name), options=options)
        base.connection_note = f"connected to the {name} TurtleBot3 on {named}"
        return base

    reasons: list[str] = []
    for candidate in candidate_ports() if scan else []:
        try:
            found = probe(candidate, baudrate=options.baudrate,
                          margin_ms=options.timeout_margin_ms)
        except HardwareError as e:
            reasons.append(str(e))
            continue
        if found.backend is None or backend not in ("auto", found.backend):
            reasons.append(f"{candidate}: {found.reason or f'found {found.backend}'}")
            continue
        base = DynamixelBase(candidate, _make_backend(found.backend), options=options)
        base.connection_note = f"connected to the {found.backend} TurtleBot3 on {candidate}"
        return base

    why = "; ".join(reasons) if reasons else (
        "no serial port /dev/ttyACM* or /dev/ttyUSB*" if scan else f"scan=False and no {PORT_ENV}"
    )
    if not emulator_fallback:
        raise NoPortError(f"no TurtleBot3 found ({why}); plug the robot in and power it, or "
                          f"set {PORT_ENV}")
    name = "opencr" if backend == "auto" else backend
    emulator = (Emulator.opencr() if name == "opencr" else Emulator.motors()).start()
    # the emulator shares this interpreter: allow it more time to answer
    emu_options = options if options.timeout_margin_ms else _with_margin(options, 50.0)
    base = DynamixelBase(emulator.port_name, _make_backend(name), options=emu_options,
                         emulator=emulator)
    note = (f"No TurtleBot3 found ({why}); using the Protocol 2.0 emulator ({name}) on "
            f"{emulator.port_name}. Nothing physical moves.")
    base.connection_note = note
    _log.info(note)
    warnings.warn(note, EmulatorFallbackWarning, stacklevel=2)
    return base


def _with_margin(options: DriverOptions, margin_ms: float) -> DriverOptions:
    from dataclasses import replace

    return replace(options, timeout_margin_ms=margin_ms)
