"""``workbench synth``: render a synthetic data set to images + COCO JSON.

Example::

    workbench synth --preset doors --n 900 --seed 0 --out data/doors \\
        --option visibility=full
"""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from workbench.datasets.synth import PRESET_OPTIONS, PRESETS

    opts = "; ".join(f"{p}: " + ", ".join(f"{k}={v}" for k, v in o.items())
                     for p, o in PRESET_OPTIONS.items())
    p = sub.add_parser(
        "synth", help="render a synthetic data set (images + COCO JSON with layout)",
        description="Render a synthetic data set from random floor plans: images/ and "
                    "annotations.json (COCO boxes for door/text/sign with visibility, the "
                    "room layout in an extension field). Sample i depends only on "
                    f"(seed, i). Preset options: {opts}; all presets: realism=fast|full.")
    p.add_argument("--preset", required=True, choices=PRESETS, help="what to render")
    p.add_argument("--n", type=int, required=True, help="number of images")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--width", type=int, default=640, help="image width, pixels (default 640)")
    p.add_argument("--height", type=int, default=480, help="image height, pixels (default 480)")
    p.add_argument("--format", choices=("jpg", "png"), default="jpg",
                   help="image format (default jpg)")
    p.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="preset option, repeatable (e.g. visibility=full, crop=250)")
    p.add_argument("--extras", action="store_true",
                   help="also write depth / wall ids / instance ids / faces as extras/*.npz")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from workbench.datasets.coco import save_dataset
    from workbench.datasets.synth import load
    from workbench.errors import WorkbenchError

    options = {}
    for item in args.option:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise WorkbenchError(f"--option must be KEY=VALUE, got {item!r}")
        options[key.strip()] = value.strip()
    ds = load(args.preset, n=args.n, seed=args.seed, width=args.width, height=args.height,
              **options)
    path = save_dataset(ds, args.out, image_format=args.format, progress=not args.no_progress,
                        categories=list(ds.classes), with_extras=args.extras)
    print(f"wrote {len(ds)} images and {path}")
    return 0
