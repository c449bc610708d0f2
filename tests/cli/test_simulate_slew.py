"""`tcpest simulate --slew`: the slewing log through a file (canonical CSV), the IMU axes choice,
the out-of-plane mounting options and their one-line errors."""
import numpy as np
import pytest

from tcpest.io import read_log
from tcpest_cli.main import main

BASE = ["simulate", "paper-pose1", "--duration", "4", "--control", "none", "--no-pumping",
        "--actuators", "ideal", "--quiet"]


def test_slewing_log_through_csv(tmp_path):
    """Ideal sensors: the 3-axis columns and the slew truth reach the file; the in-plane gyro
    axes read Omega sin/cos of the true inclination, f_n carries the tangential acceleration."""
    out = tmp_path / "slew.csv"
    assert main(BASE + ["--sensors", "ideal", "--slew", "0.5:0.2:1:1", "--out", str(out)]) == 0
    log = read_log(out)
    assert log.has_axes3 and log.tcp_omega_zeta is not None
    om, th = log.truth["true_slew_rate"], log.true_theta()
    assert np.max(om) == pytest.approx(0.2, abs=1e-12)
    np.testing.assert_allclose(log.omega_xi, om[:, None] * np.sin(th), atol=1e-12)
    np.testing.assert_allclose(log.omega_zeta, om[:, None] * np.cos(th), atol=1e-12)
    assert log.truth["true_slew_angle"][-1] == pytest.approx(0.2 * 2.0, rel=1e-12)
    ramp = (log.t > 0.6) & (log.t < 1.4)  # speeding up: the IMUs are pushed along -n
    assert np.all(log.f_n[ramp] < 0) and np.all(log.tcp_f_n[ramp] < -0.5)


def test_imu_axes_and_mounting_options(tmp_path):
    planar, rolled = tmp_path / "p.csv", tmp_path / "r.csv"
    assert main(BASE + ["--slew", "0.5:0.1:1", "--imu-axes", "planar", "--out", str(planar)]) == 0
    log = read_log(planar)
    assert not log.has_axes3 and "true_slew_rate" in log.truth
    assert main(BASE + ["--sensors", "ideal", "--mounting-roll", "2,0,0,0", "--tcp-mounting-yaw",
                        "-3", "--out", str(rolled)]) == 0
    log = read_log(rolled)  # out of the plane: 3 axes by default; at rest gravity leaks onto n
    assert log.has_axes3
    g_n = -np.sin(np.radians(2.0)) * 9.81 * np.cos(log.true_theta()[:, 0])
    np.testing.assert_allclose(log.f_n[:, 0], g_n, atol=1e-3)
    assert np.max(np.abs(log.f_n[:, 1])) < 1e-3  # not rolled: only the tiny vibration
    assert np.min(np.abs(log.tcp_f_n)) > 0.1  # yawed: xi (along the boom, inclined) leans to n


@pytest.mark.parametrize("opts, words", [
    (["--slew", "1:0.1"], "is not t0:rate:hold"),
    (["--slew", "1:0.1:2,2:0.1:2"], "before the previous slew ends"),
    (["--slew", "9:0.1:2"], "after the end of the 4 s run"),
    (["--slew", "1:5:2"], "not deg/s"),
    (["--mounting-roll", "1,2"], "give 4 finite angles"),
    (["--mounting-yaw", "a,b,c,d"], "--mounting-yaw 'a,b,c,d' is not a comma-separated list"),
    (["--tcp-mounting-roll", "60"], "implausible"),
])
def test_bad_slew_and_mounting_options_exit_2(tmp_path, capsys, opts, words):
    out = tmp_path / "x.csv"
    assert main(BASE + opts + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and err.count("\n") == 0 and err.startswith("tcpest: error:")
    assert not out.exists()
