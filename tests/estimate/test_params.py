"""Parameter dataclasses (paper defaults) and the params file."""
import pytest

from tcpest.errors import ConfigError
from tcpest.estimate.params import (AccelLpParams, CfParams, Cf3Params, ObserverParams,
                                    load_params, params_from_tables)  # noqa: F401


def test_paper_defaults():
    assert ObserverParams().k_theta == -5e-3 and ObserverParams().k_b == 1e-4
    assert CfParams().w_cf == 0.5 and CfParams().w_a == 0.2 and CfParams().theta_source == "observer"
    assert AccelLpParams() == AccelLpParams(cutoff_hz=5.0, order=2, kind="butter")
    assert Cf3Params().w == 0.2
    # the pipelines with observers start from the fitted gyro bias; accel_lp has no gyro
    for cls in (ObserverParams, CfParams, Cf3Params):
        assert cls().start == "fit"
    assert AccelLpParams().start == "robust"


def test_load_params_file(tmp_path):
    """Every table read, inherited and validated once, into dataclasses."""
    f = tmp_path / "p.toml"
    f.write_text('[observer]\nk_theta = [-5e-3, -4e-3, -3e-3, -2e-3]\nk_b = 2e-4\n'
                 '[cf]\nw_cf = 0.6\n[accel_lp]\ncutoff_hz = 3\n'
                 '[ekf]\ntrans_accel_std = 0.2\nheight_crossover = 0.4\n'
                 '[ekf_rts]\nheight_crossover = 0.3\n')
    p = load_params(f)
    assert p.source == str(f) and p.observer.source == str(f)
    assert p.observer.gains(4)[2] == (-3e-3, 2e-4)
    assert p.cf.w_cf == 0.6 and p.cf.k_theta == (-5e-3, -4e-3, -3e-3, -2e-3)  # inherited
    assert p.cf.k_b == 2e-4 and p.cf3.k_b == 2e-4 and p.cf3.w == 0.2
    assert p.accel_lp.cutoff_hz == 3.0 and p.accel_lp.order == 2
    # [ekf_rts] smooths [ekf]: it starts from the [ekf] table, its own keys override
    assert p.ekf.trans_accel_std == 0.2 and p.ekf.height_crossover == 0.4
    assert p.ekf_rts.trans_accel_std == 0.2 and p.ekf_rts.height_crossover == 0.3
    assert p.ekf_attitude.trans_accel_std != 0.2  # not inherited by the per-segment EKF
    assert p.of("accel") is None and p.of("cf") is p.cf
    # a table's own gains beat the inherited ones
    f.write_text('[observer]\nk_b = 2e-4\n[cf3]\nk_b = 3e-4\n')
    assert load_params(f).cf3.k_b == 3e-4 and load_params(f).cf.k_b == 2e-4
    assert params_from_tables({"cf": {"w_cf": 0.7}, "observer": {"k_b": 5e-4}}).cf.k_b == 5e-4


@pytest.mark.parametrize("text, match", [
    ("[nope]\nx = 1\n", "unknown table"),
    ("[observer]\nk_thetta = 1\n", "unknown key"),
    ("[observer]\nk_theta = \"a\"\n", "number"),
    ("[cf]\nw_cf = -1\n", "positive"),
    ("[cf]\nw_cf = 0.1\nw_a = 0.2\n", "w_a < w_cf"),
    ("[cf]\ntheta_source = \"gps\"\n", "choose one of"),
    ("[accel_lp]\norder = 2.5\n", "integer"),
    ("[accel_lp]\nkind = \"cheby\"\n", "choose one of"),
    ("[cf3]\nstart = \"median\"\n", "choose one of fit, robust, first"),
    ("[accel_lp]\nstart = \"fit\"\n", "choose one of robust, first"),
    ("[ekf]\nstart = \"robust\"\n", "choose one of fit, first"),
    ("observer = 3\n", "must be a table"),
    ("[ekf]\nanything = 1\n", "unknown key"),  # every table is checked when the file is read
    ("[accel]\nx = 1\n", "has no parameters"),
    ("[observer\n", "not a valid TOML"),
])
def test_bad_params_file(tmp_path, text, match):
    f = tmp_path / "p.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match) as exc:
        load_params(f)
    assert str(f) in str(exc.value) and "\n" not in str(exc.value)


def test_missing_params_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_params(tmp_path / "none.toml")


def test_per_segment_gain_count_checked():
    with pytest.raises(ConfigError, match="one per segment"):
        ObserverParams(k_theta=(-5e-3, -5e-3)).gains(4)


@pytest.mark.parametrize("table, key, value", [
    ("observer", "k_theta", "nan"),
    ("observer", "k_b", "inf"),
    ("observer", "k_theta", "[-5e-3, nan, -5e-3, -5e-3]"),
    ("observer", "k_b", "[1e-4, 1e-4, -inf, 1e-4]"),
    ("cf3", "w", "inf"),
    ("cf3", "k_theta", "nan"),
    ("cf", "w_cf", "nan"),
    ("cf", "w_a", "-nan"),
    ("accel_lp", "cutoff_hz", "inf"),
])
def test_non_finite_params_refused(tmp_path, table, key, value):
    f = tmp_path / "p.toml"
    f.write_text(f"[{table}]\n{key} = {value}\n")
    with pytest.raises(ConfigError, match="must be finite") as exc:
        load_params(f)
    msg = str(exc.value)
    assert str(f) in msg and f"[{table}].{key}" in msg and "\n" not in msg


@pytest.mark.parametrize("text", ["[observer]\nk_theta = nan\n", "[cf3]\nw = inf\n",
                                  "[observer]\nk_b = [1e-4, inf]\n"])
def test_non_finite_params_cli_exit_2(tmp_path, capsys, text):
    """The CLI maps the ConfigError to exit 2 with a one-line message (no estimates written)."""
    import numpy as np
    from synth import rigid_boom_log
    from tcpest.boom import load_boom
    from tcpest.io import write_log
    from tcpest_cli.main import main

    boom = load_boom(None)
    t = np.arange(0, 2, 0.01)
    th = np.tile([0.5, 0.2, -0.1, -0.3], (t.size, 1))
    log_path = tmp_path / "pose.csv"
    write_log(rigid_boom_log(boom, t, th, 0 * th, 0 * th), log_path)
    p = tmp_path / "p.toml"
    p.write_text(text)
    out = tmp_path / "run"
    assert main(["run", str(log_path), "--params", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "must be finite" in err[0] and str(p) in err[0]
    assert not out.exists()
