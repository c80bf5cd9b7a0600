"""The shared disk cache of layout confidences and the code fingerprint of results."""

import json

import numpy as np
import pytest

from workbench import WorkbenchError
from workbench.acf import layout_cache
from workbench.acf.prior import _CACHE, recover_confidences
from workbench.experiments import ResultCache
from workbench.experiments.cache import code_fingerprint
from workbench.experiments.parallel import Task, run_tasks


def cached_dir() -> str | None:
    d = layout_cache.directory()
    return None if d is None else str(d)


@pytest.fixture
def cache_dir(tmp_path):
    layout_cache.set_directory(tmp_path / "layouts")
    _CACHE.clear()
    yield tmp_path / "layouts"
    layout_cache.set_directory(None)
    _CACHE.clear()


def test_round_trip_and_corrupt_entry(cache_dir):
    conf = np.random.default_rng(0).random((12, 16, 6)).astype(np.float32)
    k = layout_cache.key(np.zeros((12, 16, 3), np.uint8))
    assert layout_cache.load(k) is None
    layout_cache.save(k, conf)
    got = layout_cache.load(k)
    assert got.dtype == np.float16
    np.testing.assert_allclose(got, conf, atol=1e-3)
    (cache_dir / k[:2] / f"{k}.npz").write_bytes(b"PK\x03\x04 truncated")
    assert layout_cache.load(k) is None


def test_keys_differ_by_image_content_and_shape():
    a = np.zeros((8, 8, 3), np.uint8)
    b = a.copy()
    b[0, 0, 0] = 1
    assert layout_cache.key(a) != layout_cache.key(b)
    assert layout_cache.key(a) != layout_cache.key(np.zeros((4, 16, 3), np.uint8))


def test_recover_confidences_reads_what_it_stored(cache_dir):
    rng = np.random.default_rng(1)
    image = rng.integers(0, 255, (96, 128, 3), dtype=np.uint8)
    first = recover_confidences(image)
    assert first.shape == (96, 128, 6)
    files = list(cache_dir.rglob("*.npz"))
    assert len(files) == 1
    # a second process (empty memory cache) gets identical values from disk
    _CACHE.clear()
    stored = layout_cache.load(files[0].stem)
    stored[...] = 0.5
    layout_cache.save(files[0].stem, stored)
    np.testing.assert_array_equal(recover_confidences(image), np.full_like(first, 0.5))


def test_off_without_a_folder(tmp_path, monkeypatch):
    monkeypatch.delenv(layout_cache.ENV, raising=False)
    layout_cache.set_directory(None)
    assert layout_cache.directory() is None
    layout_cache.save("ab" * 20, np.zeros((2, 2, 6)))  # no-op, no error
    monkeypatch.setenv(layout_cache.ENV, str(tmp_path))
    assert layout_cache.directory() == tmp_path


def test_task_context_sets_the_cache_folder_in_the_worker(tmp_path):
    task = Task("ctx", cached_dir, {}, context={"layout_cache": str(tmp_path / "L")})
    try:
        assert run_tasks([task], cache=ResultCache(None), progress=False) == [str(tmp_path / "L")]
        # the context is not part of the cache key
        other = Task("ctx", cached_dir, {}, context={"layout_cache": str(tmp_path / "M")})
        cache = ResultCache(tmp_path / "results")
        run_tasks([task], cache=cache, progress=False)
        assert run_tasks([other], cache=cache, progress=False) == [str(tmp_path / "L")]
    finally:
        layout_cache.set_directory(None)


def test_results_of_other_code_are_rebuilt(tmp_path):
    cache = ResultCache(tmp_path)
    cache.put("sq", {"x": 3}, 9)
    p = cache.path("sq", {"x": 3})
    entry = json.loads(p.read_text())
    assert entry["code"] == code_fingerprint()
    assert cache.get("sq", {"x": 3}) == 9
    entry["code"] = "0" * 16
    p.write_text(json.dumps(entry))
    assert cache.get("sq", {"x": 3}) is None


def _detect_task(prior: str, train: str, test: str, **indices) -> Task:
    from workbench.experiments.detection import train_and_evaluate

    return Task("detect", train_and_evaluate,
                dict(train=train, test=test, classes=["door"], prior=prior, **indices))


def test_layout_stage_lists_each_image_once_in_chunks():
    from workbench.experiments.chapter6 import layout_tasks, needs_layouts

    train = "synth:doors?n=7&seed=0&width=64&height=48"
    test = "synth:doors?n=3&seed=9&width=64&height=48"
    tasks = [_detect_task(p, train, test) for p in ("raw", "overlay", "prior")]
    tasks.append(_detect_task("prior", "yolo:somewhere", "yolo:somewhere",
                              train_indices=[0, 2], test_indices=[1]))
    assert [needs_layouts(t) for t in tasks] == [False, True, True, True]
    stage = layout_tasks(tasks[:3], chunk=3)
    got = [(t.config["spec"], t.config["indices"]) for t in stage]
    assert got == [(train, [0, 1, 2]), (train, [3, 4, 5]), (train, [6]), (test, [0, 1, 2])]
    with pytest.raises(WorkbenchError, match="chunk"):
        layout_tasks(tasks, chunk=0)


def test_layout_stage_fills_the_cache_the_tasks_read(cache_dir, monkeypatch):
    from workbench.experiments.detection import recover_layouts

    spec = "synth:doors?n=2&seed=3&width=64&height=48"
    out = recover_layouts(spec=spec, indices=[0, 1])
    assert out["n_images"] == 2
    assert len(list(cache_dir.rglob("*.npz"))) == 2
    layout_cache.set_directory(None)
    monkeypatch.delenv(layout_cache.ENV, raising=False)
    with pytest.raises(WorkbenchError, match="layout cache folder"):
        recover_layouts(spec=spec, indices=[0])
