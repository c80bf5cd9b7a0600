"""Accuracy fixes of the ACF detector on synthetic scenes (issues #4, #5).

Finer aspect models with shared positives, the evaluation's ignore rule (bbGt's
height and visibility ranges), the automatic upsampled octave for small objects,
and the ``prior`` mode's gating measured on and off.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf import AcfOptions, train_detector
from workbench.acf.evaluate import evaluation_boxes
from workbench.acf.prior import gate_mask, layout_confidences
from workbench.acf.shapes import ShapeSpec, cluster_aspects
from workbench.acf.toy import toy_dataset
from workbench.acf.train import _share_shapes, _small_fraction
from workbench.annotation import Box
from workbench.errors import WorkbenchError


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.05, 1.5), min_size=30, max_size=120))
def test_aspect_models_are_at_most_1_5x_apart_over_the_bulk(aspects):
    a = np.array(aspects)
    centres, assign = cluster_aspects(a)
    assert np.all(np.diff(centres) > 0)
    assert 1 <= len(centres) <= 6
    inner = (a >= np.percentile(a, 2)) & (a <= np.percentile(a, 98))
    # with enough boxes per model, every box of the 2-98 % range is near a centre
    if len(centres) < min(6, len(a) // 8):
        off = np.exp(np.abs(np.log(a[inner]) - np.log(centres[assign[inner]])))
        assert off.max() <= 1.5 + 1e-6


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.05, 1.5), min_size=1, max_size=20), st.floats(1.0, 3.0))
def test_a_box_trains_its_nearest_model_and_every_model_within_the_share(aspects, share):
    specs = [ShapeSpec("door", a, (40, 20), (48, 24)) for a in (0.15, 0.25, 0.4, 0.7)]
    wh = np.stack([np.array(aspects) * 100, np.full(len(aspects), 100.0)], axis=1)
    for a, ks in zip(aspects, _share_shapes(specs, wh, share), strict=True):
        ratios = np.exp(np.abs(np.log(a) - np.log([s.aspect for s in specs])))
        assert int(np.argmin(ratios)) in ks.tolist()
        assert set(ks.tolist()) >= set(np.flatnonzero(ratios <= share * (1 - 1e-9)).tolist())
        assert all(ratios[k] <= share * (1 + 1e-6) or k == np.argmin(ratios) for k in ks)


def test_share_one_trains_only_the_nearest_model():
    specs = [ShapeSpec("door", a, (40, 20), (48, 24)) for a in (0.2, 0.3)]
    ks = _share_shapes(specs, np.array([[24.0, 100.0]]), 1.0)
    assert [k.tolist() for k in ks] == [[0]]


def test_evaluation_ignores_tiny_and_mostly_hidden_boxes_like_bbgt():
    gt = [Box(0, 0, 40, 90, "door"),
          Box(50, 0, 7.9, 60, "door"),  # under 8 px wide
          Box(60, 0, 30, 90, "door", partial=True, visible_fraction=0.49),
          Box(60, 0, 30, 90, "door", partial=True, visible_fraction=0.5),
          Box(0, 0, 40, 90, "door", ignore=True),
          Box(0, 0, 30, 30, "sign")]
    out = evaluation_boxes(gt, ["door"])
    assert [b.ignore for b in out] == [False, True, True, False, True]
    assert [b.ignore for b in evaluation_boxes(gt, ["door"], min_visible=0.0)] == [
        False, True, False, False, True]
    assert len(evaluation_boxes(gt, ["door", "sign"])) == 6


def test_an_ignored_miss_is_no_miss_and_a_detection_on_it_no_false_positive():
    from workbench.metrics import evaluate_detections

    gt = [[Box(0, 0, 40, 90, "door"),
           Box(100, 0, 30, 90, "door", partial=True, visible_fraction=0.3)]]
    found = [[Box(0, 0, 40, 90, "door", score=0.9), Box(100, 0, 30, 90, "door", score=0.95)]]
    missed = [[Box(0, 0, 40, 90, "door", score=0.9)]]
    for preds in (found, missed):
        ev = evaluate_detections(preds, [evaluation_boxes(gt[0], ["door"])], classes=["door"])
        assert ev["door"].n_gt == 1 and ev["door"].ap_voc == pytest.approx(1.0)
    raw = evaluate_detections(missed, gt, classes=["door"])
    assert raw["door"].n_gt == 2 and raw["door"].ap_voc == pytest.approx(0.5, abs=0.1)


def _room(h=60, w=80):
    lm = np.full((h, w), 3, np.uint8)  # middle wall
    lm[:10] = 5  # ceiling
    lm[45:] = 1  # floor
    return lm


def test_gating_drops_doors_reaching_into_the_ceiling_or_lying_on_the_floor():
    conf = layout_confidences(_room(), (60, 80))
    boxes = np.array([[10, 13, 10, 33],   # wall, bottom on the floor line: kept
                      [10, 0, 10, 24],    # centre on the wall, top 40 % on the ceiling
                      [30, 40, 12, 16],   # on the floor
                      [60, 12, 8, 48]],   # cut by the image bottom: kept
                     float)
    assert gate_mask(boxes, conf, "door").tolist() == [True, False, False, True]
    assert gate_mask(boxes, conf, "text").tolist() == [True, False, False, True]
    assert gate_mask(boxes, conf, "sign").all()
    assert gate_mask(np.zeros((0, 4)), conf, "door").shape == (0,)


def test_gate_option_switches_the_gating_off_with_the_same_detector():
    ds = toy_dataset(16, classes=("door",), rng=3)
    fast = AcfOptions(n_weak=(8, 32), n_neg=300, n_acc_neg=600, n_jitter=1)
    det = train_detector(ds, classes=["door"], options=fast, prior="prior", progress=False,
                         rng=0, n_jobs=1, layouts="annotation", box_regression=False)
    img = ds.image(0)
    ceiling = np.zeros(img.shape[:2] + (6,), np.float32)
    ceiling[..., 4] = 1.0  # everything is ceiling: no door can be there
    assert det.options.gate_factor == 0.25  # the soft gate by default
    assert det.with_options(gate_factor=0.0).detect(img, layout=ceiling) == []  # the hard gate
    ungated = det.with_options(gate=False).detect(img, layout=ceiling)
    assert len(ungated) > 0
    # the soft gate: every window is outside it, so the ungated boxes at a fraction of
    # their confidence (a uniform factor leaves the NMS order as it was)
    soft = det.detect(img, layout=ceiling)
    assert [b.xywh for b in soft] == [b.xywh for b in ungated]
    assert [b.score for b in soft] == pytest.approx([0.25 * b.score for b in ungated])
    assert det.with_options(gate_factor=1.0).detect(img, layout=ceiling) == ungated
    with pytest.raises(WorkbenchError, match="gate_factor"):
        AcfOptions(gate_factor=1.5)


def test_small_objects_switch_on_the_upsampled_octave():
    specs = [ShapeSpec("text", 2.0, (16, 32), (24, 40))]

    class G:
        def __init__(self, wh):
            self.pos = {"text": np.array([[0, 0, w, h] for w, h in wh], float)}

    small = _small_fraction(specs, [G([(32, 16)] * 8 + [(14, 7)] * 2)], ["text"])
    assert small == pytest.approx(0.2)
    assert _small_fraction(specs, [G([(32, 16)] * 10)], ["text"]) == 0.0


def test_bad_shape_share_is_an_error():
    with pytest.raises(WorkbenchError, match="shape_share"):
        AcfOptions(shape_share=0.5)


def test_open_door_boxes_contain_their_leaves():
    # ground-truth fix: an ajar / open door's box spans its frame and its leaves (the
    # leaves carry the door's instance id); it used to be the frame only, so detections
    # of a swung-open leaf counted as false positives and the frame box as a miss
    from workbench.datasets import load

    ds = load("synth:doors?n=8&seed=0&width=160&height=120&visibility=full")
    checked = 0
    for i in range(len(ds)):
        inst = ds.extras(i)["instance_id"]
        for b in ds.annotation(i).boxes:
            if b.label != "door" or b.extra.get("state") == "closed":
                continue
            ys, xs = np.nonzero(inst == b.extra["instance_id"])
            if len(xs) == 0:
                continue
            checked += 1
            assert xs.min() >= b.x - 1 and xs.max() <= b.x + b.w + 1
            assert ys.min() >= b.y - 1 and ys.max() <= b.y + b.h + 1
    assert checked >= 2
