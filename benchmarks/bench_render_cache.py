"""The render cache: cold (render + write) against warm (read) time per synthetic image.

Reads ``--n`` (default 24) 640x480 ``doors`` samples the way training does
(``ds.annotation(i)`` for all, then ``ds.image(i)`` for all), then the way
evaluation does (``ds[i]``: image, dense annotation and extras), three times each:

* ``off``   -- no cache folder (today's behaviour);
* ``cold``  -- an empty cache folder: render and write the entries;
* ``warm``  -- a new data set on the filled folder (another task or process): read.

It prints wall and CPU seconds per image for each, the warm/off speed-up measured
in the same run, the entry sizes on disk per image, and the load average before and
after, and (the reason the images are PNG) the encode / decode time and size of
PNG at zlib levels 0, 1 and 3 against a raw ``.npy`` on the same images. The cache
folder is a temporary one, deleted afterwards.

Run: ``nice -n 10 python benchmarks/bench_render_cache.py [--n 24] [--width 640 --height 480]``
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402


def _timed(fn) -> tuple[float, float]:
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=24)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    args = ap.parse_args()
    import cv2

    cv2.setNumThreads(1)
    from workbench.datasets import render_cache
    from workbench.datasets.synth import load

    render_cache.set_directory(None)
    os.environ.pop(render_cache.ENV, None)
    # compile the kernels and warm the process up at full size outside the timing
    warm_up = load("doors", n=2, seed=args.seed + 10**6, width=args.width, height=args.height)
    warm_up.annotation(0), warm_up.image(0), warm_up[1]
    render_cache.source_fingerprint()
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")

    def make():
        return load("doors", n=args.n, seed=args.seed, width=args.width, height=args.height,
                    visibility="full")

    def training(ds):
        def run():
            for i in range(len(ds)):
                ds.annotation(i)
            for i in range(len(ds)):
                ds.image(i)
        return run

    def evaluation(ds):
        def run():
            for i in range(len(ds)):
                ds[i]
        return run

    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for pattern, reader in (("annotation + image", training), ("ds[i]", evaluation)):
            folder = Path(tmp) / pattern.replace(" ", "").replace("+", "_").strip("[]")
            render_cache.set_directory(None)
            rows[pattern, "off"] = _timed(reader(make()))
            render_cache.set_directory(folder)
            rows[pattern, "cold"] = _timed(reader(make()))
            rows[pattern, "warm"] = _timed(reader(make()))
            render_cache.set_directory(None)
        sizes = {}
        for suffix in (".png", ".ann.npz", ".dense.npz"):
            files = list(Path(tmp).rglob(f"*{suffix}"))
            sizes[suffix] = (len(files), sum(p.stat().st_size for p in files))
    n = args.n
    print(f"doors (visibility=full), {n} images {args.width}x{args.height}, "
          "seconds per image, wall (CPU):")
    for pattern in ("annotation + image", "ds[i]"):
        off, cold, warm = (rows[pattern, m] for m in ("off", "cold", "warm"))
        print(f"  {pattern:<19} off {off[0] / n:.4f} ({off[1] / n:.4f})  "
              f"cold {cold[0] / n:.4f} ({cold[1] / n:.4f})  "
              f"warm {warm[0] / n:.4f} ({warm[1] / n:.4f})  "
              f"warm/off speed-up {off[0] / warm[0]:.1f}x wall, {off[1] / warm[1]:.1f}x CPU; "
              f"cold/off {cold[0] / off[0]:.2f}x wall")
    print("entry sizes on disk per image:", ", ".join(
        f"{suffix} {total / max(count, 1) / 1e3:.0f} kB ({count} files)"
        for suffix, (count, total) in sizes.items()))
    _formats(make(), min(n, 8))
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


def _formats(ds, n: int) -> None:
    """Per-image CPU ms to encode / decode, and kB, of PNG levels and ``.npy``."""
    import io

    import cv2
    import numpy as np

    images = [ds.image(i) for i in range(n)]

    def png(level):
        def enc(im):
            return cv2.imencode(".png", cv2.cvtColor(im, cv2.COLOR_RGB2BGR),
                                [cv2.IMWRITE_PNG_COMPRESSION, level])[1].tobytes()

        def dec(b):
            return cv2.cvtColor(cv2.imdecode(np.frombuffer(b, np.uint8),
                                             cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)
        return enc, dec

    def npy_enc(im):
        buf = io.BytesIO()
        np.save(buf, im, allow_pickle=False)
        return buf.getvalue()

    def npy_dec(b):
        return np.load(io.BytesIO(b), allow_pickle=False)

    parts = []
    for name, (enc, dec) in (("png0", png(0)), ("png1", png(1)), ("png3", png(3)),
                             ("npy", (npy_enc, npy_dec))):
        c = time.process_time()
        blobs = [enc(im) for im in images]
        c_enc = (time.process_time() - c) / n
        c = time.process_time()
        back = [dec(b) for b in blobs]
        c_dec = (time.process_time() - c) / n
        assert all(np.array_equal(a, b) for a, b in zip(images, back)), name
        parts.append(f"{name} {1e3 * c_enc:.1f} / {1e3 * c_dec:.1f} ms, "
                     f"{sum(map(len, blobs)) / n / 1e3:.0f} kB")
    print(f"image formats ({n} images, CPU encode / decode per image, size):",
          "; ".join(parts))


if __name__ == "__main__":
    main()
