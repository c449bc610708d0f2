"""tcpest tune: optimal parameters that follow from the noise (closed form, Kalman design), never
worse than the start, validation logs kept out of the fit, the params file, the command."""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy import linalg, signal

from report_fixtures import pumping_log
from tcpest.boom import boom_from_dict, load_boom
from tcpest.conventions import G
from tcpest.errors import UsageError
from tcpest.estimate.params import load_params, params_from_tables
from tcpest.io import read_log, write_log
from tcpest.log import LogMeta, SensorLog
from tcpest.runner import run_pipelines
from tcpest.tomlfile import toml_text
from tcpest.workflows import tune as tune_mod
from tcpest.workflows import tune_logs, tune_results
from tcpest.workflows.tune import output_tables, tune, write_params
from tcpest_cli.main import main

FS = 40.0  # Hz (10 s blocks of the sensor check: a multiple of 8 samples)
T = 1.0 / FS
L, H0, THETA0 = 10.0, 2.0, 0.3  # one rigid segment, its length, joint height, mean inclination


def one_segment_boom(tmp_path) -> Path:
    f = tmp_path / "one.toml"
    f.write_text(f"[boom]\nbase_height = {H0}\nsegment_lengths = [{L}]\n")
    return f


def one_segment_log(theta, theta_a, omega, tcp=None) -> SensorLog:
    """A rigid one-segment boom: accelerometer inclination theta_a = atan2(f_xi, f_zeta)."""
    kw = {} if tcp is None else {"tcp_f_xi": tcp[0], "tcp_f_zeta": tcp[1]}
    t = np.arange(theta.size) * T
    truth = {"true_y_tcp": H0 + L * np.sin(theta), "true_x_tcp": L * np.cos(theta),
             "true_theta1": theta}
    return SensorLog(t=t, f_xi=(G * np.sin(theta_a))[:, None],
                     f_zeta=(G * np.cos(theta_a))[:, None], omega=omega[:, None], truth=truth,
                     meta=LogMeta(source="<synthetic>", format="synthetic", dt=T), **kw)


# -- optimum known in closed form: the cf3 corner -----------------------------------------------

R_ANGLE, GYRO, ACCEL = 0.01, 0.002, 0.1  # white noise: rad, rad/s, m/s^2 (both TCP axes)
K_THETA, K_B = -0.2, 5e-3  # a wide-band observer: its error is nearly white up to ~10 rad/s


def cf3_log(seed: int, duration: float = 600.0) -> SensorLog:
    """A boom at rest: white accelerometer-angle and gyro noise on the segment, white noise on
    both axes of the TCP accelerometer."""
    rng = np.random.default_rng(seed)
    n = int(duration * FS)
    theta = np.full(n, THETA0)
    tcp = (G * np.sin(THETA0) + ACCEL * rng.standard_normal(n),
           G * np.cos(THETA0) + ACCEL * rng.standard_normal(n))
    return one_segment_log(theta, theta + R_ANGLE * rng.standard_normal(n),
                           GYRO * rng.standard_normal(n), tcp)


def _observer_error_spectrum():
    """Frequencies (rad/s) and the spectrum of L cos(theta0) x the observer's angle error: eq.
    (27) written out, e_{k+1} = A e_k + b_v v_k + b_n n_k with e = (theta_hat - theta, b_hat - b),
    A = [[1 + k_theta, -T], [k_b, 1]], b_v = -(k_theta, k_b), b_n = (T, 0); the first row of
    (zI - A)^-1 in closed form (det = (z - 1 - k_theta)(z - 1) + T k_b)."""
    nu = np.geomspace(1e-6, math.pi * FS * (1 - 1e-9), 20000)  # rad/s
    z = np.exp(1j * nu * T)
    det = (z - 1 - K_THETA) * (z - 1) + T * K_B
    h_v = (-K_THETA * (z - 1) + T * K_B) / det
    h_n = T * (z - 1) / det
    s_kin = (L * math.cos(THETA0)) ** 2 * (abs(h_v) ** 2 * R_ANGLE ** 2 + abs(h_n) ** 2 * GYRO ** 2)
    return nu, s_kin


