"""batch and regress on a real Dask cluster (scheduler + two workers on 127.0.0.1): the same
index, metrics and run-folder bytes as the local process pool, the same regress verdict and
JSON, clear refusals, and Ctrl-C cancelling the submitted logs."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from dask_cluster import executing_keys, tcpest_env, wait_for
from report_fixtures import shifted_truth_copy, write_pumping_log
from tcpest.errors import UsageError
from tcpest.workflows.batch import run_batch
from tcpest.workflows.distributed import connect
from tcpest_cli.main import main

PIPES = "accel,observer,cf3"
#: fields a cluster record has besides those of the local pool (and the timing)
CLUSTER_ONLY = {"attempts", "retried", "worker", "elapsed_s", "traceback"}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("cluster") / "logs"
    (d / "sub").mkdir(parents=True)
    write_pumping_log(d / "a_truth.csv", T=30.0, fs=50.0, seed=1)
    write_pumping_log(d / "b_field.mcap", T=30.0, fs=50.0, seed=2, truth=False)
    write_pumping_log(d / "sub" / "c_truth.csv", T=24.0, fs=25.0, seed=3)
    (d / "d_broken.csv").write_text("t,imu1_f_xi\n0,1\nnot,a,number\n")
    return d


@pytest.fixture(scope="module")
def local_batch(folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "out"
    run_batch(str(folder), out, jobs=2, pipelines=PIPES.split(","), warmup=10.0)
    return out


def index(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "index.ndjson").read_text().splitlines()]


def assert_same_batch(local: Path, cluster: Path, logs_as_given=None) -> list[dict]:
    """Every record equal except the cluster's own fields; run folders' metrics.json and
    estimate files byte for byte. Returns the cluster records."""
    a, b = index(local), index(cluster)
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        want = {k: v for k, v in ra.items() if k not in CLUSTER_ONLY}
        if logs_as_given is not None:
            want["log"] = logs_as_given(ra["log"])
        assert {k: v for k, v in rb.items() if k not in CLUSTER_ONLY} == want
        assert set(rb) - set(ra) >= {"attempts", "retried", "worker"}
        if ra["run_dir"] is None:
            assert not (cluster / "runs" / ra["name"]).exists()
            continue
        for f in ("metrics.json", "estimates.csv", "estimates.mcap"):
            if (local / ra["run_dir"] / f).exists():
                assert (cluster / rb["run_dir"] / f).read_bytes() == \
                    (local / ra["run_dir"] / f).read_bytes(), f"{rb['run_dir']}/{f} differs"
    return b


def test_batch_on_the_cluster_equals_the_local_pool(dask_cluster, folder, local_batch,
                                                      tmp_path, monkeypatch, capsys):
    """Relative paths as a user types them (the workers run in another folder)."""
    monkeypatch.chdir(folder.parent)
    rc = main(["batch", folder.name, "--out", "out_cluster", "--scheduler", dask_cluster.address,
               "--pipelines", PIPES, "--warmup", "10"])
    assert rc == 1  # d_broken.csv failed, as in the local batch
    out = folder.parent / "out_cluster"
    recs = assert_same_batch(local_batch, out,
                             logs_as_given=lambda p: os.path.relpath(p, folder.parent))
    assert [r["log"] for r in recs] == [os.path.join("logs", n) for n in
                                        ("a_truth.csv", "b_field.mcap", "d_broken.csv",
                                         os.path.join("sub", "c_truth.csv"))]
    workers = {p.address for p in dask_cluster.workers}
    for r in recs:
        assert r["attempts"] == 1 and r["retried"] is False and r["worker"] in workers
    # run.json records the tcpest command of the client, not the worker's command line
    run = json.loads((out / "runs" / "a_truth" / "run.json").read_text())
    assert run["command"] == sys.argv
    printed = capsys.readouterr().out
    assert "3/4 logs processed" in printed and "d_broken.csv" in printed
    assert not list(out.rglob("*.tmp"))
    shutil.rmtree(out)


def test_regress_on_the_cluster_gives_the_local_verdict_and_json(dask_cluster, folder, tmp_path):
    a = folder / "a_truth.csv"
    base = tmp_path / "baseline.json"
    assert main(["regress", str(a), str(folder / "b_field.mcap"), "--baseline", str(base),
                 "--update-baseline", "--pipelines", PIPES]) == 0
    moved = shifted_truth_copy(a, tmp_path / "moved" / a.name, 0.05)
    summaries = {}
    for where, extra in (("local", ["--jobs", "2"]), ("cluster", ["--scheduler", dask_cluster.address])):
        js = tmp_path / f"{where}.json"
        rc = main(["regress", str(moved), str(folder / "b_field.mcap"), "--baseline", str(base),
                   "--json-out", str(js), *extra])
        assert rc == 3  # the 5 cm offset is a regression on either
        summaries[where] = json.loads(js.read_text())
    for s in summaries.values():
        s.pop("date")
    assert summaries["cluster"] == summaries["local"]
    assert any(r["status"] == "regression" for e in summaries["local"]["logs"] for r in e["rows"])


def test_regress_of_a_changed_boom_file_on_the_cluster_gives_the_local_json(
        dask_cluster, folder, tmp_path, monkeypatch):
    """A boom file given by a relative path (the workers run elsewhere) with the base height
    0.2 m off: the same change, verdict and metrics as the local pool."""
    monkeypatch.chdir(tmp_path)
    a = folder / "a_truth.csv"
    assert main(["regress", str(a), "--baseline", "base.json", "--update-baseline",
                 "--pipelines", PIPES, "--kinematics", "rigid"]) == 0
    from importlib import resources
    text = resources.files("tcpest.data").joinpath("default_boom.toml").read_text()
    Path("boom.toml").write_text(text.replace("base_height = 4.0", "base_height = 4.2"))
    summaries = {}
    for where, extra in (("local", ["--jobs", "2"]), ("cluster", ["--scheduler", dask_cluster.address])):
        rc = main(["regress", str(a), "--baseline", "base.json", "--boom", "boom.toml",
                   "--json-out", f"{where}.json", *extra])
        assert rc == 3
        summaries[where] = json.loads(Path(f"{where}.json").read_text())
        summaries[where].pop("date")
    assert summaries["cluster"] == summaries["local"]
    s = summaries["cluster"]
    assert [c["current"]["path"] for c in s["changes"]] == ["boom.toml"]
    rows = {r["metric"]: r for r in s["logs"][0]["rows"]}
    assert rows["observer.y_tcp.bias"]["delta"] == pytest.approx(0.2, abs=1e-9)


def test_tune_on_the_cluster_gives_the_local_search_and_file(dask_cluster, folder, tmp_path,
                                                             monkeypatch, capsys):
    """One task per log and evaluation on the workers, logs named by relative paths: the same
    evaluations, tuned values and params file (but its date) as the local process pool; the
    workers let go of the tuning's logs at its end."""
    monkeypatch.chdir(folder.parent)
    logs = [os.path.join("logs", "a_truth.csv"), os.path.join("logs", "sub", "c_truth.csv")]
    common = ["tune", *logs, "--pipelines", "cf3", "--budget", "8", "--warmup", "10", "-q"]
    assert main([*common, "--jobs", "2", "--out", str(tmp_path / "local.toml")]) == 0
    assert main([*common, "--scheduler", dask_cluster.address,
                 "--out", str(tmp_path / "cluster.toml")]) == 0
    assert capsys.readouterr().err == ""
    texts = [(tmp_path / f"{w}.toml").read_text().split("\n", 1) for w in ("local", "cluster")]
    assert texts[0][0].startswith("# tcpest tune, ") and texts[1][1] == texts[0][1]
    assert f"#   {logs[0]}  sha256 " in texts[1][1]  # the paths as given, not the workers'
    assert dask_cluster.client.run(_held_logs()) == {  # let go once the tuning is done
        p.address: [] for p in dask_cluster.workers}


