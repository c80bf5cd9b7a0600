"""ACF detector commands: ``train-detector``, ``detect``, ``evaluate-detector``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from workbench.errors import WorkbenchError

#: ``--model`` of detect, evaluate-detector and calibrate-cascade.
MODEL_HELP = ("detector .npz, or a shipped model by name: default (doors, text, signs with the "
              "layout prior, ~0.2 s per image) or fast (raw images, 0.3x HOG); default: default")


def register(sub: argparse._SubParsersAction) -> None:
    t = sub.add_parser(
        "train-detector", help="train an ACF detector (doors, text plates, signs, ...)",
        description="Train a multi-class, multi-aspect ACF detector (Dollar et al. 2014) on one "
                    "or more data sets; writes MODEL.npz + MODEL.json.")
    t.add_argument("--data", action="append", required=True, metavar="SPEC",
                   help="training data spec (repeatable), e.g. synth:doors?n=900 or "
                        "yolo:PATH?classes=door")
    t.add_argument("--negatives", action="append", default=[], metavar="SPEC",
                   help="images without the classes, for negatives only (repeatable)")
    t.add_argument("--classes", required=True, help="comma-separated classes, e.g. door,text,sign")
    t.add_argument("--prior", choices=("raw", "overlay", "prior"), default="raw",
                   help="layout use: raw (baseline), overlay (thesis), prior (ours)")
    t.add_argument("--layouts", choices=("recover", "annotation"), default="recover",
                   help="where overlay / prior take each image's layout from: recover "
                        "(default; what detect does with a photo) or annotation (the data "
                        "set's labelled layouts, e.g. a rendered scene's exact label map; "
                        "evaluate-detector then uses the annotations' layouts too)")
    t.add_argument("--layout-model", default=None, metavar="MODEL",
                   help="layout model (.npz of `workbench train-layout`) that recovers the "
                        "layouts in overlay / prior modes, e.g. one trained on rooms like "
                        "yours (default: the shipped model); the detector file keeps it, "
                        "so detect and evaluate-detector use it too")
    t.add_argument("--stages", type=int, default=None, metavar="N",
                   help="training stages (n_weak 32, 128, 512, 2048 -> the first N)")
    t.add_argument("--n-weak", default=None, metavar="LIST",
                   help="weak learners per stage, e.g. 32,128,512 (overrides --stages)")
    t.add_argument("--object-training-size", type=int, default=None, metavar="PX",
                   help="model window side (area-equivalent, pixels); default from the boxes")
    t.add_argument("--n-shapes", type=int, default=None, metavar="K",
                   help="aspect models per class (default: 1-3 from the box aspects)")
    t.add_argument("--n-neg", type=int, default=5000, help="negatives per stage and model")
    t.add_argument("--n-jitter", type=int, default=None, metavar="N",
                   help="jittered copies of each positive box (default 4; 12 helps small "
                        "labelled sets such as real doors, docs/acf.md)")
    t.add_argument("--n-ensemble", type=int, default=None, metavar="N",
                   help="boosted classifiers per aspect model, each with its own seed, voting "
                        "at detection (default 1; 3 helps small labelled sets such as real "
                        "doors, docs/acf.md; N times the training and scan time)")
    t.add_argument("--photometric", type=float, default=0.0, metavar="A",
                   help="photometric jitter of the jittered positives, 0..1 (default 0: off)")
    t.add_argument("--photometric-classes", default=None, metavar="C,C",
                   help="with --photometric: only these classes' positives, e.g. sign "
                        "(default: every class)")
    t.add_argument("--jitter-rotate", type=float, default=0.0, metavar="DEG",
                   help="turn each jittered positive by up to DEG degrees in the image plane, "
                        "for cameras that roll (hand-held, e.g. 90; default 0: off)")
    t.add_argument("--casc-recall", default=None, metavar="R|none",
                   help="fit a soft-cascade rejection trace keeping this fraction of the "
                        "training boxes (multiple-instance pruning, docs/acf.md; default "
                        "0.98); none = Dollar's constant threshold only")
    t.add_argument("--filters", default=None, metavar="W,N",
                   help="locally decorrelated channels (LDCF, Nam et al. 2014): N filters of "
                        "W x W cells per channel, e.g. 5,4 (default: none, plain ACF)")
    t.add_argument("--vp-lines", action=argparse.BooleanOptionalAction, default=None,
                   help="with --prior prior: three more channels, the line segments of each "
                        "vanishing direction (default on; docs/acf.md: real doors 0.203 -> "
                        "0.258); --no-vp-lines leaves them out")
    t.add_argument("--thin-stretch", type=float, default=None, metavar="S",
                   help="also train thin-object models (boxes with w/h below 0.2, e.g. doors "
                        "seen edge-on) on the images stretched S times horizontally, e.g. 3 "
                        "(default: none; docs/acf.md, 'Eleventh session')")
    t.add_argument("--thin-images", choices=("thin", "all"), default=None,
                   help="with --thin-stretch: train the thin-object models on the images "
                        "holding a thin box only (thin, the default: about 3x faster on "
                        "rendered doors) or on every training image (all)")
    t.add_argument("--tree-depth", type=int, default=None, metavar="D",
                   help="depth of the boosted trees, 1..6 (default 2, the toolbox's INRIA "
                        "setting; its Caltech detectors use 4-5)")
    t.add_argument("--no-box-regression", action="store_true",
                   help="do not fit box regressors (workbench.acf.regression)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--jobs", type=int, default=2, help="threads preparing images (default 2)")
    t.add_argument("--out", required=True, metavar="MODEL", help="output path (MODEL.npz/.json)")
    t.add_argument("--no-progress", action="store_true")
    t.set_defaults(func=run_train)

    c = _post_training_parser(
        sub, "calibrate-cascade", run_calibrate,
        help="fit the soft-cascade rejection trace of a trained detector",
        description="Fit per-tree soft-cascade thresholds of a trained detector on labelled "
                    "images (multiple-instance pruning, docs/acf.md): the trees stay, the "
                    "cascade stops rejecting the objects of those images early.")
    c.add_argument("--recall", type=float, default=0.98, metavar="R",
                   help="fraction of the boxes the cascade must keep (default 0.98)")

    r = _post_training_parser(
        sub, "fit-regression", run_fit_regression,
        help="fit the box regressors of a trained detector again",
        description="Choose and fit each aspect model's box regressor anew on labelled images "
                    "(workbench.acf.regression, docs/acf.md): the trees and cascade stay. "
                    "Pass the training data, with its groups= rule where it has walks.")
    r.add_argument("--criterion", choices=("top_hits", "mean_iou"), default="top_hits",
                   help="held-out criterion that keeps a regressor (default top_hits: the "
                        "best-scoring windows' hits at IoU 0.5)")
    r.add_argument("--seed", type=int, default=0)

    d = sub.add_parser(
        "detect", help="detect doors/text/signs in images (JSON + annotated PNGs)",
        description="Run an ACF detector on images; writes DIR/NAME.json and DIR/NAME.png "
                    "with 'Confidence = 0.9' labels.")
    d.add_argument("images", nargs="+", metavar="IMAGE")
    d.add_argument("--model", default=None, help=MODEL_HELP)
    _detection_flags(d)
    d.add_argument("--out", required=True, metavar="DIR")
    d.add_argument("--min-confidence", type=float, default=0.5, metavar="P",
                   help="boxes drawn and written at or above this confidence (default 0.5)")
    d.set_defaults(func=run_detect)

    e = sub.add_parser(
        "evaluate-detector", help="AP (VOC, COCO, MATLAB) and LAMR of a detector on a data set")
    e.add_argument("--model", default=None, help=MODEL_HELP)
    _detection_flags(e)
    e.add_argument("--data", action="append", required=True, metavar="SPEC")
    e.add_argument("--iou", type=float, default=0.5)
    e.add_argument("--against", default=None, metavar="MODEL",
                   help="also evaluate this detector (same detection options) on the same "
                        "images and give each class's AP difference with its paired "
                        "bootstrap interval: whether the test set resolves it "
                        "(docs/metrics.md)")
    e.add_argument("--json", action="store_true", help="print JSON")
    e.set_defaults(func=run_evaluate)


def _load_data(specs: list[str]):
    from workbench.datasets import concat, load

    return concat([load(s) for s in specs])


def _int_list(value: str, what: str) -> tuple[int, ...]:
    """``"32,128,512"`` as a tuple of ints; ``what`` starts the error message."""
    from workbench.errors import WorkbenchError

    try:
        return tuple(int(v) for v in value.split(","))
    except ValueError as e:
        raise WorkbenchError(f"{what}, got {value!r}") from e


def run_train(args: argparse.Namespace) -> int:
    from workbench.acf import AcfOptions, train_detector
    from workbench.errors import WorkbenchError
    from workbench.runtime import tune_process

    tune_process()  # the training's own threads fill the cores: results are unchanged
    classes = [c.strip() for c in args.classes.split(",") if c.strip()]
    base = AcfOptions()
    n_weak = base.n_weak
    if args.n_weak:
        n_weak = _int_list(args.n_weak, "--n-weak must be integers like 32,128,512")
    elif args.stages is not None:
        if not 1 <= args.stages <= len(base.n_weak):
            raise WorkbenchError(f"--stages must be in 1..{len(base.n_weak)}, got {args.stages}")
        n_weak = base.n_weak[: args.stages]
    casc_recall = _casc_recall(args.casc_recall, base.casc_recall)
    filters = (_int_list(args.filters, "--filters must be two integers W,N like 5,4")
               if args.filters else None)
    opts = AcfOptions(n_weak=n_weak, object_training_size=args.object_training_size,
                      n_shapes=args.n_shapes, n_neg=args.n_neg,
                      n_acc_neg=max(2 * args.n_neg, base.n_acc_neg),
                      photometric=args.photometric,
                      photometric_classes=_photometric_classes(args, classes),
                      jitter_rotate=args.jitter_rotate,
                      n_jitter=base.n_jitter if args.n_jitter is None else args.n_jitter,
                      n_ensemble=base.n_ensemble if args.n_ensemble is None else args.n_ensemble,
                      casc_recall=casc_recall, filters=filters,
                      tree_depth=base.tree_depth if args.tree_depth is None else args.tree_depth,
                      vp_lines=base.vp_lines if args.vp_lines is None else args.vp_lines,
                      thin_stretch=args.thin_stretch,
                      thin_images=base.thin_images if args.thin_images is None
                      else args.thin_images)
    if args.layouts == "annotation" and args.prior == "raw":
        raise WorkbenchError("--layouts annotation needs --prior overlay or prior: the raw "
                             "mode uses no layout")
    if args.layout_model is not None and args.prior == "raw":
        raise WorkbenchError("--layout-model needs --prior overlay or prior: the raw mode uses "
                             "no layout")
    layout_model = None
    if args.layout_model is not None:
        from workbench.layout import load_model

        layout_model = load_model(args.layout_model)  # a bad file fails before training
    data = _load_data(args.data)
    neg = _load_data(args.negatives) if args.negatives else None
    det = train_detector(data, classes=classes, options=opts, prior=args.prior,
                         layouts=args.layouts, layout_model=layout_model,
                         progress=not args.no_progress, rng=args.seed, negatives=neg,
                         n_jobs=args.jobs, box_regression=not args.no_box_regression)
    extra = "".join(f" --negatives {s}" for s in args.negatives)
    if args.layouts != "recover":
        extra += f" --layouts {args.layouts}"
    if args.layout_model is not None:
        extra += f" --layout-model {args.layout_model}"
    if args.object_training_size is not None:
        extra += f" --object-training-size {args.object_training_size}"
    if args.n_shapes is not None:
        extra += f" --n-shapes {args.n_shapes}"
    if args.n_jitter is not None:
        extra += f" --n-jitter {args.n_jitter}"
    if args.n_ensemble is not None:
        extra += f" --n-ensemble {args.n_ensemble}"
    if args.photometric:
        extra += f" --photometric {args.photometric:g}"
    if args.photometric_classes:
        extra += f" --photometric-classes {args.photometric_classes}"
    if args.jitter_rotate:
        extra += f" --jitter-rotate {args.jitter_rotate:g}"
    if args.casc_recall is not None:
        extra += f" --casc-recall {casc_recall if casc_recall is not None else 'none'}"
    if filters is not None:
        extra += f" --filters {filters[0]},{filters[1]}"
    if args.tree_depth is not None:
        extra += f" --tree-depth {args.tree_depth}"
    if args.vp_lines is not None:
        extra += " --vp-lines" if args.vp_lines else " --no-vp-lines"
    if args.thin_stretch is not None:
        extra += f" --thin-stretch {args.thin_stretch:g}"
    if args.thin_images is not None:
        extra += f" --thin-images {args.thin_images}"
    if args.no_box_regression:
        extra += " --no-box-regression"
    det.metadata["command"] = "workbench train-detector " + " ".join(
        f"--data {s}" for s in args.data) + f" --classes {args.classes} --prior {args.prior}" + \
        f" --n-weak {','.join(str(v) for v in n_weak)} --n-neg {args.n_neg}{extra}" + \
        f" --seed {args.seed} --out {args.out}"
    path = det.save(args.out)
    shapes = ", ".join(f"{m.spec.label} {m.spec.model_ds[1]}x{m.spec.model_ds[0]} "
                       f"{m.trees.n_weak} trees" for m in det.models)
    print(f"wrote {path} ({shapes}; {det.metadata['train_seconds']} s)")
    return 0


def _casc_recall(value: str | None, default: float | None) -> float | None:
    """``--casc-recall``: a fraction in (0, 1], ``none``, or the option's default."""
    if value is None:
        return default
    if value.strip().lower() == "none":
        return None
    try:
        r = float(value)
    except ValueError:
        r = float("nan")
    if not 0 < r <= 1:
        raise WorkbenchError(f"--casc-recall must be in (0, 1] or none, got {value!r}")
    return r


