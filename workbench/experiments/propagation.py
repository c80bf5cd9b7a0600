"""Thesis 6.2.1: labels propagated through video by a point tracker, then ACF trained.

MATLAB's Ground Truth Labeler propagates box labels through a video with its
Point Tracker automation, seeded by a chosen corner detector; the thesis trained
ACF on labels made that way with Minimum Eigenvalue, Harris and SURF. Here the
first frame of each synthetic corridor walk carries the exact labels, the KLT
tracker of :mod:`workbench.tracking` carries them through the rest of the walk,
and we measure (1) how well the propagated boxes overlap the renderer's exact
boxes, frame by frame, and (2) the AP/LAMR of a detector trained on them.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import replace
from typing import Any

import numpy as np

from workbench.annotation import Annotation, Box
from workbench.datasets.base import Dataset

__all__ = ["sequences_of", "propagation_quality", "propagate_train_and_evaluate",
           "DETECTORS"]

#: Corner detectors that seed the tracker (OpenCV wheels carry no SURF).
DETECTORS = ("mineigen", "harris", "fast", "orb", "sift")


def sequences_of(dataset: Dataset) -> list[list[int]]:
    """Sample indices grouped into video sequences, in frame order.

    Uses ``annotation.extra["sequence"]`` / ``["frame"]`` when the data set provides
    them (the synthetic ``corridor`` preset does); otherwise one sequence.
    """
    groups: dict[Any, list[tuple[int, int]]] = defaultdict(list)
    for i, a in enumerate(dataset.annotations()):
        groups[a.extra.get("sequence", 0)].append((int(a.extra.get("frame", i)), i))
    return [[i for _, i in sorted(v)] for _, v in sorted(groups.items(), key=lambda kv: str(kv[0]))]


def _iou(a: Box, b: Box) -> float:
    ax0, ay0, ax1, ay1 = a.xyxy
    bx0, by0, bx1, by1 = b.xyxy
    iw = max(0.0, min(ax1, bx1) - max(ax0, bx0))
    ih = max(0.0, min(ay1, by1) - max(ay0, by0))
    inter = iw * ih
    return inter / (a.area + b.area - inter) if inter > 0 else 0.0


def propagation_quality(propagated: list[list[Box]], truth: list[list[Box]]) -> dict[str, Any]:
    """Overlap of propagated boxes with the exact boxes, per frame of one sequence.

    Each propagated box is compared with the exact box of the same class it overlaps
    most. Returns mean IoU per frame index, the fraction of boxes still tracked, and
    the drift: mean centre distance (pixels) to the matched exact box per frame.
    """
    ious, drift, kept = [], [], []
    n0 = max(len(truth[0]) if truth else 0, 1)
    for pred, gt in zip(propagated, truth):
        frame_iou, frame_drift = [], []
        for p in pred:
            cands = [g for g in gt if g.label == p.label]
            if not cands:
                frame_iou.append(0.0)
                continue
            best = max(cands, key=lambda g: _iou(p, g))
            frame_iou.append(_iou(p, best))
            frame_drift.append(float(np.hypot(p.x + p.w / 2 - best.x - best.w / 2,
                                              p.y + p.h / 2 - best.y - best.h / 2)))
        ious.append(float(np.mean(frame_iou)) if frame_iou else 0.0)
        drift.append(float(np.mean(frame_drift)) if frame_drift else float("nan"))
        kept.append(len(pred) / n0)
    return {"iou_per_frame": ious, "drift_px_per_frame": drift, "tracked_fraction": kept}


def propagate_train_and_evaluate(
    *,
    sequences: str,
    test: str,
    detector: str,
    classes: list[str],
    acf: dict[str, Any] | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Propagate first-frame labels through each sequence, train ACF, evaluate.

    Parameters
    ----------
    sequences : str
        Spec of a video data set (``synth:corridor?n=130&seed=0&frames_per_sequence=10``).
    test : str
        Spec of the test set with exact labels.
    detector : str
        One of :data:`DETECTORS`, or ``"exact"`` to train on the exact labels (the
        reference row: what perfect propagation would give).
    """
    from workbench.acf import train_detector
    from workbench.datasets import load
    from workbench.experiments.detection import acf_options, evaluate_detector_on, relabel
    from workbench.tracking import propagate_boxes

    ds = load(sequences)
    anns = ds.annotations()
    new_anns: list[Annotation] = list(anns)
    quality = []
    for seq in sequences_of(ds):
        truth = [[b for b in anns[i].boxes if b.label in classes] for i in seq]
        if detector == "exact":
            prop = truth
        else:
            frames = [ds.image(i) for i in seq]
            prop = propagate_boxes(frames, truth[0], detector=detector)
            prop = [[b for b in boxes if not b.extra.get("lost", False)] for boxes in prop]
        quality.append(propagation_quality(prop, truth))
        for i, boxes in zip(seq, prop):
            others = [b for b in anns[i].boxes if b.label not in classes]
            new_anns[i] = replace(anns[i], boxes=others + list(boxes))
    train_ds = relabel(ds, new_anns, name=f"{sequences}+{detector}")
    detector_model = train_detector(train_ds, classes=classes, options=acf_options(acf),
                                    prior="raw", progress=False, rng=seed)
    result = evaluate_detector_on(detector_model, load(test), classes, keep_samples=2)
    n = max(len(q["iou_per_frame"]) for q in quality) if quality else 0

    def mean_at(key: str, k: int) -> float:
        vals = [q[key][k] for q in quality if k < len(q[key]) and np.isfinite(q[key][k])]
        return float(np.mean(vals)) if vals else float("nan")

    iou = [mean_at("iou_per_frame", k) for k in range(n)]
    drift = [mean_at("drift_px_per_frame", k) for k in range(n)]
    later = [v for v in iou[1:] if np.isfinite(v)]
    slope = (float(np.polyfit(np.arange(len(drift)), np.nan_to_num(drift), 1)[0])
             if len(drift) > 1 else 0.0)
    result.update(
        detector=detector, sequences=sequences, test=test,
        n_train_images=len(ds), n_sequences=len(quality),
        propagation_iou_per_frame=iou, drift_px_per_frame=drift,
        mean_propagation_iou=float(np.mean(later)) if later else 1.0,
        drift_px_per_frame_slope=slope,
    )
    return result
