"""Shared fixtures of the experiment tests."""

import pytest


@pytest.fixture
def tiny_prior_task():
    """A detection task's arguments small enough to train in seconds: rendered doors at
    160 x 120, ``prior`` mode, two short stages, no thin models."""
    return dict(
        train="synth:doors?n=6&seed=0&width=160&height=120&visibility=full",
        test="synth:doors?n=3&seed=1000&width=160&height=120&visibility=full",
        classes=["door"], prior="prior",
        acf={"n_weak": [4, 8], "n_neg": 40, "n_acc_neg": 80, "n_jitter": 0,
             "casc_recall": None, "thin_stretch": None},
    )
