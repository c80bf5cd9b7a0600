"""Regression tests of the bugs behind the detector's poor AP (see docs/acf.md, "Fixes")."""

import cv2
import numpy as np
import pytest

import workbench.acf.train as train_mod
from workbench.acf import AcfOptions, train_detector
from workbench.acf.detect import Detector, ShapeModel
from workbench.acf.shapes import ShapeSpec
from workbench.acf.toy import toy_dataset
from workbench.acf.train import (
    ConcatDatasetIndex,
    _calibrate,
    _empty_trees,
    _Gt,
    _Images,
    _sample_negatives,
    box_iou,
    crop_window,
    window_crops,
)
from workbench.annotation import Annotation, LayoutAnnotation
from workbench.datasets.base import ListDataset
from workbench.errors import WorkbenchError

SPEC = ShapeSpec("door", 0.5, (32, 16), (40, 24))


def test_negatives_are_cropped_like_positives(monkeypatch):
    """Bug 1: negatives were read from the (approximated, zero-padded) pyramid while
    positives were image crops; boosting separated crops from pyramid windows (training
    scores ~ +90 on positive crops, -30 on the same doors in the pyramid)."""
    img = np.random.default_rng(0).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    ds = ListDataset([Annotation("a.png", 128, 96, [])], [img], name="bg")
    opts = AcfOptions(n_weak=(4,), n_neg=3, n_acc_neg=3, n_per_neg=3)
    box = np.array([[37.0, 21.0, 16.0, 32.0], [70.0, 40.0, 24.0, 48.0],
                    [5.0, 50.0, 16.0, 32.0]])

    def fixed_windows(pyr, spec, sh, n, r):
        return box, np.zeros((len(box), 3), np.int64)

    monkeypatch.setattr(train_mod, "_random_windows", fixed_windows)
    det = Detector(["door"], [ShapeModel(SPEC, _empty_trees())], opts)
    gts = [_Gt({"door": np.zeros((0, 4))}, {"door": np.zeros((0, 4))})]
    got = _sample_negatives(det, ConcatDatasetIndex(ds, None), [_Images(ds, "raw", 1)], gts,
                            0, opts, np.random.default_rng(0), False, 1)[0]
    want = window_crops(img, box, SPEC, options=opts)
    assert got.shape == want.shape == (3, 10 * 10 * 6)
    # same windows (in NMS order) with exactly the features of crop_window
    for row in got:
        assert min(np.abs(row - w).max() for w in want) == 0.0
    np.testing.assert_array_equal(want[0], crop_window(img, box[0], SPEC, options=opts))


def test_toy_doors_are_found_on_their_training_images(toy_detector, toy_train):
    """End to end: the soft cascade keeps the training doors' own pyramid windows and
    they map back onto the boxes (IoU >= 0.5)."""
    found = n = 0
    for i in range(len(toy_train)):
        gt = np.array([b.xywh for b in toy_train.annotation(i).boxes if b.label == "door"])
        if len(gt) == 0:
            continue
        det = np.array([b.xywh for b in toy_detector.detect(toy_train.image(i))
                        if b.label == "door"]).reshape(-1, 4)
        n += len(gt)
        if len(det):
            found += int((box_iou(gt, det).max(axis=1) >= 0.5).sum())
    assert n > 20 and found / n >= 0.85


def test_calibration_keeps_a_monotone_unsaturated_confidence():
    """Bug 2: a logistic fit on separable training scores gave slopes that mapped every
    detection to confidence 1.0 (ties: the PR curve lost its ranking)."""
    sp = np.linspace(20, 120, 50)
    sn = np.linspace(-150, -2, 500)
    a, b = _calibrate(sp, sn)
    z = a * np.r_[sp, sn] + b
    assert a > 0 and np.abs(z).max() < 20  # float64 sigmoid saturates near 36
    conf = 1 / (1 + np.exp(-z))
    assert np.all(np.diff(conf[:50]) > 0) and conf[:50].max() < 1.0


def test_detection_scores_rank_like_the_boosted_scores(toy_detector, toy_train):
    boxes = [b for i in range(6) for b in toy_detector.detect(toy_train.image(i))
             if b.extra["acf_model"] == 0]
    s = np.array([b.extra["acf_score"] for b in boxes])
    p = np.array([b.score for b in boxes])
    assert len(boxes) >= 4
    order = np.argsort(s)
    assert np.all(np.diff(p[order]) >= 0)
    assert len(np.unique(p)) == len(np.unique(s))  # no ties created by the calibration


def test_every_surviving_window_is_returned_up_to_max_detections(toy_detector, toy_train):
    """The low-score tail a PR curve needs: no hidden minimum confidence."""
    img = toy_train.image(0)
    few = toy_detector.detect(img)
    many = toy_detector.with_options(casc_thr=-1e9, max_detections=7).detect(img)
    labels = sorted({b.label for b in many})
    assert labels == ["door", "sign"]
    assert all(sum(b.label == c for b in many) == 7 for c in labels)
    assert min(b.score for b in many) < min(b.score for b in few)


def _fake_layout_dataset(n=6):
    ds = toy_dataset(n, classes=("door",), rng=5)
    anns = []
    for a in ds.annotations():
        lm = np.full((a.height, a.width), 3, np.uint8)  # all "middle wall"
        anns.append(Annotation(a.file_name, a.width, a.height, a.boxes,
                               layout=LayoutAnnotation(label_map=lm)))
    return ListDataset(anns, [ds.image(i) for i in range(n)], name="lay")


