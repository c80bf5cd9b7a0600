"""The fast paths of the detector give the bytes of the slow paths they replaced.

Reference copies of the implementations before the speed-up (December 2026) are
kept here: channels aggregated from the full-resolution (H, W, C) stack, the
pyramid resampled and padded channel by channel, the depth-first window scan of
``scan_level`` (still in ``_kernels``), numpy quantisation and per-feature
histograms. Every comparison is exact (``array_equal``), not approximate.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf import load_detector
from workbench.acf._kernels import scan_level
from workbench.acf.boosting import BoostedTrees
from workbench.acf.channels import (
    _grad_kernel,
    aggregate,
    channel_types,
    compute_channels,
    conv_tri,
    rgb_to_luv,
)
from workbench.acf.detect import ShapeModel, scan_pyramid, scan_pyramid_models
from workbench.acf.options import ChannelOptions, PyramidOptions
from workbench.acf.pyramid import DEFAULT_LAMBDAS, chns_pyramid, pyramid_scales
from workbench.acf.shapes import ShapeSpec
from workbench.acf.trees import _histograms, fit_quantizer

# ---------------------------------------------------------------- reference copies


def ref_compute_channels(image, options, extra=None):
    """``compute_channels`` before the speed-up: the full (H, W, C) stack, aggregated."""
    luv = conv_tri(rgb_to_luv(image), options.smooth)
    mag, _, _, bins = _grad_kernel(luv, options.n_orients)
    if options.norm_rad > 0:
        mag = mag / (conv_tri(mag, options.norm_rad) + np.float32(options.norm_const))
    hist = np.zeros(mag.shape + (options.n_orients,), np.float32)
    np.put_along_axis(hist, bins.astype(np.intp)[..., None], mag[..., None], axis=2)
    parts = [luv, mag[..., None], hist]
    if extra is not None:
        parts.append(np.asarray(extra, np.float32).reshape(image.shape[:2] + (-1,)))
    full = np.concatenate(parts, axis=2)
    return np.ascontiguousarray(aggregate(full, options.shrink).transpose(2, 0, 1))


def ref_pyramid(image, min_ds, pad, copts, popts, extra=None):
    """``chns_pyramid`` before the speed-up: resampled and padded channel by channel."""
    h, w = image.shape[:2]
    sh = copts.shrink
    n_extra = 0 if extra is None else extra.shape[2]
    types = channel_types(copts, n_extra)
    lam = np.asarray(popts.lambdas if popts.lambdas is not None else DEFAULT_LAMBDAS)[types]
    scales, scaleshw = pyramid_scales((h, w), min_ds, shrink=sh, n_per_oct=popts.n_per_oct,
                                      n_oct_up=popts.n_oct_up)
    n = len(scales)
    exact_idx = np.arange(0, n, popts.n_approx + 1)
    if popts.n_oct_up > 0 and popts.n_approx > 0:
        exact_idx = np.union1d(exact_idx, [popts.n_oct_up * popts.n_per_oct])
        exact_idx = exact_idx[exact_idx < n]
    data = [None] * n
    for i in exact_idx:
        hs, ws = int(round(scaleshw[i, 0] * h)), int(round(scaleshw[i, 1] * w))
        im_s = image if (hs, ws) == (h, w) else cv2.resize(
            image, (ws, hs), interpolation=cv2.INTER_AREA if hs < h else cv2.INTER_LINEAR)
        ex_s = None
        if extra is not None:
            ex_s = extra if (hs, ws) == (h, w) else cv2.resize(extra, (ws, hs))
        data[i] = ref_compute_channels(im_s, copts, ex_s)
    for i in range(n):
        if data[i] is not None:
            continue
        ref = exact_idx[np.argmin(np.abs(exact_idx - i))]
        ch = int(round(scaleshw[i, 0] * h)) // sh
        cw = int(round(scaleshw[i, 1] * w)) // sh
        src = data[ref]
        interp = cv2.INTER_AREA if ch < src.shape[1] else cv2.INTER_LINEAR
        res = np.stack([cv2.resize(src[k], (cw, ch), interpolation=interp)
                        for k in range(len(src))])
        data[i] = res * ((scales[i] / scales[ref]) ** (-lam)).astype(np.float32)[:, None, None]
    py, px = int(np.ceil(pad[0] / sh)), int(np.ceil(pad[1] / sh))
    out = []
    for d in data:
        if popts.smooth > 0:
            d = conv_tri(np.ascontiguousarray(d.transpose(1, 2, 0)), popts.smooth)
            d = d.reshape(d.shape[0], d.shape[1], -1).transpose(2, 0, 1)
        c, hh, ww = d.shape
        o = np.zeros((c, hh + 2 * py, ww + 2 * px), np.float32)
        for k in range(c):
            if types[k] in (0, 3):
                o[k] = cv2.copyMakeBorder(np.ascontiguousarray(d[k]), py, py, px, px,
                                          cv2.BORDER_REPLICATE)
            else:
                o[k, py:py + hh, px:px + ww] = d[k]
        out.append(o)
    return out


def ref_scan(pyr, model, casc_thr):
    """Depth-first ``scan_level`` over every level -> (level, row, col), scores."""
    sh = pyr.shrink
    mh, mw = model.spec.model_ds_pad[0] // sh, model.spec.model_ds_pad[1] // sh
    where, scores = [], []
    for lev, chns in enumerate(pyr.data):
        r, c, s = scan_level(chns, model.trees.fids, model.trees.thrs, model.trees.hs,
                             mh, mw, 1, casc_thr)
        where.append(np.stack([np.full(len(s), lev), r, c], axis=1))
        scores.append(s)
    return np.concatenate(where), np.concatenate(scores)


# ---------------------------------------------------------------- helpers


def _image(rng, h, w):
    """Smooth blobs plus noise: edges of every orientation, flat areas, saturation."""
    base = rng.integers(0, 256, (max(2, h // 8), max(2, w // 8), 3), dtype=np.uint8)
    img = cv2.resize(base, (w, h), interpolation=cv2.INTER_CUBIC).astype(np.int16)
    img += rng.integers(-20, 21, img.shape).astype(np.int16)
    return np.clip(img, 0, 255).astype(np.uint8)


def _random_model(rng, spec, n_trees, n_channels, shrink=4, bias=0.0):
    mh, mw = spec.model_ds_pad[0] // shrink, spec.model_ds_pad[1] // shrink
    fids = rng.integers(0, n_channels * mh * mw, (n_trees, 3)).astype(np.int32)
    thrs = rng.uniform(0.0, 0.4, (n_trees, 3)).astype(np.float32)
    hs = (rng.uniform(-1, 1, (n_trees, 4)) + bias).astype(np.float32)
    return ShapeModel(spec, BoostedTrees(fids, thrs, hs, np.zeros(n_trees)))


# ---------------------------------------------------------------- channels


@settings(max_examples=25, deadline=None)
@given(h=st.integers(8, 70), w=st.integers(8, 70), seed=st.integers(0, 2**16),
       shrink=st.sampled_from([1, 2, 4, 8]), norm_rad=st.sampled_from([0, 1, 5]),
       n_extra=st.sampled_from([0, 1, 3]))
def test_compute_channels_equals_full_stack_reference(h, w, seed, shrink, norm_rad, n_extra):
    rng = np.random.default_rng(seed)
    h, w = max(h, shrink), max(w, shrink)
    img = _image(rng, h, w)
    extra = rng.random((h, w, n_extra)).astype(np.float32) if n_extra else None
    opts = ChannelOptions(shrink=shrink, norm_rad=norm_rad)
    got = compute_channels(img, options=opts, extra=extra)
    want = ref_compute_channels(img, opts, extra)
    assert got.shape == want.shape
    assert np.array_equal(got, want)


# ---------------------------------------------------------------- pyramid


@pytest.mark.parametrize(("size", "pad", "popts", "n_extra"), [
    ((480, 640), (24, 8), PyramidOptions(lambdas=(0.0004, 0.0711, 0.0711, 0.0)), 0),
    ((120, 160), (0, 0), PyramidOptions(), 0),
    ((97, 131), (10, 6), PyramidOptions(n_oct_up=1, lambdas=(0.0, 0.1, 0.1, 0.0)), 3),
    ((96, 128), (8, 8), PyramidOptions(n_approx=0, smooth=0), 3),
])
def test_pyramid_equals_channel_by_channel_reference(size, pad, popts, n_extra):
    rng = np.random.default_rng(sum(size))
    img = _image(rng, *size)
    extra = rng.random(size + (n_extra,)).astype(np.float32) if n_extra else None
    copts = ChannelOptions()
    got = chns_pyramid(img, min_ds=(16, 12), pad=pad, channel_options=copts, options=popts,
                       extra=extra)
    want = ref_pyramid(img, (16, 12), pad, copts, popts, extra)
    assert len(got.data) == len(want)
    for a, b in zip(got.data, want, strict=True):
        assert a.shape == b.shape and np.array_equal(a, b)


# ---------------------------------------------------------------- window scan


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**16), bias=st.sampled_from([-0.3, 0.0, 0.6, 3.0]),
       n_trees=st.sampled_from([0, 1, 7, 64]))
def test_breadth_first_scan_equals_depth_first(seed, bias, n_trees):
    rng = np.random.default_rng(seed)
    pyr = chns_pyramid(_image(rng, 96, 128), min_ds=(16, 12), pad=(8, 4))
    specs = [ShapeSpec("a", 0.75, (16, 12), (24, 16)), ShapeSpec("b", 0.4, (40, 16), (48, 24)),
             ShapeSpec("a", 2.67, (12, 32), (16, 40))]
    models = [_random_model(rng, s, n_trees + k, 10, bias=bias) for k, s in enumerate(specs)]
    scans = scan_pyramid_models(pyr, models, stride=4, casc_thr=-1.0)
    for m, (boxes, scores, where) in zip(models, scans, strict=True):
        ref_where, ref_scores = ref_scan(pyr, m, -1.0)
        assert np.array_equal(where, ref_where)
        assert scores.dtype == np.float32 and np.array_equal(scores, ref_scores)
        b1, s1, w1 = scan_pyramid(pyr, m, stride=4, casc_thr=-1.0)
        assert np.array_equal(b1, boxes) and np.array_equal(s1, scores)


def test_shipped_model_scans_equal_the_reference_on_a_synthetic_corridor():
    from workbench.datasets import synth

    det = load_detector("fast")
    img = synth.load("doors", n=1, seed=123)[0].image  # 640x480 with doors
    o = det.options
    pyr = det.pyramid(img)
    ref = ref_pyramid(img, det.min_ds, det.pad, o.channels, o.pyramid)
    assert all(np.array_equal(a, b) for a, b in zip(pyr.data, ref, strict=True))
    scans = scan_pyramid_models(pyr, det.models, stride=o.stride, casc_thr=o.casc_thr)
    n = 0
    for m, (_, scores, where) in zip(det.models, scans, strict=True):
        ref_where, ref_scores = ref_scan(pyr, m, o.casc_thr)
        assert np.array_equal(where, ref_where) and np.array_equal(scores, ref_scores)
        n += len(scores)
    assert n > 0  # the comparison saw windows that passed the cascade


# ---------------------------------------------------------------- training kernels


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**16), n=st.integers(1, 300), f=st.integers(1, 40),
       scale=st.sampled_from([1.0, 1e-3, 50.0]))
def test_quantizer_equals_numpy(seed, n, f, scale):
    rng = np.random.default_rng(seed)
    x = (rng.normal(0, scale, (n, f))).astype(np.float32)
    q = fit_quantizer(x[: max(1, n // 2)], n_bins=256)  # values outside the fitted range
    ref = np.floor((x - q.x_min) / q.x_step)
    ref = np.ascontiguousarray(np.clip(ref, 0, 255).astype(np.uint8).T)
    assert np.array_equal(q(x), ref)
    x64 = x.astype(np.float64)  # the numpy path, in float64 as before
    ref64 = np.clip(np.floor((x64 - q.x_min) / q.x_step), 0, 255).astype(np.uint8).T
    assert np.array_equal(q(x64), ref64)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**16), n=st.integers(1, 200), k=st.integers(1, 11))
def test_histograms_equal_ordered_bincount(seed, n, k):
    rng = np.random.default_rng(seed)
    xt = rng.integers(0, 8, (16, n)).astype(np.uint8)  # few bins: many additions per bin
    w = rng.random(n)
    y = rng.random(n) < 0.4
    idx = np.sort(rng.choice(n, max(1, n // 2), replace=False)).astype(np.int64)
    fids = rng.choice(16, k, replace=False).astype(np.int64)
    hp, hn = _histograms(xt, w, y, idx, fids, 8)
    for j, fid in enumerate(fids):
        b = xt[fid, idx]
        sel = y[idx]
        # bincount adds the weights in index order, as the sequential loop did
        assert np.array_equal(hp[j], np.bincount(b[sel], w[idx][sel], minlength=8))
        assert np.array_equal(hn[j], np.bincount(b[~sel], w[idx][~sel], minlength=8))
