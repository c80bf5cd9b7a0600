"""ACF detector speed and accuracy figures, each against a peer measured in the same run.

Prints:

1. detection time on a 640x480 image, one thread, against OpenCV's
   ``HOGDescriptor.detectMultiScale`` (default people detector, scale 1.05,
   stride 8). OpenCV 5 has no HOGDescriptor, so HOG runs in its own venv
   (``/tmp/hog-venv`` with ``opencv-python-headless<5``, created when missing;
   if that fails the HOG figure is reported as unavailable);
2. the approximated pyramid against every scale exact: time ratio and the AP
   of the same detector on both;
3. training time and peak memory on ``--train-images`` images of 640x480.

Usage::

    python benchmarks/bench_acf.py [--train-images 900] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

HOG_VENV = Path(os.environ.get("HOG_VENV", "/tmp/hog-venv"))

HOG_SCRIPT = textwrap.dedent("""
    import sys, time, numpy as np, cv2
    cv2.setNumThreads(1)
    img = np.load(sys.argv[1])
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    bgr = np.ascontiguousarray(img[:, :, ::-1])
    hog.detectMultiScale(bgr, winStride=(8, 8), scale=1.05)
    ts, cs = [], []
    for _ in range(int(sys.argv[2])):
        t = time.perf_counter(); c = time.process_time()
        hog.detectMultiScale(bgr, winStride=(8, 8), scale=1.05)
        ts.append(time.perf_counter() - t); cs.append(time.process_time() - c)
    print(min(ts), min(cs), cv2.__version__)
