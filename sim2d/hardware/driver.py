"""The physical TurtleBot3 as a :class:`~sim2d.base.Base`, over ROBOTIS' dynamixel-sdk.

Two wirings, two backends, one interface:

* :class:`OpenCRBackend`: a stock TurtleBot3. The host talks to the OpenCR board (ID 200,
  1 Mbps) running ``turtlebot3_core``: torque enable (149), the velocity command block
  (150..173, int32 in 0.01 m/s and 0.01 rad/s), present wheel velocities and positions
  (128..143), and the heartbeat (19) the firmware needs to accept commands.
* :class:`DirectMotorsBackend`: a U2D2 adapter and two XL430-W250-T (ID 1 left, ID 2 right)
  in velocity mode (Operating Mode 11 = 1), Goal Velocity (104) written with one
  GroupSyncWrite and Present Velocity + Position (128..135) read with one GroupSyncRead.

:class:`DynamixelBase` runs a control thread (50 Hz by default) that applies the Burger's
velocity and acceleration limits to the commanded twist, stops the wheels when
:meth:`~DynamixelBase.drive` has not been called for ``watchdog_timeout_s``, and integrates
wheel odometry from the encoders (4096 ticks per revolution, int32 wrap-around handled).
Leaving a ``with`` block, an exception, interpreter exit and :meth:`~DynamixelBase.close`
all stop the wheels and turn the torque off.

References
----------
ROBOTIS e-Manual: "DYNAMIXEL SDK" (Python API), "XL430-W250-T", "TurtleBot3 > OpenCR".
ROBOTIS-GIT/turtlebot3 ``turtlebot3_node`` (the ROS 2 host this mirrors: 100 ms heartbeat,
``linear.x * 100`` command scaling, odometry from the wheel encoders).
"""

from __future__ import annotations

import math
import threading
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler

from sim2d.base import BURGER, Base, Odometry
from sim2d.hardware import safety
from sim2d.hardware.control_tables import (
    OPENCR_HEARTBEAT_TIMEOUT_S,
    OPENCR_ID,
    OPENCR_MODEL_INFO_BURGER,
    OPENCR_MODEL_NUMBER,
    OPENCR_TURTLEBOT3,
    XL430_MODEL_NUMBER,
    XL430_W250_T,
)
from sim2d.hardware.discovery import check_model, open_port
from sim2d.hardware.errors import (
    DeviceError,
    EmergencyStopError,
    HardwareError,
    LostConnectionError,
    NoStatusError,
    WrongModelError,
    no_status_hint,
)
from sim2d.hardware.protocol import StatusError
from sim2d.hardware.safety import Limits, Watchdog, clamp_twist, ramp_twist
from sim2d.hardware.units import mps_to_raw_velocity, raw_velocity_to_mps, tick_delta, ticks_to_m

__all__ = [
    "DriverOptions",
    "WheelState",
    "Bus",
    "Backend",
    "OpenCRBackend",
    "DirectMotorsBackend",
    "DynamixelBase",
]

_ERROR_TEXT = {
    StatusError.RESULT_FAIL: "failed to process the instruction",
    StatusError.INSTRUCTION: "undefined or wrong instruction",
    StatusError.CRC: "CRC mismatch",
    StatusError.DATA_RANGE: "data out of range",
    StatusError.DATA_LENGTH: "wrong data length",
    StatusError.DATA_LIMIT: "value beyond its limit",
    StatusError.ACCESS: "address not writable/readable (EEPROM items need the torque off)",
}


