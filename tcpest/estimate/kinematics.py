"""Boom kinematics: from the IMUs' inclinations to the TCP, eq. (22)-(24).

With the enclosed angles phi_bar_i = theta_i - theta_{i-1} (theta_0 = 0) the product of the
rotations (23) is a rotation by theta_i, so the chain (22)/(24) reduces to sums of L_i (cos, sin)
theta_i (:func:`tcpest.rigid_chain.rigid_body_tcp`, the one chain, shared with the simulator and
the sensor check).

:func:`boom_tcp` is the one entry point every estimator uses: it applies the boom's kinematics
model (``boom.kinematics``): "rigid" feeds the IMU inclinations to the chain, "elastic"
(:mod:`tcpest.estimate.elastic`) first turns them into the chord inclinations of the sagging
segments. :func:`boom_shape` gives the chords, tip deflections and tip slopes of either model.
:class:`StreamingEstimator` is the same one sample at a time, the base of every pipeline's
causal per-sample estimator (:mod:`tcpest.estimate.stream`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcpest.boom import KINEMATICS
from tcpest.errors import ConfigError, UsageError
from tcpest.estimate.elastic import ElasticStepper, elastic_shape
from tcpest.rigid_chain import rigid_body_joints, rigid_body_tcp  # noqa: F401  (also imported from here)


@dataclass
class BoomShape:
    """The boom for IMU inclinations theta (..., N) under its kinematics model (angles in rad)."""

    chord: np.ndarray  # (..., N) inclination of each segment's chord, joint to joint
    tip_deflection: np.ndarray  # (..., N) m, bending deflection of each tip (0 when rigid)
    tip_slope: np.ndarray  # (..., N) inclination of each segment at its tip (theta when rigid)


def kinematics_of(boom) -> str:
    """The boom's kinematics model, "rigid" or "elastic" (ConfigError for anything else)."""
    model = boom.kinematics
    if model not in KINEMATICS:
        raise ConfigError(f"{boom.source}: kinematics {model!r} is not one of "
                          f"{', '.join(KINEMATICS)}")
    return model


def boom_shape(theta, boom) -> BoomShape:
    """Chords, tip deflections and tip slopes of ``boom`` for IMU inclinations theta (..., N)."""
    theta = np.asarray(theta, dtype=float)
    if kinematics_of(boom) == "rigid":
        return BoomShape(theta, np.zeros_like(theta), theta)
    e = elastic_shape(theta, boom)
    return BoomShape(e.chord, e.tip_deflection, e.tip_slope)


def chord_inclinations(theta, boom) -> np.ndarray:
    """Chord inclinations (..., N) in rad from IMU inclinations theta under the boom's model."""
    return boom_shape(theta, boom).chord


def tip_deflections(theta, boom) -> np.ndarray:
    """Bending deflection (..., N) in m of each segment's tip, perpendicular to its root tangent
    (negative: sagging below it; 0 for the rigid model)."""
    return boom_shape(theta, boom).tip_deflection


def tip_inclination(theta, boom) -> np.ndarray:
    """Inclination (...) in rad of the boom at the TCP (the last segment's tip): theta_N when
    rigid, the bending line's slope at the tip when elastic (the TCP IMU's theta_T, eq. 32)."""
    return boom_shape(theta, boom).tip_slope[..., -1]


def boom_tcp(theta, boom, shape: BoomShape | None = None):
    """TCP position (x_T, y_T) in m of ``boom`` from its IMUs' inclinations theta (..., N) rad.

    The one entry point every pipeline uses to turn inclinations into the TCP: the chain of
    eq. (22) on the chord inclinations of the boom's kinematics model (rigid: theta itself).
    ``shape``: :func:`boom_shape` of theta, when the caller has it already.
    """
    shape = shape or boom_shape(theta, boom)
    return rigid_body_tcp(shape.chord, boom.segment_lengths, boom.base_height)


class StreamingEstimator:
    """Base of the causal per-sample estimators (the pipeline ``name`` with resolved ``params``):
    the boom's kinematics model one sample at a time. Subclasses define ``update(f_xi, f_zeta,
    omega, tcp_f_xi=None, tcp_f_zeta=None, tcp_omega=None) -> y_T``."""

    def __init__(self, boom, fs: float, params=None, name: str = ""):
        self.boom, self.fs, self.dt = boom, float(fs), 1.0 / float(fs)
        self.p, self.name = params, name
        self.n = boom.n_segments
        self.theta = None  # (N,) inclinations of the last update (rad)
        self.tip_slope = None  # the TCP's inclination under the boom's kinematics model
        self._elastic = ElasticStepper(boom) if kinematics_of(boom) == "elastic" else None
        self._L = np.asarray(boom.segment_lengths, float)
        self._started = False

    def _tcp(self, theta):
        """y_T of the boom's kinematics model (boom_tcp, one sample at a time)."""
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
