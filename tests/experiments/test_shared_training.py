"""Rows that train the same detector share one training; tasks start longest first."""

import pytest

from workbench.experiments import ReproduceOptions
from workbench.experiments.chapter6 import (
    DOOR_ACF,
    TEXT_SIGN_ACF,
    build_tasks,
    estimated_cost,
    share_training,
    shared_result,
)
from workbench.experiments.detection import train_and_evaluate
from workbench.experiments.parallel import Task


def _task(train: str, test: str, **more) -> Task:
    return Task("detect", train_and_evaluate,
                dict(train=train, test=test, classes=["door"], prior="raw", seed=0, **more))


def test_only_tasks_that_differ_in_their_test_set_are_merged():
    a, b = _task("A", "T50"), _task("A", "T300")
    other_prior = Task("detect", train_and_evaluate, {**a.config, "prior": "prior"})
    fold = _task("A", "A", train_indices=[0, 1], test_indices=[2])
    unique, refs = share_training([a, other_prior, b, fold, a])
    assert len(unique) == 3
    assert unique[0].config["also_test"] == ["T300"]
    assert "also_test" not in unique[1].config and "also_test" not in unique[2].config
    assert refs == [(0, None), (1, None), (0, "T300"), (2, None), (0, None)]


def test_shared_result_gives_each_row_its_own_evaluation():
    result = {"per_class": {"door": {"ap_voc": 0.9}}, "test": "T50", "train_seconds": 5.0,
              "task_seconds": 7.0, "n_test_images": 50,
              "also": {"T300": {"per_class": {"door": {"ap_voc": 0.8}}, "n_test_images": 300}}}
    own = shared_result(result, None)
    assert "also" not in own and own["per_class"]["door"]["ap_voc"] == 0.9
    row = shared_result(result, "T300")
    assert row["per_class"]["door"]["ap_voc"] == 0.8 and row["n_test_images"] == 300
    assert row["test"] == "T300" and row["train_seconds"] == 5.0
    assert row["task_seconds"] == 0.0  # the training is counted once, in the first row
    with pytest.raises(KeyError):
        shared_result(result, "T999")


def test_the_full_plan_trains_the_900_image_raw_door_detector_once():
    tasks = [t for rows in build_tasks(ReproduceOptions()).values() for _, t in rows]
    unique, refs = share_training(tasks)
    assert len(unique) == len(tasks) - 1
    merged = [t for t in unique if t.config.get("also_test")]
    assert len(merged) == 1 and "n=900" in merged[0].config["train"]
    assert merged[0].config["prior"] == "raw"


def test_an_extra_test_set_is_evaluated_as_its_own_task_would_be():
    train = "synth:doors?n=6&seed=0&width=160&height=120&visibility=full"
    t1, t2 = (f"synth:doors?n={n}&seed=1000&width=160&height=120&visibility=full" for n in (2, 3))
    acf = {"n_weak": [4, 8], "n_neg": 40, "n_acc_neg": 80, "n_jitter": 0, "casc_recall": None}
    both = train_and_evaluate(train=train, test=t1, classes=["door"], acf=acf, also_test=[t2],
                              keep_samples=1)
    alone = train_and_evaluate(train=train, test=t2, classes=["door"], acf=acf, keep_samples=1)
    shared = shared_result(both, t2)
    assert shared["per_class"] == alone["per_class"]
    assert shared["samples"] == alone["samples"] and shared["n_test_images"] == 3


def test_estimated_cost_orders_long_trainings_first():
    tasks = [t for rows in build_tasks(ReproduceOptions()).values() for _, t in rows]
    costs = {(t.config.get("train", ""), t.config.get("prior")): estimated_cost(t)
             for t in tasks if "train" in t.config}
    full = "synth:doors?n=900&seed=0&width=640&height=480&visibility=full"
    small = "synth:doors?n=130&seed=0&width=640&height=480&visibility=full"
    assert costs[(full, "prior")] > costs[(full, "raw")] > costs[(small, "raw")] > 0


def test_rendered_door_rows_train_thin_object_models_unless_the_run_says_otherwise():
    rows = {f"{e}/{n}": t.config["acf"]
            for e, r in build_tasks(ReproduceOptions()).items() for n, t in r}
    assert rows["training_size/900"] == rows["scene_analysis/doors-full/prior"] == DOOR_ACF
    assert rows["scene_analysis/doors-partial/raw"]["thin_stretch"] == 3.0
    assert rows["scene_analysis/text-sign/raw"] == TEXT_SIGN_ACF
    assert rows["scene_analysis/text-sign/prior"]["wall_view_classes"] == ["text", "sign"]
    assert rows["feature_extractors/exact"] == {}
    assert "wall_views" not in rows["training_size/900"]
    # the run's own overrides win: {"thin_stretch": null} turns them off, and the
    # 900-image rows still share one training
    off = ReproduceOptions(acf={"thin_stretch": None, "n_jitter": 12})
    tasks = [t for r in build_tasks(off).values() for _, t in r]
    assert all(t.config["acf"]["thin_stretch"] is None for t in tasks
               if "doors" in str(t.config.get("train", "")))
    views_off = build_tasks(ReproduceOptions(acf={"wall_views": False}))["scene_analysis"]
    assert all(t.config["acf"]["wall_views"] is False for n, t in views_off if "text" in n)
    assert len(share_training(tasks)[0]) == len(tasks) - 1
