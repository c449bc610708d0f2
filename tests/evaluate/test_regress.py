"""tcpest regress: exit codes 0/3/1/2, tolerances, baseline written only when asked."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from report_fixtures import shifted_truth_copy, write_pumping_log
from tcpest.errors import ConfigError
from tcpest.evaluate.regress import (DEFAULT_RULES, Tolerance, check_metric, direction,
                                     load_tolerances, tolerance_for)
from tcpest_cli.main import main

PIPES = "accel,observer,cf3"


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("regress")
    a = write_pumping_log(d / "pose_a.csv", T=40.0, fs=50.0, seed=1, gyro_bias=0.001)
    b = write_pumping_log(d / "field_b.csv", T=40.0, fs=50.0, seed=2, truth=False)
    base = d / "baseline.json"
    rc = main(["regress", str(a), str(b), "--baseline", str(base), "--update-baseline",
               "--pipelines", PIPES])
    assert rc == 0
    return {"dir": d, "a": a, "b": b, "baseline": base}


def _boom_with_base_height(path: Path, h: float) -> Path:
    from importlib import resources
    text = resources.files("tcpest.data").joinpath("default_boom.toml").read_text()
    text = text.replace("base_height = 4.0", f"base_height = {h}")
    assert f"base_height = {h}" in text
    path.write_text(text)
    return path


def test_same_code_against_its_own_baseline_is_exit_0(logs, tmp_path, capsys):
    before = logs["baseline"].read_bytes()
    out = tmp_path / "summary.json"
    rc = main(["regress", str(logs["a"]), str(logs["b"]), "--baseline", str(logs["baseline"]),
               "--pipelines", PIPES, "--json-out", str(out)])
    assert rc == 0
    assert logs["baseline"].read_bytes() == before  # never written without --update-baseline
    s = json.loads(out.read_text())
    assert s["exit_code"] == 0 and s["status"] == "ok"
    kinds = {e["key"]: e["kind"] for e in s["logs"]}
    assert kinds == {"pose_a.csv": "truth", "field_b.csv": "field"}
    rows = [r for e in s["logs"] for r in e["rows"]]
    assert rows and all(r["status"] == "ok" and r["delta"] == 0 for r in rows)
    assert "observer.y_tcp.rmse" in {r["metric"] for r in rows}
    assert "regress: all metrics within tolerance" in capsys.readouterr().out


def test_errors_that_grew_are_a_regression_exit_3(logs, tmp_path, capsys):
    log = shifted_truth_copy(logs["a"], tmp_path / "shifted" / logs["a"].name, 0.3)
    out = tmp_path / "summary.json"
    rc = main(["regress", str(log), "--baseline", str(logs["baseline"]), "--json-out", str(out)])
    assert rc == 3
    s = json.loads(out.read_text())
    assert s["logs"][0]["warning"] == "the log file differs from the one the baseline was made from"
    rows = {r["metric"]: r for r in s["logs"][0]["rows"]}
    for p in PIPES.split(","):
        # a 0.3 m offset of every height error: the bias moves by exactly +0.3 m
        assert rows[f"{p}.y_tcp.bias"]["delta"] == pytest.approx(0.3, abs=1e-6)
        assert rows[f"{p}.y_tcp.rmse"]["status"] == "regression"
        # the height *variations* are unchanged: dynamic error identical
        assert rows[f"{p}.y_tcp.dyn_rmse"]["status"] in ("ok", "changed")
    printed = capsys.readouterr().out
    assert "REGRESSION" in printed and "observer.y_tcp.rmse" in printed


def test_the_baselines_settings_are_the_defaults_and_a_different_one_is_exit_2(logs, capsys):
    """warm-up and pipelines of the baseline apply without options; an option that differs names
    both values (exit 2) instead of reporting hundreds of "regressions"."""
    assert main(["regress", str(logs["a"]), "--baseline", str(logs["baseline"])]) == 0  # PIPES used
    capsys.readouterr()
    for extra, what in ((["--warmup", "10"], "--warmup 10 s differs from the baseline's 20 s"),
                        (["--pipelines", "observer"], "--pipelines observer differs from the "
                                                      "baseline's accel,observer,cf3")):
        assert main(["regress", str(logs["a"]), "--baseline", str(logs["baseline"]), *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and what in err and "what the statistics mean" in err
    # the same values given explicitly are fine
    assert main(["regress", str(logs["a"]), "--baseline", str(logs["baseline"]),
                 "--warmup", "20", "--pipelines", PIPES]) == 0


def test_tolerance_file_can_accept_the_change(logs, tmp_path):
    log = shifted_truth_copy(logs["a"], tmp_path / "shifted" / logs["a"].name, 0.01)
    tol = tmp_path / "tol.toml"
    tol.write_text('[tolerances]\ndefault = {abs = 0.02, rel = 0.0}\n"*.theta*.*" = {abs = 1e-4}\n')
    rc = main(["regress", str(log), "--baseline", str(logs["baseline"]), "--tolerances", str(tol)])
    assert rc == 0
    rc = main(["regress", str(log), "--baseline", str(logs["baseline"])])
    assert rc == 3  # 1 cm is beyond the default 1 mm


def test_processing_error_is_exit_1_and_usage_errors_exit_2(logs, tmp_path):
    broken = tmp_path / "pose_a.csv"  # same key as in the baseline, unreadable content
    broken.write_text("this is not a log\n1,2\n")
    assert main(["regress", str(broken), "--baseline", str(logs["baseline"]), "--pipelines", PIPES]) == 1
    assert main(["regress", str(logs["a"]), "--baseline", str(tmp_path / "none.json")]) == 2
    other = write_pumping_log(tmp_path / "unknown.csv", T=30.0, fs=50.0)
    assert main(["regress", str(other), "--baseline", str(logs["baseline"]), "--pipelines", PIPES]) == 2
    assert main(["regress", str(logs["a"]), "--baseline", str(logs["baseline"]),
                 "--pipelines", "nonsense"]) == 2
    bad_tol = tmp_path / "bad.toml"
    bad_tol.write_text("[tolerances]\ndefault = {abs = -1}\n")
    assert main(["regress", str(logs["a"]), "--baseline", str(logs["baseline"]),
                 "--tolerances", str(bad_tol), "--pipelines", PIPES]) == 2
    with pytest.raises(SystemExit) as exc:  # argparse: --baseline is required
        main(["regress", str(logs["a"])])
    assert exc.value.code == 2


def test_update_baseline_writes_atomically_and_keeps_other_logs(logs, tmp_path):
    base = tmp_path / "b.json"
    base.write_text(logs["baseline"].read_text())
    log = shifted_truth_copy(logs["a"], tmp_path / "shifted" / logs["a"].name, 0.5)
    rc = main(["regress", str(log), "--baseline", str(base), "--update-baseline"])
    assert rc == 0
    new = json.loads(base.read_text())
    old = json.loads(logs["baseline"].read_text())
    assert set(new["logs"]) == set(old["logs"])  # field_b.csv kept
    assert new["logs"]["field_b.csv"] == old["logs"]["field_b.csv"]
    assert new["settings"] == old["settings"]
    d = new["logs"]["pose_a.csv"]["metrics"]["observer.y_tcp.bias"] - \
        old["logs"]["pose_a.csv"]["metrics"]["observer.y_tcp.bias"]
    assert d == pytest.approx(0.5, abs=1e-6)
    assert not list(tmp_path.glob(".b.json.*"))  # no temp file left
    # and the updated baseline now passes with that log
    assert main(["regress", str(log), "--baseline", str(base)]) == 0


def test_update_baseline_never_mixes_settings(logs, tmp_path, capsys):
    base = tmp_path / "b.json"
    base.write_text(logs["baseline"].read_text())
    boom = _boom_with_base_height(tmp_path / "boom.toml", 4.5)
    # only pose_a re-run with another boom: field_b's entry would keep the old boom -> refused
    assert main(["regress", str(logs["a"]), "--baseline", str(base), "--boom", str(boom),
                 "--update-baseline"]) == 2
    err = capsys.readouterr().err
    assert "would mix settings" in err and "field_b.csv" in err
    assert base.read_text() == logs["baseline"].read_text()
    # every log re-run: the baseline is replaced as a whole, with the new settings
    assert main(["regress", str(logs["a"]), str(logs["b"]), "--baseline", str(base),
                 "--boom", str(boom), "--warmup", "10", "--update-baseline"]) == 0
    new = json.loads(base.read_text())
    assert new["settings"]["warmup"] == 10.0 and new["settings"]["boom"] == str(boom)
    # ... and a check without options now uses them (the baseline's boom file, found by path)
    assert main(["regress", str(logs["a"]), str(logs["b"]), "--baseline", str(base)]) == 0
    boom.write_text(boom.read_text().replace("base_height = 4.5", "base_height = 4.6"))
    assert main(["regress", str(logs["a"]), "--baseline", str(base)]) == 2
    assert "pass that file with --boom" in capsys.readouterr().err


def test_check_metric_directions_and_tolerance_rules(tmp_path):
    assert direction("cf.y_tcp.rmse") == "lower" and direction("cf.y_tcp.dyn_p95_abs") == "lower"
    assert direction("cf.y_tcp.bias") == "abs" and direction("cf.y_tcp.amp_est") == "both"
    tol = Tolerance(abs=0.001, rel=0.1)
    assert check_metric("p.y_tcp.rmse", 0.05, 0.054, tol)["status"] == "changed"  # 4 mm < 5 mm
    assert check_metric("p.y_tcp.rmse", 0.05, 0.056, tol)["status"] == "regression"
    assert check_metric("p.y_tcp.rmse", 0.05, 0.040, tol)["status"] == "improved"
    assert check_metric("p.y_tcp.bias", 0.02, -0.0205, tol)["status"] == "changed"  # |bias| similar
    assert check_metric("p.y_tcp.bias", 0.02, -0.03, tol)["status"] == "regression"
    assert check_metric("p.y_tcp.amp_est", 0.5, 0.44, tol)["status"] == "regression"  # either way
    assert check_metric("p.y_tcp.rmse", 0.05, None, tol)["status"] == "missing"
    assert check_metric("p.y_tcp.rmse", None, 0.05, tol)["status"] == "new"
    rules = load_tolerances(None)
    assert rules == list(DEFAULT_RULES)
    assert tolerance_for("observer.theta2.rmse", rules).abs == 1e-4
    assert tolerance_for("observer.y_tcp.max_abs", rules).abs == 2e-3
    f = tmp_path / "t.toml"
    f.write_text('[tolerances]\n"cf.*" = {rel = 0.5}\ndefault = {abs = 0.01, rel = 0.0}\n')
    rules = load_tolerances(f)
    assert tolerance_for("cf.y_tcp.rmse", rules) == Tolerance(abs=0.0, rel=0.5)
    assert tolerance_for("observer.y_tcp.rmse", rules) == Tolerance(abs=0.01, rel=0.0)
    f.write_text('[tolerances]\n"x" = 0.1\n')
    with pytest.raises(ConfigError):
        load_tolerances(f)


def test_warmup_longer_than_the_log_is_a_usage_error_exit_2(logs, tmp_path, capsys):
    """The caller's mistake, not a processing error: exit 2, nothing written."""
    out = tmp_path / "summary.json"
    base = tmp_path / "new_baseline.json"
    assert main(["regress", str(logs["a"]), "--baseline", str(tmp_path / "other.json"),
                 "--pipelines", PIPES, "--warmup", "100", "--update-baseline",
                 "--json-out", str(out)]) == 2
    assert "warm-up" in capsys.readouterr().err
    assert not out.exists()
    assert main(["regress", str(logs["a"]), "--baseline", str(base), "--pipelines", PIPES,
                 "--warmup", "40", "--update-baseline"]) == 2  # 40 s log: no sample after 40 s
    assert not base.exists()


def test_the_time_window_is_a_setting_of_the_baseline(logs, tmp_path, capsys):
    base = tmp_path / "w.json"
    assert main(["regress", str(logs["a"]), "--baseline", str(base), "--update-baseline",
                 "--end", "35"]) == 0
    doc = json.loads(base.read_text())
    assert doc["settings"]["read"] == {"end": 35.0} or doc["settings"]["read"] == {"end": "35"}
    assert main(["regress", str(logs["a"]), "--baseline", str(base)]) == 0  # the window applies
    capsys.readouterr()
    assert main(["regress", str(logs["a"]), "--baseline", str(base), "--end", "30"]) == 2
    err = capsys.readouterr().err
    assert "--end 30" in err and "differs from the baseline's 35" in err
