"""A DYNAMIXEL Protocol 2.0 device bus on a pseudo-terminal, for tests and robot-free notebooks.

:class:`Emulator` opens a pty pair, puts it in raw mode and serves the master side from a
background thread; the slave side's path (:attr:`Emulator.port_name`, e.g. ``/dev/pts/3``)
is what dynamixel-sdk's ``PortHandler`` opens, exactly as it would open ``/dev/ttyACM0``.
On the bus sit either the OpenCR board with the stock TurtleBot3 firmware (ID 200) or two
XL430-W250-T wheel motors (IDs 1 and 2), with their control tables
(:mod:`sim2d.hardware.control_tables`) and simple wheel dynamics: the wheel velocity tracks
its goal through a first-order lag of time constant ``tau_s`` and the encoder position
integrates it (int32 register, wrapping).

Instructions served: PING (unicast and broadcast), READ, WRITE, SYNC_READ, SYNC_WRITE,
BULK_READ, BULK_WRITE; anything else gets an Instruction Error status. Device rules the
driver must respect are enforced: read-only items (Access Error), EEPROM items only with the
torque off (Access Error), Goal Velocity within Velocity Limit (Data Limit Error), the
XL430 Bus Watchdog (98, units of 20 ms: no packet for that long stops the wheel and locks
Goal Velocity until the watchdog is written again), and the OpenCR heartbeat (19): the
firmware zeroes the velocity command when the heartbeat byte has not changed for 0.5 s.

Fault injection, for the error paths: :meth:`Emulator.drop_next` (status packets lost),
:meth:`Emulator.corrupt_next` (status packets with a wrong CRC), ``drop_probability``
(random loss, seeded by ``rng``), :meth:`Emulator.silence` / :meth:`Emulator.resume` (a
device that stops answering, e.g. a cable pulled mid-run), and ``model_number=`` (a device
that is not the expected model); :meth:`Emulator.clear_faults` cancels them.

References
----------
ROBOTIS e-Manual, "DYNAMIXEL Protocol 2.0" and "XL430-W250-T".
ROBOTIS-GIT/OpenCR, ``libraries/turtlebot3_ros2/src/turtlebot3/turtlebot3.cpp`` and
``turtlebot3_motor_driver.cpp`` (the firmware this emulates: command units, clamping,
heartbeat).
"""

from __future__ import annotations

import math
import os
import select
import threading
import time
import tty
from dataclasses import dataclass, field

import numpy as np

from sim2d.base import BURGER
from sim2d.hardware.control_tables import (
    OPENCR_HEARTBEAT_TIMEOUT_S,
    OPENCR_ID,
    OPENCR_TURTLEBOT3,
    XL430_W250_T,
    ControlTable,
)
from sim2d.hardware.protocol import (
    BROADCAST_ID,
    Instruction,
    Packet,
    PacketParser,
    StatusError,
    encode_status,
)
from sim2d.hardware.units import RPM_PER_UNIT, mps_to_raw_velocity, to_int32

__all__ = ["Emulator", "EmulatedDevice", "EmulatedXL430", "EmulatedOpenCR", "WheelModel"]

_TICKS_PER_UNIT_S = RPM_PER_UNIT / 60.0 * BURGER.ticks_per_rev  # ticks/s per 0.229 rpm
# OpenCR firmware limits (turtlebot3.cpp / turtlebot3_motor_driver.cpp)
_FW_MAX_RPM = 61
_FW_TURNING_RADIUS_M = 0.080
_FW_MAX_LINEAR = BURGER.wheel_radius_m * 2 * math.pi * _FW_MAX_RPM / 60
_FW_MAX_ANGULAR = _FW_MAX_LINEAR / _FW_TURNING_RADIUS_M
_FW_LIMIT_RAW = 337


@dataclass
class WheelModel:
    """One wheel: velocity with a first-order lag towards its goal, position integrating it.

    Attributes
    ----------
    tau_s : float
        Time constant of the velocity response, seconds.
    velocity_raw : float
        Present velocity, 0.229 rpm units.
    position_ticks : float
        Encoder position, ticks (unwrapped; the register wraps it to int32).
    """

    tau_s: float = 0.05
    velocity_raw: float = 0.0
    position_ticks: float = 0.0

    def step(self, goal_raw: float, dt_s: float) -> None:
        """Advance ``dt_s`` seconds towards ``goal_raw`` (exact for a constant goal)."""
        if dt_s <= 0:
            return
        a = math.exp(-dt_s / self.tau_s) if self.tau_s > 0 else 0.0
        v0 = self.velocity_raw
        v1 = goal_raw + (v0 - goal_raw) * a
        # integral of the exponential approach over the step
        if self.tau_s > 0:
            dist = goal_raw * dt_s + (v0 - goal_raw) * self.tau_s * (1.0 - a)
        else:
            dist = goal_raw * dt_s
        self.position_ticks += dist * _TICKS_PER_UNIT_S
        self.velocity_raw = v1


