"""Properties every pipeline of the estimator modules shares: static exactness, any N, gaps
start afresh, the boom's kinematics model; and a pipeline declared once runs everywhere."""
import dataclasses
import json

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion, with_kinematics
from tcpest.boom import Boom, load_boom
from tcpest.estimate.pipelines import get_pipeline
from tcpest.estimate.result import Pipeline
from tcpest.log import Gap
from tcpest.tomlfile import setting

FS = 100.0
PIPES = ["accel", "accel_lp", "observer", "cf", "cf3"]
BOOMS = {
    3: Boom(base_height=3.0, segment_lengths=(10.0, 9.0, 8.0)),
    4: Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5)),
    5: Boom(base_height=5.0, segment_lengths=(9.0, 8.0, 7.0, 6.0, 5.0),
            imu_positions=(0.5, 0.4, 0.5, 0.6, 0.5)),
}
POSES = {3: [0.7, -0.2, -0.5], 4: [0.6, 0.2, -0.1, -0.4], 5: [1.0, 0.5, 0.0, -0.5, -1.2]}


@pytest.mark.parametrize("n_seg", [3, 4, 5])
@pytest.mark.parametrize("name", PIPES)
def test_static_pose_noise_free_recovers_theta_and_height(name, n_seg):
    boom = BOOMS[n_seg]
    t = np.arange(0, 30, 1 / FS)
    th = np.tile(POSES[n_seg], (t.size, 1))
    log = rigid_boom_log(boom, t, th, 0 * th, 0 * th)
    r = get_pipeline(name)(log, boom)
    assert r.theta.shape == (t.size, n_seg)
    assert np.max(np.abs(r.theta - th)) < 1e-13
    assert np.max(np.abs(r.y_tcp - log.truth["true_y_tcp"])) < 1e-12
    assert np.max(np.abs(r.x_tcp - log.truth["true_x_tcp"])) < 1e-12
    # kinematics eq. (22) by hand
    L = np.array(boom.segment_lengths)
    assert r.y_tcp[-1] == pytest.approx(boom.base_height + np.sum(L * np.sin(POSES[n_seg])), abs=1e-12)


@pytest.mark.parametrize("n_seg", [3, 5])
def test_moving_boom_any_segment_count(n_seg):
    boom = BOOMS[n_seg]
    t = np.arange(0, 60, 1 / FS)
    th, thd, thdd = sine_motion(t, POSES[n_seg], [0.004] * n_seg, [0.3] * n_seg)
    log = rigid_boom_log(boom, t, th, thd, thdd, noise_f=0.01, noise_omega=0.001)
    sl = t > 20
    rms = {}
    for name in PIPES:
        r = get_pipeline(name)(log, boom)
        rms[name] = np.sqrt(np.mean((r.y_tcp[sl] - log.truth["true_y_tcp"][sl]) ** 2))
    assert rms["observer"] < rms["accel"]
    assert rms["cf"] < rms["observer"]


def _gap_log():
    boom = BOOMS[4]
    t1 = np.arange(0, 15, 1 / FS)
    t = np.concatenate([t1, t1 + 20.0])  # 5 s missing
    th, thd, thdd = sine_motion(t, POSES[4], [0.003] * 4, [0.3] * 4)
    log = rigid_boom_log(boom, t, th, thd, thdd, noise_f=0.01, noise_omega=0.001,
                         gyro_bias=0.005, tcp_omega=True)
    log.meta.dt = 1 / FS
    log.meta.gaps = [Gap(index=t1.size, t_before=float(t1[-1]), t_after=20.0)]
    return boom, log, t1.size


@pytest.mark.parametrize("name", PIPES)
def test_gap_pieces_start_afresh(name):
    boom, log, k = _gap_log()
    whole = get_pipeline(name)(log, boom)
    parts = [get_pipeline(name)(log.slice(sl), boom) for sl in (slice(0, k), slice(k, None))]
    assert whole.info.get("pieces") == 2
    for key in ("y_tcp", "x_tcp", "theta"):
        joined = np.concatenate([getattr(p, key) for p in parts])
        assert np.array_equal(getattr(whole, key), joined)
    for ch in whole.channels:
        assert np.array_equal(whole.channels[ch], np.concatenate([p.channels[ch] for p in parts]))
    if name == "observer":  # the bias estimate restarts from the second piece's own fit
        from tcpest.estimate.gyro_bias import fit_gyro_bias
        from tcpest.estimate.inclination import accel_inclination
        second = log.slice(slice(k, None))
        fit = fit_gyro_bias(accel_inclination(second.f_xi[:, 0], second.f_zeta[:, 0]),
                            second.omega[:, 0], FS)
        assert whole.channels["bias1"][k] == fit.bias and abs(fit.bias - 0.005) < 1e-3
        assert whole.theta[k, 0] != whole.theta[k - 1, 0]


