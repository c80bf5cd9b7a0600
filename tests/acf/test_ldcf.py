"""Locally decorrelated channel features (LDCF, Nam, Dollár and Han 2014): workbench.acf.ldcf."""

import json

import numpy as np
import pytest

from workbench.acf import AcfOptions, load_detector, train_detector
from workbench.acf.detect import Detector, ShapeModel
from workbench.acf.evaluate import evaluate_detector
from workbench.acf.ldcf import (
    context_cells,
    decorrelate,
    decorrelate_window,
    filter_channels,
    ldcf_filters,
    patch_covariance,
)
from workbench.acf.pyramid import chns_pyramid
from workbench.acf.shapes import ShapeSpec, shape_specs
from workbench.acf.toy import toy_dataset
from workbench.acf.train import _empty_trees, crop_window
from workbench.errors import WorkbenchError

LDCF = AcfOptions(n_weak=(8, 32), n_neg=400, n_acc_neg=800, n_jitter=1, filters=(5, 4))
SPEC = ShapeSpec("door", 0.5, (48, 24), (64, 40))


@pytest.fixture(scope="module")
def ldcf_detector(toy_train):
    return train_detector(toy_train, classes=["door", "sign"], options=LDCF, progress=False,
                          rng=0, n_jobs=1)


def _random_filters(n_channels=10, w=5, n=4, seed=0):
    rng = np.random.default_rng(seed)
    return ldcf_filters([rng.random((n_channels, 12, 12)) for _ in range(3)], w, n)


def test_filters_are_orthonormal_and_ordered_by_eigenvalue():
    rng = np.random.default_rng(1)
    wins = [rng.random((3, 10, 14)).astype(np.float32) for _ in range(6)]
    wins += [rng.random((3, 16, 8)).astype(np.float32)]  # windows of another aspect
    f = ldcf_filters(wins, 5, 6)
    cov = patch_covariance(wins, 5)
    assert f.shape == (3, 6, 5, 5) and f.dtype == np.float32
    for c in range(3):
        v = f[c].reshape(6, 25).astype(np.float64)
        np.testing.assert_allclose(v @ v.T, np.eye(6), atol=1e-5)
        rayleigh = np.einsum("fi,ij,fj->f", v, cov[c], v)
        top = np.sort(np.linalg.eigvalsh(cov[c]))[::-1][:6]
        np.testing.assert_allclose(rayleigh, top, rtol=1e-4)  # the leading eigenvalues
        assert np.all(np.diff(rayleigh) <= 1e-9)
        # sign convention: the largest-magnitude entry of every filter is positive
        assert all(row[np.argmax(np.abs(row))] > 0 for row in v)


def test_patch_covariance_is_the_hand_worked_one():
    # one 1 x 2 window per channel, 1 x 1 patches: the variance about the channel mean
    x = np.array([[[1.0, 3.0]], [[2.0, 2.0]]], np.float32)
    np.testing.assert_allclose(patch_covariance([x], 1)[:, 0, 0], [1.0, 0.0])
    # 2 x 3 window, 1-cell patches of a 3 x 3 filter are not possible: a clear error
    with pytest.raises(WorkbenchError, match="h, w >= w_filter"):
        patch_covariance([np.zeros((1, 2, 3), np.float32)], 3)
    with pytest.raises(WorkbenchError, match="at least one window"):
        patch_covariance([], 3)


