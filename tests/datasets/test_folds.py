"""Grouped cross-validation: group rules, folds that keep groups whole, the spec option."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.annotation import Annotation, Box
from workbench.datasets import ListDataset, load
from workbench.datasets.csv_boxes import write_csv_boxes
from workbench.datasets.folds import (
    GroupRule,
    combined_groups,
    dataset_folds,
    group_kfold_indices,
    image_groups,
    kfold_indices,
    parse_group_rule,
    split_folds,
)
from workbench.errors import WorkbenchError
from workbench.imageio import write_image


@pytest.mark.parametrize("text, rule", [
    ("none", GroupRule("none")), ("folder", GroupRule("folder")),
    ("gap:5", GroupRule("gap", gap=5.0)), (" gap:0.25 ", GroupRule("gap", gap=0.25)),
    ("regex:^([a-z]+)_", GroupRule("regex", pattern="^([a-z]+)_")),
    ("regex:a:b", GroupRule("regex", pattern="a:b")),
])
def test_rules_parse_and_print_back(text, rule):
    assert parse_group_rule(text) == rule
    assert parse_group_rule(str(rule)) == rule


@pytest.mark.parametrize("text, message", [
    ("gop:5", "unknown group rule 'gop:5'; known rules are none, folder, gap:S"),
    ("gap", "unknown group rule"), ("folder:x", "unknown group rule"),
    ("gap:-1", "positive number"), ("gap:abc", "positive number"), ("gap:nan", "positive"),
    ("regex:(", "does not compile"), ("regex:", "give a pattern"),
])
def test_bad_rules_are_refused_with_the_rule_named(text, message):
    with pytest.raises(WorkbenchError, match=message):
        parse_group_rule(text)


def test_gap_groups_follow_the_numbers_not_the_file_order():
    names = ["40.2.jpg", "10.0.jpg", "sub/41.0.jpg", "11.5.jpg", "100.jpg"]
    keys = image_groups(names, parse_group_rule("gap:5"))
    # sorted: 10.0, 11.5 | 40.2, 41.0 | 100
    assert keys == ["gap:1", "gap:0", "gap:1", "gap:0", "gap:2"]
    # a step of exactly the gap stays in the group
    assert image_groups(["1.jpg", "6.jpg"], parse_group_rule("gap:5")) == ["gap:0", "gap:0"]


def test_gap_rule_names_the_file_that_is_not_a_number():
    with pytest.raises(WorkbenchError, match=r"file name 'hall_3\.jpg' is not a number"):
        image_groups(["1.jpg", "hall_3.jpg"], parse_group_rule("gap:5"))


def test_folder_and_regex_rules():
    names = ["hall/001.png", "hall/002.png", "lab\\001.png", "top.png"]
    assert image_groups(names, parse_group_rule("folder")) == ["hall", "hall", "lab", "."]
    assert image_groups(["seq1_0001.jpg", "seq2_0001.jpg", "seq1_0002.jpg"],
                        parse_group_rule("regex:^(seq\\d+)_")) == ["seq1", "seq2", "seq1"]
    # no capture group: the whole match
    assert image_groups(["a7x.png", "b7.png"], parse_group_rule("regex:[a-z]7")) == ["a7", "b7"]
    with pytest.raises(WorkbenchError, match="does not match the file name 'c.png'"):
        image_groups(["a7.png", "c.png"], parse_group_rule("regex:[a-z]7"))


def test_none_rule_gives_every_image_its_own_group():
    assert len(set(image_groups(["a.png", "a.png", "b.png"], GroupRule("none")))) == 3


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 7), min_size=3, max_size=60), st.integers(2, 5))
def test_group_folds_partition_the_images_and_keep_each_group_whole(labels, folds):
    groups = [f"g{v}" for v in labels]
    if len(set(groups)) < folds:
        with pytest.raises(WorkbenchError, match=f"{folds} folds need at least {folds} groups"):
            group_kfold_indices(groups, folds)
        return
    splits = group_kfold_indices(groups, folds)
    assert len(splits) == folds
    tested = sorted(i for _, te in splits for i in te)
    assert tested == list(range(len(groups)))
    for tr, te in splits:
        assert te and sorted(tr + te) == list(range(len(groups)))
        assert not {groups[i] for i in tr} & {groups[i] for i in te}


def test_group_folds_are_balanced_by_images():
    # sizes 6, 5, 4, 3, 2, 1 into 3 folds: largest first to the lightest fold -> 7 / 7 / 7
    groups = [g for g, size in zip("abcdef", (6, 5, 4, 3, 2, 1)) for _ in range(size)]
    assert sorted(len(te) for _, te in group_kfold_indices(groups, 3)) == [7, 7, 7]


def _dataset(names, rule=None):
    anns = [Annotation(n, 8, 8) for n in names]
    ds = ListDataset(anns, [np.zeros((8, 8, 3), np.uint8)] * len(names), name="t")
    ds.group_rule = rule
    return ds


def test_dataset_folds_without_a_rule_are_the_shuffled_folds():
    ds = _dataset([f"{i}.png" for i in range(10)])
    assert dataset_folds(ds, 3, seed=4) == kfold_indices(10, 3, seed=4)
    assert split_folds(10, 3, 4, None) == kfold_indices(10, 3, seed=4)


def test_dataset_folds_with_a_rule_keep_timestamps_together_and_honour_n():
    stamps = [0.0, 0.5, 1.0, 50.0, 50.4, 99.0, 99.9, 150.0, 150.3]
    walk = [0, 0, 0, 1, 1, 2, 2, 3, 3]
    ds = _dataset([f"{t}.jpg" for t in stamps], parse_group_rule("gap:5"))
    splits = dataset_folds(ds, 2, seed=0)
    for _, te in splits:
        assert not {walk[i] for i in te} & {walk[i] for i in range(9) if i not in te}
    # n: the first n images only, as the reproduction's quick size caps real data
    splits = dataset_folds(ds, 2, seed=0, n=5)
    assert sorted(i for _, te in splits for i in te) == [0, 1, 2, 3, 4]


def test_combined_groups_keep_the_parts_apart():
    a = _dataset(["1.jpg", "2.jpg"], parse_group_rule("gap:5"))
    b = _dataset(["1.jpg", "2.jpg"])
    keys = combined_groups([a, b])
    assert keys[0] == keys[1] and len(set(keys)) == 3
    assert combined_groups([b, b]) is None


def _timestamp_csv(tmp_path, stamps):
    anns = []
    for t in stamps:
        name = f"{t}.jpg"
        write_image(tmp_path / "images" / name, np.zeros((20, 20, 3), np.uint8))
        anns.append(Annotation(name, 20, 20, boxes=[Box(2, 2, 10, 10, "Exit_sign")]))
    return write_csv_boxes(anns, tmp_path / "boxes.csv")


def test_the_spec_option_sets_the_rule_and_bad_rules_name_the_spec(tmp_path):
    path = _timestamp_csv(tmp_path, [1.0, 2.0, 30.0, 31.0])
    ds = load(f"csv:{path}?groups=gap:5")
    assert ds.group_rule == GroupRule("gap", gap=5.0)
    assert load(f"csv:{path}").group_rule is None
    assert load(f"csv:{path}?groups=gap:5&limit=3").group_rule == GroupRule("gap", gap=5.0)
    with pytest.raises(WorkbenchError, match=r"option 'groups' of 'csv:.*boxes\.csv\?groups=gap"):
        load(f"csv:{path}?groups=gap:x")
    with pytest.raises(WorkbenchError, match="did you mean 'groups'"):
        load(f"csv:{path}?group=gap:5")
    with pytest.raises(WorkbenchError, match="does not match the file name '1.0.jpg'"):
        dataset_folds(load(f"csv:{path}?groups=regex:^9"), 2, 0)


def test_the_reproduction_splits_real_data_by_its_groups(tmp_path):
    from workbench.experiments.chapter6 import ReproduceOptions, build_tasks

    stamps = [1.0, 2.0, 3.0, 30.0, 31.0, 60.0, 61.0, 62.0, 90.0]
    spec = f"csv:{_timestamp_csv(tmp_path, stamps)}?groups=gap:5"
    tasks = build_tasks(ReproduceOptions(quick=True, experiments=("real_data",), real=(spec,),
                                         folds=3))["real_data"]
    tests = {tuple(t.config["test_indices"]) for _, t in tasks}
    assert len(tests) == 3
    group = [int(s // 30) for s in stamps]
    for te in tests:
        rest = set(range(len(stamps))) - set(te)
        assert not {group[i] for i in te} & {group[i] for i in rest}


def test_the_summary_counts_the_groups(tmp_path):
    from workbench.datasets.summary import summarize

    path = _timestamp_csv(tmp_path, [1.0, 2.0, 3.0, 30.0])
    s = summarize(load(f"csv:{path}?groups=gap:5"))
    assert s.groups == {"rule": "gap:5", "n": 2, "smallest": 1, "largest": 3}
    assert any(line.startswith("groups     2 by gap:5 (1 to 3 images") for line in s.lines())
    assert summarize(load(f"csv:{path}")).groups == {}


def test_too_few_groups_for_the_folds_name_the_data_set(tmp_path):
    path = _timestamp_csv(tmp_path, [1.0, 2.0, 3.0, 30.0])
    with pytest.raises(WorkbenchError, match=r"cannot split 'csv:.*' into folds: 3 folds need "
                                             r"at least 3 groups of images, but the group rule "
                                             r"finds 2 in 4 images"):
        dataset_folds(load(f"csv:{path}?groups=gap:5"), 3, 0)


def test_the_reproduction_refuses_too_few_groups_before_anything_runs(tmp_path, capsys):
    from workbench.cli import main

    path = _timestamp_csv(tmp_path, [1.0, 2.0, 3.0, 30.0])
    out = tmp_path / "out"
    assert main(["reproduce", "--quick", "--experiment", "real_data", "--out", str(out),
                 "--data-real", f"csv:{path}?groups=gap:5", "--folds", "3"]) == 2
    assert "3 folds need at least 3 groups" in capsys.readouterr().err
    assert not (out / "report.md").exists()


def test_the_detector_cross_validation_keeps_groups_in_one_fold():
    from workbench.acf import AcfOptions
    from workbench.acf.evaluate import cross_validate_detections
    from workbench.acf.toy import toy_dataset

    ds = toy_dataset(12, classes=("door",), rng=0)
    ds.group_rule = parse_group_rule(r"regex:toy_000(\d)")  # 0-9: ten groups, 10 and 11 apart
    with pytest.raises(WorkbenchError, match="does not match the file name 'toy_0010.png'"):
        cross_validate_detections(ds, classes=["door"], k=2)
    ds.group_rule = parse_group_rule(r"regex:toy_00(\d)")  # 0-9 -> '0', 10-11 -> '1'
    fast = AcfOptions(n_weak=(4, 8), n_neg=100, n_acc_neg=200, n_jitter=0)
    cv = cross_validate_detections(ds, classes=["door"], k=2, options=fast, n_jobs=1)
    assert sorted(map(sorted, (f.tolist() for f in cv.folds))) == [list(range(10)), [10, 11]]


def test_subsets_and_concatenations_keep_the_groups(tmp_path):
    from workbench.datasets import concat

    path = _timestamp_csv(tmp_path, [1.0, 2.0, 30.0, 31.0])
    walks = load(f"csv:{path}?groups=gap:5")
    assert walks.groups() == ["gap:0", "gap:0", "gap:1", "gap:1"]
    # a subset keeps the parent's groups, found over all of the parent's images
    assert walks.subset([3, 0]).groups() == ["gap:1", "gap:0"]
    plain = _dataset(["a.png", "b.png"])
    both = concat([walks, plain])
    keys = both.groups()
    assert keys[:4] == ["0/gap:0", "0/gap:0", "0/gap:1", "0/gap:1"]
    assert len(set(keys[4:])) == 2 and not set(keys[4:]) & set(keys[:4])
    assert concat([plain, plain]).groups() is None
    folds = dataset_folds(both, 2, 0)
    for _, te in folds:
        assert not ({0, 1} & set(te) and {0, 1} - set(te))


def test_the_box_regression_is_selected_over_groups_not_frames(tmp_path):
    from workbench.acf import AcfOptions, train_detector
    from workbench.acf.toy import toy_dataset

    ds = toy_dataset(12, classes=("door",), rng=0)
    fast = AcfOptions(n_weak=(4, 8), n_neg=100, n_acc_neg=200, n_jitter=0)
    det = train_detector(ds, classes=["door"], options=fast, progress=False, rng=0, n_jobs=1)
    assert det.metadata["box_regression"]["folds_by"] == "image"
    ds.group_rule = parse_group_rule(r"regex:toy_00(\d)")  # two groups: too few to select
    det = train_detector(ds, classes=["door"], options=fast, progress=False, rng=0, n_jobs=1)
    reg = det.metadata["box_regression"]
    assert reg["folds_by"] == "group"
    assert all(not m["kept"] for m in reg["models"])
    assert all(m["reason"].startswith("2 images or image groups") for m in reg["models"])