def cf3_error_variance(w: float) -> float:
    """Variance of cf3's height error at corner w, from the noise spectra (independent of the
    code): the observer's angle error through eq. (27) written out here, the two paths of cf3
    bilinear at FS from their continuous forms, integrated over the discrete band."""
    nu, s_kin = _observer_error_spectrum()
    den = [1.0, 3 * w, 3 * w ** 2, w ** 3]
    bk, ak = signal.bilinear([3 * w, 3 * w ** 2, w ** 3], den, FS)
    ba, aa = signal.bilinear([1.0, 0.0], den, FS)
    f_kin = signal.freqz(bk, ak, worN=nu, fs=2 * math.pi * FS)[1]
    f_acc = signal.freqz(ba, aa, worN=nu, fs=2 * math.pi * FS)[1]
    # discrete white noise of variance s^2 through H: (T / pi) int_0^{pi FS} |H|^2 s^2 d nu
    psd = abs(f_kin) ** 2 * s_kin + abs(f_acc) ** 2 * ACCEL ** 2
    return float(np.trapezoid(psd, nu) * T / math.pi)


@pytest.fixture(scope="module")
def cf3_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cf3")
    boom = one_segment_boom(d)
    start = d / "start.toml"
    start.write_text(f"[cf3]\nk_theta = {K_THETA}\nk_b = {K_B}\n")
    return boom, start, [write_log(cf3_log(seed), d / f"rest{seed}.csv") for seed in (1, 2)]


def test_cf3_corner_is_the_closed_form_optimum(cf3_files):
    """The tuned corner of cf3 is where the error spectrum of its two paths gives the least
    variance (computed by the test from the noise figures), within the spread of 2 x 600 s."""
    boom, start, logs = cf3_files
    res = tune(logs, "cf3", objective="rmse", boom=boom, params=start, warmup=30.0)
    grid = np.geomspace(0.05, 5.0, 400)
    var = [cf3_error_variance(w) for w in grid]
    w_best = float(grid[int(np.argmin(var))])
    assert 0.3 < w_best < 1.2  # the corner lies inside the box, far from the default 0.2
    w = res.pipelines[0].tuned["w"]
    assert w == pytest.approx(w_best, rel=0.15)
    assert cf3_error_variance(w) <= 1.02 * min(var)  # as good as the optimum to 1 %
    # and the measured error is the one the spectra predict (the model of the test is right)
    measured = res.pipelines[0].after[0]["rmse"]
    assert measured == pytest.approx(math.sqrt(cf3_error_variance(w)), rel=0.1)


# -- optimum from a Kalman design: the observer's gains -----------------------------------------

SIGMA_G, SIGMA_B, SIGMA_A = 0.02, 2e-4, 0.02  # gyro white (rad/s), bias walk per sample, angle


def kalman_gains() -> tuple[float, float, np.ndarray]:
    """Steady-state predictor gains of the observer's model x = (theta, b): theta' = theta +
    T (omega - b) - T n, b' = b + w, theta_a = theta + v. Eq. (27) is this predictor with
    K = -(k_theta, k_b), its estimate at k the prediction from inputs up to k - 1."""
    F = np.array([[1.0, -T], [0.0, 1.0]])
    Hm = np.array([[1.0, 0.0]])
    Q = np.diag([(T * SIGMA_G) ** 2, SIGMA_B ** 2])
    R = np.array([[SIGMA_A ** 2]])
    P = linalg.solve_discrete_are(F.T, Hm.T, Q, R)
    K = F @ P @ Hm.T / (Hm @ P @ Hm.T + R)
    return -float(K[0, 0]), -float(K[1, 0]), P


def predicted_angle_variance(k_theta: float, k_b: float) -> float:
    """Steady-state variance of theta_hat - theta of eq. (27) with any gains (Lyapunov)."""
    A = np.array([[1 + k_theta, -T], [k_b, 1.0]])
    K = np.array([[-k_theta], [-k_b]])
    Q = np.diag([(T * SIGMA_G) ** 2, SIGMA_B ** 2]) + K @ K.T * SIGMA_A ** 2
    return float(linalg.solve_discrete_lyapunov(A, Q)[0, 0])


def observer_log(seed: int, duration: float = 1000.0) -> SensorLog:
    """theta integrates the true rate exactly (theta_k+1 = theta_k + T omega_k); the gyro adds
    a random-walk bias and white noise, the accelerometer angle white noise."""
    rng = np.random.default_rng(seed)
    n = int(duration * FS)
    t = np.arange(n) * T
    rate = 0.05 * np.sin(2 * np.pi * 0.1 * t) + 0.02 * np.sin(2 * np.pi * 0.37 * t)
    theta = THETA0 + np.concatenate([[0.0], np.cumsum(rate[:-1]) * T])
    bias = 0.01 + np.concatenate([[0.0], np.cumsum(SIGMA_B * rng.standard_normal(n - 1))])
    omega = rate + bias + SIGMA_G * rng.standard_normal(n)
    return one_segment_log(theta, theta + SIGMA_A * rng.standard_normal(n), omega)


