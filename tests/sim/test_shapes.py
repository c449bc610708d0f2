"""Ritz basis functions, eq. (9): boundary conditions, orthogonality, exact static profiles."""
import numpy as np
import pytest

from tcpest.sim.shapes import beam_basis, static_profile


def test_cantilever_uniform_load_closed_form():
    L, q, EI = 7.5, -1226.0, 1.5e7
    w = static_profile(L, q, 0.0, 0.0, EI, None)
    x = np.linspace(0, L, 11)
    exact = q * x ** 2 * (6 * L ** 2 - 4 * L * x + x ** 2) / (24 * EI)
    np.testing.assert_allclose(w(x), exact, rtol=1e-12, atol=1e-15)
    assert w(L) == pytest.approx(q * L ** 4 / (8 * EI), rel=1e-12)


def test_cantilever_tip_force_and_moment_closed_form():
    L, EI, F, C = 8.0, 4e7, -5000.0, 2e4
    w = static_profile(L, 0.0, F, C, EI, None)
    assert w(L) == pytest.approx(F * L ** 3 / (3 * EI) + C * L ** 2 / (2 * EI), rel=1e-12)
    assert w.deriv()(L) == pytest.approx(F * L ** 2 / (2 * EI) + C * L / EI, rel=1e-12)


def test_overhanging_beam_tip_deflection_closed_form():
    """Pinned at 0, supported at a, uniform load: tip = q c (4 c^2 a - a^3 + 3 c^3) / (24 EI)."""
    L, a, q, EI = 9.0, 1.5, 2894.0, 1.5e8
    c = L - a
    w = static_profile(L, -q, 0.0, 0.0, EI, a)
    assert w(0.0) == pytest.approx(0.0, abs=1e-15)
    assert abs(w(a)) < 1e-14
    assert -w(L) == pytest.approx(q * c * (4 * c ** 2 * a - a ** 3 + 3 * c ** 3) / (24 * EI), rel=1e-12)
    # continuity of w' and w'' at the support, zero moment at the pin
    d1, d2 = w.deriv(), w.deriv(2)
    assert d1.polys[0](a) == pytest.approx(d1.polys[1](a), rel=1e-12)
    assert d2.polys[0](a) == pytest.approx(d2.polys[1](a), rel=1e-12)
    assert abs(d2(0.0)) < 1e-15


@pytest.mark.parametrize("support", [None, 1.5])
def test_basis_boundary_conditions_and_mass_orthogonality(support):
    b = beam_basis(9.0, 295.0, 1.5e8, support, -3e4, -2e5)
    for eta in b.eta:
        assert abs(eta(0.0)) < 1e-14
        if support is None:
            assert abs(eta.deriv()(0.0)) < 1e-14  # eq. (2b)
        else:
            assert abs(eta(support)) < 1e-14  # eq. (1b)
    assert b.eta[0](9.0) == pytest.approx(1.0)
    gram = b.mass_gram()
    assert abs(gram[2, 3]) < 1e-10 * gram[2, 2]  # int mu eta_b eta_o = 0
    # exact polynomial integrals agree with dense quadrature
    x = np.linspace(0, 9.0, 20001)
    from scipy.integrate import simpson
    assert gram[2, 2] == pytest.approx(simpson(295.0 * b.eta[0](x) ** 2, x=x), rel=1e-8)
    K = b.stiffness()
    assert K[0, 0] == pytest.approx(simpson(1.5e8 * b.eta[0].deriv(2)(x) ** 2, x=x), rel=1e-7)