def test_parse_pipelines_lists_defaults_and_duplicates():
    from tcpest.estimate.pipelines import DEFAULT_PIPELINES, parse_pipelines
    assert parse_pipelines(None) == parse_pipelines("default") == list(DEFAULT_PIPELINES)
    # the best estimate by default: the EKF and its offline smoother run unless named otherwise
    assert DEFAULT_PIPELINES == ("accel", "accel_lp", "observer", "cf", "cf3", "ekf", "ekf_rts")
    assert parse_pipelines("observer, cf") == ["observer", "cf"]
    assert parse_pipelines("observer,observer") == ["observer"]
    assert parse_pipelines("cf,observer,cf,accel,observer") == ["cf", "observer", "accel"]


@pytest.mark.parametrize("spec", [",", "", " ", " , ,", ",,,"])
def test_parse_pipelines_refuses_an_empty_list(spec):
    from tcpest.errors import UsageError
    from tcpest.estimate.pipelines import parse_pipelines
    with pytest.raises(UsageError, match="names no pipeline") as exc:
        parse_pipelines(spec)
    assert "\n" not in str(exc.value)


def test_parse_pipelines_unknown_name():
    from tcpest.errors import UsageError
    from tcpest.estimate.pipelines import parse_pipelines
    with pytest.raises(UsageError, match="unknown pipeline 'nope'"):
        parse_pipelines("observer,nope")


