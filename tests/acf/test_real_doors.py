"""Box regression on real doors (DoorDetect development split), small and held out."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from workbench.acf import AcfOptions, train_detector
from workbench.acf.evaluate import detect_dataset, without_regression
from workbench.acf.train import box_iou

DATA = Path(os.environ.get("SCENE_WORKBENCH_DATA",
                           Path(__file__).resolve().parents[2].parent / "shared" / "data"))
DOORS = DATA / "doordetect"


@pytest.mark.skipif(not (DOORS / "labels").is_dir(),
                    reason=f"DoorDetect data not found at {DOORS} (set SCENE_WORKBENCH_DATA)")
def test_regression_tightens_held_out_real_doors():
    from workbench.datasets import load

    ds = load(f"yolo:{DOORS}?classes=door&strict=0")
    idx = np.random.default_rng(0).permutation(len(ds))
    train, test = ds.subset(idx[:30].tolist()), ds.subset(idx[100:120].tolist())
    det = train_detector(train, classes=["door"], progress=False, rng=0,
                         options=AcfOptions(n_weak=(16, 64), n_neg=800, n_acc_neg=1600,
                                            n_jitter=2))
    # every aspect model went through the grouped cross-validation of its regressor
    reports = det.metadata["box_regression"]["models"]
    assert len(reports) == len(det.models)
    for m, rep in zip(det.models, reports, strict=True):
        assert (m.regressor is not None) == rep["kept"]
        if rep["kept"]:
            assert rep["iou_after"] >= rep["iou_before"] + 0.01
    best = {}
    for name, d in (("reg", det), ("raw", without_regression(det))):
        ious = []
        for ann, p in zip(test.annotations(), detect_dataset(d, test), strict=True):
            gt = np.array([b.xywh for b in ann.boxes]).reshape(-1, 4)
            found = np.array([b.xywh for b in p]).reshape(-1, 4)
            if len(gt) and len(found):
                ious.extend(box_iou(gt, found).max(axis=1))
            else:
                ious.extend([0.0] * len(gt))
        best[name] = np.array(ious)
    # held-out doors whose best detection overlaps at IoU >= 0.5: regression (where the
    # grouped cross-validation kept it) must not lose any (the plain ridge map, without
    # that check, lost 0.36 -> 0.23 here)
    assert np.mean(best["reg"] >= 0.5) >= np.mean(best["raw"] >= 0.5)
