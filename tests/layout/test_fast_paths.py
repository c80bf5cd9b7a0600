"""The fast paths of the layout stage give the reference implementations' values bit for bit."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from skimage.filters import gaussian
from skimage.segmentation import felzenszwalb
from skimage.util import img_as_float64

from workbench.layout._kernels import _wrap
from workbench.layout.surface import _group_percentiles, felzenszwalb_scales
from workbench.layout.vanishing import _hypothesis_support, _support, segment_vp_sines


def _blobs(seed: int, h: int = 48, w: int = 64) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 3), np.uint8)
    for _ in range(6):
        y, x = rng.integers(0, h), rng.integers(0, w)
        img[y:y + rng.integers(5, 25), x:x + rng.integers(5, 25)] = rng.integers(0, 255, 3)
    return np.clip(img + rng.integers(0, 30, img.shape), 0, 255).astype(np.uint8)


def test_felzenszwalb_scales_equal_skimage():
    for seed in range(4):
        img = _blobs(seed)
        smooth = gaussian(img_as_float64(img), sigma=[0.8, 0.8, 0], mode="reflect",
                          channel_axis=-1)
        got = felzenszwalb_scales(smooth, (5.0, 40.0, 400.0), 6)
        for s, g in zip((5.0, 40.0, 400.0), got):
            ref = felzenszwalb(img, scale=s, sigma=0.8, min_size=6)
            np.testing.assert_array_equal(g, ref)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 20), st.integers(1, 300), st.integers(0, 2**31), st.booleans())
def test_group_percentiles_equal_numpy(r, n_pix, seed, ties):
    rng = np.random.default_rng(seed)
    lab = rng.integers(0, r, n_pix)
    v = rng.random(n_pix).astype(np.float32).astype(np.float64)
    if ties:
        v = np.round(v * 4) / 4
    n = np.bincount(lab, minlength=r).astype(np.int64)
    p10, p90 = _group_percentiles(lab, v, n, (10, 90))
    for i in range(r):
        if n[i]:
            ref = np.percentile(v[lab == i], [10, 90])
            assert p10[i] == ref[0] and p90[i] == ref[1]
        else:
            assert p10[i] == 0.0 and p90[i] == 0.0


def test_hypothesis_support_equals_numpy():
    rng = np.random.default_rng(3)
    segs = rng.random((120, 4)) * 600
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    hv = rng.normal(size=(300, 3, 3)) * np.array([300.0, 300.0, 1.0])
    hv[::7, :, 2] = 0.0  # points at infinity
    hv[::5, 0] = [0.0, 0.0, 0.0]  # degenerate: sine 1 by convention
    thr = float(np.sin(np.deg2rad(2.5)))
    ref = _support(segment_vp_sines(segs, hv), lengths, thr)
    np.testing.assert_array_equal(_hypothesis_support(segs, hv, lengths, thr), ref)


@settings(max_examples=200, deadline=None)
@given(st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi))
def test_wrap_equals_python_mod(a, b):
    two_pi = 2.0 * np.pi
    x = a - b
    assert _wrap(x, two_pi) == x % two_pi
    assert _wrap(two_pi, two_pi) == two_pi % two_pi


def test_region_sums_equal_bincount():
    from workbench.layout._kernels import region_sums_kernel

    rng = np.random.default_rng(5)
    lab = rng.integers(0, 17, 5000)
    pix = rng.normal(size=(5000, 6)).astype(np.float32)
    got = region_sums_kernel(lab, pix, 20)
    p64 = pix.astype(np.float64)
    ref = np.stack([np.bincount(lab, p64[:, j], minlength=20) for j in range(6)], 1)
    np.testing.assert_array_equal(got, ref)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 9), st.integers(1, 9), st.integers(1, 7), st.integers(0, 2**31),
       st.booleans())
def test_argmax_kernel_equals_numpy(h, w, k, seed, ties):
    from workbench.layout._kernels import argmax_last_kernel

    a = np.random.default_rng(seed).random((h, w, k)).astype(np.float32)
    if ties:
        a = np.round(a * 2) / 2
    np.testing.assert_array_equal(argmax_last_kernel(a), a.argmax(-1))


def test_felzenszwalb_scales_equal_skimage_at_working_size():
    """Path halving in the union-find changes no merge at the surface stage's size."""
    img = np.concatenate([_blobs(s, 72, 96) for s in (7, 8)], axis=0)  # 144 x 96
    img = np.concatenate([img, _blobs(9, 144, 96)], axis=1)  # 144 x 192
    smooth = gaussian(img_as_float64(img), sigma=[0.8, 0.8, 0], mode="reflect",
                      channel_axis=-1)
    scales = (40.0, 120.0, 400.0)
    for s, g in zip(scales, felzenszwalb_scales(smooth, scales, 55)):
        np.testing.assert_array_equal(g, felzenszwalb(img, scale=s, sigma=0.8, min_size=55))


def test_hypothesis_support_equals_numpy_near_the_threshold():
    """VPs placed where segments' sines sit at, just under and just over the threshold."""
    rng = np.random.default_rng(11)
    segs = rng.random((150, 4)) * 600
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    thr = float(np.sin(np.deg2rad(2.5)))
    mid = 0.5 * (segs[:, :2] + segs[:, 2:])
    d = (segs[:, 2:] - segs[:, :2]) / lengths[:, None]
    hv = np.empty((300, 3, 3))
    for h in range(300):
        for k in range(3):
            i = rng.integers(0, 150)
            ang = np.arcsin(thr) * rng.choice([1 - 1e-9, 1.0, 1 + 1e-9, 0.5, 2.0])
            c, s = np.cos(ang), np.sin(ang)
            u = np.array([c * d[i, 0] - s * d[i, 1], s * d[i, 0] + c * d[i, 1]])
            hv[h, k] = [*(mid[i] + rng.uniform(50, 5000) * u), 1.0]
    ref = _support(segment_vp_sines(segs, hv), lengths, thr)
    np.testing.assert_array_equal(_hypothesis_support(segs, hv, lengths, thr), ref)
