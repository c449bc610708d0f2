"""A real Dask cluster on 127.0.0.1 for the cluster tests (fixture ``dask_cluster`` in conftest.py): ``dask scheduler`` and ``dask worker``
processes (one thread each, no nanny, so killing a worker kills the process running its task),
torn down by process group whatever the tests do."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
START_TIMEOUT = 90.0  # s: two cores shared by several test processes


def wait_for(cond, timeout: float, what: str, interval: float = 0.05):
    """Poll ``cond()`` until it returns something truthy (returned) or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(interval)


def executing_keys():
    """``client.run(executing_keys())``: the keys each worker is running (pickled by value)."""
    def keys(dask_worker):
        return [str(ts.key) for ts in dask_worker.state.executing]
    return keys


def tcpest_env(**extra) -> dict:
    """Environment of the subprocesses: this checkout's tcpest first on the path."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([*extra.pop("prepend", []), str(REPO),
                                         env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(extra)
    return env


class DaskCluster:
    """``dask scheduler`` + ``dask worker`` processes; ``client`` is the test's own client."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.scheduler_file = self.folder / "scheduler.json"
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        self.client = None
        self.address = None

    def _spawn(self, args, log_name, env=None) -> subprocess.Popen:
        log = open(self.folder / log_name, "w")
        p = subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=log, stderr=log,
                             env=env or tcpest_env(), cwd=self.folder, start_new_session=True)
        log.close()
        self.procs.append(p)
        return p

    def start(self, n_workers: int = 2, allowed_failures: int | None = None) -> DaskCluster:
        """The scheduler (with its ``allowed-failures`` setting when given) and the workers."""
        env = tcpest_env() if allowed_failures is None else tcpest_env(
            DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=str(allowed_failures))
        self._spawn(["scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address",
                     "127.0.0.1:0", "--scheduler-file", str(self.scheduler_file),
                     "--idle-timeout", "900"], "scheduler.log", env)
        wait_for(self._read_address, START_TIMEOUT, "the scheduler file")
        from distributed import Client
        self.client = Client(self.address, timeout=START_TIMEOUT, set_as_default=False)
        for _ in range(n_workers):
            self.add_worker()
        return self

    def _read_address(self):
        try:
            self.address = json.loads(self.scheduler_file.read_text())["address"]
        except (OSError, ValueError, KeyError):
            return None
        return self.address

    def add_worker(self, env=None) -> subprocess.Popen:
        """Start one more worker and wait until the scheduler has it; its address is
        ``proc.address``."""
        before = set(self.client.scheduler_info(n_workers=-1)["workers"])
        p = self._spawn(["worker", self.address, "--nthreads", "1", "--nworkers", "1",
                         "--no-nanny", "--no-dashboard", "--host", "127.0.0.1",
                         "--death-timeout", "120"], f"worker{len(self.procs)}.log", env)

        def joined():
            if p.poll() is not None:
                raise AssertionError(f"dask worker exited with {p.returncode}: "
                                     f"{(self.folder / f'worker{len(self.procs) - 1}.log').read_text()}")
            new = set(self.client.scheduler_info(n_workers=-1)["workers"]) - before
            pids = self.client.run(os.getpid, workers=list(new)) if new else {}
            return next((a for a, pid in pids.items() if pid == p.pid), None)
        p.address = wait_for(joined, START_TIMEOUT, "a worker to join")
        self.workers.append(p)
        return p

    def worker_of(self, address: str) -> subprocess.Popen:
        return next(p for p in self.workers if p.address == address)

    def kill(self, p: subprocess.Popen) -> None:
        """SIGKILL a worker process (the one running its tasks) and wait until the scheduler
        has removed it."""
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
        self.workers.remove(p)
        wait_for(lambda: p.address not in self.client.scheduler_info(n_workers=-1)["workers"],
                 30, "the scheduler to remove the killed worker")

    def stop(self) -> None:
        if self.client is not None:
            try:
                self.client.close(timeout=10)
            except Exception:  # noqa: BLE001 - teardown goes on
                pass
        for p in self.procs:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    p.wait(timeout=10)
                    break
                except subprocess.TimeoutExpired:
                    continue
