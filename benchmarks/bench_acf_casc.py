"""Soft-cascade operating point: AP, LAMR, maximum recall and detections per ``casc_thr``.

Trains one door detector on rendered scenes and detects the same test set with
several constant soft-cascade thresholds (Dollár's ``cascThr``, default -1), so the
figures differ only by the threshold. Detection time per threshold is in
``bench_acf.py --detect-only --model M`` (a copy of the model with another
``casc_thr`` in its JSON).

Usage: ``python benchmarks/bench_acf_casc.py [--train 300] [--test 100] [--thr=-1,-2,-3,-5]``
"""

from __future__ import annotations

import argparse
import time

from workbench.acf import train_detector
from workbench.datasets import load
from workbench.experiments.detection import acf_options, evaluate_detector_on


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", type=int, default=300, help="training scenes (640x480)")
    ap.add_argument("--test", type=int, default=100, help="test scenes (640x480)")
    ap.add_argument("--thr", default="-1,-2,-3,-5", help="comma-separated casc_thr values")
    args = ap.parse_args()
    spec = "synth:doors?n={n}&seed={s}&width=640&height=480&visibility=full"
    train = load(spec.format(n=args.train, s=0))
    test = load(spec.format(n=args.test, s=1000))
    t0 = time.process_time()
    det = train_detector(train, classes=["door"], options=acf_options({}), prior="raw",
                         progress=False, rng=0)
    print(f"trained on {args.train} scenes in {time.process_time() - t0:.0f} s CPU")
    print("casc_thr   AP VOC   LAMR  max recall  detections  GT")
    for thr in (float(v) for v in args.thr.split(",")):
        ev = evaluate_detector_on(det.with_options(casc_thr=thr), test, ["door"])
        e = ev["per_class"]["door"]
        print(f"{thr:8.1f}  {e['ap_voc']:7.3f}  {e['lamr']:5.3f}  {max(e['recall']):10.3f}"
              f"  {e['n_det']:10d}  {e['n_gt']:3d}")


if __name__ == "__main__":
    main()
