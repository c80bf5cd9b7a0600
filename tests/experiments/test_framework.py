import json

import pytest

from workbench import WorkbenchError
from workbench.experiments import ReproduceOptions, ResultCache, config_hash
from workbench.experiments.chapter6 import kfold_indices
from workbench.experiments.parallel import Task, run_tasks
from workbench.experiments.report import Figure, Report, Table, write_report
from workbench.runtime import ENV

CALLS: list[int] = []


def square(x: int) -> int:
    CALLS.append(x)
    return x * x


def test_config_hash_ignores_key_order_but_not_values():
    assert config_hash({"a": 1, "b": 2}) == config_hash({"b": 2, "a": 1})
    assert config_hash({"a": 1}) != config_hash({"a": 2})


def test_cache_reuses_results_on_second_run(tmp_path):
    cache = ResultCache(tmp_path)
    tasks = [Task("sq", square, {"x": i}) for i in range(3)]
    CALLS.clear()
    assert run_tasks(tasks, cache=cache, progress=False) == [0, 1, 4]
    assert run_tasks(tasks, cache=cache, progress=False) == [0, 1, 4]
    assert CALLS == [0, 1, 2]


def test_cache_from_older_version_is_rebuilt(tmp_path):
    cache = ResultCache(tmp_path)
    cache.put("sq", {"x": 3}, 9)
    p = cache.path("sq", {"x": 3})
    entry = json.loads(p.read_text())
    entry["workbench_version"] = "0.0.1"
    entry["result"] = 1000
    p.write_text(json.dumps(entry))
    assert cache.get("sq", {"x": 3}) is None
    CALLS.clear()
    assert run_tasks([Task("sq", square, {"x": 3})], cache=cache, progress=False) == [9]
    assert CALLS == [3]


def test_corrupt_cache_entry_is_rebuilt(tmp_path):
    cache = ResultCache(tmp_path)
    cache.put("sq", {"x": 2}, 4)
    cache.path("sq", {"x": 2}).write_text("{truncated")
    assert cache.get("sq", {"x": 2}) is None


def test_joblib_processes_give_the_same_results(tmp_path):
    tasks = [Task("sq", square, {"x": i}) for i in range(4)]
    assert run_tasks(tasks, cache=ResultCache(None), n_jobs=2, progress=False) == [0, 1, 4, 9]


def opencv_threads(x: int) -> int:
    import cv2

    return cv2.getNumThreads()


def test_worker_processes_are_tuned_and_the_calling_process_is_not(monkeypatch):
    """Workers run tasks with one OpenCV thread (workbench.runtime.tune_process); a task
    run in the calling process keeps that process's settings."""
    import cv2

    monkeypatch.delenv(ENV, raising=False)
    tasks = [Task("threads", opencv_threads, {"x": i}) for i in range(2)]
    assert run_tasks(tasks, cache=ResultCache(None), n_jobs=2, progress=False) == [1, 1]
    before = cv2.getNumThreads()
    try:
        cv2.setNumThreads(2)
        assert run_tasks(tasks, cache=ResultCache(None), n_jobs=1, progress=False) == [2, 2]
    finally:
        cv2.setNumThreads(before)


def test_dask_local_cluster_runs_the_same_tasks(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        tasks = [Task("sq", square, {"x": i}) for i in range(3)]
        out = run_tasks(tasks, cache=ResultCache(tmp_path), dask_address=cluster.scheduler_address,
                        progress=False)
    assert out == [0, 1, 4]


def test_unknown_experiment_name_suggests_the_right_one():
    with pytest.raises(WorkbenchError, match="did you mean 'training_size'"):
        ReproduceOptions(experiments=("training-size",))


def test_kfold_indices_partition_the_samples():
    folds = kfold_indices(10, 3, seed=0)
    tests = sorted(i for _, te in folds for i in te)
    assert tests == list(range(10))
    for tr, te in folds:
        assert not set(tr) & set(te) and len(tr) + len(te) == 10


def _report():
    return Report("t", "intro", [("s", [Table("tab", ["a", "b"], [[1, 0.5]]),
                                        Figure("f", b"\x89PNG fake", "fig")])])


def test_report_writes_markdown_and_self_contained_html(tmp_path):
    md, page = write_report(_report(), tmp_path)
    assert "| 1 | 0.500 |" in md.read_text()
    assert "data:image/png;base64," in page.read_text()
    assert (tmp_path / "fig.png").exists()


def test_report_write_failure_removes_partial_files(tmp_path, monkeypatch):
    import workbench.experiments.report as rep

    def full(*a, **k):
        raise WorkbenchError("No space left on device")

    monkeypatch.setattr(rep, "atomic_write_text", full)
    with pytest.raises(WorkbenchError, match="partial files removed"):
        write_report(_report(), tmp_path)
    assert not (tmp_path / "fig.png").exists()
