"""``classes=`` says which classes a data set labels (Annotation.labelled)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from workbench.annotation import Annotation, Box
from workbench.datasets import concat, load
from workbench.datasets.base import ListDataset, labelling_only
from workbench.datasets.coco import write_coco
from workbench.errors import WorkbenchError
from workbench.imageio import write_image


def test_a_spec_without_classes_labels_every_class(tiny_yolo):
    ann = load(f"yolo:{tiny_yolo}").annotation(0)
    assert ann.labelled is None
    assert ann.labels("door") and ann.labels("sign")


def test_classes_marks_the_kept_classes_as_the_only_labelled_ones(tiny_yolo):
    ann = load(f"yolo:{tiny_yolo}?classes=door,cabinet+door:door").annotation(0)
    assert [b.label for b in ann.boxes] == ["door", "door"]
    assert ann.labelled == ["door"]
    assert ann.labels("door") and not ann.labels("sign")


def test_synthetic_presets_take_classes_and_filter_their_boxes():
    full = load("synth:plates-signs?n=3&seed=0&width=160&height=120")
    some = load("synth:plates-signs?n=3&seed=0&width=160&height=120&classes=sign")
    for i in range(3):
        want = [b.xywh for b in full.annotation(i).boxes if b.label == "sign"]
        ann = some.annotation(i)
        assert [b.xywh for b in ann.boxes] == want
        assert ann.labelled == ["sign"]
    assert np.array_equal(full.image(0), some.image(0))
    assert some.name.endswith("classes=sign")


def test_concat_keeps_what_each_part_labels():
    a = ListDataset([Annotation("a.png", 4, 4, [Box(0, 0, 2, 2, "door")])],
                    [np.zeros((4, 4, 3), np.uint8)])
    b = labelling_only(ListDataset([Annotation("b.png", 4, 4, [Box(0, 0, 2, 2, "sign")])],
                                   [np.zeros((4, 4, 3), np.uint8)]), ["sign"])
    ab = concat([a, b])
    assert ab.annotation(0).labelled is None
    assert ab.annotation(1).labelled == ["sign"]


def test_coco_files_keep_what_each_image_labels(tmp_path):
    anns = [Annotation("a.png", 10, 10, [Box(1, 1, 4, 4, "door")], labelled=["door"]),
            Annotation("b.png", 10, 10, [Box(1, 1, 4, 4, "sign")])]
    for a in anns:
        write_image(tmp_path / a.file_name, np.zeros((10, 10, 3), np.uint8))
    write_coco(anns, tmp_path / "annotations.json")
    ds = load(f"coco:{tmp_path}")
    assert [ds.annotation(i).labelled for i in range(2)] == [["door"], None]
    # classes= narrows what a file says it labels, never widens it
    both = load(f"coco:{tmp_path}?classes=door,sign")
    assert [both.annotation(i).labelled for i in range(2)] == [["door"], ["door", "sign"]]


def test_a_malformed_labelled_field_names_the_file_and_image(tmp_path):
    doc = {"images": [{"id": 1, "file_name": "a.png", "width": 4, "height": 4,
                       "labelled": "door"}], "annotations": [], "categories": []}
    (tmp_path / "annotations.json").write_text(json.dumps(doc))
    with pytest.raises(WorkbenchError, match=r"images\[0\]: 'labelled' must be a list") as e:
        load(f"coco:{tmp_path}")
    assert "annotations.json" in str(e.value)
