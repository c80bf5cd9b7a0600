"""ap_matlab and lamr_matlab against a literal transcription of MATLAB's toolbox code.

The reference below follows ``assignDetectionsToGroundTruth``,
``detectorPrecisionRecall`` and ``detectorMissRateFalsePositivesPerImage`` line by
line (loops, 1-based logic written out), independently of workbench.metrics.
"""

from __future__ import annotations

import numpy as np
import pytest

from workbench.annotation import Box
from workbench.metrics.boxes import evaluate_detections


def _iou(a, b):
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0.0, x1 - x0) * max(0.0, y1 - y0)
    return inter / (a[2] * a[3] + b[2] * b[3] - inter)


def _assign(bbox, scores, gt, threshold):
    idx = sorted(range(len(scores)), key=lambda i: -scores[i])  # stable, like MATLAB sort
    iou = [[_iou(bbox[i], g) for g in gt] for i in idx]
    labels = [0] * len(idx)
    for r in range(len(idx)):
        if not gt:
            break
        row = iou[r]
        j = max(range(len(gt)), key=lambda k: (row[k], -k))  # first maximum
        if row[j] >= threshold:
            labels[r] = 1
            for rr in range(len(idx)):
                iou[rr][j] = -np.inf
    out = [0] * len(idx)
    for r, i in enumerate(idx):
        out[i] = labels[r]
    return out


def _matlab(dts, gts, label, threshold=0.5):
    labels, scores, num_expected = [], [], 0
    for d, g in zip(dts, gts):
        bb = [b.xywh for b in d if b.label == label]
        sc = [b.score for b in d if b.label == label]
        gb = [b.xywh for b in g if b.label == label]
        num_expected += len(gb)
        labels += _assign(bb, sc, gb, threshold) if gb else [0] * len(bb)
        scores += sc
    order = sorted(range(len(scores)), key=lambda i: -scores[i])
    lab = np.array([labels[i] for i in order], float)
    tp, fp = np.cumsum(lab > 0), np.cumsum(lab <= 0)
    if len(lab) == 0 or num_expected == 0:
        ap = 0.0
    else:
        precision = tp / (tp + fp)
        ap = float(np.sum(precision * (lab > 0)) * (1 / num_expected))
    if len(lab) == 0:
        amr = 1.0
    else:
        fppi = fp / len(gts)
        mr = tp / num_expected
        fppi_tmp, mr_tmp = np.r_[-np.inf, fppi], np.r_[0, mr]
        ref = 10.0 ** np.arange(-2, 0.01, 0.25)
        for i in range(len(ref)):
            j = np.flatnonzero(fppi_tmp <= ref[i])[-1]
            ref[i] = mr_tmp[j]
        samples = 1 - ref
        samples[samples <= 0] = 0
        with np.errstate(divide="ignore"):
            amr = float(np.exp(np.mean(np.log(samples))))
    return ap, amr


@pytest.mark.parametrize("seed", range(8))
def test_matlab_ap_and_lamr_match_the_toolbox_transcription(seed):
    rng = np.random.default_rng(seed)
    dts, gts = [], []
    for _ in range(12):
        g = [Box(*rng.uniform(0, 150, 2), *rng.uniform(8, 50, 2), "door")
             for _ in range(rng.integers(0, 4))]
        d = []
        for b in g:
            for _ in range(rng.integers(0, 3)):
                j = rng.normal(0, 0.25, 4) * [b.w, b.h, b.w, b.h]
                d.append(Box(b.x + j[0], b.y + j[1], max(b.w + j[2], 1), max(b.h + j[3], 1),
                             "door", score=float(rng.random())))
        d += [Box(*rng.uniform(0, 150, 2), *rng.uniform(8, 50, 2), "door",
                  score=float(rng.random())) for _ in range(rng.integers(0, 3))]
        dts.append(d)
        gts.append(g)
    r = evaluate_detections(dts, gts)["door"]
    ap, amr = _matlab(dts, gts, "door")
    assert r.ap_matlab == pytest.approx(ap, abs=1e-12)
    assert r.lamr_matlab == pytest.approx(amr, abs=1e-12)
