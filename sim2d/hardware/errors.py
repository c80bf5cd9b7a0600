"""Errors of the hardware cell: what went wrong between the host and the robot, and the fix.

Every class is a :class:`~workbench.errors.WorkbenchError`, so the CLI and notebooks show the
message without a traceback; ``path`` is the serial port.
"""

from __future__ import annotations

from workbench.errors import WorkbenchError

__all__ = [
    "HardwareError",
    "NoPortError",
    "PortPermissionError",
    "NoStatusError",
    "WrongModelError",
    "DeviceError",
    "LostConnectionError",
    "EmergencyStopError",
]


class HardwareError(WorkbenchError):
    """Base class of the errors a robot connection can raise."""


class NoPortError(HardwareError):
    """No serial port, or the named one does not exist."""


class PortPermissionError(HardwareError):
    """The port exists but this user may not open it."""


class NoStatusError(HardwareError):
    """A device did not answer (power, ID, baud rate, cable)."""


class WrongModelError(HardwareError):
    """A device answered with an unexpected model number."""


class DeviceError(HardwareError):
    """A device answered with an error in its status packet."""


class LostConnectionError(HardwareError):
    """The robot stopped answering while it was running."""


class EmergencyStopError(HardwareError):
    """A command was refused because the emergency stop is engaged."""


def dialout_hint() -> str:
    """The fix for a permission error on a serial port."""
    return (
        "add your user to the dialout group with `sudo usermod -aG dialout $USER`, "
        "then log out and back in"
    )


def no_status_hint(dxl_id: int, baudrate: int) -> str:
    """The fix when device ``dxl_id`` sends no status packet."""
    return (
        f"no status packet from ID {dxl_id} at {baudrate} bps: check that the robot is "
        "powered (battery or 12 V adapter, power switch on), the cable is plugged in, "
        "and the ID and baud rate are right"
    )
