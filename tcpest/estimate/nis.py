"""Normalised innovation squared (NIS): the consistency statistic of a Kalman filter's run."""
from __future__ import annotations

import numpy as np
from scipy.stats import chi2


def nis_summary(nis, dof) -> dict:
    """Mean NIS and the fraction of samples inside the two-sided chi-square 95 % interval.

    ``dof`` scalar or per sample (measurements used). Also the 95 % interval of the mean NIS
    over all samples (n * mean ~ chi2(sum dof)) for a consistency test of the whole run.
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
    }