def test_top_filter_is_the_principal_direction_of_a_known_mixture():
    """Channel 0 = u * 1 + noise (u random per window): the patch covariance is
    var(u) 1 1^T + s^2 I, whose top eigenvector is the uniform 5 x 5 filter (entries 1/5,
    eigenvalue 25 var(u) + s^2). Channel 1 = v * (-1)^column + noise: the top filter is
    the column-alternating pattern (+-1/5)."""
    rng = np.random.default_rng(2)
    wins = []
    for _ in range(200):
        u, v = rng.normal(0, 1.0, 2)
        noise = rng.normal(0, 0.1, (2, 12, 12))
        alt = np.where(np.arange(12) % 2 == 0, 1.0, -1.0)[None, :].repeat(12, axis=0)
        wins.append(np.stack([u + noise[0], v * alt + noise[1]]).astype(np.float32))
    f = ldcf_filters(wins, 5, 2)
    np.testing.assert_allclose(f[0, 0], np.full((5, 5), 0.2), atol=0.01)
    want = np.where(np.arange(5) % 2 == 0, 0.2, -0.2)[None, :].repeat(5, axis=0)
    assert abs(float((f[1, 0] * want).sum())) > 0.999  # same direction, sign by convention
    cov = patch_covariance(wins, 5)
    var_u = np.var([w[0].mean() for w in wins])
    top = np.linalg.eigvalsh(cov[0])[-1]
    assert top == pytest.approx(25 * var_u + 0.01, rel=0.05)


def test_filter_channels_correlates_then_takes_2x2_means():
    x = np.arange(16, dtype=np.float32).reshape(1, 4, 4)
    ident = np.ones((1, 1, 1, 1), np.float32)
    np.testing.assert_array_equal(filter_channels(x, ident)[0], [[2.5, 4.5], [10.5, 12.5]])
    # a 3 x 3 filter with its 1 right of the centre reads the right neighbour (correlation,
    # as conv2 with the toolbox's flipped eigenvectors); zeros outside the channel
    right = np.zeros((1, 1, 3, 3), np.float32)
    right[0, 0, 1, 2] = 1
    shifted = np.array([[1, 2, 3, 0], [5, 6, 7, 0], [9, 10, 11, 0], [13, 14, 15, 0]],
                       np.float32)
    want = shifted.reshape(2, 2, 2, 2).mean(axis=(1, 3))
    np.testing.assert_allclose(filter_channels(x, right)[0], want)
    # channel order: filter-major, f * C + c (the toolbox's repmat)
    two = np.stack([x[0], 10 * x[0]])
    fs = np.zeros((2, 2, 1, 1), np.float32)
    fs[:, 0], fs[:, 1] = 1.0, -1.0
    out = filter_channels(two, fs)
    np.testing.assert_allclose(out[[0, 1, 2, 3], 0, 0], [2.5, 25.0, -2.5, -25.0])
    # odd sizes: the last row / column is averaged with itself
    odd = filter_channels(np.arange(9, dtype=np.float32).reshape(1, 3, 3), ident)[0]
    np.testing.assert_allclose(odd, [[2.0, 3.5], [6.5, 8.0]])


