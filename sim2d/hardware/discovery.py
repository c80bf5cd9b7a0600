"""Find the robot: candidate serial ports, opening them, pinging devices, checking models.

Each failure a user can meet at a desk has its own error (all
:class:`~workbench.errors.WorkbenchError` subclasses from :mod:`sim2d.hardware.errors`) and
its fix in the message: no port (plug the USB cable in), permission denied (the dialout
group), no status packet (power, ID, baud rate), wrong model.
"""

from __future__ import annotations

import errno
import glob
import os
import select
from dataclasses import dataclass, field

import serial
from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

from sim2d.hardware.control_tables import OPENCR_ID, OPENCR_MODEL_NUMBER, XL430_MODEL_NUMBER
from sim2d.hardware.errors import (
    NoPortError,
    NoStatusError,
    PortPermissionError,
    WrongModelError,
    dialout_hint,
    no_status_hint,
)

__all__ = [
    "PORT_PATTERNS",
    "candidate_ports",
    "open_port",
    "ping",
    "check_model",
    "ProbeResult",
    "probe",
    "TimeoutPort",
    "NoPortError",
    "PortPermissionError",
    "NoStatusError",
    "WrongModelError",
]

#: Where USB serial adapters appear on Linux: the OpenCR is a CDC-ACM device, the U2D2 an FTDI.
PORT_PATTERNS = ("/dev/ttyACM*", "/dev/ttyUSB*")

_MODEL_NAMES = {OPENCR_MODEL_NUMBER: "OpenCR (turtlebot3_core)", XL430_MODEL_NUMBER: "XL430-W250-T"}


def candidate_ports(patterns: tuple[str, ...] = PORT_PATTERNS) -> list[str]:
    """Serial ports a TurtleBot3 could be on, sorted (``/dev/ttyACM0`` first).

    Examples
    --------
    >>> candidate_ports(("/nonexistent/tty*",))
    []
    """
    found: list[str] = []
    for pattern in patterns:
        found += sorted(glob.glob(pattern))
    return found


class TimeoutPort(PortHandler):
    """dynamixel-sdk's ``PortHandler`` with a timeout margin and a polling wait.

    The SDK waits ``2 * 16 + 2`` ms plus the transfer time for a status packet, tuned for a
    USB latency timer of 16 ms. A busy host (or the emulator sharing the interpreter) can need
    more; ``margin_ms`` is added to every packet timeout, trading a slower failure for fewer
    false timeouts.

    The SDK also waits for a status packet by calling ``readPort`` in a tight loop on a
    non-blocking port, which keeps a CPU core (and Python's GIL) busy for the whole wait.
    Here ``readPort`` first waits up to ``poll_s`` for the port to become readable, so the
    wait sleeps in ``select`` instead: less CPU on a Raspberry Pi, and other threads (the
    control loop, the emulator) run meanwhile. The SDK's own timeout logic is unchanged.
    """

    def __init__(self, port_name: str, margin_ms: float = 0.0, poll_s: float = 0.001) -> None:
        super().__init__(port_name)
        self.margin_ms = float(margin_ms)
        self.poll_s = float(poll_s)

    def readPort(self, length):  # noqa: N802 - SDK name
        ser = self.ser
        if self.poll_s > 0 and ser is not None and ser.in_waiting == 0:
            try:
                select.select([ser.fileno()], [], [], self.poll_s)
            except (OSError, ValueError):
                pass  # closed underneath us: let the SDK's read report it
        return super().readPort(length)

    def setPacketTimeout(self, packet_length):  # noqa: N802 - SDK name
        super().setPacketTimeout(packet_length)
        self.packet_timeout += self.margin_ms

    def setPacketTimeoutMillis(self, msec):  # noqa: N802 - SDK name
        super().setPacketTimeoutMillis(msec + self.margin_ms)


