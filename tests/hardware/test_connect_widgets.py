"""connect() with and without a robot, and the emergency-stop panel."""

from __future__ import annotations

import importlib

import pytest

from sim2d.hardware.connect import EmulatorFallbackWarning, connect
from sim2d.hardware.discovery import candidate_ports, probe
from sim2d.hardware.driver import DriverOptions
from sim2d.hardware.emulator import Emulator
from sim2d.hardware.errors import NoPortError, NoStatusError
from sim2d.hardware.widgets import EStopPanel

connect_module = importlib.import_module("sim2d.hardware.connect")


@pytest.fixture
def no_robot(monkeypatch):
    monkeypatch.delenv("TURTLEBOT3_PORT", raising=False)
    monkeypatch.setattr(connect_module, "candidate_ports", lambda: [])


def test_falls_back_to_the_emulator_and_says_so(no_robot):
    with pytest.warns(EmulatorFallbackWarning, match="No TurtleBot3 found.*emulator"):
        base = connect()
    try:
        assert base.is_emulated and base.backend.name == "opencr"
        assert "Nothing physical moves" in base.connection_note
        base.drive(0.05, 0.0)
    finally:
        base.close()
    assert not base.emulator.running


def test_falls_back_to_the_motors_emulator_when_asked(no_robot):
    with pytest.warns(EmulatorFallbackWarning):
        base = connect(backend="motors")
    with base:
        assert base.backend.name == "motors" and base.models == {1: 1060, 2: 1060}


def test_without_fallback_no_robot_is_an_error(no_robot):
    with pytest.raises(NoPortError, match="no TurtleBot3 found.*TURTLEBOT3_PORT"):
        connect(emulator_fallback=False)


def test_port_from_the_environment_is_probed_and_used(monkeypatch):
    with Emulator.motors() as emu:
        monkeypatch.setenv("TURTLEBOT3_PORT", emu.port_name)
        with connect(options=DriverOptions(timeout_margin_ms=60.0)) as base:  # auto wiring
            assert base.backend.name == "motors" and not base.is_emulated
            assert emu.port_name in base.connection_note


def test_named_port_that_does_not_answer_is_an_error_not_a_fallback():
    with Emulator.opencr() as emu:
        emu.silence()
        with pytest.raises(NoStatusError, match="powered"):
            connect(emu.port_name)


def test_probe_identifies_both_wirings():
    with Emulator.opencr() as emu:
        assert probe(emu.port_name).backend == "opencr"
    with Emulator.motors() as emu:
        found = probe(emu.port_name)
        assert found.backend == "motors" and found.models == {1: 1060, 2: 1060}
    with Emulator.motors(model_number=1020) as emu:
        found = probe(emu.port_name)
        assert found.backend is None and "unexpected devices" in found.reason


def test_candidate_ports_glob(tmp_path):
    (tmp_path / "ttyACM1").write_text("")
    (tmp_path / "ttyACM0").write_text("")
    (tmp_path / "ttyUSB0").write_text("")
    got = candidate_ports((str(tmp_path / "ttyACM*"), str(tmp_path / "ttyUSB*")))
    assert [p.rsplit("/", 1)[1] for p in got] == ["ttyACM0", "ttyACM1", "ttyUSB0"]


def test_scan_false_touches_no_port(monkeypatch):
    monkeypatch.delenv("TURTLEBOT3_PORT", raising=False)

    def forbidden(*a, **k):
        raise AssertionError("a port was probed")

    monkeypatch.setattr(connect_module, "probe", forbidden)
    monkeypatch.setattr(connect_module, "candidate_ports", lambda: ["/dev/ttyACM0"])
    with pytest.warns(EmulatorFallbackWarning, match="scan=False"):
        base = connect(scan=False)
    base.close()


def test_bad_backend_name():
    with pytest.raises(ValueError, match="backend"):
        connect(backend="waffle")


def test_estop_button_stops_and_release_button_restores(hw):
    emu, base = hw.make("opencr")
    try:
        panel = EStopPanel(base)
        base.drive(0.1, 0.0)
        panel.stop_button.click()
        assert base.estopped and emu.device(200).get("motor_torque_enable") == 0
        assert "EMERGENCY STOP" in panel.status.value
        panel.release_button.click()
        assert not base.estopped and emu.device(200).get("motor_torque_enable") == 1
        assert "connected" in panel.status.value and "EMULATOR" not in panel.status.value
    finally:
        base.close()
        emu.stop()


def test_module_cli_probe_and_errors(capsys):
    from sim2d.hardware.__main__ import main

    with Emulator.motors() as emu:
        assert main(["probe", emu.port_name]) == 0
    assert "motors {1: 1060, 2: 1060}" in capsys.readouterr().out
    assert main(["probe", "/dev/ttyNOPE3"]) == 2
    assert "no such serial port" in capsys.readouterr().err
    assert main(["emulator", "--seconds", "0.05"]) == 0
    assert capsys.readouterr().out.startswith("/dev/")
