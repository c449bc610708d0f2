"""Normalised innovation squared (NIS): the consistency statistic of a Kalman filter's run."""
from __future__ import annotations

import numpy as np
from scipy.stats import chi2


def effective_samples(x) -> float:
    """Number of independent samples a correlated series x is worth for its mean:
    n / tau, tau = 1 + 2 sum_k rho_k the integrated autocorrelation time (rho_k the sample
    autocorrelation, summed while it stays positive; FFT), at most n."""
    x = np.asarray(x, float) - np.mean(x)
    n = x.size
    if n < 3 or not np.any(x):
        return float(n)
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    rho = acf[1:] / acf[0]
    stop = np.flatnonzero(rho <= 0.0)
    tau = 1.0 + 2.0 * float(np.sum(rho[:stop[0] if stop.size else n - 1]))
    return float(n / max(tau, 1.0))


def nis_summary(nis, dof) -> dict:
    """Mean NIS and the fraction of samples inside the two-sided chi-square 95 % interval.

    ``dof`` scalar or per sample (measurements used). Also the 95 % interval of the mean NIS
    over all samples (n * mean ~ chi2(sum dof)) for a consistency test of the whole run, and the
    same interval for the correlated innovations of a real log: the mean of n_eff
    (:func:`effective_samples`) independent samples, n_eff * mean ~ chi2(n_eff * dof).
    """
    nis = np.asarray(nis, float)
    dof = np.broadcast_to(np.asarray(dof, float), nis.shape)
    ok = np.isfinite(nis) & (dof > 0)
    if not ok.any():
        return {"samples": 0}
    nis, dof = nis[ok], dof[ok]
    levels, inverse = np.unique(dof, return_inverse=True)  # few distinct row counts
    lo = chi2.ppf(0.025, levels)[inverse]
    hi = chi2.ppf(0.975, levels)[inverse]
    total = float(dof.sum())
    n_eff = effective_samples(nis)
    eff = float(dof.mean()) * n_eff
    return {
        "samples": int(nis.size),
        "dof": float(dof.mean()),
        "mean": float(nis.mean()),
        "expected_mean": float(dof.mean()),
        "fraction_inside_95": float(np.mean((nis >= lo) & (nis <= hi))),
        "fraction_above_95": float(np.mean(nis > hi)),
        "per_sample_bounds_95": [float(lo.mean()), float(hi.mean())],
        "mean_bounds_95": [float(chi2.ppf(0.025, total) / nis.size),
                           float(chi2.ppf(0.975, total) / nis.size)],
        "effective_samples": n_eff,
        "mean_bounds_95_correlated": [float(chi2.ppf(0.025, eff) / n_eff),
                                      float(chi2.ppf(0.975, eff) / n_eff)],
    }
