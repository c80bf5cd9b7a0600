"""Box regression of ACF windows (workbench.acf.regression)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf import load_detector
from workbench.acf.evaluate import without_regression
from workbench.acf.pyramid import chns_pyramid
from workbench.acf.regression import (
    BoxRegressor,
    RegressionOptions,
    clip_boxes,
    decode_boxes,
    detections_near,
    encode_boxes,
    fit_regressor,
    select_regressor,
    window_features,
    windows_near,
)
from workbench.acf.shapes import ShapeSpec
from workbench.acf.toy import toy_dataset
from workbench.acf.train import box_iou
from workbench.errors import WorkbenchError

boxes = st.tuples(st.floats(-50, 500), st.floats(-50, 500), st.floats(1, 300), st.floats(1, 300))


@settings(max_examples=60, deadline=None)
@given(boxes, boxes)
def test_encode_decode_round_trip(w, g):
    d = encode_boxes(np.array([w]), np.array([g]))
    np.testing.assert_allclose(decode_boxes(np.array([w]), d), [g], rtol=1e-9, atol=1e-6)


def test_encode_hand_worked():
    # window centre (5, 10) size 10x20; target centre (7.5, 15) size 5x40
    d = encode_boxes(np.array([[0, 0, 10, 20.0]]), np.array([[5, -5, 5, 40.0]]))
    np.testing.assert_allclose(d, [[0.25, 0.25, np.log(0.5), np.log(2.0)]])


def test_clip_boxes_cuts_at_the_border():
    b = clip_boxes(np.array([[-10, -10, 30, 30], [90, 40, 30, 30.0]]), (60, 100))
    np.testing.assert_allclose(b, [[0, 0, 20, 20], [90, 40, 10, 20]])


def test_fit_recovers_a_linear_map():
    r = np.random.default_rng(0)
    n, f = 400, 20
    x = r.normal(size=(n, f))
    true_w = r.normal(scale=0.05, size=(f, 4))
    windows = np.c_[r.uniform(0, 100, (n, 2)), r.uniform(20, 60, (n, 2))]
    targets = decode_boxes(windows, x @ true_w + [0.01, -0.02, 0.05, 0.0])
    reg = fit_regressor(x, windows, targets, options=RegressionOptions(alpha=1e-3))
    pred = decode_boxes(windows, reg.predict(x))
    iou = np.diag(box_iou(pred, targets))
    # exact but for the few extremes beyond the clip range (1st-99th percentile)
    assert np.quantile(iou, 0.9) > 0.999 and np.mean(iou > 0.99) > 0.9
    assert np.all(reg.lo <= reg.hi)


def _pyramid_and_spec():
    img = np.random.default_rng(1).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    spec = ShapeSpec("door", 0.5, (32, 16), (40, 24))
    return chns_pyramid(img, min_ds=(32, 16), pad=(4, 4)), spec


def test_window_features_are_pooled_slices():
    pyr, spec = _pyramid_and_spec()
    where = np.array([[0, 2, 3], [3, 0, 0]])
    f = window_features(pyr, spec, where, pool=2)
    mh, mw = 10, 6
    for i, (lev, r, c) in enumerate(where):
        win = pyr.data[lev][:, r:r + mh, c:c + mw]
        want = win.reshape(win.shape[0], 5, 2, 3, 2).sum(axis=(2, 4)).ravel()
        np.testing.assert_allclose(f[i], want, rtol=1e-5)
    # pool 1 is the raw window, pool 3 pads the 10x6 cells to 12x6 with zeros
    np.testing.assert_allclose(window_features(pyr, spec, where[:1], pool=1)[0],
                               pyr.data[0][:, 2:12, 3:9].ravel())
    assert window_features(pyr, spec, where, pool=3).shape == (2, pyr.data[0].shape[0] * 4 * 2)


def test_windows_near_overlap_and_cap():
    pyr, spec = _pyramid_and_spec()
    gt = np.array([[40, 20, 20, 44.0]])
    win, where, bi = windows_near(pyr, spec, gt, min_iou=0.4, n_per_box=7, rng=0)
    assert 0 < len(win) <= 7
    assert np.all(box_iou(win, gt)[:, 0] >= 0.4) and np.all(bi == 0)
    # the returned windows are the pyramid cells they claim to be
    sh = pyr.shrink
    sy, sx = pyr.scaleshw[where[:, 0], 0], pyr.scaleshw[where[:, 0], 1]
    np.testing.assert_allclose(win[:, 0], (where[:, 2] * sh - pyr.pad[1] * sh + 4) / sx)
    np.testing.assert_allclose(win[:, 1], (where[:, 1] * sh - pyr.pad[0] * sh + 4) / sy)


def test_bad_options_and_inputs():
    with pytest.raises(WorkbenchError, match="alpha"):
        RegressionOptions(alpha=0)
    with pytest.raises(WorkbenchError, match="min_iou"):
        RegressionOptions(min_iou=1.5)
    with pytest.raises(WorkbenchError, match="at least 8"):
        fit_regressor(np.zeros((3, 5)), np.ones((3, 4)), np.ones((3, 4)))
    with pytest.raises(WorkbenchError, match="positive width"):
        encode_boxes(np.array([[0, 0, 0, 1.0]]), np.array([[0, 0, 1, 1.0]]))
    reg = BoxRegressor(np.zeros((5, 4), np.float32), np.zeros(4), -np.ones(4), np.ones(4))
    with pytest.raises(WorkbenchError, match="another model"):
        reg.predict(np.zeros((2, 6)))


def test_detector_has_regressors_and_they_localise_better(toy_detector):
    assert all(m.regressor is not None for m in toy_detector.models)
    plain = without_regression(toy_detector)
    test = toy_dataset(12, classes=("door", "sign"), rng=7)
    ious_reg, ious_raw = [], []
    for s in test:
        gt = np.array([b.xywh for b in s.annotation.boxes])
        for det, out in ((toy_detector, ious_reg), (plain, ious_raw)):
            d = np.array([b.xywh for b in det.detect(s.image)]).reshape(-1, 4)
            if len(d):
                out.extend(box_iou(gt, d).max(axis=1))
    # best-matching detection per ground-truth box: tighter with regression
    assert np.mean(ious_reg) > np.mean(ious_raw) + 0.01


def test_detections_near_are_fired_windows(toy_detector, toy_train):
    s = toy_train[0]
    m = toy_detector.models[0]
    gt = np.array([b.xywh for b in s.annotation.boxes if b.label == m.spec.label])
    pyr = toy_detector.pyramid(s.image)
    win, where, bi = detections_near(pyr, m, gt, min_iou=0.3, n_per_box=5, rng=0)
    assert len(win) and np.all(box_iou(win, gt).max(axis=1) >= 0.3)
    assert np.bincount(bi).max() <= 5


def test_save_load_keeps_regressor_and_old_files_load(toy_detector, tmp_path):
    path = toy_detector.save(tmp_path / "reg")
    back = load_detector(path)
    for a, b in zip(toy_detector.models, back.models, strict=True):
        np.testing.assert_array_equal(a.regressor.weights, b.regressor.weights)
        np.testing.assert_allclose(a.regressor.lo, b.regressor.lo)
    img = toy_dataset(1, classes=("door", "sign"), rng=3)[0].image
    assert [x.xywh for x in back.detect(img)] == [x.xywh for x in toy_detector.detect(img)]
    # a file written before box regression existed: no "regressor" entries, no arrays
    old = without_regression(toy_detector).save(tmp_path / "old")
    meta = json.loads(old.with_suffix(".json").read_text())
    assert all("regressor" not in m for m in meta["models"])
    assert all(m.regressor is None for m in load_detector(old).models)
    # metadata that names a regressor whose arrays are gone is a clear error
    meta_reg = json.loads(path.with_suffix(".json").read_text())
    (tmp_path / "broken.json").write_text(json.dumps(meta_reg))
    with np.load(path) as z:
        np.savez(tmp_path / "broken.npz", **{k: z[k] for k in z.files if "_reg_" not in k})
    with pytest.raises(WorkbenchError, match="box regressor"):
        load_detector(tmp_path / "broken.npz")


def test_regressor_shape_mismatch_refused(toy_detector, tmp_path):
    bad = replace(toy_detector, models=[replace(m, regressor=replace(
        m.regressor, weights=m.regressor.weights[:-1])) for m in toy_detector.models])
    path = bad.save(tmp_path / "bad")
    with pytest.raises(WorkbenchError, match="wrong shape"):
        load_detector(path)


MEAN_IOU = RegressionOptions(criterion="mean_iou")


def test_selection_refuses_a_map_that_does_not_generalise():
    r = np.random.default_rng(2)
    n = 300
    groups = np.repeat(np.arange(30), 10)
    windows = np.c_[r.uniform(0, 100, (n, 2)), r.uniform(20, 60, (n, 2))]
    deltas = r.normal(scale=0.1, size=(n, 4))
    targets = decode_boxes(windows, deltas)
    noise = r.normal(size=(n, 50))  # features unrelated to the offsets
    reg, rep = select_regressor(noise, windows, targets, groups, options=MEAN_IOU)
    assert reg is None and not rep["kept"]
    informative = np.c_[deltas, r.normal(size=(n, 46))]
    reg, rep = select_regressor(informative, windows, targets, groups, options=MEAN_IOU)
    assert reg is not None and rep["kept"] and rep["iou_after"] > rep["iou_before"] + 0.05
    # too few images for a grouped cross-validation: no regressor
    assert select_regressor(informative, windows, targets, np.zeros(n, int),
                            options=MEAN_IOU)[0] is None


def _top_hits_reference(boxes, targets, scores, ids, n_top, hit_iou):
    """Box by box, the plain way."""
    hits, ious = [], []
    for u in np.unique(ids):
        idx = np.nonzero(ids == u)[0]
        top = idx[np.argsort(-scores[idx], kind="stable")[:n_top]]
        iou = np.array([box_iou(boxes[t:t + 1], targets[t:t + 1])[0, 0] for t in top])
        hits.append(np.mean(iou >= hit_iou))
        ious.append(np.mean(iou))
    return float(np.mean(hits)), float(np.mean(ious))


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(1, 5), st.integers(1, 4), st.integers(0, 2**31 - 1))
def test_top_hits_equals_the_box_by_box_count(n, n_boxes, n_top, seed):
    from workbench.acf.regression import top_hits

    r = np.random.default_rng(seed)
    targets = np.c_[r.uniform(0, 50, (n, 2)), r.uniform(5, 30, (n, 2))]
    boxes = targets + r.normal(scale=4, size=(n, 4))
    boxes[:, 2:] = np.abs(boxes[:, 2:]) + 1
    scores = r.normal(size=n).round(1)  # ties: the first window of a tie is the top one
    ids = r.integers(0, n_boxes, n) * 7
    got = top_hits(boxes, targets, scores, ids, n_top=n_top, hit_iou=0.5)
    np.testing.assert_allclose(got, _top_hits_reference(boxes, targets, scores, ids, n_top, 0.5),
                               rtol=1e-12)


def _windows_around_boxes(r, n_boxes=40, per_box=12, shift=0.6):
    """Per box: its best-scoring windows on it, the others shifted right by ``shift`` widths."""
    targets = np.repeat(np.c_[r.uniform(0, 200, (n_boxes, 2)), r.uniform(30, 60, (n_boxes, 2))],
                        per_box, axis=0)
    ids = np.repeat(np.arange(n_boxes), per_box)
    scores = np.tile(np.arange(per_box, 0, -1.0), n_boxes)
    dx = np.where(scores > per_box - 3, 0.0, shift) + r.normal(scale=0.02, size=len(ids))
    windows = targets.copy()
    windows[:, 0] -= dx * targets[:, 2]  # the target lies dx widths right of the window
    return windows, targets, scores, ids


def test_top_hits_refuses_a_map_that_moves_the_best_windows_off_their_box():
    # the exit-sign failure: a map that pulls the many off-centre windows onto the box raises
    # their mean IoU, and moves the few top windows, already on the box, off it
    r = np.random.default_rng(5)
    windows, targets, scores, ids = _windows_around_boxes(r)
    features = r.normal(size=(len(ids), 20))  # cannot tell a top window from the others
    groups = ids // 4
    reg, rep = select_regressor(features, windows, targets, groups, options=MEAN_IOU)
    assert reg is not None and rep["iou_after"] > rep["iou_before"] + 0.2
    reg, rep = select_regressor(features, windows, targets, groups, scores=scores, box_ids=ids)
    assert reg is None and not rep["kept"] and rep["criterion"] == "top_hits"
    assert rep["hits_before"] == 1.0 and rep["hits_after"] < 0.5


def test_top_hits_keeps_a_map_that_brings_the_best_windows_onto_their_box():
    # every window off its box (a window aspect the boxes do not have), the offset readable
    r = np.random.default_rng(6)
    windows, targets, scores, ids = _windows_around_boxes(r, shift=0.6)
    windows[:, 0] -= 0.6 * targets[:, 2] * (scores > 9)  # the top windows off too
    deltas = encode_boxes(windows, targets)
    features = np.c_[deltas, r.normal(size=(len(ids), 16))]
    reg, rep = select_regressor(features, windows, targets, ids // 4, scores=scores, box_ids=ids)
    assert reg is not None and rep["kept"]
    assert rep["hits_before"] == 0.0 and rep["hits_after"] > 0.9


def test_top_hits_needs_scores_and_box_ids():
    r = np.random.default_rng(7)
    windows, targets, scores, ids = _windows_around_boxes(r, n_boxes=8)
    x = r.normal(size=(len(ids), 5))
    with pytest.raises(WorkbenchError, match="scores"):
        select_regressor(x, windows, targets, ids)
    with pytest.raises(WorkbenchError, match="a score and a box id per window"):
        select_regressor(x, windows, targets, ids, scores=scores[:-1], box_ids=ids)
    for bad, match in (({"criterion": "ap"}, "criterion"), ({"hit_iou": 1.0}, "hit_iou"),
                       ({"n_top": 0}, "n_top"), ({"n_top": 30}, "n_top")):
        with pytest.raises(WorkbenchError, match=match):
            RegressionOptions(**bad)


def test_detections_near_keeps_the_best_scoring_windows(toy_detector, toy_train):
    from workbench.acf.detect import scan_pyramid

    s = toy_train[0]
    m = toy_detector.models[0]
    gt = np.array([b.xywh for b in s.annotation.boxes if b.label == m.spec.label])
    pyr = toy_detector.pyramid(s.image)
    win, score_all, _ = scan_pyramid(pyr, m, stride=4, casc_thr=-1)
    near = box_iou(win, gt).max(axis=1) >= 0.3
    assert near.sum() > 3  # the sample is smaller than the windows near the box
    got = detections_near(pyr, m, gt, min_iou=0.3, n_per_box=3, rng=0, n_top=2,
                          with_scores=True)
    assert len(got) == 4 and len(got[3]) == 3
    best = np.sort(score_all[near])[::-1][:2]
    np.testing.assert_array_equal(np.sort(got[3])[::-1][:2], best)
    # without n_top, the sample is the one models trained before it drew
    old = detections_near(pyr, m, gt, min_iou=0.3, n_per_box=3, rng=0)
    new = detections_near(pyr, m, gt, min_iou=0.3, n_per_box=3, rng=0, n_top=0)
    for a, b in zip(old, new, strict=True):
        np.testing.assert_array_equal(a, b)


def test_ridge_path_equals_sklearn_ridge_on_standardised_features():
    from sklearn.linear_model import Ridge

    from workbench.acf.regression import _ridge_path

    r = np.random.default_rng(4)
    x = r.normal(size=(120, 15)) * r.uniform(0.1, 5, 15) + 3
    y = r.normal(size=(120, 4))
    mu, sd = x.mean(axis=0), x.std(axis=0)
    for (w, b), a in zip(_ridge_path(x, y, (0.5, 50.0)), (0.5, 50.0), strict=True):
        ref = Ridge(alpha=a).fit((x - mu) / sd, y).predict((x - mu) / sd)
        np.testing.assert_allclose(x @ w + b, ref, atol=1e-10)


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 30), st.integers(0, 2**31 - 1))
def test_paired_iou_is_the_diagonal_of_the_iou_matrix(n, seed):
    from workbench.acf.regression import paired_iou

    r = np.random.default_rng(seed)
    a = np.column_stack([r.uniform(0, 50, (n, 2)), r.uniform(0.5, 30, (n, 2))])
    b = np.column_stack([r.uniform(0, 50, (n, 2)), r.uniform(0.5, 30, (n, 2))])
    np.testing.assert_allclose(paired_iou(a, b), np.diag(box_iou(a, b)), rtol=1e-12, atol=0)


def test_fit_box_regression_refits_a_trained_detector(toy_detector, toy_train):
    from workbench.acf import fit_box_regression

    plain = without_regression(toy_detector)
    again = fit_box_regression(plain, toy_train, options=MEAN_IOU, n_jobs=1)
    reg = again.metadata["box_regression"]
    assert reg["data"] == toy_train.name and len(reg["models"]) == len(again.models)
    for a, b, rep in zip(toy_detector.models, again.models, reg["models"], strict=True):
        np.testing.assert_array_equal(a.trees.hs, b.trees.hs)  # the trees stay
        assert (b.regressor is not None) == rep["kept"]
    assert any(m.regressor is not None for m in again.models)
    by_hits = fit_box_regression(plain, toy_train, n_jobs=1)
    assert all(m["criterion"] == "top_hits" and "hits_before" in m
               for m in by_hits.metadata["box_regression"]["models"])


def test_fit_box_regression_without_boxes_is_an_error(toy_detector):
    from workbench.acf import fit_box_regression
    from workbench.annotation import Annotation
    from workbench.datasets.base import ListDataset

    empty = ListDataset([Annotation("a.png", 64, 64)], [np.zeros((64, 64, 3), np.uint8)],
                        name="empty")
    with pytest.raises(WorkbenchError, match="no boxes of"):
        fit_box_regression(toy_detector, empty)
