"""The soft cascade's rejection trace: kernel, fit, model files.

A window is dropped after tree ``t`` when its running score is at most
``min(casc_thr, rejection[t])``; the trace is fitted by multiple-instance pruning on
the windows of the training images' pyramids (:mod:`workbench.acf.cascade`).
"""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf import AcfOptions, load_detector, train_detector
from workbench.acf._kernels import scan_level_models, window_features
from workbench.acf.boosting import train_boosted
from workbench.acf.cascade import mip_trace, running_scores
from workbench.acf.detect import _pack_models, scan_pyramid_models
from workbench.acf.pyramid import chns_pyramid
from workbench.acf.shapes import ShapeSpec
from workbench.acf.trees import tree_leaves
from workbench.errors import WorkbenchError

_spec = importlib.util.spec_from_file_location(
    "_acf_speed_references", Path(__file__).with_name("test_speed_equivalence.py"))
_refs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_refs)
_image, _random_model, ref_scan = _refs._image, _refs._random_model, _refs.ref_scan


def _running_scores(trees, x):
    """(n, T) running scores in float32, summed in tree order like the kernel."""
    leaves = tree_leaves(x, trees.fids, trees.thrs)
    steps = np.asarray(trees.hs, np.float32)[np.arange(trees.n_weak)[None, :], leaves]
    return np.cumsum(steps, axis=1, dtype=np.float32)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**16), n_trees=st.sampled_from([1, 3, 12]),
       n_dense=st.sampled_from([0, 2, 50]), step=st.sampled_from([1, 2]))
def test_kernel_drops_exactly_the_windows_whose_running_score_meets_the_trace(
        seed, n_trees, n_dense, step):
    rng = np.random.default_rng(seed)
    pyr = chns_pyramid(_image(rng, 72, 96), min_ds=(16, 12), pad=(8, 4))
    spec = ShapeSpec("a", 0.75, (16, 12), (24, 16))
    model = _random_model(rng, spec, n_trees, 10, bias=0.2)
    trace = rng.uniform(-2.0, 0.5, n_trees).astype(np.float32)
    model = replace(model, rejection=trace)
    fc, fr, fq, thrs, hs, rej, t_start, mh, mw = _pack_models([model], 4, -0.5)
    np.testing.assert_array_equal(rej, np.minimum(trace, np.float32(-0.5)))
    chns = pyr.data[0]
    _, rows, cols, sc = scan_level_models(chns, fc, fr, fq, thrs, hs, rej, t_start, mh, mw,
                                          step, n_dense)
    # reference: every window of the grid, its whole running score, the trace test
    rr, cc = np.meshgrid(np.arange(0, chns.shape[1] - mh[0] + 1, step),
                         np.arange(0, chns.shape[2] - mw[0] + 1, step), indexing="ij")
    rr, cc = rr.ravel().astype(np.int64), cc.ravel().astype(np.int64)
    run = _running_scores(model.trees, window_features(chns, rr, cc, mh[0], mw[0]))
    alive = np.all(run > rej[None, :], axis=1)
    assert np.array_equal(rows, rr[alive]) and np.array_equal(cols, cc[alive])
    np.testing.assert_array_equal(sc, run[alive, -1])


def test_trace_above_casc_thr_changes_nothing_and_a_low_trace_lowers_it():
    rng = np.random.default_rng(1)
    pyr = chns_pyramid(_image(rng, 96, 128), min_ds=(16, 12), pad=(8, 4))
    spec = ShapeSpec("a", 0.75, (16, 12), (24, 16))
    m = _random_model(rng, spec, 20, 10, bias=0.0)
    high = replace(m, rejection=np.full(20, 5.0, np.float32))
    low = replace(m, rejection=np.full(20, -1e30, np.float32))
    got = scan_pyramid_models(pyr, [high], stride=4, casc_thr=-1.0)[0]
    want_where, want_scores = ref_scan(pyr, m, -1.0)
    assert np.array_equal(got[2], want_where) and np.array_equal(got[1], want_scores)
    got = scan_pyramid_models(pyr, [low], stride=4, casc_thr=-1.0)[0]
    want_where, want_scores = ref_scan(pyr, m, -1e30)
    assert np.array_equal(got[2], want_where) and np.array_equal(got[1], want_scores)
    assert len(want_scores) > len(ref_scan(pyr, m, -1.0)[1])  # the case is not vacuous


def _mip_reference(running, bags, keep):
    """Zhang and Viola's pruning written out bag by bag, over the bags in ``keep``."""
    alive = {b: [i for i in np.nonzero(bags == b)[0] if running[i, -1] > 0] for b in keep}
    trace = []
    for t in range(running.shape[1]):
        thr = np.nextafter(min(max(running[i, t] for i in alive[b]) for b in keep),
                           np.float32(-np.inf))
        trace.append(thr)
        alive = {b: [i for i in v if running[i, t] > thr] for b, v in alive.items()}
    return np.array(trace, np.float32)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), n_bags=st.integers(1, 12), n_trees=st.integers(1, 9))
