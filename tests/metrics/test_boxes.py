"""Box metrics against pycocotools, hand-worked cases and invariants."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import Box
from workbench.errors import WorkbenchError
from workbench.metrics.boxes import (
    FPPI_REFERENCE,
    ap_coco,
    ap_matlab,
    ap_voc,
    evaluate_detections,
    iou_matrix,
    log_average_miss_rate,
    match_image,
)


def _random_scene(rng, n_images=15, classes=("door", "sign"), crowd=False):
    gts, dts = [], []
    for _ in range(n_images):
        g, d = [], []
        for _ in range(rng.integers(0, 5)):
            x, y = rng.uniform(0, 200, 2)
            w, h = rng.uniform(5, 60, 2)
            c = str(rng.choice(classes))
            ign = bool(crowd and rng.random() < 0.15)
            g.append(Box(x, y, w, h, c, ignore=ign))
            for _ in range(rng.integers(0, 3)):  # detections near the object
                j = rng.normal(0, 0.2, 4) * [w, h, w, h]
                d.append(Box(x + j[0], y + j[1], max(w + j[2], 1), max(h + j[3], 1), c,
                             score=float(rng.random())))
        for _ in range(rng.integers(0, 4)):  # clutter false positives
            x, y = rng.uniform(0, 200, 2)
            d.append(Box(x, y, *rng.uniform(5, 60, 2), str(rng.choice(classes)),
                         score=float(rng.random())))
        gts.append(g)
        dts.append(d)
    return dts, gts


def _pycocotools_ap50(dts, gts, classes):
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    cat = {c: i + 1 for i, c in enumerate(classes)}
    images, anns, res = [], [], []
    for i, (d, g) in enumerate(zip(dts, gts)):
        images.append({"id": i + 1, "width": 400, "height": 400, "file_name": f"{i}.jpg"})
        for b in g:
            anns.append({"id": len(anns) + 1, "image_id": i + 1, "category_id": cat[b.label],
                         "bbox": list(b.xywh), "area": b.area, "iscrowd": int(b.ignore)})
        for b in d:
            res.append({"image_id": i + 1, "category_id": cat[b.label], "bbox": list(b.xywh),
                        "score": b.score})
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO()
        gt.dataset = {"images": images, "annotations": anns,
                      "categories": [{"id": v, "name": k} for k, v in cat.items()]}
        gt.createIndex()
        dt = gt.loadRes(res) if res else COCO()
        ev = COCOeval(gt, dt, "bbox")
        ev.params.iouThrs = np.array([0.5])
        ev.params.maxDets = [10000]
        ev.params.areaRng = [[0, 1e10]]
        ev.params.areaRngLbl = ["all"]
        ev.evaluate()
        ev.accumulate()
    p = ev.eval["precision"][0, :, :, 0, 0]  # (R, K)
    return {c: float(np.mean(p[:, k])) if np.all(p[:, k] > -1) else float("nan")
            for c, k in ((c, cat[c] - 1) for c in classes)}


@pytest.mark.parametrize("seed", range(6))
def test_coco_101_point_ap_equals_pycocotools_ap50(seed):
    rng = np.random.default_rng(seed)
    dts, gts = _random_scene(rng)
    ours = evaluate_detections(dts, gts, classes=["door", "sign"])
    ref = _pycocotools_ap50(dts, gts, ["door", "sign"])
    for c in ("door", "sign"):
        assert ours[c].ap_coco == pytest.approx(ref[c], abs=1e-6)


@pytest.mark.parametrize("seed", range(4))
def test_crowd_boxes_are_ignored_like_pycocotools(seed):
    rng = np.random.default_rng(100 + seed)
    dts, gts = _random_scene(rng, n_images=20, crowd=True)
    ours = evaluate_detections(dts, gts, classes=["door", "sign"])
    ref = _pycocotools_ap50(dts, gts, ["door", "sign"])
    for c in ("door", "sign"):
        if np.isnan(ref[c]):
            assert np.isnan(ours[c].ap_coco)
        else:
            assert ours[c].ap_coco == pytest.approx(ref[c], abs=1e-6)


def test_iou_of_half_overlapping_squares_is_one_third():
    assert iou_matrix([[0, 0, 2, 2]], [[1, 0, 2, 2]])[0, 0] == pytest.approx(1 / 3)


def test_ioa_divides_by_the_first_box_area():
    assert iou_matrix([[0, 0, 2, 2]], [[1, 0, 10, 10]], ioa=True)[0, 0] == pytest.approx(0.5)


def test_higher_score_takes_the_ground_truth_and_duplicate_is_false_positive():
    gt = [Box(0, 0, 10, 10, "door")]
    dt = [Box(0, 0, 10, 10, "door", score=0.2), Box(0, 0, 10, 9, "door", score=0.9)]
    m = match_image(dt, gt)
    assert m.status.tolist() == [0, 1] and m.matched_gt.tolist() == [-1, 0]


def test_equal_scores_keep_input_order():
    gt = [Box(0, 0, 10, 10, "door")]
    dt = [Box(0, 0, 10, 9, "door", score=0.5), Box(0, 0, 10, 10, "door", score=0.5)]
    assert match_image(dt, gt).status.tolist() == [1, 0]


def test_detection_below_iou_threshold_is_false_positive():
    gt = [Box(0, 0, 10, 10, "door")]
    dt = [Box(5, 0, 10, 10, "door", score=1.0)]  # IoU 1/3
    assert match_image(dt, gt, iou=0.5).status.tolist() == [0]
    assert match_image(dt, gt, iou=0.3).status.tolist() == [1]


def test_detections_in_ignore_region_are_neither_tp_nor_fp():
    gt = [Box(0, 0, 100, 100, "door", ignore=True), Box(200, 0, 10, 10, "door")]
    dt = [Box(10, 10, 5, 5, "door", score=0.9), Box(20, 20, 5, 5, "door", score=0.8),
          Box(200, 0, 10, 10, "door", score=0.7)]
    r = evaluate_detections([dt], [gt])["door"]
    assert r.n_gt == 1 and r.n_det == 1 and r.n_ignored == 2
    assert r.ap_voc == 1.0 and r.ap_matlab == 1.0 and r.lamr == pytest.approx(1e-10)


def test_real_match_is_preferred_over_ignore_region():
    gt = [Box(0, 0, 100, 100, "door", ignore=True), Box(10, 10, 20, 20, "door")]
    dt = [Box(10, 10, 20, 20, "door", score=0.9)]
    assert match_image(dt, gt).status.tolist() == [1]


def test_hand_worked_ap_three_interpolations():
    # ranks: TP, FP, TP, FP, TP with 4 ground-truth boxes in one image
    gt = [[Box(i * 20, 0, 10, 10, "door") for i in range(4)]]
    dt = [[Box(0, 0, 10, 10, "door", score=0.9), Box(100, 100, 5, 5, "door", score=0.8),
           Box(20, 0, 10, 10, "door", score=0.7), Box(150, 100, 5, 5, "door", score=0.6),
           Box(40, 0, 10, 10, "door", score=0.5)]]
    r = evaluate_detections(dt, gt)["door"]
    # precision at ranks: 1, 1/2, 2/3, 1/2, 3/5; recall .25 .25 .5 .5 .75
    assert np.allclose(r.precision, [1, 0.5, 2 / 3, 0.5, 0.6])
    assert np.allclose(r.recall, [0.25, 0.25, 0.5, 0.5, 0.75])
    assert r.ap_voc == pytest.approx(0.25 * 1 + 0.25 * (2 / 3) + 0.25 * 0.6)
    assert r.ap_matlab == pytest.approx((1 + 2 / 3 + 0.6) / 4)
    # 101-point: r<=.25 (26 pts) -> 1, .25<r<=.5 (25) -> 2/3, .5<r<=.75 (25) -> .6, rest 0
    assert r.ap_coco == pytest.approx((26 * 1 + 25 * 2 / 3 + 25 * 0.6) / 101)
    assert np.allclose(r.fppi, [0, 1, 1, 2, 2]) and np.allclose(r.miss_rate, 1 - r.recall)


def test_hand_worked_log_average_miss_rate():
    # one image: FP first (fppi 1 at ranks 1 and 2), then the TP at rank 2: the eight
    # reference points < 1 see no rank (miss 1); 10^0 = 1 sees rank 2 (miss 0 -> 1e-10)
    gt = [[Box(0, 0, 10, 10, "door")]]
    dt = [[Box(50, 50, 5, 5, "door", score=0.9), Box(0, 0, 10, 10, "door", score=0.5)]]
    r = evaluate_detections(dt, gt)["door"]
    assert r.lamr == pytest.approx(np.exp(np.log(1e-10) / 9)) and r.lamr_matlab == 0.0
    # with ten images the FP is at fppi 0.1: refs >= 0.1 (5 of 9) see recall 1
    r10 = evaluate_detections(dt + [[]] * 9, gt + [[]] * 9)["door"]
    assert r10.lamr == pytest.approx(np.exp((5 * np.log(1e-10)) / 9))
    assert r10.lamr_matlab == 0.0


def test_lamr_uses_the_largest_fppi_not_above_each_reference():
    fppi = np.array([0.0, 0.05, 0.5])
    recall = np.array([0.2, 0.4, 0.8])
    miss = np.where(FPPI_REFERENCE < 0.05, 0.8, np.where(FPPI_REFERENCE < 0.5, 0.6, 0.2))
    assert log_average_miss_rate(fppi, recall) == pytest.approx(np.exp(np.log(miss).mean()))


def test_ap_helpers_on_empty_rankings():
    assert ap_voc(np.zeros(0), np.zeros(0)) == 0.0
    assert ap_coco(np.zeros(0), np.zeros(0)) == 0.0
    assert ap_matlab(np.zeros(0, bool), 3) == 0.0


def test_class_without_ground_truth_gives_nan():
    r = evaluate_detections([[Box(0, 0, 5, 5, "sign", score=1)]], [[]])["sign"]
    assert np.isnan(r.ap_voc) and np.isnan(r.lamr) and r.summary()["ap_voc"] is None


def test_no_detections_gives_zero_ap_and_full_miss_rate():
    r = evaluate_detections([[]], [[Box(0, 0, 5, 5, "door")]])["door"]
    assert r.ap_voc == 0 and r.ap_coco == 0 and r.ap_matlab == 0
    assert r.lamr == 1.0 and r.lamr_matlab == 1.0


def test_mismatched_image_counts_are_rejected():
    with pytest.raises(WorkbenchError, match="1 prediction lists for 2 ground-truth images"):
        evaluate_detections([[]], [[], []])


def test_detection_without_score_is_rejected():
    with pytest.raises(WorkbenchError, match="has no score"):
        evaluate_detections([[Box(0, 0, 5, 5, "door")]], [[Box(0, 0, 5, 5, "door")]])


def test_bad_iou_threshold_is_rejected():
    with pytest.raises(WorkbenchError, match="`iou` must be in"):
        evaluate_detections([[]], [[]], iou=0)


# --- invariants -------------------------------------------------------------


def _figures(r):
    return np.array([r.ap_voc, r.ap_coco, r.ap_matlab, r.lamr, r.lamr_matlab])


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_permuting_detections_changes_nothing(seed):
    rng = np.random.default_rng(seed)
    dts, gts = _random_scene(rng, n_images=5)
    perm = [[d[i] for i in rng.permutation(len(d))] for d in dts]
    a = evaluate_detections(dts, gts, classes=["door"])["door"]
    b = evaluate_detections(perm, gts, classes=["door"])["door"]
    assert np.allclose(_figures(a), _figures(b), equal_nan=True)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_strictly_monotonic_score_transform_changes_nothing(seed):
    from dataclasses import replace

    rng = np.random.default_rng(seed)
    dts, gts = _random_scene(rng, n_images=5)
    tr = [[replace(b, score=float(np.exp(3 * b.score) - 7)) for b in d] for d in dts]
    a = evaluate_detections(dts, gts, classes=["door"])["door"]
    b = evaluate_detections(tr, gts, classes=["door"])["door"]
    assert np.allclose(_figures(a), _figures(b), equal_nan=True)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.1, 10))
def test_scaling_all_coordinates_changes_nothing(seed, s):
    rng = np.random.default_rng(seed)
    dts, gts = _random_scene(rng, n_images=5)
    a = evaluate_detections(dts, gts, classes=["door"])["door"]
    b = evaluate_detections([[x.scaled(s) for x in d] for d in dts],
                            [[x.scaled(s) for x in g] for g in gts], classes=["door"])["door"]
    assert np.allclose(_figures(a), _figures(b), equal_nan=True)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_ap_orderings_hold(seed):
    rng = np.random.default_rng(seed)
    dts, gts = _random_scene(rng, n_images=6)
    r = evaluate_detections(dts, gts, classes=["door"])["door"]
    if r.n_gt:
        # the envelope dominates precision, so all-point AP >= the MATLAB sum
        assert r.ap_voc >= r.ap_matlab - 1e-12
        assert 0 <= r.ap_coco <= 1 and 0 <= r.lamr <= 1
