"""Fixtures of the hardware tests: emulators on ptys and bases driving the real dynamixel-sdk."""

from __future__ import annotations

import time

import pytest

from sim2d.hardware.driver import DirectMotorsBackend, DriverOptions, DynamixelBase, OpenCRBackend
from sim2d.hardware.emulator import Emulator

#: generous status timeout: the emulator shares the interpreter (and CI shares 2 cores)
FAST = DriverOptions(timeout_margin_ms=60.0, watchdog_timeout_s=0.5)


def make(
    kind: str, *, options: DriverOptions = FAST, **emu_kwargs
) -> tuple[Emulator, DynamixelBase]:
    emu = (Emulator.opencr(**emu_kwargs) if kind == "opencr" else Emulator.motors(**emu_kwargs))
    emu.start()
    backend = OpenCRBackend() if kind == "opencr" else DirectMotorsBackend()
    try:
        base = DynamixelBase(emu.port_name, backend, options=options)
    except BaseException:
        emu.stop()
        raise
    return emu, base


def wait_until(predicate, timeout_s: float = 2.0, period_s: float = 0.01) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()


def drive_for(base, v: float, w: float, duration_s: float, period_s: float = 0.05) -> None:
    t_end = time.monotonic() + duration_s
    while time.monotonic() < t_end:
        base.drive(v, w)
        time.sleep(period_s)


def drive_until(base, v: float, w: float, predicate, timeout_s: float = 3.0,
                period_s: float = 0.03) -> bool:
    """Keep commanding ``(v, w)`` until ``predicate()`` holds (robust to a loaded CI host)."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        base.drive(v, w)
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()


@pytest.fixture(params=["opencr", "motors"])
def rig(request):
    emu, base = make(request.param)
    yield request.param, emu, base
    base.close()
    emu.stop()


@pytest.fixture
def hw():
    """The helpers above (test modules cannot import conftest under --import-mode=importlib)."""
    from types import SimpleNamespace

    return SimpleNamespace(make=make, wait_until=wait_until, drive_for=drive_for,
                           drive_until=drive_until, FAST=FAST)
