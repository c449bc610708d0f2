"""Signal tools of the sensor check (docs/sensor-check.md): block means, zero-phase Butterworth
low and band passes (and the band-passed integral and derivative), Welch cross spectra. Numpy
only, so that reading a log stays cheap to import.

The filters work in the frequency domain on the even extension of a signal (no jump at the ends,
like ``scipy.signal.filtfilt``'s even padding); the first and last few seconds still carry the
filters' transients and are dropped by the callers.
"""
from __future__ import annotations

import numpy as np


def block_mean(x: np.ndarray, q: int) -> np.ndarray:
    """Means of consecutive blocks of ``q`` rows of ``x`` (a trailing partial block dropped)."""
    n = x.shape[0] // q * q
    return x[:n].reshape(-1, q, *x.shape[1:]).mean(axis=1)


def _butter_lp(f: np.ndarray, fc: float, order: int) -> np.ndarray:
    """|H|^2 of an ``order``-th order Butterworth low pass: the gain of it applied forward and
    backward (zero phase)."""
    return 1.0 / (1.0 + (f / fc) ** (2 * order))


def _even_fft_filter(x: np.ndarray, fs: float, gains) -> list[np.ndarray]:
    """``x`` (n, ...) filtered along axis 0 by each frequency response in ``gains`` (functions of
    f in Hz, complex allowed), applied to the FFT of the even extension of x."""
    n = x.shape[0]
    spec = np.fft.rfft(np.concatenate([x, x[::-1]], axis=0), axis=0)
    f = np.fft.rfftfreq(2 * n, 1.0 / fs)
    shape = (-1,) + (1,) * (x.ndim - 1)
    return [np.fft.irfft(spec * g(f).reshape(shape), n=2 * n, axis=0)[:n] for g in gains]


def lowpass(x: np.ndarray, fs: float, fc: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low pass of (n, k) ``x`` along axis 0: the magnitude of an
    ``order``-th order Butterworth applied forward and backward (as ``scipy.signal.sosfiltfilt``),
    1 / (1 + (f / fc)^(2 order)), applied to the even extension of x."""
    return _even_fft_filter(x, fs, [lambda f: _butter_lp(f, fc, order)])[0]


def band_pass(x: np.ndarray, fs: float, lo: float, hi: float, order: int = 4,
              integral: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Zero-phase band pass lowpass(hi) - lowpass(lo) of (n, k) ``x`` along axis 0 (no DC);
    with ``integral`` the pair (time integral, time derivative) of the band-passed x instead
    (units x s and x / s; no drift, since the band has no DC)."""
    def band(f):
        return _butter_lp(f, hi, order) - _butter_lp(f, lo, order)

    if not integral:
        return _even_fft_filter(x, fs, [band])[0]

    def integ(f):
        iw = 2j * np.pi * f
        return np.divide(band(f), iw, out=np.zeros_like(iw), where=f > 0)

    return tuple(_even_fft_filter(x, fs, [integ, lambda f: band(f) * 2j * np.pi * f]))


def cross_spectra(x: np.ndarray, y: np.ndarray, fs: float, nper: int):
    """Welch estimates of (n, k) signals x, y: Hann window, 50 % overlap, linear detrend per
    segment (as ``scipy.signal.csd(..., detrend="linear")``, vectorised). Returns (f, Pxx, Pyy,
    Pxy, segments): one-sided densities summed (not averaged) over the segments."""
    step = nper // 2
    m = (x.shape[0] - nper) // step + 1
    idx = np.arange(nper)[None, :] + step * np.arange(m)[:, None]
    t = np.arange(nper) - (nper - 1) / 2.0
    win = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(nper) / nper)  # periodic Hann (scipy's default)

    def seg(a):
        s = a[idx]  # (m, nper, k)
        s = s - s.mean(axis=1, keepdims=True)
        slope = (s * t[None, :, None]).sum(axis=1, keepdims=True) / (t * t).sum()
        return np.fft.rfft((s - slope * t[None, :, None]) * win[None, :, None], axis=1)

    fx, fy = seg(x), seg(y)
    scale = 1.0 / (fs * (win * win).sum())
    w1 = np.full(nper // 2 + 1, 2.0)
    w1[0] = 1.0
    if nper % 2 == 0:
        w1[-1] = 1.0
    w1 = (w1 * scale)[:, None]
    pxx = (np.abs(fx) ** 2).sum(axis=0) * w1
    pyy = (np.abs(fy) ** 2).sum(axis=0) * w1
    pxy = (np.conj(fx) * fy).sum(axis=0) * w1
    return np.fft.rfftfreq(nper, 1.0 / fs), pxx, pyy, pxy, m
