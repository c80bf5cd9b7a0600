"""Trees of any depth (``AcfOptions.tree_depth``): training, leaves, the scan, model files.

Depth 2 keeps its own trainer and breadth-first scan; the other depths share a
level-by-level trainer and a depth-first scan, checked here against brute force
(every window's features through ``BoostedTrees.scores``) and, on depth-2 trees,
against the breadth-first kernel bit for bit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf import AcfOptions, evaluate_detector, load_detector, train_detector
from workbench.acf._kernels import scan_level_models, scan_level_models_deep, window_features
from workbench.acf.boosting import BoostedTrees, train_boosted
from workbench.acf.detect import ShapeModel, _pack_models, scan_pyramid_models
from workbench.acf.pyramid import chns_pyramid
from workbench.acf.shapes import ShapeSpec
from workbench.acf.toy import toy_dataset
from workbench.acf.trees import (
    _train_deep,
    _train_depth2,
    fit_quantizer,
    train_tree,
    tree_depth,
    tree_leaves,
)
from workbench.errors import WorkbenchError


def _random_model(rng, spec, n_trees, n_channels, depth, shrink=4, bias=0.0):
    mh, mw = spec.model_ds_pad[0] // shrink, spec.model_ds_pad[1] // shrink
    n_nodes = 2 ** depth - 1
    fids = rng.integers(0, n_channels * mh * mw, (n_trees, n_nodes)).astype(np.int32)
    thrs = rng.uniform(0.0, 0.4, (n_trees, n_nodes)).astype(np.float32)
    thrs[rng.random(thrs.shape) < 0.1] = np.inf  # nodes that do not split
    hs = (rng.uniform(-1, 1, (n_trees, n_nodes + 1)) + bias).astype(np.float32)
    return ShapeModel(spec, BoostedTrees(fids, thrs, hs, np.zeros(n_trees)))


def _image(rng, h, w):
    import cv2

    base = rng.integers(0, 256, (max(2, h // 8), max(2, w // 8), 3), dtype=np.uint8)
    img = cv2.resize(base, (w, h), interpolation=cv2.INTER_CUBIC).astype(np.int16)
    img += rng.integers(-20, 21, img.shape).astype(np.int16)
    return np.clip(img, 0, 255).astype(np.uint8)


# ---------------------------------------------------------------- training


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**16), depth=st.integers(1, 5),
       frac=st.sampled_from([1.0, 0.5, 0.2]))
def test_training_leaves_are_the_leaves_of_the_stored_tree(seed, depth, frac):
    r = np.random.default_rng(seed)
    x = r.normal(0, 1, (300, 12)).astype(np.float32)
    y = (x[:, 0] + 0.5 * x[:, 3] * x[:, 5] + r.normal(0, 0.5, 300)) > 0
    q = fit_quantizer(x)
    w = np.full(300, 1 / 300)
    fids, thrs, hs, leaf = train_tree(q(x), w, y, q, depth=depth, frac_ftrs=frac,
                                      rng=np.random.default_rng(seed))
    assert fids.shape == thrs.shape == (2 ** depth - 1,) and hs.shape == (2 ** depth,)
    assert np.all(np.abs(hs) <= 4)
    np.testing.assert_array_equal(tree_leaves(x, fids[None], thrs[None])[:, 0], leaf)


def test_a_depth_3_tree_learns_a_three_way_conjunction_that_depth_2_cannot():
    r = np.random.default_rng(0)
    x = r.integers(0, 10, (2000, 6)).astype(np.float32)  # levels in separate bins
    y = (x[:, 1] > 2) & (x[:, 2] > 2) & (x[:, 4] > 2)
    q = fit_quantizer(x)
    w = np.where(y, 0.5 / y.sum(), 0.5 / (~y).sum())
    errors = {}
    for depth in (2, 3):
        _, _, hs, leaf = train_tree(q(x), w, y, q, depth=depth)
        errors[depth] = int(((hs[leaf] > 0) != y).sum())
    assert errors[3] == 0
    assert errors[2] > 50


def test_level_by_level_trainer_at_depth_2_equals_the_depth_2_trainer():
    r = np.random.default_rng(4)
    x = r.normal(0, 1, (500, 20)).astype(np.float32)
    y = (x[:, 2] - x[:, 7] + r.normal(0, 1, 500)) > 0
    q = fit_quantizer(x)
    w = r.random(500)
    w /= w.sum()
    for frac in (1.0, 0.25):
        a = _train_depth2(q(x), w, y, q, frac, np.random.default_rng(1))
        b = _train_deep(q(x), w, y, q, 2, frac, np.random.default_rng(1), 0.01)
        for u, v in zip(a, b, strict=True):
            np.testing.assert_array_equal(u, v)


def test_pure_and_light_nodes_do_not_split():
    x = np.arange(40, dtype=np.float32)[:, None]
    y = x[:, 0] >= 20  # the root split makes both children pure
    q = fit_quantizer(x)
    fids, thrs, hs, leaf = train_tree(q(x), np.full(40, 1 / 40), y, q, depth=3)
    assert np.isfinite(thrs[0]) and np.all(np.isinf(thrs[1:]))
    assert set(leaf[~y]) == {0} and set(leaf[y]) == {4}
    # a node under 1 % of the weight, below the second level, stays a leaf
    x = np.r_[np.zeros(995), np.arange(5) + 10.0].astype(np.float32)[:, None]
    x = np.c_[x, np.random.default_rng(0).random(1000).astype(np.float32)]
    y = np.r_[np.zeros(995, bool), np.array([1, 0, 1, 0, 1], bool)]
    q = fit_quantizer(x)
    w = np.full(1000, 1e-3)
    _, thrs, _, _ = train_tree(q(x), w, y, q, depth=4, min_weight=0.01)
    assert np.all(np.isinf(thrs[7:]))


def test_boosting_deeper_trees_fits_an_interaction_with_fewer_trees():
    r = np.random.default_rng(2)
    x = r.normal(0, 1, (3000, 8)).astype(np.float32)
    y = (x[:, 0] > 0) ^ (x[:, 1] > 0) ^ (x[:, 2] > 0)  # 3-way parity: depth 3
    pos, neg = x[y], x[~y]
    loss = {d: train_boosted(pos, neg, n_weak=16, depth=d, frac_ftrs=1.0).losses[-1]
            for d in (2, 4)}
    assert loss[4] < 0.75 * loss[2]  # measured 0.56 against 0.95
    clf = train_boosted(pos, neg, n_weak=16, depth=4, frac_ftrs=1.0)
    assert clf.depth == 4 and clf.fids.shape == (16, 15) and clf.hs.shape == (16, 16)


def test_tree_depth_of_incomplete_arrays_is_an_error():
    assert tree_depth(np.zeros((0, 1))) == 1
    with pytest.raises(ValueError, match="complete binary tree"):
        tree_depth(np.zeros((2, 4)))


# ---------------------------------------------------------------- the scan


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**16), depth=st.integers(1, 5),
       bias=st.sampled_from([-0.3, 0.0, 0.6, 3.0]), step=st.sampled_from([1, 2]))
def test_depth_first_scan_equals_brute_force_scores_and_cascade(seed, depth, bias, step):
    rng = np.random.default_rng(seed)
    pyr = chns_pyramid(_image(rng, 64, 96), min_ds=(16, 12), pad=(8, 4))
    specs = [ShapeSpec("a", 0.75, (16, 12), (24, 16)), ShapeSpec("b", 0.4, (32, 12), (40, 20))]
    models = [_random_model(rng, s, 6 + 3 * k, 10, depth, bias=bias)
              for k, s in enumerate(specs)]
    fc, fr, fq, thrs, hs, rej, t_start, mh, mw = _pack_models(models, 4, -1.0)
    chns = np.ascontiguousarray(pyr.data[0], np.float32)
    mods, rows, cols, sc = scan_level_models_deep(chns, fc, fr, fq, thrs, hs, rej, t_start,
                                                  mh, mw, step)
    for k, m in enumerate(models):
        r_all, c_all = np.meshgrid(np.arange(0, chns.shape[1] - mh[k] + 1, step),
                                   np.arange(0, chns.shape[2] - mw[k] + 1, step),
                                   indexing="ij")
        r_all, c_all = r_all.ravel(), c_all.ravel()
        x = window_features(chns, r_all, c_all, mh[k], mw[k])
        running = np.cumsum(m.trees.leaf_values(x), axis=1, dtype=np.float32)
        alive = np.all(running > np.float32(-1.0), axis=1)
        sel = mods == k
        np.testing.assert_array_equal(rows[sel], r_all[alive])
        np.testing.assert_array_equal(cols[sel], c_all[alive])
        np.testing.assert_allclose(sc[sel], running[alive, -1], rtol=1e-5, atol=1e-5)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**16), bias=st.sampled_from([-0.3, 0.6, 3.0]))
def test_depth_first_scan_equals_the_breadth_first_kernel_on_depth_2_trees(seed, bias):
    rng = np.random.default_rng(seed)
    pyr = chns_pyramid(_image(rng, 64, 96), min_ds=(16, 12), pad=(8, 4))
    specs = [ShapeSpec("a", 0.75, (16, 12), (24, 16)), ShapeSpec("b", 0.4, (32, 12), (40, 20))]
    models = [_random_model(rng, s, 30, 10, 2, bias=bias) for s in specs]
    packed = _pack_models(models, 4, -1.0)
    for chns in pyr.data[::4]:
        chns = np.ascontiguousarray(chns, np.float32)
        a = scan_level_models(chns, *packed, 1)
        b = scan_level_models_deep(chns, *packed, 1)
        for u, v in zip(a, b, strict=True):
            np.testing.assert_array_equal(u, v)


def test_models_of_different_depths_scan_as_each_alone():
    rng = np.random.default_rng(3)
    pyr = chns_pyramid(_image(rng, 64, 96), min_ds=(16, 12), pad=(8, 4))
    spec = ShapeSpec("a", 0.75, (16, 12), (24, 16))
    models = [_random_model(rng, spec, 10, 10, d, bias=0.6) for d in (2, 4, 2, 3)]
    together = scan_pyramid_models(pyr, models, stride=4, casc_thr=-1.0)
    for m, got in zip(models, together, strict=True):
        alone = scan_pyramid_models(pyr, [m], stride=4, casc_thr=-1.0)[0]
        for u, v in zip(got, alone, strict=True):
            np.testing.assert_array_equal(u, v)


# ---------------------------------------------------------------- detector and files


@pytest.fixture(scope="module")
def deep_detector():
    opts = AcfOptions(n_weak=(8, 32), n_neg=400, n_acc_neg=800, n_jitter=1, tree_depth=3)
    train = toy_dataset(40, classes=("door",), rng=0)
    return train_detector(train, classes=["door"], options=opts, progress=False, rng=0,
                          n_jobs=1)


def test_a_depth_3_detector_trains_finds_doors_and_round_trips(deep_detector, tmp_path):
    m = deep_detector.models[0]
    assert m.trees.fids.shape[1] == 7 and m.trees.hs.shape[1] == 8
    test = toy_dataset(20, classes=("door",), rng=7)
    assert evaluate_detector(deep_detector, test)["door"].ap_voc > 0.5
    again = load_detector(deep_detector.save(tmp_path / "deep"))
    assert again.options.tree_depth == 3
    img = test[0].image
    assert ([(b.xywh, b.score) for b in deep_detector.detect(img)]
            == [(b.xywh, b.score) for b in again.detect(img)])


def test_model_file_with_incomplete_trees_is_an_error(deep_detector, tmp_path):
    path = deep_detector.save(tmp_path / "deep")
    arrays = dict(np.load(path))
    arrays["m0_fids"] = arrays["m0_fids"][:, :6]
    arrays["m0_thrs"] = arrays["m0_thrs"][:, :6]
    np.savez(path, **arrays)
    with pytest.raises(WorkbenchError, match="complete trees") as err:
        load_detector(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("depth", [0, 7])
def test_tree_depth_out_of_range_is_an_error(depth):
    with pytest.raises(WorkbenchError, match="tree_depth must be in 1..6"):
        AcfOptions(tree_depth=depth)


def test_tree_depth_is_stored_in_the_model_metadata(deep_detector, tmp_path):
    path = deep_detector.save(tmp_path / "deep")
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["options"]["tree_depth"] == 3