def run_calibrate(args: argparse.Namespace) -> int:
    from workbench.acf import calibrate_cascade, load_detector

    if not 0 < args.recall <= 1:
        raise WorkbenchError(f"--recall must be in (0, 1], got {args.recall}")
    det = calibrate_cascade(load_detector(args.model), _load_data(args.data), recall=args.recall,
                            n_jobs=args.jobs)
    det.metadata["rejection"]["command"] = "workbench calibrate-cascade" + "".join(
        f" --data {s}" for s in args.data) + f" --recall {args.recall:g} --out {args.out}"
    path = det.save(args.out)
    lows = ", ".join(f"{m.spec.label} {m.rejection.min():.2f}" for m in det.models)
    print(f"wrote {path} (lowest threshold per aspect model: {lows})")
    return 0


def _photometric_classes(args: argparse.Namespace, classes: list[str]
                         ) -> tuple[str, ...] | None:
    """``--photometric-classes`` as a tuple, checked against ``--classes``."""
    if args.photometric_classes is None:
        return None
    if not args.photometric:
        raise WorkbenchError("--photometric-classes needs --photometric A (A > 0)")
    return _class_names(args.photometric_classes, classes, "--photometric-classes",
                        f"--classes {','.join(classes)}")


def _class_names(text: str, classes: list[str], flag: str, owner: str) -> tuple[str, ...]:
    """A flag's comma-separated class names ("text,sign"), each one of ``classes``."""
    names = tuple(c.strip() for c in text.split(",") if c.strip())
    if not names or set(names) - set(classes):
        raise WorkbenchError(f"{flag} must name classes of {owner}, got {text!r}")
    return names