""")


def _hog_python() -> Path | None:
    py = HOG_VENV / "bin" / "python"
    if not py.exists():
        try:
            subprocess.run([sys.executable, "-m", "venv", str(HOG_VENV)], check=True)
            subprocess.run([str(py), "-m", "pip", "install", "-q", "opencv-python-headless<5",
                            "numpy<2.3"], check=True, timeout=600)
        except (subprocess.SubprocessError, OSError) as e:
            print(f"  HOG venv could not be created ({e}); HOG figure unavailable")
            return None
    return py


def time_hog(image: np.ndarray, repeats: int) -> tuple[float, float] | None:
    """Best wall and CPU seconds of HOG ``detectMultiScale`` (None when unavailable)."""
    py = _hog_python()
    if py is None:
        print("  (create it with: python -m venv /tmp/hog-venv && "
              "/tmp/hog-venv/bin/pip install 'opencv-python-headless<5' numpy)")
        return None
    tmp = Path("/tmp/bench_acf_image.npy")
    np.save(tmp, image)
    script = Path("/tmp/bench_acf_hog.py")
    script.write_text(HOG_SCRIPT)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run([str(py), str(script), str(tmp), str(repeats)], capture_output=True,
                         text=True, env=env)
    if out.returncode != 0:
        print("  HOG run failed:", out.stderr.strip().splitlines()[-1:])
        return None
    t, c, ver = out.stdout.split()
    print(f"  HOG (OpenCV {ver}) detectMultiScale: {float(t) * 1e3:.1f} ms wall, "
          f"{float(c) * 1e3:.1f} ms CPU")
    return float(t), float(c)


def best_time(fn, repeats: int, *, cpu: bool = False) -> float:
    """Best of ``repeats`` runs after a warm-up: wall seconds, or CPU seconds of the process."""
    clock = time.process_time if cpu else time.perf_counter
    fn()
    ts = []
    for _ in range(repeats):
        t = clock()
        fn()
        ts.append(clock() - t)
    return min(ts)


def stage_profile(det, image: np.ndarray, repeats: int) -> dict[str, float]:
    """Best CPU milliseconds of each stage of ``det.detect(image)`` (``raw`` mode).

    Stages: the channels of each exact octave (image resize + ``compute_channels``),
    the approximated levels (the rest of ``chns_pyramid``: resampling, power law,
    smoothing, padding), the window scan of all aspect models (``scan_pyramid_models``),
    the box regression of the windows that passed, and calibration + NMS + boxes
    (the rest of ``detect_pyramid``). Each is timed on its own, so the sum is close
    to, not equal to, the time of one ``detect``.
    """
    from workbench.acf.channels import compute_channels
    from workbench.acf.detect import scan_pyramid_models
    from workbench.acf.pyramid import pyramid_scales

    o = det.options
    prep, extra, conf = det.prepare(image, np.zeros(image.shape[:2], np.uint8)
                                    if det.prior != "raw" else None)
    h, w = prep.shape[:2]
    cpu = {}
    _, shw = pyramid_scales((h, w), det.min_ds, shrink=o.channels.shrink,
                            n_per_oct=o.pyramid.n_per_oct, n_oct_up=o.pyramid.n_oct_up)
    pyr = det.pyramid(prep, extra)
    t_exact = 0.0
    for i in np.nonzero(pyr.exact)[0]:
        hs, ws = int(round(shw[i, 0] * h)), int(round(shw[i, 1] * w))

        def chans(hs=hs, ws=ws):
            im = prep if (hs, ws) == (h, w) else cv2.resize(
                prep, (ws, hs), interpolation=cv2.INTER_AREA if hs < h else cv2.INTER_LINEAR)
            ex = None if extra is None else cv2.resize(np.asarray(extra, np.float32), (ws, hs))
            compute_channels(im, options=o.channels, extra=ex)

        t = best_time(chans, repeats, cpu=True)
        cpu[f"channels, exact level {i} ({ws}x{hs})"] = t
        t_exact += t
    t_pyr = best_time(lambda: det.pyramid(prep, extra), repeats, cpu=True)
    cpu[f"approximated levels ({int((~pyr.exact).sum())}: resample, power law, smooth, pad)"] \
        = max(t_pyr - t_exact, 0.0)
    cache: dict = {}
    scans = scan_pyramid_models(pyr, det.models, stride=o.stride, casc_thr=o.casc_thr,
                                cache=cache, casc_margin=o.casc_margin)
    cpu[f"window scan, {len(det.models)} aspect models ({sum(len(m.trees.hs) for m in det.models)}"
        " trees)"] = best_time(lambda: scan_pyramid_models(
            pyr, det.models, stride=o.stride, casc_thr=o.casc_thr, cache=cache,
            casc_margin=o.casc_margin), repeats,
            cpu=True)

    def regress():
        for m, (b, _, where) in zip(det.models, scans, strict=True):
            if m.regressor is not None and len(b):
                m.regressor.refine(pyr, m.spec, b, where)

    t_reg = best_time(regress, repeats, cpu=True)
    n_win = sum(len(s) for _, s, _ in scans)
    cpu[f"box regression ({n_win} windows passed the cascade)"] = t_reg
    t_dp = best_time(lambda: det.detect_pyramid(pyr, conf=conf), repeats, cpu=True)
    scan_key = next(k for k in cpu if k.startswith("window scan"))
    cpu["calibration, NMS, boxes (per class)"] = max(t_dp - cpu[scan_key] - t_reg, 0.0)
    return {k: v * 1e3 for k, v in cpu.items()}


def _cv_report(args, opts, nw, t0: float) -> int:
    """k-fold CV of one class (``--folds``, 2 by default): AP VOC / COCO, LAMR, recall at
    IoU 0.5 and 0.3, with and without box regression (the same trained detectors)."""
    from workbench.acf.evaluate import cross_validate_detections, redetect, without_regression
    from workbench.datasets import load

    data = load(args.cv)
    extra = load(args.cv_extra) if args.cv_extra else None
    c = args.cv_class
    cv = cross_validate_detections(data, classes=[c], k=args.folds, options=opts,
                                   extra_train=extra,
                                   box_regression=not args.no_regression)
    t_train = time.perf_counter() - t0
    variants = [("as trained", cv)]
    if not args.no_regression:
        variants.append(("no regression", redetect(cv, data, [without_regression(d)
                                                              for d in cv.detectors])))
    print(f"{args.folds}-fold CV {args.cv} n_weak {nw}"
          + (f" + train {args.cv_extra}" if extra else "")
          + (f" photometric {args.photometric}" if args.photometric else "")
          + (f" object_training_size {args.object_training_size}"
             if args.object_training_size else "")
          + f" ({t_train:.0f} s, load {os.getloadavg()[0]:.1f})")
    shapes = [[(m.spec.model_ds, m.n_pos) for m in d.models] for d in cv.detectors]
    print(f"  models per fold (model_ds, positives): {shapes}")
    for name, v in variants:
        r5, r3 = v.evaluate(iou=0.5)[c], v.evaluate(iou=0.3)[c]
        rec5 = float(r5.recall.max()) if len(r5.recall) else 0.0
        rec3 = float(r3.recall.max()) if len(r3.recall) else 0.0
        print(f"  {name:14s} AP VOC {r5.ap_voc:.3f} COCO {r5.ap_coco:.3f} LAMR {r5.lamr:.3f} "
              f"recall@0.5 {rec5:.3f} recall@0.3 {rec3:.3f} (AP@0.3 {r3.ap_voc:.3f}; "
              f"{r5.n_det} detections, {r5.n_gt} boxes)")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--train-images", type=int, default=900)
    ap.add_argument("--quick", action="store_true", help="small sizes (smoke run)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--model", default="fast",
                    help="detector .npz or shipped name (default: fast, the raw shipped model "
                         "the 0.3x target is for; `default` adds a layout recovery per image)")
    ap.add_argument("--skip-train", action="store_true", help="skip the training figure")
    ap.add_argument("--detect-only", action="store_true",
                    help="only the detection time (section 1) and the pyramid speed-up")
    ap.add_argument("--cv", default=None, metavar="SPEC",
                    help="instead: 2-fold cross-validated AP/LAMR of one class on SPEC")
    ap.add_argument("--cv-class", default="door")
    ap.add_argument("--folds", type=int, default=2,
                    help="with --cv: number of folds (2; 5 trains on 80 %% of the images)")
    ap.add_argument("--cv-extra", default=None, metavar="SPEC",
                    help="with --cv: extra training images for every fold (never tested)")
    ap.add_argument("--no-regression", action="store_true",
                    help="with --cv: train without box regression")
    ap.add_argument("--object-training-size", type=int, default=None,
                    help="with --cv: model area side in pixels (default: from the boxes)")
    ap.add_argument("--photometric", type=float, default=0.0,
                    help="with --cv: photometric jitter of the jittered positives (0 = off)")
    ap.add_argument("--n-shapes", type=int, default=None, help="with --cv: aspect models")
    ap.add_argument("--casc-thr", type=float, default=-1.0, help="with --cv: soft cascade")
    ap.add_argument("--n-weak", default="32,128,512")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    from workbench.acf import AcfOptions, load_detector, train_detector
    from workbench.acf.evaluate import evaluate_detector
    from workbench.acf.toy import toy_dataset

    if args.cv:
        nw = tuple(int(v) for v in args.n_weak.split(","))
        opts = AcfOptions(n_weak=nw, n_neg=3000, n_acc_neg=6000,
                          object_training_size=args.object_training_size,
                          n_shapes=args.n_shapes, casc_thr=args.casc_thr,
                          photometric=args.photometric)
        t0 = time.perf_counter()
        return _cv_report(args, opts, nw, t0)
    n_train = 40 if args.quick else args.train_images
    print("== 1. detection, 640x480, one thread")
    try:
        det = load_detector(args.model)
        print(f"  model: {args.model} ({det.prior}, {len(det.models)} aspect models, "
              f"classes {det.classes})")
    except Exception as e:  # no shipped model yet: a toy one
        print(f"  shipped model unavailable ({e}); using a toy model")
        det = train_detector(toy_dataset(30, size=(240, 320)), classes=["door"],
                             options=AcfOptions(n_weak=(16, 64)), progress=False)
    image = toy_dataset(1, size=(480, 640), rng=5)[0].image
    try:
        from workbench.datasets import synth

        image = synth.load("doors", n=1, seed=123)[0].image
        print("  image: synth:doors seed 123")
    except Exception:
        print("  image: toy clutter")
    print(f"  load average {os.getloadavg()[0]:.1f} (2 cores; wall times are inflated by "
          f"other jobs, CPU times less so)")
    if det.prior != "raw":
        # detect() caches the layout and line channels per image: time them apart, uncached
        from workbench.acf.prior import layout_confidences, recover_line_channels
        from workbench.layout import recover

        t0 = time.process_time()
        layout_confidences(recover(image), image.shape[:2])  # recover(): no cache
        t1 = time.process_time()
        if det.options.vp_lines:
            recover_line_channels(image)  # the first call on this image: nothing cached yet
        t2 = time.process_time()
        print(f"  {det.prior} mode: layout recovery {(t1 - t0) * 1e3:.0f} ms CPU, line channels "
              f"{(t2 - t1) * 1e3:.0f} ms CPU per new image (not in the figures below: "
              f"detect() caches both per image)")
    t_acf = best_time(lambda: det.detect(image), args.repeats)
    c_acf = best_time(lambda: det.detect(image), args.repeats, cpu=True)
    prep, extra, _ = det.prepare(image, np.zeros(image.shape[:2], np.uint8)
                                 if det.prior != "raw" else None)
    t_pyr = best_time(lambda: det.pyramid(prep, extra), args.repeats)
    c_pyr = best_time(lambda: det.pyramid(prep, extra), args.repeats, cpu=True)
    print(f"  ACF detect: {t_acf * 1e3:.1f} ms wall, {c_acf * 1e3:.1f} ms CPU "
          f"(pyramid {t_pyr * 1e3:.1f} ms wall, {c_pyr * 1e3:.1f} ms CPU)")
    stages = stage_profile(det, image, args.repeats)
    total = sum(stages.values())
    print(f"  stages (CPU ms, share of their sum {total:.1f} ms):")
    for k, v in stages.items():
        print(f"    {v:6.2f} ms {100 * v / total:5.1f} %  {k}")
    one = det.classes[0]
    det_one = replace(det, classes=[one], models=[m for m in det.models if m.spec.label == one])
    c_one = best_time(lambda: det_one.detect(image), args.repeats, cpu=True)
    print(f"  ACF detect, class {one!r} only ({len(det_one.models)} aspect models): "
          f"{c_one * 1e3:.1f} ms CPU")
    hog = time_hog(image, args.repeats)
    t_hog = None
    if hog:
        t_hog, c_hog = hog
        print(f"  ratio ACF / HOG = {t_acf / t_hog:.2f} wall, {c_acf / c_hog:.2f} CPU; "
              f"{one} only {c_one / c_hog:.2f} CPU (target <= 0.30); load average "
              f"{os.getloadavg()[0]:.1f}")

    print("== 2. approximated vs exact pyramid")
    exact_opts = replace(det.options.pyramid, n_approx=0)
    det_exact = det.with_options(pyramid=exact_opts)
    c_exact = best_time(lambda: det_exact.pyramid(prep, extra), args.repeats, cpu=True)
    t_exact = c_exact
    print(f"  pyramid approx {c_pyr * 1e3:.1f} ms CPU, exact {c_exact * 1e3:.1f} ms CPU, "
          f"speed-up {c_exact / c_pyr:.2f}x (target >= 3)")
    t_pyr = c_pyr
    if args.detect_only:
        return 0
    n_eval = 20 if args.quick else 60
    try:
        from workbench.datasets import synth

        test = synth.load("doors", n=n_eval, seed=999, visibility="full")
        name = f"synth:doors?n={n_eval}&seed=999&visibility=full"
    except Exception:
        test = toy_dataset(n_eval, size=(240, 320), rng=11)
        name = "toy"
    classes = [c for c in det.classes if any(b.label == c for a in test.annotations()
                                             for b in a.boxes)]
    ra = evaluate_detector(det, test, classes=classes)
    re = evaluate_detector(det_exact, test, classes=classes)
    for c in classes:
        print(f"  {name} {c}: AP approx {ra[c].ap_voc:.3f}, exact {re[c].ap_voc:.3f}, "
              f"|diff| {abs(ra[c].ap_voc - re[c].ap_voc):.3f} (target <= 0.01)")

    if args.skip_train:
        return 0
    print(f"== 3. training on {n_train} images of 640x480 (2 threads)")
    try:
        from workbench.datasets import synth
        from workbench.datasets.base import ListDataset

        spec_train = synth.load("doors", n=n_train, seed=0, visibility="full")
        t0 = time.perf_counter()
        # render once into memory (synthetic sets do not cache) so that the figure is
        # training only; benchmarks/bench_acf_train.py is the full-size training figure
        train = ListDataset(list(spec_train.annotations()),
                            [spec_train.image(i) for i in range(len(spec_train))],
                            name="synth:doors")
        print(f"  rendering {n_train} images: {time.perf_counter() - t0:.1f} s")
    except Exception:
        train = toy_dataset(n_train, size=(480, 640), rng=0)
    opts = AcfOptions(n_weak=(32, 128, 512))
    t0 = time.perf_counter()
    trained = train_detector(train, classes=["door"], options=opts, progress=False, n_jobs=2)
    t_train = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  train: {t_train:.1f} s (target < 600 s), peak RSS {peak:.0f} MB, "
          f"{len(trained.models)} aspect models, n_weak {opts.n_weak}")
    print(json.dumps({"detect_ms": t_acf * 1e3, "hog_ms": None if t_hog is None else t_hog * 1e3,
                      "pyramid_speedup": t_exact / t_pyr, "train_s": t_train,
                      "peak_rss_mb": peak}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
