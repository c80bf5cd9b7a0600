"""Generating the synthetic door set: wall time and peak memory.

Writes ``--n`` (default 900) 640x480 ``doors`` images with COCO annotations to a
temporary folder (deleted afterwards) with :func:`workbench.datasets.coco.save_dataset`
and prints the wall time, the process's CPU time (the figure that does not depend
on other jobs sharing the machine), images/s and the peak resident memory of the process
(``resource.getrusage``) before and after.

Run: ``nice -n 10 python benchmarks/bench_synth.py [--n 900] [--visibility any]``
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import resource  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402


def _peak_mb() -> float:
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024.0 if sys.platform != "darwin" else kb / 2**20


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=900)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--visibility", default="any")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    args = ap.parse_args()
    import cv2

    cv2.setNumThreads(1)
    from workbench.datasets.coco import save_dataset
    from workbench.datasets.synth import load

    load("doors", n=1, width=64, height=48)[0]  # compile the kernels outside the timing
    before = _peak_mb()
    ds = load("doors", n=args.n, seed=args.seed, width=args.width, height=args.height,
              visibility=args.visibility)
    with tempfile.TemporaryDirectory() as tmp:
        t, c = time.perf_counter(), time.process_time()
        path = save_dataset(ds, Path(tmp) / "doors", progress=False)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        size = sum(p.stat().st_size for p in (Path(tmp) / "doors").rglob("*") if p.is_file())
        n_boxes = sum(len(a.boxes) for a in ds.annotations())
    print(f"doors (visibility={args.visibility}): {args.n} images "
          f"{args.width}x{args.height}, {n_boxes} boxes, {size / 2**20:.1f} MiB written "
          f"({path.name})")
    print(f"wall time {wall:.1f} s = {args.n / wall:.2f} images/s (CPU {cpu:.1f} s = "
          f"{args.n / cpu:.2f} images/s of one core); "
          f"peak RSS {before:.0f} MiB before, {_peak_mb():.0f} MiB after")


if __name__ == "__main__":
    main()
