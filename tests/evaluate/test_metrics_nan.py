"""NaN in truth/estimates: dyn_* per finite stretch (eq. 21), counts and notes; warm-up limits;
run folders of logs with negative time stamps; damaged estimates.csv refused."""
import json
from pathlib import Path
import warnings

import numpy as np
import pandas as pd
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import InputError, UsageError
from tcpest.estimate.result import PipelineResult
from tcpest.evaluate.metrics import (compute_metrics, stretch_dynamic_error, warmup_mask)
from tcpest.io.csvlog import write_csv
from tcpest.runfolder import load_run_folder, write_run
from tcpest.runner import run_pipelines
from tcpest_cli.main import main

FS = 100.0
BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))
W_P = 2 * np.pi * 0.3  # rad/s, the pumping frequency


def _log(duration=120.0, t0=0.0):
    t = t0 + np.arange(0, duration, 1 / FS)
    th, thd, thdd = sine_motion(t - t0, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    return rigid_boom_log(BOOM, t, th, thd, thdd)


def _err(t):
    """Estimate error: offset, slow drift and a 1 cm oscillation at the pumping frequency."""
    return 0.05 + 0.002 * (t - t[0]) + 0.01 * np.sin(W_P * t + 0.3)


def _result(log, dy):
    return PipelineResult(name="a", t=log.t, y_tcp=log.truth["true_y_tcp"] + dy,
                          x_tcp=log.truth["true_x_tcp"])


def _with_nan_truth(log, idx):
    y = log.truth["true_y_tcp"].copy()
    y[idx] = np.nan
    log.truth["true_y_tcp"] = y
    return log


def _highpass_loop(x, fs, w):
    """s/(s + w), bilinear, as its difference equation, started at rest on x[0]."""
    k = 2 * fs
    b, a = k / (k + w), (k - w) / (k + w)
    y = np.zeros(len(x))
    for i in range(1, len(x)):
        y[i] = b * (x[i] - x[i - 1]) + a * y[i - 1]
    return y


def test_stretch_dynamic_error_against_plain_loop():
    t = np.arange(0, 60, 1 / FS)
    err = _err(t)
    err[[1000, 1001, 3000, 5200]] = np.nan  # stretches 0-10 s, 10.02-30 s, 30.01-52 s, 52.01-60 s
    got = stretch_dynamic_error(err, t, [slice(0, t.size)], FS, 1.0)
    ref = np.full(t.size, np.nan)
    ok = np.isfinite(err)
    starts = np.flatnonzero(ok & ~np.concatenate([[False], ok[:-1]]))
    for a in starts:
        b = a
        while b < t.size and ok[b]:
            b += 1
        d = _highpass_loop(err[a:b], FS, 1.0)
        keep = t[a:b] >= t[a] + 5.0
        ref[a:b][keep] = d[keep]
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    np.testing.assert_allclose(got[~np.isnan(ref)], ref[~np.isnan(ref)], rtol=0, atol=1e-12)
    # the last stretch (52.01-60 s) keeps only its samples from 57.01 s on
    assert np.isnan(got[(t > 52) & (t < 57)]).all() and np.isfinite(got[t > 57.02]).all()


def test_dyn_rmse_with_sprinkled_truth_nans_stays_at_clean_value():
    clean = _log()
    dy = _err(clean.t)
    m0 = compute_metrics(clean, {"a": _result(clean, dy)}, 20.0)["pipelines"]["a"]["y_tcp"]
    # physics: the 1 cm sine through s/(s+1) (offset and ramp removed in steady state up to
    # 0.002 m/s * 1 s = 2 mm of constant dynamic error)
    h = W_P / np.hypot(W_P, 1.0)
    assert m0["dyn_rmse"] == pytest.approx(np.hypot(0.01 * h / np.sqrt(2), 0.002), rel=0.02)
    rng = np.random.default_rng(3)
    idx = np.sort(rng.choice(np.arange(2000, clean.n_samples), 6, replace=False))
    log = _with_nan_truth(_log(), idx)
    m = compute_metrics(log, {"a": _result(log, dy)}, 20.0)
    y = m["pipelines"]["a"]["y_tcp"]
    assert y["dyn_rmse"] == pytest.approx(m0["dyn_rmse"], rel=0.05)
    assert y["dyn_std"] == pytest.approx(m0["dyn_std"], rel=0.05)
    assert y["n"] == m0["n"] - 6 and y["n_missing"] == 6 and m0["n_missing"] == 0
    assert 0 < y["dyn_n"] < y["n"]
    assert y["rmse"] == pytest.approx(m0["rmse"], rel=0.01)
    assert any("true_y_tcp is NaN/inf in 6 of" in n for n in m["notes"])
    assert m0["dyn_n"] == m0["n"] and compute_metrics(
        clean, {"a": _result(clean, dy)}, 20.0)["notes"] == []


def test_every_4th_truth_nan_gives_null_dyn_with_reason_not_zero():
    log = _with_nan_truth(_log(40.0), slice(0, None, 4))
    dy = _err(log.t)
    m = compute_metrics(log, {"a": _result(log, dy)}, 20.0)
    y = m["pipelines"]["a"]["y_tcp"]
    assert y["dyn_rmse"] is None and y["dyn_n"] == 0  # not a falsely small number
    assert y["n"] == 1500 and y["n_missing"] == 500  # static stats skip the NaN samples
    assert y["rmse"] == pytest.approx(np.sqrt(np.mean(dy[(log.t >= 20)] ** 2)), rel=0.01)
    assert any(n.startswith("dyn_* of y_tcp null for a:") for n in m["notes"])


def test_estimate_nan_counted_and_noted():
    log = _log(60.0)
    dy = _err(log.t)
    dy[4000:4010] = np.nan
    m = compute_metrics(log, {"a": _result(log, dy)}, 20.0)
    assert m["pipelines"]["a"]["y_tcp"]["n_missing"] == 10
    assert any(n.startswith("pipeline a: estimate NaN/inf") for n in m["notes"])


def test_warmup_equal_to_log_or_leaving_one_sample_refused():
    t = np.arange(3001) / FS  # 0 .. 30 s
    with pytest.raises(UsageError, match="not shorter than the log"):
        warmup_mask(t, 30.0)
    with pytest.raises(UsageError, match="leaves 1 sample"):
        warmup_mask(t, 29.995)
    assert warmup_mask(t, 29.99).sum() == 2


def test_all_nan_truth_has_note(tmp_path):
    log = _with_nan_truth(_log(30.0), slice(None))
    run = run_pipelines(log, BOOM, ["observer"], warmup=10.0)
    assert run.metrics["pipelines"]["observer"]["y_tcp"]["rmse"] is None
    note = "true_y_tcp is NaN/inf in all 2000 samples after the warm-up: its error statistics are null"
    assert note in run.notes and note in run.metrics["notes"]
    out = write_run(run, tmp_path / "r")
    assert note in json.loads((out / "run.json").read_text())["notes"]
    assert note in json.loads((out / "metrics.json").read_text())["notes"]


def test_cli_warmup_equal_to_log_exits_2(tmp_path, capsys):
    src = tmp_path / "log.csv"
    write_csv(_log(30.01), src)  # 3001 samples, 0 .. 30 s
    rc = main(["run", str(src), "--out", str(tmp_path / "o"), "--warmup", "30", "-q"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and f"{src}: warm-up of 30 s" in err
    assert not (tmp_path / "o").exists()


def test_negative_times_run_without_mcap(tmp_path):
    log = _log(30.0, t0=-10.0)
    log.meta.source = str(tmp_path / "neg.csv")
    run = run_pipelines(log, BOOM, ["observer"], warmup=5.0)
    with pytest.warns(UserWarning) as rec:
        out = write_run(run, tmp_path / "o")  # does not fail
    msgs = [str(w.message) for w in rec]
    assert len(msgs) == 1 and msgs[0].startswith(f"{tmp_path / 'neg.csv'}: estimates.mcap not "
                                                 "written")
    assert "t >= 0" in msgs[0] and ".tmp" not in msgs[0] and "\n" not in msgs[0]
    assert sorted(p.name for p in out.iterdir()) == [".tcpest-files", "estimates.csv", "metrics.json",
                                                     "run.json"]
    info = json.loads((out / "run.json").read_text())
    assert "estimates.mcap" not in info["files"] and msgs[0] in info["notes"]
    est = load_run_folder(out).estimates.frame
    assert est["t"].iloc[0] == pytest.approx(-10.0) and len(est) == log.n_samples


@pytest.fixture()
def run_dir(tmp_path):
    run = run_pipelines(_log(30.0), BOOM, ["observer", "cf3"], warmup=10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # t >= 0: no warning
        return write_run(run, tmp_path / "r")


def test_renamed_estimate_column_is_a_damaged_run_folder(run_dir):
    assert set(load_run_folder(run_dir).estimates.frame.columns) >= {"y_tcp_cf3", "x_tcp_observer"}
    p = run_dir / "estimates.csv"
    text = p.read_text()
    p.write_text(text.replace("y_tcp_cf3", "y_tcp_zzz", 1))
    with pytest.raises(InputError, match=r"damaged run folder \(estimates.csv lacks column\(s\) "
                                         r"y_tcp_cf3 .*; rerun") as exc:
        load_run_folder(run_dir)
    assert "\n" not in str(exc.value)


def test_non_numeric_estimate_is_a_damaged_run_folder(run_dir):
    p = run_dir / "estimates.csv"
    df = pd.read_csv(p)
    col = df.columns.get_loc("y_tcp_observer")
    lines = p.read_text().splitlines(keepends=True)
    cells = lines[3].split(",")
    cells[col] = "abc"
    lines[3] = ",".join(cells)
    p.write_text("".join(lines))
    with pytest.raises(InputError, match=r"estimates.csv: non-numeric value 'abc' in column "
                                         r"y_tcp_observer, data row 3\); rerun"):
        load_run_folder(run_dir)


def test_report_and_compare_refuse_the_damaged_estimates_csv(tmp_path, capsys):
    """load_run_folder (report, compare, batch) runs the same run-folder check."""
    import shutil

    src = Path(__file__).resolve().parents[2] / "sample_logs" / "pose1.csv"
    run = tmp_path / "r"
    assert main(["run", str(src), "--out", str(run), "--pipelines", "observer,cf3", "-q"]) == 0
    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    text = (bad / "estimates.csv").read_text().splitlines()
    text[0] = text[0].replace("y_tcp_cf3", "y_tcp_zzz")
    (bad / "estimates.csv").write_text("\n".join(text) + "\n")
    with pytest.raises(InputError, match="lacks column"):
        load_run_folder(bad)
    capsys.readouterr()
    assert main(["report", str(bad), "--force"]) == 2
    assert main(["compare", str(run), str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert all("damaged run folder" in line for line in err) and len(err) == 2
