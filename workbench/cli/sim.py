"""``workbench sim``: run the simulated TurtleBot3 headless and write map, trajectories, metrics.

Example::

    workbench sim --world house --task explore --seconds 600 --seed 0 --out runs/house
    workbench sim --world house --task goto --goal "the door with plate 'Room 3'" \\
        --camera-hz 5 --seconds 600 --out runs/room3 --json

``sim2d`` is imported only when the command runs, so ``workbench`` itself never
depends on the simulator.
"""

from __future__ import annotations

import argparse
import json
import sys

from workbench.errors import WorkbenchError

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sim", help="run the simulated TurtleBot3 (pymunk world, LIDAR, SLAM, navigation)",
        description="Run the simulated TurtleBot3 headless, faster than real time, and write "
                    "map.pgm + map.yaml (ROS map_server), trajectory.csv/json (ground truth, "
                    "estimate, odometry), landmarks.json, scene.html (static 3D view) and "
                    "metrics.json into --out.")
    p.add_argument("--world", default="house",
                   help="built-in world (house, corridor-loop, turtlebot3-world) or a floor "
                        "plan .json file (default: house)")
    p.add_argument("--task", default="explore", choices=("explore", "goto", "wander", "patrol"),
                   help="explore frontiers, go to --goal, wander reactively, or patrol a route "
                        "(--goal 'x,y; x,y; ...', default: the world's route; 2 laps)")
    p.add_argument("--goal", default=None,
                   help="for goto: 'x,y' in map metres or a plate text, e.g. "
                        "\"the door with plate 'Room 3'\" (needs --camera-hz)")
    p.add_argument("--seconds", type=float, default=120.0, help="simulated seconds")
    p.add_argument("--seed", type=int, default=0, help="noise seed (same seed, same run)")
    p.add_argument("--spawn", default=None, help="spawn pose 'x,y,yaw' (metres, radians)")
    p.add_argument("--camera-hz", type=float, default=0.0,
                   help="camera + detector rate, Hz (0 = off, the default)")
    p.add_argument("--detector", default=None,
                   help="detector model .npz for the camera landmarks (default: the shipped "
                        "model), or 'oracle' for the renderer's ground-truth boxes (an "
                        "ablation, not a detection result)")
    p.add_argument("--no-slam", action="store_true",
                   help="use wheel odometry as the estimate (wander only)")
    p.add_argument("--no-html", action="store_true", help="skip the static 3D scene.html")
    p.add_argument("--out", required=True, help="output folder (created)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON on stdout")
    p.set_defaults(func=run)


def _spawn(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.replace(" ", "").split(","))
    except ValueError:
        vals = ()
    if len(vals) != 3:
        raise WorkbenchError(f"--spawn must be 'x,y,yaw' (metres, radians), got {text!r}")
    return vals  # type: ignore[return-value]


def run(args: argparse.Namespace) -> int:
    from sim2d.camera import CameraOptions
    from sim2d.outputs import write_outputs
    from sim2d.runner import RunOptions
    from sim2d.runner import run as run_sim

    options = RunOptions(camera=CameraOptions(rate_hz=args.camera_hz),
                         slam=not args.no_slam, spawn=_spawn(args.spawn))
    detector = args.detector
    if detector not in (None, "oracle"):
        from workbench.acf import load_detector

        detector = load_detector(detector)
    result = run_sim(args.world, args.task, args.seconds, args.seed, goal=args.goal,
                     options=options, detector=detector)
    paths = write_outputs(result, args.out, html=not args.no_html)
    metrics = json.loads(paths["metrics_json"].read_text(encoding="utf-8"))
    for m in result.messages:
        print(f"workbench sim: {m}", file=sys.stderr)
    if args.json:
        print(json.dumps(metrics, indent=1))
    else:
        ate = metrics.get("ate", {}).get("rmse_m")
        iou = metrics.get("map", {}).get("iou")
        print(f"{result.world} {result.task}: {result.status}; {result.sim_time_s:.0f} s "
              f"simulated in {result.wall_time_s:.1f} s ({result.realtime_factor:.1f}x); "
              f"ATE {ate if ate is None else round(ate, 3)} m; map IoU "
              f"{iou if iou is None else round(iou, 3)}; files in {args.out}")
    return 0
