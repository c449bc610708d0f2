"""Accelerometer-only inclination, eq. (25), unfiltered (``accel``) and low-passed (``accel_lp``).

``accel_lp`` is the paper's "realistic inclination sensor" of section 4.1: a 2-axis
accelerometer whose signals pass a low-pass (default 2nd-order Butterworth, 5 Hz, causal,
started in the steady state of the first sample) before theta_a = atan2(f_xi, f_zeta).
Filtering the two force components rather than the angle is what such a sensor does and is
free of angle wrap-around; for slow motion both give the same result.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from tcpest.conventions import theta_from_specific_force
from tcpest.errors import EstimatorError
from tcpest.estimate.filters import Path, Section
from tcpest.estimate.kinematics import rigid_body_tcp
from tcpest.estimate.params import AccelLpParams, resolve, to_jsonable
from tcpest.estimate.result import PipelineResult, run_piecewise


def lowpass_path(fs: float, cutoff_hz: float = 5.0, order: int = 2, kind: str = "butter") -> Path:
    """Digital low-pass at sample rate fs (Hz), -3 dB at cutoff_hz, unit DC gain (one section)."""
    if not 0 < cutoff_hz < fs / 2:
        raise EstimatorError(f"accel_lp: cutoff_hz = {cutoff_hz} Hz must lie below the Nyquist "
                             f"frequency {fs / 2:g} Hz of the log; lower [accel_lp].cutoff_hz")
    if kind == "butter":
        b, a = signal.butter(order, cutoff_hz, btype="low", fs=fs)
    elif kind == "bessel":
        b, a = signal.bessel(order, cutoff_hz, btype="low", norm="mag", fs=fs)
    else:
        raise EstimatorError(f"accel_lp: unknown filter kind {kind!r}; use butter or bessel")
    return Path((Section(b / a[0], a / a[0], 1.0),))


def accel_inclination(f_xi, f_zeta) -> np.ndarray:
    """theta_a = atan2(f_xi, f_zeta) per sample and segment (rad), eq. (25)."""
    return theta_from_specific_force(np.asarray(f_xi, float), np.asarray(f_zeta, float))


def lowpass_inclination(f_xi, f_zeta, fs: float, cutoff_hz: float = 5.0, order: int = 2,
                        kind: str = "butter") -> np.ndarray:
    """theta_a of the low-passed specific force (filters along axis 0, steady-state start)."""
    lp = lowpass_path(fs, cutoff_hz, order, kind)
    return accel_inclination(lp.run(f_xi), lp.run(f_zeta))


def _result(name, log, boom, theta, info):
    x, y = rigid_body_tcp(theta, boom.segment_lengths, boom.base_height)
    return PipelineResult(name=name, t=log.t, y_tcp=y, x_tcp=x, theta=theta, info=info)


def _accel_piece(log, boom):
    return _result("accel", log, boom, accel_inclination(log.f_xi, log.f_zeta), {"parameters": {}})


def _accel_lp_piece(log, boom, p: AccelLpParams):
    theta = lowpass_inclination(log.f_xi, log.f_zeta, log.fs, p.cutoff_hz, p.order, p.kind)
    return _result("accel_lp", log, boom, theta, {"parameters": to_jsonable(p)})


def run_accel(log, boom, params=None) -> PipelineResult:
    """Pipeline ``accel``: eq. (25) per segment, then the rigid-body kinematics (22)."""
    boom.check_segments(log.n_segments, log.meta.source)
    return run_piecewise(log, _accel_piece, boom)


def run_accel_lp(log, boom, params=None) -> PipelineResult:
    """Pipeline ``accel_lp``: eq. (25) on low-passed accelerations, then kinematics (22)."""
    boom.check_segments(log.n_segments, log.meta.source)
    p = resolve("accel_lp", params)
    lowpass_path(log.fs, p.cutoff_hz, p.order, p.kind)  # fail early on bad parameters
    return run_piecewise(log, _accel_lp_piece, boom, p)
