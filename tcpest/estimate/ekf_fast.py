"""Fast implementations of the EKFs of :mod:`tcpest.estimate.ekf` (same equations, same outputs).

filterpy's per-step object overhead makes the reference loops slow on hour-long logs. Here:

* attitude EKF: a plain-float loop with the 2x2 closed form. With H = h e_theta^T,
  h = g (cos theta, -sin theta) and R = r I, the 2-axis update equals a scalar update of theta
  with innovation h.y / g^2 and variance r / g^2: K y = P e_theta (h.y) / (r + g^2 P_00),
  P <- P - g^2 P e_theta e_theta^T P / (r + g^2 P_00),
  NIS = |y|^2 / r - P_00 (h.y)^2 / (r (r + g^2 P_00)).
* whole-boom EKF: a numpy loop; the 2N accelerometer rows reduce the same way to N scalar angle
  rows, so one (N + 1)-dimensional update per sample (N angles + the kinematic height) replaces
  filterpy's (2N + 1)-dimensional one; the NIS adds the parts of y orthogonal to h.

Tests compare both against the filterpy classes to 1e-9.
"""
from __future__ import annotations

import math

import numpy as np

try:  # the gufunc behind np.linalg.inv without its per-call Python wrapper (same LAPACK routine)
    from numpy.linalg import _umath_linalg

    def _inv(a):
        return _umath_linalg.inv(a, signature="d->d")
except (ImportError, AttributeError):  # pragma: no cover - other numpy layouts
    _inv = np.linalg.inv

from tcpest.conventions import G
from tcpest.estimate.ekf import (FilterNoise, _first_theta, boom_initial_state, process_noise_boom,
                                 step_rates, step_tcp, transition_jacobian)


def attitude_ekf_fast(f_xi, f_zeta, omega, noise: FilterNoise, i: int) -> dict:
    """Attitude EKF of segment i (0-based), closed-form 2x2; equal to ``attitude_ekf_filterpy``."""
    n = len(f_xi)
    fxs, fzs, oms = (np.asarray(a, float).tolist() for a in (f_xi, f_zeta, step_rates(omega)))
    dt = noise.dt
    q_th, q_b = float(noise.q_theta[i]), float(noise.q_bias[i])
    q_miss = noise.q_missing_theta
    r_f, kappa, deadband = float(noise.r_f[i]), noise.adaptive_gain, noise.adaptive_deadband
    th = _first_theta(np.asarray(f_xi, float), np.asarray(f_zeta, float))
    b = 0.0
    p00, p01, p11 = noise.p0_theta, 0.0, noise.p0_bias
    th_o, b_o, v0_o, v1_o, nis_o = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n, [math.nan] * n
    dof = np.zeros(n)
    g2 = G * G
    sin, cos, sqrt, isfinite = math.sin, math.cos, math.sqrt, math.isfinite
    for k in range(n):
        fx, fz = fxs[k], fzs[k]
        if isfinite(fx) and isfinite(fz):
            dev = abs(sqrt(fx * fx + fz * fz) - G) - deadband
            r = r_f + kappa * dev * dev if dev > 0.0 else r_f
            s, c = sin(th), cos(th)
            e1, e2 = fx - G * s, fz - G * c
            hy = G * (c * e1 - s * e2)
            den = r + g2 * p00
            nis_o[k] = (e1 * e1 + e2 * e2) / r - p00 * hy * hy / (r * den)
            dof[k] = 2
            gain = hy / den
            th += p00 * gain
            b += p01 * gain
            a = g2 / den
            p00, p01, p11 = p00 - a * p00 * p00, p01 - a * p00 * p01, p11 - a * p01 * p01
        th_o[k], b_o[k], v0_o[k], v1_o[k] = th, b, p00, p11
        if k < n - 1:
            w = oms[k]
            if isfinite(w):
                th += dt * (w - b)
                qx = q_th
            else:
                qx = q_th + q_miss
            p00, p01, p11 = p00 - 2.0 * dt * p01 + dt * dt * p11 + qx, p01 - dt * p11, p11 + q_b
    return {"theta": np.array(th_o), "bias": np.array(b_o), "var_theta": np.array(v0_o),
            "var_bias": np.array(v1_o), "nis": np.array(nis_o), "dof": dof}


