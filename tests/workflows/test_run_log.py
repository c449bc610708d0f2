"""run_log: one log to one run folder (the function behind run, batch's and regress's tasks)."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from report_fixtures import write_pumping_log
from tcpest.errors import ConfigError, InputError
from tcpest.workflows.run_log import run_log

PIPES = ["accel", "observer"]


@pytest.fixture(scope="module")
def log_path(tmp_path_factory):
    return write_pumping_log(tmp_path_factory.mktemp("run_log") / "p.csv", T=30.0, fs=50.0,
                             seed=3)


def _rmse_after(est: pd.DataFrame, col: str, warmup: float) -> float:
    keep = est["t"] >= est["t"].iloc[0] + warmup
    e = (est[col] - est["true_y_tcp"])[keep].to_numpy()
    return float(np.sqrt(np.mean(e ** 2)))


def test_a_run_folder_whose_metrics_are_those_of_its_estimates(log_path, tmp_path):
    steps = []
    did = run_log(log_path, tmp_path / "r", pipelines=PIPES, warmup=10.0, progress=steps.append)
    assert did.out == tmp_path / "r" and did.report is None and did.reference_note is None
    assert steps[0] == "reading" and steps[1:4] == ["accel", "observer", "metrics"]
    assert {"estimates.csv", "run.json", "metrics.json"} <= {p.name for p in did.out.iterdir()}
    est = pd.read_csv(did.out / "estimates.csv")
    metrics = json.loads((did.out / "metrics.json").read_text())
    for p in PIPES:  # the written statistics, recomputed from the written estimates
        assert metrics["pipelines"][p]["y_tcp"]["rmse"] == pytest.approx(
            _rmse_after(est, f"y_tcp_{p}", 10.0), rel=1e-6)
    bare = run_log(log_path, pipelines=PIPES, warmup=10.0)  # no folder: nothing written
    assert bare.out is None and bare.run.metrics["pipelines"] == did.run.metrics["pipelines"]


def test_a_missing_reference_is_an_error_or_a_note(log_path, tmp_path):
    missing = tmp_path / "p.ref.csv"
    with pytest.raises(InputError, match="p.ref.csv"):
        run_log(log_path, pipelines=PIPES, warmup=10.0, reference=missing)
    did = run_log(log_path, pipelines=PIPES, warmup=10.0, reference=missing,
                  missing_reference="note")
    assert did.reference_note == f"no reference file {missing}" and did.run.reference is None


def test_a_failed_report_leaves_the_run_folder_and_its_error(log_path, tmp_path):
    bad = tmp_path / "thresholds.toml"
    bad.write_text("[pipelines\n")
    did = run_log(log_path, tmp_path / "r", pipelines=PIPES, warmup=10.0, report=True,
                  thresholds=bad)
    assert isinstance(did.report_error, ConfigError) and did.report is None
    assert (tmp_path / "r" / "run.json").is_file() and not (tmp_path / "r" / "report.html").exists()
    ok = run_log(log_path, tmp_path / "r2", pipelines=PIPES, warmup=10.0, report=True)
    assert ok.report_error is None and (tmp_path / "r2" / "report.html").is_file()