def _post_training_parser(sub, name: str, func, *, help: str, description: str
                          ) -> argparse.ArgumentParser:
    """A command that fits one step of a trained detector on labelled images again."""
    p = sub.add_parser(name, help=help, description=description)
    p.add_argument("--model", default=None, help=MODEL_HELP)
    p.add_argument("--data", action="append", required=True, metavar="SPEC",
                   help="labelled images, e.g. the training data (repeatable)")
    p.add_argument("--jobs", type=int, default=2, help="threads preparing images (default 2)")
    p.add_argument("--out", required=True, metavar="MODEL", help="output path (MODEL.npz/.json)")
    p.set_defaults(func=func)
    return p


def run_fit_regression(args: argparse.Namespace) -> int:
    from workbench.acf import fit_box_regression, load_detector
    from workbench.acf.regression import RegressionOptions

    det = fit_box_regression(load_detector(args.model), _load_data(args.data),
                             options=RegressionOptions(criterion=args.criterion),
                             n_jobs=args.jobs, rng=args.seed)
    det.metadata["box_regression"]["command"] = "workbench fit-regression" + "".join(
        f" --data {s}" for s in args.data) + (f" --criterion {args.criterion} --seed "
                                              f"{args.seed} --out {args.out}")
    path = det.save(args.out)
    kept = {}
    for m in det.models:
        n, k = kept.get(m.spec.label, (0, 0))
        kept[m.spec.label] = (n + 1, k + (m.regressor is not None))
    print(f"wrote {path} (aspect models with a regressor: "
          + ", ".join(f"{c} {k} of {n}" for c, (n, k) in kept.items()) + ")")
    return 0