def test_mip_trace_equals_the_bag_by_bag_reference_and_keeps_every_bag(seed, n_bags, n_trees):
    rng = np.random.default_rng(seed)
    bags = rng.integers(0, n_bags, 60)
    running = np.cumsum(rng.normal(0.3, 1.0, (60, n_trees)), axis=1).astype(np.float32)
    trace = mip_trace(running, bags)
    retained = sorted({int(b) for b, f in zip(bags, running[:, -1], strict=True) if f > 0})
    if not retained:
        assert np.all(np.isneginf(trace))
        return
    np.testing.assert_array_equal(trace, _mip_reference(running, bags, retained))
    # every retained bag keeps a positive window alive through all trees
    for b in retained:
        sel = (bags == b) & (running[:, -1] > 0)
        assert np.any(np.all(running[sel] > trace[None, :], axis=1))


@pytest.mark.parametrize("recall", [0.5, 0.8, 1.0])
def test_mip_trace_sets_aside_at_most_the_asked_fraction_of_bags(recall):
    rng = np.random.default_rng(4)
    bags = np.repeat(np.arange(40), 5)
    running = np.cumsum(rng.normal(0.2, 1.0, (200, 30)), axis=1).astype(np.float32)
    trace = mip_trace(running, bags, recall=recall)
    pos = running[:, -1] > 0
    kept = {int(b) for b in bags[pos & np.all(running > trace[None, :], axis=1)]}
    retained = set(bags[pos].tolist())
    assert len(kept) >= np.ceil(recall * len(retained))
    if recall < 1:  # the bags set aside change the trace (and lift its lowest point)
        full = mip_trace(running, bags)
        assert not np.array_equal(trace, full) and trace.min() >= full.min()


def test_running_scores_end_in_the_boosted_score():
    rng = np.random.default_rng(0)
    pos = rng.normal(0.7, 1.0, (100, 8)).astype(np.float32)
    neg = rng.normal(-0.7, 1.0, (100, 8)).astype(np.float32)
    clf = train_boosted(pos, neg, n_weak=16, frac_ftrs=1.0)
    run = running_scores(clf, pos)
    np.testing.assert_allclose(run[:, -1], clf.scores(pos), rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(run, _running_scores(clf, pos))


def test_bad_inputs_are_errors():
    with pytest.raises(WorkbenchError, match="casc_recall must be in"):
        mip_trace(np.ones((3, 2), np.float32), np.zeros(3, int), recall=0.0)
    with pytest.raises(WorkbenchError, match="one bag per row"):
        mip_trace(np.ones((3, 2), np.float32), np.zeros(2, int))
    with pytest.raises(WorkbenchError, match="casc_recall must be None or in"):
        AcfOptions(casc_recall=1.5)


def test_trained_trace_is_saved_loaded_and_refused_when_malformed(toy_train, fast_options,
                                                                  tmp_path):
    assert fast_options.casc_recall == 0.98  # the default: every trained model has traces
    det = train_detector(toy_train, classes=["door"], options=fast_options,
                         progress=False, rng=0, n_jobs=1)
    assert all(m.rejection is not None and m.rejection.shape == (m.trees.n_weak,)
               for m in det.models)
    assert det.metadata["rejection"]["models"][0]["bags"] > 0
    path = det.save(tmp_path / "m")
    again = load_detector(path)
    for a, b in zip(det.models, again.models, strict=True):
        np.testing.assert_array_equal(a.rejection, b.rejection)
    img = toy_train[1].image
    assert ([(b.xywh, b.score) for b in det.detect(img)]
            == [(b.xywh, b.score) for b in again.detect(img)])
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["m0_rejection"] = arrays["m0_rejection"][:-1]
    np.savez(path, **arrays)
    with pytest.raises(WorkbenchError, match="rejection trace has shape"):
        load_detector(path)


def test_calibrate_cascade_fits_a_trained_detector_and_keeps_its_trees(toy_detector, toy_train):
    from workbench.acf import calibrate_cascade
    from workbench.acf.evaluate import evaluate_detector

    plain = replace(toy_detector, models=[replace(m, rejection=None) for m in toy_detector.models],
                    options=replace(toy_detector.options, casc_recall=None))
    det = calibrate_cascade(plain, toy_train, recall=0.9, n_jobs=1)
    assert det.options.casc_recall == 0.9 and det.metadata["rejection"]["data"] == toy_train.name
    for a, b in zip(plain.models, det.models, strict=True):
        assert b.rejection is not None
        np.testing.assert_array_equal(a.trees.hs, b.trees.hs)
    # the trace only lowers the threshold: every box found before is found after
    before = evaluate_detector(plain, toy_train, classes=["door"])["door"]
    after = evaluate_detector(det, toy_train, classes=["door"])["door"]
    assert after.n_det >= before.n_det and max(after.recall) >= max(before.recall)


def test_calibrate_cascade_without_boxes_is_an_error(toy_detector):
    from workbench.acf import calibrate_cascade
    from workbench.annotation import Annotation
    from workbench.datasets.base import ListDataset

    empty = ListDataset([Annotation("a.png", 64, 64)], [np.zeros((64, 64, 3), np.uint8)],
                        name="empty")
    with pytest.raises(WorkbenchError, match="no boxes of"):
        calibrate_cascade(toy_detector, empty)


def test_model_files_from_before_the_option_load_without_a_trace(toy_detector, tmp_path):
    import json

    plain = replace(toy_detector, models=[replace(m, rejection=None) for m in toy_detector.models])
    path = plain.save(tmp_path / "old")
    meta = json.loads((tmp_path / "old.json").read_text())
    del meta["options"]["casc_recall"]
    (tmp_path / "old.json").write_text(json.dumps(meta))
    det = load_detector(path)
    assert det.options.casc_recall is None and all(m.rejection is None for m in det.models)
