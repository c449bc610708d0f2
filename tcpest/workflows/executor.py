"""Where the tasks of a workflow run: here, one after the other, on a local process pool, or on a
Dask cluster.

``run_tasks(fn, tasks, jobs=N, progress=cb)`` calls the module-level function ``fn`` on every
task (a picklable dict) and returns the results in task order. ``fn`` records its own errors
in its result; a task whose worker died (killed by the OS) gets ``on_lost(task, exc)``.

With ``executor`` the tasks run there instead: a :class:`ProcessPool` (worker processes that
outlive one call, so that what a worker keeps in memory serves the next call: ``tcpest tune``
evaluates the same logs hundreds of times) or a cluster connection from
:func:`tcpest.workflows.distributed.connect`; this module never imports Dask.
"""
from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed

from tcpest.errors import TcpestError


class TaskLost(TcpestError):
    """A task a cluster could not run to the end: its workers died on every try, or the worker
    could not run tcpest's task at all. Passed to ``on_lost``, never raised to the CLI."""


class ProcessPool:
    """``jobs`` local worker processes (``concurrent.futures``), kept until :meth:`close` (a
    context manager); its ``run_tasks`` is that of :func:`run_tasks`."""

    def __init__(self, jobs: int):
        self.jobs = jobs
        self._pool = ProcessPoolExecutor(max_workers=jobs)

    def run_tasks(self, fn: Callable, tasks: list, *, progress=None, on_lost=None,
                  paths: tuple[str, ...] = ()) -> list:
        """Results of ``fn(task)`` in task order (``paths``: unused, the workers share this
        process's folder)."""
        results: dict[int, object] = {}
        futs = {self._pool.submit(fn, task): i for i, task in enumerate(tasks)}
        for fut in as_completed(futs):  # (an exception here: close() cancels the others)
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

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def run_tasks(fn: Callable, tasks: list, *, jobs: int = 1, progress=None,
              on_lost: Callable | None = None, executor=None, paths: tuple[str, ...] = ()) -> list:
    """Results of ``fn(task)`` in task order; ``progress(done)`` after each task.

    ``executor``: run the tasks there (its ``run_tasks(fn, tasks, progress=, on_lost=,
    paths=)``: a :class:`ProcessPool` or a Dask cluster); ``paths`` names the task fields that
    are file paths (a cluster resolves them against this process's current folder, since its
    workers run elsewhere). Without one: in this process with ``jobs`` <= 1 or a single task,
    else on a :class:`ProcessPool` of ``jobs`` workers for this call.
    """
    if executor is not None:
        return executor.run_tasks(fn, tasks, progress=progress, on_lost=on_lost, paths=paths)
    if jobs <= 1 or len(tasks) <= 1:
        results = []
        for task in tasks:
            results.append(fn(task))
            if progress:
                progress(len(results))
        return results
    with ProcessPool(jobs) as pool:
        return pool.run_tasks(fn, tasks, progress=progress, on_lost=on_lost, paths=paths)
