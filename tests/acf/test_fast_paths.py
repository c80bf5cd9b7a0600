"""The third session's fast paths give the bytes of the paths they replace.

Each compiled helper is compared with ``array_equal`` against the OpenCV / numpy
computation it stands for: the fused ``convTri`` + padding of the pyramid against
``cv2.sepFilter2D`` + the padding copy, the multi-channel resizes against
single-channel calls, the vectorised gradient kernel against the reference
``_grad_kernel``, the two-phase window scan against the depth-first ``scan_level``
for every ``n_dense`` and stride, and the whole pyramid against the reference of
``test_speed_equivalence`` on random sizes and paddings.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf import load_detector
from workbench.acf._kernels import scan_level_models
from workbench.acf.channels import _grad_kernel, _mag_bins_kernel, conv_tri
from workbench.acf.detect import _pack_models, scan_pyramid_models
from workbench.acf.options import ChannelOptions, PyramidOptions
from workbench.acf.pyramid import (
    _is_tri1,
    _per_channel,
    _place_padded,
    _resize_chunks,
    _smooth_pad,
    chns_pyramid,
)
from workbench.acf.shapes import ShapeSpec
from workbench.errors import WorkbenchError

# the reference copies of test_speed_equivalence.py (test modules are not importable
# by name under --import-mode=importlib)
_spec = importlib.util.spec_from_file_location(
    "_acf_speed_references", Path(__file__).with_name("test_speed_equivalence.py"))
_refs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_refs)
_image, _random_model, ref_pyramid, ref_scan = (_refs._image, _refs._random_model,
                                                _refs.ref_pyramid, _refs.ref_scan)


def _values(rng, shape, kind):
    x = rng.random(shape).astype(np.float32)
    if kind == "scaled":
        x *= np.float32(rng.choice([1e-3, 1.0, 300.0]))
    elif kind == "sparse":  # exact zeros and ties, as in gradient channels
        x[x < 0.6] = 0
        x = np.round(x * 4) / 4
    return np.ascontiguousarray(x, np.float32)


# ---------------------------------------------------------------- smoothing + padding


@settings(max_examples=60, deadline=None)
@given(h=st.integers(1, 50), w=st.integers(1, 50), c=st.sampled_from([1, 3, 10, 13]),
       py=st.integers(0, 5), px=st.integers(0, 5), seed=st.integers(0, 2**16),
       kind=st.sampled_from(["uniform", "scaled", "sparse"]))
def test_smooth_pad_equals_opencv_conv_tri_then_padding(h, w, c, py, px, seed, kind):
    rng = np.random.default_rng(seed)
    level = _values(rng, (c, h, w), kind)
    replicate = rng.random(c) < 0.5
    want = np.empty((c, h + 2 * py, w + 2 * px), np.float32)
    smoothed = conv_tri(np.ascontiguousarray(level.transpose(1, 2, 0)), 1.0).reshape(h, w, c)
    _place_padded(np.ascontiguousarray(smoothed), want, py, px, replicate)
    got = np.full_like(want, np.nan)
    _smooth_pad(level, got, py, px, replicate)
    assert np.array_equal(got, want)


def test_place_padded_replicates_or_zeroes_each_channel():
    level = np.arange(12, dtype=np.float32).reshape(2, 3, 2)  # (h, w, C)
    d = np.full((2, 4, 5), np.nan, np.float32)
    _place_padded(level, d, 1, 1, np.array([True, False]))
    assert np.array_equal(d[0], cv2.copyMakeBorder(np.ascontiguousarray(level[:, :, 0]),
                                                   1, 1, 1, 1, cv2.BORDER_REPLICATE))
    assert np.array_equal(d[1, 1:-1, 1:-1], level[:, :, 1])
    assert d[1].sum() == level[:, :, 1].sum()  # the border is zero


def test_only_the_radius_one_kernel_takes_the_compiled_filter():
    assert _is_tri1(1.0)
    assert not _is_tri1(0.5) and not _is_tri1(2.0) and not _is_tri1(0.0)


# ---------------------------------------------------------------- resizing in chunks


@settings(max_examples=80, deadline=None)
@given(sh=st.integers(2, 90), sw=st.integers(2, 90), fh=st.floats(0.3, 1.9),
       fw=st.floats(0.3, 1.9), cn=st.sampled_from([2, 3, 4]), seed=st.integers(0, 2**16))
def test_multichannel_resize_equals_single_channel_calls_where_claimed(sh, sw, fh, fw, cn,
                                                                       seed):
    dh, dw = max(1, round(sh * fh)), max(1, round(sw * fw))
    if _per_channel((sh, sw), (dh, dw), cn):
        return  # resampled channel by channel by the pyramid
    x = _values(np.random.default_rng(seed), (sh, sw, cn), "scaled")
    interp = cv2.INTER_AREA if dh < sh else cv2.INTER_LINEAR
    got = cv2.resize(x, (dw, dh), interpolation=interp).reshape(dh, dw, cn)
    for k in range(cn):
        one = cv2.resize(np.ascontiguousarray(x[:, :, k]), (dw, dh), interpolation=interp)
        assert np.array_equal(got[:, :, k], one)


def test_resize_chunks_cover_every_channel_once_in_runs_of_at_most_four():
    for n in range(1, 16):
        runs = _resize_chunks(n)
        assert runs[0] == (0, min(3, n))
        assert [a for a, _ in runs[1:]] == [b for _, b in runs[:-1]] and runs[-1][1] == n
        assert all(0 < b - a <= 4 for a, b in runs)


# ---------------------------------------------------------------- gradient kernel


@settings(max_examples=40, deadline=None)
@given(h=st.integers(1, 12), w=st.integers(1, 12), seed=st.integers(0, 2**16),
       kind=st.sampled_from(["uniform", "sparse"]), n_orients=st.sampled_from([1, 4, 6, 9]))
def test_vectorised_gradient_kernel_equals_the_reference_on_tiny_images(h, w, seed, kind,
                                                                        n_orients):
    luv = _values(np.random.default_rng(seed), (h, w, 3), kind)
    mag, bins = _mag_bins_kernel(luv, n_orients)
    ref_mag, _, _, ref_bins = _grad_kernel(luv, n_orients)
    assert np.array_equal(mag, ref_mag) and np.array_equal(bins, ref_bins)


# ---------------------------------------------------------------- pyramid


@settings(max_examples=12, deadline=None)
@given(h=st.integers(40, 130), w=st.integers(40, 130), pad_y=st.integers(0, 12),
       pad_x=st.integers(0, 12), n_oct_up=st.sampled_from([0, 1]),
       n_approx=st.sampled_from([0, 3, 7]), smooth=st.sampled_from([0.0, 1.0, 2.0]),
       n_extra=st.sampled_from([0, 3]), seed=st.integers(0, 2**16))
def test_pyramid_equals_reference_on_random_sizes(h, w, pad_y, pad_x, n_oct_up, n_approx,
                                                   smooth, n_extra, seed):
    rng = np.random.default_rng(seed)
    img = _image(rng, h, w)
    extra = rng.random((h, w, n_extra)).astype(np.float32) if n_extra else None
    popts = PyramidOptions(n_oct_up=n_oct_up, n_approx=n_approx, smooth=smooth,
                           lambdas=(0.01, 0.08, 0.12, 0.0))
    copts = ChannelOptions()
    got = chns_pyramid(img, min_ds=(16, 12), pad=(pad_y, pad_x), channel_options=copts,
                       options=popts, extra=extra)
    want = ref_pyramid(img, (16, 12), (pad_y, pad_x), copts, popts, extra)
    assert len(got.data) == len(want)
    for a, b in zip(got.data, want, strict=True):
        assert a.shape == b.shape and np.array_equal(a, b)


def test_approximation_from_the_finer_scale_only_downsamples():
    img = _image(np.random.default_rng(3), 96, 128)
    near = chns_pyramid(img, min_ds=(16, 16))
    finer = chns_pyramid(img, min_ds=(16, 16), approx_from="finer")
    for i in np.nonzero(near.exact)[0]:
        assert np.array_equal(near.data[i], finer.data[i])
    # scale index 7 is next to the exact scale 8 (nearest) but comes from 0 (finer)
    assert not np.array_equal(near.data[7], finer.data[7])
    assert near.data[7].shape == finer.data[7].shape


def test_unknown_approximation_source_is_an_error():
    with pytest.raises(WorkbenchError, match="approx_from must be"):
        chns_pyramid(np.zeros((64, 64, 3), np.uint8), min_ds=(16, 16), approx_from="up")


# ---------------------------------------------------------------- window scan


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**16), bias=st.sampled_from([-0.3, 0.0, 0.6, 3.0]),
       n_trees=st.sampled_from([1, 2, 5, 40]), n_dense=st.sampled_from([0, 1, 2, 3, 50]),
       step=st.sampled_from([1, 2, 3]))
def test_two_phase_scan_equals_depth_first_for_every_dense_depth_and_step(seed, bias, n_trees,
                                                                           n_dense, step):
    from workbench.acf._kernels import scan_level

    rng = np.random.default_rng(seed)
    pyr = chns_pyramid(_image(rng, 80, 112), min_ds=(16, 12), pad=(8, 4))
    specs = [ShapeSpec("a", 0.75, (16, 12), (24, 16)), ShapeSpec("b", 0.4, (40, 16), (48, 24))]
    models = [_random_model(rng, s, n_trees + k, 10, bias=bias) for k, s in enumerate(specs)]
    fc, fr, fq, thrs, hs, rej, t_start, mh, mw = _pack_models(models, 4, -1.0)
    for chns in pyr.data[::3]:
        mods, rows, cols, sc = scan_level_models(chns, fc, fr, fq, thrs, hs, rej, t_start, mh,
                                                 mw, step, n_dense)
        for k, m in enumerate(models):
            r, c, s = scan_level(chns, m.trees.fids, m.trees.thrs, m.trees.hs, mh[k], mw[k],
                                 step, -1.0)
            sel = mods == k
            assert np.array_equal(rows[sel], r) and np.array_equal(cols[sel], c)
            assert np.array_equal(sc[sel], s)


def test_packed_trees_are_cached_per_model_set_and_refreshed_when_models_change():
    rng = np.random.default_rng(0)
    pyr = chns_pyramid(_image(rng, 96, 128), min_ds=(16, 12), pad=(8, 4))
    spec = ShapeSpec("a", 0.75, (16, 12), (24, 16))
    m1 = _random_model(rng, spec, 20, 10, bias=0.6)
    m2 = _random_model(rng, spec, 20, 10, bias=0.6)
    cache: dict = {}
    for m in (m1, m2, m1):  # a stale entry would return the other model's windows
        got = scan_pyramid_models(pyr, [m], stride=4, casc_thr=-1.0, cache=cache)[0]
        want_where, want_scores = ref_scan(pyr, m, -1.0)
        assert np.array_equal(got[2], want_where) and np.array_equal(got[1], want_scores)


def test_shipped_detector_gives_the_same_boxes_with_and_without_its_cache():
    from workbench.datasets import synth

    det = load_detector()
    img = synth.load("doors", n=1, seed=7)[0].image
    first = det.detect(img)  # fills the cache
    second = det.detect(img)
    fresh = det.with_options().detect(img)  # a copy starts with an empty cache
    key = [(b.x, b.y, b.w, b.h, b.label, b.score) for b in first]
    assert key == [(b.x, b.y, b.w, b.h, b.label, b.score) for b in second]
    assert key == [(b.x, b.y, b.w, b.h, b.label, b.score) for b in fresh]
