"""Complementary filters eq. (30)-(33) (cf) and cf3: frequency responses, DC gains, loops."""
import math
import statistics

import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import ConfigError, EstimatorError
from tcpest.estimate.complementary import (cf3_filters, cf_filters, complementary_filter,
                                           complementary_filter3, run_cf, run_cf3)
from tcpest.estimate.observer import luenberger_observer
from tcpest.estimate.inclination import accel_inclination
from tcpest.estimate.params import CfParams

FS = 100.0
BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))
W_CF, W_A = 0.5, 0.2


def combined_response(filters, f):
    """Y_hat/Y of kin + acc paths with perfect signals: A_y = (j w)^2 Y."""
    kin, acc = filters
    s = 2j * np.pi * np.asarray(f)
    return kin.response(f, FS) + acc.response(f, FS) * s ** 2


def test_cf_response_at_pumping_frequency_matches_analytic():
    h = combined_response(cf_filters(FS, W_CF, W_A), 0.3)[0]
    s = 2j * np.pi * 0.3
    analytic = 1 - W_A * s / ((s + W_A) * (s + W_CF))
    assert abs(h) == pytest.approx(0.968, abs=5e-4)
    assert np.degrees(np.angle(h)) == pytest.approx(5.6, abs=0.06)
    assert abs(h - analytic) < 1e-4  # bilinear warping is negligible at 0.3 Hz


def test_cf_dip_near_005_hz():
    f = np.linspace(0.005, 1.0, 4000)
    h = np.abs(combined_response(cf_filters(FS, W_CF, W_A), f))
    # analytic minimum at w = sqrt(w_a w_cf): 1 - w_a / (w_a + w_cf) = 0.714 (a 28.6 % dip)
    assert h.min() == pytest.approx(1 - W_A / (W_A + W_CF), abs=1e-4)
    assert f[h.argmin()] == pytest.approx(np.sqrt(W_A * W_CF) / (2 * np.pi), abs=2e-3)


def test_cf_time_domain_sine_gain_and_phase():
    """The lfilter implementation itself: a perfect 0.3 Hz sine comes out with |H| 0.968, +5.6 deg."""
    t = np.arange(0, 200, 1 / FS)
    w = 2 * np.pi * 0.3
    y = np.sin(w * t)
    y_hat = complementary_filter(y, -w ** 2 * y, FS, W_CF, W_A)
    sl = t > 100
    M = np.column_stack([np.sin(w * t[sl]), np.cos(w * t[sl])])
    c, d = np.linalg.lstsq(M, y_hat[sl], rcond=None)[0]
    assert np.hypot(c, d) == pytest.approx(0.968, abs=5e-4)
    assert np.degrees(np.arctan2(d, c)) == pytest.approx(5.6, abs=0.06)


def test_cf_accel_path_dc_gain_10_s2():
    kin, acc = cf_filters(FS, W_CF, W_A)
    assert abs(acc.response(1e-7, FS)[0]) == pytest.approx(1 / (W_A * W_CF), rel=1e-9)
    assert abs(kin.response(1e-7, FS)[0]) == pytest.approx(1.0, rel=1e-9)


def test_cf_accel_bias_gives_10_cm_offset_from_the_first_sample():
    t = np.arange(0, 30, 1 / FS)
    th = np.tile([0.4, 0.1, -0.1, 0.0], (t.size, 1))  # last segment horizontal: f_zeta vertical
    log = rigid_boom_log(BOOM, t, th, 0 * th, 0 * th, tcp_accel_bias=(0.0, 0.01))
    res = run_cf(log, BOOM)
    err = res.y_tcp - log.truth["true_y_tcp"]
    assert np.max(np.abs(err - 0.10)) < 1e-9  # steady-state start: no transient


def hand_tustin_first_order(kind, w, T):
    """Coefficients (b0, b1, a1) of the bilinear transform of w/(s+w), 1/(s+w) or s/(s+w)."""
    k = 1 + w * T / 2
    a1 = -(1 - w * T / 2) / k
    if kind == "lp":
        return w * T / 2 / k, w * T / 2 / k, a1
    if kind == "int":
        return T / 2 / k, T / 2 / k, a1
    return 1 / k, -1 / k, a1


def loop_first_order(x, coef, dc):
    """Per-sample y_k = b0 x_k + b1 x_{k-1} - a1 y_{k-1}, at rest on x_0 (y_{-1} = dc x_0)."""
    b0, b1, a1 = coef
    y = np.empty_like(x)
    xp, yp = x[0], dc * x[0]
    for k in range(len(x)):
        y[k] = b0 * x[k] + b1 * xp - a1 * yp
        xp, yp = x[k], y[k]
    return y


