"""An ensemble of boosted classifiers per aspect model (``AcfOptions.n_ensemble``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from workbench.acf import AcfOptions, load_detector, train_detector
from workbench.acf.train import member_seeds, pooled_detector
from workbench.errors import WorkbenchError

SMALL = AcfOptions(n_weak=(4, 8), n_neg=100, n_acc_neg=200, n_jitter=1)


@pytest.fixture(scope="module")
def trained(toy_train):
    ds = toy_train.subset(range(12))
    kw = dict(classes=["door"], progress=False, n_jobs=1)
    singles = [train_detector(ds, options=SMALL, rng=s, **kw) for s in (3, 4)]
    pooled = train_detector(ds, options=replace(SMALL, n_ensemble=2),
                            rng=3, **kw)
    return ds, singles, pooled


def test_member_seeds_start_from_the_given_seed():
    assert member_seeds(5, 1) == [5] and member_seeds(5, 3) == [5, 6, 7]
    gen = np.random.default_rng(0)
    assert member_seeds(gen, 1) == [gen]  # one member: the plain training, same stream
    assert len(set(member_seeds(np.random.default_rng(1), 5))) == 5


def test_an_ensemble_holds_each_members_models(trained):
    _, (a, b), pooled = trained
    assert len(pooled.models) == len(a.models) + len(b.models)
    assert pooled.options.n_ensemble == 2
    # the first member is the plain training with the same seed, tree for tree
    for m, n in zip(pooled.models[: len(a.models)], a.models, strict=True):
        assert np.array_equal(m.trees.fids, n.trees.fids)
        assert np.array_equal(m.trees.hs, n.trees.hs)
    # the second trained with the next seed: other trees, on the first's pyramid
    second = pooled.models[len(a.models):]
    assert len(second) == len(b.models)
    assert any(not np.array_equal(m.trees.fids, n.trees.fids)
               for m, n in zip(second, pooled.models[: len(a.models)]))
    assert pooled.options.pyramid.lambdas == a.options.pyramid.lambdas
    assert [e["rng"] for e in pooled.metadata["ensemble"]] == [3, 4]
    assert pooled.metadata["train_seconds"] == pytest.approx(
        sum(e["train_seconds"] for e in pooled.metadata["ensemble"]), abs=0.2)


def test_an_ensemble_keeps_the_best_window_of_any_member(trained, tmp_path):
    ds, (a, _), pooled = trained
    image = ds[0].image
    one = a.detect(image)
    both = pooled.with_options(ensemble_fusion="pool").detect(image)
    assert max(b.score for b in both) >= max(b.score for b in one) - 1e-9
    assert {b.extra["acf_model"] for b in both} <= set(range(len(pooled.models)))
    again = load_detector(pooled.save(tmp_path / "ens.npz"))
    assert again.options.n_ensemble == 2 and len(again.models) == len(pooled.models)
    assert again.options.ensemble_fusion == "mean"  # the default of new ensembles
    got = again.with_options(ensemble_fusion="pool").detect(image)
    assert [b.xywh for b in got] == [b.xywh for b in both]


def test_bad_ensembles_are_refused(trained, toy_train):
    _, (a, _), _ = trained
    with pytest.raises(WorkbenchError, match="n_ensemble"):
        AcfOptions(n_ensemble=0)
    with pytest.raises(WorkbenchError, match="filters"):
        AcfOptions(n_ensemble=2, filters=(5, 4))
    with pytest.raises(WorkbenchError, match="at least one"):
        pooled_detector([])
    other = train_detector(toy_train.subset(range(12)), classes=["door", "sign"], options=SMALL,
                           progress=False, rng=0, n_jobs=1)
    with pytest.raises(WorkbenchError, match="share classes"):
        pooled_detector([a, other])
