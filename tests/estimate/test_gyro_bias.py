"""The least-squares gyro bias of eq. (26) integrated (tcpest.estimate.gyro_bias): exact on
noise-free motion, unbiased with the spread of the closed-form variance of the line fit."""
import numpy as np
import pytest

from tcpest.estimate.gyro_bias import BIAS_FIT_WINDOW_S, fit_gyro_bias

FS = 50.0
T = 1.0 / FS


def _motion(n):
    """theta_k of a boom moving at the pumping frequency and slewing slowly (rad)."""
    t = np.arange(n) * T
    return 0.4 + 0.05 * np.sin(2 * np.pi * 0.3 * t) + 0.02 * np.sin(0.7 * t + 1.0) + 0.003 * t


def _gyro(theta, bias):
    """omega_k with T sum_{j<k} omega_j = theta_k - theta_0 + b t_k exactly (the rectangle rule
    the observer of eq. 27 integrates with)."""
    return np.append(np.diff(theta), theta[-1] - theta[-2]) / T + bias


def _slope_variance(m, var_a, var_w):
    """Closed-form variance of the fitted b over m samples: c^T Sigma c with the least-squares
    slope weights c_k = (t_k - t_mean) / S_tt and Sigma = var_a I (white theta_a noise) +
    var_w T^2 min(k, l) (the random walk of the integrated white gyro noise)."""
    t = np.arange(m) * T
    c = (t - t.mean()) / np.sum((t - t.mean()) ** 2)
    k = np.arange(m)
    sigma = var_a * np.eye(m) + var_w * T * T * np.minimum.outer(k, k)
    return float(c @ sigma @ c)


def test_noise_free_motion_gives_the_bias_exactly():
    n = int(60 * FS)
    theta = _motion(n)
    for bias in (0.0, 0.012, -0.03):
        fit = fit_gyro_bias(theta, _gyro(theta, bias), FS)
        assert fit.bias == pytest.approx(bias, abs=1e-12)
        assert fit.theta0 == pytest.approx(theta[0], abs=1e-12)
        assert fit.samples == int(BIAS_FIT_WINDOW_S * FS)


@pytest.mark.parametrize("var_a, var_w", [(0.01 ** 2, 0.0), (0.01 ** 2, 0.002 ** 2)])
def test_unbiased_with_the_closed_form_spread(var_a, var_w):
    """300 noisy logs: (b_fit - b) / sd, sd from the closed form, has mean 0 and std 1 (within
    the sampling error of 300 draws); for white theta_a noise the fit's own standard error is
    that sd, with the gyro's random walk it is a lower bound."""
    rng = np.random.default_rng(7)
    n = int(40 * FS)
    m = int(BIAS_FIT_WINDOW_S * FS)
    theta = _motion(n)
    sd = np.sqrt(_slope_variance(m, var_a, var_w))
    z, se = [], []
    for _ in range(300):
        theta_a = theta + np.sqrt(var_a) * rng.standard_normal(n)
        omega = _gyro(theta, 0.012) + np.sqrt(var_w) * rng.standard_normal(n)
        fit = fit_gyro_bias(theta_a, omega, FS)
        z.append((fit.bias - 0.012) / sd)
        se.append(fit.se)
    z = np.array(z)
    assert abs(z.mean()) < 3 / np.sqrt(300) and 0.85 < z.std() < 1.15
    if var_w == 0.0:
        assert np.median(se) == pytest.approx(sd, rel=0.02)
    else:
        assert np.median(se) < 0.75 * sd


def test_missing_samples_are_left_out_or_bridged():
    """theta_a NaN: the sample leaves the fit; a NaN gyro rate is bridged linearly, exact for
    a boom slewing at a constant rate."""
    n = int(40 * FS)
    t = np.arange(n) * T
    theta = 0.3 + 0.02 * t
    omega = _gyro(theta, -0.004)
    theta[[0, 5, 100]] = np.nan
    omega[[3, 4, 900]] = np.nan
    fit = fit_gyro_bias(theta, omega, FS)
    assert fit.bias == pytest.approx(-0.004, abs=1e-12)
    assert fit.theta0 == pytest.approx(0.3, abs=1e-12)
    assert fit.samples == int(BIAS_FIT_WINDOW_S * FS) - 3


def test_too_few_samples_give_no_bias():
    fit = fit_gyro_bias(np.array([0.1, np.nan, 0.2]), np.zeros(3), FS)
    assert fit.bias == 0.0 and np.isnan(fit.theta0) and fit.samples == 2
    fit = fit_gyro_bias(np.full(10, 0.1), np.full(10, np.nan), FS)
    assert fit.bias == 0.0
    # a piece shorter than the window: the whole piece
    theta = _motion(200)
    assert fit_gyro_bias(theta, _gyro(theta, 0.01), FS).bias == pytest.approx(0.01, abs=1e-12)