def test_cli_pipelines_empty_and_duplicate(tmp_path, capsys):
    import pandas as pd
    from tcpest.io import write_log
    from tcpest_cli.main import main
    boom = BOOMS[4]
    t = np.arange(0, 3, 1 / FS)
    th = np.tile(POSES[4], (t.size, 1))
    f = tmp_path / "pose.csv"
    write_log(rigid_boom_log(boom, t, th, 0 * th, 0 * th), f)
    assert main(["run", str(f), "--pipelines", ",", "--warmup", "1", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "names no pipeline" in err and "could run" not in err
    out = tmp_path / "b"
    assert main(["run", str(f), "--pipelines", "observer,observer", "--warmup", "1", "-q",
                 "--out", str(out)]) == 0
    cols = list(pd.read_csv(out / "estimates.csv").columns)
    assert cols.count("y_tcp_observer") == 1


def test_run_pipelines_drops_duplicates_and_refuses_none():
    from tcpest.errors import UsageError
    from tcpest.runner import run_pipelines
    boom = BOOMS[3]
    t = np.arange(0, 3, 1 / FS)
    th = np.tile(POSES[3], (t.size, 1))
    log = rigid_boom_log(boom, t, th, 0 * th, 0 * th)
    r = run_pipelines(log, boom, ["accel", "observer", "accel"], warmup=1.0)
    assert r.pipelines == ["accel", "observer"] and list(r.results) == ["accel", "observer"]
    with pytest.raises(UsageError, match="no pipeline selected"):
        run_pipelines(log, boom, [], warmup=1.0)


def test_pipelines_on_a_static_simulated_log_use_the_boom_model():
    """A simulated log at rest in paper pose 1 (no pumping, no control, ideal sensors, IMUs at
    0.5/0.75/0.5/0.8 of their segments): every pipeline, the Kalman filters' height state
    included, turns the measured slopes into the TCP
    with the boom's kinematics model, rigid 6 cm or more off, elastic within 3 mm."""
    from tcpest.sim.params import DisturbanceParams, SimParams
    from tcpest.sim.simulate import simulate
    boom = dataclasses.replace(load_boom(None), imu_positions=(0.5, 0.75, 0.5, 0.8))
    log = simulate(boom, np.radians([10.0, -10.0, -10.0, -10.0]), 10.0, control="none",
                   params=SimParams(disturbance=DisturbanceParams(amplitude=0.0)))
    y = log.truth["true_y_tcp"]
    assert np.ptp(y) < 1e-9  # at rest
    for name in ("accel", "accel_lp", "observer", "cf", "cf3", "ekf_attitude", "ekf", "ekf_rts"):
        rigid = get_pipeline(name)(log, with_kinematics(boom, "rigid")).y_tcp
        flex = get_pipeline(name)(log, with_kinematics(boom, "elastic")).y_tcp
        assert np.max(np.abs(rigid - y)) > 0.06, name
        assert np.max(np.abs(flex - y)) < 3e-3, name


def _prefix_log(T=50.0, fs=50.0):
    boom = BOOMS[4]
    t = np.arange(0, T, 1 / fs)
    th, thd, thdd = sine_motion(t, POSES[4], [0.004] * 4, [0.3] * 4)
    log = rigid_boom_log(boom, t, th, thd, thdd, noise_f=0.02, noise_omega=0.002, gyro_bias=0.003,
                         seed=4)
    log.meta.dt = 1 / fs
    return boom, log


@pytest.mark.parametrize("name", ["accel", "accel_lp", "observer", "cf", "cf3", "ekf_attitude",
                                  "ekf", "ekf_rts"])
def test_a_causal_pipeline_does_not_look_ahead_and_an_offline_one_does(name):
    """The declaration is checked against the estimates: a causal pipeline gives the same
    estimate on a log and on the log cut short, up to the cut (both start from the same first
    seconds, longer than every start-up window); an offline one changes before the cut."""
    from tcpest.estimate.pipelines import PIPELINES, is_causal
    boom, log = _prefix_log()
    k = int(0.9 * log.n_samples)  # 45 s: beyond the 40 s mirror of cf/cf3
    whole = get_pipeline(name)(log, boom)
    cut = get_pipeline(name)(log.slice(slice(0, k)), boom)
    diff = np.max(np.abs(whole.y_tcp[:k] - cut.y_tcp))
    assert is_causal(name) is PIPELINES[name].causal
    if PIPELINES[name].causal:
        assert diff <= 1e-12, diff
    else:
        assert diff > 1e-6, diff  # the smoother's backward pass carries later samples back


def test_is_causal_of_a_name_outside_the_registry():
    from tcpest.estimate.pipelines import is_causal
    assert is_causal("some_old_pipeline") is None


@pytest.mark.parametrize("name", ["accel", "accel_lp", "observer", "cf", "cf3", "ekf_attitude",
                                  "ekf", "ekf_rts"])
def test_tcp_accel_declares_which_pipelines_need_the_tcp_accelerometer(name):
    """``Pipeline.tcp_accel`` is checked against the pipelines: without a TCP IMU exactly those
    declared so refuse to run (missing input); the others give the same estimate as with it."""
    from tcpest.errors import EstimatorError
    from tcpest.estimate.pipelines import PIPELINES
    boom, log = _prefix_log(T=20.0)
    bare = log.slice(slice(None))
    bare.tcp_f_xi = bare.tcp_f_zeta = bare.tcp_omega = None
    assert log.tcp_f_xi is not None and log.has_tcp and not bare.has_tcp  # a copy without TCP
    if PIPELINES[name].tcp_accel:
        with pytest.raises(EstimatorError) as exc:
            get_pipeline(name)(bare, boom)
        assert exc.value.missing_input
    else:
        with_tcp = get_pipeline(name)(log, boom)
        assert np.array_equal(get_pipeline(name)(bare, boom).y_tcp, with_tcp.y_tcp)


# -- adding a pipeline: one declaration, here in the test file alone ------------------------------

@dataclasses.dataclass(frozen=True)
class ToyParams:
    """The toy pipeline's one parameter."""

    offset: float = setting(0.25, unit="m", ge=0, tune=(0.01, 1.0))  # added to y_T
    source: str | None = dataclasses.field(default=None, compare=False)


def run_toy(log, boom, params=None):
    """Eq. (25) then the kinematics (22), the height raised by ``offset``."""
    from tcpest.estimate.inclination import accel_inclination
    from tcpest.estimate.kinematics import boom_tcp
    from tcpest.estimate.result import PipelineResult, to_jsonable
    p = TOY.resolve(params)
    theta = accel_inclination(log.f_xi, log.f_zeta)
    x, y = boom_tcp(theta, boom)
    return PipelineResult(name="toy", t=log.t, y_tcp=y + p.offset, x_tcp=x, theta=theta,
                          info={"parameters": to_jsonable(p)})


TOY = Pipeline("toy", run_toy, "accelerometer inclination, the height raised by an offset",
               causal=True, default=False, params=ToyParams, tune=("offset",))


@pytest.fixture
def toy():
    from tcpest.estimate.pipelines import register, unregister
    register(TOY)
    yield TOY
    unregister(TOY.name)


def _main_json(args, capsys):
    from tcpest_cli.main import main
    assert main(args) == 0
    return json.loads(capsys.readouterr().out)


def test_a_pipeline_declared_in_one_place_runs_everywhere(toy, tmp_path, capsys):
    """A pipeline declared and registered here (no library file edited) takes its [toy] table
    from the params file, runs in `tcpest run` into the run folder, gets metrics (a constant
    error of exactly its offset on a noise-free static log), is compared by `tcpest compare`,
    has a colour, a tunable space and its place in the help."""
    import pandas as pd
    from tcpest.errors import UsageError
    from tcpest.estimate.pipelines import PIPELINES, parse_pipelines
    from tcpest.estimate.stream import make_height_estimator
    from tcpest.estimate.tuning import parameter_space
    from tcpest.evaluate.compare import FIELD_REFERENCE
    from tcpest.io import write_log
    from tcpest.report import palette
    from tcpest_cli.main import main
    boom = load_boom(None)
    t = np.arange(0, 12, 1 / FS)
    th = np.tile(POSES[4], (t.size, 1))
    log = tmp_path / "pose.csv"
    write_log(rigid_boom_log(boom, t, th, 0 * th, 0 * th), log)
    runs = []
    for offset in (0.1, 0.3):
        params, out = tmp_path / f"p{offset}.toml", tmp_path / f"run{offset}"
        params.write_text(f"[toy]\noffset = {offset}\n")
        assert main(["run", str(log), "--pipelines", "accel,toy", "--params", str(params),
                     "--kinematics", "rigid", "--warmup", "1", "-q", "--out", str(out)]) == 0
        est = pd.read_csv(out / "estimates.csv")
        np.testing.assert_allclose(est["y_tcp_toy"] - est["y_tcp_accel"], offset, atol=1e-12)
        run = json.loads((out / "run.json").read_text())
        assert run["pipelines"] == ["accel", "toy"]
        assert run["parameters"]["toy"] == {"offset": offset}
        m = json.loads((out / "metrics.json").read_text())["pipelines"]
        assert m["accel"]["y_tcp"]["rmse"] < 1e-9
        assert m["toy"]["y_tcp"]["rmse"] == pytest.approx(offset, abs=1e-9)
        runs.append(str(out))
    cmp = _main_json(["compare", *runs, "--json"], capsys)
    assert cmp["metrics"]["toy.y_tcp.rmse"] == pytest.approx([0.1, 0.3], abs=1e-9)
    assert cmp["metrics"]["toy.y_tcp.bias"] == pytest.approx([0.1, 0.3], abs=1e-9)
    assert cmp["ratio"]["toy.y_tcp.rmse"][1] == pytest.approx(3.0, rel=1e-9)
    rows = {r["run"]: r for r in cmp["summary"]["rows"] if r["pipeline"] == "toy"}
    assert rows["run0.1"]["best"]["rmse"] and not rows["run0.3"]["best"]["rmse"]
    # the params file knows the table's keys; the registry lists and colours it
    bad = tmp_path / "bad.toml"
    bad.write_text("[toy]\noffst = 1\n")
    assert main(["run", str(log), "--pipelines", "toy", "--params", str(bad), "-q",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "[toy]" in capsys.readouterr().err
    assert parse_pipelines("all")[-1] == "toy" and "toy" not in parse_pipelines(None)
    assert palette.pipeline_color("toy") == palette.SPARE_COLORS[0]
    assert palette.pipeline_color("toy") not in {p.color for p in PIPELINES.values()}
    assert parameter_space("toy", ToyParams(), 4).keys == ("offset",)
    assert "toy" not in FIELD_REFERENCE
    with pytest.raises(UsageError, match="no streaming height estimator 'toy'"):
        make_height_estimator("toy", boom, FS)
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "'all' adds ekf_attitude, toy" in " ".join(capsys.readouterr().out.split())
