"""What ``workbench.runtime.tune_process`` saves on a detector training; that it changes nothing.

Trains the same detector (the reproduction's options and one of its synthetic door
sets) in fresh processes, alternately with the libraries' defaults and after
``tune_process()`` (freed memory kept in the process, no NumPy huge pages, one
OpenCV thread), and prints per run the wall time, user and system CPU time and peak
resident memory, then the tuned / default ratios of the medians and whether every
array of the trained models is the same.

Runs go one after the other, each alone on the machine, or ``--at-once N`` copies of
the same training together (the reproduction runs two trainings at once on two
cores, and the settings save less there: an idle core no longer hides OpenCV's
spinning threads). Rendered images are kept on disk between runs when
``WORKBENCH_RENDER_CACHE`` names a folder. The first run of a fresh checkout also
compiles the numba kernels, so the order alternates between repeats; use ``--repeat 2``
or more there.

Usage::

    python benchmarks/bench_runtime.py [--spec "synth:doors?n=150&seed=0&visibility=full"]
        [--prior prior] [--acf '{"thin_stretch": 3}'] [--repeat 1] [--at-once 1]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def child(args: argparse.Namespace) -> int:
    """One training in this process; prints a JSON line of its figures."""
    if args.child == "tuned":
        from workbench.runtime import tune_process

        tune_process()
    import numpy as np

    from workbench.acf import train_detector
    from workbench.datasets import load
    from workbench.experiments.detection import acf_options

    data = load(args.spec)
    t0 = time.perf_counter()
    det = train_detector(data, classes=args.classes.split(","), options=acf_options(
        json.loads(args.acf)), prior=args.prior, progress=False, rng=0)
    wall = time.perf_counter() - t0
    use = resource.getrusage(resource.RUSAGE_SELF)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.npz"
        det.save(path)
        arrays = np.load(path)
        digest = hashlib.sha256()
        for k in sorted(arrays.files):
            digest.update(k.encode())
            digest.update(np.ascontiguousarray(arrays[k]).tobytes())
    print(json.dumps({"wall": wall, "user": use.ru_utime, "sys": use.ru_stime,
                      "peak_mb": use.ru_maxrss / 1024, "models": digest.hexdigest()}))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="synth:doors?n=150&seed=0&width=640&height=480"
                                      "&visibility=full")
    ap.add_argument("--classes", default="door")
    ap.add_argument("--prior", default="prior", choices=("raw", "overlay", "prior"))
    ap.add_argument("--acf", default="{}", help="AcfOptions overrides as JSON")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each setting")
    ap.add_argument("--at-once", type=int, default=1,
                    help="copies of the training run together (default 1: alone)")
    ap.add_argument("--child", choices=("default", "tuned"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    try:
        json.loads(args.acf)
    except json.JSONDecodeError as e:
        ap.error(f"--acf is not JSON: {e}")
    if args.child:
        return child(args)
    if args.repeat < 1 or args.at_once < 1:
        ap.error("--repeat and --at-once must be at least 1")
    runs: dict[str, list[dict]] = {"default": [], "tuned": []}
    base = [sys.executable, __file__, "--spec", args.spec, "--classes", args.classes,
            "--prior", args.prior, "--acf", args.acf]
    # the tuned runs tune even when the caller's environment turns the settings off
    from workbench.runtime import ENV

    env = {k: v for k, v in os.environ.items() if k != ENV}
    print(f"{args.spec}, {args.prior} mode, {args.repeat} run(s) of each setting, "
          f"{args.at_once} at once")
    for rep in range(args.repeat):
        # alternate which setting goes first: the very first run of a checkout also
        # compiles the numba kernels into their cache
        for setting in (list(runs) if rep % 2 == 0 else list(runs)[::-1]):
            procs = [subprocess.Popen(base + ["--child", setting], text=True,
                                      stdout=subprocess.PIPE, env=env)
                     for _ in range(args.at_once)]
            for p in procs:
                out, _ = p.communicate()
                if p.returncode:
                    raise SystemExit(f"the {setting} training failed (exit {p.returncode})")
                r = json.loads(out.strip().splitlines()[-1])
                runs[setting].append(r)
                print(f"  {setting:7s} wall {r['wall']:7.1f} s  user {r['user']:7.1f} s  "
                      f"system {r['sys']:6.1f} s  peak {r['peak_mb']:6.0f} MB")
    med = {s: {k: statistics.median(r[k] for r in rs) for k in ("wall", "user", "sys",
                                                                  "peak_mb")}
           for s, rs in runs.items()}
    cpu = {s: m["user"] + m["sys"] for s, m in med.items()}
    print(f"tuned / default: wall {med['tuned']['wall'] / med['default']['wall']:.2f}x, "
          f"CPU {cpu['tuned'] / cpu['default']:.2f}x, "
          f"system CPU {med['tuned']['sys'] / max(med['default']['sys'], 1e-9):.2f}x, "
          f"peak memory {med['tuned']['peak_mb'] / med['default']['peak_mb']:.2f}x")
    digests = {r["models"] for rs in runs.values() for r in rs}
    print("trained models identical:", "yes" if len(digests) == 1 else
          f"NO ({len(digests)} different)")
    return 0 if len(digests) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
