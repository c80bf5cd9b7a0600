import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.ensemble import GradientBoostingClassifier

from workbench.layout.trees import BoostedTrees


@settings(max_examples=5, deadline=None, derandomize=True)
@given(st.integers(3, 6), st.integers(1, 4), st.integers(0, 1000))
def test_numpy_evaluation_equals_sklearn_predict_proba(k, depth, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(400, 6))
    y = np.digitize(x[:, 0] + 0.5 * x[:, 1] * x[:, 2], np.linspace(-1, 1, k - 1))
    clf = GradientBoostingClassifier(n_estimators=15, max_depth=depth, random_state=0).fit(x, y)
    trees = BoostedTrees.from_sklearn(clf)
    xt = rng.normal(size=(300, 6)) * 2
    np.testing.assert_allclose(trees.predict_proba(xt), clf.predict_proba(xt), atol=1e-10)
    assert trees.classes.tolist() == clf.classes_.tolist()


def test_array_round_trip_predicts_the_same():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(200, 4))
    y = (x[:, 0] > 0).astype(int) + (x[:, 1] > 0)
    clf = GradientBoostingClassifier(n_estimators=10, max_depth=2, random_state=0).fit(x, y)
    a = BoostedTrees.from_sklearn(clf)
    b = BoostedTrees.from_arrays(a.to_arrays("s_"), "s_")
    np.testing.assert_array_equal(a.predict_proba(x), b.predict_proba(x))
