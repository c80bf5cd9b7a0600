import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.acf._kernels import scan_level, window_features
from workbench.acf.boosting import train_boosted
from workbench.acf.trees import fit_quantizer, train_tree, tree_leaves


def test_tree_finds_the_one_informative_feature_and_threshold():
    r = np.random.default_rng(0)
    x = r.random((400, 6)).astype(np.float32)
    y = x[:, 4] > 0.6
    q = fit_quantizer(x)
    w = np.full(400, 1 / 400)
    fids, thrs, hs, leaf = train_tree(q(x), w, y, q)
    assert fids[0] == 4
    assert abs(thrs[0] - 0.6) < 0.01
    # every training sample lands in a leaf of its own sign
    assert np.all(hs[leaf[y]] > 0) and np.all(hs[leaf[~y]] < 0)
    np.testing.assert_array_equal(tree_leaves(x, fids[None], thrs[None])[:, 0], leaf)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-100, 100, allow_nan=False, width=32), min_size=2, max_size=60),
       st.integers(2, 256))
def test_quantised_split_equals_raw_threshold(values, n_bins):
    x = np.array(values, np.float32)[:, None]
    q = fit_quantizer(x, n_bins)
    xt = q(x)[0]
    for t in range(0, n_bins - 1, max(1, n_bins // 7)):
        thr = np.float32(q.threshold(0, t))
        # bins <= t go left exactly where x < thr, up to float rounding at the boundary
        left_q = xt <= t
        left_raw = x[:, 0] < thr
        near = np.abs(x[:, 0] - thr) < 1e-4 * max(1.0, abs(float(thr)))
        assert np.all((left_q == left_raw) | near)


def test_boosting_loss_decreases_and_separates_gaussians():
    r = np.random.default_rng(1)
    pos = r.normal(0.7, 1, (300, 8)).astype(np.float32)
    neg = r.normal(-0.7, 1, (300, 8)).astype(np.float32)
    clf = train_boosted(pos, neg, n_weak=20, frac_ftrs=1.0)
    assert np.all(np.diff(clf.losses) <= 1e-12)
    acc = ((clf.scores(pos) > 0).mean() + (clf.scores(neg) < 0).mean()) / 2
    assert acc > 0.9


def _window_scores_reference(chns, clf, mh, mw, step):
    c, h, w = chns.shape
    out = {}
    for i in range(0, h - mh + 1, step):
        for j in range(0, w - mw + 1, step):
            out[(i, j)] = float(clf.scores(chns[:, i:i + mh, j:j + mw].reshape(1, -1))[0])
    return out


def test_scan_level_equals_full_scores_without_cascade():
    r = np.random.default_rng(2)
    mh, mw, c = 4, 3, 2
    pos = r.normal(0.5, 1, (100, c * mh * mw)).astype(np.float32)
    neg = r.normal(0, 1, (100, c * mh * mw)).astype(np.float32)
    clf = train_boosted(pos, neg, n_weak=12, frac_ftrs=1.0)
    chns = r.normal(0.2, 1, (c, 11, 9)).astype(np.float32)
    rows, cols, sc = scan_level(chns, clf.fids, clf.thrs, clf.hs, mh, mw, 2, -1e30)
    ref = _window_scores_reference(chns, clf, mh, mw, 2)
    assert len(sc) == len(ref)
    for i, j, s in zip(rows, cols, sc, strict=True):
        assert s == np.float32(ref[(int(i), int(j))]) or abs(s - ref[(int(i), int(j))]) < 1e-4
    np.testing.assert_allclose(window_features(chns, rows[:3], cols[:3], mh, mw)[0],
                               chns[:, rows[0]:rows[0] + mh, cols[0]:cols[0] + mw].ravel())


def test_soft_cascade_only_drops_windows():
    r = np.random.default_rng(3)
    pos = r.normal(0.5, 1, (100, 12)).astype(np.float32)
    neg = r.normal(0, 1, (100, 12)).astype(np.float32)
    clf = train_boosted(pos, neg, n_weak=12, frac_ftrs=1.0)
    chns = r.normal(0.2, 1, (1, 12, 12)).astype(np.float32)
    _, _, full = scan_level(chns, clf.fids, clf.thrs, clf.hs, 4, 3, 1, -1e30)
    _, _, casc = scan_level(chns, clf.fids, clf.thrs, clf.hs, 4, 3, 1, -1.0)
    assert len(casc) <= len(full)
    assert np.all(casc > -1.0)
