"""Run the tasks of a workflow on a Dask cluster (``--scheduler`` of ``batch`` and ``regress``).

:func:`connect` gives a :class:`DaskExecutor` for a scheduler address (``tcp://host:8786``) or a
``LocalCluster`` on this machine (``"local"``); ``run_tasks`` of :mod:`tcpest.workflows.executor`
hands the tasks to it. One Dask task per log: the workers read the log by its path (the same
path on every worker: shared storage) and return the task's small result; a batch's run folders
are written by the workers themselves (atomically, see :mod:`tcpest.io.atomic`). A worker that
dies loses nothing: the scheduler sends its logs to another worker (Dask's
``distributed.scheduler.allowed-failures``, ``--retries``), and each dict result says how many
workers its task was sent to (``attempts``). Needs the optional extra
``pip install 'tcpest[distributed]'``; nothing else in tcpest imports this module or Dask.
"""
from __future__ import annotations

import logging
import os
import re
import sys
import uuid

from tcpest import __version__
from tcpest.errors import UsageError
from tcpest.workflows.executor import TaskLost

try:
    import dask
    from distributed import Client, LocalCluster, as_completed, get_worker
    from distributed.scheduler import KilledWorker
except ImportError as exc:  # the optional extra is not installed
    _MISSING: ImportError | None = exc
else:
    _MISSING = None

INSTALL = "pip install 'tcpest[distributed]'"
#: re-runs of a task after its worker died, for ``--scheduler local`` (Dask's own default too)
DEFAULT_RETRIES = 3
CONNECT_TIMEOUT = 10.0  # s: for the scheduler to answer, and for a first worker
_ADDRESS = re.compile(r"^(?:(?:tcp|tls|ws|wss)://)?(?:\[[0-9A-Fa-f:.]+\]|[\w.-]+):\d{1,5}$")
DOCS = "docs/cluster.md"


def connect(address: str, *, workers: int | None = None, retries: int | None = None,
            timeout: float = CONNECT_TIMEOUT) -> DaskExecutor:
    """A connection to the Dask scheduler at ``address``, or ``"local"`` for a LocalCluster of
    ``workers`` single-threaded worker processes here.

    ``retries``: how often a task runs again after the worker running it died (None: 3 for
    ``"local"``; for a scheduler started by the user its own ``allowed-failures``, which a
    client cannot change, so a different value is a UsageError). Refused with a UsageError: Dask
    not installed, a malformed address, no scheduler or no worker within ``timeout`` s, a worker
    running another tcpest version than this one.
    """
    if _MISSING is not None:
        raise UsageError(f"--scheduler needs Dask, which is not installed here ({_MISSING}); "
                         f"install it with: {INSTALL}")
    if retries is not None and retries < 0:
        raise UsageError(f"--retries {retries}: must be >= 0")
    if address == "local":
        ex = _local(workers or os.cpu_count() or 1, DEFAULT_RETRIES if retries is None else retries)
    else:
        if not _ADDRESS.match(address):
            raise UsageError(f"--scheduler {address}: not a scheduler address; give "
                             "tcp://HOST:PORT (e.g. tcp://10.0.0.2:8786) or 'local'")
        try:
            client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"--scheduler {address}: no Dask scheduler answered within "
                             f"{timeout:g} s ({exc}); start one with `dask scheduler` or check "
                             f"the address ({DOCS})") from None
        ex = DaskExecutor(client, address=address)
    try:
        ex.retries = ex.check_retries(retries)
        ex.wait_for_workers(timeout)
        ex.check_versions()
    except BaseException:
        ex.close()
        raise
    return ex


def _local(n: int, retries: int) -> DaskExecutor:
    """A LocalCluster: ``n`` worker processes of one thread each (the pipelines hold the GIL)."""
    cfg = {"distributed.scheduler.allowed-failures": retries,
           "distributed.scheduler.worker-saturation": 1.0}  # no task queued behind a running one
    # the scheduler runs in this process: its INFO lines would reach stderr (failures come back
    # as results anyway)
    log = logging.getLogger("distributed")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        with dask.config.set(cfg):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", scheduler_port=0,
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL)
        ex = DaskExecutor(Client(cluster, set_as_default=False), cluster=cluster, address="local")
    except BaseException:
        log.setLevel(level)
        raise
    ex.on_close = lambda: log.setLevel(level)
    return ex


