import numpy as np
import pytest
from layout_testkit import data_root

from workbench.errors import WorkbenchError
from workbench.layout.evaluate import cross_validate_layout, evaluate_vp
from workbench.layout.train import TrainOptions

SMALL = TrainOptions(n_estimators=10, max_regions=3000, candidates_per_image=100,
                     svm_epochs=60, inner_folds=1)


def test_cross_validation_tests_every_image_once(room_samples):
    res, model = cross_validate_layout(room_samples[:6], folds=3, train=SMALL, final_model=True)
    assert res.n_images == 6 and res.folds == 3
    assert sorted(r["fold"] for r in res.per_image) == [0, 0, 1, 1, 2, 2]
    assert 0.0 <= res.hedau_pixel_error < 0.5
    assert model.meta["n_train_images"] == 6


def test_cross_validation_needs_two_folds(room_samples):
    with pytest.raises(WorkbenchError, match="folds must be >= 2"):
        cross_validate_layout(room_samples, folds=1)


def test_vp_evaluation_on_york_urban():
    root = data_root() / "yorkurban"
    if not (root / "cameraParameters.mat").is_file():
        pytest.skip(f"York Urban not found at {root} (set SCENE_WORKBENCH_DATA)")
    from workbench.datasets import load

    ds = load(f"yorkurban:{root}").subset([0, 1, 2])
    res = evaluate_vp(ds, known_focal=True)
    assert res.n_images == 3
    assert res.median_angular_error_deg < 3.0
    assert all(np.isfinite(r["horizon_error"]) for r in res.per_image)
