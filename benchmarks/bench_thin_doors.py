"""Thin-object models on rendered doors: AP without and with them, side by side in one run.

Trains a detector on rendered fully (or ``--visibility partial``: partially) visible
doors (the reproduction's ``doors`` preset), evaluates it on held-out scenes, adds
thin-object models (:func:`workbench.acf.thin.add_thin_models`: boxes with w/h below
``--max-aspect`` trained and scanned on the images stretched ``--stretch`` times
horizontally) and evaluates again. Prints AP (VOC), LAMR, maximum recall, the doors thinner than the
bound and the times. With the reproduction's disk caches
(``WORKBENCH_RENDER_CACHE``, ``WORKBENCH_LAYOUT_CACHE``) the scenes and layouts of a
full run are reused.

Usage: ``python benchmarks/bench_thin_doors.py [--train 300] [--test 100]
[--test-seed 1000 [--test-seed 2000]] [--prior prior] [--stretch 3] [--max-aspect 0.2]
[--visibility full|partial] [--images thin|all] [--shapes 2] [--load DIR]
[--width 640 --height 480] [--save DIR]``

``--load DIR`` takes the main detector from ``DIR/main.npz`` (a ``--save`` of an
earlier run) instead of training it, to compare thin-model settings on one detector.
"""

from __future__ import annotations

import argparse
import resource
import time
import warnings
from pathlib import Path

from workbench.acf import load_detector, train_detector
from workbench.acf.thin import add_thin_models, thin_box_counts
from workbench.datasets import load
from workbench.experiments.detection import evaluate_detector_on


def _spec(n: int, seed: int, args: argparse.Namespace) -> str:
    return (f"synth:doors?n={n}&seed={seed}&width={args.width}&height={args.height}"
            f"&visibility={args.visibility}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train", type=int, default=300, help="training scenes (default 300)")
    ap.add_argument("--test", type=int, default=100, help="test scenes per seed (default 100)")
    ap.add_argument("--test-seed", type=int, action="append", default=None,
                    help="seed of a test set (repeatable; default 1000, the reproduction's)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the training scenes")
    ap.add_argument("--prior", default="prior", choices=("raw", "overlay", "prior"))
    ap.add_argument("--stretch", type=float, default=3.0)
    ap.add_argument("--max-aspect", type=float, default=0.2)
    ap.add_argument("--visibility", default="full", choices=("full", "partial"),
                    help="the reproduction's fully or partially visible doors (default full)")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--images", default="thin", choices=("thin", "all"),
                    help="images the thin models train on (AcfOptions.thin_images)")
    ap.add_argument("--shapes", type=int, default=2,
                    help="thin aspect models per class, 0 = n_shapes's rule (thin_shapes)")
    ap.add_argument("--save", default=None, metavar="DIR",
                    help="write DIR/main.npz and DIR/thin.npz")
    ap.add_argument("--load", default=None, metavar="DIR",
                    help="take the main detector from DIR/main.npz instead of training it")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    train = load(_spec(args.train, args.seed, args))
    n_thin = thin_box_counts(train, ["door"], args.max_aspect, 8.0,
                             stretch=args.stretch)["door"]
    n_all = sum(1 for a in train.annotations() for b in a.boxes if b.label == "door")
    print(f"{train.name}  prior={args.prior}  stretch={args.stretch:g}  "
          f"thin doors {n_thin} of {n_all}", flush=True)
    t0 = time.perf_counter()
    if args.load:
        main_det = load_detector(Path(args.load) / "main.npz")
    else:
        main_det = train_detector(train, classes=["door"], prior=args.prior, progress=False,
                                  rng=args.seed)
    t_main = time.perf_counter() - t0
    t0 = time.perf_counter()
    thin_det = add_thin_models(main_det, train, stretch=args.stretch,
                               max_aspect=args.max_aspect, rng=args.seed, images=args.images,
                               n_shapes=args.shapes or None)
    t_thin = time.perf_counter() - t0
    verb = "load" if args.load else "train"
    print(f"{verb} {t_main:.0f} s, thin models {t_thin:.0f} s: {thin_det.metadata['thin']}",
          flush=True)
    if args.save:
        Path(args.save).mkdir(parents=True, exist_ok=True)
        main_det.save(Path(args.save) / "main")
        thin_det.save(Path(args.save) / "thin")
    for seed in args.test_seed or [1000]:
        test = load(_spec(args.test, seed, args))
        for name, det in (("without", main_det), ("with thin models", thin_det)):
            out = evaluate_detector_on(det, test, ["door"])
            r = out["per_class"]["door"]
            print(f"test seed {seed}  {name:16s}  AP {r['ap_voc']:.3f}  LAMR {r['lamr']:.3f}  "
                  f"max recall {max(r['recall'], default=0):.3f}  boxes {r['n_gt']}  "
                  f"detect {out['detect_seconds_per_image']:.2f} s/image", flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {peak:.0f} MB; load {Path('/proc/loadavg').read_text().split()[:3]}")


if __name__ == "__main__":
    main()
