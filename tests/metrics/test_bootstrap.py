"""The bootstrap over test images: weighted draws against repeated images, intervals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import Box
from workbench.errors import WorkbenchError
from workbench.metrics import evaluate_class
from workbench.metrics.bootstrap import (
    RankedMatches,
    ap_interval,
    compare_evaluations,
    paired_ap_difference,
    resample_weights,
    resampled_metrics,
    verdict,
)


def _scene(rng, n_images, *, p_miss=0.2, n_clutter=2, unlabelled=0.0):
    """Images with 0-3 doors each, detections near most of them plus clutter."""
    gts, dts = [], []
    for _ in range(n_images):
        g, d = [], []
        for _ in range(rng.integers(0, 4)):
            x, y = rng.uniform(0, 300, 2)
            w, h = rng.uniform(10, 80, 2)
            g.append(Box(x, y, w, h, "door", ignore=bool(rng.random() < 0.1)))
            if rng.random() > p_miss:
                j = rng.normal(0, 0.1, 4) * [w, h, w, h]
                d.append(Box(x + j[0], y + j[1], w, h, "door", score=float(rng.uniform(0.3, 1))))
        for _ in range(rng.integers(0, n_clutter + 1)):
            x, y = rng.uniform(0, 300, 2)
            d.append(Box(x, y, 30, 60, "door", score=float(rng.uniform(0, 0.8))))
        if rng.random() < unlabelled:
            g.append(Box(0, 0, 400, 400, "door", ignore=True, extra={"unlabelled": True}))
        gts.append(g)
        dts.append(d)
    return dts, gts


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000))
def test_a_weighted_draw_is_the_evaluation_of_the_repeated_images(seed):
    rng = np.random.default_rng(seed)
    dts, gts = _scene(rng, int(rng.integers(1, 12)), unlabelled=0.2)
    ev = evaluate_class(dts, gts, "door")
    w = rng.integers(0, 4, size=len(gts))
    w[rng.integers(len(w))] += 1  # at least one image drawn
    rep_d = [d for d, k in zip(dts, w) for _ in range(k)]
    rep_g = [g for g, k in zip(gts, w) for _ in range(k)]
    ref = evaluate_class(rep_d, rep_g, "door")
    ap, lamr = resampled_metrics(RankedMatches.of(ev), w[None, :])
    if ref.n_gt == 0:
        assert np.isnan(ap[0]) and np.isnan(lamr[0])
    else:
        assert ap[0] == pytest.approx(ref.ap_voc, abs=1e-12)
        assert lamr[0] == pytest.approx(ref.lamr, abs=1e-12)


def test_unit_weights_give_the_plain_figures():
    dts, gts = _scene(np.random.default_rng(3), 40)
    ev = evaluate_class(dts, gts, "door")
    ap, lamr = resampled_metrics(RankedMatches.of(ev), np.ones((1, 40), int))
    assert ap[0] == pytest.approx(ev.ap_voc) and lamr[0] == pytest.approx(ev.lamr)
    assert 0.3 < ev.ap_voc < 0.95  # the scene is neither trivial nor hopeless


def test_draws_take_each_image_with_replacement():
    w = resample_weights(7, 500, seed=1)
    assert w.shape == (500, 7) and (w.sum(axis=1) == 7).all()
    assert (w == 0).any() and (w >= 2).any()
    np.testing.assert_array_equal(w, resample_weights(7, 500, seed=1))


def test_the_interval_holds_the_estimate_and_narrows_with_more_images():
    rng = np.random.default_rng(0)
    widths = []
    for n in (30, 480):
        dts, gts = _scene(rng, n)
        ev = evaluate_class(dts, gts, "door")
        lo, hi = ap_interval([RankedMatches.of(ev)], n_boot=400)
        assert lo <= ev.ap_voc <= hi
        widths.append(hi - lo)
    # sampling error goes as 1 / sqrt(n): 16x the images, about a quarter of the width
    assert widths[1] < 0.5 * widths[0]


def test_the_interval_covers_the_population_ap_about_as_often_as_it_says():
    rng = np.random.default_rng(7)
    dts, gts = _scene(rng, 20_000)
    truth = evaluate_class(dts, gts, "door").ap_voc  # AP of the population
    hits = 0
    trials = 40
    for t in range(trials):
        pick = rng.choice(len(gts), size=60, replace=False)
        ev = evaluate_class([dts[i] for i in pick], [gts[i] for i in pick], "door")
        lo, hi = ap_interval([RankedMatches.of(ev)], n_boot=300, seed=t)
        hits += lo <= truth <= hi
    assert hits >= 32  # 95 % nominal; 32 of 40 rejects a true coverage of 95 % at p < 0.01


def test_paired_difference_of_one_evaluation_with_itself_is_zero_and_a_better_one_positive():
    rng = np.random.default_rng(5)
    dts, gts = _scene(rng, 120, n_clutter=3)
    ev = RankedMatches.of(evaluate_class(dts, gts, "door"))
    assert paired_ap_difference([ev], [ev], n_boot=200) == (0.0, 0.0)
    # the same detections with the clutter scored under every object: a better detector
    clutter = [[b.w == 30 and b.h == 60 for b in d] for d in dts]  # objects have random sizes
    better = [[Box(*b.xywh, b.label, score=b.score / 10 if c else b.score)
               for b, c in zip(d, cs)] for d, cs in zip(dts, clutter)]
    ev2 = RankedMatches.of(evaluate_class(better, gts, "door"))
    lo, hi = paired_ap_difference([ev], [ev2], n_boot=300)
    assert 0 < lo <= hi


def test_mean_over_classes_draws_the_images_once_for_all_classes():
    rng = np.random.default_rng(2)
    dts, gts = _scene(rng, 50)
    ev = RankedMatches.of(evaluate_class(dts, gts, "door"))
    lo, hi = ap_interval([ev, ev], n_boot=300)
    assert (lo, hi) == ap_interval([ev], n_boot=300)


def test_json_round_trip_and_bad_records():
    dts, gts = _scene(np.random.default_rng(4), 10)
    m = RankedMatches.of(evaluate_class(dts, gts, "door"))
    back = RankedMatches.from_json(m.to_json())
    for f in ("image", "tp", "gt_per_image", "counted"):
        np.testing.assert_array_equal(getattr(back, f), getattr(m, f))
    with pytest.raises(WorkbenchError, match="malformed"):
        RankedMatches.from_json({"image": [0]})
    with pytest.raises(WorkbenchError, match="outside"):
        RankedMatches.from_json({"image": [5], "tp": [1], "gt_per_image": [1], "counted": [1]})
    with pytest.raises(WorkbenchError, match="2 image indices for 1 detections"):
        RankedMatches.from_json({"image": [0, 0], "tp": [1], "gt_per_image": [1],
                                 "counted": [1]})


def test_mismatched_image_counts_are_refused():
    a = RankedMatches.from_json({"image": [0], "tp": [1], "gt_per_image": [1], "counted": [1]})
    b = RankedMatches.from_json({"image": [1], "tp": [1], "gt_per_image": [1, 1],
                                 "counted": [1, 1]})
    with pytest.raises(WorkbenchError, match="same images"):
        paired_ap_difference([a], [b])
    with pytest.raises(WorkbenchError, match="different numbers of images"):
        ap_interval([a, b])
    with pytest.raises(WorkbenchError, match="weights for 2 images"):
        resampled_metrics(a, np.ones((1, 2), int))
    with pytest.raises(WorkbenchError, match="needs >= 1 image"):
        resample_weights(0)


def test_compare_evaluations_per_class_and_mean_with_verdicts():
    rng = np.random.default_rng(7)
    dts, gts = _scene(rng, 120)
    ev = evaluate_class(dts, gts, "door")
    # the same detections with every clutter box dropped: a resolved gain
    clean = [[b for b in d if b.h != 60 or b.w != 30] for d in dts]
    better = evaluate_class(clean, gts, "door")
    out = compare_evaluations({"door": ev, "sign": ev}, {"door": better})
    assert set(out["classes"]) == {"door"}  # sign is in one evaluation only
    d = out["classes"]["door"]
    assert d["ap_a"] == pytest.approx(ev.ap_voc) and d["ap_b"] == pytest.approx(better.ap_voc)
    assert d["difference"] == pytest.approx(better.ap_voc - ev.ap_voc) and d["verdict"] == "gain"
    lo, hi = d["difference_95"]
    assert 0 < lo <= d["difference"] <= hi
    assert out["mean"]["difference_95"] == pytest.approx([lo, hi])  # one class: the same draws
    same = compare_evaluations({"door": ev}, {"door": ev})["classes"]["door"]
    assert same["difference_95"] == [0.0, 0.0] and same["verdict"] == "not resolved by the test set"
    assert verdict(-0.2, -0.01) == "loss"


def test_compare_evaluations_needs_a_shared_class_on_the_same_images():
    rng = np.random.default_rng(8)
    dts, gts = _scene(rng, 20)
    ev = evaluate_class(dts, gts, "door")
    with pytest.raises(WorkbenchError, match="no class with ground truth in both"):
        compare_evaluations({"door": ev}, {"sign": ev})
    dts2, gts2 = _scene(rng, 25)
    with pytest.raises(WorkbenchError, match="same images"):
        compare_evaluations({"door": ev}, {"door": evaluate_class(dts2, gts2, "door")})


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000))
def test_comparing_b_with_a_negates_the_difference_of_a_with_b(seed):
    rng = np.random.default_rng(seed)
    dts, gts = _scene(rng, int(rng.integers(3, 30)))
    if not any(not b.ignore for g in gts for b in g):
        return
    other = [[Box(*b.xywh, b.label, score=float(rng.uniform(0, 1))) for b in d] for d in dts]
    a = {"door": evaluate_class(dts, gts, "door")}
    b = {"door": evaluate_class(other, gts, "door")}
    ab, ba = compare_evaluations(a, b, n_boot=200), compare_evaluations(b, a, n_boot=200)
    ab, ba = ab["classes"]["door"], ba["classes"]["door"]
    assert ab["difference"] == pytest.approx(-ba["difference"])
    lo, hi = ab["difference_95"]
    assert ba["difference_95"] == pytest.approx([-hi, -lo], abs=1e-12)
