"""``python -m sim2d.hardware``: list ports, probe a robot, or serve an emulator.

    python -m sim2d.hardware ports            # candidate serial ports
    python -m sim2d.hardware probe [PORT]     # which TurtleBot3 wiring answers (all ports)
    python -m sim2d.hardware emulator [--backend motors] [--seconds N]
                                              # serve an emulated robot on a pty, print its path

Exit status 0 on success, 2 on a user error (message without traceback).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from sim2d.hardware.discovery import candidate_ports, probe
from sim2d.hardware.emulator import Emulator
from workbench.errors import WorkbenchError


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim2d.hardware",
                                     description="TurtleBot3 hardware cell")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("ports", help="list candidate serial ports")
    p = sub.add_parser("probe", help="ping the OpenCR (ID 200) and the wheel motors (IDs 1, 2)")
    p.add_argument("port", nargs="?", help="serial port (default: every candidate)")
    p.add_argument("--baudrate", type=int, default=1_000_000)
    e = sub.add_parser("emulator", help="serve an emulated TurtleBot3 on a pseudo-terminal")
    e.add_argument("--backend", choices=("opencr", "motors"), default="opencr")
    e.add_argument("--seconds", type=float, default=0.0, help="stop after N s (0: Ctrl-C)")
    args = parser.parse_args(argv)
    try:
        if args.command == "ports":
            ports = candidate_ports()
            print("\n".join(ports) if ports else "no /dev/ttyACM* or /dev/ttyUSB* port")
            return 0 if ports else 1
        if args.command == "probe":
            ports = [args.port] if args.port else candidate_ports()
            if not ports:
                print("no /dev/ttyACM* or /dev/ttyUSB* port: plug the robot in", file=sys.stderr)
                return 1
            found_any = False
            for port in ports:
                r = probe(port, baudrate=args.baudrate)
                found_any |= r.backend is not None
                print(f"{port}: {r.backend or 'nothing usable'} {r.models} {r.reason}".rstrip())
            return 0 if found_any else 1
        emu = Emulator.opencr() if args.backend == "opencr" else Emulator.motors()
        with emu:
            print(emu.port_name, flush=True)
            t_end = time.monotonic() + args.seconds if args.seconds > 0 else float("inf")
            try:
                while time.monotonic() < t_end:
                    time.sleep(0.1)
            except KeyboardInterrupt:
                pass
        return 0
    except WorkbenchError as err:
        print(f"python -m sim2d.hardware {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
