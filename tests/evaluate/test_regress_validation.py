"""tcpest regress: damaged baselines and tolerances files are exit-2 errors, unavailable (null/NaN)
metrics are compared, and a check that compared nothing never reads as a pass."""
from __future__ import annotations

import json
import math

import pytest

import tcpest.workflows.regress as rg
from report_fixtures import shifted_truth_copy, write_pumping_log
from tcpest.errors import ConfigError
from tcpest.evaluate.regress import Tolerance, check_metric, format_table, load_tolerances
from tcpest.workflows.regress import regress
from tcpest_cli.main import main

PIPES = "observer"
WARMUP = "5"


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A real baseline of one small rigid-boom log, written by --update-baseline."""
    d = tmp_path_factory.mktemp("regress_validation")
    log = write_pumping_log(d / "pose.csv", T=20.0, fs=25.0, seed=3)
    baseline = d / "baseline.json"
    assert main(["regress", str(log), "--baseline", str(baseline), "--update-baseline",
                 "--pipelines", PIPES, "--warmup", WARMUP]) == 0
    return {"log": log, "baseline": baseline, "doc": json.loads(baseline.read_text())}


def _check(base, baseline, *extra):
    return main(["regress", str(base["log"]), "--baseline", str(baseline), "--pipelines", PIPES,
                 "--warmup", WARMUP, *extra])


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("tcpest: error: ") and "\n" not in err, err
    assert "internal error" not in err and "Traceback" not in err
    return err


def _damaged(base, tmp_path, edit, name="damaged.json", *, text=None):
    doc = json.loads(json.dumps(base["doc"]))
    if edit is not None:
        edit(doc)
    p = tmp_path / name
    p.write_text(text if text is not None else json.dumps(doc))
    return p


# --- tolerances -------------------------------------------------------------------------------

@pytest.mark.parametrize("value, key", [("{abs = nan}", "abs"), ("{rel = inf}", "rel"),
                                        ("{abs = -inf}", "abs"), ("{rel = -0.5}", "rel")])
def test_non_finite_or_negative_tolerance_is_exit_2_naming_file_and_key(base, tmp_path, capsys,
                                                                        value, key):
    tol = tmp_path / "tol.toml"
    tol.write_text(f'[tolerances]\n"*" = {value}\n')
    # a real regression (errors 0.3 m larger): a NaN/inf tolerance must not let it pass
    shifted = dict(base, log=shifted_truth_copy(base["log"], tmp_path / "s" / base["log"].name, 0.3))
    assert _check(shifted, base["baseline"], "--tolerances", str(tol)) == 2
    err = _one_line_error(capsys)
    assert str(tol) in err and f"tolerance '*'.{key}" in err
    assert ("must be finite" if "inf" in value or "nan" in value else "must not be negative") in err
    assert _check(shifted, base["baseline"]) == 3  # the regression is real
    with pytest.raises(ConfigError):
        load_tolerances(tol)


def test_unknown_tolerance_key_is_named_with_the_accepted_keys(tmp_path):
    tol = tmp_path / "tol.toml"
    tol.write_text('[tolerances]\n"*" = {abx = 1}\n')
    with pytest.raises(ConfigError, match=r"unknown key\(s\) abx in tolerance '\*'; known keys: abs, rel"):
        load_tolerances(tol)
    tol.write_text('[tolerances]\n"*" = {abs = 1, bogus = 2}\n')
    with pytest.raises(ConfigError, match=r"unknown key\(s\) bogus in"):
        load_tolerances(tol)
    tol.write_text('[tolerances]\n"*" = {}\n')
    with pytest.raises(ConfigError, match="is empty"):
        load_tolerances(tol)
    tol.write_text('[tolerances]\n"*" = {abs = 0, rel = 0.5}\n')  # 0 is allowed (exact match)
    assert load_tolerances(tol)[0] == ("*", Tolerance(abs=0.0, rel=0.5))


# --- baseline structure -----------------------------------------------------------------------

def _metric0(doc):
    return next(iter(doc["logs"]["pose.csv"]["metrics"]))


DAMAGES = {
    "array": (None, "[]", "holds an array, not an object"),
    "no_metrics": (lambda d: d["logs"]["pose.csv"].pop("metrics"), None, "'pose.csv' has no \"metrics\""),
    "metrics_number": (lambda d: d["logs"]["pose.csv"].update(metrics=5), None,
                       "'pose.csv' \"metrics\" is a number, not an object"),
    "metrics_empty": (lambda d: d["logs"]["pose.csv"].update(metrics={}), None, "\"metrics\" is empty"),
    "metric_string": (lambda d: d["logs"]["pose.csv"]["metrics"].update({_metric0(d): "abc"}), None,
                      "is a string \"abc\", not a number or null"),
    "metric_bool": (lambda d: d["logs"]["pose.csv"]["metrics"].update({_metric0(d): True}), None,
                    "is a boolean"),
    "entry_list": (lambda d: d["logs"].update({"pose.csv": [1, 2]}), None, "'pose.csv' is an array"),
    "logs_list": (lambda d: d.update(logs=[]), None, '"logs" must be an object'),
    "sha_number": (lambda d: d["logs"]["pose.csv"].update(sha256=7), None, '"sha256" is a number'),
    "negative_rmse": (lambda d: d["logs"]["pose.csv"]["metrics"].update(
        {next(k for k in d["logs"]["pose.csv"]["metrics"] if k.endswith(".rmse")): -0.01}), None,
        "is -0.01, but an error statistic is never negative"),
}


@pytest.mark.parametrize("case", sorted(DAMAGES))
def test_damaged_baseline_is_a_one_line_exit_2_error(base, tmp_path, capsys, case):
    edit, text, what = DAMAGES[case]
    p = _damaged(base, tmp_path, edit, text=text)
    before = p.read_bytes()
    assert _check(base, p) == 2
    err = _one_line_error(capsys)
    assert err.startswith(f"tcpest: error: {p}: ") and what in err, err
    assert "--update-baseline" in err
    assert p.read_bytes() == before  # never modified


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_baseline_metric_is_exit_2(base, tmp_path, capsys, literal):
    """regress writes unavailable metrics as null, never NaN: a NaN in the file is damage."""
    key = _metric0(base["doc"])
    doc = json.loads(json.dumps(base["doc"]))
    doc["logs"]["pose.csv"]["metrics"][key] = "@@"
    p = _damaged(base, tmp_path, None, text=json.dumps(doc).replace('"@@"', literal))
    assert _check(base, p) == 2
    err = _one_line_error(capsys)
    assert str(p) in err and "'pose.csv'" in err and repr(key) in err and "finite" in err


def test_damaged_entry_of_a_log_not_rerun_blocks_even_the_update(base, tmp_path, capsys):
    def edit(d):
        d["logs"]["other.csv"] = {"kind": "truth"}
    p = _damaged(base, tmp_path, edit)
    before = p.read_bytes()
    assert _check(base, p, "--update-baseline") == 2  # would be kept as it is: refuse
    assert "'other.csv' has no \"metrics\"" in _one_line_error(capsys)
    assert p.read_bytes() == before


def test_update_replaces_a_damaged_entry_of_a_rerun_log(base, tmp_path, capsys):
    p = _damaged(base, tmp_path, lambda d: d["logs"]["pose.csv"].update(metrics=5))
    assert _check(base, p, "--update-baseline") == 0
    out = capsys.readouterr().out
    assert "not compared, replaced" in out and "all metrics within tolerance" not in out
    assert json.loads(p.read_text())["logs"] == base["doc"]["logs"]  # same code, same metrics
    assert _check(base, p) == 0


# --- unavailable metrics: null in the baseline, NaN in a run ----------------------------------

def test_check_metric_unavailable_on_one_side_is_a_regression():
    tol = Tolerance(abs=1.0, rel=1.0)  # generous: availability is not a matter of tolerance
    nan = math.nan
    r = check_metric("p.y_tcp.amp_ratio", None, 0.9, tol, in_baseline=True)
    assert r["status"] == "regression" and r["note"] == "unavailable in the baseline"
    assert check_metric("p.y_tcp.amp_ratio", nan, 0.9, tol)["status"] == "regression"
    r = check_metric("p.y_tcp.amp_ratio", 0.9, nan, tol)
    assert r["status"] == "regression" and r["note"] == "unavailable now"
    assert check_metric("p.y_tcp.amp_ratio", 0.9, math.inf, tol)["status"] == "regression"
    assert check_metric("p.y_tcp.amp_ratio", None, nan, tol, in_baseline=True)["status"] == "ok"
    assert check_metric("p.y_tcp.amp_ratio", nan, nan, tol)["status"] == "ok"
    # absence is still 'new' / 'missing'
    assert check_metric("p.y_tcp.amp_ratio", None, 0.9, tol)["status"] == "new"
    assert check_metric("p.y_tcp.amp_ratio", None, nan, tol, in_baseline=False)["status"] == "new"
    assert check_metric("p.y_tcp.amp_ratio", 0.9, None, tol)["status"] == "missing"


def test_null_baseline_metric_against_a_finite_value_is_exit_3(base, tmp_path, capsys):
    key = "observer.y_tcp.rmse"
    assert math.isfinite(base["doc"]["logs"]["pose.csv"]["metrics"][key])
    p = _damaged(base, tmp_path, lambda d: d["logs"]["pose.csv"]["metrics"].update({key: None}))
    out = tmp_path / "summary.json"
    assert _check(base, p, "--json-out", str(out)) == 3
    printed = capsys.readouterr().out
    assert "identical" not in printed and "all metrics within tolerance" not in printed
    row = {r["metric"]: r for r in json.loads(out.read_text())["logs"][0]["rows"]}[key]
    assert row["status"] == "regression" and row["baseline"] is None
    assert row["note"] == "unavailable in the baseline"
    line = next(x for x in printed.splitlines() if x.strip().startswith(key + " "))
    assert "null" in line and "regression" in line


def test_unavailable_metric_round_trips_through_the_baseline(tmp_path, monkeypatch):
    """--update-baseline writes NaN as null; null vs NaN is ok, null vs a number regresses."""
    log = tmp_path / "x.csv"
    log.write_text("not read: measure_log is replaced\n")
    current = {"p.y_tcp.rmse": 0.01, "p.y_tcp.amp_ratio": math.nan}

    def fake_measure(task):
        return {"metrics": dict(current), "kind": "truth", "sha256": "0" * 64, "notes": []}

    monkeypatch.setattr(rg, "measure_log", fake_measure)
    b = tmp_path / "b.json"
    s = regress([log], b, pipelines=["p"], update=True)
    assert s["exit_code"] == 0
    assert "no metric compared" in format_table(s)  # nothing was compared: not a pass claim
    assert json.loads(b.read_text())["logs"]["x.csv"]["metrics"] == {"p.y_tcp.rmse": 0.01,
                                                                      "p.y_tcp.amp_ratio": None}
    s = regress([log], b, pipelines=["p"])
    assert s["exit_code"] == 0 and {r["status"] for r in s["logs"][0]["rows"]} == {"ok"}
    current["p.y_tcp.amp_ratio"] = 1.0
    s = regress([log], b, pipelines=["p"])
    assert s["exit_code"] == 3
    assert {r["metric"]: r["status"] for r in s["logs"][0]["rows"]}["p.y_tcp.amp_ratio"] == "regression"


def test_a_log_without_any_metric_is_a_processing_error_not_an_empty_baseline(tmp_path, monkeypatch,
                                                                            capsys):
    """A log without truth whose pipelines give no finite height has no metric: exit 1, and no
    baseline with an empty entry (which would make every later check vacuous) is written."""
    import tcpest.runner as runner
    log = write_pumping_log(tmp_path / "field.csv", T=20.0, fs=25.0, truth=False)
    monkeypatch.setattr(runner, "field_metrics", lambda t, heights, warmup: {})
    b = tmp_path / "b.json"
    assert main(["regress", str(log), "--baseline", str(b), "--update-baseline", "--pipelines", PIPES,
                 "--warmup", WARMUP]) == 1
    out = capsys.readouterr().out
    assert "no metric could be computed" in out and "processing error" in out
    assert not b.exists()


# --- "0/N compared" never reads as a pass -----------------------------------------------------

def test_format_table_never_claims_a_pass_when_nothing_was_compared():
    rows = [{"metric": f"p.y_tcp.m{i}", "baseline": None, "current": 1.0, "delta": None,
             "rel": None, "allowed": None, "status": "new"} for i in range(3)]
    summary = {"logs": [{"key": "x.csv", "status": "ok", "rows": rows}], "exit_code": 0,
               "baseline": "b.json"}
    text = format_table(summary)
    assert "0/0 metrics within tolerance (3 new, not in the baseline)" in text
    assert "all metrics within tolerance" not in text and "no metric compared" in text
    summary["logs"].append({"key": "y.csv", "status": "ok", "rows": [dict(rows[0], status="ok",
                                                                          baseline=1.0)]})
    assert "regress: all metrics within tolerance" in format_table(summary)


def test_entry_that_shares_no_metric_with_the_baseline_is_a_regression(base, tmp_path):
    """Every baseline metric is 'missing' and every current one 'new': exit 3, not 0."""
    def edit(d):
        m = d["logs"]["pose.csv"]["metrics"]
        d["logs"]["pose.csv"]["metrics"] = {"zz." + k: v for k, v in m.items()}
    p = _damaged(base, tmp_path, edit)
    assert _check(base, p) == 3
