"""Soft-cascade operating point: AP, LAMR, maximum recall and detections per cascade.

Trains one door detector on rendered scenes with Dollár's constant soft cascade
(``casc_recall=None``) and detects the same test set with several constant
thresholds (``cascThr``, default -1) and with rejection traces fitted on the
training images by multiple-instance pruning for several ``casc_recall`` values
(:func:`workbench.acf.calibrate_cascade`), so the figures differ only by the
cascade. Detection time per row is in ``bench_acf.py --detect-only --model M``
(``--save DIR`` writes each row's model there).

Usage: ``python benchmarks/bench_acf_casc.py [--train 300] [--test 100] [--thr=-1,-2,-3,-5]
[--recall 0.95,0.98,1] [--margin 0,4,8] [--visibility full] [--save DIR]``

``--margin`` adds, for every ``casc_recall``, rows with the trace lowered by each
margin at detection (``AcfOptions.casc_margin``; the rows without it use margin 0).
"""

from __future__ import annotations

import argparse
import time

from workbench.acf import calibrate_cascade, train_detector
from workbench.datasets import load
from workbench.experiments.detection import acf_options, evaluate_detector_on


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", type=int, default=300, help="training scenes (640x480)")
    ap.add_argument("--test", type=int, default=100, help="test scenes (640x480)")
    ap.add_argument("--thr", default="-1,-2,-3,-5", help="comma-separated casc_thr values")
    ap.add_argument("--recall", default="0.95,0.98,1",
                    help="comma-separated casc_recall values (rejection traces at casc_thr -1)")
    ap.add_argument("--margin", default="0,8",
                    help="comma-separated casc_margin values for the trace rows")
    ap.add_argument("--visibility", default="full", choices=("full", "partial"))
    ap.add_argument("--save", default=None, metavar="DIR", help="write each row's model here")
    args = ap.parse_args()
    spec = ("synth:doors?n={n}&seed={s}&width=640&height=480&visibility="
            + args.visibility)
    train = load(spec.format(n=args.train, s=0))
    test = load(spec.format(n=args.test, s=1000))
    t0 = time.process_time()
    det = train_detector(train, classes=["door"], options=acf_options({"casc_recall": None}),
                         prior="raw", progress=False, rng=0)
    print(f"trained on {args.train} scenes in {time.process_time() - t0:.0f} s CPU")
    rows = [(f"casc_thr {float(v):g}", det.with_options(casc_thr=float(v), casc_margin=0.0))
            for v in args.thr.split(",") if v]
    for v in (float(r) for r in args.recall.split(",") if r):
        t0 = time.process_time()
        cal = calibrate_cascade(det, train, recall=v)
        lows = [round(float(m.rejection.min()), 1) for m in cal.models]
        print(f"casc_recall {v:g}: traces fitted in {time.process_time() - t0:.0f} s CPU, "
              f"lowest threshold per aspect model {lows}")
        for mg in (float(m) for m in args.margin.split(",") if m):
            rows.append((f"recall {v:g} margin {mg:g}", cal.with_options(casc_margin=mg)))
    print("cascade                  AP VOC   LAMR  max recall  detections  GT")
    for name, d in rows:
        ev = evaluate_detector_on(d, test, ["door"])
        e = ev["per_class"]["door"]
        print(f"{name:23s}  {e['ap_voc']:7.3f}  {e['lamr']:5.3f}  {max(e['recall']):10.3f}"
              f"  {e['n_det']:10d}  {e['n_gt']:3d}")
        if args.save:
            d.save(f"{args.save}/{name.replace(' ', '_')}")


if __name__ == "__main__":
    main()
