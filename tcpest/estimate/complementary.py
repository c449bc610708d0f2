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

All filters are bilinear at the log rate. The batch pipelines start both paths from the
mirror image of the first 8 slowest time constants of the pair (:meth:`FilterPath.run`,
``start = "fit"`` or ``"robust"``, which differ in the observer stage only,
:mod:`tcpest.estimate.observer`): the filters then start as if the boom's past had mirrored
its first seconds, consistently for y_kin and a_y, instead of as if the first sample had been
held forever (which turns a first a_y away from its mean into metres of transient).
``start = "first"`` is the steady state of the first sample (the causal streaming estimator).
theta_T of eq. (32) is the inclination of the TCP accelerometer: the boom's kinematics model
applied to the observer's inclinations (:func:`tcpest.estimate.kinematics.tip_inclination`;
rigid: the last segment's estimate), or (``theta_source = "tcp_gyro"``) the observer of eq. (27)
run on the TCP IMU itself (needs ``tcp_omega``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tcpest.conventions import vertical_acceleration
from tcpest.errors import ConfigError, EstimatorError, UsageError
from tcpest.estimate.filters import FilterPath, Section, mirror_samples, mirrors, start_info
from tcpest.estimate.inclination import accel_inclination
from tcpest.estimate.kinematics import boom_shape, boom_tcp
from tcpest.estimate.observer import (GAIN_KEYS, OBSERVER, START_RULES, Gain, ObserverEstimator,
                                      observe_segments, observer_info, observer_params_of,
                                      observer_systems)
from tcpest.estimate.result import Pipeline, PipelineResult, run_piecewise, to_jsonable
from tcpest.tomlfile import setting


@dataclass(frozen=True)
class CfParams:
    """Complementary filter of eq. (30)-(33) (the paper's values)."""

    w_cf: float = setting(0.5, unit="rad/s", gt=0, tune=(0.01, 10.0))  # cut-off of G_CF (30)
    w_a: float = setting(0.2, unit="rad/s", gt=0, tune=(0.005, 5.0))  # G_HP,a (31), w_a < w_cf
    theta_source: str = setting("observer", kind=str, choices=("observer", "tcp_gyro"))  # eq. (32)
    k_theta: Gain | None = setting(None, shape="either", tune=(-0.5, -1e-4))  # None: [observer]
    k_b: Gain | None = setting(None, shape="either", unit="1/s", tune=(1e-7, 0.05))
    start: str = setting("fit", kind=str, choices=START_RULES)  # see START_RULES
    source: str | None = field(default=None, compare=False)

    def __post_init__(self):
        if not self.w_a < self.w_cf:
            where = f"{self.source}: " if self.source else ""
            raise ConfigError(f"{where}[cf] needs w_a < w_cf (eq. 31), got w_a = {self.w_a}, "
                              f"w_cf = {self.w_cf}")


@dataclass(frozen=True)
class Cf3Params:
    """Exactly complementary third-order filter (beyond the paper), see the module doc."""

    w: float = setting(0.2, unit="rad/s", gt=0, tune=(0.01, 5.0))  # triple pole of both paths
    theta_source: str = setting("observer", kind=str, choices=("observer", "tcp_gyro"))
    k_theta: Gain | None = setting(None, shape="either", tune=(-0.5, -1e-4))
    k_b: Gain | None = setting(None, shape="either", unit="1/s", tune=(1e-7, 0.05))
    start: str = setting("fit", kind=str, choices=START_RULES)  # see START_RULES
    source: str | None = field(default=None, compare=False)


def _check_corner(fs: float, table: str, key: str, w: float, default: float, source) -> None:
    """ConfigError unless 0 < w < pi fs (rad/s): a corner frequency at or above Nyquist."""
    where = f"{source}: " if source else f"{table}: "
    if not w > 0:
        raise ConfigError(f"{where}[{table}].{key} = {w:g} rad/s must be positive "
                          f"(default {default:g} rad/s)")
    nyq = np.pi * fs
    if w >= nyq:
        raise ConfigError(f"{where}[{table}].{key} = {w:g} rad/s is at or above the Nyquist "
                          f"frequency {nyq:.4g} rad/s (pi x {fs:g} Hz) of the log; lower "
                          f"[{table}].{key} (default {default:g} rad/s)")


def cf_filters(fs: float, w_cf: float = 0.5, w_a: float = 0.2, *,
               source: str | None = None) -> tuple[FilterPath, FilterPath]:
    """Bilinear filters of eq. (30)-(33) at fs Hz as (kinematic path, acceleration path).

    Kinematic: w_CF/(s + w_CF); acceleration: 1/(s + w_a) then 1/(s + w_CF) (first-order
    sections, DC gains 1/w_a and 1/w_CF). ConfigError (naming ``source``, the params file, if
    given) for a corner that is not positive or not below the Nyquist frequency pi fs rad/s.
    """
    _check_corner(fs, "cf", "w_cf", w_cf, 0.5, source)
    _check_corner(fs, "cf", "w_a", w_a, 0.2, source)
    kin = FilterPath((Section.bilinear([w_cf], [1.0, w_cf], fs),))
    acc = FilterPath((Section.bilinear([1.0], [1.0, w_a], fs),
                      Section.bilinear([1.0], [1.0, w_cf], fs)))
    return kin, acc


def cf3_filters(fs: float, w: float = 0.2, *,
                source: str | None = None) -> tuple[FilterPath, FilterPath]:
    """Bilinear filters of cf3 at fs Hz as (kinematic path, acceleration path).

    With HP = s/(s + w) and LP = 1/(s + w): kinematic = 1 - HP^3, acceleration = HP LP LP.
    Since the bilinear LP times the bilinear s is the bilinear HP, the two discrete paths are
    exactly complementary (kin + acc s_d^2 = 1 for the bilinear differentiator s_d).
    ConfigError as :func:`cf_filters`.
    """
    _check_corner(fs, "cf3", "w", w, 0.2, source)
    hp = Section.bilinear([1.0, 0.0], [1.0, w], fs)
    lp = Section.bilinear([1.0], [1.0, w], fs)
    return FilterPath((hp, hp, hp), complement=True), FilterPath((hp, lp, lp))


def start_time_constant(filters, fs: float) -> float:
    """Slowest time constant (s) of a (kinematic, acceleration) pair: sets the mirrored window."""
    return max(path.time_constant(fs) for path in filters)


def combine(y_kin, a_y, filters, fs: float, start: str = "fit") -> np.ndarray:
    """Y_hat = F_kin Y_kin + F_acc A_y at fs Hz.

    start "fit" or "robust": both paths start from the mirror image of the same first samples
    (8 of the pair's slowest time constant, :meth:`FilterPath.run`); "first": each in the
    steady state of its first sample.
    """
    kin, acc = filters
    y_kin, a_y = np.asarray(y_kin, float), np.asarray(a_y, float)
    m = 0
    if mirrors(start):
        m = mirror_samples(start_time_constant(filters, fs), fs, y_kin.shape[0])
    return kin.run(y_kin, m) + acc.run(a_y, m)


def complementary_filter(y_kin, a_y, fs: float, w_cf: float = 0.5, w_a: float = 0.2,
                         start: str = "fit"):
    """Complementary filter eq. (33): kinematic height y_kin (m), vertical acceleration a_y
    (m/s^2), sample rate fs (Hz); start as :func:`combine`."""
    return combine(y_kin, a_y, cf_filters(fs, w_cf, w_a), fs, start)


def complementary_filter3(y_kin, a_y, fs: float, w: float = 0.2, start: str = "fit"):
    """Exactly complementary third-order filter (cf3), inputs as :func:`complementary_filter`."""
    return combine(y_kin, a_y, cf3_filters(fs, w), fs, start)


def tcp_inclination(log, theta_tip, p, tcp_system) -> np.ndarray:
    """theta_T for eq. (32): ``theta_tip``, the TCP's inclination by the boom's kinematics model
    from the observer's inclinations, or (theta_source "tcp_gyro") the observer on the TCP IMU
    (``tcp_system``, the last segment's gains)."""
    if p.theta_source == "observer":
        return theta_tip
    if log.tcp_omega is None:
        raise _missing(f"{log.meta.source}: theta_source = \"tcp_gyro\" needs a TCP gyro "
                       "(column tcp_omega), which this log lacks; use theta_source = \"observer\"")
    theta_a = accel_inclination(log.tcp_f_xi, log.tcp_f_zeta)
    return tcp_system.run(theta_a, log.tcp_omega, *tcp_system.start(theta_a, log.tcp_omega,
                                                                     p.start))[0]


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


@dataclass(frozen=True)
class FusionInputs:
    """What cf and cf3 compute before the filters of eq. (33) on one gap-free piece: the
    observer's inclinations (27), the kinematic TCP (22) and eq. (32)'s theta_T and a_y. They
    do not depend on the filter corners (``tcpest tune`` computes them once per log)."""

    theta_hat: np.ndarray  # (n, N) rad
    x_kin: np.ndarray  # (n,) m
    y_kin: np.ndarray  # (n,) m
    theta_T: np.ndarray  # (n,) rad
    a_y: np.ndarray  # (n,) m/s^2


def fusion_inputs(log, boom, p, systems) -> FusionInputs:
    """:class:`FusionInputs` of one gap-free piece with the observer ``systems`` (one per
    segment) and the theta_source of ``p``."""
    theta_a = accel_inclination(log.f_xi, log.f_zeta)
    theta_hat, _ = observe_segments(theta_a, log.omega, systems, p.start)
    shape = boom_shape(theta_hat, boom)
    x_kin, y_kin = boom_tcp(theta_hat, boom, shape)
    theta_T = tcp_inclination(log, shape.tip_slope[:, -1], p, systems[-1])
    a_y = vertical_acceleration(log.tcp_f_xi, log.tcp_f_zeta, theta_T)
    return FusionInputs(theta_hat, x_kin, y_kin, theta_T, a_y)


def corner_filters(name: str, p, fs: float, source: str | None = None):
    """The (kinematic, acceleration) filters of pipeline ``name`` ("cf": eq. 30-33, "cf3") with
    the corners of ``p`` at fs Hz (ConfigError as :func:`cf_filters`)."""
    if name == "cf":
        return cf_filters(fs, p.w_cf, p.w_a, source=source)
    return cf3_filters(fs, p.w, source=source)


def _cf_piece(log, boom, name, p, obs, systems, filters):
    inp = fusion_inputs(log, boom, p, systems)
    y = combine(inp.y_kin, inp.a_y, filters, log.fs, p.start)
    info = {"parameters": to_jsonable(p), **observer_info(log.fs, obs, log.n_segments),
            "start": start_info(p.start, start_time_constant(filters, log.fs), systems)}
    return PipelineResult(name=name, t=log.t, y_tcp=y, x_tcp=inp.x_kin, theta=inp.theta_hat,
                          channels={"y_kin": inp.y_kin, "theta_T": inp.theta_T, "a_y": inp.a_y},
                          info=info)


def _setup(log, boom, name, p):
    """The checks of a cf/cf3 run and its observers: (observer params, one system per segment)."""
    boom.check_segments(log.n_segments, log.meta.source)
    _need_tcp(log, name)
    obs = observer_params_of(p)
    systems = observer_systems(log.fs, obs, log.n_segments, table=name,
                               source=getattr(p, "source", None))
    if p.theta_source == "tcp_gyro" and log.tcp_omega is None:
        tcp_inclination(log, None, p, None)  # raises the clear error
    return obs, systems


def _run(log, boom, name, p):
    obs, systems = _setup(log, boom, name, p)
    filters = corner_filters(name, p, log.fs, getattr(p, "source", None))
    return run_piecewise(log, _cf_piece, boom, name, p, obs, systems, filters)


def _declared(name: str) -> Pipeline:
    return CF if name == "cf" else CF3


def fusion_pieces(log, boom, name: str, params=None) -> list[FusionInputs]:
    """:class:`FusionInputs` of every gap-free piece of ``log`` for pipeline ``name`` (cf or
    cf3), with the checks of its run (TCP accelerometer present, observer gains stable)."""
    p = _declared(name).resolve(params)
    _, systems = _setup(log, boom, name, p)
    pieces = log.pieces()
    logs = [log] if len(pieces) == 1 else [log.slice(sl) for sl in pieces]
    return [fusion_inputs(piece, boom, p, systems) for piece in logs]


def fused_height(pieces: list[FusionInputs], name: str, params, fs: float) -> np.ndarray:
    """y_T of pipeline ``name`` over prepared pieces (:func:`fusion_pieces`) with the corners
    of ``params``: the same numbers as its run, the observer and eq. (32) not recomputed."""
    p = _declared(name).resolve(params)
    filters = corner_filters(name, p, fs, getattr(p, "source", None))
    return np.concatenate([combine(inp.y_kin, inp.a_y, filters, fs, p.start) for inp in pieces])


def corner_height(log, boom, name: str, base):
    """``height(params) -> y_T`` of cf or cf3 on ``log`` for candidates that differ from
    ``base`` in their corners only: :func:`fusion_pieces` once, then :func:`fused_height`."""
    pieces = fusion_pieces(log, boom, name, base)
    return lambda p: fused_height(pieces, name, p, log.fs)


def run_cf(log, boom, params=None) -> PipelineResult:
    """Pipeline ``cf``: observer (27) + kinematics (22) fused with the TCP accelerometer, eq. (33)."""
    return _run(log, boom, "cf", CF.resolve(params))


def run_cf3(log, boom, params=None) -> PipelineResult:
    """Pipeline ``cf3``: as ``cf`` with the exactly complementary third-order filter."""
    return _run(log, boom, "cf3", CF3.resolve(params))


class CfEstimator(ObserverEstimator):
    """Streaming ``cf`` / ``cf3``: observers, kinematics, eq. (32), the batch filters' Paths."""

    def __init__(self, boom, fs, params, name):
        super().__init__(boom, fs, params, name)
        self.filters = corner_filters(name, self.p, self.fs)

    def update(self, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> float:
        if tcp_f_xi is None or tcp_f_zeta is None:
            raise UsageError(f"height estimator {self.name} needs the TCP accelerometer "
                             "(tcp_f_xi, tcp_f_zeta)")
        first = not self._started
        theta_hat = self._observe(f_xi, f_zeta, omega)
        y_kin = self._tcp(theta_hat)
        if self.p.theta_source == "tcp_gyro":
            if tcp_omega is None:
                raise UsageError(f"height estimator {self.name} with theta_source = "
                                 "\"tcp_gyro\" needs tcp_omega")
            ta = float(accel_inclination(tcp_f_xi, tcp_f_zeta))
            if first:
                self._tcp_obs = self.systems[-1].stepper(ta)  # the last segment's gains, as batch
            theta_T = self._tcp_obs.step(ta, float(tcp_omega))[0]
        else:
            theta_T = self.tip_slope  # the TCP's inclination, as batch
        a_y = float(vertical_acceleration(tcp_f_xi, tcp_f_zeta, theta_T))
        if first:
            self._kin = self.filters[0].stepper(y_kin)
            self._acc = self.filters[1].stepper(a_y)
        return float(self._kin.step(y_kin) + self._acc.step(a_y))


CF = Pipeline("cf", run_cf, "complementary filter with the TCP accelerometer, eq. (30)-(33)",
              causal=True, default=True, tcp_accel=True, params=CfParams, inherits=OBSERVER,
              inherit_keys=GAIN_KEYS, tune=("w_cf", "w_a"), corners=("w_cf", "w_a"),
              corner_height=corner_height, stream=CfEstimator, color="#56B4E9",  # sky blue
              reference_rank=4)
CF3 = Pipeline("cf3", run_cf3, "exactly complementary 3rd-order filter, zero DC gain on "
               "acceleration", causal=True, default=True, tcp_accel=True, params=Cf3Params,
               inherits=OBSERVER, inherit_keys=GAIN_KEYS, tune=("w",), corners=("w",),
               corner_height=corner_height, stream=CfEstimator, color="#882255",  # wine
               reference_rank=3)
