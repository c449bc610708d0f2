"""A worker killed while it writes a run folder loses nothing: its log runs again on the other
worker, every log ends complete and equal to the local pool's, the index marks the retried
logs, and the dead worker's half-written temporary folder is gone. A log whose every try dies
is a failed log."""
from __future__ import annotations

import json
import re
import subprocess
import sys

from dask_cluster import DaskCluster, executing_keys, tcpest_env, wait_for
from report_fixtures import write_pumping_log
from tcpest.workflows.batch import run_batch

PIPES = "accel,observer,cf3"
N_LOGS = 4
TEMP = re.compile(r"^\.(.+)\.[a-z0-9_]{8}\.tmp$")  # tcpest.io.atomic's temporary folders


def _being_written(runs):
    """(name, temporary folder) of a run folder some worker is writing now, or None."""
    if not runs.is_dir():
        return None
    for p in runs.iterdir():
        m = TEMP.match(p.name)
        if m and p.is_dir():
            return m.group(1), p
    return None


def _batch_killing_one_worker(cluster, logs, out, names, *extra):
    """Run the CLI batch; kill the worker that is writing the first run folder. Returns the
    process (finished), its output, the victim's address, the log's name and whether its run
    folder was left half-written."""
    proc = subprocess.Popen([sys.executable, "-m", "tcpest_cli", "batch", str(logs), "--out",
                             str(out), "--scheduler", cluster.address, "--pipelines", PIPES,
                             "--warmup", "10", *extra], env=tcpest_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        # the first run folder a worker starts writing, and the worker running that log
        name, temp = wait_for(lambda: _being_written(out / "runs"), 120, "a run folder in writing")
        running = cluster.client.run(executing_keys())
        victim = next(a for a, keys in running.items()
                      if any(k.endswith(f"-{names.index(name)}") for k in keys))
        cluster.kill(cluster.worker_of(victim))
        half_written = temp.is_dir() and not (out / "runs" / name).exists()
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc, stdout, stderr, victim, name, half_written


def _logs(folder, n, seed, T=40.0):
    """Pumping logs at 50 Hz (writing the run folder of a 300 s log takes about a second)."""
    folder.mkdir()
    for i in range(n):
        write_pumping_log(folder / f"l{i}.csv", T=T, fs=50.0, seed=seed + i)
    return [f"l{i}" for i in range(n)]


def test_a_killed_worker_loses_no_log(dask_cluster, tmp_path):
    logs, out = tmp_path / "logs", tmp_path / "out"
    names = _logs(logs, N_LOGS, 20, T=300.0)  # writes long enough that the kill lands inside one
    proc, stdout, stderr, victim, name, half_written = _batch_killing_one_worker(
        dask_cluster, logs, out, names)
    assert proc.returncode == 0, stderr
    recs = [json.loads(line) for line in (out / "index.ndjson").read_text().splitlines()]
    assert [r["name"] for r in recs] == names and all(r["status"] == "ok" for r in recs)
    retried = {r["name"]: r for r in recs if r["retried"]}
    assert retried, "no log was marked as retried after its worker was killed"
    for r in recs:
        assert r["attempts"] == (2 if r["name"] in retried else 1)
    for r in retried.values():  # ran again, to the end, on the surviving worker
        assert r["worker"] != victim and r["worker"] in {p.address for p in dask_cluster.workers}
    if half_written:  # the usual case: killed mid-write, the folder is left half-written
        assert name in retried
    assert "retried: sent to 2 workers" in stdout
    # nothing of the dead worker's write is left; every run folder is complete ...
    leftovers = [p for p in out.rglob("*") if p.name.endswith((".tmp", ".old"))]
    assert not leftovers, leftovers
    # ... and the same, byte for byte, as the local pool's
    ref = tmp_path / "local"
    local = run_batch(str(logs), ref, jobs=2, pipelines=PIPES.split(","), warmup=10.0)
    for a, b in zip(local, recs):
        assert b["metrics"] == json.loads(json.dumps(a["metrics"]))
        for f in ("metrics.json", "estimates.csv", "estimates.mcap"):
            assert (out / b["run_dir"] / f).read_bytes() == (ref / a["run_dir"] / f).read_bytes()


def test_a_log_whose_every_try_dies_is_a_failed_log(tmp_path):
    """A scheduler that runs nothing again (allowed-failures 0, so --retries 0 is accepted):
    the killed worker's log fails with its error in the index, the other log is processed."""
    cluster = DaskCluster(tmp_path / "dask")
    (tmp_path / "dask").mkdir()
    try:
        cluster.start(n_workers=2, allowed_failures=0)
        logs, out = tmp_path / "logs", tmp_path / "out"
        names = _logs(logs, 2, 40, T=900.0)  # a long write (about 2 s): the kill comes before its end
        proc, stdout, stderr, victim, name, half_written = _batch_killing_one_worker(
            cluster, logs, out, names, "--retries", "0")
    finally:
        cluster.stop()
    assert half_written, "the worker finished writing before it was killed"
    assert proc.returncode == 1, stderr  # a failed log
    recs = {r["name"]: r for r in map(json.loads, (out / "index.ndjson").read_text().splitlines())}
    dead, other = recs[name], recs[next(n for n in names if n != name)]
    assert dead["status"] == "error" and dead["run_dir"] is None
    assert dead["error"].startswith("worker lost: each of the 1 workers it was sent to died")
    assert victim in dead["error"] and dead["attempts"] == 1 and dead["retried"] is False
    assert other["status"] == "ok" and (out / other["run_dir"] / "run.json").is_file()
    assert not (out / "runs" / name).exists()  # no folder under its name ...
    assert not [p for p in out.rglob("*") if p.name.endswith((".tmp", ".old"))]  # ... or beside
    assert "1/2 logs processed" in stdout and "worker lost" in stdout
