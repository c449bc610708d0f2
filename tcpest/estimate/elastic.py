"""Elastic boom kinematics: static Euler-Bernoulli cantilevers under the boom's own weight.

An IMU measures the local slope of its segment where it sits, not the segment's chord (the line
from joint to joint), and a boom sags under its own weight: the rigid-body chain of eq. (22) fed
with the IMU slopes has a pose-dependent bias. The model here (see docs/kinematics.md):

* segment i is a linear Euler-Bernoulli beam of length L_i, bending stiffness EI_i and mass per
  length mu_i, clamped at its joint i in the direction of its root tangent beta_i;
* loads perpendicular to the root tangent: its own weight q_i = -g mu_i cos(beta_i) (N/m),
  the weight of everything outboard (later segments and ``tip_mass``) as the tip force
  F_i = -W_i cos(beta_i) (N), and the moment of those weights about its tip, M_i (N m,
  counter-clockwise), from the current pose (joints on the chords, each outboard segment's
  weight at its deflected centroid, the tip mass at the TCP);
* the closed-form cantilever deflection w_i(x) (:func:`cantilever`) gives the IMU slope
  theta_i = beta_i + w_i'(x_imu), the chord angle gamma_i = beta_i + w_i(L_i)/L_i and the tip
  slope beta_i + w_i'(L_i).

The loads depend on the angles, so beta and M are found by a fixed-point iteration, vectorised
over samples (the correction is about 1e-2 rad and the loads change with it at the 1e-2
relative level, so every iteration gains about two digits; it stops at 1e-10 rad, after 4 to
6 iterations on the default boom). The chord angles fed to the rigid chain of eq. (22) with the
segment lengths then give the TCP; what that neglects is the axial shortening of a bent
segment's chord (about 0.1 w_i(L)^2 / L_i, below a millimetre on the default boom) and every
other axial effect (axial strain, axial force times deflection).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tcpest.conventions import G
from tcpest.errors import ConfigError
from tcpest.trig import sin_cos

#: Iteration stops when no root angle changes by more than this (rad; 3 nm at 30 m).
TOLERANCE = 1e-10
#: More iterations than this mean the linear beam model does not apply (a refused boom).
MAX_ITERATIONS = 50


def cantilever(x, L: float, EI: float, q: float = 0.0, F: float = 0.0, M: float = 0.0):
    """Deflection w(x) (m) and slope w'(x) of a cantilever clamped at x = 0 (Euler-Bernoulli).

    Loads perpendicular to the beam: uniform q (N/m), tip force F (N) and tip moment M (N m,
    counter-clockwise), all positive towards +w; EI w'' = q (L-x)^2/2 + F (L-x) + M.
    Textbook forms: uniform load w = q x^2 (x^2 - 4Lx + 6L^2)/(24 EI), tip force
    w = F x^2 (3L - x)/(6 EI), tip moment w = M x^2/(2 EI) (superposed).
    """
    x = np.asarray(x, float)
    w = (q * x ** 2 * (x ** 2 - 4 * L * x + 6 * L ** 2) / 24 + F * x ** 2 * (3 * L - x) / 6
         + M * x ** 2 / 2) / EI
    slope = (q * x * (x ** 2 - 3 * L * x + 3 * L ** 2) / 6 + F * x * (2 * L - x) / 2 + M * x) / EI
    return w, slope


def cantilever_mean_deflection(L: float, EI: float, q: float = 0.0, F: float = 0.0,
                               M: float = 0.0) -> float:
    """(1/L) int_0^L w dx of :func:`cantilever` (m): q L^4/20 + F L^3/8 + M L^2/6, over EI."""
    return (q * L ** 4 / 20 + F * L ** 3 / 8 + M * L ** 2 / 6) / EI


_RESPONSES = ("chord", "imu", "mean", "tip")


def _responses(L: float, EI: float, x_imu: float, **load) -> dict:
    """The responses of one cantilever the model uses: chord slope w(L)/L, IMU slope
    w'(x_imu), mean deflection and tip slope w'(L), for the loads ``load`` (q, F, M)."""
    return {"chord": cantilever(L, L, EI, **load)[0] / L,
            "imu": cantilever(x_imu, L, EI, **load)[1],
            "mean": cantilever_mean_deflection(L, EI, **load),
            "tip": cantilever(L, L, EI, **load)[1]}


@dataclass(frozen=True)
class ElasticBeams:
    """Constant coefficients of a boom's cantilever model (all arrays (N,)).

    Each linear response r of segment i is r = c_r cos(beta_i) + d_r M_i, because q_i and F_i
    are both proportional to cos(beta_i): c from the weights, d per unit tip moment.
    """

    L: np.ndarray  # m
    weight: np.ndarray  # N, g mu_i L_i of each segment
    outboard: np.ndarray  # N, W_i: weight of everything beyond the tip of segment i
    tip_weight: float  # N, g tip_mass
    c: dict  # name -> (N,) response per cos(beta) ("chord", "imu", "mean", "tip")
    d: dict  # name -> (N,) response per unit tip moment

    @classmethod
    def from_boom(cls, boom) -> ElasticBeams:
        """Coefficients of ``boom``; ConfigError without [boom].EI and mass_per_length."""
        if boom.EI is None or boom.mass_per_length is None:
            raise ConfigError(f"{boom.source}: elastic kinematics need [boom].EI and "
                              "[boom].mass_per_length; add them to the boom file or use the "
                              "rigid kinematics")
        L = np.asarray(boom.segment_lengths, float)
        EI = np.asarray(boom.EI, float)
        mu = np.asarray(boom.mass_per_length, float)
        N = L.size
        weight = G * mu * L
        tip_weight = G * float(boom.tip_mass)
        outboard = np.array([weight[i + 1:].sum() for i in range(N)]) + tip_weight
        x_imu = np.array([boom.imu_fraction(i + 1) for i in range(N)]) * L
        unit = [[_responses(L[i], EI[i], x_imu[i], **{k: 1.0}) for i in range(N)]
                for k in ("q", "F", "M")]
        c = {r: -(G * mu * np.array([u[r] for u in unit[0]])  # q = -g mu cos(beta)
                  + outboard * np.array([u[r] for u in unit[1]]))  # F = -W cos(beta)
             for r in _RESPONSES}
        d = {r: np.array([u[r] for u in unit[2]]) for r in _RESPONSES}
        return cls(L, weight, outboard, tip_weight, c, d)


@dataclass
class ElasticShape:
    """Static shape of the boom for IMU inclinations theta (..., N); angles absolute, rad."""

    chord: np.ndarray  # (..., N) chord inclinations (joint to joint)
    root: np.ndarray  # (..., N) root tangents beta_i
    tip_deflection: np.ndarray  # (..., N) m, w_i(L_i), perpendicular to the root tangent
    tip_slope: np.ndarray  # (..., N) inclination of the bending line at each segment's tip
    moment: np.ndarray  # (..., N) N m, outboard moment about each segment's tip
    iterations: int


def _outboard_moment(beams: ElasticBeams, chord, cb, sb, M):
    """M_i = W_i X_{i+1} - sum over j > i of (weight_j x horizontal position of its centroid),
    minus the tip weight times X_TCP, for (N, m) arrays (segments first): ``chord`` the chord
    inclinations, cb/sb cos/sin of the root tangents, M the moments of the last iteration."""
    L, c, d = beams.L[:, None], beams.c["mean"][:, None], beams.d["mean"][:, None]
    cg = np.cos(chord)
    cg *= L  # horizontal extent of each chord
    X = cg.copy()  # X_{i+1}, joint 1 at x = 0
    for i in range(1, X.shape[0]):
        X[i] += X[i - 1]
    # weight x centroid: X_i + L/2 cos(beta) - mean deflection x sin(beta) (root frame)
    wx = X - cg
    wx += 0.5 * L * cb
    wx -= (c * cb + d * M) * sb
    wx *= beams.weight[:, None]
    out = beams.outboard[:, None] * X
    out -= beams.tip_weight * X[-1]
    beyond = np.zeros(X.shape[1])
    for i in range(X.shape[0] - 1, -1, -1):
        out[i] -= beyond
        beyond += wx[i]
    return out


def _solve(beams: ElasticBeams, th, source: str):
    """Root tangents beta and moments M (N, m) for the IMU inclinations th (N, m), and the
    number of iterations; the last iterate's cos/sin of beta (see :func:`elastic_shape`)."""
    col = {k: v[:, None] for k, v in beams.c.items()}
    dm = {k: v[:, None] for k, v in beams.d.items()}
    beta = th.copy()
    M = np.zeros_like(th)
    for it in range(1, MAX_ITERATIONS + 1):
        sb, cb = sin_cos(beta)
        M = _outboard_moment(beams, beta + col["chord"] * cb + dm["chord"] * M, cb, sb, M)
        new = th - col["imu"] * cb
        new -= dm["imu"] * M
        change = float(np.max(np.abs(new - beta), initial=0.0))
        beta = new
        if change <= TOLERANCE:
            return beta, M, cb, it
    raise ConfigError(f"{source}: the elastic kinematics did not converge in {MAX_ITERATIONS} "
                      f"iterations (last change {change:.2g} rad): the boom is too flexible for "
                      "a linear beam model; check [boom].EI and mass_per_length, or use the "
                      "rigid kinematics")


