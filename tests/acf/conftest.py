"""Shared fixtures of the ACF tests: a small trained toy detector."""

from __future__ import annotations

import pytest

from workbench.acf import AcfOptions, train_detector
from workbench.acf.toy import toy_dataset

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
