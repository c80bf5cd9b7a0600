import numpy as np

from workbench.annotation import FACE_CODES
from workbench.layout.scoring import (
    ScoringOptions,
    candidate_features,
    grid_channels,
    grid_points,
    hedau_loss,
    n_features,
    pixel_error_grid,
    train_scorer,
)


def test_hedau_loss_is_zero_for_the_truth_and_counts_a_missing_face():
    xy = grid_points(8, 4, ScoringOptions(grid_w=8, grid_h=4))
    gt = np.full(32, FACE_CODES["middle"], np.uint8)
    gt[:8] = FACE_CODES["ceiling"]
    pred = np.full((1, 32), FACE_CODES["middle"], np.uint8)
    loss = hedau_loss(np.vstack([gt[None], pred]), gt, xy)
    assert loss[0] == 0.0
    # ceiling missing: presence 1 + (1 - IoU) 1; middle IoU 24/32 and a centroid shift
    assert loss[1] > 2.25


def test_pixel_error_grid_ignores_unlabelled_points():
    gt = np.array([1, 1, 0, 3], np.uint8)
    assert pixel_error_grid(np.array([[1, 3, 5, 3]], np.uint8), gt)[0] == 1 / 3


def test_features_have_the_documented_length():
    o = ScoringOptions(grid_w=8, grid_h=6)
    conf = np.full((12, 16, 6), 1 / 6, np.float32)
    lines = np.zeros((12, 16, 4), np.float32)
    lines[3, :, 0] = 1
    ch = grid_channels(conf, lines, o)
    lab = np.random.default_rng(0).integers(1, 6, size=(5, 48)).astype(np.uint8)
    f = candidate_features(lab, ch, (6, 8))
    assert f.shape == (5, n_features())
    # area features of the five faces sum to one
    area = f[:, 0:70:14]
    np.testing.assert_allclose(area.sum(1), 1.0, rtol=1e-5)


def test_structured_svm_learns_to_pick_the_lowest_loss_candidate():
    rng = np.random.default_rng(0)
    feats, losses = [], []
    w_true = rng.normal(size=6)
    for _ in range(30):
        f = rng.normal(size=(40, 6))
        feats.append(f)
        losses.append(np.argsort(np.argsort(-(f @ w_true))).astype(float) / 10)  # 0 = best
    fit = train_scorer(feats, losses, c=10.0, epochs=200)
    picked = [lo[np.argmax(fit.score(f))] for f, lo in zip(feats, losses)]
    assert np.mean(picked) < 0.15  # random picking would average about 2.0


def test_fused_feature_kernel_equals_labels_then_features():
    from workbench.layout.candidates import (
        candidate_features_fast,
        generate_candidates,
        label_grid,
    )

    o = ScoringOptions(grid_w=16, grid_h=12)
    vp = np.array([[0.02, 1.0, 0.0], [1.0, -0.05, 0.001], [150.0, 110.0, 1.0]])
    c = generate_candidates(vp, 320, 240)
    xy = grid_points(320, 240, o)
    rng = np.random.default_rng(0)
    ch = grid_channels(rng.dirichlet(np.ones(6), size=(24, 32)), rng.random((24, 32, 4)), o)
    slow = candidate_features(label_grid(vp, c.params, xy), ch, (12, 16))
    fast = candidate_features_fast(vp, c.params, xy, ch, (12, 16))
    np.testing.assert_allclose(fast, slow, rtol=1e-4, atol=1e-6)


def test_family_channels_equal_channels_of_swapped_line_maps():
    from workbench.layout.scoring import family_channels

    o = ScoringOptions(grid_w=16, grid_h=12)
    rng = np.random.default_rng(3)
    conf, lines = rng.dirichlet(np.ones(6), size=(24, 32)), rng.random((24, 32, 4))
    ch = grid_channels(conf, lines, o)
    np.testing.assert_array_equal(family_channels(ch, 0), ch)
    np.testing.assert_allclose(family_channels(ch, 1),
                               grid_channels(conf, lines[..., [0, 2, 1, 3]], o), rtol=1e-6)
