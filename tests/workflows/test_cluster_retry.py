"""A worker killed while it writes a run folder loses nothing: its log runs again on the other
worker, every log ends complete and equal to the local pool's, the index marks the retried
logs, and the dead worker's half-written temporary folder is gone."""
from __future__ import annotations

import json
import re
import subprocess
import sys

from dask_cluster import executing_keys, tcpest_env, wait_for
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


def test_a_killed_worker_loses_no_log(dask_cluster, tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    for i in range(N_LOGS):  # 40 s at 50 Hz: writing a run folder takes a good part of a second
        write_pumping_log(logs / f"l{i}.csv", T=40.0, fs=50.0, seed=20 + i)
    names = [f"l{i}" for i in range(N_LOGS)]
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "tcpest_cli", "batch", str(logs), "--out",
                             str(out), "--scheduler", dask_cluster.address, "--pipelines", PIPES,
                             "--warmup", "10"], env=tcpest_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        client = dask_cluster.client
        # the first run folder a worker starts writing, and the worker running that log
        name, temp = wait_for(lambda: _being_written(out / "runs"), 120, "a run folder in writing")
        running = client.run(executing_keys())
        victim = next(a for a, keys in running.items()
                      if any(k.endswith(f"-{names.index(name)}") for k in keys))
        dask_cluster.kill(dask_cluster.worker_of(victim))
        half_written = temp.is_dir() and not (out / "runs" / name).exists()
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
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
