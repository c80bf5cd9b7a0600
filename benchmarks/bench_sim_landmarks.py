"""Camera landmarks on the robot's route: detections, precision, OCR, localisation, speed.

Renders the TurtleBot3 camera (seed 0 textures, as in the run loop) every 0.75 m
along the centre line of ``corridor-loop``, both directions round the loop, and
compares each detector with the renderer's ground-truth boxes (IoU >= 0.5, same
class):

* detections per frame and their precision per class and score threshold;
* recall of the usable ground truth (boxes at least 12 px and 60 % visible);
* OCR of the detected plates (``text`` boxes >= 40 px wide): read / right / wrong;
* localisation: the landmark position from the true pose, the box's bearing and the
  LIDAR range, against the object's true position (median and 90th percentile);
* detection time per frame, with the shipped ``workbench.acf`` model as the peer.

    python benchmarks/bench_sim_landmarks.py [--detector PATH] [--step 0.75]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from sim2d.camera import SimCamera
from sim2d.landmarks_camera import LandmarkCamera, LandmarkCameraOptions
from sim2d.lidar import Lidar
from sim2d.sim_detector import default_model_path, object_points
from sim2d.world import World
from workbench.acf import load_detector
from workbench.scene.worlds import corridor_loop


def route(step_m: float) -> list[tuple[float, float, float]]:
    """Poses along the loop's centre line, counter-clockwise then clockwise."""
    W, D = 20.0, 12.0
    corners = [(1, 1), (W - 1, 1), (W - 1, D - 1), (1, D - 1), (1, 1)]
    out = []
    for seq in (corners, corners[::-1]):
        for a, b in zip(seq[:-1], seq[1:]):
            a, b = np.asarray(a, float), np.asarray(b, float)
            n = int(np.linalg.norm(b - a) / step_m)
            yaw = float(np.arctan2(*(b - a)[::-1]))
            out += [(*(a + (b - a) * k / n), yaw) for k in range(n)]
    # skip the poses inside the metal cabinet of the east corridor
    plan = corridor_loop()
    return [p for p in out
            if all(max(abs(p[0] - c.center[0]) - c.size_m[0] / 2,
                       abs(p[1] - c.center[1]) - c.size_m[1] / 2) > 0.25 for c in plan.clutter)]


def iou(a, b) -> float:
    x0, y0 = max(a.x, b.x), max(a.y, b.y)
    x1, y1 = min(a.x + a.w, b.x + b.w), min(a.y + a.h, b.y + b.h)
    i = max(0.0, x1 - x0) * max(0.0, y1 - y0)
    return i / (a.w * a.h + b.w * b.h - i + 1e-9)


def evaluate(name: str, detector, poses) -> None:
    plan = corridor_loop()
    cam = SimCamera(plan)
    lidar = Lidar(World(plan).edges, rng=0)
    truth_xy = object_points(plan)
    n_doors, n_plates = len(plan.doors), len(plan.plates)
    # every detection (the run loop keeps those >= LandmarkCameraOptions.min_score, 0.7)
    lc = LandmarkCamera(cam.camera.fx, cam.camera.cx, detector=detector,
                        options=LandmarkCameraOptions(min_score=0.0))
    scored = defaultdict(list)
    usable = defaultdict(int)
    found = defaultdict(int)
    ocr = {"read": 0, "right": 0, "wrong": 0, "plates": 0}
    loc_err = defaultdict(list)
    n_det, t_det = 0, 0.0
    for pose in poses:
        image = cam.capture(pose)
        scan = lidar.scan(np.asarray(pose))
        gt = [b for b in cam.last.boxes if not b.ignore]
        t0 = time.perf_counter()
        boxes = lc.detect(image)
        t_det += time.perf_counter() - t0
        n_det += len(boxes)
        obs = lc.observe(image, scan, boxes=boxes)
        ok_gt = [g for g in gt if g.w >= 12 and g.h >= 12 and g.visible_fraction >= 0.6]
        for g in ok_gt:
            usable[g.label] += 1
            if any(b.label == g.label and iou(b, g) >= 0.5 for b in boxes):
                found[g.label] += 1
        for b in boxes:
            match = max(((iou(b, g), g) for g in gt if g.label == b.label),
                        default=(0.0, None), key=lambda t: t[0])
            scored[b.label].append((float(b.score), match[0] >= 0.5))
            if match[0] < 0.5:
                continue
            g = match[1]
            idx = int(g.extra["index"]) + {"door": 0, "text": n_doors,
                                            "sign": n_doors + n_plates}[g.label]
            o = _observation_of(lc, b, obs)
            if o is not None:
                a = pose[2] + o.bearing_rad
                xy = np.array(pose[:2]) + o.range_m * np.array([np.cos(a), np.sin(a)])
                loc_err[b.label].append(float(np.hypot(*(xy - truth_xy[idx]))))
                if b.label == "text" and b.w >= lc.options.min_plate_width_px:
                    ocr["plates"] += 1
                    if o.text:
                        ocr["read"] += 1
                        right = o.text.casefold() == str(g.extra["text"]).casefold()
                        ocr["right" if right else "wrong"] += 1
    print(f"== {name}: {len(poses)} frames, {n_det / len(poses):.2f} detections/frame, "
          f"{1000 * t_det / len(poses):.0f} ms/frame")
    for label in ("door", "text", "sign"):
        s = np.asarray(scored.get(label, []), float).reshape(-1, 2)
        row = []
        for thr in (0.0, 0.5, 0.7, 0.9):
            m = s[:, 0] >= thr
            row.append(f">={thr}: {int(m.sum())} prec {s[m, 1].mean():.2f}" if m.any()
                       else f">={thr}: 0")
        rec = found[label] / usable[label] if usable[label] else float("nan")
        print(f"  {label:5s} recall {rec:.2f} of {usable[label]} usable; " + "; ".join(row))
    print(f"  OCR on detected plates >= {lc.options.min_plate_width_px} px: {ocr}")
    for label, err in loc_err.items():
        e = np.asarray(err)
        print(f"  {label:5s} localisation (bearing + LIDAR range) of true detections: median "
              f"{np.median(e):.3f} m, 90 % {np.percentile(e, 90):.3f} m, n {len(e)}")


def _observation_of(lc: LandmarkCamera, b, obs):
    """The observation made from box ``b``: same kind, bearing inside the box's span."""
    from sim2d.camera import bearing_of_column
    from sim2d.landmarks_camera import KIND_OF_LABEL

    left = float(bearing_of_column(b.x, lc.cx, lc.fx))
    right = float(bearing_of_column(b.x + b.w, lc.cx, lc.fx))
    centre = 0.5 * (left + right)
    kind = KIND_OF_LABEL.get(b.label)
    inside = [o for o in obs if o.kind == kind and right - 1e-6 <= o.bearing_rad <= left + 1e-6]
    return min(inside, key=lambda o: abs(o.bearing_rad - centre), default=None)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--detector", default=str(default_model_path()))
    ap.add_argument("--step", type=float, default=0.75, help="metres between frames")
    ap.add_argument("--no-peer", action="store_true",
                    help="skip the peer, the shipped raw model `fast` (rendered scenes)")
    args = ap.parse_args()
    poses = route(args.step)
    evaluate(f"sim-camera model ({args.detector})", load_detector(args.detector), poses)
    if not args.no_peer:
        evaluate("workbench.acf shipped model fast (raw)", load_detector("fast"), poses)


if __name__ == "__main__":
    main()