def _inputs(n, seed=3):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    y_kin = 12.0 + 0.3 * np.sin(1.9 * t) + 0.01 * rng.standard_normal(n)
    a_y = -0.3 * 1.9 ** 2 * np.sin(1.9 * t) + 0.05 * rng.standard_normal(n) + 0.02
    return y_kin, a_y


def mirrored(x, w_slowest, T):
    """The robust start by hand: m = 8 time constants of the slowest bilinear pole
    z = (1 - wT/2)/(1 + wT/2); returns (x_m, ..., x_1, x_0, x_1, ...), m and the median of
    x_1..x_m, the constant the loops are at rest on before the mirrored samples."""
    tau = -T / math.log((1 - w_slowest * T / 2) / (1 + w_slowest * T / 2))
    m = min(len(x) - 1, round(8 * tau / T))
    return np.concatenate([x[m:0:-1], x]), m, statistics.median(x[1:m + 1].tolist())


def loop_first_order_from(x, coef, dc, rest):
    """:func:`loop_first_order` at rest on the constant input ``rest`` (y_{-1} = dc rest)."""
    return loop_first_order(np.concatenate([[rest], x]), coef, dc)[1:]


@pytest.mark.parametrize("start", ["robust", "first"])
def test_cf_matches_per_sample_loop_of_eq33(start):
    T = 1 / FS
    y_kin, a_y = _inputs(30000)
    lp, i_a, i_cf = (hand_tustin_first_order("lp", W_CF, T), hand_tustin_first_order("int", W_A, T),
                     hand_tustin_first_order("int", W_CF, T))
    if start == "first":
        ref = (loop_first_order(y_kin, lp, 1.0)
               + loop_first_order(loop_first_order(a_y, i_a, 1 / W_A), i_cf, 1 / W_CF))
    else:  # one window for both paths, from the slowest pole w_a
        (yk, m, r_k), (ay, _, r_a) = mirrored(y_kin, W_A, T), mirrored(a_y, W_A, T)
        assert m == 4000
        ref = (loop_first_order_from(yk, lp, 1.0, r_k)
               + loop_first_order_from(loop_first_order_from(ay, i_a, 1 / W_A, r_a), i_cf,
                                       1 / W_CF, r_a / W_A))[m:]
    got = complementary_filter(y_kin, a_y, FS, W_CF, W_A, start=start)
    assert np.max(np.abs(got - ref)) < 1e-12


@pytest.mark.parametrize("start", ["robust", "first"])
def test_cf3_matches_per_sample_loop(start):
    T, w = 1 / FS, 0.2
    y_kin, a_y = _inputs(30000)
    hp = hand_tustin_first_order("hp", w, T)
    it = hand_tustin_first_order("int", w, T)
    (yk, m, r_k), (ay, _, r_a) = mirrored(y_kin, w, T), mirrored(a_y, w, T)
    if start == "first":
        yk, ay, m, r_k, r_a = y_kin, a_y, 0, y_kin[0], a_y[0]
    f = loop_first_order_from
    kin = yk - f(f(f(yk, hp, 0, r_k), hp, 0, 0.0), hp, 0, 0.0)
    acc = f(f(f(ay, hp, 0, r_a), it, 1 / w, 0.0), it, 1 / w, 0.0)
    got = complementary_filter3(y_kin, a_y, FS, w, start=start)
    assert np.max(np.abs(got - (kin + acc)[m:])) < 1e-12


def test_cf3_is_one_at_every_frequency():
    w = 0.2
    f = np.concatenate([np.logspace(-4, np.log10(49.9), 400)])
    kin, acc = cf3_filters(FS, w)
    z = np.exp(2j * np.pi * f / FS)
    s_d = 2 * FS * (1 - 1 / z) / (1 + 1 / z)  # the bilinear differentiator
    assert np.max(np.abs(kin.response(f, FS) + acc.response(f, FS) * s_d ** 2 - 1)) < 1e-9
    # and with the continuous acceleration (j w)^2 Y, up to the bilinear warping
    lo = f < 1
    assert np.max(np.abs(combined_response((kin, acc), f[lo]) - 1)) < 1e-3
    # the continuous design sums to 1 exactly
    s = 2j * np.pi * f
    assert np.max(np.abs((3 * w * s ** 2 + 3 * w ** 2 * s + w ** 3) / (s + w) ** 3
                         + s / (s + w) ** 3 * s ** 2 - 1)) < 1e-12
    # zero DC gain on the acceleration: |s / (s + w)^3| ~ 2 pi f / w^3 as f -> 0
    assert abs(acc.response(1e-9, FS)[0]) == pytest.approx(2 * np.pi * 1e-9 / w ** 3, rel=1e-6)


