"""Where the tasks of a workflow run: here, one after the other, on a local process pool, or on a
Dask cluster.

``run_tasks(fn, tasks, jobs=N, progress=cb)`` calls the module-level function ``fn`` on every
task (a picklable dict) and returns the results in task order. ``fn`` records its own errors
in its result; a task whose worker died (killed by the OS) gets ``on_lost(task, exc)``.

With ``executor`` (a cluster connection from :func:`tcpest.workflows.distributed.connect`) the
tasks run on that cluster instead; this module never imports Dask.
"""
from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed

from tcpest.errors import TcpestError


class TaskLost(TcpestError):
    """A task a cluster could not run to the end: its workers died on every try, or the worker
    could not run tcpest's task at all. Passed to ``on_lost``, never raised to the CLI."""


def run_tasks(fn: Callable, tasks: list, *, jobs: int = 1, progress=None,
              on_lost: Callable | None = None, executor=None, paths: tuple[str, ...] = ()) -> list:
    """Results of ``fn(task)`` in task order; ``progress(done)`` after each task.

    ``executor``: run the tasks there (its ``run_tasks(fn, tasks, progress=, on_lost=,
    paths=)``); ``paths`` names the task fields that are file paths (a cluster resolves them
    against this process's current folder, since its workers run elsewhere).
    """
    if executor is not None:
        return executor.run_tasks(fn, tasks, progress=progress, on_lost=on_lost, paths=paths)
    results: dict[int, object] = {}
    if jobs <= 1 or len(tasks) <= 1:
        for i, task in enumerate(tasks):
            results[i] = fn(task)
            if progress:
                progress(len(results))
        return [results[i] for i in range(len(tasks))]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futs = {pool.submit(fn, task): i for i, task in enumerate(tasks)}
        for fut in as_completed(futs):
            i = futs[fut]
            try:
                results[i] = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. a worker killed by the OS
                if on_lost is None:
                    raise
                results[i] = on_lost(tasks[i], exc)
            if progress:
                progress(len(results))
    return [results[i] for i in range(len(tasks))]
