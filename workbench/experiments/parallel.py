"""Run independent experiment tasks locally (joblib processes) or on a Dask cluster.

A task is a module-level function and a JSON-serialisable configuration; its
result is JSON-serialisable too, so it can be cached (:mod:`.cache`) and shipped
between processes. Cached tasks are not run again.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from tqdm.auto import tqdm

from workbench.errors import WorkbenchError
from workbench.experiments.cache import ResultCache
from workbench.runtime import tune_process

__all__ = ["Task", "run_tasks"]


@dataclass(frozen=True)
class Task:
    """One unit of work: ``function(**config)`` whose result is cached under ``kind``.

    ``context`` holds settings of the process that runs the task but not of its
    result, so they are not part of the cache key: ``layout_cache`` is the folder
    of the shared layout-confidence cache (:mod:`workbench.acf.layout_cache`),
    ``render_cache`` the folder of the rendered synthetic samples
    (:mod:`workbench.datasets.render_cache`).
    """

    kind: str
    function: Callable[..., Any]
    config: dict[str, Any]
    context: dict[str, Any] = field(default_factory=dict)

    def run(self) -> Any:
        if "layout_cache" in self.context:
            from workbench.acf import layout_cache

            layout_cache.set_directory(self.context["layout_cache"])
        if "render_cache" in self.context:
            from workbench.datasets import render_cache

            render_cache.set_directory(self.context["render_cache"])
        t0 = time.perf_counter()
        result = self.function(**self.config)
        if isinstance(result, dict):
            result.setdefault("task_seconds", time.perf_counter() - t0)
        return result


def _run_task(task: Task) -> Any:
    """Run a task in a worker process (joblib, Dask), set up for CPU-bound work.

    The workers fill the cores one task each, so OpenCV gets one thread, and freed
    memory stays in the process (:func:`workbench.runtime.tune_process`; results are
    unchanged). Tasks run in the calling process keep its settings.
    """
    tune_process()
    return task.run()


def run_tasks(
    tasks: Sequence[Task],
    *,
    cache: ResultCache,
    n_jobs: int = 1,
    dask_address: str | None = None,
    progress: bool = True,
    description: str = "tasks",
) -> list[Any]:
    """Run tasks, reusing cached results; returns results in task order.

    Parameters
    ----------
    tasks : sequence of Task
    cache : ResultCache
    n_jobs : int
        Local worker processes (joblib, loky backend); 1 runs in this process.
    dask_address : str, optional
        Address of an existing dask.distributed scheduler (``tcp://host:8786``) or a
        ``distributed.LocalCluster``; tasks are submitted there instead.
    progress : bool
        Show a tqdm bar.
    """
    results: list[Any] = [cache.get(t.kind, t.config) for t in tasks]
    todo = [i for i, r in enumerate(results) if r is None]
    cache.hits += len(tasks) - len(todo)
    cache.misses += len(todo)
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), desc=description,
               disable=not progress, leave=False)
    try:
        if dask_address is not None:
            for i, r in _run_dask([tasks[i] for i in todo], todo, dask_address):
                results[i] = r
                cache.put(tasks[i].kind, tasks[i].config, r)
                bar.update()
        elif n_jobs > 1 and len(todo) > 1:
            from joblib import Parallel, delayed

            gen = Parallel(n_jobs=n_jobs, return_as="generator")(
                delayed(_run_task)(tasks[i]) for i in todo)
            for i, r in zip(todo, gen):
                results[i] = r
                cache.put(tasks[i].kind, tasks[i].config, r)
                bar.update()
        else:
            for i in todo:
                results[i] = tasks[i].run()
                cache.put(tasks[i].kind, tasks[i].config, results[i])
                bar.update()
    finally:
        bar.close()
    return results


def _run_dask(tasks: list[Task], indices: list[int], address: Any):
    try:
        from distributed import Client, as_completed
    except ImportError as e:  # pragma: no cover - dask is a test/optional extra
        raise WorkbenchError(
            "--dask needs dask.distributed: pip install 'dask[distributed]'") from e
    try:
        client = Client(address, timeout="10s")
    except OSError as e:
        raise WorkbenchError(f"cannot connect to the Dask scheduler at {address}: {e}") from e
    try:
        futures = {client.submit(_run_task, t, pure=False): i for t, i in zip(tasks, indices)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        client.close()
