"""Vanishing points on York Urban: workbench.layout against lu-vp-detect, one run.

Prints, for each method, the median angular error (degrees, Hungarian matched,
sign-agnostic), the fractions within 2/5/10 degrees, the horizon-error AUC
(up to 0.25 of the image height) and seconds per image.

lu-vp-detect (Xiaohu Lu's 2-line exhaustive search, PyPI ``lu-vp-detect``)
crashes on OpenCV 5, so it runs in its own virtual environment with OpenCV < 5
(``opencv-contrib-python<5``, its declared dependency, pinned; created at
``--venv`` on first use with pip) in a subprocess; it needs the focal length,
which it is given (the true one). Ours is measured with the focal estimated and
with it given.

Usage::

    python benchmarks/bench_vp.py [--data /work/shared/data/yorkurban] [--venv /tmp/luvp-venv]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from workbench.datasets import load
from workbench.layout.evaluate import evaluate_vp
from workbench.metrics.vp import (
    cumulative_auc,
    directions_from_points,
    horizon_error,
    horizon_line,
    vp_angular_errors,
)

LU_SCRIPT = r"""
import json, sys, time
import numpy as np
from lu_vp_detect import VPDetection
jobs = json.load(open(sys.argv[1]))
out = []
for j in jobs:
    vpd = VPDetection(length_thresh=30, principal_point=tuple(j["pp"]),
                      focal_length=j["focal"], seed=0)
    t = time.perf_counter()
    vpd.find_vps(j["path"])
    out.append({"vps_2D": np.asarray(vpd.vps_2D).tolist(), "seconds": time.perf_counter() - t})
json.dump(out, open(sys.argv[2], "w"))
"""


def ensure_venv(venv: Path) -> Path | None:
    py = venv / "bin" / "python"
    if not py.exists():
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    check = "import lu_vp_detect, cv2; assert int(cv2.__version__.split('.')[0]) < 5"
    ok = subprocess.run([str(py), "-c", check], capture_output=True)
    if ok.returncode != 0:
        # lu-vp-detect depends on opencv-contrib-python, whose 5.x it crashes on: pin it
        r = subprocess.run([str(py), "-m", "pip", "install", "-q", "lu-vp-detect",
                            "opencv-contrib-python<5"], capture_output=True, text=True)
        if r.returncode != 0:
            print("lu-vp-detect could not be installed:", r.stderr[-500:])
            return None
    return py


def summary(name, errs, hors, secs):
    e = np.concatenate(errs)
    e = np.where(np.isfinite(e), e, 90.0)
    print(f"{name:34s} median {np.median(e):6.2f} deg  within 2/5/10: {np.mean(e <= 2):.3f} "
          f"{np.mean(e <= 5):.3f} {np.mean(e <= 10):.3f}  horizon AUC "
          f"{cumulative_auc(np.array(hors)):.3f}  {secs:.3f} s/image")
    return float(np.median(e))


def main() -> int:
    ap = argparse.ArgumentParser()
    root = Path(os.environ.get("SCENE_WORKBENCH_DATA",
                               Path(__file__).resolve().parents[1].parent / "shared" / "data"))
    ap.add_argument("--data", default=str(root / "yorkurban"))
    ap.add_argument("--venv", default="/tmp/luvp-venv")
    args = ap.parse_args()
    ds = load(f"yorkurban:{args.data}")
    n = len(ds)
    print(f"York Urban: {n} images")
    medians = {}
    for known in (False, True):
        res = evaluate_vp(ds, known_focal=known)
        medians[f"ours_{known}"] = summary(
            f"workbench ({'given' if known else 'estimated'} focal)",
            [r["errors_deg"] for r in res.per_image], [r["horizon_error"] for r in res.per_image],
            res.seconds / n)
        if not known:
            print(f"{'':34s} median focal error {100 * res.median_focal_error:.1f} %")
    py = ensure_venv(Path(args.venv))
    if py is None:
        return 0
    jobs = []
    for i in range(n):
        a = ds.annotation(i)
        jobs.append({"path": str(Path(args.data) / a.file_name), "pp": a.extra["pp"],
                     "focal": a.layout.focal})
    with tempfile.TemporaryDirectory() as tmp:
        jp, op = Path(tmp) / "jobs.json", Path(tmp) / "out.json"
        sp = Path(tmp) / "lu.py"
        jp.write_text(json.dumps(jobs))
        sp.write_text(LU_SCRIPT)
        t = time.perf_counter()
        r = subprocess.run([str(py), str(sp), str(jp), str(op)], capture_output=True, text=True)
        if r.returncode != 0:
            print("lu-vp-detect failed:", r.stderr[-800:])
            return 0
        out = json.loads(op.read_text())
        _ = time.perf_counter() - t
    errs, hors, secs = [], [], []
    for j, o, i in zip(jobs, out, range(n)):
        a = ds.annotation(i)
        image_w, image_h = a.width, a.height
        d = directions_from_points(np.asarray(o["vps_2D"]), j["focal"], tuple(j["pp"]))
        gt = np.asarray(a.layout.vp)
        errs.append(vp_angular_errors(d, gt).errors_deg)
        vert = d[int(np.argmax(np.abs(d[:, 1])))]
        hors.append(horizon_error(horizon_line(vert, j["focal"], j["pp"]),
                                  horizon_line(gt[0], j["focal"], j["pp"]), image_w, image_h))
        secs.append(o["seconds"])
    medians["lu"] = summary("lu-vp-detect (given focal)", errs, hors, float(np.mean(secs)))
    print(f"ratio of medians, lu-vp-detect / ours (estimated focal): "
          f"{medians['lu'] / medians['ours_False']:.2f}; (given focal): "
          f"{medians['lu'] / medians['ours_True']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