def test_observer_gains_are_the_steady_state_kalman_gains(tmp_path):
    kt_opt, kb_opt, P = kalman_gains()
    assert predicted_angle_variance(kt_opt, kb_opt) == pytest.approx(P[0, 0], rel=1e-9)
    log = write_log(observer_log(seed=4), tmp_path / "walk.csv")
    res = tune([log], "observer", objective="rmse", boom=one_segment_boom(tmp_path),
               warmup=100.0, budget=100)
    kt, kb = res.pipelines[0].tuned["k_theta"], res.pipelines[0].tuned["k_b"]
    assert kt == pytest.approx(kt_opt, rel=0.1)
    assert kb == pytest.approx(kb_opt, rel=0.35)  # the error is flat along k_b near the optimum
    assert predicted_angle_variance(kt, kb) <= 1.02 * P[0, 0]
    paper = predicted_angle_variance(-5e-3, 1e-4)
    assert paper > 2 * P[0, 0]  # the paper's gains are far from optimal for this noise
    before, after = res.pipelines[0].before[0]["rmse"], res.pipelines[0].after[0]["rmse"]
    slope = L * math.cos(THETA0)  # y_T error = L cos(theta) x angle error (small errors)
    # 900 s of an error with a ~2.3 s correlation time: the RMS scatters by ~4 % (1 sigma)
    assert after == pytest.approx(slope * math.sqrt(P[0, 0]), rel=0.1)
    assert after < before
    # on this very log, the tuned gains are at least as good as the Kalman gains themselves
    kalman = params_from_tables({"observer": {"k_theta": kt_opt, "k_b": kb_opt}}, "kalman")
    boom = load_boom(one_segment_boom(tmp_path))
    run = run_pipelines(read_log(log, boom), boom, ["observer"], kalman, warmup=100.0)
    assert after <= 1.005 * run.metrics["pipelines"]["observer"]["y_tcp"]["rmse"]


# -- the workflow ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pump_logs(tmp_path_factory):
    """Three short pumping logs of the default 4-segment boom and one of a 3-segment boom."""
    d = tmp_path_factory.mktemp("pump")
    logs = [write_log(pumping_log(T=40.0, fs=50.0, seed=s, gyro_bias=0.002 * s),
                      d / f"pump{s}.csv") for s in (1, 2, 3)]
    b3 = d / "boom3.toml"
    b3.write_text("[boom]\nbase_height = 3.0\nsegment_lengths = [10.0, 9.0, 8.0]\n")
    boom3 = boom_from_dict(tomllib.loads(b3.read_text()))
    other = write_log(pumping_log(T=40.0, fs=50.0, seed=7, boom=boom3), d / "three.csv")
    return logs, other, b3


def test_tuned_file_is_never_worse_and_is_what_run_reads(pump_logs, tmp_path):
    logs, _, _ = pump_logs
    res = tune(logs[:2], "observer,cf3", objective="dyn_rmse", budget=20, warmup=10.0)
    out = write_params(res, tmp_path / "tuned.toml")
    text = out.read_text()
    assert text.startswith("# tcpest tune, ")
    for g in res.logs:
        assert f"{g.path}  sha256 {g.sha256}" in text and len(g.sha256) == 64
    p = load_params(out)
    for pt in res.pipelines:
        assert res.total(pt, "after") <= res.total(pt, "before")
        for k, v in pt.tuned.items():
            assert getattr(p.of(pt.pipeline), k) == v
        # "after" is what `tcpest run --params` computes: metrics.json's numbers
        for g in res.logs:
            log = read_log(g.path)
            run = run_pipelines(log, _default_boom(), [pt.pipeline], p, warmup=10.0)
            got = run.metrics["pipelines"][pt.pipeline]["y_tcp"]["dyn_rmse"]
            assert got == pt.after[g.index]["dyn_rmse"]
    assert "# [observer] k_theta -0.005 -> " in text and "dyn_rmse" in text


def _default_boom():
    return load_boom(None)


