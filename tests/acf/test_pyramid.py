import cv2
import numpy as np
import pytest

from workbench.acf.options import PyramidOptions
from workbench.acf.pyramid import chns_pyramid, estimate_lambdas, pyramid_scales
from workbench.errors import WorkbenchError


def _natural(h=192, w=256, seed=0):
    r = np.random.default_rng(seed)
    img = cv2.resize(r.integers(0, 255, (h // 8, w // 8, 3), dtype=np.uint8), (w, h),
                     interpolation=cv2.INTER_CUBIC)
    for _ in range(20):
        x, y = int(r.integers(0, w - 20)), int(r.integers(0, h - 20))
        cv2.rectangle(img, (x, y), (x + int(r.integers(5, 60)), y + int(r.integers(5, 60))),
                      r.integers(0, 255, 3).tolist(), 2)
    return img


def test_scales_halve_every_octave_and_sizes_are_multiples_of_shrink():
    s, shw = pyramid_scales((480, 640), (96, 48), shrink=4, n_per_oct=8)
    assert s[0] == 1.0 and s[8] == pytest.approx(0.5) and s[16] == pytest.approx(0.25)
    sizes = shw * np.array([480, 640])
    np.testing.assert_allclose(sizes % 4, 0, atol=1e-9)
    assert (sizes[-1] >= [96, 48]).all()


def test_approximated_levels_are_close_to_exact_ones():
    img = _natural()
    approx = chns_pyramid(img, min_ds=(32, 32), options=PyramidOptions(lambdas=(0, .11, .11, 0)))
    exact = chns_pyramid(img, min_ds=(32, 32), options=PyramidOptions(n_approx=0))
    assert approx.exact.sum() < exact.exact.sum() == len(exact.data)
    for a, e, is_exact in zip(approx.data, exact.data, approx.exact, strict=True):
        assert a.shape == e.shape
        if is_exact:
            np.testing.assert_allclose(a, e, rtol=1e-5, atol=1e-6)
        else:  # same means within 15 %, channel by channel
            ma, me = a.reshape(10, -1).mean(1), e.reshape(10, -1).mean(1)
            assert np.all(np.abs(ma - me) <= 0.15 * me + 1e-3)


def test_padding_replicates_colour_and_zeroes_gradients():
    img = _natural(64, 64)
    p = chns_pyramid(img, min_ds=(32, 32), pad=(8, 4))
    assert p.pad == (2, 1)
    d = p.data[0]
    assert d.shape == (10, 16 + 4, 16 + 2)
    np.testing.assert_allclose(d[0, 0, 1:-1], d[0, 2, 1:-1])
    assert np.all(d[3:, 0] == 0)


def test_lambdas_fitted_on_images_are_near_the_papers():
    lam = estimate_lambdas([_natural(seed=k) for k in range(3)])
    assert abs(lam[0]) < 0.05  # colour does not change with scale
    assert 0.0 < lam[1] < 0.5 and 0.0 < lam[2] < 0.5


def test_image_smaller_than_model_is_an_error():
    with pytest.raises(WorkbenchError, match="smaller than the model window"):
        chns_pyramid(np.zeros((20, 20, 3), np.uint8), min_ds=(40, 20))