@dataclass
class EmulatedDevice:
    """A device on the bus: an ID and the bytes of its control table."""

    dxl_id: int
    table: ControlTable
    model_number: int | None = None
    memory: bytearray = field(init=False, repr=False)
    last_packet_s: float = field(init=False, default_factory=time.monotonic)

    def __post_init__(self) -> None:
        self.memory = bytearray(self.table.size)
        for item in self.table.items:
            self.set(item.name, item.default)
        self.set("model_number", self.table.model_number if self.model_number is None
                 else self.model_number)
        if "id" in self.table:
            self.set("id", self.dxl_id)

    # -- register access (device side, no rules) ---------------------------------------
    def get(self, name: str) -> int:
        item = self.table[name]
        return item.decode(self.memory[item.address : item.address + item.size])

    def set(self, name: str, value: int) -> None:
        item = self.table[name]
        if item.signed:
            value = to_int32(value) if item.size == 4 else value
        else:
            value = int(value) % (1 << (8 * item.size))
        self.memory[item.address : item.address + item.size] = item.encode(value)

    # -- host side ------------------------------------------------------------------------
    @property
    def firmware_version(self) -> int:
        return self.get("firmware_version")

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """Serve a READ: ``(error, data)``."""
        if length < 1 or address < 0 or address + length > self.table.size:
            return StatusError.ACCESS, b""
        return StatusError.NONE, bytes(self.memory[address : address + length])

    def write(self, address: int, data: bytes) -> int:
        """Serve a WRITE: the error number (0 on success)."""
        if not data or address < 0 or address + len(data) > self.table.size:
            return StatusError.ACCESS
        if not self.table.writable(address, len(data)):
            return StatusError.ACCESS
        err = self.check_write(address, data)
        if err:
            return err
        self.memory[address : address + len(data)] = data
        self.on_write(address, len(data))
        return StatusError.NONE

    def check_write(self, address: int, data: bytes) -> int:
        """Device-specific rules; 0 allows the write."""
        return StatusError.NONE

    def on_write(self, address: int, length: int) -> None:
        """React to a write (firmware callbacks)."""

    def touched(self, now_s: float) -> None:
        """A packet addressed to this device arrived at ``now_s``."""
        self.last_packet_s = now_s

    def step(self, dt_s: float, now_s: float) -> None:
        """Advance the device's physics by ``dt_s`` seconds."""


def _overlaps(address: int, length: int, item_address: int, item_size: int) -> bool:
    return address < item_address + item_size and item_address < address + length


@dataclass
class EmulatedXL430(EmulatedDevice):
    """An XL430-W250-T in any mode; the wheel moves only in velocity mode with torque on."""

    table: ControlTable = XL430_W250_T
    tau_s: float = 0.05
    initial_position_ticks: int = 0
    wheel: WheelModel = field(init=False)
    watchdog_tripped: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.wheel = WheelModel(self.tau_s, 0.0, float(self.initial_position_ticks))
        self.set("present_position", self.initial_position_ticks)

    def check_write(self, address: int, data: bytes) -> int:
        t = self.table
        if self.get("torque_enable") and address < t["torque_enable"].address:
            return StatusError.ACCESS  # EEPROM is locked while the torque is on
        gv = t["goal_velocity"]
        if _overlaps(address, len(data), gv.address, gv.size):
            if self.watchdog_tripped:
                return StatusError.DATA_LIMIT
            buf = bytearray(self.memory)
            buf[address : address + len(data)] = data
            goal = gv.decode(buf[gv.address : gv.address + gv.size])
            if abs(goal) > self.get("velocity_limit"):
                return StatusError.DATA_LIMIT
        return StatusError.NONE

    def on_write(self, address: int, length: int) -> None:
        wd = self.table["bus_watchdog"]
        if _overlaps(address, length, wd.address, wd.size):
            self.watchdog_tripped = False
        te = self.table["torque_enable"]
        if _overlaps(address, length, te.address, te.size) and not self.get("torque_enable"):
            self.set("goal_velocity", 0)

    def step(self, dt_s: float, now_s: float) -> None:
        wd = self.get("bus_watchdog")
        if 0 < wd < 128 and not self.watchdog_tripped and now_s - self.last_packet_s > wd * 0.020:
            self.watchdog_tripped = True
            self.set("goal_velocity", 0)
            self.set("bus_watchdog", -1)
        moving = self.get("torque_enable") == 1 and self.get("operating_mode") == 1
        goal = float(self.get("goal_velocity")) if moving else 0.0
        if self.get("drive_mode") & 1:
            goal = -goal
        self.wheel.step(goal, dt_s)
        sign = -1.0 if self.get("drive_mode") & 1 else 1.0
        self.set("present_velocity", round(sign * self.wheel.velocity_raw))
        self.set("present_position", round(sign * self.wheel.position_ticks))
        self.set("moving", int(abs(self.wheel.velocity_raw) > self.get("moving_threshold")))
        self.set("realtime_tick", int(now_s * 1000) % 32768)


