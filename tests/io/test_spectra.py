"""Signal tools of the sensor check (tcpest.io.spectra) against scipy.signal and closed forms."""
import numpy as np
import scipy.signal as ss

from tcpest.io.spectra import band_pass, block_mean, cross_spectra, lowpass


def test_cross_spectra_equal_scipy_csd_and_welch():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3000, 3)).cumsum(axis=0)
    y = 0.7 * x + rng.standard_normal((3000, 3))
    f, pxx, pyy, pxy, m = cross_spectra(x, y, 20.0, 200)
    f2, ref_xy = ss.csd(x, y, fs=20.0, nperseg=200, detrend="linear", axis=0)
    _, ref_xx = ss.welch(x, fs=20.0, nperseg=200, detrend="linear", axis=0)
    _, ref_yy = ss.welch(y, fs=20.0, nperseg=200, detrend="linear", axis=0)
    assert m == 29 and np.allclose(f, f2)
    np.testing.assert_allclose(pxy / m, ref_xy, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(pxx / m, ref_xx, rtol=1e-10)
    np.testing.assert_allclose(pyy / m, ref_yy, rtol=1e-10)




def test_lowpass_is_the_zero_phase_butterworth_of_scipy():
    fs = 20.0
    t = np.arange(2400) / fs
    rng = np.random.default_rng(3)
    x = np.column_stack([np.sin(2 * np.pi * 0.03 * t) + 0.5 * np.sin(2 * np.pi * 0.4 * t)
                         + 0.1 * rng.standard_normal(t.size),
                         np.cos(2 * np.pi * 0.05 * t + 1) + 0.3 * rng.standard_normal(t.size)])
    ref = ss.sosfiltfilt(ss.butter(4, 0.1, fs=fs, output="sos"), x, axis=0, padlen=1000)
    ours = lowpass(x, fs, 0.1)
    for edge, tol in ((200, 0.06), (600, 1e-3)):  # the two differ only in their edge handling
        inner = slice(edge, -edge)
        err = np.abs(ours[inner] - ref[inner]).max(axis=0)
        assert np.all(err < tol * ref[inner].std(axis=0)), (edge, err)


def test_band_pass_its_integral_and_derivative_of_a_sine_in_closed_form():
    fs, n = 20.0, 4000
    t = np.arange(n) / fs
    lo, hi = 0.15, 1.5
    inner = slice(400, -400)  # the transients of the even extension stay at the ends
    for f in (0.05, 0.3, 0.9, 3.0):
        w = 2 * np.pi * f
        x = np.column_stack([np.sin(w * t), 2 * np.cos(w * t)])
        g = 1 / (1 + (f / hi) ** 8) - 1 / (1 + (f / lo) ** 8)  # |lowpass(hi)| - |lowpass(lo)|
        np.testing.assert_allclose(band_pass(x, fs, lo, hi)[inner], g * x[inner], atol=2e-3)
        integ, deriv = band_pass(x, fs, lo, hi, integral=True)
        ref_int = g * np.column_stack([-np.cos(w * t), 2 * np.sin(w * t)]) / w
        ref_der = g * w * np.column_stack([np.cos(w * t), -2 * np.sin(w * t)])
        np.testing.assert_allclose(integ[inner], ref_int[inner], atol=2e-3 / w)
        np.testing.assert_allclose(deriv[inner], ref_der[inner], atol=2e-3 * w)
    assert 0.99 < 1 / (1 + (0.6 / hi) ** 8) - 1 / (1 + (0.6 / lo) ** 8) <= 1  # flat in the band


def test_block_mean_drops_the_partial_block():
    x = np.arange(14.0).reshape(7, 2)
    np.testing.assert_array_equal(block_mean(x, 3), [[2.0, 3.0], [8.0, 9.0]])
    np.testing.assert_array_equal(block_mean(x, 1), x)
