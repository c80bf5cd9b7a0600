"""Training data of the layout scorer: which candidates are kept and their features."""

import numpy as np
import pytest

from workbench.layout.candidates import generate_candidates, label_grid
from workbench.layout.options import LayoutOptions
from workbench.layout.scoring import candidate_features, grid_channels, grid_points, train_scorer
from workbench.layout.train import prepare_image


@pytest.fixture(scope="module")
def room(room_samples):
    return room_samples[0]


def _prepare(room, n_keep):
    name, image, fields, labels = room
    return prepare_image(image, fields, labels, options=LayoutOptions(), n_keep=n_keep,
                         rng=np.random.default_rng(0), name=name)


def test_zero_keeps_every_candidate_without_their_labels(room):
    p = _prepare(room, 0)
    w, h = p.size
    n = len(generate_candidates(p.vp_image, w, h, options=LayoutOptions().candidates))
    assert p.cand_params.shape == (n, 4) and p.cand_loss.shape == (n,)
    assert p.cand_labels is None  # 4096 label rows per image are not stored


def test_a_sample_keeps_its_labels_and_the_features_of_both_paths_agree(room):
    p = _prepare(room, 40)
    o = LayoutOptions()
    ch = grid_channels(np.full((30, 40, 6), 1 / 6), p.ctx.line_maps, o.scoring)
    from_labels = p.candidate_features(ch, o)
    p.cand_labels = None
    np.testing.assert_allclose(p.candidate_features(ch, o), from_labels, rtol=1e-4, atol=1e-6)


def test_a_sample_keeps_the_lowest_loss_candidates(room):
    every = _prepare(room, 0)
    some = _prepare(room, 100)
    assert len(some.cand_loss) == 100
    np.testing.assert_allclose(np.sort(some.cand_loss)[:30], np.sort(every.cand_loss)[:30])


def test_features_from_ray_offsets_equal_features_from_labels(room):
    p = _prepare(room, 50)
    o = LayoutOptions()
    rng = np.random.default_rng(1)
    sh, sw = p.ctx.segmentations[0].shape
    ch = grid_channels(rng.dirichlet(np.ones(6), size=(sh, sw)), p.ctx.line_maps, o.scoring)
    xy = grid_points(p.size[0], p.size[1], o.scoring)
    labels = label_grid(p.vp_image, p.cand_params, xy)
    slow = candidate_features(labels, ch, (o.scoring.grid_h, o.scoring.grid_w))
    np.testing.assert_allclose(p.candidate_features(ch, o), slow, rtol=1e-4, atol=1e-6)


def test_scorer_training_refuses_mismatched_lists():
    with pytest.raises(ValueError, match="one loss array per feature array"):
        train_scorer([np.zeros((3, 2))], [])


def test_both_role_families_are_prepared_and_described_in_their_own_roles(room):
    from dataclasses import replace

    from workbench.layout.candidates import CandidateOptions, family_vp
    from workbench.layout.scoring import family_channels

    name, image, fields, labels = room
    o = replace(LayoutOptions(), candidates=CandidateOptions(swap_roles=True))
    p = prepare_image(image, fields, labels, options=o, n_keep=120,
                      rng=np.random.default_rng(0), name=name)
    assert set(np.unique(p.cand_family)) == {0, 1}
    sh, sw = p.ctx.segmentations[0].shape
    ch = grid_channels(np.random.default_rng(2).dirichlet(np.ones(6), size=(sh, sw)),
                       p.ctx.line_maps, o.scoring)
    feats = p.candidate_features(ch, o)
    xy = grid_points(p.size[0], p.size[1], o.scoring)
    k = np.flatnonzero(p.cand_family == 1)
    lab = label_grid(family_vp(p.vp_image, 1), p.cand_params[k], xy)
    np.testing.assert_array_equal(lab, p.cand_labels[k])
    slow = candidate_features(lab, family_channels(ch, 1), (o.scoring.grid_h, o.scoring.grid_w))
    np.testing.assert_allclose(feats[k], slow, rtol=1e-4, atol=1e-6)
    p.cand_labels = None  # the ray-offset path gives the same features
    np.testing.assert_allclose(p.candidate_features(ch, o), feats, rtol=1e-4, atol=1e-6)
