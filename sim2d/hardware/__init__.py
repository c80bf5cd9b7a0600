"""The physical TurtleBot3 over dynamixel-sdk, with the same Base interface as the simulation.

>>> from sim2d.hardware import connect
>>> base = connect()  # doctest: +SKIP

``base`` is the robot if one is attached, else the Protocol 2.0 emulator (and a warning says
so). See ``docs/hardware.md`` and ``notebooks/08_hardware_turtlebot.ipynb``.

Modules: :mod:`~.protocol` (Protocol 2.0 packets), :mod:`~.control_tables` (XL430-W250-T and
OpenCR ``turtlebot3_core``), :mod:`~.units` (conversions, kinematics), :mod:`~.emulator`
(device bus on a pty), :mod:`~.driver` (:class:`DynamixelBase`, two backends),
:mod:`~.safety` (limits, watchdog, exit hooks), :mod:`~.discovery` (ports, ping, models),
:mod:`~.connect`, :mod:`~.widgets` (emergency stop), :mod:`~.drills` (square, navigator goal).
"""

from sim2d.hardware.connect import EmulatorFallbackWarning, connect
from sim2d.hardware.discovery import candidate_ports, probe
from sim2d.hardware.drills import SquareOptions, drive_square, in_background, navigate_to
from sim2d.hardware.driver import (
    DirectMotorsBackend,
    DriverOptions,
    DynamixelBase,
    OpenCRBackend,
    WheelState,
)
from sim2d.hardware.emulator import Emulator
from sim2d.hardware.errors import (
    DeviceError,
    EmergencyStopError,
    HardwareError,
    LostConnectionError,
    NoPortError,
    NoStatusError,
    PortPermissionError,
    WrongModelError,
)
from sim2d.hardware.safety import Limits

__all__ = [
    "connect",
    "EmulatorFallbackWarning",
    "candidate_ports",
    "probe",
    "DynamixelBase",
    "DriverOptions",
    "OpenCRBackend",
    "DirectMotorsBackend",
    "WheelState",
    "Emulator",
    "Limits",
    "SquareOptions",
    "drive_square",
    "navigate_to",
    "in_background",
    "HardwareError",
    "NoPortError",
    "PortPermissionError",
    "NoStatusError",
    "WrongModelError",
    "DeviceError",
    "LostConnectionError",
    "EmergencyStopError",
]
