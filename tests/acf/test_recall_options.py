"""Recall options: window_cover, jitter_shear, min_shape_boxes, casc_margin, NMS max_keep."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf.options import AcfOptions, options_from_dict
from workbench.acf.shapes import shape_specs
from workbench.errors import WorkbenchError


def _squares(sides):
    sides = np.asarray(sides, float)
    return np.stack([sides, sides], axis=1)


def test_cover_lowers_the_window_to_reach_the_small_boxes():
    # 100 square boxes: 5 of side 24, the rest 40..59 px. The 10th percentile is 40
    # (a 40 px window: IoU (24 / 40)^2 = 0.36 with the small ones); the 2 % quantile
    # is 24, so with cover 0.98 the side is 24 / 0.8 = 30 -> a 28 or 32 px window
    sides = np.r_[np.full(5, 24.0), np.linspace(40, 59, 95)]
    old, _ = shape_specs("sign", _squares(sides), n_shapes=1)
    new, _ = shape_specs("sign", _squares(sides), n_shapes=1, cover=0.98)
    assert old[0].model_ds == (40, 40)
    assert new[0].model_ds in ((28, 28), (32, 32))
    assert (24 / new[0].model_ds[0]) ** 2 >= 0.5 > (24 / old[0].model_ds[0]) ** 2


def test_cover_never_raises_the_window_and_keeps_the_clip():
    big = _squares(np.linspace(200, 300, 50))  # doors-like: the 48 px cap holds either way
    assert shape_specs("door", big, n_shapes=1, cover=0.98)[0] == shape_specs(
        "door", big, n_shapes=1)[0]
    tiny = _squares(np.full(50, 9.0))  # under the 20 px floor: clipped, not 11 px windows
    assert shape_specs("text", tiny, n_shapes=1, cover=0.98)[0][0].model_ds == (20, 20)
    fixed = shape_specs("text", tiny, n_shapes=1, cover=0.98, object_training_size=32)[0][0]
    assert fixed.model_ds == (32, 32)  # an explicit size wins


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(20, 200), min_size=20, max_size=200), st.floats(0.8, 0.99))
def test_cover_fraction_of_square_boxes_reach_iou_one_half(sides, cover):
    sides = np.asarray(sides)
    spec = shape_specs("sign", _squares(sides), n_shapes=1, cover=cover, shrink=4)[0][0]
    s = spec.model_ds[0]
    # a box of side b >= 0.8 x the side, windows rounded by 2 px at most: IoU >= 0.53
    reach = np.minimum(sides / s, 1.0) ** 2 >= 0.5
    assert reach.mean() >= cover


def test_aspects_rounded_to_one_window_keep_both_models():
    # aspects 0.95 and 1.05 at side 36 both round to a 36 x 36 window: kept twice
    # (the behaviour of every shipped model; merging them was not measurably better)
    wh = np.array([[35.0, 36.8], [37.0, 35.2]] * 20)
    specs, assign = shape_specs("sign", wh, n_shapes=2, object_training_size=36)
    assert [s.model_ds for s in specs] == [(36, 36), (36, 36)]
    assert sorted(set(assign.tolist())) == [0, 1]


def test_min_per_shape_caps_the_number_of_models():
    r = np.random.default_rng(0)
    a = np.exp(r.uniform(np.log(0.4), np.log(2.3), 63))
    wh = np.stack([40 * np.sqrt(a), 40 / np.sqrt(a)], axis=1)
    assert len(shape_specs("sign", wh)[0]) == 5  # 0.4..2.3 in 1.5x steps
    assert len(shape_specs("sign", wh, min_per_shape=20)[0]) == 3  # 63 // 20
    with pytest.raises(WorkbenchError, match="min_shape_boxes"):
        AcfOptions(min_shape_boxes=0)


def test_window_cover_option_checked_and_old_files_keep_the_old_rule():
    with pytest.raises(WorkbenchError, match="window_cover"):
        AcfOptions(window_cover=1.0)
    assert AcfOptions().window_cover is None  # measured worse on rendered signs
    assert AcfOptions(window_cover=0.98).window_cover == 0.98
    old = AcfOptions().to_dict()
    del old["window_cover"]
    assert options_from_dict(old).window_cover is None
    assert options_from_dict(AcfOptions().to_dict()) == AcfOptions()


def test_shear_maps_the_object_onto_an_inscribed_parallelogram():
    from workbench.acf.shapes import ShapeSpec
    from workbench.acf.train import _shear_window

    spec = ShapeSpec("sign", 1.0, (40, 40), (56, 56))
    img = np.zeros((56, 56, 3), np.uint8)
    img[8:48, 8:48] = 255  # the object fills its window exactly
    out, ex = _shear_window(img, img[..., 0].astype(np.float32), spec, 0.25)
    # shear > 0: the top edge falls by 10 px from the right side to the left one
    assert out[9, 9, 0] < 40 and out[9, 46, 0] > 200  # top-left is background now
    assert out[46, 9, 0] > 200 and out[46, 46, 0] < 40  # bottom-right too
    assert out[28, 28, 0] == 255 and out[2, 28, 0] == 0  # centre kept, context kept
    np.testing.assert_allclose(ex[..., 0], out[..., 0], atol=1)
    neg, _ = _shear_window(img, None, spec, -0.25)
    # the mirrored slant, up to the resampling of the edges
    assert np.mean(neg != out[:, ::-1]) < 0.03
    assert neg[9, 46, 0] < 40 and neg[9, 9, 0] > 200
    with pytest.raises(WorkbenchError, match="jitter_shear"):
        AcfOptions(jitter_shear=-0.1)


def test_casc_margin_lowers_only_the_fitted_traces():
    from workbench.acf.boosting import BoostedTrees
    from workbench.acf.detect import ShapeModel, _pack_models
    from workbench.acf.shapes import ShapeSpec

    spec = ShapeSpec("sign", 1.0, (8, 8), (16, 16))
    trees = BoostedTrees(np.zeros((3, 3), np.int32), np.zeros((3, 3), np.float32),
                         np.zeros((3, 4), np.float32), np.zeros(3))
    traced = ShapeModel(spec, trees, rejection=np.array([-0.5, -2.0, 3.0], np.float32))
    plain = ShapeModel(spec, trees)
    rej = _pack_models([traced, plain], 4, -1.0, 8.0)[5]
    # min(casc_thr, trace - margin) where there is a trace, casc_thr where there is none
    np.testing.assert_array_equal(rej, np.array([-8.5, -10.0, -5.0, -1.0, -1.0, -1.0],
                                                np.float32))
    np.testing.assert_array_equal(_pack_models([traced], 4, -1.0)[5],
                                  np.array([-1.0, -2.0, -1.0], np.float32))
    with pytest.raises(WorkbenchError, match="casc_margin"):
        AcfOptions(casc_margin=-1.0)
    old = AcfOptions().to_dict()
    del old["casc_margin"]
    assert options_from_dict(old).casc_margin == 0.0  # old files keep their figures
    assert AcfOptions().casc_margin == 0.0  # off by default: 2.4x the scan time


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 120), st.integers(1, 40), st.integers(0, 2**16))
def test_nms_max_keep_is_the_head_of_the_full_run(n, k, seed):
    from workbench.acf.detect import nms

    r = np.random.default_rng(seed)
    b = np.c_[r.uniform(0, 200, (n, 2)), r.uniform(5, 60, (n, 2))]
    s = r.random(n)
    np.testing.assert_array_equal(nms(b, s, max_keep=k), nms(b, s)[:k])


def test_rotation_turns_the_patch_about_the_box_and_boxes_the_turned_box():
    from workbench.acf.shapes import ShapeSpec
    from workbench.acf.train import _turned_about_box

    spec = ShapeSpec("sign", 2.0, (20, 40), (28, 56))
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (120, 160, 3), np.uint8)
    extra = rng.random((120, 160, 2)).astype(np.float32)
    box = (60.0, 50.0, 40.0, 20.0)  # centre (80, 60)
    patch, ex, turned = _turned_about_box(img, extra, box, spec, 90.0)
    # a quarter turn swaps the box's sides and keeps its centre in the patch's middle
    np.testing.assert_allclose(turned[2:], (20.0, 40.0), atol=1e-9)
    r = patch.shape[0] / 2
    np.testing.assert_allclose((turned[0] + turned[2] / 2, turned[1] + turned[3] / 2), (r, r))
    assert ex.shape == patch.shape[:2] + (2,) and patch.shape[0] == patch.shape[1]
    # the pixels: the unturned patch turned by np.rot90 (counter-clockwise, as OpenCV)
    still, _, same = _turned_about_box(img, None, box, spec, 0.0)
    assert same == (r - 20.0, r - 10.0, 40.0, 20.0)
    inner = slice(int(r) - 15, int(r) + 15)
    np.testing.assert_array_equal(patch[inner, inner], np.rot90(still)[inner, inner])
    # half a right angle: a square's box grows by sqrt(2)
    _, _, diag = _turned_about_box(img, None, (70.0, 50.0, 20.0, 20.0), spec, 45.0)
    np.testing.assert_allclose(diag[2:], (20 * np.sqrt(2),) * 2)
    with pytest.raises(WorkbenchError, match="jitter_rotate"):
        AcfOptions(jitter_rotate=-5)


def test_rotated_positives_train_a_detector(toy_train, fast_options):
    from dataclasses import replace

    from workbench.acf import train_detector

    det = train_detector(toy_train, classes=["door"], progress=False, rng=0,
                         options=replace(fast_options, n_jitter=2, jitter_rotate=30.0))
    assert det.options.jitter_rotate == 30.0
    assert options_from_dict(det.options.to_dict()).jitter_rotate == 30.0
    old = AcfOptions().to_dict()
    del old["jitter_rotate"]  # a model file written before the option: no rotation
    assert options_from_dict(old).jitter_rotate == 0.0


def test_a_rotated_crop_is_the_crop_of_the_turned_image():
    from workbench.acf.shapes import ShapeSpec
    from workbench.acf.train import crop_window

    spec = ShapeSpec("sign", 1.0, (32, 32), (48, 48))
    rng = np.random.default_rng(1)
    img = np.repeat(np.repeat(rng.integers(0, 255, (30, 40, 3), np.uint8), 4, 0), 4, 1)
    x, y, w, h = 60.0, 40.0, 36.0, 36.0
    turned = np.ascontiguousarray(np.rot90(img))  # counter-clockwise, as a positive angle
    width = img.shape[1]
    a = crop_window(img, (x, y, w, h), spec, rotate=90.0).reshape(-1, 12, 12)
    b = crop_window(turned, (y, width - x - w, h, w), spec).reshape(-1, 12, 12)
    luv = slice(0, 3)
    np.testing.assert_allclose(a[luv], b[luv], atol=0.02)
    assert np.abs(crop_window(img, (x, y, w, h), spec).reshape(-1, 12, 12)[luv]
                  - b[luv]).max() > 0.1
