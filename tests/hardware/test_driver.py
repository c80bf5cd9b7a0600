"""DynamixelBase on both backends, through the real dynamixel-sdk and the emulator."""

from __future__ import annotations

import math
import time

import pytest

from sim2d.base import Base
from sim2d.hardware.driver import DirectMotorsBackend, DriverOptions, DynamixelBase, OpenCRBackend
from sim2d.hardware.emulator import Emulator
from sim2d.hardware.errors import (
    EmergencyStopError,
    LostConnectionError,
    NoPortError,
    NoStatusError,
    PortPermissionError,
    WrongModelError,
)
from sim2d.hardware.units import raw_velocity_to_mps, ticks_to_m


def _goal_mps(kind, emu):
    """The wheel goal velocities the device holds, m/s (left, right)."""
    if kind == "opencr":
        dev = emu.device(200)
        half = dev.goal_w_radps * 0.16 / 2
        return dev.goal_v_mps - half, dev.goal_v_mps + half
    return tuple(raw_velocity_to_mps(emu.device(i).get("goal_velocity")) for i in (1, 2))


def _true_distance_m(kind, emu):
    """Distance each wheel really rolled in the emulator (unwrapped), metres."""
    if kind == "opencr":
        wheels = emu.device(200).wheels
    else:
        wheels = (emu.device(1).wheel, emu.device(2).wheel)
    return tuple(ticks_to_m(w.position_ticks) for w in wheels)


def test_dynamixel_base_is_a_base(rig):
    assert isinstance(rig[2], Base)


def test_command_reaches_the_device_and_reads_back(rig, hw):
    kind, emu, base = rig
    # v -/+ w * 0.08 = 0.06, 0.14 m/s (OpenCR quantises to 0.01; XL430 to 0.229 rpm)
    def goals_reached():
        vl, vr = _goal_mps(kind, emu)
        return abs(vl - 0.06) < 2e-3 and abs(vr - 0.14) < 2e-3

    assert hw.drive_until(base, 0.1, 0.5, goals_reached)
    hw.drive_for(base, 0.1, 0.5, 0.3)  # let the wheels settle (lag 0.05 s)
    odo = base.odometry()
    assert odo.v_mps == pytest.approx(0.1, abs=5e-3)
    assert odo.w_radps == pytest.approx(0.5, abs=0.05)


def test_odometry_of_a_straight_drive(rig, hw):
    kind, emu, base = rig
    hw.drive_for(base, 0.15, 0.0, 0.6)
    base.stop()
    time.sleep(0.3)
    odo = base.odometry()
    left, right = _true_distance_m(kind, emu)
    assert left == pytest.approx(right, abs=1e-4)
    assert odo.x_m == pytest.approx(left, abs=1e-3)  # encoders quantise to 0.05 mm
    assert 0.02 < odo.x_m < 0.2  # 0.15 m/s for ~0.6 s (a loaded host stretches the timing)
    assert abs(odo.y_m) < 1e-4 and abs(odo.theta_rad) < 1e-3


def test_odometry_of_a_turn_in_place(rig, hw):
    kind, emu, base = rig
    hw.drive_for(base, 0.0, 1.5, 0.8)
    base.stop()
    time.sleep(0.3)
    odo = base.odometry()
    left, right = _true_distance_m(kind, emu)
    assert left == pytest.approx(-right, abs=1e-4)
    assert odo.theta_rad == pytest.approx((right - left) / 0.16, abs=2e-3)
    assert odo.theta_rad > 0.2  # counter-clockwise
    assert math.hypot(odo.x_m, odo.y_m) < 1e-3


def test_odometry_across_encoder_wrap_around(hw):
    start = 2**31 - 300  # the int32 register wraps within the first few centimetres
    emu, base = hw.make("motors", initial_position_ticks=(start, start))
    try:
        hw.drive_for(base, 0.1, 0.0, 0.5)
        base.stop()
        time.sleep(0.2)
        assert emu.device(1).get("present_position") < 0  # wrapped
        left, _ = _true_distance_m("motors", emu)
        assert base.odometry().x_m == pytest.approx(left - ticks_to_m(start), abs=1e-3)
    finally:
        base.close()
        emu.stop()


