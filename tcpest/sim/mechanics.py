"""Flexible multibody model of the boom, eq. (3)-(15), in closed form.

N planar Euler-Bernoulli beams with w_i(x, t) = sum_k h_ik(t) eta_ik(x) (eq. 9), coordinates
q = [phi_1..phi_N, h^b_1..h^b_N, h^o_1..h^o_N] (eq. 10). Kinematics with exact rotations by the
tip slopes (absolute angle alpha_i = sum_{j<=i} phi_j + sum_{j<i} w_j'(L_j)) and the deflection
term the printed eq. (8) misses: d_{i+1} = d_i + R(alpha_i) [L_i, w_i(L_i)] + R(alpha_{i+1}) [0, D_{i+1}].

A point of beam i is r_i(x) = sum_a psi_a(x) P_ia(q) with psi = (1, x, eta^b, eta^o) and
P_i = (d_i, u_i, h^b_i n_i, h^o_i n_i), u_i = (cos, sin) alpha_i, n_i = (-sin, cos) alpha_i. So
every x-integral of the energies is a constant Gram matrix of psi (computed once, exactly), and
M(q) = sum_i sum_ab G_i[a,b] J_ia^T J_ib, c = sum G_i[a,b] J_ia^T (dJ_ib/dt qd) (Kane's form of
the Lagrange equations (14)), g = g sum_a m_ia dP_ia,y/dq, with J_ia = dP_ia/dq. No quadrature
in the right-hand side.

On a slewing turret (rate Omega about the vertical, ``BoomModel.slew_rate_sq`` = Omega^2) the
boom plane turns and every point feels the centrifugal force density mu Omega^2 r along +x0,
r = x + c its horizontal distance from the slewing axis (c = ``[boom].slew_axis_offset``). Its
generalised force Q_c = Omega^2 sum_i int mu r dr_x/dq dx = Omega^2 J^T (W S_x P + c S_x m)
(S_x picks the x components, m the mass moments) is folded into the same assembly; for constant
Omega it derives from the potential V_c = -Omega^2/2 int mu r^2 dx
(:meth:`BoomModel.centrifugal_potential`). The Euler and Coriolis forces are normal to the plane
and carried by the turret (the boom is planar).
"""
from __future__ import annotations

import numpy as np
from scipy import linalg
from scipy.linalg import lapack

from tcpest.boom import Boom
from tcpest.conventions import G
from tcpest.errors import ConfigError
from tcpest.sim.params import SimParams
from tcpest.sim.shapes import BeamBasis, beam_basis


def _solve_pd(M, b):
    """Solve M x = b for symmetric positive definite M (LAPACK dposv, low call overhead)."""
    _, x, info = lapack.dposv(M, b)
    if info != 0:
        return np.linalg.solve(M, b)
    return x


class Kinematics:
    """Frame quantities of one state: angles, P_ia, J_ia = dP_ia/dq and (dJ_ia/dt) qd."""

    __slots__ = ("q", "alpha", "alpha_dot", "P", "J", "a0")

    def __init__(self, q, alpha, alpha_dot, P, J, a0):
        self.q = q
        self.alpha, self.alpha_dot = alpha, alpha_dot  # (N,)
        self.P, self.J, self.a0 = P, J, a0  # (N, 4, 2), (N, 4, 2, n_q), (N, 4, 2)


