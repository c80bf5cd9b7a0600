"""Bus and control-loop figures of the hardware cell, through the real dynamixel-sdk.

Runs against the Protocol 2.0 emulator (no robot needed) and prints, for the two ways of
reading both wheels of a U2D2 + XL430 bus, the time per reading and their ratio (one
GroupSyncRead against two single READs, measured in the same run), and the control-loop rate
``DynamixelBase`` achieves on each backend against its nominal 50 Hz.

    python benchmarks/bench_hardware.py [--n 300]

Over the emulator the figures measure the host side (SDK + pty + Python); on a real
1 Mbps bus add ~0.1 ms per status packet of transfer and the USB latency timer.
"""

from __future__ import annotations

import argparse
import statistics
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, PacketHandler

from sim2d.hardware.discovery import TimeoutPort
from sim2d.hardware.driver import DirectMotorsBackend, DriverOptions, DynamixelBase, OpenCRBackend
from sim2d.hardware.emulator import Emulator


def _time(fn, n: int) -> float:
    samples = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples) * 1000.0


def bus_figures(n: int) -> None:
    ph = PacketHandler(2.0)
    with Emulator.motors() as emu:
        port = TimeoutPort(emu.port_name, 60.0)
        port.openPort()
        group = GroupSyncRead(port, ph, 128, 8)
        group.addParam(1)
        group.addParam(2)

        def sync():
            assert group.txRxPacket() == COMM_SUCCESS

        def singles():
            for i in (1, 2):
                assert ph.readTxRx(port, i, 128, 8)[1] == COMM_SUCCESS

        t_ping = _time(lambda: ph.ping(port, 1), n)
        t_sync = _time(sync, n)
        t_single = _time(singles, n)
        port.closePort()
    print(f"ping round trip                  {t_ping:7.3f} ms (median of {n})")
    print(f"both wheels, one GroupSyncRead   {t_sync:7.3f} ms")
    print(f"both wheels, two READ            {t_single:7.3f} ms")
    print(f"ratio two READ / sync read       {t_single / t_sync:7.2f} x")


def loop_figures(seconds: float) -> None:
    for kind in ("opencr", "motors"):
        emu = (Emulator.opencr() if kind == "opencr" else Emulator.motors()).start()
        backend = OpenCRBackend() if kind == "opencr" else DirectMotorsBackend()
        options = DriverOptions(timeout_margin_ms=60.0)
        with DynamixelBase(emu.port_name, backend, options=options, emulator=emu) as base:
            c0, t0 = base.cycles, time.monotonic()
            while time.monotonic() - t0 < seconds:
                base.drive(0.1, 0.5)
                time.sleep(0.05)
            rate = (base.cycles - c0) / (time.monotonic() - t0)
        nominal = 1.0 / options.control_period_s
        print(f"control loop, {kind:6s} backend     {rate:7.1f} Hz "
              f"({rate / nominal:4.2f} of the nominal {nominal:.0f} Hz)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=300, help="transactions per figure")
    parser.add_argument("--seconds", type=float, default=2.0, help="control-loop run time")
    args = parser.parse_args()
    bus_figures(args.n)
    loop_figures(args.seconds)


if __name__ == "__main__":
    main()