def _held_logs():
    """Made here so that it is pickled by value: the logs a worker holds for a tuning."""
    def held():
        from tcpest.workflows import tune_logs
        return [e.path for e in tune_logs._HELD.values()]
    return held


def test_cluster_options_refused_with_one_line(dask_cluster, folder, tmp_path, capsys):
    spec = str(folder / "a_truth.csv")
    cases = [
        (["--scheduler", dask_cluster.address, "--retries", "1"],
         "its distributed.scheduler.allowed-failures"),
        (["--retries", "2"], "--retries needs --scheduler"),
        (["--scheduler", "not an address"], "not a scheduler address"),
        (["--scheduler", dask_cluster.address, "--jobs", "2"], "uses the workers it has"),
    ]
    for i, (extra, message) in enumerate(cases):
        rc = main(["batch", spec, "--out", str(tmp_path / f"o{i}"), "-q", *extra])
        err = capsys.readouterr().err
        assert rc == 2 and message in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / f"o{i}").exists()
    # the scheduler's own re-run count is accepted when given explicitly
    with connect(dask_cluster.address, retries=3) as ex:
        assert ex.retries == 3 and ex.n_workers == len(dask_cluster.workers)
    # nothing listening: a bounded wait, then a UsageError naming the address
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(UsageError, match=f"tcp://127.0.0.1:{port}: no Dask scheduler answered"):
        connect(f"tcp://127.0.0.1:{port}", timeout=1.0)


