"""``--scheduler local`` (a LocalCluster on this machine), and the cluster path's absence: a local
batch never imports Dask, and without the optional extra ``--scheduler`` is a one-line error."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from dask_cluster import tcpest_env
from report_fixtures import write_pumping_log
from tcpest.workflows.batch import run_batch
from tcpest_cli.main import main

PIPES = "accel,observer,cf3"
INSTALL = "pip install 'tcpest[distributed]'"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("local_cluster") / "logs"
    d.mkdir()
    write_pumping_log(d / "a.csv", T=30.0, fs=50.0, seed=4)
    write_pumping_log(d / "b.mcap", T=24.0, fs=25.0, seed=5, truth=False)
    return d


def _index(out):
    return [json.loads(line) for line in (out / "index.ndjson").read_text().splitlines()]


def test_scheduler_local_equals_the_local_pool(folder, tmp_path, capsys):
    ref = tmp_path / "pool"
    run_batch(str(folder), ref, jobs=2, pipelines=PIPES.split(","), warmup=10.0)
    out = tmp_path / "local_cluster"
    assert main(["batch", str(folder), "--out", str(out), "--scheduler", "local", "--jobs", "2",
                 "--retries", "1", "--pipelines", PIPES, "--warmup", "10"]) == 0
    assert "2/2 logs processed" in capsys.readouterr().out
    for a, b in zip(_index(ref), _index(out)):
        assert (b["log"], b["status"], b["attempts"], b["retried"]) == (a["log"], "ok", 1, False)
        assert b["metrics"] == a["metrics"] and b["samples"] == a["samples"]
        assert b["worker"].startswith("tcp://127.0.0.1:")
        for f in ("metrics.json", "estimates.csv", "estimates.mcap"):
            if (ref / a["run_dir"] / f).exists():
                assert (out / b["run_dir"] / f).read_bytes() == (ref / a["run_dir"] / f).read_bytes()


def _run(args, env, tmp_path, code=None):
    return subprocess.run([sys.executable, "-c", code or "from tcpest_cli.main import main; "
                           "import sys; sys.exit(main(sys.argv[1:]))", *map(str, args)],
                          env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path)


def test_without_the_extra_scheduler_is_a_one_line_error(folder, tmp_path):
    """A real failing import: a sitecustomize on the path blocks dask and distributed."""
    block = tmp_path / "block"
    block.mkdir()
    (block / "sitecustomize.py").write_text(
        "import sys\nfor name in ('dask', 'distributed'):\n    sys.modules[name] = None\n")
    env = tcpest_env(prepend=[str(block)])
    probe = _run([], env, tmp_path, code="import distributed")
    assert probe.returncode == 1 and "import of distributed halted" in probe.stderr  # blocked
    for args in (["batch", folder, "--out", tmp_path / "out", "--scheduler", "tcp://127.0.0.1:8786", "-q"],
                 ["regress", folder / "a.csv", "--baseline", tmp_path / "b.json",
                  "--update-baseline", "--scheduler", "local"]):
        p = _run(args, env, tmp_path)
        assert p.returncode == 2, p.stderr
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("tcpest: error: --scheduler needs Dask")
        assert INSTALL in lines[0] and "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "b.json").exists()


def test_a_local_batch_and_regress_never_import_dask(folder, tmp_path):
    code = ("import json, sys\nfrom tcpest_cli.main import main\n"
            "rc = main(sys.argv[1:])\n"
            "print(json.dumps([rc, sorted(m for m in sys.modules "
            "if m.split('.')[0] in ('dask', 'distributed'))]))\n")
    for args in (["batch", folder, "--out", tmp_path / "out", "--jobs", "2", "-q",
                  "--pipelines", PIPES, "--warmup", "10"],
                 ["regress", folder / "a.csv", folder / "b.mcap", "--baseline", tmp_path / "b.json",
                  "--update-baseline", "--jobs", "2", "--pipelines", PIPES, "--warmup", "10"]):
        p = _run(args, tcpest_env(), tmp_path, code=code)
        assert p.returncode == 0, p.stderr
        rc, loaded = json.loads(p.stdout.strip().splitlines()[-1])
        assert rc == 0 and loaded == []