@dataclass(frozen=True)
class DriverOptions:
    """Options of :class:`DynamixelBase`.

    Attributes
    ----------
    baudrate : int
        Bus speed, bps (1 Mbps for a TurtleBot3).
    control_period_s : float
        Period of the control thread (command ramp, watchdog, odometry), seconds.
    watchdog_timeout_s : float
        The wheels stop when no :meth:`DynamixelBase.drive` arrived for this long, seconds.
    limits : Limits
        Velocity and acceleration limits (the Burger's by default).
    retries : int
        Extra tries of a failed transaction before it counts as a failure.
    timeout_margin_ms : float
        Added to the SDK's status-packet timeout, ms (see :class:`~.discovery.TimeoutPort`).
    lost_after : int
        Consecutive failed control cycles after which the connection counts as lost.
    motor_watchdog_ms : int
        XL430 Bus Watchdog set by :class:`DirectMotorsBackend`, ms (multiple of 20, <= 2540;
        0 disables it).
    heartbeat_period_s : float
        How often :class:`OpenCRBackend` writes the heartbeat, seconds (firmware timeout 0.5).
    """

    baudrate: int = 1_000_000
    control_period_s: float = 0.02
    watchdog_timeout_s: float = 0.5
    limits: Limits = field(default_factory=Limits)
    retries: int = 2
    timeout_margin_ms: float = 0.0
    lost_after: int = 5
    motor_watchdog_ms: int = 500
    heartbeat_period_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("control_period_s", "watchdog_timeout_s", "heartbeat_period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"`{name}` must be a positive number of seconds, got {value}")
        if self.retries < 0 or self.lost_after < 1:
            raise ValueError("`retries` must be >= 0 and `lost_after` >= 1")
        if not 0 <= self.motor_watchdog_ms <= 2540:
            raise ValueError(
                f"`motor_watchdog_ms` must be in 0..2540, got {self.motor_watchdog_ms}"
            )


@dataclass(frozen=True)
class WheelState:
    """One reading of both wheels.

    Attributes
    ----------
    left_ticks, right_ticks : int
        Present Position registers, encoder ticks (int32, wrapping).
    left_raw, right_raw : int
        Present Velocity registers, 0.229 rpm units, positive forward.
    """

    left_ticks: int
    right_ticks: int
    left_raw: int
    right_raw: int


class Bus:
    """Transactions over dynamixel-sdk, with retries, a lock, and errors that say what to do."""

    def __init__(self, port, *, retries: int = 2) -> None:
        self.port = port
        self.packet = PacketHandler(2.0)
        self.retries = retries
        self.lock = threading.RLock()

    @property
    def name(self) -> str:
        return self.port.getPortName()

    def _fail(self, dxl_id: int, result: int) -> NoStatusError:
        return NoStatusError(
            f"{no_status_hint(dxl_id, self.port.getBaudRate())} "
            f"({self.packet.getTxRxResult(result)})",
            path=self.name,
        )

    def _check_error(self, dxl_id: int, error: int, what: str) -> None:
        code = error & 0x7F
        if code:
            raise DeviceError(
                f"ID {dxl_id} refused {what}: {_ERROR_TEXT.get(code, f'error {code}')}",
                path=self.name,
            )

    def ping(self, dxl_id: int) -> int:
        """Model number of ``dxl_id``."""
        with self.lock:
            for _ in range(self.retries + 1):
                model, result, _ = self.packet.ping(self.port, dxl_id)
                if result == COMM_SUCCESS:
                    return int(model)
        raise self._fail(dxl_id, result)

    def read(self, dxl_id: int, address: int, length: int) -> bytes:
        """``length`` bytes from ``address`` of ``dxl_id``."""
        with self.lock:
            for _ in range(self.retries + 1):
                data, result, error = self.packet.readTxRx(self.port, dxl_id, address, length)
                if result == COMM_SUCCESS and len(data) == length:
                    self._check_error(dxl_id, error, f"reading {length} bytes at {address}")
                    return bytes(data)
        raise self._fail(dxl_id, result)

    def write(self, dxl_id: int, address: int, data: bytes) -> None:
        """Write ``data`` at ``address`` of ``dxl_id`` and check the status packet."""
        with self.lock:
            for _ in range(self.retries + 1):
                result, error = self.packet.writeTxRx(self.port, dxl_id, address, len(data),
                                                      list(data))
                if result == COMM_SUCCESS:
                    self._check_error(dxl_id, error, f"writing {len(data)} bytes at {address}")
                    return
        raise self._fail(dxl_id, result)

    def sync_write(self, address: int, length: int, data: dict[int, bytes]) -> None:
        """One SYNC_WRITE of ``length`` bytes at ``address`` to every ID in ``data``."""
        with self.lock:
            group = GroupSyncWrite(self.port, self.packet, address, length)
            for dxl_id, value in data.items():
                group.addParam(dxl_id, list(value))
            result = group.txPacket()
        if result != COMM_SUCCESS:
            raise HardwareError(f"sync write failed ({self.packet.getTxRxResult(result)}); "
                                "unplug and replug the adapter", path=self.name)

    def sync_read(self, address: int, length: int, ids: tuple[int, ...]) -> dict[int, bytes]:
        """One SYNC_READ of ``length`` bytes at ``address`` from every ID in ``ids``."""
        with self.lock:
            result = COMM_SUCCESS
            missing = ids[0]
            for _ in range(self.retries + 1):
                group = GroupSyncRead(self.port, self.packet, address, length)
                for dxl_id in ids:
                    group.addParam(dxl_id)
                result = group.txRxPacket()
                absent = [i for i in ids if len(group.data_dict.get(i) or []) < length]
                if result == COMM_SUCCESS and not absent:
                    return {i: bytes(group.data_dict[i][:length]) for i in ids}
                missing = absent[0] if absent else ids[0]
        raise self._fail(missing, result)

    def close(self) -> None:
        with self.lock:
            if self.port.is_open:
                self.port.closePort()


class Backend(ABC):
    """How a wiring turns a twist into register writes and reads the wheels back."""

    name = "backend"

    def __init__(self) -> None:
        self.bus: Bus | None = None
        self.options = DriverOptions()

    def attach(self, bus: Bus, options: DriverOptions) -> None:
        self.bus, self.options = bus, options

    @abstractmethod
    def verify(self) -> dict[int, int]:
        """Ping the devices and check their models; returns ``{id: model_number}``."""

    @abstractmethod
    def enable(self) -> None:
        """Prepare the devices and turn the torque on, wheels stopped."""

    @abstractmethod
    def disable(self) -> None:
        """Stop the wheels and turn the torque off."""

    @abstractmethod
    def command(self, v_mps: float, w_radps: float) -> None:
        """Send the (already limited) twist."""

    @abstractmethod
    def read(self) -> WheelState:
        """Both wheels' positions and velocities."""

    def keepalive(self, now_s: float) -> None:  # noqa: B027 - optional hook
        """Called every control cycle (heartbeats)."""

    @property
    def device_timeout_s(self) -> float:
        """Host silence after which the device-side watchdog has stopped the wheels."""
        return math.inf

    def rearm(self) -> None:  # noqa: B027 - optional hook
        """Re-enable the device after its watchdog fired (the host was silent too long)."""

    @abstractmethod
    def torque_enabled(self) -> bool:
        """Read back whether the wheels' torque is on."""


class OpenCRBackend(Backend):
    """Stock TurtleBot3: the OpenCR board with ``turtlebot3_core`` (ID 200)."""

    name = "opencr"

    def __init__(self, dxl_id: int = OPENCR_ID) -> None:
        super().__init__()
        self.dxl_id = dxl_id
        self._beat = 0
        self._last_beat_s = -math.inf
        self.model_information = 0

    def verify(self) -> dict[int, int]:
        bus = self.bus
        model = bus.ping(self.dxl_id)
        check_model(bus.name, self.dxl_id, model, OPENCR_MODEL_NUMBER)
        info = OPENCR_TURTLEBOT3["model_information"]
        self.model_information = info.decode(bus.read(self.dxl_id, info.address, info.size))
        if self.model_information != OPENCR_MODEL_INFO_BURGER:
            raise WrongModelError(
                f"the OpenCR reports TurtleBot3 model information {self.model_information}, "
                "not 1 (Burger); these limits and wheel geometry are the Burger's: flash the "
                "Burger firmware (`./update.sh $OPENCR_PORT burger.opencr`)",
                path=bus.name,
            )
        return {self.dxl_id: model}

    def _write_item(self, name: str, value: int) -> None:
        item = OPENCR_TURTLEBOT3[name]
        self.bus.write(self.dxl_id, item.address, item.encode(value))

    def enable(self) -> None:
        self.keepalive(time.monotonic(), force=True)
        self.command(0.0, 0.0)
        self._write_item("motor_torque_enable", 1)

    def disable(self) -> None:
        try:
            self.command(0.0, 0.0)
        finally:
            self._write_item("motor_torque_enable", 0)

    def command(self, v_mps: float, w_radps: float) -> None:
        t = OPENCR_TURTLEBOT3
        lx, az = t["cmd_velocity_linear_x"], t["cmd_velocity_angular_z"]
        block = bytearray(az.address + az.size - lx.address)  # 150..173: six int32
        block[0:4] = lx.encode(round(v_mps * 100))
        block[az.address - lx.address :] = az.encode(round(w_radps * 100))
        self.bus.write(self.dxl_id, lx.address, bytes(block))

    def keepalive(self, now_s: float, force: bool = False) -> None:
        if force or now_s - self._last_beat_s >= self.options.heartbeat_period_s:
            self._beat = (self._beat + 1) % 256
            self._write_item("heartbeat", self._beat)
            self._last_beat_s = now_s

    @property
    def device_timeout_s(self) -> float:
        return OPENCR_HEARTBEAT_TIMEOUT_S

    def rearm(self) -> None:
        # the firmware zeroed its command; a fresh heartbeat reconnects it
        self.keepalive(time.monotonic(), force=True)

    def read(self) -> WheelState:
        t = OPENCR_TURTLEBOT3
        first = t["present_velocity_left"]
        last = t["present_position_right"]
        data = self.bus.read(self.dxl_id, first.address, last.address + last.size - first.address)

        def get(name: str) -> int:
            item = t[name]
            return item.decode(data[item.address - first.address :])

        return WheelState(get("present_position_left"), get("present_position_right"),
                          get("present_velocity_left"), get("present_velocity_right"))

    def torque_enabled(self) -> bool:
        item = OPENCR_TURTLEBOT3["motor_torque_enable"]
        return bool(self.bus.read(self.dxl_id, item.address, 1)[0])


class DirectMotorsBackend(Backend):
    """Two XL430-W250-T on a U2D2 (IDs 1 left, 2 right), velocity mode, sync read/write.

    Parameters
    ----------
    left_id, right_id : int
        Motor IDs.
    """

    name = "motors"

    def __init__(self, left_id: int = 1, right_id: int = 2) -> None:
        super().__init__()
        if left_id == right_id:
            raise ValueError(f"`left_id` and `right_id` must differ, got {left_id}")
        self.ids = (left_id, right_id)
        self.velocity_limit_raw = 265

    def verify(self) -> dict[int, int]:
        models = {}
        for dxl_id in self.ids:
            model = self.bus.ping(dxl_id)
            check_model(self.bus.name, dxl_id, model, XL430_MODEL_NUMBER)
            models[dxl_id] = model
        return models

    def _sync_item(self, name: str, values: tuple[int, int]) -> None:
        item = XL430_W250_T[name]
        self.bus.sync_write(item.address, item.size,
                            {i: item.encode(v) for i, v in zip(self.ids, values)})

    def _write_each(self, name: str, value: int) -> None:
        item = XL430_W250_T[name]
        for dxl_id in self.ids:
            self.bus.write(dxl_id, item.address, item.encode(value))

    def enable(self) -> None:
        t = XL430_W250_T
        self._write_each("torque_enable", 0)  # EEPROM (operating mode) needs the torque off
        self._write_each("operating_mode", 1)  # velocity control
        limits = []
        for dxl_id in self.ids:
            item = t["velocity_limit"]
            limits.append(item.decode(self.bus.read(dxl_id, item.address, item.size)))
        self.velocity_limit_raw = min(limits)
        self._write_each("bus_watchdog", 0)  # clears a tripped watchdog
        self._write_each("goal_velocity", 0)
        self._write_each("torque_enable", 1)
        if self.options.motor_watchdog_ms:
            self._write_each("bus_watchdog", max(1, self.options.motor_watchdog_ms // 20))

    @property
    def device_timeout_s(self) -> float:
        ms = self.options.motor_watchdog_ms
        return ms / 1000.0 if ms else math.inf

    def rearm(self) -> None:
        # a tripped Bus Watchdog locks Goal Velocity until the watchdog is written again
        self._write_each("bus_watchdog", 0)
        self._write_each("goal_velocity", 0)
        if self.options.motor_watchdog_ms:
            self._write_each("bus_watchdog", max(1, self.options.motor_watchdog_ms // 20))

    def disable(self) -> None:
        try:
            self._sync_item("goal_velocity", (0, 0))
        finally:
            self._write_each("torque_enable", 0)

    def command(self, v_mps: float, w_radps: float) -> None:
        half = w_radps * BURGER.wheel_separation_m / 2.0
        lim = self.velocity_limit_raw
        raw = tuple(
            int(min(max(round(mps_to_raw_velocity(v)), -lim), lim))
            for v in (v_mps - half, v_mps + half)
        )
        self._sync_item("goal_velocity", raw)

    def read(self) -> WheelState:
        t = XL430_W250_T
        vel, pos = t["present_velocity"], t["present_position"]
        data = self.bus.sync_read(vel.address, vel.size + pos.size, self.ids)
        left, right = (data[i] for i in self.ids)
        return WheelState(pos.decode(left[4:]), pos.decode(right[4:]),
                          vel.decode(left), vel.decode(right))

    def torque_enabled(self) -> bool:
        item = XL430_W250_T["torque_enable"]
        return all(self.bus.read(i, item.address, 1)[0] for i in self.ids)


class DynamixelBase(Base):
    """A physical TurtleBot3 Burger behind the :class:`~sim2d.base.Base` interface.

    Parameters
    ----------
    port : str
        Serial port (``/dev/ttyACM0`` for the OpenCR, ``/dev/ttyUSB0`` for a U2D2, or an
        emulator's :attr:`~sim2d.hardware.emulator.Emulator.port_name`).
    backend : Backend
        :class:`OpenCRBackend` or :class:`DirectMotorsBackend`.
    options : DriverOptions, optional
        Limits, watchdog and timing.
    emulator : Emulator, optional
        An emulator this base owns: stopped by :meth:`close`.

    Examples
    --------
    >>> from sim2d.hardware.emulator import Emulator
    >>> emu = Emulator.opencr().start()
    >>> with DynamixelBase(emu.port_name, OpenCRBackend(), emulator=emu) as base:
    ...     base.drive(0.1, 0.0)
    ...     time.sleep(0.3)
    ...     moved = base.odometry().x_m > 0.0
    >>> moved, emu.running
    (True, False)
    """

    def __init__(self, port: str, backend: Backend, *, options: DriverOptions | None = None,
                 emulator=None) -> None:
        self.options = options or DriverOptions()
        self.backend = backend
        self.emulator = emulator
        self.port_name = port
        self._lock = threading.RLock()
        self._target = (0.0, 0.0)
        self._sent = (0.0, 0.0)
        self._pose = (0.0, 0.0, 0.0)
        self._twist = (0.0, 0.0)
        self._stamp = time.monotonic()
        self._ticks: tuple[int, int] | None = None
        self._lost: LostConnectionError | None = None
        self._estop = False
        self._closed = False
        self._failures = 0
        self.cycles = 0
        self.watchdog = Watchdog(self.options.watchdog_timeout_s)
        self.watchdog_trips = 0
        self.device_watchdog_trips = 0
        self._last_ok = time.monotonic()
        self.bus: Bus | None = None
        self.models: dict[int, int] = {}
        self.connection_note = f"connected to the {backend.name} backend on {port}"
        self._stop_loop = threading.Event()
        self._thread: threading.Thread | None = None
        safety.register(self)  # before the devices are armed: its first call can be slow
        try:
            self._open()
        except BaseException:
            safety.unregister(self)
            if self.bus is not None and self.bus.port.is_open:
                try:  # half-initialised (torque may already be on): leave it safe
                    self.backend.disable()
                except Exception:  # noqa: BLE001 - the original error matters more
                    pass
            self._close_port()
            if emulator is not None:
                emulator.stop()
            raise
        self._start_loop()

    # -- connection -------------------------------------------------------------------------
    def _open(self) -> None:
        port = open_port(self.port_name, baudrate=self.options.baudrate,
                         margin_ms=self.options.timeout_margin_ms)
        self.bus = Bus(port, retries=self.options.retries)
        self.backend.attach(self.bus, self.options)
        self.models = self.backend.verify()
        self.backend.enable()
        state = self.backend.read()
        self._ticks = (state.left_ticks, state.right_ticks)
        self._sent = (0.0, 0.0)
        self._target = (0.0, 0.0)
        self._failures = 0
        self._lost = None
        self._last_ok = time.monotonic()

    def _close_port(self) -> None:
        if self.bus is not None:
            try:
                self.bus.close()
            except Exception:  # noqa: BLE001 - closing a dead port
                pass

    def _start_loop(self) -> None:
        self._stop_loop.clear()
        self._thread = threading.Thread(target=self._loop, name="dxl-base-control", daemon=True)
        self._thread.start()

    def _halt_loop(self) -> None:
        self._stop_loop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None

    def reconnect(self) -> None:
        """Re-open the port and re-initialise the devices after a lost connection.

        The pose is kept; the encoder reference is re-read so the odometry does not jump.
        """
        with self._lock:
            self._halt_loop()
            self._close_port()
            self._open()
            self._stamp = time.monotonic()
        self._start_loop()

    @property
    def connected(self) -> bool:
        """The control loop is talking to the robot."""
        return self._lost is None and not self._closed

    @property
    def lost(self) -> LostConnectionError | None:
        """Why the connection was lost, or ``None``."""
        return self._lost

    @property
    def is_emulated(self) -> bool:
        return self.emulator is not None

    # -- control loop ---------------------------------------------------------------------------
    def _loop(self) -> None:
        period = self.options.control_period_s
        last = time.monotonic()
        deadline = last + period
        while not self._stop_loop.wait(max(0.0, deadline - time.monotonic())):
            now = time.monotonic()
            deadline += period  # fixed rate; after a stall, restart from now (no burst)
            if deadline < now:
                deadline = now + period
            # a stalled cycle (busy host) must not turn into one big velocity step
            dt, last = min(now - last, 2.0 * period), now
            if self._lost is not None:
                continue
            try:
                with self._lock:
                    self._cycle(now, dt)
                self._failures = 0
            except HardwareError as e:
                self._failures += 1
                if self._failures >= self.options.lost_after:
                    self._lost = LostConnectionError(
                        f"lost the connection to the robot ({e.reason}); the device-side "
                        "watchdog stops the wheels. Check the cable and power, then call "
                        "base.reconnect()",
                        path=self.port_name,
                    )

    def _cycle(self, now: float, dt: float) -> None:
        if now - self._last_ok > 0.8 * self.backend.device_timeout_s:
            # the host was silent long enough for the device-side watchdog to stop the
            # wheels: re-arm it and ramp up again from standstill
            self.backend.rearm()
            self._sent = (0.0, 0.0)
            self.device_watchdog_trips += 1
        self.backend.keepalive(now)
        target = self._target
        if self._estop:
            target = (0.0, 0.0)
        elif self.watchdog.expired and target != (0.0, 0.0):
            self._target = target = (0.0, 0.0)
            self.watchdog_trips += 1
        cmd = ramp_twist(target, self._sent, dt, self.options.limits)
        if cmd != self._sent or self.cycles % 25 == 0:
            self.backend.command(*cmd)
            self._sent = cmd
        self._integrate(self.backend.read(), now)
        self._last_ok = time.monotonic()
        self.cycles += 1

    def _integrate(self, state: WheelState, now: float) -> None:
        if self._ticks is None:
            self._ticks = (state.left_ticks, state.right_ticks)
        dl = ticks_to_m(tick_delta(state.left_ticks, self._ticks[0]))
        dr = ticks_to_m(tick_delta(state.right_ticks, self._ticks[1]))
        self._ticks = (state.left_ticks, state.right_ticks)
        x, y, th = self._pose
        ds = 0.5 * (dl + dr)
        dth = (dr - dl) / BURGER.wheel_separation_m
        mid = th + 0.5 * dth
        x += ds * math.cos(mid)
        y += ds * math.sin(mid)
        th = math.atan2(math.sin(th + dth), math.cos(th + dth))
        self._pose = (x, y, th)
        vl, vr = raw_velocity_to_mps(state.left_raw), raw_velocity_to_mps(state.right_raw)
        self._twist = (0.5 * (vl + vr), (vr - vl) / BURGER.wheel_separation_m)
        self._stamp = now

    def _raise_if_unusable(self) -> None:
        if self._closed:
            raise HardwareError("the base is closed; connect again", path=self.port_name)
        if self._lost is not None:
            raise self._lost

    # -- Base interface ---------------------------------------------------------------------------
    def drive(self, v_mps: float, w_radps: float) -> None:
        """Command ``v_mps`` (m/s) and ``w_radps`` (rad/s), clamped to the Burger's limits.

        The control thread ramps towards the command within the acceleration limits; the
        command holds for ``watchdog_timeout_s`` and must be repeated to keep moving.

        Raises
        ------
        EmergencyStopError
            The emergency stop is engaged (:meth:`release` it first).
        LostConnectionError
            The robot stopped answering (:meth:`reconnect`).
        """
        self._raise_if_unusable()
        if self._estop:
            raise EmergencyStopError("the emergency stop is engaged; call base.release() "
                                     "when the robot is safe to move", path=self.port_name)
        v, w = clamp_twist(float(v_mps), float(w_radps), self.options.limits)
        with self._lock:
            self._target = (v, w)
            self.watchdog.kick()

    def odometry(self) -> Odometry:
        """Pose and twist integrated from the wheel encoders (monotonic-clock stamp)."""
        self._raise_if_unusable()
        with self._lock:
            x, y, th = self._pose
            v, w = self._twist
            return Odometry(x, y, th, v, w, self._stamp)

    def wheel_state(self) -> WheelState:
        """Read the wheels now (raw registers)."""
        self._raise_if_unusable()
        with self._lock:
            return self.backend.read()

    def reset_odometry(self) -> None:
        """Put the odometry frame at the robot's present pose."""
        with self._lock:
            self._pose = (0.0, 0.0, 0.0)

    def stop(self) -> None:
        """Stop the wheels now (no ramp) and keep them stopped until the next :meth:`drive`."""
        with self._lock:
            self._target = (0.0, 0.0)
            if self._closed or self._lost is not None or self.bus is None:
                return
            self.backend.command(0.0, 0.0)
            self._sent = (0.0, 0.0)

    def emergency_stop(self) -> None:
        """Stop, turn the torque off and refuse :meth:`drive` until :meth:`release`."""
        self._estop = True
        with self._lock:
            self._target = (0.0, 0.0)
            if self._closed or self.bus is None:
                return
            try:
                self.backend.disable()
                self._sent = (0.0, 0.0)
            except HardwareError:
                pass  # the device-side watchdog still stops the wheels

    @property
    def estopped(self) -> bool:
        return self._estop

    def release(self) -> None:
        """Undo :meth:`emergency_stop`: torque on, wheels stopped, commands accepted."""
        self._raise_if_unusable()
        with self._lock:
            self.backend.enable()
            self._sent = (0.0, 0.0)
            self._estop = False

    def torque_enabled(self) -> bool:
        """Read back from the device whether the wheels' torque is on."""
        with self._lock:
            return self.backend.torque_enabled()

    def safe_shutdown(self) -> None:
        """Stop, torque off, close; never raises (exit hooks)."""
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    def close(self) -> None:
        """Stop the wheels, turn the torque off, close the port (and an owned emulator)."""
        if self._closed:
            return
        self._halt_loop()
        with self._lock:
            self._closed = True
            try:
                if self.bus is not None and self._lost is None:
                    for attempt in range(3):  # best effort: this is the last word to the robot
                        try:
                            self.backend.disable()
                            break
                        except HardwareError:
                            if attempt == 2:
                                raise
            except HardwareError:
                pass  # the device-side watchdog stops the wheels
            finally:
                self._close_port()
                safety.unregister(self)
                if self.emulator is not None:
                    self.emulator.stop()

    def __exit__(self, *exc: object) -> None:
        # stop + torque off whatever happened inside the block (Base.__exit__ would raise
        # from stop() on a lost connection and skip close)
        self.close()

    def status(self) -> dict[str, object]:
        """A snapshot for displays: connection, backend, pose, twist, watchdog."""
        odo = Odometry(*self._pose, *self._twist, self._stamp)
        return {
            "port": self.port_name,
            "backend": self.backend.name,
            "emulated": self.is_emulated,
            "connected": self.connected,
            "estop": self._estop,
            "lost": None if self._lost is None else self._lost.reason,
            "odometry": odo,
            "command": self._sent,
            "watchdog_trips": self.watchdog_trips,
            "device_watchdog_trips": self.device_watchdog_trips,
            "since_command_s": self.watchdog.since_kick_s,
        }