def test_velocity_commands_are_clamped_to_burger_limits(rig, hw):
    kind, emu, base = rig
    assert hw.drive_until(base, 5.0, 0.0, lambda: base.status()["command"][0] >= 0.22)
    hw.drive_for(base, 5.0, 0.0, 0.1)
    assert base.status()["command"][0] == pytest.approx(0.22)
    if kind == "opencr":
        assert emu.device(200).get("cmd_velocity_linear_x") == 22
    else:  # and to the motors' Velocity Limit (265 units = 0.2097 m/s)
        assert emu.device(1).get("goal_velocity") == 265


def test_acceleration_is_limited(rig, hw):
    kind, emu, base = rig
    sent = []
    command = base.backend.command

    def record(v, w):
        sent.append((time.monotonic(), v, w))
        command(v, w)

    base.backend.command = record  # observe what the control loop sends to the device
    # 1 rad/s takes 0.31 s at 3.2 rad/s^2
    assert hw.drive_until(base, 0.2, 1.0, lambda: sent and sent[-1][1:] == (0.2, 1.0))
    steps = [(v1 - v0, w1 - w0) for (_, v0, w0), (_, v1, w1) in zip(sent, sent[1:])]
    # the loop's time step is capped at two periods (0.04 s): 2.5 m/s^2 and 3.2 rad/s^2
    # give at most 0.1 m/s and 0.128 rad/s per command, so 1 rad/s takes >= 8 commands
    assert all(abs(dv) <= 0.1 + 1e-9 and abs(dw) <= 0.128 + 1e-9 for dv, dw in steps)
    assert len([dw for _, dw in steps if dw > 0]) >= 8


def test_watchdog_stops_the_wheels_after_the_last_command(rig, hw):
    kind, emu, base = rig
    hw.drive_for(base, 0.15, 0.0, 0.3)
    t_last = time.monotonic()
    base.drive(0.15, 0.0)
    assert hw.wait_until(lambda: _goal_mps(kind, emu) == (0.0, 0.0), 1.5, 0.005)
    elapsed = time.monotonic() - t_last
    # timeout 0.5 s + ramp-down (< 0.1 s) + a cycle; the upper bound leaves room for a busy CI
    assert 0.45 < elapsed < 0.9
    assert base.watchdog_trips == 1


def test_torque_off_after_an_exception_inside_the_with_block(rig):
    kind, emu, base = rig
    with pytest.raises(RuntimeError, match="boom"):
        with base:
            base.drive(0.1, 0.0)
            raise RuntimeError("boom")
    if kind == "opencr":
        assert emu.device(200).get("motor_torque_enable") == 0
    else:
        assert [emu.device(i).get("torque_enable") for i in (1, 2)] == [0, 0]
    assert _goal_mps(kind, emu) == (0.0, 0.0)


def test_emergency_stop_turns_torque_off_and_refuses_commands(rig):
    kind, emu, base = rig
    base.drive(0.1, 0.0)
    base.emergency_stop()
    assert not base.torque_enabled()
    with pytest.raises(EmergencyStopError, match="release"):
        base.drive(0.1, 0.0)
    base.release()
    assert base.torque_enabled()
    base.drive(0.1, 0.0)


def test_dropped_packet_is_retried_transparently(rig):
    kind, emu, base = rig
    emu.drop_next(1)
    base.drive(0.05, 0.0)
    assert base.wheel_state() is not None
    assert base.connected


def test_corrupted_packet_is_retried_transparently(rig):
    kind, emu, base = rig
    emu.corrupt_next(1)
    assert base.wheel_state() is not None