def test_training_layouts_come_from_recover_like_detect(monkeypatch):
    """Bug 3: training used the annotated (ground-truth) layouts while detect() without
    a layout recovers one; overlay colours and prior channels then differed between
    training and test, and overlay/prior returned almost no detections."""
    calls = []

    def fake_recover(image, **kw):
        calls.append(image.shape)
        conf = np.zeros(image.shape[:2] + (6,), np.float32)
        conf[..., 1] = 1.0  # all "left wall": a colour the annotation never has
        return conf

    monkeypatch.setattr(train_mod, "recover_confidences", fake_recover)
    ds = _fake_layout_dataset()
    img0 = ds.image(0)
    rec, _ = _Images(ds, "overlay", 1).prepare(0)
    ann, _ = _Images(ds, "overlay", 1, layouts="annotation").prepare(0)
    assert calls, "recover must be called in the default mode"
    green = np.array([0, 255, 0])
    blue = np.array([0, 0, 255])
    np.testing.assert_allclose(rec, np.clip(0.5 * img0 + 0.5 * green + 0.5, 0, 255).astype(
        np.uint8), atol=1)
    np.testing.assert_allclose(ann, np.clip(0.5 * img0 + 0.5 * blue + 0.5, 0, 255).astype(
        np.uint8), atol=1)
    _, ex = _Images(ds, "prior", 1).prepare(1)
    assert ex.dtype == np.float32 and ex.shape == img0.shape[:2] + (3,)
    np.testing.assert_allclose(ex[..., 1], 1.0)  # wall channel from the recovered layout


@pytest.mark.parametrize("prior", ["overlay", "prior"])
def test_prepared_images_are_kept_and_equal_the_ones_made_again(monkeypatch, prior):
    """A stage's pass over the training images finds their mode applied in memory. The
    layout channels of a 900-image prior training were kept for about a fifth of the
    images, since the decoded image was counted twice against one budget of 1 GB."""
    calls = []

    def fake_recover(image, **kw):
        calls.append(1)
        conf = np.zeros(image.shape[:2] + (6,), np.float32)
        conf[..., 1] = np.linspace(0, 1, image.shape[1])[None, :]
        return conf

    monkeypatch.setattr(train_mod, "recover_confidences", fake_recover)
    ds = _fake_layout_dataset()
    kept = _Images(ds, prior, 1)
    first = [kept.prepare(i) for i in range(len(ds))]
    again = [kept.prepare(i) for i in range(len(ds))]
    assert len(calls) == len(ds)  # once per image, not per pass
    start = int(train_mod.prepared_budget_mb() * 2**20)
    if prior == "prior":  # the image itself is in the image cache, counted once
        assert kept.prepared_budget == start - sum(e.nbytes // 2 for _, e in first)
        assert all(p[0] is kept.image(i) for i, p in enumerate(first))
    else:  # the blend replaces the decoded image, which leaves the image cache
        assert kept.prepared_budget == start - sum(im.nbytes for im, _ in first)
        assert not kept.cache
    assert 0 < train_mod.prepared_budget_mb() <= 2048
    made = _Images(ds, prior, 1, prepared_mb=0)
    fresh = [made.prepare(i) for i in range(len(ds))] + [made.prepare(i) for i in range(len(ds))]
    assert len(calls) == 3 * len(ds) and not made.prepared
    for a, b in zip(first + again, fresh, strict=True):
        np.testing.assert_array_equal(a[0], b[0])
        if prior == "prior":
            assert a[1].dtype == b[1].dtype == np.float32
            np.testing.assert_array_equal(a[1], b[1])
        else:
            assert a[1] is None and b[1] is None


def test_unknown_layout_source_is_an_error(toy_train):
    with pytest.raises(WorkbenchError, match="layouts must be 'recover' or 'annotation'"):
        train_detector(toy_train, classes=["door"], prior="overlay", layouts="gt",
                       progress=False)


def test_positive_crops_take_extra_channel_stacks_wider_than_opencv_area_resampling():
    """OpenCV's INTER_AREA takes at most 4 channels at non-integer factors: a crop of 6
    extra channels is resampled in groups, each group as one call would do it."""
    rng = np.random.default_rng(0)
    extra = rng.random((120, 90, 6)).astype(np.float32)
    out = train_mod._resize_area(extra, 23, 31)
    assert out.shape == (31, 23, 6)
    for k in (0, 4):
        want = cv2.resize(np.ascontiguousarray(extra[..., k:k + 4]), (23, 31),
                          interpolation=cv2.INTER_AREA).reshape(31, 23, -1)
        np.testing.assert_array_equal(out[..., k:k + 4], want)
    few = extra[..., :3]
    np.testing.assert_array_equal(train_mod._resize_area(few, 23, 31),
                                  cv2.resize(few, (23, 31), interpolation=cv2.INTER_AREA))
    # through the positive crop itself: a box 3x the model window takes the area path
    spec = ShapeSpec("door", 0.5, (64, 32), (80, 48))
    img = rng.integers(0, 255, (300, 200, 3), dtype=np.uint8)
    extra = rng.random((300, 200, 6)).astype(np.float32)
    chns = train_mod.crop_window(img, (40, 20, 96, 192), spec, extra=extra)
    assert chns.shape == ((10 + 6) * (80 // 4) * (48 // 4),)  # flattened (C, h, w) cells
