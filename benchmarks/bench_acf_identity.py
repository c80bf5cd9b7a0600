"""Are two versions of the detector code bit-identical? Dump, then compare.

``dump OUT.npz`` runs the shipped model on a fixed list of images (rendered doors,
rendered plates and signs, and the first photos of the development exit signs and
DoorDetect doors when ``../shared/data`` is there) with the approximated and the
exact pyramid and stores every box (x, y, w, h, confidence, raw score, aspect
model, class) and every pyramid level. ``compare A.npz B.npz`` reports the arrays
that differ (exit status 1 if any). To compare the working tree with a commit::

    git archive HEAD workbench | tar -x -C /tmp/old
    PYTHONPATH=/tmp/old python benchmarks/bench_acf_identity.py dump /tmp/old.npz
    python benchmarks/bench_acf_identity.py dump /tmp/new.npz
    python benchmarks/bench_acf_identity.py compare /tmp/old.npz /tmp/new.npz
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

MODEL = Path(__file__).resolve().parents[1] / "workbench" / "acf" / "models" / "default.npz"


def _data_root() -> Path:
    env = os.environ.get("SCENE_WORKBENCH_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data"


def dump(out: str, per_set: int) -> int:
    from workbench.acf import load_detector
    from workbench.datasets import load

    det = load_detector(str(MODEL))
    exact = det.with_options(pyramid=replace(det.options.pyramid, n_approx=0))
    root = _data_root()
    specs = ["synth:doors?n=8&seed=1", "synth:plates-signs?n=4&seed=1000&width=640&height=480"]
    if root.is_dir():
        specs += [f"csv:{root}/exitsigns/boxes.csv?classes=Exit_sign:sign&strict=0",
                  f"yolo:{root}/doordetect?classes=door&strict=0"]
    arrays = {}
    for spec in specs:
        ds = load(spec)
        for i in range(min(len(ds), per_set)):
            img = ds.image(i)
            for name, d in (("approx", det), ("exact", exact)):
                rows = [[b.x, b.y, b.w, b.h, b.score, b.extra["acf_score"], b.extra["acf_model"],
                         det.classes.index(b.label)] for b in d.detect(img)]
                arrays[f"{spec}|{i}|{name}"] = np.array(rows, np.float64).reshape(-1, 8)
            arrays[f"{spec}|{i}|pyramid"] = np.concatenate(
                [p.ravel() for p in det.pyramid(img).data])
    np.savez(out, **arrays)
    n_boxes = sum(len(v) for k, v in arrays.items() if not k.endswith("pyramid"))
    print(f"wrote {out}: {len(arrays)} arrays, {n_boxes} boxes, sets {specs}")
    return 0


def compare(a_path: str, b_path: str) -> int:
    a, b = np.load(a_path), np.load(b_path)
    if sorted(a.files) != sorted(b.files):
        print("different image lists:", sorted(set(a.files) ^ set(b.files)))
        return 1
    bad = [k for k in a.files if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k])]
    n_boxes = sum(len(a[k]) for k in a.files if not k.endswith("pyramid"))
    print(f"{len(a.files)} arrays ({n_boxes} boxes): {len(bad)} differ")
    for k in bad:
        print("  differs:", k)
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("out")
    d.add_argument("--per-set", type=int, default=6, help="images per data set (6)")
    c = sub.add_parser("compare")
    c.add_argument("a")
    c.add_argument("b")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    return dump(args.out, args.per_set) if args.cmd == "dump" else compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