def _detection_flags(p: argparse.ArgumentParser) -> None:
    """The detection-time options of ``detect`` and ``evaluate-detector``."""
    p.add_argument("--casc-thr", type=float, default=None, metavar="T",
                   help="soft-cascade threshold (default: the model's, Dollar's -1); lower keeps "
                        "more windows: higher recall, slower detection (docs/acf.md)")
    p.add_argument("--casc-margin", type=float, default=None, metavar="M",
                   help="lower the model's fitted rejection trace by M at detection (default: "
                        "the model's, 0); e.g. 4 or 8 recovers rejected signs, slower "
                        "(docs/acf.md, 'Recall of signs and text plates')")
    p.add_argument("--wall-views", action="store_true",
                   help="prior-mode models: detect also in a view facing each wall seen "
                        "obliquely (doors on side walls; slower; docs/acf.md, 'Eleventh "
                        "session')")
    p.add_argument("--wall-view-classes", default=None, metavar="CLASSES",
                   help="with --wall-views: only these classes in the views, e.g. text,sign "
                        "(default: every class; docs/acf.md, 'Twelfth session')")
    p.add_argument("--gate-factor", type=float, default=None, metavar="F",
                   help="prior-mode models: multiply the confidence of a box the layout puts "
                        "where its class cannot be by F in [0, 1] (0: drop it, the hard gate; "
                        "default: the model's; docs/acf.md, 'Twenty-third session')")
    p.add_argument("--fusion", choices=("pool", "mean"), default=None,  # acf.fusion.FUSIONS
                   help="ensemble models: pool the members' windows by NMS, or score each box "
                        "by the members' mean confidence (default: the model's)")


