"""Ritz basis functions of the beams, eq. (9), as exact piecewise polynomials.

Beam 1 is pinned at x = 0 and supported by its cylinder at x = x_m (eq. 1a-1b); beams 2..N are
clamped at their root (eq. 2a-2b). The first basis function eta^b of each beam is the exact static
bending line under its own weight plus the weight of everything outboard (tip shear and moment),
computed for the straight horizontal boom; the second, eta^o, is a further static load case
(uniform load, tip force or tip moment, whichever is most independent of eta^b) orthogonalised
against eta^b in the mass inner product. Beam 1's functions are piecewise (a kink of w''' at x_m,
where the support reaction acts), so every integral is an exact polynomial integral per piece.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial as P

from tcpest.conventions import G


@dataclass(frozen=True)
class PiecewisePoly:
    """A function given by one polynomial in x (m) per interval ``breaks[k]..breaks[k+1]``."""

    breaks: tuple[float, ...]
    polys: tuple[P, ...]

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        k = np.clip(np.searchsorted(self.breaks, x, side="right") - 1, 0, len(self.polys) - 1)
        out = np.empty_like(x)
        for j, p in enumerate(self.polys):
            m = k == j
            out[m] = p(x[m])
        return out if out.ndim else float(out)

    def deriv(self, m: int = 1) -> PiecewisePoly:
        return PiecewisePoly(self.breaks, tuple(p.deriv(m) for p in self.polys))

    def __add__(self, other):
        return PiecewisePoly(self.breaks, tuple(a + b for a, b in zip(self.polys, other.polys)))

    def scale(self, c: float) -> PiecewisePoly:
        return PiecewisePoly(self.breaks, tuple(c * p for p in self.polys))

    def integral(self, other: PiecewisePoly | None = None) -> float:
        """Exact integral of self (times other) over the whole beam."""
        total = 0.0
        for j, p in enumerate(self.polys):
            f = p if other is None else p * other.polys[j]
            F = f.integ()
            total += F(self.breaks[j + 1]) - F(self.breaks[j])
        return float(total)


def _const(breaks, c):
    return PiecewisePoly(breaks, tuple(P([c]) for _ in range(len(breaks) - 1)))


def static_profile(length: float, p: float, force: float, moment: float, EI: float,
                   support: float | None) -> PiecewisePoly:
    """Exact Euler-Bernoulli bending line of one beam under a uniform load p (N/m, in +w), a tip
    force (N, +w) and a tip moment (N m, counter-clockwise).

    support None: clamped at 0 (eq. 2); otherwise pinned at 0 and at x = support (eq. 1). The
    bending moment follows from statics (EI w'' = M); w from integrating twice with the
    geometric boundary conditions.
    """
    L = float(length)
    x = P([0.0, 1.0])
    # moment of the loads outboard of x about x: int_x^L p (xi - x) dxi + F (L - x) + C
    m_out = p * (L - x) ** 2 / 2 + force * (L - x) + moment
    if support is None:
        w2 = m_out / EI
        w = w2.integ(2)  # w(0) = w'(0) = 0
        return PiecewisePoly((0.0, L), (w,))
    a = float(support)
    # reaction R_a at x = a from zero moment at the pin x = 0
    r_a = -(p * L ** 2 / 2 + force * L + moment) / a
    w2_in = (m_out + r_a * (a - x)) / EI
    w2_out = m_out / EI
    w_in = w2_in.integ(2)  # w(0) = w'(0) = 0 for now; a rigid rotation fixes w(a) = 0 below
    # continuity of w and w' at a
    w_out = w2_out.integ(2)
    w_out = w_out + (w_in(a) - w_out(a)) + (w_in.deriv()(a) - w_out.deriv()(a)) * (x - a)
    slope = -w_in(a) / a  # add slope * x to both pieces so that w(a) = 0
    return PiecewisePoly((0.0, a, L), (w_in + slope * x, w_out + slope * x))


@dataclass(frozen=True)
class BeamBasis:
    """The two Ritz functions of one beam and their constant integrals."""

    length: float  # m
    mu: float  # kg/m
    EI: float  # N m^2
    support: float | None  # m, x_m for beam 1 (pinned/supported), None = clamped root
    eta: tuple[PiecewisePoly, PiecewisePoly]  # eta^b, eta^o

    @property
    def breaks(self):
        return self.eta[0].breaks

    @property
    def root(self) -> float:
        """Where the strain gauge measures the root curvature: x = 0 (clamped) or x_m."""
        return 0.0 if self.support is None else self.support

    def psi(self) -> list[PiecewisePoly]:
        """Spatial functions (1, x, eta^b, eta^o): r_i(x) = sum_a psi_a(x) P_ia(q)."""
        one = _const(self.breaks, 1.0)
        x = PiecewisePoly(self.breaks, tuple(P([0.0, 1.0]) for _ in range(len(self.breaks) - 1)))
        return [one, x, self.eta[0], self.eta[1]]

    def mass_gram(self) -> np.ndarray:
        """(4, 4) int mu psi_a psi_b dx."""
        ps = self.psi()
        return np.array([[self.mu * a.integral(b) for b in ps] for a in ps])

    def mass_moments(self) -> np.ndarray:
        """(4,) int mu psi_a dx."""
        return np.array([self.mu * a.integral() for a in self.psi()])

    def stiffness(self) -> np.ndarray:
        """(2, 2) int EI eta_k'' eta_l'' dx."""
        d2 = [e.deriv(2) for e in self.eta]
        return np.array([[self.EI * a.integral(b) for b in d2] for a in d2])


def beam_basis(length, mu, EI, support, tip_force, tip_moment) -> BeamBasis:
    """Ritz functions of one beam (eq. 9): static gravity profile and a mass-orthogonal one.

    tip_force/tip_moment: outboard load of the straight horizontal boom (N, N m, signs in +w /
    CCW), so that eta^b is the static bending line of that reference pose; eta^b(L) = 1.
    """
    q = -G * mu
    eta_b = static_profile(length, q, tip_force, tip_moment, EI, support)
    eta_b = eta_b.scale(1.0 / eta_b(length))
    cands = [static_profile(length, 1.0, 0.0, 0.0, EI, support),
             static_profile(length, 0.0, 1.0, 0.0, EI, support),
             static_profile(length, 0.0, 0.0, 1.0, EI, support)]
    bb = eta_b.integral(eta_b)
    best, best_ratio = None, -1.0
    for c in cands:
        r = c + eta_b.scale(-c.integral(eta_b) / bb)  # Gram-Schmidt, mass inner product (mu const)
        ratio = r.integral(r) / c.integral(c)
        if ratio > best_ratio + 1e-9:
            best, best_ratio = r, ratio
    xs = np.linspace(0.0, length, 201)
    eta_o = best.scale(1.0 / np.max(np.abs(best(xs))))
    return BeamBasis(float(length), float(mu), float(EI), support, (eta_b, eta_o))
