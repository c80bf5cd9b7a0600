"""Speed of the whole simulated loop: physics 50 Hz, LIDAR 5 Hz, SLAM, a task.

Prints the real-time factor (simulated seconds per real second) of

1. physics + LIDAR only (odometry as the estimate),
2. physics + LIDAR + SLAM (target >= 20x on one core),
3. physics + LIDAR + SLAM + exploration (planner + DWA),
4. with the camera rendered and the detector run at 5 Hz (target >= 2x), when the
   renderer and a detector model are available,

all on the same world and seed in one process. Beside each wall-clock factor it
prints the CPU-time factor (simulated seconds per CPU second of this process), which
is the figure to compare on a shared machine: other jobs inflate wall time, not
this process's CPU time.

    python benchmarks/bench_sim_loop.py [--world house] [--seconds 60]
"""

from __future__ import annotations

import argparse
import time

from sim2d.camera import CameraOptions
from sim2d.runner import RunOptions, run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="house")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows = [
        ("physics + LIDAR", "wander", RunOptions(slam=False)),
        ("physics + LIDAR + SLAM", "wander", RunOptions()),
        ("... + explore (A*, DWA)", "explore", RunOptions()),
    ]
    cam = RunOptions(camera=CameraOptions(rate_hz=5.0))
    for label, task, opts in rows:
        c0 = time.process_time()
        r = run(args.world, task, args.seconds, args.seed, options=opts)
        cpu = time.process_time() - c0
        print(f"{label:34s}: {r.realtime_factor:7.1f}x real time "
              f"({r.sim_time_s:.0f} s in {r.wall_time_s:.1f} s); "
              f"{r.sim_time_s / max(cpu, 1e-9):7.1f}x CPU time ({cpu:.1f} CPU s)")
    try:
        r = run(args.world, "wander", min(args.seconds, 20.0), args.seed, options=cam)
    except Exception as e:  # noqa: BLE001 - report and go on
        print(f"{'... + camera + detector 5 Hz':34s}: not run ({e})")
        return
    note = "; ".join(r.messages) if r.messages else f"{r.landmark_observations} landmarks"
    print(f"{'physics + LIDAR + SLAM + camera 5 Hz':34s}: {r.realtime_factor:7.1f}x real time "
          f"({r.camera_frames} frames; {note})")


if __name__ == "__main__":
    main()