def _with_detection_options(detector, casc_thr: float | None, casc_margin: float | None = None,
                  wall_views: bool = False, wall_view_classes: str | None = None,
                  gate_factor: float | None = None, fusion: str | None = None):
    """The detector with the detection-time options of :func:`_detection_flags` changed
    (``None``: as saved).

    ``wall_views`` turns the views on; ``wall_view_classes`` ("text,sign") limits them
    to those classes.
    """
    change: dict = {}
    if gate_factor is not None:
        if detector.prior != "prior":
            raise WorkbenchError(f"--gate-factor needs a model of the prior mode; this one is "
                                 f"{detector.prior!r}")
        if not (np.isfinite(gate_factor) and 0 <= gate_factor <= 1):
            raise WorkbenchError(f"--gate-factor must be a number in [0, 1], got {gate_factor}")
        change["gate_factor"] = float(gate_factor)
    if fusion is not None:
        change["ensemble_fusion"] = fusion
    if wall_view_classes is not None and not wall_views:
        raise WorkbenchError("--wall-view-classes needs --wall-views")
    if wall_views:
        if detector.prior != "prior":
            raise WorkbenchError(f"--wall-views needs a model of the prior mode; this one is "
                                 f"{detector.prior!r}")
        change["wall_views"] = True
    if wall_view_classes is not None:
        change["wall_view_classes"] = _class_names(
            wall_view_classes, detector.classes, "--wall-view-classes",
            f"the model ({', '.join(detector.classes)})")
    if casc_thr is not None:
        if not np.isfinite(casc_thr):
            raise WorkbenchError(f"--casc-thr must be a finite number, got {casc_thr}")
        change["casc_thr"] = float(casc_thr)
    if casc_margin is not None:
        if not np.isfinite(casc_margin) or casc_margin < 0:
            raise WorkbenchError(f"--casc-margin must be a finite number >= 0, got {casc_margin}")
        change["casc_margin"] = float(casc_margin)
    return detector.with_options(**change) if change else detector