def test_pipelines_not_tuned_keep_their_parameters():
    """Tuning [observer] (or [ekf]) must not change what cf/cf3 (or ekf_rts) run with."""
    raw = {"observer": {"k_b": 2e-4}, "cf": {"w_cf": 0.7}, "ekf": {"trans_accel_std": 0.3}}
    start = params_from_tables(raw, "start.toml")
    tuned = {"observer": {"k_theta": -2e-3, "k_b": 5e-4},
             "ekf": {"trans_accel_std": 0.05, "tcp_accel_noise_density": 4e-3}}
    tables, comments = output_tables(raw, start, tuned, 4)
    got = params_from_tables(tomllib.loads(toml_text(tables, comments)), "out.toml")
    for name in ("cf", "cf3", "ekf_attitude", "ekf_rts", "accel_lp"):
        assert got.of(name) == start.of(name) or name in ("cf", "cf3", "ekf_rts")
    assert got.observer.k_theta == -2e-3 and got.observer.k_b == 5e-4
    for name in ("cf", "cf3"):  # the gains they ran with, now written into their own tables
        assert (got.of(name).k_theta, got.of(name).k_b) == (-5e-3, 2e-4)
        assert tables[name]["k_theta"] == -5e-3
    assert got.cf.w_cf == 0.7
    assert got.ekf.trans_accel_std == 0.05 and got.ekf_rts.trans_accel_std == 0.3
    assert got.ekf_rts.tcp_accel_noise_density == start.ekf_rts.accel_noise_density
    assert "kept as before" in comments[("cf3", "k_b")]


def test_validation_logs_never_enter_the_fit(pump_logs, monkeypatch):
    """Every evaluation of the search reads only the training logs; with or without
    validation logs the search takes the same path to the same values."""
    logs, other, b3 = pump_logs
    calls = []
    real = tune_logs._log_value

    def spy(entry, params, objective):
        calls.append((entry.role, entry.path))
        return real(entry, params, objective)

    monkeypatch.setattr(tune_logs, "_log_value", spy)
    with_val = tune(logs[:2], "cf3", validate=[other], validate_boom=b3, budget=15,
                    warmup=10.0)
    n_eval = with_val.pipelines[0].evaluations
    assert calls and {role for role, _ in calls} == {"train"}
    assert sorted(set(p for _, p in calls)) == sorted(str(p) for p in logs[:2])
    assert len(calls) == 2 * n_eval  # two training logs per evaluation
    assert set(with_val.pipelines[0].before) == {0, 1, 2}  # validation: before and after
    calls.clear()
    without = tune(logs[:2], "cf3", budget=15, warmup=10.0)
    assert [h["values"] for h in without.pipelines[0].history] == [
        h["values"] for h in with_val.pipelines[0].history]
    assert without.pipelines[0].tuned == with_val.pipelines[0].tuned


def test_worker_processes_give_the_same_result(pump_logs):
    logs, _, _ = pump_logs
    one = tune(logs, "observer", budget=12, warmup=10.0, seed=5)
    two = tune(logs, "observer", budget=12, warmup=10.0, seed=5, jobs=2)
    assert [h["per_log"] for h in one.pipelines[0].history] == [
        h["per_log"] for h in two.pipelines[0].history]
    assert one.pipelines[0].tuned == two.pipelines[0].tuned
    assert one.pipelines[0].after == two.pipelines[0].after


def _count_reads(monkeypatch, record):
    """Record (process id, log) of every log read by tune_logs (in forked workers too)."""
    import os
    real = tune_logs.read_entry

    def spy(task):
        with open(record, "a") as fh:
            fh.write(f"{os.getpid()} {task['path']}\n")
        return real(task)

    monkeypatch.setattr(tune_logs, "read_entry", spy)
    return lambda: [tuple(line.split(" ", 1)) for line in Path(record).read_text().splitlines()]


@pytest.mark.parametrize("jobs", [1, 2])
def test_each_log_is_read_once_per_tuning(pump_logs, tmp_path, monkeypatch, jobs):
    """Two pipelines, tens of evaluations of two training logs, a validation log: each log is
    read once, in this process, and kept in memory between the tasks (forked workers start
    with it); a second tuning reads it again (a log may have changed on disk in between)."""
    import multiprocessing
    import os
    if jobs > 1 and multiprocessing.get_start_method() != "fork":
        pytest.skip("workers inherit the logs read here only when they are forked")
    logs, other, b3 = pump_logs
    reads = _count_reads(monkeypatch, tmp_path / "reads.txt")
    res = tune(logs[:2], "observer,cf3", validate=[logs[2]], budget=10, warmup=10.0, jobs=jobs)
    assert sum(pt.evaluations for pt in res.pipelines) >= 15
    assert sorted(reads()) == sorted((str(os.getpid()), str(p)) for p in logs)
    tune(logs[:1], "cf3", budget=2, warmup=10.0, jobs=jobs)
    assert len(reads()) == 4 and not tune_logs._HELD  # read again, then let go


