"""Approximated vs exact channel pyramid: detection AP of one detector on both.

The fast feature pyramid (Dollár et al., TPAMI 2014) computes channels exactly at
one scale per octave and approximates the ``n_approx`` scales in between; the
issue's target is an AP within 0.01 of the all-exact pyramid at >= 3x its speed.
This script trains a detector (``--train SPEC``, or loads ``--model``), renders
the test images once into memory and evaluates the same trees with each pyramid
variant, printing per class the AP VOC, its difference to the exact pyramid, the
number of ground-truth boxes and the pyramid time (CPU, one thread) of each
variant against the exact one.

Usage::

    python benchmarks/bench_acf_pyramid.py \\
        --train "synth:plates-signs?n=120&seed=0&width=640&height=480" --classes text,sign \\
        --test "synth:plates-signs?n=40&seed=1000&width=640&height=480" --save /tmp/ps
    python benchmarks/bench_acf_pyramid.py --model /tmp/ps.npz --test SPEC [--variants ...]

Variants (``--variants``, comma separated): ``model`` (the detector's own pyramid
options), ``exact`` (``n_approx=0``), ``approxN`` (``n_approx=N`` with the
detector's other options), ``lam=A/B/C`` (the power-law exponents of colour,
magnitude and orientation channels replaced), ``lam=image`` (exponents measured on
each image between its first two octaves, ``chnsPyramid`` with ``lambdas=[]``),
``finer`` (approximated scales resampled from the next finer exact scale only).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace

import cv2
import numpy as np


def _variant(det, name: str):
    """A copy of ``det`` with the pyramid of variant ``name``."""
    p = det.options.pyramid
    if name == "model":
        return det
    if name == "exact":
        return det.with_options(pyramid=replace(p, n_approx=0))
    if name.startswith("approx"):
        return det.with_options(pyramid=replace(p, n_approx=int(name[6:])))
    if name == "finer":
        from workbench.acf.pyramid import chns_pyramid

        d = replace(det)
        d.pyramid = lambda image, extra=None: chns_pyramid(
            image, min_ds=d.min_ds, pad=d.pad, channel_options=d.options.channels,
            options=d.options.pyramid, extra=extra, approx_from="finer")
        return d
    if name == "lam=image":
        return _per_image_lambdas(det)
    if name.startswith("lam="):
        lam = tuple(float(v) for v in name[4:].split("/"))
        return det.with_options(pyramid=replace(p, lambdas=lam + (0.0,) * (4 - len(lam))))
    raise SystemExit(f"unknown variant {name!r}; use model, exact, approxN or lam=A/B/C")


def _per_image_lambdas(det):
    """``chnsPyramid`` with ``lambdas=[]``: exponents from the image's first two octaves."""
    from workbench.acf.channels import channel_types, compute_channels
    from workbench.acf.pyramid import chns_pyramid

    d = replace(det)
    copts = det.options.channels

    def pyramid(image, extra=None):
        h, w = image.shape[:2]
        half = cv2.resize(image, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        ex_half = None if extra is None else cv2.resize(np.asarray(extra, np.float32),
                                                        (w // 2, h // 2))
        f0 = compute_channels(image, options=copts, extra=extra)
        f1 = compute_channels(half, options=copts, extra=ex_half)
        types = channel_types(copts, f0.shape[0] - copts.n_channels)
        lam = [0.0, 0.0, 0.0, 0.0]
        for t in range(3):
            m0, m1 = f0[types == t].mean(), f1[types == t].mean()
            lam[t] = float(-np.log2(m1 / m0) / np.log2(0.5)) if m0 > 0 and m1 > 0 else 0.0
        p = replace(d.options.pyramid, lambdas=tuple(lam))
        return chns_pyramid(image, min_ds=d.min_ds, pad=d.pad, channel_options=copts,
                            options=p, extra=extra)

    d.pyramid = pyramid
    return d


def _cpu_ms(fn, repeats: int = 3) -> float:
    fn()
    best = np.inf
    for _ in range(repeats):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--model", help="detector .npz")
    src.add_argument("--train", metavar="SPEC", help="training data set")
    ap.add_argument("--classes", default="text,sign")
    ap.add_argument("--n-weak", default="32,128,512,2048")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--save", default=None, help="with --train: write the detector here")
    ap.add_argument("--test", action="append", required=True, metavar="SPEC")
    ap.add_argument("--variants", default="model,exact")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    from workbench.acf import AcfOptions, load_detector, train_detector
    from workbench.acf.evaluate import evaluate_detector
    from workbench.datasets import load
    from workbench.datasets.base import ListDataset

    classes = [c for c in args.classes.split(",") if c]
    if args.model:
        det = load_detector(args.model)
        print(f"model {args.model}: {len(det.models)} aspect models, classes {det.classes}")
    else:
        t0 = time.perf_counter()
        c0 = time.process_time()
        train = load(args.train)
        opts = AcfOptions(n_weak=tuple(int(v) for v in args.n_weak.split(",")))
        det = train_detector(train, classes=classes, options=opts, rng=args.seed,
                             progress=False, n_jobs=args.jobs)
        print(f"trained on {args.train}: {len(det.models)} aspect models "
              f"{[m.spec.model_ds for m in det.models]}, {time.perf_counter() - t0:.0f} s wall, "
              f"{time.process_time() - c0:.0f} s CPU, load {os.getloadavg()[0]:.1f}")
        if args.save:
            det.save(args.save)
            print(f"saved {args.save}.npz")
    print(f"pyramid options: {det.options.pyramid}")
    classes = [c for c in classes if c in det.classes]
    variants = [v for v in args.variants.split(",") if v]
    for spec in args.test:
        ds = load(spec)
        test = ListDataset(list(ds.annotations()), [ds.image(i) for i in range(len(ds))],
                           name=spec)
        n_gt = {c: sum(1 for a in test.annotations() for b in a.boxes
                       if b.label == c and not b.ignore) for c in classes}
        present = [c for c in classes if n_gt[c] > 0]  # AP is undefined without boxes
        img = test.image(0)
        res, times = {}, {}
        for v in variants:
            d = _variant(det, v)
            res[v] = evaluate_detector(d, test, classes=present)
            prep, extra, _ = d.prepare(img, np.zeros(img.shape[:2], np.uint8)
                                       if d.prior != "raw" else None)
            times[v] = _cpu_ms(lambda d=d, prep=prep, extra=extra: d.pyramid(prep, extra))
        print(f"test {spec} ({len(test)} images, {img.shape[1]}x{img.shape[0]}; "
              f"load {os.getloadavg()[0]:.1f})")
        ref = "exact" if "exact" in variants else variants[0]
        for v in variants:
            cells = ", ".join(
                f"{c} {res[v][c].ap_voc:.3f} ({res[v][c].ap_voc - res[ref][c].ap_voc:+.3f}, "
                f"LAMR {res[v][c].lamr:.3f})" for c in present)
            print(f"  {v:8s} pyramid {times[v]:6.1f} ms CPU ({times[ref] / times[v]:.2f}x "
                  f"faster than {ref}) | AP VOC (vs {ref}): {cells}")
        print(f"  ground-truth boxes: {n_gt}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
