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