#: samples solved together (keeps the iteration's arrays in the CPU cache: 30 % faster)
CHUNK = 16384


def elastic_shape(theta, boom, beams: ElasticBeams | None = None) -> ElasticShape:
    """Solve the cantilever model for IMU inclinations theta (..., N) in rad (vectorised).

    Fixed-point iteration on the root tangents beta and the outboard moments M, started from
    the rigid pose (beta = theta), in blocks of CHUNK samples; ConfigError if it does not
    converge (a boom far too flexible for a linear beam model). Samples with a non-finite
    inclination come out NaN. The outputs use the cos of the last iterate, which differs from
    the returned root angles by at most TOLERANCE (outputs exact to about 1e-12 rad).
    """
    beams = beams or ElasticBeams.from_boom(boom)
    theta = np.asarray(theta, float)
    N = beams.L.size
    if theta.shape[-1] != N:
        raise ValueError(f"theta has {theta.shape[-1]} segments, the boom {N}")
    th = np.ascontiguousarray(theta.reshape(-1, N).T)  # (N, m)
    bad = ~np.isfinite(th).all(axis=0)  # samples left out (NaN in, NaN out)
    if bad.any():
        th[:, bad] = 0.0
    beta, M, cb = np.empty_like(th), np.empty_like(th), np.empty_like(th)
    iterations = 0
    for a in range(0, th.shape[1], CHUNK):
        sl = slice(a, a + CHUNK)
        beta[:, sl], M[:, sl], cb[:, sl], it = _solve(beams, th[:, sl], boom.source)
        iterations = max(iterations, it)
    c, d = beams.c, beams.d
    bend = c["chord"][:, None] * cb + d["chord"][:, None] * M
    tip = beta + c["tip"][:, None] * cb + d["tip"][:, None] * M
    if bad.any():
        for a in (beta, M, bend, tip):
            a[:, bad] = np.nan
    back = lambda a: a.T.reshape(theta.shape)
    return ElasticShape(chord=back(beta + bend), root=back(beta),
                        tip_deflection=back(bend * beams.L[:, None]), tip_slope=back(tip),
                        moment=back(M), iterations=iterations)