def run_detect(args: argparse.Namespace) -> int:
    from workbench.acf import load_detector
    from workbench.acf.viz import draw_detections
    from workbench.fileio import atomic_write_json
    from workbench.imageio import read_image, write_image

    det = _with_detection_options(load_detector(args.model), args.casc_thr, args.casc_margin,
                        args.wall_views, args.wall_view_classes, args.gate_factor, args.fusion)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.images:
        img = read_image(name)
        boxes = det.detect(img, min_score=args.min_confidence)
        stem = Path(name).stem
        atomic_write_json(out / f"{stem}.json", {
            "image": str(name), "width": int(img.shape[1]), "height": int(img.shape[0]),
            "detections": [{"label": b.label, "bbox": [round(v, 2) for v in b.xywh],
                            "confidence": round(float(b.score or 0), 4)} for b in boxes]})
        write_image(out / f"{stem}.png", draw_detections(img, boxes))
        print(f"{name}: {len(boxes)} detections -> {out / stem}.json/.png")
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    from workbench.acf import load_detector
    from workbench.acf.evaluate import evaluate_detector

    def cascade(d):
        return _with_detection_options(d, args.casc_thr, args.casc_margin, args.wall_views,
                             args.wall_view_classes, args.gate_factor, args.fusion)

    det = cascade(load_detector(args.model))
    other = cascade(load_detector(args.against)) if args.against else None
    data = _load_data(args.data)
    res = evaluate_detector(det, data, iou=args.iou)
    comparison = None
    if other is not None:
        from workbench.cli._compare import compare

        comparison = compare(res, evaluate_detector(other, data, iou=args.iou),
                             args.model or "default", args.against)
    n_boxes = {c: sum(1 for a in data.annotations() for b in a.boxes if b.label == c)
               for c in det.classes}
    rows = {c: {**e.summary(), "n_boxes": n_boxes.get(c, 0)} for c, e in res.items()}
    if args.json:
        doc = {"model": args.model or "default", "data": args.data, "n_images": len(data),
               "classes": rows}
        if det.prior != "raw":  # which layout model recovered the layouts
            doc["layout_model"] = det.metadata.get("layout_model")
        if comparison is not None:
            doc["against"] = comparison
        print(json.dumps(doc, indent=1))
    else:
        print(f"{len(data)} images, IoU {args.iou}")
        print(f"{'class':10s} {'boxes':>6s} {'AP voc':>7s} {'95 % interval':>13s} "
              f"{'AP coco':>7s} {'AP mat':>7s} {'LAMR':>6s}")
        for c, r in rows.items():
            def f(v):
                return "   n/a" if v is None else f"{v:7.3f}"
            ci = r["ap_voc_95"]
            ci = "n/a" if ci is None else f"{ci[0]:.3f}-{ci[1]:.3f}"
            print(f"{c:10s} {r['n_boxes']:6d} {f(r['ap_voc'])} {ci:>13s} {f(r['ap_coco'])} "
                  f"{f(r['ap_matlab'])} {f(r['lamr'])}")
        if comparison is not None:
            from workbench.cli._compare import print_comparison

            print_comparison(comparison)
    return 0
