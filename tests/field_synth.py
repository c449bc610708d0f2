"""Field-like test data: rigid-boom logs with slow joint moves and pumping (exact, from
tests/synth.py), and reference files made from their truth on another clock.

``joint_move_log`` builds the log; ``make_reference`` samples its true TCP at a reference rate on
a shifted, drifting, jittered clock with noise, NaN rows and dropouts. The reference value at a
reference time t_ref is the truth at the log time t_ref + offset + drift (t_ref - pivot), taken
from a cubic spline of the 100 Hz truth (interpolation error below 1e-6 m for these motions).
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from synth import rigid_boom_log, with_kinematics
from tcpest.boom import load_boom

POSE = np.array([0.6, 0.2, -0.1, -0.4])  # rad, a working pose of the default boom


def _cycloid(t, t0, T, amp):
    """A smooth move by ``amp`` rad from t0 to t0 + T (zero speed and acceleration at both
    ends): value, first and second derivative."""
    u = np.clip((t - t0) / T, 0.0, 1.0)
    inside = (t > t0) & (t < t0 + T)
    th = amp * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
    thd = np.where(inside, amp * (1 - np.cos(2 * np.pi * u)) / T, 0.0)
    thdd = np.where(inside, amp * 2 * np.pi * np.sin(2 * np.pi * u) / T ** 2, 0.0)
    return th, thd, thdd


def joint_move_log(duration=180.0, fs=100.0, *, moves=True, pumping=True, seed=0,
                   noise=True, move_every=12.0, move_deg=(2.0, 6.0), move_s=(3.0, 8.0),
                   pump_hz=0.3, pump_deg=0.25, t0=0.0):
    """(log, boom): a rigid 4-segment boom (default geometry, rigid kinematics) holding POSE,
    with smooth joint moves of ``move_deg`` degrees lasting ``move_s`` s every ``move_every``
    s (random segment, sign and size) and a pumping oscillation of ``pump_deg`` degrees at
    ``pump_hz`` on every segment; gyro bias and MEMS-like noise when ``noise``."""
    boom = with_kinematics(load_boom(None), "rigid")
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs))
    t = t0 + np.arange(n) / fs
    th = np.tile(POSE, (n, 1))
    thd, thdd = np.zeros((n, 4)), np.zeros((n, 4))
    if moves:
        for start in np.arange(t0 + 5.0, t0 + duration - 5.0, move_every):
            i = int(rng.integers(0, 4))
            amp = np.radians(rng.uniform(*move_deg)) * rng.choice([-1.0, 1.0])
            T = float(rng.uniform(*move_s))
            a, b, c = _cycloid(t, start + rng.uniform(0, 2.0), T, amp)
            th[:, i] += a
            thd[:, i] += b
            thdd[:, i] += c
    if pumping:
        w = 2 * np.pi * pump_hz
        amp = np.radians(pump_deg) * np.array([0.3, 0.6, 0.8, 1.0])
        ph = rng.uniform(0, 2 * np.pi)
        th += amp * np.sin(w * t + ph)[:, None]
        thd += amp * w * np.cos(w * t + ph)[:, None]
        thdd -= amp * w * w * np.sin(w * t + ph)[:, None]
    kw = dict(gyro_bias=np.array([0.002, -0.001, 0.0015, 0.0]), noise_f=0.03,
              noise_omega=0.001, seed=seed) if noise else {}
    log = rigid_boom_log(boom, t, th, thd, thdd, tcp=True, **kw)
    log.meta.dt = 1.0 / fs
    log.meta.source = "<joint-move log>"
    return log, boom


def make_reference(log, *, rate=20.0, offset=0.0, drift_ppm=0.0, jitter=0.2, noise=0.003,
                   dropouts=(), nan_every=0, seed=1, t_start=None, t_end=None, x=True):
    """(t_ref, y_ref, x_ref) of a reference instrument at ``rate`` Hz on its own clock:
    t_log = t_ref + offset + drift_ppm 1e-6 (t_ref - pivot), pivot the middle of the span.
    ``jitter``: uniform step jitter as a fraction of the step; ``noise``: white noise std (m);
    ``dropouts``: (a, b) stretches of reference time without samples; ``nan_every``: every
    k-th y value NaN. By default the span covers the log on the reference clock, less 1 s."""
    rng = np.random.default_rng(seed)
    ty = CubicSpline(log.t, log.truth["true_y_tcp"])
    tx = CubicSpline(log.t, log.truth["true_x_tcp"])
    a = (log.t[0] - offset + 1.0) if t_start is None else t_start
    b = (log.t[-1] - offset - 1.0) if t_end is None else t_end
    step = 1.0 / rate
    n = int((b - a) / step)
    t_ref = a + step * np.arange(n)
    if jitter:
        t_ref = t_ref + rng.uniform(-jitter / 2, jitter / 2, n) * step
    t_ref = t_ref[(t_ref >= a) & (t_ref <= b)]
    for lo, hi in dropouts:
        t_ref = t_ref[(t_ref < lo) | (t_ref > hi)]
    pivot = 0.5 * (a + b)
    t_log = t_ref + offset + drift_ppm * 1e-6 * (t_ref - pivot)
    inside = (t_log >= log.t[0]) & (t_log <= log.t[-1])
    y = np.where(inside, ty(t_log), np.nan) + noise * rng.standard_normal(t_ref.size)
    xr = np.where(inside, tx(t_log), np.nan) + noise * rng.standard_normal(t_ref.size)
    if nan_every:
        y[::nan_every] = np.nan
    return t_ref, y, (xr if x else None)