def test_overfitting_is_reported(tmp_path, capsys):
    """Train where the accelerometer angle is noisy (small gains are best), validate where the
    gyro is (large gains are best): training improves, validation gets worse, tune says so."""
    kalm = []
    for name, (sg, sa) in {"quiet_gyro": (0.002, 0.05), "noisy_gyro": (0.2, 0.002)}.items():
        rng = np.random.default_rng(len(name))
        n = int(300 * FS)
        theta = np.full(n, THETA0)
        log = one_segment_log(theta, theta + sa * rng.standard_normal(n),
                              0.003 + sg * rng.standard_normal(n))
        kalm.append(write_log(log, tmp_path / f"{name}.csv"))
    boom = one_segment_boom(tmp_path)
    rc = main(["tune", str(kalm[0]), "--validate", str(kalm[1]), "--boom", str(boom),
               "--pipelines", "observer", "--objective", "rmse", "--budget", "20", "--warmup",
               "60", "--out", str(tmp_path / "o.toml"), "-q"])
    assert rc == 0
    err = capsys.readouterr().err
    assert "tcpest: warning: observer: the validation logs got worse" in err and "overfit" in err
    assert "#   warning: the validation logs got worse" in (tmp_path / "o.toml").read_text()


# -- the command ----------------------------------------------------------------------------------