class LinearDrive:
    """x' of x = [q, qd, x_a] for actuators linear in the state and the command u, eq. (15).

    ``maps`` = (A, B, T): free joints (eq. 12) driven by the joint torques T x with actuator
    states x_a' = A x + B u; or, ``prescribed``, joint accelerations phi_dd = A x + B u (ideal
    servo, no x_a, T None) with the elastic rows of eq. (15) solved for h_dd. One product of a
    constant matrix with x gives the features, K q + D qd minus the torques, and the linear
    rows of x'; the command enters as c = U u, constant over a sample (:meth:`input`).
    """

    def __init__(self, model: BoomModel, n_a: int, maps, prescribed: bool = False):
        A, B, T = maps
        N, n_q = model.n, model.n_q
        n_x = 2 * n_q + n_a
        self.model, self.n_x, self.prescribed = model, n_x, prescribed
        self._nz = nz = 16 * N + n_q
        big = np.zeros((nz + n_x, n_x))
        big[:nz, :2 * n_q] = model._Zq
        big[nz:nz + n_q, n_q:2 * n_q] = np.eye(n_q)  # q' = qd
        self.U = np.zeros((n_x, N))
        rows = slice(n_q, n_q + N) if prescribed else slice(2 * n_q, n_x)
        big[nz:][rows] = A
        self.U[rows] = B
        self.T = None if prescribed else np.asarray(T, float)
        if not prescribed:
            big[16 * N:16 * N + N] += self.T  # generalised forces of the joints: + tau
        self._big = big
        # views of the buffers evaluate() works in: Z = big @ x, [M | -(c + g - Q_d)]
        self._Z = Z = np.empty(nz + n_x)
        self._zv = model.feature_inputs(Z)
        self._rhs = np.empty(n_q)
        MB = model._MB
        if prescribed:
            self._views = (Z[nz:], Z[17 * N:nz], MB[N:, N:n_q], MB[N:, n_q], MB[N:, :N],
                           slice(n_q, n_q + N), slice(n_q + N, 2 * n_q))
        else:
            self._views = (Z[nz:], Z[16 * N:nz], MB[:, :n_q], MB[:, n_q], None, None,
                           slice(n_q, 2 * n_q))

    def input(self, u) -> np.ndarray:
        """c = U u, the command's part of x' (held over a sample)."""
        return self.U @ u

    def evaluate(self, x, c, F_d, out):
        """x' into ``out``; returns (Z, [M | -(c + g - Q_d)]) (buffers, overwritten by the next
        call) for :meth:`accelerations`."""
        np.dot(self._big, x, out=self._Z)
        MB = self.model._assemble(self._zv, F_d)
        z_lin, z_k, M, mb, M_hphi, phi, acc = self._views
        np.add(z_lin, c, out=out)
        rhs = np.add(mb, z_k, out=self._rhs[:z_k.size])
        if M_hphi is not None:  # prescribed joints: M_hh h_dd = rhs_h - M_hphi phi_dd
            rhs -= M_hphi @ out[phi]
        out[acc] = _solve_pd(M, rhs)
        return self._Z, MB

    def accelerations(self, x, c, F_d=0.0):
        """(qdd, joint torques, x') at state x with input term c."""
        m, n_q = self.model, self.model.n_q
        xd = np.empty(self.n_x)
        Z, MB = self.evaluate(x, c, F_d, xd)
        qdd = xd[n_q:2 * n_q]
        if self.prescribed:
            N = m.n
            return qdd, MB[:N, :n_q] @ qdd - (MB[:N, n_q] + Z[16 * N:17 * N]), xd
        return qdd, self.T @ x, xd

    def with_input(self, xd, c):
        """x' of the last :meth:`evaluate` (result ``xd``) with the input term c instead: for
        torque-driven joints qdd does not depend on u, so only the x_a' rows change (the same
        numbers as a new evaluation at that state and F_d). None for prescribed joints."""
        if self.prescribed:
            return None
        out = np.add(self._views[0], c)
        acc = self._views[6]
        out[acc] = xd[acc]
        return out


def slew_axis_offset(boom: Boom) -> float:
    """``[boom].slew_axis_offset`` in m: horizontal distance of joint 1 from the slewing axis
    (0 for a boom file without it)."""
    return float(getattr(boom, "slew_axis_offset", 0.0) or 0.0)