def test_no_status_packet_says_check_power_id_and_baud_rate():
    with Emulator.opencr() as emu:
        emu.silence()
        with pytest.raises(NoStatusError, match="powered.*ID and baud rate"):
            DynamixelBase(emu.port_name, OpenCRBackend(),
                          options=DriverOptions(retries=0, timeout_margin_ms=5.0))


def test_wrong_model_is_named():
    with Emulator.motors(model_number=1020) as emu:  # an XM430-W350, not an XL430
        with pytest.raises(WrongModelError, match="ID 1 is model 1020.*expected 1060"):
            DynamixelBase(emu.port_name, DirectMotorsBackend())


def test_motors_backend_on_an_opencr_bus_says_pick_the_backend():
    with Emulator.opencr() as emu:
        with pytest.raises(NoStatusError, match="ID 1"):
            DynamixelBase(emu.port_name, DirectMotorsBackend(),
                          options=DriverOptions(retries=0, timeout_margin_ms=5.0))


def test_opencr_running_waffle_firmware_is_refused():
    with Emulator.opencr(model_information=2) as emu:
        with pytest.raises(WrongModelError, match="Burger"):
            DynamixelBase(emu.port_name, OpenCRBackend(), options=DriverOptions())


def test_missing_port_is_named():
    with pytest.raises(NoPortError, match="/dev/ttyNOPE9: no such serial port; plug"):
        DynamixelBase("/dev/ttyNOPE9", OpenCRBackend())


def test_permission_denied_says_dialout(monkeypatch, tmp_path):
    port = tmp_path / "ttyACM0"
    port.write_text("")
    # the tests run as root, who may open anything: make access() say what a user would get
    monkeypatch.setattr("sim2d.hardware.discovery.os.access", lambda *a: False)
    with pytest.raises(PortPermissionError, match=r"usermod -aG dialout \$USER"):
        DynamixelBase(str(port), OpenCRBackend())


def test_lost_connection_mid_run_then_reconnect(rig, hw):
    kind, emu, base = rig
    hw.drive_for(base, 0.1, 0.0, 0.2)
    emu.silence()
    assert hw.wait_until(lambda: base.lost is not None, 3.0)
    with pytest.raises(LostConnectionError, match="reconnect"):
        base.drive(0.1, 0.0)
    with pytest.raises(LostConnectionError):
        base.odometry()
    x_before = base.status()["odometry"].x_m
    emu.resume()
    base.reconnect()
    assert base.connected
    odo = base.odometry()
    assert odo.x_m == pytest.approx(x_before, abs=0.02)  # pose kept, no jump
    assert hw.drive_until(base, 0.1, 0.0, lambda: base.odometry().x_m > odo.x_m + 0.01)


def test_device_side_watchdog_stops_motors_when_the_host_goes_quiet(hw):
    emu, base = hw.make("motors", options=DriverOptions(timeout_margin_ms=60.0,
                                                        motor_watchdog_ms=100))
    try:
        hw.drive_for(base, 0.1, 0.0, 0.2)
        base._halt_loop()  # the host process hangs: nothing more on the bus
        assert hw.wait_until(lambda: emu.device(1).get("goal_velocity") == 0, 1.0)
        assert emu.device(1).watchdog_tripped
        base._start_loop()  # the host wakes up: the driver re-arms the motors and goes on
        assert hw.drive_until(base, 0.1, 0.0, lambda: emu.device(1).get("goal_velocity") > 0)
        assert base.device_watchdog_trips >= 1 and not emu.device(1).watchdog_tripped
    finally:
        base.close()
        emu.stop()


def test_close_is_idempotent_and_closed_base_refuses_commands(rig):
    kind, emu, base = rig
    base.close()
    base.close()
    with pytest.raises(Exception, match="closed"):
        base.drive(0.1, 0.0)


def test_options_are_validated():
    with pytest.raises(ValueError, match="watchdog_timeout_s"):
        DriverOptions(watchdog_timeout_s=0)


