"""Complementary filters fusing the kinematic height with the TCP accelerometer, eq. (30)-(33).

``cf`` is eq. (33) as printed:

    Y_hat = w_CF/(s + w_CF) Y_kin + s/(s + w_a) s/(s + w_CF) / s^2 A_y
          = w_CF/(s + w_CF) Y_kin + 1/((s + w_a)(s + w_CF)) A_y

The acceleration path G_HP,a G_CF,a / s^2 = 1/((s + w_a)(s + w_CF)) is proper: the double
integrator cancels against the two high-pass zeros, so it is one stable 2nd-order low-pass with
no pure integration and no drift on a static log. Two caveats the paper does not state: with
perfect signals (A_y = s^2 Y) the combination is Y_hat/Y = 1 - w_a s/((s + w_a)(s + w_CF)),
not 1 (a 28.6 % dip near 0.05 Hz, |H| = 0.968 and +5.6 deg at 0.3 Hz with the defaults), and
the acceleration path has DC gain 1/(w_a w_CF) = 10 s^2: a TCP accelerometer bias of
0.01 m/s^2 becomes a constant 10 cm height offset.

``cf3`` (beyond the paper) is exactly complementary with zero DC gain on the acceleration:

    Y_hat = (3 w s^2 + 3 w^2 s + w^3)/(s + w)^3 Y_kin + s/(s + w)^3 A_y,

whose two paths sum to 1 for A_y = s^2 Y; a constant accelerometer bias gives no offset. The
price: its kinematic low-pass falls off only as 3w/s (vs w_CF/s), so more of the observer's
dynamic error passes, and low-frequency accelerometer errors (e.g. gravity leaking through an
error of theta_T) are amplified by up to ~1/(2.6 w^2) around w/sqrt(2).

All filters are bilinear at the log rate and start in the steady state of the first sample.
theta_T of eq. (32) is the observer's inclination of the last segment, or (``theta_source =
"tcp_gyro"``) the observer of eq. (27) run on the TCP IMU itself (needs ``tcp_omega``).
"""
from __future__ import annotations

import numpy as np

from tcpest.conventions import vertical_acceleration
from tcpest.errors import EstimatorError
from tcpest.estimate.filters import Path, Section, step_peak, warn_start_transient
from tcpest.estimate.inclination import accel_inclination
from tcpest.estimate.kinematics import rigid_body_tcp
from tcpest.estimate.observer import (check_stable, luenberger_observer, observe_segments,
                                      observer_info)
from tcpest.estimate.params import check_below_nyquist, observer_params_of, resolve, to_jsonable
from tcpest.estimate.result import PipelineResult, run_piecewise


def cf_continuous(w_cf: float = 0.5, w_a: float = 0.2):
    """Continuous paths of eq. (33): ((num, den) on y_kin, (num, den) on a_y), s-polynomials."""
    return ([w_cf], [1.0, w_cf]), ([1.0], [1.0, w_a + w_cf, w_a * w_cf])


def cf3_continuous(w: float = 0.2):
    """Continuous paths of cf3: ((3w s^2 + 3w^2 s + w^3)/(s+w)^3, s/(s+w)^3)."""
    den = [1.0, 3 * w, 3 * w ** 2, w ** 3]
    return ([3 * w, 3 * w ** 2, w ** 3], den), ([1.0, 0.0], den)


def cf_filters(fs: float, w_cf: float = 0.5, w_a: float = 0.2) -> tuple[Path, Path]:
    """Bilinear filters of eq. (30)-(33) at fs Hz as (kinematic path, acceleration path).

    Kinematic: w_CF/(s + w_CF); acceleration: 1/(s + w_a) then 1/(s + w_CF) (first-order
    sections, DC gains 1/w_a and 1/w_CF).
    """
    if not (w_cf > 0 and w_a > 0):
        raise EstimatorError(f"cf: w_cf = {w_cf} and w_a = {w_a} rad/s must be positive")
    kin = Path((Section.bilinear([w_cf], [1.0, w_cf], fs),))
    acc = Path((Section.bilinear([1.0], [1.0, w_a], fs), Section.bilinear([1.0], [1.0, w_cf], fs)))
    return kin, acc


def cf3_filters(fs: float, w: float = 0.2) -> tuple[Path, Path]:
    """Bilinear filters of cf3 at fs Hz as (kinematic path, acceleration path).

    With HP = s/(s + w) and LP = 1/(s + w): kinematic = 1 - HP^3, acceleration = HP LP LP.
    Since the bilinear LP times the bilinear s is the bilinear HP, the two discrete paths are
    exactly complementary (kin + acc s_d^2 = 1 for the bilinear differentiator s_d).
    """
    if not w > 0:
        raise EstimatorError(f"cf3: w = {w} rad/s must be positive")
    hp = Section.bilinear([1.0, 0.0], [1.0, w], fs)
    lp = Section.bilinear([1.0], [1.0, w], fs)
    return Path((hp, hp, hp), complement=True), Path((hp, lp, lp))