def test_command_writes_params_file_and_report(pump_logs, tmp_path, capsys):
    logs, other, b3 = pump_logs
    start = tmp_path / "start.toml"
    start.write_text("[accel_lp]\ncutoff_hz = 3.0\n[cf3]\nw = 0.3\n")
    out, rep = tmp_path / "p.toml", tmp_path / "rep"
    rc = main(["tune", str(logs[0]), str(logs[1]), "--pipelines", "cf3", "--validate",
               str(other), "--validate-boom", str(b3), "--params", str(start), "--budget", "12",
               "--warmup", "10", "--out", str(out), "--report", str(rep)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "dyn_rmse_before_m" in printed and "three.csv" in printed and "cf3.w: 0.3 -> " in printed
    p = load_params(out)
    assert p.accel_lp.cutoff_hz == 3.0  # the start file's other tables are kept
    assert "w = 0.3" not in out.read_text().split("[cf3]")[1].split("\n")[1] or \
        "start value kept" in out.read_text()
    html = (rep / "tune.html").read_text()
    assert "Convergence of the search" in html and "data:image/png;base64," in html
    md = (rep / "tune.md").read_text()
    assert "](figures/fig-tune-convergence.png)" in md
    assert (rep / "figures" / "fig-tune-convergence.png").is_file()
    assert (rep / "tune.json").is_file()
    # an existing output is never replaced without --force, a log never
    assert main(["tune", str(logs[0]), "--pipelines", "cf3", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["tune", str(logs[0]), "--pipelines", "cf3", "--out", str(logs[0]),
                 "--force"]) == 2
    assert "input" in capsys.readouterr().err


@pytest.mark.parametrize("args, match", [
    (["--pipelines", "nope"], "unknown pipeline 'nope'"),
    (["--pipelines", "accel"], "pipeline accel has no tunable parameters"),
    (["--pipelines", "cf3", "--parameters", "cf3.wx"], "unknown parameter cf3.wx"),
    (["--pipelines", "cf3", "--parameters", "observer.k_b"], "--pipelines does not include observer"),
    (["--pipelines", "cf3", "--budget", "0"], "--budget 0"),
    (["--pipelines", "cf3", "--jobs", "0"], "--jobs 0"),
    (["--pipelines", "cf3", "--warmup", "-1"], "--warmup"),
    (["--pipelines", "observer", "--per-segment", "--validate", "{other}", "--validate-boom",
      "{b3}"], "per-segment values for 4 segments cannot run"),
    (["--pipelines", "cf3", "--validate", "{log0}"], "given as a training log and with --validate"),
    (["--pipelines", "cf3", "--validate", "{missing}"], "file not found"),
])
def test_bad_input_is_one_line_exit_2(pump_logs, tmp_path, capsys, args, match):
    logs, other, b3 = pump_logs
    fill = {"other": str(other), "b3": str(b3), "log0": str(logs[0]),
            "missing": str(tmp_path / "none.csv")}
    args = [a.format(**fill) for a in args]
    rc = main(["tune", str(logs[0]), "--out", str(tmp_path / "o.toml"), *args])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "o.toml").exists()


def test_logs_without_truth_cannot_be_tuned_on(tmp_path, capsys):
    log = write_log(pumping_log(T=30.0, fs=50.0, truth=False), tmp_path / "field.csv")
    rc = main(["tune", str(log), "--pipelines", "cf3", "--out", str(tmp_path / "o.toml")])
    err = capsys.readouterr().err
    assert rc == 2 and "field.csv: log has no ground truth (true_y_tcp)" in err
    assert "--reference" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(UsageError, match="unknown objective"):
        tune([log], "cf3", objective="mean")


def test_objective_choices_are_those_of_the_library(tmp_path, capsys):
    log = tmp_path / "x.csv"
    with pytest.raises(SystemExit) as exc:  # argparse refuses it, exit 2
        main(["tune", str(log), "--pipelines", "cf3", "--objective", "bias", "--out",
              str(tmp_path / "o.toml")])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
    from tcpest_cli import cmd_tune
    import argparse
    p = argparse.ArgumentParser()
    cmd_tune.add_arguments(p)
    choices = next(a.choices for a in p._actions if a.dest == "objective")
    assert tuple(choices) == tune_mod.OBJECTIVES


def test_a_value_at_its_search_bound_is_noted():
    """Where the objective keeps falling towards a bound, the tuned value ends there and tune
    says that the optimum may lie beyond it."""
    from tcpest.estimate.params import ObserverParams
    from tcpest.estimate.tuning import parameter_space
    space = parameter_space("observer", ObserverParams(), 4)
    notes = tune_mod.bound_notes(space, [0.0, 0.5])  # unit 0: the smallest |k_theta|
    assert len(notes) == 1 and "observer.k_theta = -0.0001 is at its search bound -0.0001" in notes[0]
    assert tune_mod.bound_notes(space, space.start_unit()) == []
    assert len(tune_mod.bound_notes(space, [1.0, 1.0])) == 2


def _result(objective, before, after, roles=("train", "validate")):
    """A TuneResult of one pipeline over logs with the given roles and statistics."""
    logs = [tune_results.LogInfo(i, f"l{i}.csv", r, None, "default") for i, r in enumerate(roles)]
    pt = tune_results.PipelineTuning("observer", [], {}, {}, before=dict(enumerate(before)),
                                 after=dict(enumerate(after)))
    res = tune_results.TuneResult(objective, "sum", 20.0, 0, logs, [pt], None, None, "default", None,
                              {}, {})
    return res, pt


def test_an_absolute_error_traded_for_the_objective_is_a_warning():
    """dyn_rmse better, rmse of the validation logs 3x worse: a warning naming both; none when
    rmse is the objective, or when rmse grew by less than TRADEOFF_SHARE."""
    b = [{"dyn_rmse": 0.05, "rmse": 0.1}, {"dyn_rmse": 0.05, "rmse": 0.1}]
    a = [{"dyn_rmse": 0.02, "rmse": 0.1}, {"dyn_rmse": 0.02, "rmse": 0.3}]
    res, pt = _result("dyn_rmse", b, a)
    msg = tune_results.tradeoff_message(res, pt)
    assert "rmse of the validation logs grew (0.1 -> 0.3 m summed, +200 %)" in msg
    assert "--objective rmse" in msg
    assert tune_results.tradeoff_message(*_result("rmse", b, a)) is None
    small = [{"dyn_rmse": 0.02, "rmse": 0.1}, {"dyn_rmse": 0.02, "rmse": 0.105}]
    assert tune_results.tradeoff_message(*_result("dyn_rmse", b, small)) is None
    # the objective itself got no better: nothing was traded
    worse = [{"dyn_rmse": 0.06, "rmse": 0.3}, {"dyn_rmse": 0.06, "rmse": 0.3}]
    assert tune_results.tradeoff_message(*_result("dyn_rmse", b, worse)) is None


# -- against a reference instrument (docs/tuning.md#field-recordings-with-a-reference) ----------

from tcpest.sim.field import joint_move_log, make_reference  # noqa: E402
from tcpest.io.reference import write_reference  # noqa: E402

REF_OFFSET = 3.7  # s, the reference clock's offset in test (b): t_log = t_ref + 3.7


def test_a_reference_equal_to_the_truth_tunes_as_the_truth(tmp_path):
    """A reference file that holds the truth at the log's own times, aligned with a given zero
    offset, is the truth-based computation exactly (tcpest.evaluate.reference): every
    evaluation of the search has the same objective to round-off, so the search takes the same
    path and ends at the same parameters."""
    log, _ = joint_move_log(120.0, fs=50.0, seed=7)
    path = write_log(log, tmp_path / "moves.csv")
    refs = tmp_path / "refs"
    refs.mkdir()
    write_reference(refs / "moves.ref.csv", log.t, log.truth["true_y_tcp"],
                    log.truth["true_x_tcp"])
    kw = dict(kinematics="rigid", warmup=10.0, budget=30)
    a = tune([path], "observer,cf3", **kw)
    b = tune([path], "observer,cf3", reference=str(refs), time_offset=0.0, **kw)
    assert a.logs[0].against == "truth" and b.logs[0].against == "reference"
    assert b.logs[0].reference == str(refs / "moves.ref.csv")
    assert b.logs[0].alignment["time_offset_s"] == 0.0 and b.logs[0].alignment["method"] == "given"
    for pa, pb in zip(a.pipelines, b.pipelines):
        va = np.array([e["objective"] for e in pa.history], float)  # None (infeasible): NaN
        vb = np.array([e["objective"] for e in pb.history], float)
        assert va.shape == vb.shape and np.isfinite(va).sum() > 10
        assert np.allclose(va, vb, rtol=1e-9, atol=0.0, equal_nan=True)
        assert pb.tuned == pa.tuned
        for when in ("before", "after"):
            sa, sb = getattr(pa, when)[0], getattr(pb, when)[0]
            for k, v in sa.items():
                assert sb[k] == pytest.approx(v, rel=1e-9, abs=1e-15), (pa.pipeline, when, k)


@pytest.fixture(scope="module")
def field_files(tmp_path_factory):
    """A 180 s recording without truth columns (field.csv) with a 20 Hz reference on a clock
    3.7 s off (jitter, 3 mm noise, a 3 s dropout), and the same recording with truth columns
    (moves.csv, no reference file beside it)."""
    d = tmp_path_factory.mktemp("tune_field")
    log, _ = joint_move_log(180.0, fs=50.0, seed=4)
    write_log(log, d / "moves.csv")
    t, y, x = make_reference(log, rate=20.0, offset=REF_OFFSET, noise=0.003,
                             dropouts=[(60.0, 63.0)])
    write_reference(d / "field.ref.csv", t, y, x)
    log.truth = {}
    write_log(log, d / "field.csv")
    return d


def test_a_noisy_shifted_reference_tunes_close_to_the_truth(field_files, tmp_path):
    """Tuned against a 20 Hz reference with a 3.7 s clock offset, noise and a dropout, the cf3
    corner and the observer gains land within 10 % of the truth-tuned values, and the
    reference-tuned parameters, scored against the truth, are within 2 % of the truth-tuned
    optimum (rmse of y_tcp).

    Why these bounds: the reference noise (3 mm, white) is independent of the estimate, so it
    adds a constant (its variance) to the expected squared rmse and cannot move the minimum;
    what remains is the sample cross-term of estimate error and noise over the ~3000 used
    reference samples, of relative size ~1/sqrt(3000) = 2 % of the objective, which shifts a
    minimiser by a few per cent where the objective is flat (measured: 0.5-2 %), and the
    alignment error (< 1 ms here) is far below the 0.3 Hz pumping's period. The
    truth-scored check is the one that counts for a user: the reference's parameters are
    scored on moves.csv, the same recording with truth columns, as a validation log (it has
    no reference file, so it falls back to its truth).

    The observers start with b_hat_0 = 0 here (start = "robust"): then the slow bias mode is
    excited and k_b has a sharp optimum. From the fitted gyro bias (the default start) this
    log's constant bias leaves the objective flat in the gains (truth- and reference-tuned k_b
    3e-4 and 6e-5 within 0.3 % of each other's rmse), where only the rmse check means
    anything."""
    robust = tmp_path / "robust.toml"
    robust.write_text('[observer]\nstart = "robust"\n[cf3]\nstart = "robust"\n')
    kw = dict(kinematics="rigid", warmup=10.0, objective="rmse", params=str(robust))
    a = tune([field_files / "moves.csv"], "observer,cf3", **kw)
    b = tune([field_files / "field.csv"], "observer,cf3", reference="",
             validate=[field_files / "moves.csv"], jobs=2, **kw)  # the logs in workers
    g, v = b.logs
    assert g.against == "reference" and v.against == "truth"
    assert "no reference file" in v.reference_note
    assert g.reference == str(field_files / "field.ref.csv") and len(g.reference_sha256) == 64
    assert abs(g.alignment["time_offset_s"] - REF_OFFSET) < 0.010
    assert g.alignment["method"] == "auto"
    for pa, pb in zip(a.pipelines, b.pipelines):
        for k, va in pa.tuned.items():
            assert math.log(pb.tuned[k] / va) == pytest.approx(0.0, abs=math.log(1.1)), k
        assert pb.after[1]["rmse"] <= 1.02 * pa.after[0]["rmse"]
        assert pb.after[1]["rmse"] < pb.before[1]["rmse"]  # and it is a real improvement
    # the reference and its alignment are recorded: JSON, params header, report
    js = b.to_json()["logs"][0]
    assert js["reference"] == g.reference and js["alignment"]["time_offset_s"] == \
        g.alignment["time_offset_s"] and "curve" not in js["alignment"]
    text = write_params(b, tmp_path / "tuned.toml").read_text()
    assert f"#     against reference {g.reference} (sha256 {g.reference_sha256}), time offset " \
        f"{g.alignment['time_offset_s']:.6g} s (auto)" in text
    assert "no reference file" in text and "against reference files at their sample times " \
        "where given, else the truth columns" in text


def test_command_tunes_against_references(field_files, tmp_path, capsys):
    out, rep = tmp_path / "t.toml", tmp_path / "rep"
    rc = main(["tune", str(field_files / "field.csv"), "--pipelines", "cf3", "--kinematics",
               "rigid", "--warmup", "10", "--budget", "10", "--out", str(out), "--report",
               str(rep), "--reference", "--max-offset", "10"])
    text = capsys.readouterr().out
    assert rc == 0 and "field.csv: against reference " in text and "(auto)" in text
    assert re.search(r"time offset 3\.(69|70)\d* s \(auto\)", out.read_text())
    assert "reference " in (rep / "tune.md").read_text()


def test_reference_bad_input(field_files, tmp_path, capsys):
    base = ["tune", "--pipelines", "cf3", "--kinematics", "rigid", "--warmup", "10",
            "--out", str(tmp_path / "o.toml")]
    rc = main(base + [str(field_files / "moves.csv"), "--time-offset", "2"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "--time-offset needs --reference" in err and len(err.splitlines()) == 1
    # no truth and no reference: the error suggests --reference
    rc = main(base + [str(field_files / "field.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "field.csv: log has no ground truth" in err and "--reference" in err
    assert len(err.splitlines()) == 1
    # a reference that never overlaps the log
    d = tmp_path / "late"
    d.mkdir()
    log = read_log(field_files / "field.csv")
    write_reference(d / "field.ref.csv", log.t + 1000.0, np.full(log.t.size, 20.0))
    rc = main(base + [str(field_files / "field.csv"), "--reference", str(d)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and str(d / "field.ref.csv") in err and "overlap" in err
    assert len(err.splitlines()) == 1
    # --reference of tune names a folder
    rc = main(base + [str(field_files / "field.csv"), "--reference",
                      str(field_files / "field.ref.csv")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "names a folder" in err and len(err.splitlines()) == 1


def test_a_given_offset_far_off_is_noted_with_both_offsets_and_the_coverage(field_files):
    """--time-offset -100 for a reference 3.7 s behind: tune names the offset the correlation
    finds and the share of the log the reference still covers (the evaluate/ checks of run)."""
    res = tune([field_files / "field.csv"], "cf3", reference="", time_offset=-100.0,
               kinematics="rigid", warmup=10.0, budget=3)
    notes = [n for n in res.notes if n.startswith("field.csv: ")]
    found = [re.search(r"given --time-offset -100\.000 s, the correlation finds ([+-][0-9.]+) s", n)
             for n in notes]
    found = [float(m.group(1)) for m in found if m]
    assert len(found) == 1 and abs(found[0] - REF_OFFSET) < 0.01  # the true offset, to 10 ms
    cover = [n for n in notes if "the reference covers" in n]
    assert len(cover) == 1 and "of the log after the 10 s warm-up" in cover[0]
    assert "with time offset -100 s (given)" in cover[0]
