"""The run engine: run_pipelines, write_run / load_run round trip, no-truth behaviour."""
import json

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import EstimatorError, OutputExistsError
from tcpest.runfolder import load_run_folder, write_run
from tcpest.runner import NO_TRUTH_NOTE, run_pipelines

BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))
PIPES = ["accel", "accel_lp", "observer", "cf", "cf3"]


def _log(truth=True, tcp=True):
    t = np.arange(0, 30, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    log = rigid_boom_log(BOOM, t, th, thd, thdd, noise_f=0.01, noise_omega=0.001, tcp=tcp)
    if not truth:
        log.truth = {}
    return log


@pytest.fixture(scope="module")
def run():
    return run_pipelines(_log(), BOOM, PIPES, {"observer": {"k_b": 2e-4}}, warmup=10.0)


def test_run_pipelines(run):
    assert run.pipelines == PIPES and list(run.results) == PIPES
    assert run.parameters["observer"] == {"k_theta": -5e-3, "k_b": 2e-4, "start": "fit"}
    assert run.parameters["cf"]["k_b"] == 2e-4  # cf's observer inherits [observer]
    assert set(run.metrics) >= {"pipelines", "log", "parameters"}
    assert run.metrics["log"]["n_segments"] == 4 and run.metrics["log"]["fs"] == pytest.approx(100)
    assert run.warmup == 10.0 and run.notes == []


def test_write_and_load_round_trip(run, tmp_path):
    out = write_run(run, tmp_path / "r")
    loaded = load_run_folder(out)
    est = loaded.estimates.frame
    assert list(est.columns[:5]) == ["t", "y_tcp_accel", "x_tcp_accel", "theta1_accel", "theta2_accel"]
    for name, r in run.results.items():
        assert np.allclose(est[f"y_tcp_{name}"], r.y_tcp, rtol=1e-9, atol=1e-12)
    assert np.allclose(est["bias3_observer"], run.results["observer"].channels["bias3"], atol=1e-12)
    assert "a_y_cf" in est.columns and "true_y_tcp" in est.columns
    assert loaded.metrics.stat("cf", "rmse") == pytest.approx(
        run.metrics["pipelines"]["cf"]["y_tcp"]["rmse"])
    assert loaded.missing == () and loaded.notes == ()  # every key written, read back
    info, settings = loaded.info, loaded.settings
    assert info.versions["numpy"] == np.__version__ and info.date and info.notes == run.notes
    assert info.log.n_samples == run.log.n_samples and info.log.fs == pytest.approx(100)
    assert settings.pipelines == list(PIPES) and settings.warmup == run.warmup == loaded.warmup
    assert settings.parameters == json.loads(json.dumps(run.parameters))
    assert info.boom.segment_lengths == [9.0, 8.0, 8.0, 7.5]
    assert info.pipeline_info["observer"]["error_dynamics"][0]["k_b"] == 2e-4
    assert set(info.runtime_s) == set(PIPES)


def test_estimates_mcap_round_trip(run, tmp_path):
    from tcpest.io.mcap_json import read_series
    out = write_run(run, tmp_path / "r")
    series = read_series(out / "estimates.mcap")
    obs = series["/tcpest/estimate/observer"]
    assert np.allclose(obs["y_tcp"], run.results["observer"].y_tcp, atol=1e-12)
    assert np.allclose(obs["theta2"], run.results["observer"].theta[:, 1], atol=1e-12)
    assert np.allclose(series["/tcpest/truth"]["true_y_tcp"], run.log.truth["true_y_tcp"])


def test_refuses_to_overwrite(run, tmp_path):
    write_run(run, tmp_path / "r")
    with pytest.raises(OutputExistsError):
        write_run(run, tmp_path / "r")
    write_run(run, tmp_path / "r", force=True)


def test_no_truth_writes_no_metrics_and_says_why(tmp_path):
    r = run_pipelines(_log(truth=False), BOOM, ["accel", "observer"])
    assert r.metrics is None and NO_TRUTH_NOTE in r.notes
    out = write_run(r, tmp_path / "r")
    assert not (out / "metrics.json").exists()
    info = json.loads((out / "run.json").read_text())
    assert NO_TRUTH_NOTE in info["notes"] and info["has_truth"] is False


def test_missing_tcp_imu_skip_or_error():
    log = _log(tcp=False)
    with pytest.raises(EstimatorError, match="TCP accelerometer"):
        run_pipelines(log, BOOM, ["observer", "cf"], warmup=10)
    r = run_pipelines(log, BOOM, ["observer", "cf"], warmup=10, skip_unavailable=True)
    assert r.pipelines == ["observer"] and any("cf skipped" in n for n in r.notes)


def test_ekf_rts_starts_from_the_ekf_table():
    from tcpest.estimate.params import params_from_tables
    params = params_from_tables({"ekf": {"trans_accel_std": 0.2, "height_crossover": 0.4},
                                 "ekf_rts": {"height_crossover": 0.3}})
    assert (params.ekf_rts.trans_accel_std, params.ekf_rts.height_crossover) == (0.2, 0.3)
    assert (params.ekf.trans_accel_std, params.ekf.height_crossover) == (0.2, 0.4)
    assert params_from_tables({}).ekf_rts == params_from_tables({}).ekf


def test_estimates_csv_keeps_absolute_time_stamps_exact(tmp_path):
    """Epoch time stamps (1.7e9 s at 100 Hz) must survive estimates.csv exactly; the estimates
    themselves are written to 10 significant digits."""
    import numpy as np
    import pandas as pd

    from synth import rigid_boom_log, sine_motion
    from tcpest.boom import load_boom
    from tcpest.runfolder import write_run
    from tcpest.runner import run_pipelines
    boom = load_boom()
    t = 1.7657e9 + np.arange(0, 30, 0.01)
    th, thd, thdd = sine_motion(t - t[0], [0.5, 0.2, -0.1, -0.3], [0.003] * 4, [0.3] * 4)
    log = rigid_boom_log(boom, t, th, thd, thdd)
    run = run_pipelines(log, boom, ["accel", "observer"], warmup=5.0)
    write_run(run, tmp_path / "r")
    back = pd.read_csv(tmp_path / "r" / "estimates.csv")
    np.testing.assert_array_equal(back["t"].to_numpy(), log.t)
    assert len(np.unique(back["t"])) == log.n_samples


@pytest.mark.parametrize("truth", [True, False])
@pytest.mark.parametrize("warmup", [-5.0, -1e-9, float("nan"), float("inf"), float("-inf")])
def test_bad_warmup_refused_with_or_without_truth(truth, warmup):
    from tcpest.errors import UsageError
    with pytest.raises(UsageError, match="--warmup must be a finite number >= 0") as exc:
        run_pipelines(_log(truth=truth), BOOM, ["accel"], warmup=warmup)
    assert "\n" not in str(exc.value)


def test_bad_warmup_on_no_truth_log_cli_exit_2(tmp_path, capsys):
    from tcpest.io import write_log
    from tcpest_cli.main import main
    f = tmp_path / "nt.csv"
    write_log(_log(truth=False), f)
    for w in ("-5", "nan", "inf"):
        out = tmp_path / f"r{w}"
        assert main(["run", str(f), "--out", str(out), f"--warmup={w}"]) == 2
        assert not out.exists()
    err = capsys.readouterr().err
    assert err.count("--warmup must be a finite number >= 0") == 3


def test_zero_warmup_on_no_truth_log_runs():
    r = run_pipelines(_log(truth=False), BOOM, ["accel"], warmup=0)
    assert r.warmup == 0.0 and r.metrics is None


def test_estimates_mcap_time_stamps_and_message_counts(run, tmp_path):
    """One message per sample and topic, JSON t == log.t exactly, log_time = publish_time =
    round(t * 1e9) ns in sample order (the MCAP is time-aligned with the input)."""
    from collections import defaultdict

    from mcap.reader import make_reader

    from tcpest.io.mcap_json import read_series
    out = write_run(run, tmp_path / "r")
    n = run.log.n_samples
    expected_topics = {f"/tcpest/estimate/{p}" for p in run.pipelines} | {"/tcpest/truth"}
    log_times, pub_times, body_t = defaultdict(list), defaultdict(list), defaultdict(list)
    with open(out / "estimates.mcap", "rb") as fh:
        reader = make_reader(fh)
        stats = reader.get_summary().statistics
        for _schema, channel, msg in reader.iter_messages(log_time_order=False):
            log_times[channel.topic].append(msg.log_time)
            pub_times[channel.topic].append(msg.publish_time)
            body_t[channel.topic].append(json.loads(msg.data)["t"])
    assert set(log_times) == expected_topics
    ns = [round(v * 1e9) for v in run.log.t.tolist()]
    for topic in expected_topics:
        assert len(log_times[topic]) == n
        assert log_times[topic] == ns and pub_times[topic] == ns
        np.testing.assert_array_equal(np.array(body_t[topic]), run.log.t)
    assert stats.message_count == n * len(expected_topics)
    series = read_series(out / "estimates.mcap")
    for topic in expected_topics:
        np.testing.assert_array_equal(series[topic]["t"], run.log.t)
        assert all(v.shape == (n,) for v in series[topic].values())


def test_estimates_mcap_keeps_epoch_time_stamps_exact(tmp_path):
    from mcap.reader import make_reader

    from tcpest.io.mcap_json import read_series
    t = 1.7657e9 + np.arange(0, 3, 0.01)
    th = np.tile([0.5, 0.2, -0.1, -0.3], (t.size, 1))
    log = rigid_boom_log(BOOM, t, th, 0 * th, 0 * th)
    out = write_run(run_pipelines(log, BOOM, ["accel"], warmup=1.0), tmp_path / "r")
    np.testing.assert_array_equal(read_series(out / "estimates.mcap")["/tcpest/estimate/accel"]["t"], t)
    with open(out / "estimates.mcap", "rb") as fh:
        times = [m.log_time for _s, c, m in make_reader(fh).iter_messages(log_time_order=False)
                 if c.topic == "/tcpest/estimate/accel"]
    assert times == [round(v * 1e9) for v in t.tolist()] and len(times) == t.size


def test_run_folder_has_normal_permissions(run, tmp_path):
    import os
    mask = os.umask(0o022)
    try:
        write_run(run, tmp_path / "r")
    finally:
        os.umask(mask)
    assert (tmp_path / "r").stat().st_mode & 0o777 == 0o755
    for f in (tmp_path / "r").iterdir():
        assert f.stat().st_mode & 0o777 == 0o644, f.name