class DaskExecutor:
    """An open connection to a Dask scheduler (a context manager: closing it closes the client,
    and the LocalCluster it started)."""

    def __init__(self, client, *, cluster=None, address: str = ""):
        self.client, self.cluster, self.address = client, cluster, address
        self.retries: int | None = None
        self.on_close = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        try:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            if self.on_close is not None:
                self.on_close()

    def run_on_workers(self, fn, *args) -> dict:
        """``fn(*args)`` on every worker (a module-level tcpest function): {worker: result}."""
        return self.client.run(fn, *args)

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def describe(self) -> str:
        """E.g. ``Dask tcp://10.0.0.2:8786, 8 workers``."""
        return f"Dask {self.address}, {self.n_workers} workers"

    @property
    def dashboard_link(self) -> str | None:
        """The scheduler's dashboard (None when it serves none, e.g. without bokeh there)."""
        try:
            served = self.client.run_on_scheduler(_dashboard_served())
            port = self.client.scheduler_info(n_workers=0)["services"].get("dashboard")
        except Exception:  # noqa: BLE001 - a scheduler that refuses to run functions
            return None
        if not served or not port:
            return None
        host = self.client.scheduler.address.split("://")[-1].rsplit(":", 1)[0]
        return f"http://{host}:{port}/status"

    def check_retries(self, retries: int | None) -> int | None:
        """The re-runs after a lost worker the scheduler applies (its ``allowed_failures``)."""
        try:
            applied = int(self.client.run_on_scheduler(_allowed_failures()))
        except Exception:  # noqa: BLE001 - the scheduler does not run client functions
            applied = None
        if retries is not None and applied != retries:
            raise UsageError(
                f"--retries {retries}: the scheduler at {self.address} runs a task again "
                f"{'an unknown number of' if applied is None else applied} time(s) after its "
                "worker died (its distributed.scheduler.allowed-failures), which a client cannot "
                f"change; drop --retries, or start the scheduler with "
                f"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES={retries} ({DOCS}#retries-and-failed-logs)")
        return applied

    def wait_for_workers(self, timeout: float) -> None:
        try:
            self.client.wait_for_workers(1, timeout=timeout)
        except TimeoutError:
            raise UsageError(f"--scheduler {self.address}: the scheduler has no worker (none "
                             f"joined within {timeout:g} s); start workers with `dask worker "
                             f"{self.address}` on the machines that see the logs ({DOCS})") from None

    def check_versions(self) -> None:
        """UsageError unless every worker runs this tcpest version (``tcpest.__version__``)."""
        versions = self.client.run(_tcpest_version())
        bad = {w: v for w, v in sorted(versions.items()) if v != __version__}
        if bad:
            shown = "; ".join(f"{w} runs {'no tcpest' if v is None else 'tcpest ' + v}"
                              for w, v in list(bad.items())[:3]) + (" ..." if len(bad) > 3 else "")
            raise UsageError(f"--scheduler {self.address}: {shown}, this client runs tcpest "
                             f"{__version__}; install the same tcpest on every worker "
                             f"({DOCS}#the-same-tcpest-on-every-worker)")

    def run_tasks(self, fn, tasks: list, *, progress=None, on_lost=None, paths=()) -> list:
        """Results of ``fn(task)`` in task order, one Dask task per task; ``progress(done)`` as
        they complete. The ``paths`` fields are made absolute for the workers (and given back
        as spelled in dict results); a dict result gains ``attempts`` (workers the task was sent
        to), ``retried`` and ``worker``. A task whose workers all died gets ``on_lost(task,
        TaskLost)``. On any exception (Ctrl-C) the submitted tasks are cancelled first."""
        token = uuid.uuid4().hex[:8]
        keys = [f"{fn.__name__}-{token}-{i}" for i in range(len(tasks))]
        index = {k: i for i, k in enumerate(keys)}
        lost = dict.fromkeys(keys, 0)  # workers that left while they held the task
        self.client.subscribe_topic("all", _count_losses(lost))  # before the tasks exist
        n = len(tasks)
        results: dict[int, object] = {}
        futures = []
        try:
            futures = self.client.map(_on_worker, [fn] * n, [_for_workers(t, paths) for t in tasks],
                                      [__version__] * n, [list(sys.argv)] * n, key=keys, pure=False)
            for batch in as_completed(futures, loop=self.client.loop).batches():
                ok = [f for f in batch if f.status == "finished"]
                outs = dict(zip((f.key for f in ok), self.client.gather(ok))) if ok else {}
                for fut in batch:  # (one gather per batch of completed tasks)
                    i = index[fut.key]
                    results[i] = self._outcome(tasks[i], fut, outs.get(fut.key), lost[fut.key],
                                               on_lost, paths)
                    fut.release()  # the result is here: a later worker loss must not re-run it
                if progress:
                    progress(len(results))
        except BaseException:
            self.client.cancel(futures, force=True)
            raise
        finally:
            self.client.unsubscribe_topic("all")
        return [results[i] for i in range(len(tasks))]

    def _outcome(self, task: dict, fut, out, losses: int, on_lost, paths):
        """The task's result; ``losses``: workers that left while they held it (each sent it on
        to another worker, except the last one of a task that failed for good)."""
        worker, sent = None, 1 + losses
        if fut.status == "finished":
            kind, result, worker = out
            if kind == "version":
                raise UsageError(f"--scheduler {self.address}: {worker} runs tcpest {result}, this "
                                 f"client tcpest {__version__}; install the same tcpest on every "
                                 f"worker ({DOCS}#the-same-tcpest-on-every-worker)")
        else:
            exc = fut.exception() if fut.status == "error" else None
            if isinstance(exc, KilledWorker):
                worker, sent = getattr(exc.last_worker, "address", None), max(losses, 1)
            lost = self._lost(fut, exc, sent)
            if on_lost is None:
                raise lost
            result = on_lost(task, lost)
        if isinstance(result, dict):
            for k in paths:  # the caller's spelling of a path the result echoes
                if task.get(k) is not None and result.get(k) == os.path.abspath(task[k]):
                    result[k] = task[k]
            result.update(attempts=sent, retried=sent > 1, worker=worker)
        return result

    def _lost(self, fut, exc, sent: int) -> TaskLost:
        if isinstance(exc, KilledWorker):
            lost = TaskLost(f"each of the {sent} workers it was sent to died (the last "
                            f"{getattr(exc.last_worker, 'address', '?')}; re-runs allowed: "
                            f"{exc.allowed_failures}); see that worker's log: a log that needs "
                            "more memory than a worker has kills each worker it is sent to")
        elif exc is None:
            lost = TaskLost(f"the cluster dropped the task ({fut.status}); run the log again")
        else:
            lost = TaskLost(f"the worker could not run the task: {type(exc).__name__}: {exc} "
                            f"(install the client's tcpest on every worker, {DOCS})")
        lost.__cause__ = exc
        return lost


