"""Real doors: box regression on DoorDetect (small, held out) and the photometric
augmentation of the positives (``AcfOptions.photometric``)."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from workbench.acf import AcfOptions, load_detector, train_detector
from workbench.acf.evaluate import detect_dataset, without_regression
from workbench.acf.shapes import ShapeSpec
from workbench.acf.toy import toy_dataset
from workbench.acf.train import apply_photometric, box_iou, crop_window, photometric_jitter
from workbench.errors import WorkbenchError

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
        assert rep["criterion"] == "top_hits"
        if rep["kept"]:  # more top windows on their door, or as many and closer
            assert (rep["hits_after"] >= rep["hits_before"] + 0.01
                    or (rep["hits_after"] >= rep["hits_before"]
                        and rep["top_iou_after"] >= rep["top_iou_before"] + 0.01))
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


# ---- photometric augmentation of the positives

def test_photometric_hand_worked_values():
    im = np.array([[[0, 100, 200], [100, 100, 100]]], np.uint8)  # (1, 2, 3)
    # channel means 50, 100, 150; contrast 2 -> (0-50)*2+50 = -50 -> 0, (100-50)*2+50 = 150
    out = apply_photometric(im, 2.0, 0.0, np.ones(3))
    np.testing.assert_array_equal(out[0, :, 0], [0, 150])
    np.testing.assert_array_equal(out[0, :, 1], [100, 100])   # flat channel: unchanged
    # brightness +20 then gains (1, 0.5, 2): G (100+20)*0.5 = 60, B (200+20)*2 -> 255 clipped
    out = apply_photometric(im, 1.0, 20.0, np.array([1.0, 0.5, 2.0]))
    np.testing.assert_array_equal(out[0, 0], [20, 60, 255])
    f = apply_photometric(im.astype(np.float32) / 255, 1.0, 25.5, np.ones(3))
    assert f.dtype == np.float32
    np.testing.assert_allclose(f[0, 1], [125.5 / 255] * 3, atol=1e-6)  # (100 + 25.5) / 255


@settings(max_examples=40, deadline=None)
@given(arrays(np.uint8, (5, 4, 3)), st.floats(0.0, 1.0), st.integers(0, 2**31))
def test_photometric_properties(im, amount, seed):
    c, b, g = photometric_jitter(amount, np.random.default_rng(seed))
    assert np.exp(-amount) - 1e-12 <= c <= np.exp(amount) + 1e-12
    assert abs(b) <= amount * 128 + 1e-9
    assert g.shape == (3,) and np.all(np.abs(np.log(g)) <= amount / 2 + 1e-12)
    out = apply_photometric(im, c, b, g)
    assert out.dtype == np.uint8 and out.shape == im.shape
    # the identity transform keeps the crop
    np.testing.assert_array_equal(apply_photometric(im, 1.0, 0.0, np.ones(3)), im)


def test_photometric_changes_the_positive_window_only_when_asked():
    ds = toy_dataset(1, classes=("door",), rng=2)
    img, box = ds[0].image, ds.annotation(0).boxes[0]
    spec = ShapeSpec(label="door", aspect=0.5, model_ds=(48, 24), model_ds_pad=(56, 32))
    plain = crop_window(img, box.xywh, spec)
    again = crop_window(img, box.xywh, spec, photometric=(1.0, 0.0, np.ones(3)))
    np.testing.assert_array_equal(plain, again)
    darker = crop_window(img, box.xywh, spec, photometric=(0.6, -40.0, np.array([1, .9, 1.1])))
    assert plain.shape == darker.shape and not np.allclose(plain, darker)


def test_photometric_option_is_validated_and_saved(tmp_path):
    with pytest.raises(WorkbenchError, match="photometric must be in"):
        AcfOptions(photometric=-0.1)
    with pytest.raises(WorkbenchError, match="photometric must be in"):
        AcfOptions(photometric=1.5)
    ds = toy_dataset(16, classes=("door",), rng=4)
    opts = AcfOptions(n_weak=(8, 16), n_neg=200, n_acc_neg=400, n_jitter=2, photometric=0.3)
    det = train_detector(ds, classes=["door"], options=opts, progress=False, rng=0, n_jobs=1,
                         box_regression=False)
    off = train_detector(ds, classes=["door"], options=replace(opts, photometric=0.0),
                         progress=False, rng=0, n_jobs=1, box_regression=False)
    # the augmentation reaches the trees (same seed, same data, different positives)
    assert any(not np.array_equal(a.trees.thrs, b.trees.thrs) or
               not np.array_equal(a.trees.fids, b.trees.fids)
               for a, b in zip(det.models, off.models, strict=True))
    again = load_detector(det.save(tmp_path / "ph"))
    assert again.options.photometric == 0.3


def test_photometric_classes_change_only_those_classes_models(tmp_path):
    ds = toy_dataset(16, classes=("door", "sign"), rng=4)
    opts = AcfOptions(n_weak=(8, 16), n_neg=200, n_acc_neg=400, n_jitter=2)
    off = train_detector(ds, classes=["door", "sign"], options=opts, progress=False, rng=0,
                         n_jobs=1, box_regression=False)
    on = train_detector(ds, classes=["door", "sign"],
                        options=replace(opts, photometric=0.3, photometric_classes=["sign"]),
                        progress=False, rng=0, n_jobs=1, box_regression=False)
    same = {m.spec.label: [] for m in off.models}
    for a, b in zip(off.models, on.models, strict=True):
        same[a.spec.label].append(np.array_equal(a.trees.fids, b.trees.fids)
                                  and np.array_equal(a.trees.thrs, b.trees.thrs))
    # the door positives (drawn before the signs' in each image) are the same crops
    assert all(same["door"]) and not all(same["sign"])
    again = load_detector(on.save(tmp_path / "pc"))
    assert again.options.photometric_classes == ("sign",)
    with pytest.raises(WorkbenchError, match="photometric_classes must be None or"):
        AcfOptions(photometric=0.3, photometric_classes=[])
