"""The emulator, driven by the real dynamixel-sdk over a pseudo-terminal."""

from __future__ import annotations

import time

import pytest
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupBulkRead,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
)

from sim2d.hardware.discovery import TimeoutPort
from sim2d.hardware.emulator import Emulator, WheelModel
from sim2d.hardware.protocol import StatusError

PH = PacketHandler(2.0)

#: Added to every status packet's timeout. The emulator answers from a Python thread, which
#: a loaded CI machine (two test workers and more on two cores) can hold off for longer than
#: the SDK's 34 ms: with 60 ms a write after the watchdog test's silence timed out once at a
#: load of 6. Only the three pings that expect no answer wait the margin out.
MARGIN_MS = 250.0


@pytest.fixture
def motors():
    with Emulator.motors() as emu:
        port = TimeoutPort(emu.port_name, MARGIN_MS)
        assert port.openPort()
        yield emu, port
        port.closePort()


@pytest.fixture
def opencr():
    with Emulator.opencr() as emu:
        port = TimeoutPort(emu.port_name, MARGIN_MS)
        assert port.openPort()
        yield emu, port
        port.closePort()


def test_ping_returns_model_numbers(motors, opencr):
    emu, port = motors
    assert PH.ping(port, 1) == (1060, COMM_SUCCESS, 0)
    assert PH.ping(port, 2)[0] == 1060
    assert PH.ping(opencr[1], 200)[0] == 0x5000


def test_broadcast_ping_lists_every_device(motors):
    found, result = PH.broadcastPing(motors[1])
    assert result == COMM_SUCCESS and sorted(found) == [1, 2]


def test_absent_id_gives_no_status_packet(motors):
    assert PH.ping(motors[1], 7)[1] == COMM_RX_TIMEOUT


def test_write_read_round_trip(motors):
    _, port = motors
    assert PH.write1ByteTxRx(port, 1, 65, 1) == (COMM_SUCCESS, 0)  # LED
    assert PH.read1ByteTxRx(port, 1, 65) == (1, COMM_SUCCESS, 0)
    assert PH.write4ByteTxRx(port, 2, 104, 123) == (COMM_SUCCESS, 0)
    assert PH.read4ByteTxRx(port, 2, 104)[0] == 123


def test_read_only_item_gives_access_error(motors):
    assert PH.write4ByteTxRx(motors[1], 1, 132, 5)[1] == StatusError.ACCESS


def test_eeprom_is_locked_while_torque_is_on(motors):
    _, port = motors
    assert PH.write1ByteTxRx(port, 1, 11, 1) == (COMM_SUCCESS, 0)  # torque off: allowed
    PH.write1ByteTxRx(port, 1, 64, 1)
    assert PH.write1ByteTxRx(port, 1, 11, 3)[1] == StatusError.ACCESS


def test_goal_velocity_beyond_velocity_limit_gives_data_limit_error(motors):
    _, port = motors
    assert PH.write4ByteTxRx(port, 1, 104, 266)[1] == StatusError.DATA_LIMIT
    assert PH.write4ByteTxRx(port, 1, 104, (-265) & 0xFFFFFFFF) == (COMM_SUCCESS, 0)


def test_velocity_mode_wheel_turns_with_first_order_lag(motors, hw):
    emu, port = motors
    PH.write1ByteTxRx(port, 1, 11, 1)
    PH.write1ByteTxRx(port, 1, 64, 1)
    PH.write4ByteTxRx(port, 1, 104, 200)
    assert hw.wait_until(lambda: PH.read4ByteTxRx(port, 1, 128)[0] >= 198, 1.0)
    t0a = time.monotonic()
    p0 = PH.read4ByteTxRx(port, 1, 132)[0]
    t0b = time.monotonic()
    time.sleep(0.2)
    t1a = time.monotonic()
    p1 = PH.read4ByteTxRx(port, 1, 132)[0]
    t1b = time.monotonic()
    # 200 units * 0.229 rpm / 60 * 4096 ticks = 3126.6 ticks/s -> ~625 in 0.2 s. The
    # emulator integrates wall-clock time and answers each read somewhere inside its
    # round trip, so the ticks lie between the rate times the shortest and the longest
    # span the two answers can be apart (a loaded machine stretches the sleep: 867
    # ticks were counted once, 0.28 s).
    rate = 200 * 0.229 / 60 * 4096
    assert 0.85 * rate * (t1a - t0b) < p1 - p0 < 1.15 * rate * (t1b - t0a)


def test_wheel_model_matches_the_exponential_step_response():
    wheel = WheelModel(tau_s=0.1)
    wheel.step(100.0, 0.1)
    assert wheel.velocity_raw == pytest.approx(100 * (1 - 1 / 2.718281828), rel=1e-6)
    # distance = goal (t - tau (1 - e^-t/tau)) in units*s, times ticks per unit-second
    per = 0.229 / 60 * 4096
    assert wheel.position_ticks == pytest.approx(100 * (0.1 - 0.1 * (1 - 1 / 2.718281828)) * per)