def _count_losses(lost: dict):
    """Event handler of the scheduler's topic "all": a worker that left while it held one of
    our tasks (running, queued, or computed but not yet fetched); the scheduler then sends the
    task to another worker, or fails it when its re-runs are used up (KilledWorker)."""
    def on_event(event):
        msg = event[1]
        if isinstance(msg, dict) and msg.get("action") == "remove-worker":
            for key in {*msg.get("processing-tasks", ()), *msg.get("lost-computed-tasks", ())}:
                if key in lost:
                    lost[key] += 1
    return on_event


def _for_workers(task: dict, paths) -> dict:
    """The task with its path fields absolute (a worker's current folder is not ours)."""
    return {**task, **{k: os.path.abspath(task[k]) for k in paths if task.get(k) is not None}}


def _on_worker(fn, task: dict, version: str, argv: list):
    """Runs on a worker: ``("ok", fn(task), worker)``, or ``("version", its tcpest version,
    worker)`` when it differs from the client's. ``sys.argv`` is the client's command line while
    ``fn`` runs, so run.json records the tcpest command, not the worker's."""
    worker = get_worker().address
    if __version__ != version:
        return "version", __version__, worker
    saved, sys.argv = sys.argv, list(argv)
    try:
        return "ok", fn(task), worker
    finally:
        sys.argv = saved


# Functions sent to the scheduler or to every worker are made inside factories, so they are
# pickled by value: they run where tcpest may not be installed (a scheduler image) or where
# another version is (the version check).
def _allowed_failures():
    def allowed(dask_scheduler):
        return dask_scheduler.allowed_failures
    return allowed


def _dashboard_served():
    def served():
        import sys as _sys
        return "distributed.dashboard.scheduler" in _sys.modules  # imported only with bokeh
    return served


def _tcpest_version():
    def probe():
        try:
            import tcpest
        except ImportError:
            return None
        return tcpest.__version__
    return probe
