"""Noise figures of gyros and accelerometers from a static stretch of a log (``static_noise``).

The EKF parameters may ask for it (``static_noise = "auto"`` or ``[t0, t1]``): the noise
densities of the stretch then replace the datasheet defaults.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from tcpest.errors import ConfigError, InputError
from tcpest.estimate.ekf_params import EkfParams


def _given_window(log, t0: float, t1: float) -> slice:
    """Samples of the time range [t0, t1] s; ConfigError when too short or across a gap."""
    idx = np.flatnonzero((log.t >= t0) & (log.t <= t1))
    if idx.size < 10:
        raise ConfigError(f"{log.meta.source}: static_noise range [{t0}, {t1}] s holds "
                          f"{idx.size} samples; give a range inside the log "
                          f"({log.t[0]:.3f}..{log.t[-1]:.3f} s) with at least 10 samples")
    for g in log.meta.gaps:
        if idx[0] < g.index <= idx[-1]:
            raise ConfigError(f"{log.meta.source}: static_noise range [{t0}, {t1}] s spans the "
                              f"gap at {g.t_before:.3f} s; choose a gap-free range")
    return slice(int(idx[0]), int(idx[-1]) + 1)


def _quietest_window(log, window: float, gyro_ref: float, acc_ref: float) -> slice:
    """The gap-free window of ``window`` s (step window/2) whose summed variance of every gyro
    and every |f| (normalised by the reference figures) is smallest."""
    dt, N = log.dt, log.n_segments
    w = max(10, int(round(window / dt)))
    chans = [log.omega[:, i] / gyro_ref for i in range(N)]
    chans += [np.hypot(log.f_xi[:, i], log.f_zeta[:, i]) / acc_ref for i in range(N)]
    if log.has_tcp:
        chans.append(np.hypot(log.tcp_f_xi, log.tcp_f_zeta) / acc_ref)
    X = np.column_stack(chans)
    best = None
    for piece in log.pieces():
        Xp = X[piece]
        if Xp.shape[0] < w:
            continue
        Xp = Xp - np.nanmean(Xp, axis=0)
        c1 = np.concatenate([np.zeros((1, Xp.shape[1])), np.cumsum(Xp, axis=0)])
        c2 = np.concatenate([np.zeros((1, Xp.shape[1])), np.cumsum(Xp * Xp, axis=0)])
        starts = np.arange(0, Xp.shape[0] - w + 1, max(1, w // 2))
        s1 = c1[starts + w] - c1[starts]
        s2 = c2[starts + w] - c2[starts]
        score = np.sum(s2 / w - (s1 / w) ** 2, axis=1)
        score[~np.isfinite(score)] = np.inf
        j = int(np.argmin(score))
        if np.isfinite(score[j]) and (best is None or score[j] < best[0]):
            best = (score[j], piece.start + starts[j])
    if best is None:
        raise InputError(f"{log.meta.source}: no gap-free, NaN-free stretch of {window} s for the "
                         "static noise estimate; give static_noise = [t0, t1] or a shorter window")
    return slice(best[1], best[1] + w)


def estimate_static_noise(log, window: float = 5.0, time_range=None) -> dict:
    """Noise of gyros and accelerometers from a static stretch of the log.

    ``time_range`` (t0, t1) in s, or None: the gap-free window of ``window`` s (step window/2)
    whose summed variance of every gyro and every |f| (normalised by the default figures) is
    smallest. Returns per-sample stds, the equivalent densities (std * sqrt(dt)), the mean gyro
    rate in the window (the gyro bias if the boom stood still) and whether it looks static:
    every std within 3x the default sensor figures of :class:`EkfParams` at the log's rate.
    """
    dt = log.dt
    ref = EkfParams()
    gyro_ref = float(np.max(ref.gyro_noise_density)) / math.sqrt(dt)  # rad/s per sample
    acc_ref = float(np.max(ref.accel_noise_density)) / math.sqrt(dt)  # m/s^2 per sample
    if time_range is not None:
        sl, detected = _given_window(log, *time_range), False
    else:
        sl, detected = _quietest_window(log, window, gyro_ref, acc_ref), True
    om = log.omega[sl]
    gyro_std = np.nanstd(om, axis=0)
    acc_std = np.sqrt(0.5 * (np.nanvar(log.f_xi[sl], axis=0) + np.nanvar(log.f_zeta[sl], axis=0)))
    out = {
        "window_s": [float(log.t[sl][0]), float(log.t[sl][-1])],
        "detected": detected,
        "samples": int(om.shape[0]),
        "gyro_std": gyro_std.tolist(),  # rad/s per sample
        "accel_std": acc_std.tolist(),  # m/s^2 per sample and axis
        "gyro_noise_density": (gyro_std * math.sqrt(dt)).tolist(),  # rad/s/sqrt(Hz)
        "accel_noise_density": (acc_std * math.sqrt(dt)).tolist(),  # m/s^2/sqrt(Hz)
        "gyro_mean": np.nanmean(om, axis=0).tolist(),  # rad/s
    }
    if log.has_tcp:
        tstd = math.sqrt(0.5 * (np.nanvar(log.tcp_f_xi[sl]) + np.nanvar(log.tcp_f_zeta[sl])))
        out["tcp_accel_std"] = tstd
        out["tcp_accel_noise_density"] = tstd * math.sqrt(dt)
    # "static" if the quietest window is within 3x the default sensor figures
    out["static"] = bool(np.all(gyro_std < 3 * gyro_ref) and np.all(acc_std < 3 * acc_ref))
    if not out["static"]:
        w0, w1 = out["window_s"]
        out["warning"] = (f"the static-noise window {w0:.1f}-{w1:.1f} s "
                          "still moves (std > 3x the default sensor figures): the estimated noise "
                          "figures are upper bounds; give a static time range with "
                          "static_noise = [t0, t1]")
    return out


def apply_static_noise(p: EkfParams, log) -> tuple[EkfParams, dict | None]:
    """Replace the noise densities by the static-stretch estimate if ``p.static_noise`` asks."""
    if p.static_noise is None:
        return p, None
    est = estimate_static_noise(log, p.static_window,
                                None if p.static_noise == "auto" else p.static_noise)
    floor = 1e-9  # a perfectly noise-free stretch (synthetic data) must not give zero variance
    upd = {"gyro_noise_density": tuple(max(v, floor) for v in est["gyro_noise_density"]),
           "accel_noise_density": tuple(max(v, floor) for v in est["accel_noise_density"])}
    if "tcp_accel_noise_density" in est:
        upd["tcp_accel_noise_density"] = max(est["tcp_accel_noise_density"], floor)
    return replace(p, **upd), est
