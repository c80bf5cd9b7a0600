import warnings

import numpy as np
import pytest
from layout_testkit import render_room

from workbench.annotation import FACES
from workbench.errors import WorkbenchError
from workbench.layout import recover
from workbench.metrics.layout import hedau_pixel_error


def test_recovers_held_out_rendered_rooms(room_model, room_samples):
    errors = []
    for _, image, fields, _ in room_samples[6:]:
        r = recover(image, model=room_model)
        assert r.found, r.reason
        errors.append(hedau_pixel_error(r.label_map, fields).error)
    assert np.mean(errors) < 0.12, errors


def test_result_has_the_contract_shapes(room_model, room_samples):
    image = room_samples[6][1]
    h, w = image.shape[:2]
    r = recover(image, model=room_model)
    assert r.label_map.shape == (h, w) and r.label_map.dtype == np.uint8
    assert r.confidences.shape == (h, w, len(FACES)) and r.confidences.dtype == np.float32
    np.testing.assert_allclose(r.confidences.sum(-1), 1.0, atol=1e-4)
    assert r.vp.shape == (3, 3) and r.vp_image.shape == (3, 3)
    np.testing.assert_allclose(np.linalg.norm(r.vp, axis=1), 1.0)
    assert set(r.faces) <= {"floor", "left", "middle", "right", "ceiling"}
    assert r.candidates[0].score >= max(c.score for c in r.candidates[1:])
    assert len(r.free_floor) >= 3 and r.focal > 0
    assert set(r.timings) >= {"lines", "vanishing", "surface", "scoring", "total"}


def test_grayscale_input_is_accepted(room_model, room_samples):
    gray = room_samples[6][1].mean(-1).astype(np.uint8)
    assert recover(gray, model=room_model).found


def test_blank_image_is_not_found(room_model):
    r = recover(np.full((200, 300, 3), 90, np.uint8), model=room_model)
    assert not r.found and "no usable lines" in r.reason
    assert r.label_map.shape == (200, 300)


def test_noise_image_is_not_found_or_is_a_box(room_model):
    noise = np.random.default_rng(0).integers(0, 255, (200, 300, 3)).astype(np.uint8)
    r = recover(noise, model=room_model)
    assert r.found or r.reason


def test_tiny_image_is_not_found_with_a_reason(room_model):
    r = recover(np.zeros((40, 50, 3), np.uint8), model=room_model)
    assert not r.found and "at least 64 px" in r.reason


def test_huge_image_is_downscaled_with_a_warning(room_model):
    with pytest.warns(UserWarning, match="downscaled"):
        r = recover(np.zeros((80, 4200, 3), np.uint8), model=room_model)
    assert r.image_scale < 1.0


def test_bad_array_raises():
    with pytest.raises(WorkbenchError):
        recover(np.zeros((10, 10, 7), np.uint8))


def test_non_manhattan_scene_is_handled(room_model):
    # random-angle strokes: lines but no orthogonal triplet
    import cv2

    im = np.full((240, 320, 3), 200, np.uint8)
    rng = np.random.default_rng(3)
    for _ in range(40):
        c = rng.uniform([0, 0], [320, 240])
        a = rng.uniform(0, np.pi)
        d = 30 * np.array([np.cos(a), np.sin(a)])
        cv2.line(im, tuple((c - d).astype(int)), tuple((c + d).astype(int)), (0, 0, 0), 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = recover(im, model=room_model)
    assert isinstance(r.found, bool)
    if not r.found:
        assert r.reason


def test_known_focal_is_used(room_model):
    im, _, _ = render_room(yaw=12, pitch=6)
    r = recover(im, model=room_model, focal=280.0)
    assert r.focal == 280.0


def test_role_families_give_a_result_consistent_with_its_vanishing_points(room_model,
                                                                          room_samples):
    from dataclasses import replace

    from workbench.layout.candidates import CandidateOptions, family_vp, label_grid
    from workbench.layout.vanishing import directions_to_image

    image = room_samples[7][1]
    h, w = image.shape[:2]
    opts = replace(room_model.options, candidates=CandidateOptions(swap_roles=True))
    r = recover(image, model=room_model, options=opts)
    assert r.found, r.reason
    plain = recover(image, model=room_model)
    # the same triplet, the horizontal roles possibly swapped
    assert any(np.allclose(r.vp_image, family_vp(plain.vp_image, k)) for k in (0, 1))
    yy, xx = np.mgrid[0:h, 0:w]
    lab = label_grid(r.vp_image, r.best.params[None],
                     np.column_stack([xx.ravel(), yy.ravel()]).astype(float))[0]
    np.testing.assert_array_equal(lab.reshape(h, w), r.label_map)
    proj = directions_to_image(r.vp, r.focal, np.array([w / 2.0, h / 2.0]))
    for a, b in zip(proj, r.vp_image):  # vp and vp_image name the same points, in order
        assert np.linalg.norm(np.cross(a, b)) <= 1e-6 * np.linalg.norm(a) * np.linalg.norm(b)
    for c in r.candidates:
        assert any(np.allclose(c.vp_image, family_vp(plain.vp_image, k)) for k in (0, 1))
    assert {int(m) for m in r.membership} <= {-1, 0, 1, 2}


def test_a_box_of_the_swapped_family_reorders_directions_and_membership(room_model,
                                                                         room_samples,
                                                                         monkeypatch):
    import importlib
    from dataclasses import replace

    from workbench.layout.candidates import CandidateOptions, Candidates, label_grid

    rec = importlib.import_module("workbench.layout.recover")  # the module, not the function

    def only_swapped(*args, **kwargs):  # keep family 1 only, so the swapped box wins
        c = real(*args, **kwargs)
        k = c.families() == 1
        return Candidates(c.params[k], c.corners[k], c.vp_image, c.family[k])

    image = room_samples[2][1]  # yaw 25 degrees: both horizontal points finite
    h, w = image.shape[:2]
    plain = recover(image, model=room_model)
    real = rec.generate_candidate_families
    monkeypatch.setattr(rec, "generate_candidate_families", only_swapped)
    opts = replace(room_model.options, candidates=CandidateOptions(swap_roles=True))
    r = recover(image, model=room_model, options=opts)
    assert r.found, r.reason
    np.testing.assert_array_equal(r.vp_image, plain.vp_image[[0, 2, 1]])
    np.testing.assert_array_equal(r.vp, plain.vp[[0, 2, 1]])
    swap = {-1: -1, 0: 0, 1: 2, 2: 1}
    assert r.membership.tolist() == [swap[int(m)] for m in plain.membership]
    yy, xx = np.mgrid[0:h, 0:w]
    lab = label_grid(r.vp_image, r.best.params[None],
                     np.column_stack([xx.ravel(), yy.ravel()]).astype(float))[0]
    np.testing.assert_array_equal(lab.reshape(h, w), r.label_map)
