import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import FACE_CODES
from workbench.layout.candidates import (
    CandidateOptions,
    face_polygons,
    family_vp,
    generate_candidate_families,
    generate_candidates,
    label_grid,
    ray_offsets,
)

VP_FRONTAL = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [50.0, 40.0, 1.0]])


def test_frontal_box_labels_the_five_faces():
    pts = np.array([[50., 40.], [50., 79.], [1., 40.], [99., 40.], [50., 1.]])
    lab = label_grid(VP_FRONTAL, np.array([[-20., 20., -10., 10.]]), pts)[0]
    assert lab.tolist() == [FACE_CODES[f] for f in ("middle", "floor", "left", "right",
                                                    "ceiling")]


def test_candidate_count_is_rays_plus_dummy_to_the_fourth():
    c = generate_candidates(VP_FRONTAL, 100, 80, options=CandidateOptions(n_rays=3))
    assert len(c) == 4 ** 4
    assert c.corners.shape == (256, 4, 2)


def test_dummy_rays_hide_faces():
    # left and ceiling rays outside the image: only middle, right and floor remain
    faces = face_polygons(VP_FRONTAL, np.array([-200., 20., -200., 10.]), 100, 80)
    assert set(faces) == {"middle", "right", "floor"}


def test_ray_offsets_put_one_dummy_outside_the_image_per_side():
    neg, pos = ray_offsets(np.array([0., 1., 0.]), np.array([50., 40.]), np.array([1., 0.]),
                           100, 80, n_rays=4)
    assert neg[0] < -50 and pos[-1] > 50
    assert np.all((neg[1:] > -50) & (neg[1:] < 0)) and np.all((pos[:-1] > 0) & (pos[:-1] < 50))


def test_depth_point_outside_the_image_leaves_only_the_dummy_on_that_side():
    vp = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [150.0, 40.0, 1.0]])
    neg, pos = ray_offsets(vp[0], vp[2, :2], np.array([1., 0.]), 100, 80, n_rays=4)
    assert len(pos) == 1 and pos[0] > 0
    assert len(neg) == 5


def _polygons_to_map(faces, w, h):
    m = np.zeros((h, w), np.uint8)
    for name, poly in faces.items():
        cv2.fillPoly(m, [np.round(poly * 16).astype(np.int32)], FACE_CODES[name], shift=4)
    return m


@settings(max_examples=25, deadline=None, derandomize=True)
@given(st.floats(20, 300), st.floats(20, 220), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3),
       st.integers(0, 10 ** 6))
def test_polygons_and_point_labels_agree(ex, ey, tilt_v, tilt_l, seed):
    # vertical VP far below (or at infinity when tilt is 0), lateral VP far to the side
    vp = np.array([[tilt_v, 1.0, 0.0], [1.0, tilt_l, 0.0], [ex, ey, 1.0]])
    c = generate_candidates(vp, 320, 240, options=CandidateOptions(n_rays=3))
    p = c.params[np.random.default_rng(seed).integers(len(c))]
    yy, xx = np.mgrid[0:240, 0:320]
    lab = label_grid(vp, p[None], np.column_stack([xx.ravel(), yy.ravel()]).astype(float))
    lab = lab.reshape(240, 320)
    poly = _polygons_to_map(face_polygons(vp, p, 320, 240), 320, 240)
    assert np.mean(lab == poly) > 0.98
    assert set(np.unique(lab)) <= {1, 2, 3, 4, 5}
    # the depth point lies inside the middle wall (thesis 4.2.4.1.2, constraint 3)
    assert label_grid(vp, p[None], np.array([[ex, ey]]))[0, 0] == FACE_CODES["middle"]


@settings(max_examples=20, deadline=None, derandomize=True)
@given(st.floats(-1e-9, 1e-9), st.floats(1e-12, 1e-6))
def test_degenerate_nearly_parallel_rays_do_not_crash(eps, w):
    vp = np.array([[eps, 1.0, 0.0], [1.0, eps, w], [50.0, 40.0, 1.0]])
    c = generate_candidates(vp, 100, 80, options=CandidateOptions(n_rays=2))
    lab = label_grid(vp, c.params, np.array([[50.0, 40.0], [0.0, 0.0]]))
    assert lab.shape == (len(c), 2) and np.all(lab[:, 0] == FACE_CODES["middle"])
    assert np.all(np.isfinite(c.corners))


VP_CORNER = np.array([[0.0, 1.0, 0.0], [260.0, 42.0, 1.0], [-90.0, 38.0, 1.0]])


def test_role_families_are_both_assignments_of_the_horizontal_points():
    o = CandidateOptions(n_rays=2, swap_roles=True)
    c = generate_candidate_families(VP_CORNER, 100, 80, options=o)
    fam = c.families()
    own = generate_candidates(VP_CORNER, 100, 80, options=o)
    swapped = generate_candidates(VP_CORNER[[0, 2, 1]], 100, 80, options=o)
    np.testing.assert_array_equal(c.params[fam == 0], own.params)
    np.testing.assert_array_equal(c.params[fam == 1], swapped.params)
    i = int(np.flatnonzero(fam == 1)[0])
    np.testing.assert_array_equal(c.vp_of(i), family_vp(VP_CORNER, 1))
    np.testing.assert_array_equal(family_vp(family_vp(VP_CORNER, 1), 1), VP_CORNER)


def test_one_family_without_the_option_or_with_a_lateral_point_at_infinity():
    off = generate_candidate_families(VP_CORNER, 100, 80, options=CandidateOptions(n_rays=2))
    assert not off.families().any()
    on = CandidateOptions(n_rays=2, swap_roles=True)
    inf = generate_candidate_families(VP_FRONTAL, 100, 80, options=on)
    assert len(inf) == 81 and not inf.families().any()

