"""Accelerometer-only inclination, eq. (25), unfiltered (``accel``) and low-passed (``accel_lp``).

``accel_lp`` is the paper's "realistic inclination sensor" of section 4.1: a 2-axis
accelerometer whose signals pass a low-pass (default 2nd-order Butterworth, 5 Hz, causal)
before theta_a = atan2(f_xi, f_zeta). Filtering the two force components rather than the angle
is what such a sensor does and is free of angle wrap-around; for slow motion both give the same
result. The batch pipeline starts the low-pass from the mirrored first samples
(:meth:`FilterPath.run`, ``start = "robust"``) or in the steady state of the first sample
(``start = "first"``, as the causal streaming estimator).
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from tcpest.conventions import theta_from_specific_force
from tcpest.errors import ConfigError
from tcpest.estimate.filters import FilterPath, Section, mirror_samples, start_info
from tcpest.estimate.kinematics import boom_tcp
from tcpest.estimate.params import AccelLpParams, resolve, to_jsonable
from tcpest.estimate.result import PipelineResult, run_piecewise


def lowpass_path(fs: float, cutoff_hz: float = 5.0, order: int = 2, kind: str = "butter", *,
                 source: str | None = None) -> FilterPath:
    """Digital low-pass at sample rate fs (Hz), -3 dB at cutoff_hz, unit DC gain (one section).

    ConfigError naming ``source`` (the params file, if known) and [accel_lp] for a cut-off at
    or above the Nyquist frequency fs/2 or an unknown kind.
    """
    where = f"{source}: " if source else "accel_lp: "
    if not 0 < cutoff_hz < fs / 2:
        raise ConfigError(f"{where}[accel_lp].cutoff_hz = {cutoff_hz:g} Hz must lie between 0 and "
                          f"the Nyquist frequency {fs / 2:g} Hz of the log; lower "
                          "[accel_lp].cutoff_hz (default 5 Hz)")
    if kind == "butter":
        b, a = signal.butter(order, cutoff_hz, btype="low", fs=fs)
    elif kind == "bessel":
        b, a = signal.bessel(order, cutoff_hz, btype="low", norm="mag", fs=fs)
    else:
        raise ConfigError(f"{where}[accel_lp].kind = {kind!r}; use \"butter\" or \"bessel\"")
    return FilterPath((Section(b / a[0], a / a[0], 1.0),))


def accel_inclination(f_xi, f_zeta) -> np.ndarray:
    """theta_a = atan2(f_xi, f_zeta) per sample and segment (rad), eq. (25)."""
    return theta_from_specific_force(np.asarray(f_xi, float), np.asarray(f_zeta, float))


def lowpass_inclination(f_xi, f_zeta, fs: float, cutoff_hz: float = 5.0, order: int = 2,
                        kind: str = "butter", start: str = "robust") -> np.ndarray:
    """theta_a of the low-passed specific force (filters along axis 0).

    start "robust": the low-pass starts from the mirrored first 8 time constants of the
    filter (:meth:`FilterPath.run`); "first": in the steady state of the first sample.
    """
    lp = lowpass_path(fs, cutoff_hz, order, kind)
    f_xi, f_zeta = np.asarray(f_xi, float), np.asarray(f_zeta, float)
    m = mirror_samples(lp.time_constant(fs), fs, f_xi.shape[0]) if start == "robust" else 0
    return accel_inclination(lp.run(f_xi, m), lp.run(f_zeta, m))


def _result(name, log, boom, theta, info):
    x, y = boom_tcp(theta, boom)
    return PipelineResult(name=name, t=log.t, y_tcp=y, x_tcp=x, theta=theta, info=info)


def _accel_piece(log, boom):
    return _result("accel", log, boom, accel_inclination(log.f_xi, log.f_zeta), {"parameters": {}})


def _accel_lp_piece(log, boom, p: AccelLpParams):
    theta = lowpass_inclination(log.f_xi, log.f_zeta, log.fs, p.cutoff_hz, p.order, p.kind,
                                p.start)
    tau = lowpass_path(log.fs, p.cutoff_hz, p.order, p.kind).time_constant(log.fs)
    return _result("accel_lp", log, boom, theta, {"parameters": to_jsonable(p),
                                                  "start": start_info(p.start, tau)})


def run_accel(log, boom, params=None) -> PipelineResult:
    """Pipeline ``accel``: eq. (25) per segment, then the boom's kinematics (eq. 22)."""
    boom.check_segments(log.n_segments, log.meta.source)
    return run_piecewise(log, _accel_piece, boom)


def run_accel_lp(log, boom, params=None) -> PipelineResult:
    """Pipeline ``accel_lp``: eq. (25) on low-passed accelerations, then the kinematics (22)."""
    boom.check_segments(log.n_segments, log.meta.source)
    p = resolve("accel_lp", params)
    lowpass_path(log.fs, p.cutoff_hz, p.order, p.kind, source=getattr(p, "source", None))
    return run_piecewise(log, _accel_lp_piece, boom, p)
