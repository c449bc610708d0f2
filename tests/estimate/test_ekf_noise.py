"""The EKF noise model (tcpest.estimate.ekf_noise): the running mean square that sets the
accelerometer rows' variance along gravity, against a direct evaluation of its formula, its
closed form for a constant input, causality and the white-noise variance."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tcpest.conventions import G
from tcpest.estimate.ekf_noise import FLOOR, PRIOR_S, filter_noise, running_mean_square
from tcpest.estimate.ekf_params import EkfParams


def _direct(e, dt, window, prior, prior_s):
    """The defining sums, term by term."""
    lam, w0 = math.exp(-dt / window), max(prior_s / dt, 1.0)
    out = []
    for k in range(len(e)):
        num, den = w0 * lam ** k * prior, w0 * lam ** k
        for j in range(k):
            if np.isfinite(e[j]):
                num += lam ** (k - 1 - j) * e[j] ** 2
                den += lam ** (k - 1 - j)
        out.append(num / den)
    return np.array(out)


def test_running_mean_square_is_its_formula():
    rng = np.random.default_rng(0)
    e = rng.normal(0, 0.3, 400)
    e[[0, 17, 18, 200]] = np.nan
    got = running_mean_square(e, 0.01, 0.5, 0.02, 0.1)
    np.testing.assert_allclose(got, _direct(e, 0.01, 0.5, 0.02, 0.1), rtol=1e-12)
    assert got[0] == 0.02 and got[1] == 0.02  # the prior until the first valid sample


def test_running_mean_square_of_a_constant_and_its_causality():
    """e^2 = c from the start: (w0 l^k p + c (1 - l^k) / (1 - l)) / (w0 l^k + (1 - l^k) / (1 - l));
    samples at or after k do not change the value at k."""
    dt, window, p, c = 0.01, 2.0, 0.5, 0.04
    e = np.full(3000, math.sqrt(c))
    lam, w0 = math.exp(-dt / window), PRIOR_S / dt
    k = np.arange(e.size)
    s = (1 - lam ** k) / (1 - lam)
    want = (w0 * lam ** k * p + c * s) / (w0 * lam ** k + s)
    got = running_mean_square(e, dt, window, p, PRIOR_S)
    np.testing.assert_allclose(got, want, rtol=1e-10)
    assert got[-1] == pytest.approx(c, rel=1e-5)
    e2 = e.copy()
    e2[1500:] = 10.0
    got2 = running_mean_square(e2, dt, window, p, PRIOR_S)
    np.testing.assert_array_equal(got2[:1501], got[:1501])
    assert got2[1501] > got[1501]


def test_running_mean_square_of_white_noise_is_its_variance():
    rng = np.random.default_rng(3)
    e = rng.normal(0, 0.2, 200_000)
    got = running_mean_square(e, 0.01, 10.0, 1.0, PRIOR_S)
    assert np.mean(got[10_000:]) == pytest.approx(0.04, rel=0.01)


def test_r_along_window_floor_and_off():
    """Along gravity: the running mean square of |f| - g, never below FLOOR times the sensor's
    white noise; along_gravity_window = 0 gives the isotropic R (the previous release)."""
    dt = 0.01
    n = 11000  # at rest for 80 s (the prior fades with the window), then pumping for 30 s
    theta = 0.3
    rng = np.random.default_rng(1)
    dev = np.where(np.arange(n) < 8000, 0.0, 0.5 * np.sin(2 * np.pi * 0.3 * dt * np.arange(n)))
    f_xi, f_zeta = (G + dev) * math.sin(theta), (G + dev) * math.cos(theta)
    noise = filter_noise(EkfParams(), dt, 1)
    v = noise.r_along(f_xi, f_zeta, 0)
    assert v[0] == pytest.approx(noise.r_f[0])  # the prior
    lam, w0 = math.exp(-dt / 10.0), PRIOR_S / dt
    fading = w0 * lam ** 1000 * noise.r_f[0] / (w0 * lam ** 1000 + (1 - lam ** 1000) / (1 - lam))
    assert v[1000] == pytest.approx(fading, rel=1e-9) and fading > noise.r_white[0]  # 10 s at rest
    np.testing.assert_array_equal(v[7000:8001], FLOOR * noise.r_white[0])  # then the floor
    assert v[-1] == pytest.approx(np.mean(dev[8000:] ** 2), rel=0.2)  # pumping: its mean square
    np.testing.assert_allclose(v, np.maximum(running_mean_square(
        np.hypot(f_xi, f_zeta) - G, dt, 10.0, noise.r_f[0], PRIOR_S), FLOOR * noise.r_white[0]))
    off = filter_noise(EkfParams(along_gravity_window=0.0), dt, 1)
    f_xi = f_xi + rng.normal(0, 0.02, n)
    np.testing.assert_array_equal(off.r_along(f_xi, f_zeta, 0), off.r_accel(f_xi, f_zeta, 0))
