"""``workbench layout``, ``train-layout``, ``evaluate-layout``, ``evaluate-vp``.

Examples::

    workbench layout room.jpg --out out/
    workbench train-layout --data hedau:/work/shared/data/hedau --data "synth:rooms?n=200" \\
        --out workbench/layout/models/default.npz
    workbench evaluate-layout --data hedau:/work/shared/data/hedau --folds 5 --json
    workbench evaluate-vp --data yorkurban:/work/shared/data/yorkurban --json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
from pathlib import Path

import numpy as np

__all__ = ["register", "run_layout", "run_train", "run_evaluate_layout", "run_evaluate_vp"]


def _load(spec: str):
    from workbench.datasets import load

    return load(spec)


def register(subparsers) -> None:
    p = subparsers.add_parser("layout", help="recover the room box of images (JSON + overlays)")
    p.add_argument("images", nargs="+", metavar="IMAGE")
    p.add_argument("--model", default=None, help="layout model .npz (default: shipped model)")
    p.add_argument("--focal", type=float, default=None, help="focal length in pixels if known")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=run_layout)

    p = subparsers.add_parser("train-layout", help="train a layout model")
    p.add_argument("--data", action="append", required=True, metavar="SPEC",
                   help="data spec, e.g. hedau:DIR or synth:rooms?n=200 (repeatable)")
    p.add_argument("--out", required=True, help="model file (.npz; a .json is written beside)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--folds", type=int, default=0,
                   help="K > 1: first cross-validate on the same data (figures are printed "
                        "and stored in the model metadata)")
    p.add_argument("--cv-json", default=None, help="with --folds: write the CV result here")
    p.set_defaults(func=run_train)

    p = subparsers.add_parser("evaluate-layout", help="Hedau / LSUN pixel error, corner error")
    p.add_argument("--data", required=True, metavar="SPEC", help="e.g. hedau:DIR")
    p.add_argument("--model", default=None, help="model to evaluate (default: shipped model)")
    p.add_argument("--folds", type=int, default=0,
                   help="K > 1: cross-validate (train K models on the data itself)")
    p.add_argument("--limit", type=int, default=0, help="use only the first N images")
    p.add_argument("--json", action="store_true", help="print JSON (with per-image values)")
    p.set_defaults(func=run_evaluate_layout)

    p = subparsers.add_parser("evaluate-vp", help="vanishing-point angular and horizon errors")
    p.add_argument("--data", required=True, metavar="SPEC", help="e.g. yorkurban:DIR")
    p.add_argument("--known-focal", action="store_true", help="give the true focal length")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_evaluate_vp)


def _layout_json(r, name: str) -> dict:
    return {
        "image": name, "found": r.found, "reason": r.reason,
        "faces": {k: v.round(2).tolist() for k, v in r.faces.items()},
        "corners": r.corners.round(2).tolist(),
        "vp": r.vp.tolist(), "vp_image": r.vp_image.tolist(), "focal": r.focal,
        "free_floor": r.free_floor.round(2).tolist(),
        "candidates": [{"params": c.params.round(3).tolist(), "corners": c.corners.round(2)
                        .tolist(), "score": c.score} for c in r.candidates],
        "image_scale": r.image_scale, "timings": r.timings,
    }


def run_layout(args: argparse.Namespace) -> int:
    from workbench.fileio import atomic_write_json
    from workbench.imageio import read_image, write_image
    from workbench.layout import load_model, recover
    from workbench.layout.plots import overlay_layout

    model = load_model(args.model)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for path in args.images:
        image = read_image(path)
        r = recover(image, model=model, focal=args.focal)
        stem = Path(path).stem
        atomic_write_json(out / f"{stem}.layout.json", _layout_json(r, str(path)))
        shown = image if r.image_scale == 1.0 else None
        if shown is None:
            import cv2

            h, w = r.label_map.shape
            shown = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
        write_image(out / f"{stem}.overlay.png", overlay_layout(shown, r))
        status = "found" if r.found else f"not found ({r.reason})"
        print(f"{path}: {status}; {r.timings.get('total', 0.0):.2f} s -> {out / stem}.*")
    return 0


def _samples(specs):
    from workbench.layout.evaluate import layout_samples

    for spec in specs:
        yield from layout_samples(_load(spec))


def run_train(args: argparse.Namespace) -> int:
    from workbench.layout.model_io import save_model
    from workbench.layout.train import TrainOptions, train_layout_model

    train = TrainOptions(rng=args.seed)
    counts = {}

    def counted():
        for spec in args.data:
            n = 0
            for s in _samples([spec]):
                n += 1
                yield s
            counts[spec] = n

    def log(msg):
        print(msg, file=sys.stderr)

    command = ("workbench train-layout " + " ".join(f"--data {shlex.quote(d)}" for d in args.data)
               + (f" --folds {args.folds}" if args.folds else "")
               + f" --seed {args.seed} --out " + shlex.quote(str(args.out)))
    meta = {"data": args.data, "command": command}
    if args.folds and args.folds > 1:
        from workbench.fileio import atomic_write_json
        from workbench.layout.evaluate import cross_validate_layout

        def save_early(m):
            m.meta.update(meta)
            m.meta["data_counts"] = dict(counts)
            m.meta["cross_validation"] = "pending"
            save_model(m, args.out)
            log(f"wrote {args.out} (cross-validation still running)")

        res, model = cross_validate_layout(list(counted()), folds=args.folds, train=train,
                                           log=log, final_model=True, on_final=save_early)
        model.meta.update(meta)
        model.meta["cross_validation"] = {
            "folds": res.folds, "n_images": res.n_images,
            "hedau_pixel_error": res.hedau_pixel_error,
            "lsun_pixel_error": res.lsun_pixel_error, "corner_error": res.corner_error,
            "n_not_found": res.n_not_found}
        print(f"cross-validated ({res.folds} folds, {res.n_images} images): Hedau pixel error "
              f"{res.hedau_pixel_error:.4f}, LSUN pixel error {res.lsun_pixel_error:.4f}, "
              f"corner error {res.corner_error:.4f}")
        if args.cv_json:
            atomic_write_json(args.cv_json, dataclasses.asdict(res))
    else:
        model = train_layout_model(counted(), train=train, log=log, meta=meta)
    model.meta["data_counts"] = counts
    path = save_model(model, args.out)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) from {counts}")
    return 0


def run_evaluate_layout(args: argparse.Namespace) -> int:
    from workbench.layout import load_model
    from workbench.layout.evaluate import cross_validate_layout, evaluate_layout

    def log(msg):
        print(msg, file=sys.stderr)

    samples = list(_samples([args.data]))
    if args.limit:
        samples = samples[: args.limit]
    if args.folds and args.folds > 1:
        res = cross_validate_layout(samples, folds=args.folds, log=log)
    else:
        res = evaluate_layout(samples, load_model(args.model))
    if args.json:
        print(json.dumps(dataclasses.asdict(res), indent=1))
    else:
        print(f"{res.n_images} images ({res.folds or 'no'} folds): Hedau pixel error "
              f"{res.hedau_pixel_error:.4f}, LSUN pixel error {res.lsun_pixel_error:.4f}, "
              f"corner error {res.corner_error:.4f}, not found {res.n_not_found}")
    return 0


def run_evaluate_vp(args: argparse.Namespace) -> int:
    from workbench.layout.evaluate import evaluate_vp

    res = evaluate_vp(_load(args.data), known_focal=args.known_focal)
    if args.json:
        d = dataclasses.asdict(res)
        print(json.dumps(d, indent=1, default=lambda o: np.asarray(o).tolist()))
    else:
        print(f"{res.n_images} images: median angular error {res.median_angular_error_deg:.2f} "
              f"deg, within 2/5/10 deg {res.within_2deg:.3f}/{res.within_5deg:.3f}/"
              f"{res.within_10deg:.3f}, horizon AUC {res.horizon_auc:.3f}")
    return 0
