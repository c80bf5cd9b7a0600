"""``workbench datasets show SPEC``: what a data set holds, and a contact sheet."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "datasets", help="inspect data sets (counts per class/face/visibility, contact sheet)",
        description="Inspect a data set given as a spec string: synth:PRESET?n=N&seed=S, "
                    "hedau:PATH, yorkurban:PATH, yolo:PATH[?classes=door], "
                    "csv:FILE[?images=DIR], coco:FILE, lsun:FILE, folder:PATH or a bare path.")
    dsub = p.add_subparsers(dest="datasets_command", metavar="ACTION")
    dsub.required = True
    show = dsub.add_parser(
        "show", help="print counts and write a contact-sheet PNG with the ground truth drawn")
    show.add_argument("spec", metavar="SPEC", help="data set spec, e.g. yolo:data/doors")
    show.add_argument("--out", default="contact_sheet.png", metavar="PNG",
                      help="contact-sheet file (default %(default)s); '-' for none")
    show.add_argument("--max", type=int, default=16, metavar="N",
                      help="images on the contact sheet (default %(default)s)")
    show.add_argument("--columns", type=int, default=4, help="tiles per row (default 4)")
    show.add_argument("--json", action="store_true", help="print the counts as JSON")
    show.set_defaults(func=run_show)
    conv = dsub.add_parser(
        "convert", help="write a data set in another format (coco, yolo, csv, lsun)")
    conv.add_argument("spec", metavar="SPEC", help="data set spec to read")
    conv.add_argument("out", metavar="OUT",
                      help="output folder (coco: OUT/images + OUT/annotations.json; yolo: "
                           "OUT/images, OUT/labels, OUT/obj.names) or file (csv, lsun json)")
    conv.add_argument("--format", choices=("coco", "yolo", "csv", "lsun"), default="coco",
                      help="output format (default %(default)s)")
    conv.add_argument("--image-format", choices=("jpg", "png"), default="jpg",
                      help="image files for coco/yolo (default %(default)s)")
    conv.add_argument("--no-progress", action="store_true")
    conv.set_defaults(func=run_convert)
    p.set_defaults(func=lambda args: p.print_help() or 2)


def run_show(args: argparse.Namespace) -> int:
    from workbench.datasets.spec import load
    from workbench.datasets.summary import summarize
    from workbench.errors import WorkbenchError

    if args.max < 1:
        raise WorkbenchError(f"--max must be >= 1, got {args.max}")
    ds = load(args.spec)
    summary = summarize(ds)
    sheet_path = None
    if args.out != "-" and len(ds):
        from workbench.imageio import write_image
        from workbench.viz import contact_sheet

        sheet_path = write_image(args.out, contact_sheet(ds, max_images=args.max,
                                                         columns=args.columns))
    if args.json:
        d = summary.to_dict()
        d["contact_sheet"] = None if sheet_path is None else str(sheet_path)
        print(json.dumps(d, indent=1))
    else:
        print("\n".join(summary.lines()))
        if sheet_path is not None:
            print(f"contact sheet  {sheet_path}")
    return 0


def run_convert(args: argparse.Namespace) -> int:
    from workbench.datasets.spec import load

    ds = load(args.spec)
    progress = not args.no_progress
    if args.format == "coco":
        from workbench.datasets.coco import save_dataset

        path = save_dataset(ds, args.out, image_format=args.image_format, progress=progress)
    elif args.format == "yolo":
        from workbench.datasets.yolo import write_yolo

        path = write_yolo(ds, args.out, image_format=args.image_format, progress=progress)
    elif args.format == "csv":
        from workbench.datasets.csv_boxes import write_csv_boxes

        path = write_csv_boxes(ds.annotations(), args.out)
    else:
        from workbench.datasets.lsun import write_lsun_json

        path = write_lsun_json(ds.annotations(), args.out)
    print(f"wrote {len(ds)} images as {args.format}: {path}")
    return 0