@dataclass
class EmulatedOpenCR(EmulatedDevice):
    """The OpenCR board with the stock TurtleBot3 firmware driving two wheels."""

    dxl_id: int = OPENCR_ID
    table: ControlTable = OPENCR_TURTLEBOT3
    tau_s: float = 0.05
    initial_position_ticks: tuple[int, int] = (0, 0)
    model_information: int = 1
    wheels: tuple[WheelModel, WheelModel] = field(init=False)
    goal_v_mps: float = field(init=False, default=0.0)
    goal_w_radps: float = field(init=False, default=0.0)
    _heartbeat: int = field(init=False, default=-1)
    _heartbeat_s: float = field(init=False, default=-math.inf)
    _start_s: float = field(init=False, default_factory=time.monotonic)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.set("model_information", self.model_information)
        self.wheels = (
            WheelModel(self.tau_s, 0.0, float(self.initial_position_ticks[0])),
            WheelModel(self.tau_s, 0.0, float(self.initial_position_ticks[1])),
        )
        self.set("motor_torque_enable", 1)  # the firmware enables the torque at boot
        self.set("device_status", 0)

    @property
    def connected(self) -> bool:
        """Whether the host's heartbeat is fresh (the firmware's ROS 2 connection state)."""
        return time.monotonic() - self._heartbeat_s < OPENCR_HEARTBEAT_TIMEOUT_S

    def on_write(self, address: int, length: int) -> None:
        t = self.table
        hb = t["heartbeat"]
        if _overlaps(address, length, hb.address, hb.size):
            value = self.get("heartbeat")
            if value != self._heartbeat:
                self._heartbeat = value
                self._heartbeat_s = time.monotonic()
        lx = t["cmd_velocity_linear_x"]
        if _overlaps(address, length, lx.address, lx.size):
            v = self.get("cmd_velocity_linear_x") * 0.01
            self.goal_v_mps = min(max(v, -_FW_MAX_LINEAR), _FW_MAX_LINEAR)
        az = t["cmd_velocity_angular_z"]
        if _overlaps(address, length, az.address, az.size):
            w = self.get("cmd_velocity_angular_z") * 0.01
            self.goal_w_radps = min(max(w, -_FW_MAX_ANGULAR), _FW_MAX_ANGULAR)

    def step(self, dt_s: float, now_s: float) -> None:
        if not self.connected:
            self.goal_v_mps = self.goal_w_radps = 0.0
        torque = self.get("motor_torque_enable") == 1
        half = self.goal_w_radps * BURGER.wheel_separation_m / 2
        goals = []
        for v in (self.goal_v_mps - half, self.goal_v_mps + half):
            raw = int(min(max(mps_to_raw_velocity(v), -_FW_LIMIT_RAW), _FW_LIMIT_RAW))
            goals.append(float(raw) if torque else 0.0)
        for wheel, goal in zip(self.wheels, goals):
            wheel.step(goal, dt_s)
        left, right = self.wheels
        self.set("present_velocity_left", round(left.velocity_raw))
        self.set("present_velocity_right", round(right.velocity_raw))
        self.set("present_position_left", round(left.position_ticks))
        self.set("present_position_right", round(right.position_ticks))
        ms = int((now_s - self._start_s) * 1000)
        self.set("millis", ms)
        self.set("micros", ms * 1000)


