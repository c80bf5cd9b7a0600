"""Hedau's re-estimation pass and the per-face mean scorer features."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.layout import recover
from workbench.layout.model_io import load_model, save_model
from workbench.layout.options import LayoutOptions
from workbench.layout.recover import (
    box_label_map_small,
    layout_region_features,
    reestimated_confidences,
)
from workbench.layout.scoring import GRID_CHANNELS, expand_features, n_features


def test_expanded_features_are_per_face_means():
    rng = np.random.default_rng(0)
    raw = rng.random((7, n_features()))
    k = len(GRID_CHANNELS)
    raw[3, 2 * k] = 0.0  # face 2 (middle) absent in candidate 3
    e = expand_features(raw)
    assert e.shape == (7, n_features() + 5 * 11)
    np.testing.assert_array_equal(e[:, :n_features()], raw)
    for j in range(5):
        block = e[:, n_features() + 11 * j:n_features() + 11 * (j + 1)]
        area = raw[:, j * k]
        ok = area > 0
        np.testing.assert_allclose(block[ok, :6], raw[ok, j * k + 1:j * k + 7] / area[ok, None])
        np.testing.assert_allclose(block[ok, 6:10],
                                   0.1 * raw[ok, j * k + 7:j * k + 11] / area[ok, None])
        np.testing.assert_array_equal(block[:, 10], ok.astype(float))
        assert np.all(block[~ok] == 0.0)
    np.testing.assert_array_equal(expand_features(raw, 0), raw)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 12), st.integers(2, 20), st.integers(2, 20), st.integers(0, 2**31))
def test_layout_region_features_are_face_shares(r, h, w, seed):
    rng = np.random.default_rng(seed)
    seg = rng.integers(0, r, (h, w))
    seg[0, 0] = r - 1
    box = rng.integers(1, 6, (h, w)).astype(np.uint8)
    f = layout_region_features(seg, box)
    assert f.shape == (r, 5)
    for i in range(r):
        m = seg == i
        if m.any():
            ref = np.array([(box[m] == c).mean() for c in range(1, 6)])
            np.testing.assert_allclose(f[i], ref)
        else:
            assert np.all(f[i] == 0)


def test_model_with_reestimation_round_trips(room_model, tmp_path):
    assert room_model.surface2 is not None and room_model.scorer2 is not None
    p = save_model(room_model, tmp_path / "m.npz")
    m = load_model(p)
    x = np.random.default_rng(1).normal(size=(9, n_features()))
    np.testing.assert_array_equal(m.scorer2.score(x), room_model.scorer2.score(x))
    assert m.scorer.feature_set == room_model.scorer.feature_set
    xr = np.random.default_rng(2).normal(size=(5, room_model.surface2.feature.max() + 1))
    np.testing.assert_array_equal(m.surface2.predict_proba(xr),
                                  room_model.surface2.predict_proba(xr))


def test_single_pass_model_files_still_load(room_model, tmp_path):
    """A model file from before this stage (no scorer2, no feature_set) loads as single-pass."""
    p = save_model(room_model, tmp_path / "m.npz")
    with np.load(p, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if not k.startswith(("surface2_", "scorer2_"))
                  and k != "scorer_feature_set"}
    w = room_model.scorer.weights[:n_features()]
    arrays.update(scorer_weights=w, scorer_mean=np.zeros(n_features()),
                  scorer_std=np.ones(n_features()))
    np.savez(p, **arrays)
    m = load_model(p)
    assert m.surface2 is None and m.scorer2 is None and m.scorer.feature_set == 0
    x = np.random.default_rng(3).normal(size=(4, n_features()))
    np.testing.assert_allclose(m.scorer.score(x), x @ w)


def test_recover_runs_the_reestimation_pass_and_can_skip_it(room_model, room_samples):
    image = room_samples[7][1]
    on = dataclasses.replace(room_model.options, reestimate=True)
    r = recover(image, model=room_model, options=on)
    assert r.found and "reestimate_surface" in r.timings and r.first_pass is not None
    r0 = recover(image, model=room_model)  # default: off
    assert r0.found and "reestimate_surface" not in r0.timings and r0.first_pass is None
    # the first pass does not depend on the switch
    assert r0.vp_image.tolist() == r.vp_image.tolist()
    np.testing.assert_allclose(r.first_pass, r0.best.params)


def test_reestimated_confidences_follow_the_box(room_model, room_samples):
    """With layout features, the trees' confidences agree with the given box more often."""
    from workbench.layout.lines import detect_lines
    from workbench.layout.recover import surface_confidences
    from workbench.layout.surface import prepare_surface_context, region_features
    from workbench.layout.vanishing import estimate_vanishing_points

    image = room_samples[7][1]
    h, w = image.shape[:2]
    opts = LayoutOptions()
    segs = detect_lines(image, options=opts.lines)
    vps = estimate_vanishing_points(segs.segments, (h, w), options=opts.vanishing)
    ctx = prepare_surface_context(image, segs.segments, vps.membership, vps.vp_image)
    rx = [region_features(ctx, s) for s in ctx.segmentations]
    r = recover(image, model=room_model, options=dataclasses.replace(opts, reestimate=False))
    box = box_label_map_small(ctx, vps.vp_image, r.best.params)
    c1 = surface_confidences(ctx, room_model, rx)
    c2 = reestimated_confidences(ctx, room_model, vps.vp_image, r.best.params, rx)
    np.testing.assert_allclose(c2.sum(-1), 1.0, atol=1e-5)
    agree1 = np.mean(c1[..., :5].argmax(-1) + 1 == box)
    agree2 = np.mean(c2[..., :5].argmax(-1) + 1 == box)
    assert agree2 >= agree1 - 0.02, (agree1, agree2)