def test_a_worker_with_another_tcpest_version_is_refused(dask_cluster, folder, tmp_path, capsys):
    """The client compares tcpest.__version__ on every worker before submitting anything."""
    odd = tmp_path / "odd"
    shutil.copytree(Path(__file__).resolve().parents[2] / "tcpest", odd / "tcpest",
                    ignore=shutil.ignore_patterns("*.mcap", "*.csv", "__pycache__"))
    init = odd / "tcpest" / "__init__.py"
    import tcpest
    init.write_text(init.read_text().replace(f'__version__ = "{tcpest.__version__}"',
                                             '__version__ = "0.0.0+other"'))
    worker = dask_cluster.add_worker(env=tcpest_env(prepend=[str(odd)]))
    try:
        rc = main(["batch", str(folder), "--out", str(tmp_path / "out"), "-q", "--scheduler",
                   dask_cluster.address, "--pipelines", PIPES])
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1
        assert f"{worker.address} runs tcpest 0.0.0+other" in err
        assert f"this client runs tcpest {tcpest.__version__}" in err
        assert not (tmp_path / "out").exists()
    finally:
        dask_cluster.kill(worker)


def test_ctrl_c_cancels_the_submitted_logs(dask_cluster, tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    n = 16  # enough work that the batch cannot finish between its first task and the SIGINT
    for i in range(n):
        write_pumping_log(logs / f"l{i}.csv", T=120.0, fs=50.0, seed=10 + i)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "tcpest_cli", "batch", str(logs), "--out",
                             str(out), "--scheduler", dask_cluster.address, "--pipelines", PIPES],
                            env=tcpest_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        client = dask_cluster.client
        wait_for(lambda: any(str(k).startswith("process_log-") for ks in
                             client.processing().values() for k in ks), 120,
                 "the batch's first task on a worker")
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "tcpest: interrupted" in stderr and "Traceback" not in stderr
    assert not (out / "index.ndjson").exists()
    # the client cancelled its futures (the scheduler logs that under the client's topic)
    events = client.get_events()
    assert any(isinstance(m, dict) and m.get("action") == "cancel" and m.get("count", 0) >= 1
               for topic, evs in events.items() for _, m in evs)
    # the scheduler dropped the tasks; the workers finish what was running and stop there
    wait_for(lambda: client.run_on_scheduler(_process_log_tasks()) == 0, 60, "tasks released")
    wait_for(lambda: not any(client.run(executing_keys()).values()), 60, "idle workers")
    done = [p for p in (out / "runs").iterdir()] if (out / "runs").exists() else []
    assert len(done) < n, "cancelled logs were still processed"
    assert all((p / "run.json").is_file() for p in done)  # none half-written


def _process_log_tasks():
    """Made here so that it is pickled by value (the scheduler cannot import the tests)."""
    def count(dask_scheduler):
        return sum(1 for k in dask_scheduler.tasks if str(k).startswith("process_log-"))
    return count
