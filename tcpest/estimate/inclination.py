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

from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from tcpest.conventions import theta_from_specific_force
from tcpest.errors import ConfigError
from tcpest.estimate.filters import FilterPath, Section, mirror_samples, start_info
from tcpest.estimate.kinematics import StreamingEstimator, boom_tcp
from tcpest.estimate.result import Pipeline, PipelineResult, run_piecewise, to_jsonable
from tcpest.tomlfile import setting

#: the start rules of accel_lp, which has no gyro to fit a bias to (the observers' rules:
#: :data:`tcpest.estimate.observer.START_RULES`)
FILTER_START_RULES = ("robust", "first")


@dataclass(frozen=True)
class AccelLpParams:
    """Low-pass of the paper's "realistic inclination sensor" (section 4.1), on f_xi and f_zeta."""

    cutoff_hz: float = setting(5.0, unit="Hz", gt=0, tune=(0.2, 40.0))  # -3 dB, below fs/2
    order: int = setting(2, kind=int, ge=1, le=8)  # filter order
    kind: str = setting("butter", kind=str, choices=("butter", "bessel"))  # Butterworth / Bessel
    start: str = setting("robust", kind=str, choices=FILTER_START_RULES)  # see FILTER_START_RULES
    source: str | None = field(default=None, compare=False)  # params file it came from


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
    p = ACCEL_LP.resolve(params)
    lowpass_path(log.fs, p.cutoff_hz, p.order, p.kind, source=getattr(p, "source", None))
    return run_piecewise(log, _accel_lp_piece, boom, p)


class AccelEstimator(StreamingEstimator):
    """Streaming ``accel``: eq. (25) then kinematics."""

    def update(self, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> float:
        self._check(f_xi)
        return self._tcp(accel_inclination(f_xi, f_zeta))


class AccelLpEstimator(StreamingEstimator):
    """Streaming ``accel_lp``: low-pass on f_xi, f_zeta (same Path as the batch), eq. (25)."""

    def __init__(self, boom, fs, params, name):
        super().__init__(boom, fs, params, name)
        self.path = lowpass_path(self.fs, self.p.cutoff_hz, self.p.order, self.p.kind)

    def update(self, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> float:
        self._check(f_xi)
        f_xi, f_zeta = np.asarray(f_xi, float), np.asarray(f_zeta, float)
        if not self._started:
            self._sx, self._sz = self.path.stepper(f_xi), self.path.stepper(f_zeta)
            self._started = True
        return self._tcp(accel_inclination(self._sx.step(f_xi), self._sz.step(f_zeta)))


ACCEL = Pipeline("accel", run_accel, "accelerometer inclination atan2(f_xi, f_zeta), eq. (25), "
                 "unfiltered", causal=True, default=True, stream=AccelEstimator,
                 color="#009E73", reference_rank=7)  # bluish green
ACCEL_LP = Pipeline("accel_lp", run_accel_lp, "accelerometer inclination after a low-pass "
                    "(paper's realistic sensor)", causal=True, default=True,
                    params=AccelLpParams, tune=("cutoff_hz",), stream=AccelLpEstimator,
                    color="#332288", reference_rank=6)  # indigo