def boom_ekf_fast(f_xi, f_zeta, omega, tcp_f_xi, tcp_f_zeta, lengths, base_height,
                  noise: FilterNoise, store: bool = False) -> dict:
    """Whole-boom EKF with reduced (N + 1)-dim updates; equal to ``boom_ekf_filterpy``.

    Per segment, with u = (sin theta, cos theta): the angle innovation is h.y / g^2 =
    (cos theta f_xi - sin theta f_zeta) / g and the part orthogonal to h is
    u.f - g, computed together as (f_zeta + i f_xi) exp(-i theta).
    """
    f_xi, f_zeta, omega = (np.asarray(a, float) for a in (f_xi, f_zeta, omega))
    tcp_f_xi, tcp_f_zeta = np.asarray(tcp_f_xi, float), np.asarray(tcp_f_zeta, float)
    n, N = f_xi.shape
    L = np.asarray(lengths, float)
    negL = -L
    d = 2 * N + 3
    iy, iv, iba = 2 * N, 2 * N + 1, 2 * N + 2
    dt = noise.dt
    half_dt2 = 0.5 * dt * dt
    x0, P0 = boom_initial_state(f_xi, f_zeta, L, base_height, noise)
    x, P = x0.copy(), P0.copy()
    Q = process_noise_boom(noise, N)
    Q_tcp_missing = process_noise_boom(noise, N, noise.var_acc_missing)
    F = transition_jacobian(N, dt, 0.0, 0.0)
    Ft = np.ascontiguousarray(F.T)
    dt2_6 = dt * dt / 6.0

    # per-sample quantities that need no state, vectorised
    valid = np.isfinite(f_xi) & np.isfinite(f_zeta)
    r_all = np.column_stack([noise.r_accel(f_xi[:, i], f_zeta[:, i], i) for i in range(N)])
    Rv_all = np.concatenate([r_all / (G * G), np.full((n, 1), noise.r_kin)], axis=1)
    rinv_all = 1.0 / r_all
    fc_all = f_zeta + 1j * f_xi
    fx0, fz0, fx1, fz1, tcp_ok = step_tcp(tcp_f_xi, tcp_f_zeta)
    fx0, fz0, fx1, fz1, tcp_ok = fx0.tolist(), fz0.tolist(), fx1.tolist(), fz1.tolist(), tcp_ok.tolist()
    rates = step_rates(omega)
    om_ok = np.isfinite(rates).all(axis=1).tolist()
    all_valid = valid.all(axis=1).tolist()
    dt_om = dt * rates

    H = np.zeros((N + 1, d))
    H[np.arange(N), np.arange(N)] = 1.0
    H[N, iy] = 1.0
    Ht = np.zeros((d, N + 1))
    PHt = np.empty((d, N + 1))
    S = np.empty((N + 1, N + 1))
    K = np.empty((d, N + 1))
    KPH = np.empty((d, d))
    FP = np.empty((d, d))
    nu = np.empty(N + 1)
    diag_S = (N + 2) * np.arange(N + 1)  # flat indices of the diagonal of S
    inv, dot = _inv, np.dot
    consider = not noise.coupled
    seg_all = np.arange(N)
    h_kin = np.zeros(d)
    h_kin[iy] = 1.0
    inv_g = 1.0 / G

    X = np.empty((n, d))
    V = np.empty((n, d))
    nis_o = np.empty(n)
    dof = np.full(n, 2 * N + 1.0)
    if store:
        P_post, x_prior, P_prior = np.empty((n, d, d)), np.empty((n, d)), np.empty((n, d, d))
        fy_o, fv_o = np.zeros(n), np.zeros(n)
        x_prior[0], P_prior[0] = x0, P0
    fxl, fzl, rinvl = f_xi.tolist(), f_zeta.tolist(), rinv_all.tolist()
    Ll = L.tolist()
    cos, sin = math.cos, math.sin
    rng = range(N)
    for k in range(n):
        xs = x.tolist()
        cs = [cos(t) for t in xs[:N]]
        ss = [sin(t) for t in xs[:N]]
        fxk, fzk, rik = fxl[k], fzl[k], rinvl[k]
        nl = [(fxk[i] * cs[i] - fzk[i] * ss[i]) * inv_g for i in rng]
        y_kin = base_height
        nis_orth = 0.0
        for i in rng:
            y_kin += Ll[i] * ss[i]
            if all_valid[k]:
                o = fxk[i] * ss[i] + fzk[i] * cs[i] - G
                nis_orth += o * o * rik[i]
        nl.append(y_kin - xs[iy])
        nu[:] = nl
        if consider:
            # Schmidt blocks: segment accelerometers (N angle rows, a selection of theta) correct
            # (theta, b) only, then y_kin at the updated theta corrects (y, v, b_a) only
            if all_valid[k]:
                sel = seg_all
                nu_s = nu[:N]
                Rs = Rv_all[k][:N]
                m = N
            else:
                sel = np.flatnonzero(valid[k])
                nu_s = nu[sel]
                Rs = Rv_all[k][sel]
                m = sel.size
                nis_orth = float(np.sum(((np.array(fxk) * np.array(ss) + np.array(fzk) * np.array(cs)
                                          - G) ** 2 * np.array(rik))[sel])) if m else 0.0
            if m:
                PHs = P[:, sel]
                Ss = PHs[sel, :]
                Ss[np.diag_indices(m)] += Rs
                Sis = inv(Ss)
                w = dot(Sis, nu_s)
                dx = dot(PHs, w)
                dx[2 * N:] = 0.0  # (y, v, b_a) are consider states of this update
                x = x + dx
                B = dot(dot(PHs, Sis), PHs.T)
                B[2 * N:, 2 * N:] = 0.0  # Joseph form with zero gain rows: that block unchanged
                P -= B
                nis_seg = nis_orth + float(dot(nu_s, w))
            else:
                nis_seg = 0.0
            # kinematic pseudo-measurement at the updated theta, theta/b as consider states
            th = x[:N]
            hk = h_kin
            hk[:N] = negL * np.cos(th)
            nu_k = base_height + float(dot(L, np.sin(th))) - float(x[iy])
            a_vec = dot(P, hk)
            s_k = float(dot(hk, a_vec)) + noise.r_kin
            dx = a_vec * (nu_k / s_k)
            dx[:2 * N] = 0.0  # (theta, b) are consider states of this update
            x = x + dx
            B = np.outer(a_vec, a_vec / s_k)
            B[:2 * N, :2 * N] = 0.0
            P -= B
            nis_o[k] = nis_seg + nu_k * nu_k / s_k
            dof[k] = 2 * m + 1
        elif all_valid[k]:
            H[N, :N] = [-Ll[i] * cs[i] for i in rng]
            dot(P, H.T, out=PHt)
            dot(H, PHt, out=S)
            S.flat[diag_S] += Rv_all[k]
            Si = inv(S)
            w = dot(Si, nu)
            x = x + dot(PHt, w)
            dot(PHt, Si, out=K)
            dot(K, PHt.T, out=KPH)
            P -= KPH
            nis_o[k] = nis_orth + float(dot(nu, w))
        else:
            seg = np.flatnonzero(valid[k])
            m = seg.size
            Hs = np.zeros((m + 1, d))
            Hs[np.arange(m), seg] = 1.0
            c = np.array(cs)
            orth = np.array(fxk) * np.array(ss) + np.array(fzk) * c - G
            Hs[-1, :N] = negL * c
            Hs[-1, iy] = 1.0
            nus = np.append(nu[seg], nu[N])
            PHs = P @ Hs.T
            Ss = Hs @ PHs
            Ss[np.diag_indices_from(Ss)] += np.append(Rv_all[k][seg], noise.r_kin)
            Sis = inv(Ss)
            Ks = PHs @ Sis
            x = x + Ks @ nus
            P = P - Ks @ PHs.T
            nis_o[k] = float(np.sum(orth[seg] ** 2 * rinv_all[k][seg])) + float(nus @ Sis @ nus)
            dof[k] = 2 * m + 1
        if k % 64 == 0:
            P = 0.5 * (P + P.T)
        X[k] = x
        if store:
            P_post[k] = P
        else:
            V[k] = P.diagonal()
        if k == n - 1:
            break
        # prediction k -> k + 1
        thN = float(x[N - 1])
        sN, cN = math.sin(thN), math.cos(thN)
        if tcp_ok[k]:
            a0 = fx0[k] * sN + fz0[k] * cN - G
            a1 = fx1[k] * sN + fz1[k] * cN - G
            d0 = fx0[k] * cN - fz0[k] * sN
            d1 = fx1[k] * cN - fz1[k] * sN
            Qk = Q
        else:  # no TCP sample: a_y = 0 with a large acceleration uncertainty
            a0 = a1 = d0 = d1 = 0.0
            Qk = Q_tcp_missing
        yk, vk, bak = float(x[iy]), float(x[iv]), float(x[iba])
        if om_ok[k]:
            x[:N] += dt_om[k] - dt * x[N:2 * N]
        else:
            ok = np.isfinite(rates[k])
            x[:N][ok] += dt * (rates[k][ok] - x[N:2 * N][ok])
            Qk = Qk.copy()
            bad = np.flatnonzero(~ok)
            Qk[bad, bad] += noise.q_missing_theta
        x[iy] = yk + dt * vk + dt2_6 * (2.0 * a0 + a1) - half_dt2 * bak
        x[iv] = vk + 0.5 * dt * (a0 + a1) - dt * bak
        fy = dt2_6 * (2.0 * d0 + d1)
        fv = 0.5 * dt * (d0 + d1)
        F[iy, N - 1] = Ft[N - 1, iy] = fy
        F[iv, N - 1] = Ft[N - 1, iv] = fv
        dot(F, P, out=FP)
        P = dot(FP, Ft)
        P += Qk
        if store:
            fy_o[k], fv_o[k] = fy, fv
            x_prior[k + 1], P_prior[k + 1] = x, P
    out = {"x": X, "nis": nis_o, "dof": dof}
    if store:
        out.update(P=P_post, x_prior=x_prior, P_prior=P_prior, fy=fy_o, fv=fv_o,
                   var=np.diagonal(P_post, axis1=1, axis2=2))
    else:
        out["var"] = V
    return out