class Emulator:
    """A Protocol 2.0 bus of emulated devices on a pseudo-terminal.

    Parameters
    ----------
    devices : list of EmulatedDevice
        What is on the bus. See :meth:`opencr` and :meth:`motors` for the TurtleBot3 set-ups.
    drop_probability : float, optional
        Chance that any status packet is lost, in [0, 1).
    rng : int or numpy.random.Generator, optional
        Seed of the random packet loss.
    period_s : float, optional
        Physics step and polling period of the serving thread, seconds.

    Examples
    --------
    >>> from dynamixel_sdk import PacketHandler, PortHandler
    >>> with Emulator.motors() as emu:
    ...     port = PortHandler(emu.port_name)
    ...     _ = port.openPort()
    ...     model, result, error = PacketHandler(2.0).ping(port, 1)
    ...     port.closePort()
    >>> model, result, error
    (1060, 0, 0)
    """

    def __init__(
        self,
        devices: list[EmulatedDevice],
        *,
        drop_probability: float = 0.0,
        rng: int | np.random.Generator | None = None,
        period_s: float = 0.002,
    ) -> None:
        if not devices:
            raise ValueError("`devices` must hold at least one device")
        ids = [d.dxl_id for d in devices]
        if len(set(ids)) != len(ids):
            raise ValueError(f"device IDs must be unique, got {ids}")
        if not 0.0 <= drop_probability < 1.0:
            raise ValueError(f"`drop_probability` must be in [0, 1), got {drop_probability}")
        self.devices = {d.dxl_id: d for d in sorted(devices, key=lambda d: d.dxl_id)}
        self.drop_probability = drop_probability
        self.period_s = period_s
        self._rng = np.random.default_rng(rng)
        self._lock = threading.Lock()
        self._drop = 0
        self._corrupt = 0
        self._silent: set[int] = set()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._master = self._slave = -1
        self.port_name = ""
        self.packets_received = 0
        self.packets_sent = 0
        self.crc_errors = 0

    # -- set-ups ---------------------------------------------------------------------------
    @classmethod
    def opencr(cls, *, model_number: int | None = None, tau_s: float = 0.05,
               initial_position_ticks: tuple[int, int] = (0, 0), model_information: int = 1,
               **kwargs) -> Emulator:
        """A stock TurtleBot3: the OpenCR board (ID 200) running ``turtlebot3_core``."""
        dev = EmulatedOpenCR(model_number=model_number, tau_s=tau_s,
                             initial_position_ticks=initial_position_ticks,
                             model_information=model_information)
        return cls([dev], **kwargs)

    @classmethod
    def motors(cls, *, model_number: int | None = None, tau_s: float = 0.05,
               initial_position_ticks: tuple[int, int] = (0, 0), ids: tuple[int, int] = (1, 2),
               **kwargs) -> Emulator:
        """A U2D2 bus with two XL430-W250-T wheels (IDs 1 left, 2 right)."""
        devs: list[EmulatedDevice] = [
            EmulatedXL430(i, model_number=model_number, tau_s=tau_s, initial_position_ticks=p)
            for i, p in zip(ids, initial_position_ticks)
        ]
        return cls(devs, **kwargs)

    # -- life cycle -------------------------------------------------------------------------
    def start(self) -> Emulator:
        """Open the pty pair and start serving; returns ``self``."""
        if self._thread is not None:
            return self
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self._master)
        self.port_name = os.ttyname(self._slave)
        self._stop.clear()
        self._thread = threading.Thread(target=self._serve, name="dxl-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the pty pair."""
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._thread = None
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.stop()
        except Exception:
            pass

    # -- faults -----------------------------------------------------------------------------
    def drop_next(self, n: int = 1) -> None:
        """Lose the next ``n`` status packets."""
        with self._lock:
            self._drop += int(n)

    def corrupt_next(self, n: int = 1) -> None:
        """Send the next ``n`` status packets with a wrong CRC."""
        with self._lock:
            self._corrupt += int(n)

    def silence(self, dxl_id: int | None = None) -> None:
        """Make device ``dxl_id`` (all devices if ``None``) stop answering."""
        with self._lock:
            self._silent |= set(self.devices) if dxl_id is None else {dxl_id}

    def resume(self, dxl_id: int | None = None) -> None:
        """Undo :meth:`silence`."""
        with self._lock:
            if dxl_id is None:
                self._silent.clear()
            else:
                self._silent.discard(dxl_id)

    def clear_faults(self) -> None:
        """Cancel pending drops and corruptions, un-silence everything, stop random loss."""
        with self._lock:
            self._drop = self._corrupt = 0
            self._silent.clear()
            self.drop_probability = 0.0

    def device(self, dxl_id: int) -> EmulatedDevice:
        """The emulated device with ID ``dxl_id``."""
        return self.devices[dxl_id]

    # -- serving ------------------------------------------------------------------------------
    def _serve(self) -> None:
        parser = PacketParser()
        last = time.monotonic()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], self.period_s)
            except (OSError, ValueError):
                return
            now = time.monotonic()
            with self._lock:
                for dev in self.devices.values():
                    dev.step(now - last, now)
            last = now
            if not ready:
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                return
            for packet in parser.feed(data):
                self.packets_received += 1
                for reply in self._handle(packet, now):
                    try:
                        os.write(self._master, reply)
                    except OSError:
                        return
            self.crc_errors = parser.crc_errors

    def _emit(self, dxl_id: int, error: int, params: bytes = b"") -> list[bytes]:
        if dxl_id in self._silent:
            return []
        if self._drop > 0:
            self._drop -= 1
            return []
        if self.drop_probability and self._rng.random() < self.drop_probability:
            return []
        packet = encode_status(dxl_id, error, params)
        if self._corrupt > 0:
            self._corrupt -= 1
            packet = packet[:-1] + bytes([packet[-1] ^ 0xFF])
        self.packets_sent += 1
        return [packet]

    def _handle(self, p: Packet, now: float) -> list[bytes]:
        if p.is_status:
            return []
        with self._lock:
            targets = list(self.devices) if p.dxl_id == BROADCAST_ID else [p.dxl_id]
            for i in targets:
                if i in self.devices and i not in self._silent:
                    self.devices[i].touched(now)
            return self._dispatch(p, now)

    def _dispatch(self, p: Packet, now: float) -> list[bytes]:
        inst, prm, devs = p.instruction, p.params, self.devices
        out: list[bytes] = []
        if inst == Instruction.PING:
            ids = list(devs) if p.dxl_id == BROADCAST_ID else [p.dxl_id]
            for i in ids:
                if i in devs:
                    d = devs[i]
                    model = d.get("model_number")
                    out += self._emit(i, 0, bytes([model & 0xFF, model >> 8, d.firmware_version]))
            return out
        if inst == Instruction.READ:
            if p.dxl_id not in devs:
                return []
            if len(prm) != 4:
                return self._emit(p.dxl_id, StatusError.DATA_LENGTH)
            addr, length = _u16(prm, 0), _u16(prm, 2)
            err, data = devs[p.dxl_id].read(addr, length)
            return self._emit(p.dxl_id, err, data)
        if inst == Instruction.WRITE:
            if len(prm) < 3:
                return [] if p.dxl_id == BROADCAST_ID else self._emit(p.dxl_id,
                                                                       StatusError.DATA_LENGTH)
            addr, data = _u16(prm, 0), bytes(prm[2:])
            if p.dxl_id == BROADCAST_ID:
                for d in devs.values():
                    d.write(addr, data)
                return []
            if p.dxl_id not in devs:
                return []
            return self._emit(p.dxl_id, devs[p.dxl_id].write(addr, data))
        if inst == Instruction.SYNC_READ and len(prm) >= 4:
            addr, length = _u16(prm, 0), _u16(prm, 2)
            for i in prm[4:]:
                if i in devs:
                    err, data = devs[i].read(addr, length)
                    out += self._emit(i, err, data)
            return out
        if inst == Instruction.SYNC_WRITE and len(prm) >= 4:
            addr, length = _u16(prm, 0), _u16(prm, 2)
            step = 1 + length
            for k in range(4, len(prm) - step + 1, step):
                i = prm[k]
                if i in devs:
                    devs[i].touched(now)
                    devs[i].write(addr, bytes(prm[k + 1 : k + step]))
            return []
        if inst == Instruction.BULK_READ:
            for k in range(0, len(prm) - 4, 5):
                i, addr, length = prm[k], _u16(prm, k + 1), _u16(prm, k + 3)
                if i in devs:
                    err, data = devs[i].read(addr, length)
                    out += self._emit(i, err, data)
            return out
        if inst == Instruction.BULK_WRITE:
            k = 0
            while k + 5 <= len(prm):
                i, addr, length = prm[k], _u16(prm, k + 1), _u16(prm, k + 3)
                if i in devs:
                    devs[i].touched(now)
                    devs[i].write(addr, bytes(prm[k + 5 : k + 5 + length]))
                k += 5 + length
            return []
        if p.dxl_id in devs:
            return self._emit(p.dxl_id, StatusError.INSTRUCTION)
        return []


def _u16(buf: bytes, i: int) -> int:
    return buf[i] | (buf[i + 1] << 8)
