"""Shared fixtures of the ACF tests: a small trained toy detector."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.acf import AcfOptions, train_detector
from workbench.acf.toy import toy_dataset
from workbench.annotation import Annotation, LayoutAnnotation
from workbench.datasets.base import ListDataset

FAST = AcfOptions(n_weak=(8, 32), n_neg=400, n_acc_neg=800, n_jitter=1)


@pytest.fixture(scope="session")
def fast_options():
    return FAST


@pytest.fixture(scope="session")
def toy_train():
    return toy_dataset(40, classes=("door", "sign"), rng=0)


@pytest.fixture(scope="session")
def toy_detector(toy_train):
    return train_detector(toy_train, classes=["door", "sign"], options=FAST, progress=False,
                          rng=0, n_jobs=1)


@pytest.fixture(scope="session")
def toy_with_layouts():
    """24 toy door images, each with a layout: a wall with a ceiling band on top."""
    ds = toy_dataset(24, classes=("door",), rng=4)
    anns = []
    for a in ds.annotations():
        lm = np.full((a.height, a.width), 3, np.uint8)
        lm[: a.height // 10] = 5
        anns.append(Annotation(a.file_name, a.width, a.height, a.boxes,
                               layout=LayoutAnnotation(label_map=lm)))
    return ListDataset(anns, [ds.image(i) for i in range(len(ds))], name="with-layout")