def combine(y_kin, a_y, filters) -> np.ndarray:
    """Y_hat = F_kin Y_kin + F_acc A_y, both started in the steady state of their first sample."""
    kin, acc = filters
    return kin.run(y_kin) + acc.run(a_y)


def complementary_filter(y_kin, a_y, fs: float, w_cf: float = 0.5, w_a: float = 0.2):
    """Complementary filter eq. (33): kinematic height y_kin (m), vertical acceleration a_y (m/s^2)."""
    return combine(y_kin, a_y, cf_filters(fs, w_cf, w_a))


def complementary_filter3(y_kin, a_y, fs: float, w: float = 0.2):
    """Exactly complementary third-order filter (cf3), inputs as :func:`complementary_filter`."""
    return combine(y_kin, a_y, cf3_filters(fs, w))


def tcp_inclination(log, theta_hat, p, obs) -> np.ndarray:
    """theta_T for eq. (32): last segment's observer estimate or the observer on the TCP gyro."""
    if p.theta_source == "observer":
        return theta_hat[:, -1]
    if log.tcp_omega is None:
        raise _missing(f"{log.meta.source}: theta_source = \"tcp_gyro\" needs a TCP gyro "
                       "(column tcp_omega), which this log lacks; use theta_source = \"observer\"")
    kt, kb = obs.gains(log.n_segments)[-1]
    return luenberger_observer(accel_inclination(log.tcp_f_xi, log.tcp_f_zeta), log.tcp_omega,
                               log.dt, kt, kb)[0]


def _missing(msg) -> EstimatorError:
    """EstimatorError for a channel the log lacks (the runner may skip the pipeline)."""
    exc = EstimatorError(msg)
    exc.missing_input = True
    return exc


def _need_tcp(log, name):
    if not log.has_tcp:
        raise _missing(f"{log.meta.source}: pipeline {name} needs the TCP accelerometer "
                       "(columns tcp_f_xi, tcp_f_zeta), which this log lacks; choose "
                       "pipelines without cf/cf3")


def _cf_piece(log, boom, name, p, obs, filters_of):
    theta_a = accel_inclination(log.f_xi, log.f_zeta)
    theta_hat, _ = observe_segments(theta_a, log.omega, log.dt, obs)
    x_kin, y_kin = rigid_body_tcp(theta_hat, boom.segment_lengths, boom.base_height)
    theta_T = tcp_inclination(log, theta_hat, p, obs)
    a_y = vertical_acceleration(log.tcp_f_xi, log.tcp_f_zeta, theta_T)
    filters = filters_of(log.fs)
    warn_start_transient(a_y, log.fs, step_peak(filters[1], log.fs, 120.0),
                         f"a_y (eq. 32, TCP accelerometer) in {name}", log.meta.source)
    y = combine(y_kin, a_y, filters)
    info = {"parameters": to_jsonable(p), **observer_info(log.dt, obs, log.n_segments)}
    return PipelineResult(name=name, t=log.t, y_tcp=y, x_tcp=x_kin, theta=theta_hat,
                          channels={"y_kin": y_kin, "theta_T": theta_T, "a_y": a_y}, info=info)


def _run(log, boom, name, p, filters_of):
    boom.check_segments(log.n_segments, log.meta.source)
    _need_tcp(log, name)
    obs = observer_params_of(p)
    for i, (kt, kb) in enumerate(obs.gains(log.n_segments)):
        check_stable(log.dt, kt, kb, f"{name} observer segment {i + 1}")
    if p.theta_source == "tcp_gyro" and log.tcp_omega is None:
        tcp_inclination(log, None, p, obs)  # raises the clear error
    check_below_nyquist(name, p, log.fs)
    filters_of(log.fs)  # fail early on bad parameters
    return run_piecewise(log, _cf_piece, boom, name, p, obs, filters_of)


def run_cf(log, boom, params=None) -> PipelineResult:
    """Pipeline ``cf``: observer (27) + kinematics (22) fused with the TCP accelerometer, eq. (33)."""
    p = resolve("cf", params)
    return _run(log, boom, "cf", p, lambda fs: cf_filters(fs, p.w_cf, p.w_a))


def run_cf3(log, boom, params=None) -> PipelineResult:
    """Pipeline ``cf3``: as ``cf`` with the exactly complementary third-order filter."""
    p = resolve("cf3", params)
    return _run(log, boom, "cf3", p, lambda fs: cf3_filters(fs, p.w))