def test_opencr_firmware_stops_when_the_heartbeat_stops(hw):
    emu, base = hw.make("opencr")
    try:
        assert hw.drive_until(base, 0.1, 0.0, lambda: emu.device(200).goal_v_mps > 0.095)
        base._halt_loop()  # the host hangs: no heartbeat
        t0 = time.monotonic()
        assert hw.wait_until(lambda: emu.device(200).goal_v_mps == 0.0, 1.5)
        assert time.monotonic() - t0 < 1.0  # 0.5 s firmware timeout, CI slack
    finally:
        base.close()
        emu.stop()


def test_stop_all_turns_torque_off_on_every_open_base(hw):
    from sim2d.hardware import safety

    emu, base = hw.make("motors")
    try:
        base.drive(0.1, 0.0)
        assert safety.stop_all(close=True) >= 1
        assert [emu.device(i).get("torque_enable") for i in (1, 2)] == [0, 0]
    finally:
        base.close()
        emu.stop()


def test_interpreter_exit_stops_the_robot_and_turns_torque_off(tmp_path):
    import subprocess
    import sys

    script = tmp_path / "leave_it_running.py"
    script.write_text(
        "import atexit\n"
        "from sim2d.hardware.emulator import Emulator\n"
        "from sim2d.hardware.driver import DynamixelBase, OpenCRBackend\n"
        "emu = Emulator.opencr().start()\n"
        "dev = emu.device(200)\n"
        "# registered first, so it runs after the driver's own exit hook (LIFO)\n"
        "atexit.register(lambda: print('torque', dev.get('motor_torque_enable'),\n"
        "                              'cmd', dev.get('cmd_velocity_linear_x')))\n"
        "from sim2d.hardware.driver import DriverOptions\n"
        "base = DynamixelBase(emu.port_name, OpenCRBackend(), emulator=emu,\n"
        "                     options=DriverOptions(timeout_margin_ms=60.0))\n"
        "import time\n"
        "t_end = time.monotonic() + 3.0\n"
        "while dev.get('cmd_velocity_linear_x') != 10 and time.monotonic() < t_end:\n"
        "    base.drive(0.1, 0.0); time.sleep(0.02)\n"
        "print('driving', dev.get('cmd_velocity_linear_x'))\n"
        "# the script ends without closing the base\n"
    )
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         timeout=60).stdout
    assert "driving 10" in out
    assert "torque 0 cmd 0" in out


def test_lost_right_motor_is_named(hw):
    emu, base = hw.make("motors", options=DriverOptions(timeout_margin_ms=60.0, retries=1))
    try:
        base._halt_loop()
        emu.silence(2)
        with pytest.raises(NoStatusError, match="from ID 2"):
            base.wheel_state()
    finally:
        base.close()
        emu.stop()


def test_keyboard_interrupt_inside_the_with_block_turns_torque_off(hw):
    emu, base = hw.make("motors")
    with pytest.raises(KeyboardInterrupt):
        with base:
            hw.drive_for(base, 0.1, 0.0, 0.1)
            raise KeyboardInterrupt
    assert [emu.device(i).get("torque_enable") for i in (1, 2)] == [0, 0]
    emu.stop()


def test_persistently_corrupted_replies_give_a_clear_error(hw):
    emu, base = hw.make("opencr", options=DriverOptions(timeout_margin_ms=60.0, retries=1))
    try:
        base._halt_loop()
        emu.corrupt_next(10)
        with pytest.raises(NoStatusError, match="ID 200.*Incorrect status packet"):
            base.wheel_state()
    finally:
        emu.clear_faults()
        base.close()
        emu.stop()


def test_ten_percent_packet_loss_is_ridden_out_by_retries(hw):
    emu, base = hw.make("motors", drop_probability=0.1, rng=0)
    try:
        assert hw.drive_until(base, 0.1, 0.0, lambda: base.odometry().x_m > 0.02)
        assert base.connected
    finally:
        base.close()
        emu.stop()
