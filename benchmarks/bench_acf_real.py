"""Cross-validated AP of an ACF detector on a real data set, with option overrides.

Trains one detector per fold (the reproduction's split: shuffled k-fold, or grouped
by the specs' ``groups=`` rules, :func:`workbench.datasets.folds.dataset_folds`) and
prints per fold and on average: VOC AP, LAMR, maximum recall at IoU 0.5 and the
training time. Options are :class:`workbench.acf.AcfOptions` fields as JSON, so a
change can be measured against the defaults on the same folds, in the same run.
``--extra SPEC`` (repeatable) adds a data set (e.g. rendered doors) to every
training fold. Several ``--spec`` are
split into folds together; with their ``classes=`` each image labels only its own
set's classes (:attr:`workbench.annotation.Annotation.labelled`).
``--casc-thr=-1,-3,-10`` (with ``=``: the list starts with a minus) evaluates
each fold's detector at several soft-cascade thresholds (the detection time per
image beside each; the first evaluation of a fold also recovers its layouts, which a
run-wide temporary cache then keeps for the rest of the run), and ``--load-models
DIR`` evaluates the detectors a ``--save-models DIR`` run wrote instead of training.
``--wall-views`` evaluates each detector (``prior`` mode) also with
``AcfOptions.wall_views``: the views of the walls each photo shows obliquely.
``--variants '[{"ensemble_fusion": "mean"}, {"gate_factor": 0.5}]'`` evaluates each
detector also with each set of detection-time option changes
(:meth:`workbench.acf.Detector.with_options`), one row per set.

Usage: ``python benchmarks/bench_acf_real.py
[--spec "yolo:../shared/data/doordetect?classes=door&strict=0" [--spec SPEC ...]]
[--classes door]
[--folds 3] [--prior raw] [--acf '{"n_weak": [32, 128, 512]}'] [--extra SPEC]
[--save-models DIR | --load-models DIR] [--casc-thr=-1,-3] [--wall-views]
[--variants JSON-LIST]``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from workbench.acf import layout_cache, load_detector, train_detector
from workbench.datasets import concat, load
from workbench.datasets.folds import dataset_folds
from workbench.experiments.detection import acf_options, evaluate_detector_on

DATA = Path(os.environ.get("SCENE_WORKBENCH_DATA")
            or Path(__file__).resolve().parents[1].parent / "shared" / "data")


def _thresholds(text: str) -> list[float]:
    """``--casc-thr`` as a list: comma-separated numbers."""
    try:
        return [float(t) for t in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}") from None


def _label(thr: float | None, wall: bool, variant: str = "") -> str:
    """What a printed row was evaluated with, beyond the trained detector."""
    return (("" if thr is None else f"casc_thr {thr:g}  ") + ("wall views  " if wall else "")
            + (f"{variant}  " if variant else ""))


def _variants(text: str) -> list[dict]:
    """``--variants`` as a list of option dicts (JSON)."""
    try:
        out = json.loads(text)
    except json.JSONDecodeError as e:
        raise argparse.ArgumentTypeError(f"--variants is not JSON: {e}") from None
    if not isinstance(out, list) or not all(isinstance(v, dict) for v in out):
        raise argparse.ArgumentTypeError("--variants must be a JSON list of objects")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", action="append", default=None,
                    help="data set (repeatable: the folds split the sets' images together, "
                         "e.g. doors and exit signs for a two-class detector; default: "
                         "the DoorDetect doors)")
    ap.add_argument("--classes", default="door")
    ap.add_argument("--folds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--prior", default="raw", choices=("raw", "overlay", "prior"))
    ap.add_argument("--acf", default="{}", help="AcfOptions overrides as JSON")
    ap.add_argument("--extra", action="append", default=None,
                    help="data set added to every training fold (repeatable)")
    models = ap.add_mutually_exclusive_group()
    models.add_argument("--save-models", default=None, metavar="DIR",
                        help="write each fold's detector as DIR/foldK.npz")
    models.add_argument("--load-models", default=None, metavar="DIR",
                        help="evaluate DIR/foldK.npz (from --save-models with the same "
                             "--spec, --folds and --seed) instead of training")
    ap.add_argument("--casc-thr", default=None, metavar="T[,T...]", type=_thresholds,
                    help="evaluate each fold's detector at these soft-cascade thresholds "
                         "(default: the trained casc_thr)")
    ap.add_argument("--wall-views", action="store_true",
                    help="evaluate each detector also with its wall views (prior mode)")
    ap.add_argument("--variants", default=None, metavar="JSON", type=_variants,
                    help="also evaluate each detector with each of these option changes")
    args = ap.parse_args()
    if args.wall_views and args.prior != "prior":
        ap.error("--wall-views needs --prior prior")
    warnings.simplefilter("ignore")
    classes = args.classes.split(",")
    specs = args.spec or [f"yolo:{DATA}/doordetect?classes=door&strict=0"]
    ds = concat([load(s) for s in specs])  # keeps each spec's groups
    extra = concat([load(s) for s in args.extra]) if args.extra else None
    options = acf_options(json.loads(args.acf))
    print(f"{' + '.join(specs)}  prior={args.prior}  acf={args.acf}  extra={args.extra}",
          flush=True)
    thrs = args.casc_thr or [None]
    views = [False, True] if args.wall_views else [False]
    variants = [""] + [json.dumps(v, sort_keys=True) for v in args.variants or []]
    runs = [(t, v, x) for t in thrs for v in views for x in variants]
    aps = {(c, *r): [] for c in classes for r in runs}
    if args.prior != "raw" and layout_cache.directory() is None:
        # one layout per image for the whole run: without it every fold's training and
        # every evaluation (one per threshold) would recover each image's layout again;
        # the entries are float16 either way, so no figure changes
        layouts = tempfile.TemporaryDirectory(prefix="bench-acf-real-layouts-")
        layout_cache.set_directory(layouts.name)
    for k, (tr, te) in enumerate(dataset_folds(ds, args.folds, args.seed)):
        train = ds.subset(tr) if extra is None else concat([ds.subset(tr), extra])
        t0 = time.perf_counter()
        if args.load_models:
            det = load_detector(Path(args.load_models) / f"fold{k}.npz")
            n = det.metadata.get("n_images")
            if n is not None and n != len(train):
                raise SystemExit(f"{args.load_models}/fold{k}.npz was trained on {n} images, "
                                 f"fold {k} has {len(train)}: not this run's folds (--spec, "
                                 f"--folds, --seed, --extra)")
        else:
            det = train_detector(train, classes=classes, options=options, prior=args.prior,
                                 progress=False, rng=args.seed)
        secs = time.perf_counter() - t0
        if args.save_models:
            Path(args.save_models).mkdir(parents=True, exist_ok=True)
            det.save(Path(args.save_models) / f"fold{k}.npz")
        for thr, wall, variant in runs:
            run = det if thr is None else det.with_options(casc_thr=thr)
            run = run.with_options(wall_views=True) if wall else run
            run = run.with_options(**json.loads(variant)) if variant else run
            out = evaluate_detector_on(run, ds.subset(te), classes)
            for c in classes:
                r = out["per_class"][c]
                aps[c, thr, wall, variant].append(r["ap_voc"])
                at = _label(thr, wall, variant)
                print(f"fold {k} {c:6s} {at}AP {r['ap_voc']:.3f}  LAMR {r['lamr']:.3f}  "
                      f"max recall {max(r['recall'], default=0):.3f}  boxes {r['n_gt']}  "
                      f"{'loaded' if args.load_models else f'train {secs:.0f} s'}  "
                      f"detect {out['detect_seconds_per_image']:.2f} s/image",
                      flush=True)
    for (c, thr, wall, variant), v in aps.items():
        at = _label(thr, wall, variant)
        print(f"mean {c:6s} {at}AP {np.mean(v):.3f} ± {np.std(v):.3f}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {peak:.0f} MB; load {Path('/proc/loadavg').read_text().split()[:3]}")


if __name__ == "__main__":
    main()