def test_sync_write_and_sync_read(motors):
    _, port = motors
    w = GroupSyncWrite(port, PH, 104, 4)
    w.addParam(1, [10, 0, 0, 0])
    w.addParam(2, [20, 0, 0, 0])
    assert w.txPacket() == COMM_SUCCESS
    r = GroupSyncRead(port, PH, 104, 4)
    r.addParam(1)
    r.addParam(2)
    assert r.txRxPacket() == COMM_SUCCESS
    assert (r.getData(1, 104, 4), r.getData(2, 104, 4)) == (10, 20)


def test_bulk_read(motors):
    _, port = motors
    r = GroupBulkRead(port, PH)
    r.addParam(1, 0, 2)
    r.addParam(2, 7, 1)
    assert r.txRxPacket() == COMM_SUCCESS
    assert r.getData(1, 0, 2) == 1060 and r.getData(2, 7, 1) == 2


def test_unknown_instruction_gives_instruction_error(motors):
    # REG_WRITE is not served
    assert PH.regWriteTxRx(motors[1], 1, 65, 1, [1])[1] == StatusError.INSTRUCTION


def test_dropped_status_packet_times_out(motors):
    emu, port = motors
    emu.drop_next(1)
    assert PH.ping(port, 1)[1] == COMM_RX_TIMEOUT
    assert PH.ping(port, 1)[1] == COMM_SUCCESS


def test_corrupted_crc_is_rejected_by_the_sdk(motors):
    emu, port = motors
    emu.corrupt_next(1)
    assert PH.ping(port, 1)[1] == COMM_RX_CORRUPT


def test_silenced_device_stops_answering_until_resumed(motors):
    emu, port = motors
    emu.silence(2)
    assert PH.ping(port, 2)[1] == COMM_RX_TIMEOUT
    assert PH.ping(port, 1)[1] == COMM_SUCCESS
    emu.resume(2)
    assert PH.ping(port, 2)[1] == COMM_SUCCESS


def test_wrong_model_number_is_reported():
    with Emulator.motors(model_number=1020) as emu:
        port = TimeoutPort(emu.port_name, MARGIN_MS)
        port.openPort()
        assert PH.ping(port, 1)[0] == 1020
        port.closePort()


def test_bus_watchdog_stops_a_silent_host(motors):
    emu, port = motors
    PH.write1ByteTxRx(port, 1, 11, 1)
    PH.write1ByteTxRx(port, 1, 64, 1)
    PH.write4ByteTxRx(port, 1, 104, 100)
    PH.write1ByteTxRx(port, 1, 98, 5)  # 100 ms
    time.sleep(0.3)  # host silent
    assert PH.read4ByteTxRx(port, 1, 104)[0] == 0
    assert PH.write4ByteTxRx(port, 1, 104, 50)[1] == StatusError.DATA_LIMIT  # locked
    PH.write1ByteTxRx(port, 1, 98, 0)  # clear
    assert PH.write4ByteTxRx(port, 1, 104, 50) == (COMM_SUCCESS, 0)


def test_opencr_accepts_commands_only_with_a_fresh_heartbeat(opencr, hw):
    emu, port = opencr
    dev = emu.device(200)
    PH.write4ByteTxRx(port, 200, 150, 10)  # 0.10 m/s, no heartbeat yet
    time.sleep(0.05)
    assert dev.goal_v_mps == 0.0
    PH.write1ByteTxRx(port, 200, 19, 1)
    PH.write4ByteTxRx(port, 200, 150, 10)
    time.sleep(0.05)
    assert dev.goal_v_mps == pytest.approx(0.10)
    assert hw.wait_until(lambda: dev.goal_v_mps == 0.0, 1.5)  # heartbeat went stale at 0.5 s


def test_opencr_clamps_to_firmware_limits(opencr):
    emu, port = opencr
    PH.write1ByteTxRx(port, 200, 19, 1)
    PH.write4ByteTxRx(port, 200, 150, 100)  # 1.00 m/s asked
    PH.write4ByteTxRx(port, 200, 170, 1000)  # 10 rad/s asked
    time.sleep(0.02)
    dev = emu.device(200)
    # firmware: 0.033 * 2 pi * 61 / 60 = 0.2108 m/s and that / 0.080 m = 2.635 rad/s
    assert dev.goal_v_mps == pytest.approx(0.2108, abs=1e-4)
    assert dev.goal_w_radps == pytest.approx(2.635, abs=1e-3)


def test_emulator_rejects_duplicate_ids():
    from sim2d.hardware.emulator import EmulatedXL430

    with pytest.raises(ValueError, match="unique"):
        Emulator([EmulatedXL430(1), EmulatedXL430(1)])


def test_byte_stuffing_end_to_end_through_the_sdk(motors):
    _, port = motors
    value = 0x01FDFFFF  # little endian FF FF FD 01: the SDK stuffs it, the emulator unstuffs
    assert PH.write4ByteTxRx(port, 1, 112, value) == (COMM_SUCCESS, 0)
    # and the status packet carrying it back is stuffed by the emulator, unstuffed by the SDK
    assert PH.read4ByteTxRx(port, 1, 112) == (value, COMM_SUCCESS, 0)
