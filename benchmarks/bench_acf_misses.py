"""Why each missed box is missed: window coverage, scores without the cascade, trace, NMS.

For every test box of the evaluation (bbGt's ignore rule) that no detection of its
class overlaps by IoU >= 0.5, prints its size, aspect, visible fraction and whether
it touches the image border, and for every aspect model of its class: the best IoU
of any window of the detector's own pyramid (all levels, the stride grid), the best
final score of the windows at IoU >= 0.5 *without* the cascade, and for that window
the lowest margin of its running score over ``min(casc_thr, trace[t] - casc_margin)``
(negative = rejected) and the tree where it is lowest. Then the best IoU of the
windows that survived the cascade, after box regression, and of the final detections
(after NMS and ``max_detections``). ``--crops DIR`` writes a crop of each missed box.

Usage: ``python benchmarks/bench_acf_misses.py --model M.npz
[--spec "synth:plates-signs?n=150&seed=1000&width=640&height=480"] [--classes text,sign]
[--casc-margin M] [--crops DIR] [--fold K/N]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from workbench.acf import load_detector
from workbench.acf._kernels import window_features
from workbench.acf.cascade import running_scores
from workbench.acf.detect import scan_pyramid_models
from workbench.acf.evaluate import evaluation_boxes
from workbench.acf.regression import clip_boxes
from workbench.acf.train import box_iou
from workbench.datasets import load
from workbench.datasets.folds import dataset_folds
from workbench.imageio import write_image


def _model_windows(pyr, m, gb, stride, thr_of):
    """Best IoU of the model's windows with box ``gb`` and the best window's scores."""
    sh = pyr.shrink
    mh, mw = m.spec.model_ds_pad[0] // sh, m.spec.model_ds_pad[1] // sh
    off_y = (m.spec.model_ds_pad[0] - m.spec.model_ds[0]) / 2
    off_x = (m.spec.model_ds_pad[1] - m.spec.model_ds[1]) / 2
    best_iou, best = 0.0, (-np.inf, None, None)
    for lev, chns in enumerate(pyr.data):
        n_r, n_c = chns.shape[1] - mh + 1, chns.shape[2] - mw + 1
        if n_r <= 0 or n_c <= 0:
            continue
        sy, sx = pyr.scaleshw[lev]
        step = max(1, stride // sh)
        rows, cols = np.mgrid[0:n_r:step, 0:n_c:step]
        rows, cols = rows.ravel().astype(np.int64), cols.ravel().astype(np.int64)
        win = np.stack([(cols * sh - pyr.pad[1] * sh + off_x) / sx,
                        (rows * sh - pyr.pad[0] * sh + off_y) / sy,
                        np.full(len(rows), m.spec.model_ds[1] / sx),
                        np.full(len(rows), m.spec.model_ds[0] / sy)], axis=1)
        iou = box_iou(win, gb)[:, 0]
        best_iou = max(best_iou, float(iou.max()))
        sel = np.nonzero(iou >= 0.5)[0]
        if len(sel) == 0:
            continue
        f = window_features(np.ascontiguousarray(chns, np.float32), rows[sel], cols[sel], mh, mw)
        run = running_scores(m.trees, f)
        margin = run - thr_of(m)
        j = int(np.argmax(run[:, -1]))
        if run[j, -1] > best[0]:
            best = (float(run[j, -1]), float(margin[j].min()), int(np.argmin(margin[j])))
    return best_iou, best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True, help="detector .npz")
    ap.add_argument("--spec", default="synth:plates-signs?n=150&seed=1000&width=640&height=480")
    ap.add_argument("--classes", default="text,sign")
    ap.add_argument("--casc-margin", type=float, default=None,
                    help="override the model's casc_margin")
    ap.add_argument("--crops", default=None, metavar="DIR")
    ap.add_argument("--fold", default=None, metavar="K/N",
                    help="only the test part of fold K of N (the reproduction's split, seed 0)")
    args = ap.parse_args()
    det = load_detector(args.model)
    if args.casc_margin is not None:
        det = det.with_options(casc_margin=args.casc_margin)
    o = det.options
    classes = args.classes.split(",")
    ds = load(args.spec)
    if args.fold:
        k, n = (int(v) for v in args.fold.split("/"))
        ds = ds.subset(dataset_folds(ds, n, 0)[k][1])

    def thr_of(m):
        t = np.full(m.trees.n_weak, o.casc_thr, np.float32)
        if m.rejection is not None:
            t = np.minimum(t, np.asarray(m.rejection, np.float32) - np.float32(o.casc_margin))
        return t

    for k, m in enumerate(det.models):
        print(f"model {k}: {m.spec.label} model_ds {m.spec.model_ds} pad {m.spec.model_ds_pad}")
    n_gt = dict.fromkeys(classes, 0)
    n_det = dict.fromkeys(classes, 0)
    n_miss = dict.fromkeys(classes, 0)
    for i in range(len(ds)):
        s = ds[i]
        img = s.image
        h, w = img.shape[:2]
        prep, ex, conf = det.prepare(img)
        pyr = det.pyramid(prep, ex)
        dets = det.detect_pyramid(pyr, conf=conf)
        scans = scan_pyramid_models(pyr, det.models, stride=o.stride, casc_thr=o.casc_thr,
                                    casc_margin=o.casc_margin)
        for c in classes:
            n_det[c] += sum(d.label == c for d in dets)
        for g in evaluation_boxes(s.annotation.boxes, classes):
            if g.ignore:
                continue
            n_gt[g.label] += 1
            gb = np.array([g.xywh])
            mine = np.array([d.xywh for d in dets if d.label == g.label]).reshape(-1, 4)
            final = float(box_iou(mine, gb).max()) if len(mine) else 0.0
            if final >= 0.5:
                continue
            n_miss[g.label] += 1
            border = g.x <= 1 or g.y <= 1 or g.x + g.w >= w - 1 or g.y + g.h >= h - 1
            print(f"image {i} {g.label} box {np.round(g.xywh, 1).tolist()} aspect "
                  f"{g.w / g.h:.2f} visible {g.visible_fraction:.2f} border {border}")
            surv = reg = 0.0
            for k, m in enumerate(det.models):
                if m.spec.label != g.label:
                    continue
                best_iou, (score, margin, tree) = _model_windows(pyr, m, gb, o.stride, thr_of)
                cut = "" if tree is None else f", margin {margin:.1f} at tree {tree}"
                print(f"  model {k} {m.spec.model_ds}: best window IoU {best_iou:.2f}, best "
                      f"score at IoU >= 0.5 without the cascade {score:.2f}{cut}")
                b, _, where = scans[k]
                if len(b):
                    surv = max(surv, float(box_iou(b, gb).max()))
                    if m.regressor is not None:
                        rb = clip_boxes(m.regressor.refine(pyr, m.spec, b, where), pyr.image_size)
                        reg = max(reg, float(box_iou(rb, gb).max()))
            print(f"  survivors IoU {surv:.2f}, after regression {reg:.2f}, detections "
                  f"(after NMS) {final:.2f}")
            if args.crops:
                x0, y0 = int(max(0, g.x - 20)), int(max(0, g.y - 20))
                x1, y1 = int(min(w, g.x + g.w + 20)), int(min(h, g.y + g.h + 20))
                Path(args.crops).mkdir(parents=True, exist_ok=True)
                write_image(Path(args.crops) / f"miss_{g.label}_{i}_{int(g.x)}.png",
                            img[y0:y1, x0:x1])
    for c in classes:
        print(f"{c}: {n_gt[c]} boxes, {n_miss[c]} missed, {n_det[c]} detections")


if __name__ == "__main__":
    main()
