import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from workbench.acf.channels import (
    aggregate,
    compute_channels,
    conv_tri,
    gradient_histogram,
    gradient_magnitude,
    rgb_to_luv,
)
from workbench.acf.options import ChannelOptions
from workbench.errors import WorkbenchError


def _reference_conv_tri(img, r):
    # direct 1-D convolution with symmetric ("reflect") padding, rows then columns
    if r <= 1:
        p = 12 / r / (r + 2) - 2
        k = np.array([1, p, 1]) / (2 + p)
    else:
        r = int(round(r))
        k = np.r_[np.arange(1, r + 2), np.arange(r, 0, -1)].astype(float)
        k /= k.sum()
    rad = len(k) // 2
    pad = np.pad(img, rad, mode="symmetric")
    rows = np.array([np.convolve(row, k, mode="valid") for row in pad])
    return np.array([np.convolve(col, k, mode="valid") for col in rows.T]).T


@pytest.mark.parametrize("radius", [0.5, 1.0, 2, 5])
def test_conv_tri_matches_direct_convolution(radius):
    img = np.random.default_rng(0).random((20, 17)).astype(np.float32)
    np.testing.assert_allclose(conv_tri(img, radius), _reference_conv_tri(img, radius),
                               atol=1e-5)


def test_conv_tri_preserves_constant_image():
    np.testing.assert_allclose(conv_tri(np.full((9, 9), 3.0, np.float32), 3), 3.0, rtol=1e-6)


def test_luv_lut_matches_float_conversion_within_quantisation():
    img = np.random.default_rng(1).integers(0, 256, (16, 16, 3), dtype=np.uint8)
    ref = cv2.cvtColor(img.astype(np.float32) / 255, cv2.COLOR_RGB2Luv)
    ref = (ref + np.array([0, 88, 134], np.float32)) / 270
    assert np.abs(rgb_to_luv(img) - ref).max() < 2.5 / 270


def test_gradient_of_a_ramp_is_its_slope_and_horizontal():
    ramp = np.tile(np.arange(8, dtype=np.float32) * 0.1, (6, 1))[..., None].repeat(3, 2)
    m, o = gradient_magnitude(ramp, norm_rad=0)
    np.testing.assert_allclose(m[:, 1:-1], 0.1, rtol=1e-5)
    np.testing.assert_allclose(o[:, 1:-1], 0.0, atol=1e-6)


def test_vertical_edge_orientation_is_pi_over_two():
    img = np.zeros((6, 6, 3), np.float32)
    img[3:] = 1
    m, o = gradient_magnitude(img, norm_rad=0)
    assert m[2, 2] == pytest.approx(0.5)
    assert o[2, 2] == pytest.approx(np.pi / 2, abs=1e-6)


@settings(max_examples=25, deadline=None)
@given(arrays(np.float32, (8, 8), elements=st.floats(0, 5, width=32, allow_nan=False)),
       arrays(np.float32, (8, 8), elements=st.floats(0, 3.0, width=32, allow_nan=False)),
       st.integers(1, 9))
def test_orientation_bins_partition_the_magnitude(mag, orient, n):
    hist = gradient_histogram(mag, orient, n_orients=n)
    np.testing.assert_allclose(hist.sum(axis=2), mag, rtol=1e-6)
    assert ((hist > 0).sum(axis=2) <= 1).all()


def test_aggregate_is_block_mean():
    x = np.random.default_rng(2).random((8, 12, 5)).astype(np.float32)
    ref = x.reshape(2, 4, 3, 4, 5).mean(axis=(1, 3))
    np.testing.assert_allclose(aggregate(x, 4), ref, rtol=1e-5)


def test_compute_channels_shape_and_gray_input():
    gray = np.random.default_rng(3).integers(0, 255, (30, 41), dtype=np.uint8)
    chns = compute_channels(gray)
    assert chns.shape == (10, 7, 10)
    assert chns.dtype == np.float32
    assert np.isfinite(chns).all()


def test_compute_channels_appends_extra_channels():
    img = np.zeros((16, 16, 3), np.uint8)
    extra = np.ones((16, 16, 3), np.float32)
    chns = compute_channels(img, extra=extra)
    assert chns.shape == (13, 4, 4)
    np.testing.assert_allclose(chns[10:], 1.0)


def test_compute_channels_rejects_mismatched_extra():
    with pytest.raises(WorkbenchError, match="extra channels must be 16x16"):
        compute_channels(np.zeros((16, 16, 3), np.uint8), extra=np.zeros((8, 8, 3)))


def test_compute_channels_rejects_tiny_image():
    with pytest.raises(WorkbenchError, match="at least 4 pixels"):
        compute_channels(np.zeros((2, 9, 3), np.uint8))


def test_channel_options_reject_bad_shrink():
    with pytest.raises(WorkbenchError, match="shrink must be"):
        ChannelOptions(shrink=3)