class ElasticStepper:
    """:func:`elastic_shape` one sample at a time, for the simulator's per-sample loop.

    The same fixed point (same model, same TOLERANCE) solved in Python floats for N segments,
    each sample's iteration started from the previous sample's root tangents and moments (the
    pose moves little between samples: one or two iterations instead of four to six). Results
    agree with :func:`elastic_shape` to the solver's tolerance (the two iterations stop at
    different iterates of the same fixed point: about 1e-12 rad). ``step(theta)`` returns the
    chord inclinations and the tip slopes as lists.
    """

    def __init__(self, boom):
        b = ElasticBeams.from_boom(boom)
        self.source = boom.source
        self.L = [float(v) for v in b.L]
        self.weight = [float(v) for v in b.weight]
        self.outboard = [float(v) for v in b.outboard]
        self.tip_weight = float(b.tip_weight)
        self.c = {k: [float(v) for v in a] for k, a in b.c.items()}
        self.d = {k: [float(v) for v in a] for k, a in b.d.items()}
        self.beta: list[float] | None = None
        self.M: list[float] | None = None

    def _moment(self, chord, cb, sb, M):
        """The scalar form of :func:`_outboard_moment`."""
        n, L, c, d = len(self.L), self.L, self.c["mean"], self.d["mean"]
        cg = [L[i] * math.cos(chord[i]) for i in range(n)]
        X, acc = [], 0.0
        for i in range(n):
            acc += cg[i]
            X.append(acc)
        wx = [self.weight[i] * (X[i] - cg[i] + 0.5 * L[i] * cb[i] - (c[i] * cb[i] + d[i] * M[i]) * sb[i])
              for i in range(n)]
        out, beyond = [0.0] * n, 0.0
        for i in range(n - 1, -1, -1):
            out[i] = self.outboard[i] * X[i] - self.tip_weight * X[-1] - beyond
            beyond += wx[i]
        return out

    def step(self, theta) -> tuple[list[float], list[float]]:
        th = [float(v) for v in theta]
        n = len(th)
        if not all(math.isfinite(v) for v in th):
            return [math.nan] * n, [math.nan] * n
        beta = list(self.beta) if self.beta is not None else list(th)
        M = list(self.M) if self.M is not None else [0.0] * n
        c, d = self.c, self.d
        for _ in range(MAX_ITERATIONS):
            sb = [math.sin(b) for b in beta]
            cb = [math.cos(b) for b in beta]
            chord = [beta[i] + c["chord"][i] * cb[i] + d["chord"][i] * M[i] for i in range(n)]
            M = self._moment(chord, cb, sb, M)
            new = [th[i] - c["imu"][i] * cb[i] - d["imu"][i] * M[i] for i in range(n)]
            change = max(abs(new[i] - beta[i]) for i in range(n))
            beta = new
            if change <= TOLERANCE:
                break
        else:
            raise ConfigError(f"{self.source}: the elastic kinematics did not converge in "
                              f"{MAX_ITERATIONS} iterations; check [boom].EI and mass_per_length, "
                              "or use the rigid kinematics")
        self.beta, self.M = beta, M
        chord = [beta[i] + c["chord"][i] * cb[i] + d["chord"][i] * M[i] for i in range(n)]
        tip = [beta[i] + c["tip"][i] * cb[i] + d["tip"][i] * M[i] for i in range(n)]
        return chord, tip
