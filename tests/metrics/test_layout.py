"""Layout pixel and corner errors on hand-worked maps and invariants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import FACE_CODES
from workbench.errors import WorkbenchError
from workbench.metrics.layout import corner_error, hedau_pixel_error, lsun_pixel_error

F, L, M, R, C = (FACE_CODES[k] for k in ("floor", "left", "middle", "right", "ceiling"))


def _room(split=5, h=10, w=10):
    m = np.full((h, w), M, np.uint8)
    m[:, :split] = L
    m[7:, :] = F
    return m


def test_identical_maps_have_zero_error():
    assert hedau_pixel_error(_room(), _room()).error == 0.0
    assert lsun_pixel_error(_room(), _room()).error == 0.0


def test_hedau_error_counts_wrong_pixels_of_each_face_over_the_area():
    gt, pred = _room(5), _room(3)  # columns 3,4 of rows 0..6 wrongly middle
    r = hedau_pixel_error(pred, gt)
    assert r.error == pytest.approx(14 / 100)
    assert r.per_face["left"] == pytest.approx(0.14) and r.per_face["middle"] == 0


def test_unlabelled_ground_truth_is_not_scored():
    gt = _room()
    gt[0, :] = 0
    pred = _room()
    pred[0, :] = C
    assert hedau_pixel_error(pred, gt).error == 0.0 and lsun_pixel_error(pred, gt).error == 0


def test_lsun_error_forgives_face_names_but_hedau_does_not():
    gt = _room()
    pred = gt.copy()
    pred[gt == L] = R  # right called what is left
    assert lsun_pixel_error(pred, gt).error == 0.0
    assert lsun_pixel_error(pred, gt).mapping["right"] == "left"
    assert hedau_pixel_error(pred, gt).error == pytest.approx(35 / 100)


def test_lsun_matching_is_one_to_one():
    gt = _room()
    pred = np.full_like(gt, M)  # one face cannot cover all three
    r = lsun_pixel_error(pred, gt)
    assert r.error == pytest.approx(1 - 35 / 100)  # only the largest face (middle, 35) agrees


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_lsun_error_never_exceeds_hedau_error(seed):
    rng = np.random.default_rng(seed)
    gt = rng.integers(1, 6, (6, 7))
    pred = rng.integers(0, 6, (6, 7))
    assert lsun_pixel_error(pred, gt).error <= hedau_pixel_error(pred, gt).error + 1e-12


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_lsun_error_is_invariant_to_renaming_predicted_faces(seed):
    rng = np.random.default_rng(seed)
    gt = rng.integers(1, 6, (6, 7))
    pred = rng.integers(1, 6, (6, 7))
    perm = np.r_[0, rng.permutation(5) + 1]
    assert lsun_pixel_error(perm[pred], gt).error == pytest.approx(
        lsun_pixel_error(pred, gt).error)


def test_face_maps_must_match_in_shape():
    with pytest.raises(WorkbenchError, match="equal-sized 2D"):
        hedau_pixel_error(np.zeros((2, 2), int), np.zeros((3, 2), int))


def test_face_maps_must_be_integer():
    with pytest.raises(WorkbenchError, match="integer arrays"):
        lsun_pixel_error(np.zeros((2, 2)), np.zeros((2, 2), int))


def test_corner_error_matches_points_regardless_of_order():
    gt = np.array([[0.0, 0.0], [30.0, 40.0]])
    pred = np.array([[30.0, 43.0], [4.0, 0.0]])
    r = corner_error(pred, gt, 60, 80)  # diagonal 100
    assert r.error == pytest.approx((4 + 3) / 2 / 100)
    assert sorted(map(tuple, r.pairs.tolist())) == [(0, 1), (1, 0)]


def test_missing_corner_costs_a_diagonal_unless_ignored():
    gt = np.array([[0.0, 0.0], [30.0, 40.0]])
    pred = np.array([[0.0, 10.0]])
    assert corner_error(pred, gt, 60, 80).error == pytest.approx((0.1 + 1) / 2)
    assert corner_error(pred, gt, 60, 80, unmatched="ignore").error == pytest.approx(0.1)
    assert corner_error(pred, gt, 60, 80).n_unmatched_gt == 1


def test_ordered_corner_error_pairs_by_index():
    gt = np.array([[0.0, 0.0], [30.0, 40.0]])
    pred = gt[::-1].copy()
    assert corner_error(pred, gt, 60, 80, ordered=True).error == pytest.approx(0.5)
    with pytest.raises(WorkbenchError, match="equal counts"):
        corner_error(pred[:1], gt, 60, 80, ordered=True)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.1, 10))
def test_corner_error_is_scale_invariant(seed, s):
    rng = np.random.default_rng(seed)
    gt = rng.uniform(0, 100, (4, 2))
    pred = gt + rng.normal(0, 5, (4, 2))
    a = corner_error(pred, gt, 100, 80).error
    assert corner_error(pred * s, gt * s, 100 * s, 80 * s).error == pytest.approx(a)


def test_real_hedau_polygons_and_fields_agree_under_both_pixel_errors(tmp_path):
    import os
    from pathlib import Path

    from workbench.annotation import LayoutAnnotation
    from workbench.datasets.hedau import load_hedau

    root = Path(os.environ.get("SCENE_WORKBENCH_DATA",
                               Path(__file__).resolve().parents[2].parent / "shared" / "data"))
    if not (root / "hedau").is_dir():
        pytest.skip(f"real data {root / 'hedau'} is absent (set SCENE_WORKBENCH_DATA)")
    ds = load_hedau(root / "hedau")
    errs = []
    for i in range(0, len(ds), 25):
        a = ds.annotation(i)
        raster = LayoutAnnotation(polygons=a.layout.polygons).face_map(a.width, a.height)
        errs.append(hedau_pixel_error(raster, a.layout.fields).error)
        assert lsun_pixel_error(raster, a.layout.fields).error <= errs[-1] + 1e-12
    # hand-drawn polygons and the authors' mask differ by a few percent at most
    assert np.median(errs) < 0.05