class BoomModel:
    """Equations of motion (15) of the flexible boom: M(q) qdd + c + D qd + g + K h = Q.

    The hot path works in scratch buffers of the instance (one model per simulation run; not
    for concurrent use from several threads); public methods return fresh arrays.
    ``slew_rate_sq`` (1/s^2, default 0) is the squared slew rate of the centrifugal load, an
    input the driver holds over each sample interval like the pumping force.
    """

    slew_rate_sq: float = 0.0

    def __init__(self, boom: Boom, params: SimParams | None = None):
        if boom.mass_per_length is None or boom.EI is None:
            raise ConfigError(f"{boom.source}: the simulator needs [boom].mass_per_length and "
                              "[boom].EI; add them to the boom file")
        self.boom = boom
        self.params = params or SimParams()
        N = self.n = boom.n_segments
        self.n_q = 3 * N
        self.L = np.array(boom.segment_lengths, dtype=float)
        self.D_off = np.zeros(N) if boom.joint_offsets is None else np.array(boom.joint_offsets)
        self.base_height = float(boom.base_height)
        self.slew_axis_offset = slew_axis_offset(boom)  # m
        mu = np.array(boom.mass_per_length, dtype=float)
        self.basis: list[BeamBasis] = self._ritz_basis(mu, np.array(boom.EI, dtype=float))
        self._mass_constants(mu)
        self._angle_maps()
        self._feature_buffers()
        self._stiffness_and_rayleigh()
        self._build_maps()
        self._assembly_maps()
        self._centrifugal_maps()
        self._damping_matrix()

    # -- construction steps (in this order; each uses the results of the previous ones) ------
    def _ritz_basis(self, mu, EI) -> list[BeamBasis]:
        """Two shape functions per beam, eq. (9): static bending lines of the straight horizontal
        boom under its own weight plus the outboard weight (tip shear and moment)."""
        N, L, boom = self.n, self.L, self.boom
        ends = np.concatenate([[0.0], np.cumsum(L)])
        mids = ends[:-1] + L / 2
        basis = []
        for i in range(N):
            outer = list(range(i + 1, N))
            W = [G * mu[j] * L[j] for j in outer] + [G * boom.tip_mass]
            arm = [mids[j] - ends[i + 1] for j in outer] + [ends[-1] - ends[i + 1]]
            force = -sum(W)
            moment = -sum(w * a for w, a in zip(W, arm))
            support = boom.support_x1 if i == 0 else None
            basis.append(beam_basis(L[i], mu[i], EI[i], support, force, moment))
        return basis

    def _mass_constants(self, mu) -> None:
        """The x-integrals of the kinetic and potential energy: Gram matrices W of psi (with
        the tip mass), gravity moments gm, tip values and slopes, root curvatures, total mass."""
        N, L, boom = self.n, self.L, self.boom
        gram = np.array([b.mass_gram() for b in self.basis])  # (N, 4, 4)
        mom = np.array([b.mass_moments() for b in self.basis])  # (N, 4)
        psiL = np.array([[1.0, L[i], self.basis[i].eta[0](L[i]), self.basis[i].eta[1](L[i])]
                         for i in range(N)])
        gram[-1] += boom.tip_mass * np.outer(psiL[-1], psiL[-1])
        mom[-1] += boom.tip_mass * psiL[-1]
        self._mom = mom  # (N, 4) int mu psi_a dx with the tip mass
        self.psiL = psiL
        self.etaL = psiL[:, 2:]  # (N, 2) eta_ik(L_i)
        self.etapL = np.array([[e.deriv()(L[i]) for e in self.basis[i].eta] for i in range(N)])
        self.kappa_root = np.array([[e.deriv(2)(b.root) for e in b.eta] for b in self.basis])
        self.mass = float(mu @ L + boom.tip_mass)
        # W = blockdiag_i(G_i kron I_2) in the (i, a, x) ordering of J.reshape(8N, n_q)
        self.W = np.zeros((8 * N, 8 * N))
        for i in range(N):
            s = slice(8 * i, 8 * i + 8)
            self.W[s, s] = np.kron(gram[i], np.eye(2))
        self.gm = np.zeros((N, 4, 2))
        self.gm[:, :, 1] = G * mom
        self.gm = self.gm.reshape(-1)

    def _angle_maps(self) -> None:
        """Constant Jacobians of the absolute angles, alpha = A q, and of the deflections E."""
        N, n_q = self.n, self.n_q
        self.A = np.zeros((N, n_q))
        self.E = np.zeros((N, 2, n_q))
        for i in range(N):
            self.A[i, :i + 1] = 1.0
            for k in range(2):
                self.E[i, k, self.h_index(i, k)] = 1.0
                for j in range(i):
                    self.A[i, self.h_index(j, k)] = self.etapL[j, k]

    def _feature_buffers(self) -> None:
        """The map Z = _Zq [q; qd] of the trigonometric features and the scratch buffers."""
        N, n_q = self.n, self.n_q
        # Z = _Zq @ [q; qd] = [alpha x4, alpha_dot x4, H_dot, H, -(K q + D qd)] (rows 16N + n_q),
        # H = (h^b, h^o, h^b, h^o); the features need the first 16N rows (see _fill_features)
        hsel = np.zeros((4 * N, n_q))
        for k in range(4):
            for i in range(N):
                hsel[k * N + i, self.h_index(i, k % 2)] = 1.0
        Zq = np.zeros((16 * N + n_q, 2 * n_q))
        for k in range(4):
            Zq[k * N:(k + 1) * N, :n_q] = self.A
            Zq[(4 + k) * N:(5 + k) * N, n_q:] = self.A
        Zq[8 * N:12 * N, n_q:] = hsel
        Zq[12 * N:16 * N, :n_q] = hsel
        self._Zq = Zq
        self._off4 = np.concatenate([np.zeros(2 * N), np.full(2 * N, -np.pi / 2)])
        # feature buffer fg = [T, H T, ad^2 T, H ad^2 T, H_dot ad T, 1, F_d, padding to 24N]
        # and the views _fill_features writes (rows at 8N and 16N; row pairs at 0/8N, 4N/12N)
        n4 = 4 * N
        fg = self._fg = np.zeros(6 * n4)
        fg[5 * n4] = 1.0
        pairs = fg[:4 * n4].reshape(2, 2 * n4)
        self._fg_views = (fg[:n4], np.empty(n4), fg[2 * n4:].reshape(2, 2 * n4)[:, :n4],
                          pairs[:, :n4], pairs[:, n4:], fg[:2 * n4], fg[2 * n4:5 * n4 + 2])
        self._Z = np.empty(16 * N + n_q)  # Z buffer of _terms_qq
        self._Z_views = self.feature_inputs(self._Z)
        self.A_tip = self.A[-1] + self.etapL[-1] @ self.E[-1]  # TCP inclination alpha_N + w_N'(L)

    def _stiffness_and_rayleigh(self) -> None:
        """Bending stiffness K (eq. 15) and the Rayleigh coefficients of the damping ratio."""
        N, n_q = self.n, self.n_q
        K = np.zeros((n_q, n_q))
        for i, b in enumerate(self.basis):
            idx = [self.h_index(i, 0), self.h_index(i, 1)]
            K[np.ix_(idx, idx)] = b.stiffness()
        self.K = K
        self.hs = slice(N, n_q)
        z, w1, w2 = self.params.damping_ratio, 2 * np.pi * self.params.f_rayleigh1, \
            2 * np.pi * self.params.f_rayleigh2
        self.rayleigh_alpha = 2 * z * w1 * w2 / (w1 + w2)  # 1/s, mass-proportional part
        self.rayleigh_beta = 2 * z / (w1 + w2)  # s, stiffness-proportional part
        self._wtip = np.zeros((N, 4, 2))
        self._wtip[-1, :, 1] = self.psiL[-1]
        self._wtip = self._wtip.reshape(-1)

    def _assembly_maps(self) -> None:
        """Fold W = Lw Lw^T into the maps, so that [M | -(c + g - Q_d)] is one gemm (_assemble)."""
        N, n_q = self.n, self.n_q
        Lw = np.linalg.cholesky(self.W)  # W = Lw Lw^T (Gram matrices are positive definite)
        LwT = Lw.T
        # B = Lw^T J (8N, n_q) and v (8N) live column-major in one buffer [B | v]: one gemm
        # B^T [B | v] gives M and B^T v (see _assemble)
        CB = (LwT @ self._CJ.reshape(8 * N, n_q, -1).transpose(2, 0, 1)).transpose(2, 1, 0)
        CB = CB.reshape(n_q * 8 * N, -1)  # row c * 8N + r: B[r, c]
        # B has structural zeros (about 40 % of its entries): map only the other rows
        self._B_rows = np.flatnonzero(np.any(CB != 0.0, axis=1))
        self._CB_rows = np.ascontiguousarray(CB[self._B_rows])
        self._Bv = np.zeros((n_q + 1) * 8 * N)
        Bv = self._Bv.reshape(n_q + 1, 8 * N).T  # (8N, n_q + 1) view
        self._Bv_views = (Bv[:, :n_q].T, Bv, self._Bv[8 * N * n_q:])  # B^T, [B | v], v
        self._y = np.empty(self._B_rows.size)
        self._MB = np.empty((n_q, n_q + 1))
        # -v = -(Lw^T (dJ/dt) qd + Lw^-1 (g_m - F_d w_tip)) as one map of g extended by (1, F_d)
        self._CaWn = -np.column_stack([LwT @ self._Ca, np.linalg.solve(Lw, self.gm),
                                       -np.linalg.solve(Lw, self._wtip)])

    def _centrifugal_maps(self) -> None:
        """The centrifugal load per Omega^2 in the assembly's terms: Q_c = B^T v_c with
        v_c = Lw^T S_x P + c Lw^-1 S_x m = _Cc f + _cm (P = _CP f, see the module docstring)."""
        N = self.n
        Lw = np.linalg.cholesky(self.W)
        sx = np.tile([1.0, 0.0], 4 * N)  # S_x in the (i, a, x) ordering
        mx = np.zeros((N, 4, 2))
        mx[:, :, 0] = self._mom
        self._Cc = Lw.T @ (sx[:, None] * self._CP)
        self._cm = self.slew_axis_offset * np.linalg.solve(Lw, mx.reshape(-1))
        self._mx = mx.reshape(-1)

    def centrifugal_potential(self, q, omega: float) -> float:
        """V_c = -Omega^2/2 sum_i int mu r^2 dx in J (with the tip mass; r = x + c, the horizontal
        distance from the slewing axis) at slew rate ``omega`` (rad/s): the potential of the
        centrifugal load in the turning boom plane."""
        Px = np.tile([1.0, 0.0], 4 * self.n) * self.kinematics(q, np.zeros(self.n_q)).P.reshape(-1)
        c = self.slew_axis_offset
        return float(-0.5 * omega ** 2 * (Px @ self.W @ Px + 2 * c * self._mx @ Px
                                          + c * c * self.mass))

    def _damping_matrix(self) -> None:
        """Rayleigh damping D = alpha M_hh(q_ref) + beta K_hh, M_hh of the straight boom (phi = 0),
        and the -(K q + D qd) rows of _Zq (needs the assembly: mass_matrix)."""
        N, n_q = self.n, self.n_q
        self.D = np.zeros((n_q, n_q))
        hs = self.hs
        self.D[hs, hs] = (self.rayleigh_alpha * self.mass_matrix(np.zeros(n_q))[hs, hs]
                          + self.rayleigh_beta * self.K[hs, hs])
        self._Zq[16 * N:] = -np.concatenate([self.K, self.D], axis=1)

    # -- indexing -------------------------------------------------------------------------
    def h_index(self, i: int, k: int) -> int:
        """Index in q of h_ik (beam i 0-based, k = 0 static / 1 orthogonal function), eq. (10)."""
        return self.n + k * self.n + i

    def split(self, q):
        """(phi (N,), h (N, 2)) of a coordinate vector."""
        return q[:self.n], q[self.n:].reshape(2, self.n).T

    def join(self, phi, h):
        return np.concatenate([np.asarray(phi, float), np.asarray(h, float).T.reshape(-1)])

    # -- kinematics -----------------------------------------------------------------------
    def features(self, q, qd):
        """(f, g): J and P are linear in f, (dJ/dt) qd is linear in g (maps ``_CJ``, ``_CP``,
        ``_Ca``; see :meth:`_fill_features`)."""
        N = self.n
        np.dot(self._Zq, np.concatenate((q, qd)), out=self._Z)
        fg = self._fill_features(self._Z_views, 0.0)
        return fg[:8 * N].copy(), fg[8 * N:20 * N].copy()

    def feature_inputs(self, Z):
        """Views (alpha x4, ad x4, [ad x4; H_dot], H) of a buffer Z whose first 16N entries
        are those of ``_Zq @ [q; qd]``, for :meth:`_fill_features` and :meth:`_assemble`."""
        n4 = 4 * self.n
        return Z[:n4], Z[n4:2 * n4], Z[n4:3 * n4].reshape(2, n4), Z[3 * n4:4 * n4]

    def _fill_features(self, zv, F_d):
        """Trigonometric features of Z (views ``zv`` of :meth:`feature_inputs`) into ``_fg``.

        With T = (c, c, s, s) (c_i, s_i = cos, sin alpha_i, each block N long) and
        H = (h^b, h^o, h^b, h^o): f = (T, H T) and g = (ad^2 T, H ad^2 T, H_dot ad T); duplicated
        columns get their weight split by the least-squares map, which stays exact. The buffer
        is fg = [f, g, 1, F_d] (the constant inputs of ``_CaWn``), in five ufunc calls.
        """
        alpha, ad, ad_hd, H = zv
        T, adT, rows, pairs_in, pairs_out = self._fg_views[:5]
        np.add(alpha, self._off4, out=T)
        np.cos(T, out=T)
        np.multiply(ad, T, out=adT)
        np.multiply(ad_hd, adT, out=rows)  # ad^2 T, H_dot ad T
        np.multiply(H, pairs_in, out=pairs_out)  # H T, H ad^2 T
        fg = self._fg
        fg[20 * self.n + 1] = F_d
        return fg

    def _build_maps(self, seed: int = 12345):
        """Constant maps f -> (J, P) and g -> (dJ/dt) qd, identified exactly (least squares on
        random states) from the reference kinematics; checked to round-off."""
        rng = np.random.default_rng(seed)
        N, n_q = self.n, self.n_q

        def samples(n_s):
            F, Gf, YJ, YP, Ya = [], [], [], [], []
            for _ in range(n_s):
                q = np.concatenate([rng.uniform(-np.pi, np.pi, N), rng.normal(0, 0.5, 2 * N)])
                qd = rng.normal(0, 1.0, n_q)
                kin = self._kinematics_reference(q, qd)
                f, g = self.features(q, qd)
                F.append(f)
                Gf.append(g)
                YJ.append(kin.J.reshape(-1))
                YP.append(kin.P.reshape(-1))
                Ya.append(kin.a0.reshape(-1))
            return [np.array(v) for v in (F, Gf, YJ, YP, Ya)]

        F, Gf, YJ, YP, Ya = samples(30 * N + 8)  # more samples than features (6N, 10N)
        self._CJ = np.linalg.lstsq(F, YJ, rcond=None)[0].T.copy()
        self._CP = np.linalg.lstsq(F, YP, rcond=None)[0].T.copy()
        self._Ca = np.linalg.lstsq(Gf, Ya, rcond=None)[0].T.copy()
        F, Gf, YJ, YP, Ya = samples(8)  # independent check
        err = max(np.max(np.abs(F @ self._CJ.T - YJ)), np.max(np.abs(F @ self._CP.T - YP)),
                  np.max(np.abs(Gf @ self._Ca.T - Ya)))
        scale = max(1.0, np.max(np.abs(YJ)), np.max(np.abs(Ya)), np.max(np.abs(YP)))
        if not err < 1e-9 * scale:  # pragma: no cover - would mean a modelling bug
            raise RuntimeError(f"kinematic maps not exact (error {err:.3g})")

    def kinematics(self, q, qd) -> Kinematics:
        """P_ia, J_ia and (dJ_ia/dt) qd of every beam (eq. 3-8), from the constant maps."""
        N = self.n
        f, g = self.features(q, qd)
        return Kinematics(q, self.A @ q, self.A @ qd, (self._CP @ f).reshape(N, 4, 2),
                          (self._CJ @ f).reshape(N, 4, 2, self.n_q), (self._Ca @ g).reshape(N, 4, 2))

    def _kinematics_reference(self, q, qd) -> Kinematics:
        """P_ia, J_ia and (dJ_ia/dt) qd of every beam (eq. 3-8 with the deflection term)."""
        N, A = self.n, self.A
        alpha = A @ q
        ad = A @ qd
        c, s = np.cos(alpha), np.sin(alpha)
        u = np.stack([c, s], 1)
        nv = np.stack([-s, c], 1)
        h = q[N:].reshape(2, N).T
        hd = qd[N:].reshape(2, N).T
        ad2 = ad * ad
        uA = u[:, :, None] * A[:, None, :]
        J = np.empty((N, 4, 2, self.n_q))
        a0 = np.empty((N, 4, 2))
        P = np.empty((N, 4, 2))
        J[:, 1] = nv[:, :, None] * A[:, None, :]
        a0[:, 1] = -u * ad2[:, None]
        P[:, 1] = u
        J[:, 2:] = nv[:, None, :, None] * self.E[:, :, None, :] - h[:, :, None, None] * uA[:, None]
        a0[:, 2:] = (-2.0 * (hd * ad[:, None])[:, :, None] * u[:, None, :]
                     - (h * ad2[:, None])[:, :, None] * nv[:, None, :])
        P[:, 2:] = h[:, :, None] * nv[:, None, :]
        # d_{i+1} - d_i = L_i u_i + w_i(L_i) n_i + D_{i+1} n_{i+1}
        Lc, eL, Dn = self.L[:-1], self.etaL[:-1], self.D_off[1:]
        dJ = (Lc[:, None, None] * J[:-1, 1] + np.einsum("ik,ikxq->ixq", eL, J[:-1, 2:])
              - Dn[:, None, None] * uA[1:])
        da = (Lc[:, None] * a0[:-1, 1] + np.einsum("ik,ikx->ix", eL, a0[:-1, 2:])
              - Dn[:, None] * nv[1:] * ad2[1:, None])
        dP = Lc[:, None] * u[:-1] + np.einsum("ik,ikx->ix", eL, P[:-1, 2:]) + Dn[:, None] * nv[1:]
        J[0, 0] = 0.0
        a0[0, 0] = 0.0
        P[0, 0] = 0.0
        J[1:, 0] = np.cumsum(dJ, 0)
        a0[1:, 0] = np.cumsum(da, 0)
        P[1:, 0] = np.cumsum(dP, 0)
        return Kinematics(q, alpha, ad, P, J, a0)

    # -- dynamics -------------------------------------------------------------------------
    def _terms(self, q, qd, F_d=0.0):
        """(M, bias): bias = c + D qd + g + K q - Q_d (everything but the joint torques)."""
        return self._terms_qq(np.concatenate((q, qd)), F_d)

    def _assemble(self, zv, F_d):
        """[M | -(c + g - Q_d)] (n_q, n_q + 1) from Z (views ``zv`` of :meth:`feature_inputs`),
        eq. (15), in the buffer ``_MB`` (overwritten by the next call).

        With W = Lw Lw^T folded into the maps, B = Lw^T J: M = B^T B and
        c + g - Q_d = B^T v, v = Lw^T (dJ/dt) qd + Lw^-1 (g_m - F_d w_tip) (Q_d of eq. 13 by
        the F_d column of ``_CaWn``): one gemm B^T [B | -v].
        """
        self._fill_features(zv, F_d)
        f, g1 = self._fg_views[5:]
        Bt, Bv, v = self._Bv_views
        np.dot(self._CB_rows, f, out=self._y)
        self._Bv[self._B_rows] = self._y
        np.dot(self._CaWn, g1, out=v)
        if self.slew_rate_sq:  # the centrifugal load Q_c = B^T v_c Omega^2
            v += self.slew_rate_sq * (self._Cc @ f + self._cm)
        return np.matmul(Bt, Bv, out=self._MB)

    def _terms_qq(self, qq, F_d=0.0):
        """:meth:`_terms` from qq = [q; qd]."""
        Z = np.dot(self._Zq, qq, out=self._Z)
        MB = self._assemble(self._Z_views, F_d)
        return MB[:, :self.n_q].copy(), -(MB[:, self.n_q] + Z[16 * self.n:])

    def accelerations_torque_qq(self, qq, tau_joint, F_d=0.0) -> np.ndarray:
        """:meth:`accelerations_torque` from qq = [q; qd] (one call less per evaluation)."""
        Z = np.dot(self._Zq, qq, out=self._Z)
        MB = self._assemble(self._Z_views, F_d)
        rhs = MB[:, self.n_q] + Z[16 * self.n:]
        rhs[:self.n] += tau_joint
        return _solve_pd(MB[:, :self.n_q], rhs)

    def linear_drive(self, n_a: int, maps, prescribed: bool = False) -> LinearDrive:
        """:class:`LinearDrive` of the boom with actuators linear in the state (``maps`` of
        ``actuator.linear_maps``)."""
        return LinearDrive(self, n_a, maps, prescribed)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), (n_q, n_q)."""
        return self._terms(q, np.zeros(self.n_q))[0]

    def bias_forces(self, q, qd, F_d=0.0) -> np.ndarray:
        """c + D qd + g + K h - Q_d of eq. (15), (n_q,)."""
        return self._terms(q, qd, F_d)[1]

    def damping_matrix(self, q=None) -> np.ndarray:
        """Rayleigh damping D on the elastic coordinates: alpha M_hh(straight boom) + beta K_hh."""
        return self.D

    def accelerations_torque(self, q, qd, tau_joint, F_d=0.0) -> np.ndarray:
        """qdd with the joints as DOF driven by generalised joint torques tau (N m), eq. (12)."""
        return self.accelerations_torque_qq(np.concatenate((q, qd)), tau_joint, F_d)

    def accelerations_prescribed(self, q, qd, phi_dd, F_d=0.0) -> np.ndarray:
        """qdd with prescribed joint accelerations phi_dd (ideal velocity servo)."""
        return self._prescribed(q, qd, phi_dd, F_d)[0]

    def _prescribed(self, q, qd, phi_dd, F_d=0.0, torques=True):
        """(qdd, joint torques or None) with prescribed phi_dd."""
        N = self.n
        M, bias = self._terms(q, qd, F_d)
        hdd = _solve_pd(M[N:, N:], -bias[N:] - M[N:, :N] @ phi_dd)
        qdd = np.concatenate((phi_dd, hdd))
        return qdd, (M[:N] @ qdd + bias[:N]) if torques else None

    def joint_torques(self, q, qd, qdd, F_d=0.0) -> np.ndarray:
        """Joint torques (N,) that produce qdd (inverse dynamics of the phi rows)."""
        M, bias = self._terms(q, qd, F_d)
        return M[:self.n] @ qdd + bias[:self.n]

    def energy(self, q, qd) -> tuple[float, float]:
        """(kinetic, potential) in J; potential = gravity (joint 1 at height 0) + bending."""
        M, _ = self._terms(q, qd)
        kin = self.kinematics(q, qd)
        T = 0.5 * qd @ M @ qd
        V = self.gm @ kin.P.reshape(-1) + 0.5 * q @ self.K @ q
        return float(T), float(V)

    def dissipation(self, q, qd) -> float:
        """Rayleigh dissipation power qd^T D qd in W."""
        return float(qd @ self.damping_matrix(q) @ qd)

    # -- points ---------------------------------------------------------------------------
    def psi_at(self, i: int, x: float) -> tuple[np.ndarray, np.ndarray]:
        """(psi_a(x) (4,), eta_k'(x) (2,)) of beam i (0-based)."""
        b = self.basis[i]
        return (np.array([1.0, x, b.eta[0](x), b.eta[1](x)]),
                np.array([b.eta[0].deriv()(x), b.eta[1].deriv()(x)]))

    def point(self, q, i: int, x_along: float) -> np.ndarray:
        """Inertial position (x, y) in m of the point x_along of beam i (0-based), eq. (3)."""
        kin = self.kinematics(q, np.zeros(self.n_q))
        psi, _ = self.psi_at(i, x_along)
        return psi @ kin.P[i] + np.array([0.0, self.base_height])

    def point_motion(self, kin: Kinematics, qd, qdd, i: int, x_along: float):
        """(r (2,), v (2,), a (2,), theta, theta_dot) of a beam point; theta = alpha_i + w_i'(x)."""
        psi, dpsi = self.psi_at(i, x_along)
        return self._motion(kin, qd, qdd, i, psi, dpsi)

    def _motion(self, kin, qd, qdd, i, psi, dpsi):
        J = np.tensordot(psi, kin.J[i], 1)  # (2, n_q)
        r = psi @ kin.P[i] + np.array([0.0, self.base_height])
        a = J @ qdd + psi @ kin.a0[i]
        dtheta = self.A[i] + dpsi @ self.E[i]  # d theta / dq (theta linear in q)
        return r, J @ qd, a, float(dtheta @ kin.q), float(dtheta @ qd)

    def tcp(self, q) -> tuple[float, float]:
        """(x_T, y_T) in m: eq. (3) at x = L_N, y including the base height."""
        r = self.point(q, self.n - 1, self.L[-1])
        return float(r[0]), float(r[1])

    def tcp_inclination(self, q) -> float:
        return float(self.A_tip @ q)

    # -- statics and linearisation ----------------------------------------------------------
    def static_residual(self, q) -> np.ndarray:
        """g(q) + K q: the generalised static forces."""
        return self.bias_forces(q, np.zeros(self.n_q))

    def static_equilibrium(self, phi, F_d: float = 0.0, tol: float = 1e-12):
        """(h (N, 2), tau_joint (N,)) holding the pose phi (rad) at rest under gravity (+ F_d)."""
        N = self.n
        phi = np.asarray(phi, dtype=float)
        if phi.shape != (N,):
            raise ConfigError(f"{self.boom.source}: pose has {phi.size} joint angles, boom has {N}")
        hs = self.hs
        h = np.zeros(2 * N)
        Khh = self.K[hs, hs]
        zero = np.zeros(self.n_q)
        for _ in range(50):
            q = np.concatenate([phi, h])
            r = self.bias_forces(q, zero, F_d)[hs]
            # Jacobian: K + d g_h / d h (finite differences, small nonlinearity)
            Jm = Khh.copy()
            eps = 1e-7
            for k in range(2 * N):
                qp = q.copy()
                qp[N + k] += eps
                Jm[:, k] = (self.bias_forces(qp, zero, F_d)[hs] - r) / eps
            step = np.linalg.solve(Jm, -r)
            h = h + step
            if np.max(np.abs(step)) < tol + 1e-10 * np.max(np.abs(h)):
                break
        q = np.concatenate([phi, h])
        tau = self.bias_forces(q, zero, F_d)[:N]
        return h.reshape(2, N).T.copy(), tau

    def static_state(self, phi, F_d: float = 0.0) -> np.ndarray:
        """q of the static equilibrium at pose phi."""
        h, _ = self.static_equilibrium(phi, F_d)
        return self.join(phi, h)

    def stiffness_matrix(self, q, eps: float = 1e-6) -> np.ndarray:
        """Tangent stiffness d(g + K q)/dq at q (central differences), (n_q, n_q)."""
        Kt = np.empty((self.n_q, self.n_q))
        for k in range(self.n_q):
            qp, qm = q.copy(), q.copy()
            qp[k] += eps
            qm[k] -= eps
            Kt[:, k] = (self.static_residual(qp) - self.static_residual(qm)) / (2 * eps)
        return 0.5 * (Kt + Kt.T)

    def modes(self, phi, joint_stiffness=None) -> np.ndarray:
        """Undamped linearised eigenfrequencies in Hz at pose phi (sorted).

        joint_stiffness None: locked joints (only the elastic coordinates move); otherwise (N,)
        rotational stiffness of each joint in N m/rad added on the phi coordinates.
        """
        q0 = self.static_state(phi)
        M = self.mass_matrix(q0)
        Kt = self.stiffness_matrix(q0)
        if joint_stiffness is None:
            hs = self.hs
            M, Kt = M[hs, hs], Kt[hs, hs]
        else:
            Kt = Kt.copy()
            Kt[:self.n, :self.n] += np.diag(np.broadcast_to(np.asarray(joint_stiffness, float), (self.n,)))
        w2 = linalg.eigh(Kt, M, eigvals_only=True)
        return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