def test_decorrelated_pyramid_has_n_filter_times_the_channels_at_twice_the_shrink():
    img = np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    p = chns_pyramid(img, min_ds=(48, 24), pad=(16, 8))
    q = decorrelate(p, _random_filters())
    assert (q.shrink, q.pad, p.pad) == (8, (2, 1), (4, 2))
    np.testing.assert_array_equal(q.scales, p.scales)
    np.testing.assert_array_equal(q.scaleshw, p.scaleshw)
    for a, b in zip(p.data, q.data, strict=True):
        assert b.shape == (40, -(-a.shape[1] // 2), -(-a.shape[2] // 2))
    with pytest.raises(WorkbenchError, match="even padding"):
        decorrelate(chns_pyramid(img, min_ds=(48, 24), pad=(4, 4)), _random_filters())
    with pytest.raises(WorkbenchError, match=r"\(10, n_filter, w_filter, w_filter\)"):
        decorrelate(p, _random_filters(n_channels=7))


def test_detector_pyramid_window_equals_the_filtered_crop():
    """Training crops and the detection pyramid give the same LDCF window. Geometry: a
    window cut (with its context) from the undecorrelated pyramid and decorrelated alone
    equals the decorrelated pyramid's window exactly; a crop of the image at scale 1 differs
    only by the channels' own border effects at the crop's edge (4 cells away)."""
    img = toy_dataset(1, size=(240, 320), rng=3)[0].image
    filters = _random_filters()
    det = Detector(["door"], [ShapeModel(SPEC, _empty_trees())], AcfOptions(filters=(5, 4)),
                   filters=filters)
    pyr = det.pyramid(img)
    plain = chns_pyramid(img, min_ds=det.min_ds, pad=det.pad)
    r, q, m = 6, 9, context_cells(5)
    big = plain.data[0][:, 2 * r - m: 2 * r + 16 + m, 2 * q - m: 2 * q + 10 + m]
    win = pyr.data[0][:, r: r + 8, q: q + 5]
    np.testing.assert_array_equal(decorrelate_window(np.ascontiguousarray(big), filters, m), win)
    x = q * 8 - pyr.pad[1] * 8 + (40 - 24) / 2
    y = r * 8 - pyr.pad[0] * 8 + (64 - 48) / 2
    crop = crop_window(img, (x, y, 24, 48), SPEC, options=det.options,
                       filters=filters).reshape(win.shape)
    assert np.abs(crop - win).max() < 1e-2 * np.abs(win).max()


def test_shape_specs_round_to_twice_the_shrink_only_with_ldcf():
    wh = np.array([[30.0, 90.0]] * 10)
    plain, _ = shape_specs("door", wh, object_training_size=28)
    ldcf, _ = shape_specs("door", wh, object_training_size=28, ldcf=True)
    assert plain[0].model_ds == (48, 16) and plain[0].model_ds_pad == (64, 24)
    assert ldcf[0].model_ds == (48, 16) and ldcf[0].model_ds_pad == (64, 32)
    fixed, _ = shape_specs("door", wh, model_ds=(44, 20), ldcf=True)
    assert fixed[0].model_ds == (48, 24) and all(v % 8 == 0 for v in fixed[0].model_ds_pad)


def test_toy_ldcf_detector_finds_held_out_doors_and_signs(ldcf_detector):
    assert ldcf_detector.filters.shape == (10, 4, 5, 5)
    assert all(v % 8 == 0 for m in ldcf_detector.models for v in m.spec.model_ds_pad)
    assert ldcf_detector.models[0].trees.fids.max() < 40 * np.prod(
        [v // 8 for v in ldcf_detector.models[0].spec.model_ds_pad])
    res = evaluate_detector(ldcf_detector, toy_dataset(20, classes=("door", "sign"), rng=7))
    assert res["door"].n_gt > 10 and res["door"].ap_voc > 0.6
    assert res["sign"].n_gt > 5 and res["sign"].ap_voc > 0.3
    assert ldcf_detector.metadata["ldcf"]["n_filter"] == 4


def test_ldcf_model_round_trip_detects_the_same(ldcf_detector, toy_train, tmp_path):
    path = ldcf_detector.save(tmp_path / "ldcf")
    again = load_detector(path)
    np.testing.assert_array_equal(again.filters, ldcf_detector.filters)
    assert again.options == ldcf_detector.options and again.options.filters == (5, 4)
    for i in (0, 1, 2):
        img = toy_train.image(i)
        a = [(b.label, b.xywh, b.score) for b in ldcf_detector.detect(img)]
        assert a == [(b.label, b.xywh, b.score) for b in again.detect(img)]
    meta = json.loads((tmp_path / "ldcf.json").read_text())
    assert meta["options"]["filters"] == [5, 4] and meta["filters"]["shape"] == [10, 4, 5, 5]
    with np.load(path, allow_pickle=False) as z:
        assert z["filters"].dtype == np.float32


def test_model_file_whose_filters_are_missing_is_an_error(ldcf_detector, tmp_path):
    path = ldcf_detector.save(tmp_path / "ldcf")
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "filters"}
    np.savez(path, **arrays)
    with pytest.raises(WorkbenchError, match="lack a 'filters' array"):
        load_detector(path)


def test_old_model_file_without_the_option_loads_and_detects_as_before(toy_detector,
                                                                       toy_train, tmp_path):
    path = toy_detector.save(tmp_path / "old")
    meta = json.loads((tmp_path / "old.json").read_text())
    del meta["options"]["filters"]  # a file written before the option existed
    (tmp_path / "old.json").write_text(json.dumps(meta))
    old = load_detector(path)
    assert old.filters is None and old.options.filters is None
    img = toy_train.image(3)
    assert ([(b.label, b.xywh, b.score) for b in old.detect(img)]
            == [(b.label, b.xywh, b.score) for b in toy_detector.detect(img)])
    # and the shipped model's pyramid is the plain chnsPyramid, level by level
    det = load_detector("fast")
    assert det.filters is None
    got = det.pyramid(img)
    want = chns_pyramid(img, min_ds=det.min_ds, pad=det.pad, channel_options=det.options.channels,
                        options=det.options.pyramid)
    assert got.shrink == 4 and all(np.array_equal(a, b) for a, b in zip(got.data, want.data,
                                                                         strict=True))


@pytest.mark.parametrize("bad", [(4, 2), (5, 0), (5, 26), (5,), (5.5, 2), "5,4", (-1, 1)])
def test_bad_filters_option_is_an_error(bad):
    with pytest.raises(WorkbenchError, match="filters must be"):
        AcfOptions(filters=bad)


def test_detector_filters_must_match_the_option():
    model = [ShapeModel(SPEC, _empty_trees())]
    with pytest.raises(WorkbenchError, match="no learned LDCF"):
        Detector(["door"], model, AcfOptions(filters=(5, 4)))
    with pytest.raises(WorkbenchError, match="not switched at detection"):
        Detector(["door"], model, AcfOptions(), filters=_random_filters())
    with pytest.raises(WorkbenchError, match="not AcfOptions.filters"):
        Detector(["door"], model, AcfOptions(filters=(5, 2)), filters=_random_filters())
    odd = [ShapeModel(ShapeSpec("door", 0.5, (48, 24), (60, 36)), _empty_trees())]
    with pytest.raises(WorkbenchError, match="multiples of 2 \\* shrink"):
        Detector(["door"], odd, AcfOptions(filters=(5, 4)), filters=_random_filters())


@pytest.fixture(scope="module")
def coco_train(tmp_path_factory):
    from workbench.datasets import save_dataset

    root = tmp_path_factory.mktemp("ldcf_toy")
    save_dataset(toy_dataset(16, classes=("door",), rng=0), root / "train", image_format="png",
                 progress=False)
    return f"coco:{root / 'train' / 'annotations.json'}"


def test_filters_flag_of_train_detector_reaches_the_model(coco_train, tmp_path):
    from workbench.cli import main

    model = tmp_path / "door"
    assert main(["train-detector", "--data", coco_train, "--classes", "door", "--n-weak", "8,16",
                 "--n-neg", "300", "--no-progress", "--filters", "3,2", "--no-box-regression",
                 "--out", str(model)]) == 0
    det = load_detector(str(model) + ".npz")
    assert det.options.filters == (3, 2) and det.filters.shape == (10, 2, 3, 3)
    assert "--filters 3,2" in det.metadata["command"]


@pytest.mark.parametrize("value, message", [("4,2", "filters must be"), ("5", "filters must be"),
                                            ("a,b", "--filters must be two integers")])
def test_bad_filters_flag_is_a_user_error(coco_train, tmp_path, capsys, value, message):
    from workbench.cli import main

    code = main(["train-detector", "--data", coco_train, "--classes", "door", "--filters", value,
                 "--out", str(tmp_path / "m")])
    assert code == 2 and message in capsys.readouterr().err


def test_weak_learner_view_draws_the_decorrelated_channels_at_twice_the_shrink(ldcf_detector):
    import matplotlib

    matplotlib.use("Agg")
    from workbench.acf.viz import plot_weak_learners

    fig = plot_weak_learners(ldcf_detector, model=0, n=10)
    titles = [ax.get_title() for ax in fig.axes]
    assert len(titles) == 40 and titles[0] == "L * filter 0" and titles[10] == "L * filter 1"
    mh, mw = (v // 8 for v in ldcf_detector.models[0].spec.model_ds_pad)
    assert f"({mw}x{mh} cells)" in fig._suptitle.get_text()
    assert sum(ax.images[0].get_array().sum() for ax in fig.axes) == 30  # 10 trees x 3 nodes
