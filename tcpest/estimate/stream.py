"""Causal per-sample height estimators for closed-loop simulation (the simulator's controller).

``make_height_estimator(name, boom, fs)`` returns an object whose ``update(f_xi, f_zeta, omega,
tcp_f_xi, tcp_f_zeta)`` takes one sample of all IMUs and returns the estimated TCP height y_T
(m) at that sample. The first call initialises exactly like the batch pipeline on the first
sample, and every stage uses the batch pipeline's coefficients (ObserverSystem, Path), so
feeding a log sample by sample reproduces the batch output (to round-off).

``LoopEstimator(name, params)`` is the factory the simulator takes for the height measurement of
its PD loop (eq. 20-21): ``tcpest.sim.simulate.run_simulation(..., estimator=LoopEstimator("cf"))``
calls it with (boom, fs) once per run and feeds the returned callable one sample of the simulated
IMUs per control step; the simulator itself imports no estimator.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from tcpest.conventions import vertical_acceleration
from tcpest.errors import UsageError
from tcpest.estimate.complementary import cf3_filters, cf_filters
from tcpest.estimate.inclination import accel_inclination, lowpass_path
from tcpest.estimate.elastic import ElasticStepper
from tcpest.estimate.kinematics import kinematics_of, rigid_body_tcp
from tcpest.estimate.observer import ObserverSystem
from tcpest.estimate.params import observer_params_of, resolve

STREAM_PIPELINES = ("accel", "accel_lp", "observer", "cf", "cf3")


class _Base:
    """Common part: boom geometry and the per-sample kinematics (the boom's model, as batch)."""

    def __init__(self, boom, fs: float):
        self.boom, self.fs, self.dt = boom, float(fs), 1.0 / float(fs)
        self.n = boom.n_segments
        self.theta = None  # (N,) inclinations of the last update (rad)
        self.tip_slope = None  # the TCP's inclination under the boom's kinematics model
        self._elastic = ElasticStepper(boom) if kinematics_of(boom) == "elastic" else None
        self._L = np.asarray(boom.segment_lengths, float)
        self._started = False

    def _tcp(self, theta):
        """y_T of the boom's kinematics model (kinematics.boom_tcp, one sample at a time)."""
        self.theta = theta
        chord = theta
        self.tip_slope = float(theta[-1])
        if self._elastic is not None:
            chord, tip = self._elastic.step(theta)
            chord, self.tip_slope = np.asarray(chord), tip[-1]
        return float(rigid_body_tcp(chord[None, :], self._L, self.boom.base_height)[1][0])

    def _check(self, f_xi):
        if np.shape(f_xi) != (self.n,):
            raise UsageError(f"height estimator: expected {self.n} segment IMUs, got shape "
                             f"{np.shape(f_xi)}")


class AccelEstimator(_Base):
    """Streaming ``accel``: eq. (25) then kinematics."""

    def update(self, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> float:
        self._check(f_xi)
        return self._tcp(accel_inclination(f_xi, f_zeta))


class AccelLpEstimator(_Base):
    """Streaming ``accel_lp``: low-pass on f_xi, f_zeta (same Path as the batch), eq. (25)."""

    def __init__(self, boom, fs, params=None):
        super().__init__(boom, fs)
        self.p = resolve("accel_lp", params)
        self.path = lowpass_path(self.fs, self.p.cutoff_hz, self.p.order, self.p.kind)

    def update(self, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> float:
        self._check(f_xi)
        f_xi, f_zeta = np.asarray(f_xi, float), np.asarray(f_zeta, float)
        if not self._started:
            self._sx, self._sz = self.path.stepper(f_xi), self.path.stepper(f_zeta)
            self._started = True
        return self._tcp(accel_inclination(self._sx.step(f_xi), self._sz.step(f_zeta)))


class ObserverEstimator(_Base):
    """Streaming ``observer``: eq. (27) per segment (ObserverSystem steppers), then kinematics."""

    def __init__(self, boom, fs, params=None, name="observer"):
        super().__init__(boom, fs)
        self.obs = observer_params_of(resolve(name, params))
        self.systems = [ObserverSystem.build(self.fs, kt, kb, table=name, segment=i + 1)
                        for i, (kt, kb) in enumerate(self.obs.gains(self.n))]
        self.bias = None

    def _observe(self, f_xi, f_zeta, omega):
        self._check(f_xi)
        theta_a = accel_inclination(f_xi, f_zeta)
        if not self._started:
            self._steppers = [s.stepper(theta_a[i]) for i, s in enumerate(self.systems)]
            self._started = True
        out = [st.step(theta_a[i], float(omega[i])) for i, st in enumerate(self._steppers)]
        self.bias = np.array([o[1] for o in out])
        return np.array([o[0] for o in out])

    def update(self, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> float:
        return self._tcp(self._observe(f_xi, f_zeta, omega))


class CfEstimator(ObserverEstimator):
    """Streaming ``cf`` / ``cf3``: observers, kinematics, eq. (32), the batch filters' Paths."""

    def __init__(self, boom, fs, params=None, name="cf"):
        super().__init__(boom, fs, params, name)
        self.p = resolve(name, params)
        self.filters = (cf_filters(self.fs, self.p.w_cf, self.p.w_a) if name == "cf"
                        else cf3_filters(self.fs, self.p.w))
        if self.p.theta_source == "tcp_gyro":
            kt, kb = self.obs.gains(self.n)[-1]
            self._tcp_sys = ObserverSystem.build(self.fs, kt, kb, table=name, segment=self.n)

    def update(self, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> float:
        if tcp_f_xi is None or tcp_f_zeta is None:
            raise UsageError("height estimator cf needs the TCP accelerometer (tcp_f_xi, tcp_f_zeta)")
        first = not self._started
        theta_hat = self._observe(f_xi, f_zeta, omega)
        y_kin = self._tcp(theta_hat)
        if self.p.theta_source == "tcp_gyro":
            if tcp_omega is None:
                raise UsageError("height estimator cf with theta_source = \"tcp_gyro\" needs tcp_omega")
            ta = float(accel_inclination(tcp_f_xi, tcp_f_zeta))
            if first:
                self._tcp_obs = self._tcp_sys.stepper(ta)
            theta_T = self._tcp_obs.step(ta, float(tcp_omega))[0]
        else:
            theta_T = self.tip_slope  # the TCP's inclination, as batch
        a_y = float(vertical_acceleration(tcp_f_xi, tcp_f_zeta, theta_T))
        if first:
            self._kin = self.filters[0].stepper(y_kin)
            self._acc = self.filters[1].stepper(a_y)
        return float(self._kin.step(y_kin) + self._acc.step(a_y))


def make_height_estimator(name: str, boom, fs: float, params=None):
    """Causal per-sample estimator ``name`` in {accel, accel_lp, observer, cf, cf3} at fs Hz.

    ``params``: that pipeline's table (dict) or parameter dataclass, None for the defaults.
    """
    if name == "accel":
        return AccelEstimator(boom, fs)
    if name == "accel_lp":
        return AccelLpEstimator(boom, fs, params)
    if name == "observer":
        return ObserverEstimator(boom, fs, params)
    if name in ("cf", "cf3"):
        return CfEstimator(boom, fs, params, name)
    raise UsageError(f"no streaming height estimator {name!r}; choose from "
                     f"{', '.join(STREAM_PIPELINES)}")


@dataclass(frozen=True)
class LoopEstimator:
    """Factory of the causal height estimator ``name`` for a closed-loop simulation.

    ``LoopEstimator("cf")(boom, fs)`` returns a fresh estimator's ``update``: y_T (m) from one
    sample ``(f_xi, f_zeta, omega, tcp_f_xi, tcp_f_zeta, tcp_omega)`` of all IMUs at fs Hz.
    ``params``: that pipeline's table (dict) or parameter dataclass, None for the defaults. An
    unknown ``name`` is a UsageError at construction, before any simulation.
    """

    name: str
    params: Any = None

    def __post_init__(self):
        if self.name not in STREAM_PIPELINES:
            raise UsageError(f"no streaming height estimator {self.name!r}; choose from "
                             f"{', '.join(STREAM_PIPELINES)}")

    def __call__(self, boom, fs: float) -> Callable[..., float]:
        return make_height_estimator(self.name, boom, fs, self.params).update
