"""Text plates and signs: detection-time options on one detector, side by side in one run.

Trains a text + sign detector on rendered plates and signs (the reproduction's
``plates-signs`` preset, 500 / 150 scenes of 640 x 480 by default: its text-sign rows),
or loads one, and evaluates it on held-out scenes as trained, with the soft-cascade
trace lowered by each ``--casc-margin`` (``AcfOptions.casc_margin``) and, for a
``prior`` detector, with the wall views (``AcfOptions.wall_views``) alone and with each
margin. Prints AP (VOC), LAMR and maximum recall per class, their mean, and the
detection time. With the reproduction's disk caches (``WORKBENCH_RENDER_CACHE``,
``WORKBENCH_LAYOUT_CACHE``) the scenes and layouts of a full run are reused.

The margins of the fifth session were picked on this test set (docs/acf.md, "Recall
of signs and text plates"), so the rows with a margin are optimistic; the wall views
have no parameter tuned on it.

Usage: ``python benchmarks/bench_text_sign.py [--prior prior] [--train 500] [--test 150]
[--casc-margin 4,8] [--load MODEL.npz] [--save MODEL]``
"""

from __future__ import annotations

import argparse
import time
import warnings

from workbench.acf import load_detector, train_detector
from workbench.datasets import load
from workbench.experiments.detection import evaluate_detector_on

CLASSES = ["text", "sign"]


def _spec(n: int, seed: int, args: argparse.Namespace) -> str:
    return f"synth:plates-signs?n={n}&seed={seed}&width={args.width}&height={args.height}"


def _variants(prior: str, margins: list[float]) -> list[tuple[str, dict]]:
    """The detection-time settings to compare: as trained, each margin, the wall views."""
    out = [("as trained", {})] + [(f"casc_margin {m:g}", {"casc_margin": m}) for m in margins]
    if prior == "prior":
        out += [("wall views", {"wall_views": True})]
        out += [(f"wall views + casc_margin {m:g}", {"wall_views": True, "casc_margin": m})
                for m in margins]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prior", default="prior", choices=("raw", "overlay", "prior"))
    ap.add_argument("--train", type=int, default=500, help="training scenes (default 500)")
    ap.add_argument("--test", type=int, default=150, help="test scenes (default 150)")
    ap.add_argument("--seed", type=int, default=0, help="training seed; the test seed is +1000")
    ap.add_argument("--casc-margin", default="4,8", help="comma-separated margins (default 4,8)")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--load", default=None, metavar="MODEL.npz",
                    help="evaluate this detector instead of training one")
    ap.add_argument("--save", default=None, metavar="MODEL", help="write the trained detector")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    margins = [float(m) for m in args.casc_margin.split(",") if m.strip()]
    if args.load:
        det = load_detector(args.load)
    else:
        t0 = time.perf_counter()
        det = train_detector(load(_spec(args.train, args.seed, args)), classes=CLASSES,
                             prior=args.prior, progress=False, rng=args.seed)
        print(f"trained {_spec(args.train, args.seed, args)} prior={args.prior} in "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
        if args.save:
            det.save(args.save)
    test = load(_spec(args.test, args.seed + 1000, args))
    for name, changes in _variants(det.prior, margins):
        out = evaluate_detector_on(det.with_options(**changes), test, CLASSES)
        pc = out["per_class"]
        cells = "  ".join(f"{c} AP {pc[c]['ap_voc']:.3f} LAMR {pc[c]['lamr']:.3f} "
                          f"max recall {max(pc[c]['recall'], default=0):.3f}" for c in CLASSES)
        mean = sum(pc[c]["ap_voc"] for c in CLASSES) / len(CLASSES)
        print(f"{name:30s} {cells}  mean AP {mean:.3f}  "
              f"detect {out['detect_seconds_per_image']:.2f} s/image", flush=True)


if __name__ == "__main__":
    main()
