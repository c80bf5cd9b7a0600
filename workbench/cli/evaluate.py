"""``workbench evaluate-boxes``: AP (VOC, COCO, MATLAB) and LAMR per class."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate-boxes", help="score detections against ground truth (AP, LAMR per class)",
        description="Match detections to ground truth (IoU >= --iou, greedy by score, ignore "
                    "regions as in Dollar's bbGt) and print average precision with three "
                    "interpolations (VOC all-point, COCO 101-point, MATLAB "
                    "evaluateDetectionPrecision) and the log-average miss rate (bbGt and "
                    "MATLAB evaluateDetectionMissRate) per class.")
    p.add_argument("--pred", required=True, metavar="PRED.json",
                   help="detections: a COCO results list (ids of GT.json) or a COCO file "
                        "with scores")
    p.add_argument("--gt", required=True, metavar="GT.json",
                   help="ground truth: COCO JSON, or any data set spec")
    p.add_argument("--iou", type=float, default=0.5, help="IoU threshold (default 0.5)")
    p.add_argument("--classes", default=None,
                   help="comma-separated classes to evaluate (default: all)")
    p.add_argument("--plots", default=None, metavar="DIR",
                   help="also write PR_CLASS.png and MR_CLASS.png plots here")
    p.add_argument("--against", default=None, metavar="PRED2.json",
                   help="detections of a second detector on the same images: each class's "
                        "AP difference with its paired bootstrap interval (docs/metrics.md)")
    p.add_argument("--json", action="store_true", help="print JSON (default: a table)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from workbench.datasets.coco import load_coco, load_detections
    from workbench.datasets.spec import load, parse_spec
    from workbench.metrics.boxes import evaluate_detections

    gt_path = Path(args.gt)
    if gt_path.suffix.lower() == ".json" and parse_spec(args.gt).scheme == "coco":
        gt_ds = load_coco(gt_path)
    else:
        gt_ds = load(args.gt)
    gt_boxes = [a.boxes for a in gt_ds.annotations()]
    preds = load_detections(args.pred, ground_truth=gt_ds)
    classes = None if args.classes is None else [c.strip() for c in args.classes.split(",")
                                                 if c.strip()]
    if classes is not None:
        import difflib

        from workbench.errors import WorkbenchError

        known = sorted({b.label for bs in gt_boxes for b in bs}
                       | {b.label for bs in preds for b in bs})
        for c in classes:
            if c not in known:
                hint = difflib.get_close_matches(c, known, n=1)
                did = f"; did you mean {hint[0]!r}?" if hint else ""
                raise WorkbenchError(f"--classes: {c!r} is in neither the ground truth nor "
                                     f"the detections (they have {known}){did}")
    evals = evaluate_detections(preds, gt_boxes, iou=args.iou, classes=classes)
    if args.plots:
        from workbench.viz import plot_miss_rate, plot_precision_recall

        out = Path(args.plots)
        for c, e in evals.items():
            safe = "".join(ch if ch.isalnum() else "_" for ch in c)
            plot_precision_recall(e, path=out / f"PR_{safe}.png")
            plot_miss_rate(e, path=out / f"MR_{safe}.png")
    result = {"iou": args.iou, "n_images": len(gt_boxes),
              "classes": {c: e.summary() for c, e in evals.items()}}
    if args.against:
        from workbench.cli._compare import compare

        other = evaluate_detections(load_detections(args.against, ground_truth=gt_ds),
                                    gt_boxes, iou=args.iou, classes=classes)
        result["against"] = compare(evals, other, args.pred, args.against)
    if args.json:
        print(json.dumps(result, indent=1))
        return 0

    def f(v):
        return "   n/a" if v is None else f"{v:6.3f}"

    print(f"{'class':<20} {'AP voc':>6} {'95 % interval':>13} {'AP coco':>7} {'AP mat':>6} "
          f"{'LAMR':>6} {'LAMR m':>6} {'GT':>5} {'det':>6}")
    for c, s in result["classes"].items():
        ci = s["ap_voc_95"]
        ci = "n/a" if ci is None else f"{ci[0]:.3f}-{ci[1]:.3f}"
        print(f"{c:<20} {f(s['ap_voc'])} {ci:>13} {f(s['ap_coco']):>7} {f(s['ap_matlab'])} "
              f"{f(s['lamr'])} {f(s['lamr_matlab'])} {s['n_gt']:>5} {s['n_det']:>6}")
    if "against" in result:
        from workbench.cli._compare import print_comparison

        print_comparison(result["against"])
    return 0