def rts_smoother_fast(x_post, P_post, x_prior, P_prior, N: int, dt: float, fy, fv,
                      chunk: int = 20000) -> tuple[np.ndarray, np.ndarray]:
    """RTS backward pass of the whole-boom EKF, equal to ``ekf.rts_smoother``; returns the
    smoothed states (n, d) and variances (n, d).

    The smoother gains C_k = P_k F_k^T P_{k+1|k}^-1 do not depend on the backward recursion, so
    they are computed batched; so is A_k = P_k - C_k P_{k+1|k} C_k^T = P_k - (C_k F_k P_k)^T.
    Only x_s,k = x_k + C_k (x_s,k+1 - x_{k+1|k}) and P_s,k = A_k + C_k P_s,k+1 C_k^T loop.
    Overwrites P_post with A.
    """
    n, d = x_post.shape
    iy, iv = 2 * N, 2 * N + 1
    F0 = transition_jacobian(N, dt, 0.0, 0.0)
    fy, fv = np.asarray(fy, float), np.asarray(fv, float)
    C = np.empty((max(n - 1, 0), d, d))
    for a in range(0, n - 1, chunk):
        b = min(a + chunk, n - 1)
        Pk = P_post[a:b]
        FP = np.matmul(F0, Pk)
        FP[:, iy, :] += fy[a:b, None] * Pk[:, N - 1, :]
        FP[:, iv, :] += fv[a:b, None] * Pk[:, N - 1, :]
        Ct = np.linalg.solve(P_prior[a + 1:b + 1], FP)  # C^T (P_prior symmetric)
        C[a:b] = np.swapaxes(Ct, 1, 2)
        Pk -= np.swapaxes(np.matmul(C[a:b], FP), 1, 2)  # A_k, in place
    xs = np.empty((n, d))
    vs = np.empty((n, d))
    xs[-1] = x_post[-1]
    Ps = np.array(P_post[-1], copy=True)
    vs[-1] = np.diagonal(Ps)
    dot = np.dot
    CP = np.empty((d, d))
    for k in range(n - 2, -1, -1):
        Ck = C[k]
        xs[k] = x_post[k] + dot(Ck, xs[k + 1] - x_prior[k + 1])
        dot(Ck, Ps, out=CP)
        Ps = dot(CP, Ck.T)
        Ps += P_post[k]
        vs[k] = Ps.diagonal()
    return xs, vs