def open_port(port_name: str, *, baudrate: int = 1_000_000, margin_ms: float = 0.0) -> PortHandler:
    """Open ``port_name`` at ``baudrate`` with dynamixel-sdk.

    Raises
    ------
    NoPortError
        The port does not exist or the baud rate is not one the SDK supports.
    PortPermissionError
        The user may not open it (the dialout group).

    Examples
    --------
    >>> open_port("/dev/ttyNOPE0")
    Traceback (most recent call last):
    ...
    sim2d.hardware.errors.NoPortError: /dev/ttyNOPE0: no such serial port; plug the robot's USB \
cable in (the OpenCR appears as /dev/ttyACM*, a U2D2 as /dev/ttyUSB*) or pass the right port
    """
    if not os.path.exists(port_name):
        raise NoPortError(
            "no such serial port; plug the robot's USB cable in (the OpenCR appears as "
            "/dev/ttyACM*, a U2D2 as /dev/ttyUSB*) or pass the right port",
            path=port_name,
        )
    if not os.access(port_name, os.R_OK | os.W_OK):
        raise PortPermissionError(f"permission denied; {dialout_hint()}", path=port_name)
    port = TimeoutPort(port_name, margin_ms)
    try:
        ok = port.openPort() and port.setBaudRate(baudrate)
    except serial.SerialException as e:
        if getattr(e, "errno", None) in (errno.EACCES, errno.EPERM):
            raise PortPermissionError(f"permission denied; {dialout_hint()}",
                                      path=port_name) from e
        if getattr(e, "errno", None) == errno.EBUSY:
            raise NoPortError("the port is busy: close the other program using it "
                              "(another notebook kernel, a ROS node)", path=port_name) from e
        raise NoPortError(f"cannot open the port ({e}); unplug and replug the cable",
                          path=port_name) from e
    if not ok:
        if port.is_open:
            port.closePort()
        raise NoPortError(
            f"baud rate {baudrate} is not supported by dynamixel-sdk; use 1000000 for a "
            "TurtleBot3 (57600 is the factory setting of a new XL430)",
            path=port_name,
        )
    return port


def ping(port: PortHandler, dxl_id: int, *, packet: PacketHandler | None = None,
         retries: int = 1) -> int:
    """Ping device ``dxl_id``; returns its model number.

    Raises
    ------
    NoStatusError
        No (valid) status packet after ``retries + 1`` tries.
    """
    packet = packet or PacketHandler(2.0)
    result = COMM_SUCCESS
    for _ in range(retries + 1):
        model, result, _ = packet.ping(port, dxl_id)
        if result == COMM_SUCCESS:
            return int(model)
    raise NoStatusError(
        f"{no_status_hint(dxl_id, port.getBaudRate())} ({packet.getTxRxResult(result)})",
        path=port.getPortName(),
    )


def check_model(port_name: str, dxl_id: int, model: int, expected: int) -> None:
    """Raise :class:`WrongModelError` unless ``model == expected``."""
    if model != expected:
        got = _MODEL_NAMES.get(model, "an unknown device")
        raise WrongModelError(
            f"ID {dxl_id} is model {model} ({got}), expected {expected} "
            f"({_MODEL_NAMES.get(expected, '?')}); check the IDs (left wheel 1, right 2, "
            "OpenCR 200) and pick the backend that matches the wiring ('opencr' or 'motors')",
            path=port_name,
        )


@dataclass(frozen=True)
class ProbeResult:
    """What :func:`probe` found on a port.

    Attributes
    ----------
    port : str
        Serial port.
    backend : str or None
        ``"opencr"`` (stock TurtleBot3), ``"motors"`` (two XL430 on a U2D2) or ``None``.
    models : dict
        ``{id: model_number}`` of every device that answered.
    reason : str
        Why ``backend`` is ``None``, empty otherwise.
    """

    port: str
    backend: str | None
    models: dict[int, int] = field(default_factory=dict)
    reason: str = ""


def probe(port_name: str, *, baudrate: int = 1_000_000, margin_ms: float = 0.0,
          retries: int = 1) -> ProbeResult:
    """Which TurtleBot3 set-up answers on ``port_name``.

    Pings the OpenCR (ID 200), then the wheel motors (IDs 1 and 2), each up to
    ``retries + 1`` times. Port errors
    (:class:`NoPortError`, :class:`PortPermissionError`) are raised; silence and wrong
    models are returned as ``backend=None`` with a ``reason``.
    """
    port = open_port(port_name, baudrate=baudrate, margin_ms=margin_ms)
    packet = PacketHandler(2.0)
    models: dict[int, int] = {}
    try:
        for dxl_id in (OPENCR_ID, 1, 2):
            for _ in range(retries + 1):
                model, result, _ = packet.ping(port, dxl_id)
                if result == COMM_SUCCESS:
                    models[dxl_id] = int(model)
                    break
    finally:
        port.closePort()
    if models.get(OPENCR_ID) == OPENCR_MODEL_NUMBER:
        return ProbeResult(port_name, "opencr", models)
    if models.get(1) == XL430_MODEL_NUMBER and models.get(2) == XL430_MODEL_NUMBER:
        return ProbeResult(port_name, "motors", models)
    if not models:
        return ProbeResult(port_name, None, models, no_status_hint(OPENCR_ID, baudrate))
    return ProbeResult(port_name, None, models,
                       f"unexpected devices {models} (ID: model number); expected the OpenCR "
                       f"(ID 200, model {OPENCR_MODEL_NUMBER}) or XL430s (IDs 1, 2, model "
                       f"{XL430_MODEL_NUMBER})")
