"""Images that do not label a class give it no negatives and no false positives."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from workbench.acf import AcfOptions, train_detector
from workbench.acf.evaluate import annotation_truth, evaluate_detector
from workbench.annotation import Annotation, Box
from workbench.datasets.base import ListDataset
from workbench.metrics import evaluate_detections

# one stage; 16 images x n_per_neg 10 = n_neg: every image is visited
ALL = AcfOptions(n_weak=(4,), n_neg=160, n_acc_neg=400, n_jitter=1, n_per_neg=10)


def _negatives(ds):
    det = train_detector(ds, classes=["door", "sign"], options=ALL, progress=False, rng=0,
                         n_jobs=1)
    labels = [m.spec.label for m in det.models]
    return labels, det.metadata["stages"][0]["n_new_neg"]


@pytest.fixture(scope="module")
def door_only_half(toy_train):
    """The toy set with the images that hold no sign marked as labelling doors only."""
    anns = [replace(a, labelled=["door"]) if not a.boxes_of("sign") else a
            for a in toy_train.annotations()[:16]]
    assert sum(a.labelled is not None for a in anns) >= 3
    return ListDataset(anns, [toy_train.image(i) for i in range(16)], name="half")


def test_images_that_do_not_label_a_class_give_it_no_negatives(toy_train, door_only_half):
    labels, every = _negatives(toy_train.subset(range(16)))
    labels2, some = _negatives(door_only_half)
    assert labels == labels2
    for label, n, m in zip(labels, every, some, strict=True):
        if label == "door":
            assert m == n  # every image still labels doors
        else:
            assert 0 < m < n  # the door-only images gave no sign windows


def test_evaluation_ignores_detections_of_a_class_the_image_does_not_label():
    ann = Annotation("a.png", 100, 80, [Box(10, 10, 20, 40, "door")], labelled=["door"])
    gts = [annotation_truth(ann, ["door", "sign"])]
    preds = [[Box(10, 10, 20, 40, "door", score=0.9), Box(60, 5, 10, 10, "sign", score=0.8)]]
    ev = evaluate_detections(preds, gts, classes=["door", "sign"])
    assert ev["door"].ap_voc == pytest.approx(1.0)
    assert ev["door"].n_images == 1
    assert ev["sign"].n_det == 0 and ev["sign"].n_ignored == 1
    assert ev["sign"].n_images == 0  # no image counts for the sign's false positives


def test_evaluate_detector_reads_labelled_from_the_annotations(toy_detector, toy_train):
    anns = [replace(a, labelled=["door"], boxes=a.boxes_of("door"))
            for a in toy_train.annotations()[:6]]
    ds = ListDataset(anns, [toy_train.image(i) for i in range(6)])
    ev = evaluate_detector(toy_detector, ds)
    assert ev["sign"].n_det == 0 and ev["sign"].n_images == 0
    assert ev["door"].n_images == 6 and np.isfinite(ev["door"].ap_voc)