def test_cf3_accel_bias_gives_no_offset():
    t = np.arange(0, 30, 1 / FS)
    th = np.tile([0.4, 0.1, -0.1, 0.0], (t.size, 1))
    log = rigid_boom_log(BOOM, t, th, 0 * th, 0 * th, tcp_accel_bias=(0.0, 0.01))
    res = run_cf3(log, BOOM)
    assert np.max(np.abs(res.y_tcp - log.truth["true_y_tcp"])) < 1e-12


def test_cf3_follows_slow_moves_cf_distorts_them():
    """A perfect slow move (0.05 Hz): cf3 reproduces it, cf shows the 28.6 % dip."""
    t = np.arange(0, 300, 1 / FS)
    w = 2 * np.pi * 0.05
    y = 12 + 0.5 * np.sin(w * t)
    a = -0.5 * w ** 2 * np.sin(w * t)
    sl = t > 150
    e3 = complementary_filter3(y, a, FS)[sl] - y[sl]
    e1 = complementary_filter(y, a, FS)[sl] - y[sl]
    assert np.max(np.abs(e3)) < 1e-3
    assert np.max(np.abs(e1)) > 0.1


def _moving_log(**kw):
    t = np.arange(0, 40, 1 / FS)
    th, thd, thdd = sine_motion(t, [0.4, 0.1, -0.1, -0.2], [0.005] * 4, [0.3] * 4)
    return rigid_boom_log(BOOM, t, th, thd, thdd, **kw)


def test_cf_theta_source_tcp_gyro_uses_observer_on_tcp_imu():
    log = _moving_log(tcp_omega=True)
    res = run_cf(log, BOOM, {"theta_source": "tcp_gyro"})
    ref = luenberger_observer(accel_inclination(log.tcp_f_xi, log.tcp_f_zeta), log.tcp_omega,
                              log.fs)[0]
    assert np.max(np.abs(res.channels["theta_T"] - ref)) == 0.0
    default = run_cf(log, BOOM)
    assert np.array_equal(default.channels["theta_T"], default.theta[:, -1])


def test_cf_needs_tcp_data():
    with pytest.raises(EstimatorError, match="tcp_omega"):
        run_cf(_moving_log(), BOOM, CfParams(theta_source="tcp_gyro"))
    with pytest.raises(EstimatorError, match="TCP accelerometer"):
        run_cf3(_moving_log(tcp=False), BOOM)


def test_cf_better_than_observer_on_moving_boom():
    """The TCP accelerometer takes the motion the observer lags behind: the dynamic error
    (through the high-pass of eq. 21) less than half the observer's (cf 1.2 cm, observer
    2.9 cm), the rms (with cf's offset of 0.9 cm) 0.62 of it."""
    from tcpest.evaluate.metrics import dynamic_error
    from tcpest.estimate.observer import run_observer
    log = _moving_log(noise_f=0.01, noise_omega=0.001)
    sl = log.t > 20
    y = log.truth["true_y_tcp"]
    rms = lambda e: float(np.sqrt(np.mean(e[sl] ** 2)))
    cf, obs = run_cf(log, BOOM).y_tcp - y, run_observer(log, BOOM).y_tcp - y
    assert rms(dynamic_error(cf, FS)) < 0.5 * rms(dynamic_error(obs, FS))
    assert rms(cf) < 0.65 * rms(obs)


@pytest.mark.parametrize("make, table, key, value", [
    (lambda: cf_filters(FS, w_cf=1e9, w_a=0.2, source="p.toml"), "cf", "w_cf", "1e+09"),
    (lambda: cf_filters(FS, w_cf=0.5, w_a=-1.0, source="p.toml"), "cf", "w_a", "-1"),
    (lambda: cf3_filters(FS, w=FS * np.pi, source="p.toml"), "cf3", "w", "314.159"),
])
def test_corner_frequencies_checked_where_the_filters_are_built(make, table, key, value):
    with pytest.raises(ConfigError) as exc:
        make()
    msg = str(exc.value)
    assert msg.startswith(f"p.toml: [{table}].{key} = {value} rad/s") and "\n" not in msg
    cf3_filters(FS, w=0.999 * FS * np.pi)  # just below Nyquist is allowed
