"""Process settings for CPU-bound work (``workbench.runtime``): applied, and inert on results."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest

from workbench import runtime


@pytest.fixture
def opencv_threads_restored():
    n = cv2.getNumThreads()
    yield
    cv2.setNumThreads(n)


def test_tune_process_applies_every_setting_on_glibc(monkeypatch, opencv_threads_restored):
    monkeypatch.delenv(runtime.ENV, raising=False)
    applied = runtime.tune_process()
    assert applied["applied"] is True
    assert applied["opencv_threads"] == 1 == cv2.getNumThreads()
    assert applied["numpy_hugepages"] is False
    if sys.platform.startswith("linux") and "glibc" in " ".join(
            __import__("platform").libc_ver()):
        assert applied["mallopt"] == list(runtime.MALLOC_SETTINGS)
    # a second call changes nothing more
    assert runtime.tune_process() == applied


def test_opencv_threads_zero_leaves_opencv_alone(monkeypatch, opencv_threads_restored):
    monkeypatch.delenv(runtime.ENV, raising=False)
    cv2.setNumThreads(3)
    assert runtime.tune_process(opencv_threads=0)["opencv_threads"] == 3


def test_the_environment_variable_turns_it_off(monkeypatch, opencv_threads_restored):
    cv2.setNumThreads(3)
    monkeypatch.setenv(runtime.ENV, "0")
    assert runtime.tune_process() == {"applied": False, "mallopt": [],
                                      "numpy_hugepages": None, "opencv_threads": 3}
    assert cv2.getNumThreads() == 3


def test_no_mallopt_off_linux(monkeypatch):
    monkeypatch.setattr(runtime.sys, "platform", "darwin")
    assert runtime._mallopt(runtime.MALLOC_SETTINGS) == []


def test_a_training_is_the_same_with_the_settings(tmp_path):
    """The same toy training before and after tune_process, in a fresh process:
    every array of the two model files is equal."""
    script = textwrap.dedent(f"""
        import numpy as np
        from workbench.acf import AcfOptions, train_detector
        from workbench.acf.toy import toy_dataset
        from workbench.runtime import tune_process
        ds = toy_dataset(16, classes=("door",), rng=3)
        o = AcfOptions(n_weak=(8, 32), n_neg=300, n_acc_neg=600, n_jitter=1)
        def train(path):
            train_detector(ds, classes=["door"], options=o, progress=False, rng=0,
                           n_jobs=2).save(path)
        train(r"{tmp_path / 'before.npz'}")
        tune_process()
        train(r"{tmp_path / 'after.npz'}")
    """)
    subprocess.run([sys.executable, "-c", script], check=True, timeout=600)
    a, b = np.load(tmp_path / "before.npz"), np.load(tmp_path / "after.npz")
    assert a.files == b.files and len(a.files) > 3
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
