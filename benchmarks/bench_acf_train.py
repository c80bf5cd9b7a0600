"""ACF training time and peak memory at the thesis's size (900 images of 640x480).

Trains one detector with the reproduction's options (``AcfOptions()`` defaults:
n_weak 32, 128, 512, 2048, n_neg 4000; ``train_detector`` defaults: 2 threads,
box regression) on a synthetic door set, after rendering the images once (timed
separately, so that the figure is training only), and prints the stage times,
the total, the peak resident memory and the load average (the machine is shared:
absolute times are inflated by other jobs). ``--profile`` adds the functions
that take the time (cProfile, main thread only: the pool threads that compute
positives and mine negatives show up as waits).

``--acf JSON`` overrides fields of ``AcfOptions`` (the reproduction's door rows:
``'{"thin_stretch": 3}'``). ``--prepared-mb MB`` sets the memory for the images with
their mode applied (``workbench.acf.train.prepared_budget_mb``; 0: made again on every
pass), to measure what that cache saves against the default in the same way.

Target (issue #4): under 600 s on 2 cores.

Usage::

    python benchmarks/bench_acf_train.py [--spec "synth:doors?n=900&seed=0&visibility=full"]
        [--classes door] [--prior raw] [--n-weak 32,128,512,2048] [--jobs 2] [--profile]
        [--acf JSON] [--prepared-mb MB]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import resource
import sys
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="synth:doors?n=900&seed=0&visibility=full")
    ap.add_argument("--classes", default="door")
    ap.add_argument("--prior", default="raw", choices=("raw", "overlay", "prior"))
    ap.add_argument("--n-weak", default=None, help="e.g. 32,128,512 (default: AcfOptions)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--profile", action="store_true", help="print the top functions")
    ap.add_argument("--acf", default="{}", help="AcfOptions overrides as JSON")
    ap.add_argument("--prepared-mb", type=float, default=None,
                    help="memory for the prepared images (default: prepared_budget_mb())")
    args = ap.parse_args()
    try:
        overrides = json.loads(args.acf)
    except json.JSONDecodeError as e:
        ap.error(f"--acf is not JSON: {e}")
    import cv2

    import workbench.acf.train as train_module
    from workbench.acf import train_detector
    from workbench.datasets import load
    from workbench.datasets.base import ListDataset
    from workbench.experiments.detection import acf_options

    cv2.setNumThreads(1)
    spec_data = load(args.spec)
    t0 = time.perf_counter()
    # render / decode once into memory, so that the figure is training only
    images = [spec_data.image(i) for i in range(len(spec_data))]
    data = ListDataset(list(spec_data.annotations()), images, name=args.spec,
                       extras_=None)
    t_render = time.perf_counter() - t0
    print(f"{args.spec}: {len(data)} images, rendered in {t_render:.1f} s")
    if args.n_weak:
        overrides["n_weak"] = [int(v) for v in args.n_weak.split(",")]
    opts = acf_options(overrides)
    if args.prepared_mb is not None:
        train_module.prepared_budget_mb = lambda: args.prepared_mb
    budget = train_module.prepared_budget_mb()
    prof = cProfile.Profile() if args.profile else None
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    c0 = time.process_time()
    if prof:
        prof.enable()
    det = train_detector(data, classes=args.classes.split(","), options=opts, prior=args.prior,
                         progress=False, n_jobs=args.jobs, rng=args.seed)
    if prof:
        prof.disable()
    t_train = time.perf_counter() - t0
    cpu = time.process_time() - c0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    load1 = os.getloadavg()[0]
    for st in det.metadata.get("stages", []):
        print(f"  stage {st['stage']} n_weak {st['n_weak']}: {st['seconds']:.1f} s, "
              f"new negatives {st['n_new_neg']}")
    print(f"train: {t_train:.1f} s wall, {cpu:.1f} s CPU (target < 600 s wall), "
          f"peak RSS {peak:.0f} MB, {len(det.models)} aspect models, n_weak {opts.n_weak}, "
          f"prepared-image memory {budget:.0f} MB, load average {load0:.1f} -> {load1:.1f}")
    print(json.dumps({"spec": args.spec, "n_images": len(data), "render_s": round(t_render, 1),
                      "train_s": round(t_train, 1), "cpu_s": round(cpu, 1),
                      "peak_rss_mb": round(peak), "prepared_mb": round(budget),
                      "acf": overrides, "load": [round(load0, 1), round(load1, 1)],
                      "stages": det.metadata.get("stages", [])}))
    if prof:
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
    return 0


if __name__ == "__main__":
    sys.exit(main())
