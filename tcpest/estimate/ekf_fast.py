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
    """Whole-boom EKF, equal to ``boom_ekf_filterpy`` (same outputs; with ``store`` the
    prediction covariances are not kept but rebuilt by :func:`rts_smoother_fast` from P, fy,
    fv and the per-step process-noise flags ``q_tcp_missing``, ``q_gyro_missing``).

    Per segment, with u = (sin theta, cos theta): the angle innovation is h.y / g^2 =
    (cos theta f_xi - sin theta f_zeta) / g and the part of y orthogonal to h is u.f - g.
    Schmidt mode (default): the N angle rows update (theta, b) only (the (y, v, b_a) block of P
    unchanged, Joseph form with zero gain rows), then the kinematic row at the updated theta
    updates (y, v, b_a) only. Coupled mode: one (N + 1)-row update of all states.
    """
    f_xi, f_zeta, omega = (np.asarray(a, float) for a in (f_xi, f_zeta, omega))
    if not noise.coupled and not store:
        return _schmidt_scalar(f_xi, f_zeta, omega, tcp_f_xi, tcp_f_zeta, lengths, base_height, noise)
    n, N = f_xi.shape
    L = np.asarray(lengths, float)
    negL = -L
    d = 2 * N + 3
    na = 2 * N  # attitude states (theta, b) come first
    iy, iv, iba = 2 * N, 2 * N + 1, 2 * N + 2
    dt = noise.dt
    half_dt2 = 0.5 * dt * dt
    dt2_6 = dt * dt / 6.0
    x0, P0 = boom_initial_state(f_xi, f_zeta, L, base_height, noise)
    x, P = x0.copy(), P0.copy()
    Q = process_noise_boom(noise, N)
    Q_tcp_missing = process_noise_boom(noise, N, noise.var_acc_missing)
    F = transition_jacobian(N, dt, 0.0, 0.0)
    Ft = np.ascontiguousarray(F.T)
    r_kin = noise.r_kin
    coupled = noise.coupled

    # per-sample quantities that need no state, vectorised
    valid = np.isfinite(f_xi) & np.isfinite(f_zeta)
    r_all = np.column_stack([noise.r_accel(f_xi[:, i], f_zeta[:, i], i) for i in range(N)])
    Rang = r_all / (G * G)  # angle-row variances
    Rv_full = np.concatenate([Rang, np.full((n, 1), r_kin)], axis=1) if coupled else None
    fx0, fz0, fx1, fz1, tcp_ok_a = step_tcp(tcp_f_xi, tcp_f_zeta)
    fx0, fz0, fx1, fz1, tcp_ok = fx0.tolist(), fz0.tolist(), fx1.tolist(), fz1.tolist(), tcp_ok_a.tolist()
    rates = step_rates(omega)
    gyro_ok_a = np.isfinite(rates)
    om_ok = gyro_ok_a.all(axis=1).tolist()
    all_valid = valid.all(axis=1).tolist()
    dt_om = dt * np.where(gyro_ok_a, rates, 0.0)
    fxl, fzl, rinvl, Rangl = f_xi.tolist(), f_zeta.tolist(), (1.0 / r_all).tolist(), Rang
    Ll = L.tolist()
    cos, sin = math.cos, math.sin
    rng = range(N)
    inv, dot = _inv, np.dot
    inv_g = 1.0 / G
    diagN1 = (N + 2) * np.arange(N + 1)
    h_kin = np.zeros(d)
    h_kin[iy] = 1.0
    H = np.zeros((N + 1, d))  # coupled mode
    H[np.arange(N), np.arange(N)] = 1.0
    H[N, iy] = 1.0
    FP = np.empty((d, d))

    X = np.empty((n, d))
    V = np.empty((n, d))
    nis_o = np.empty(n)
    dof = np.full(n, 2 * N + 1.0)
    if store:
        P_post, x_prior = np.empty((n, d, d)), np.empty((n, d))
        fy_o, fv_o = np.zeros(n), np.zeros(n)
        x_prior[0] = x0
    for k in range(n):
        xs = x.tolist()
        cs = [cos(t) for t in xs[:N]]
        ss = [sin(t) for t in xs[:N]]
        fxk, fzk, rik = fxl[k], fzl[k], rinvl[k]
        nu_l = [(fxk[i] * cs[i] - fzk[i] * ss[i]) * inv_g for i in rng]
        if all_valid[k]:
            sel = None
            m = N
            nis_orth = 0.0
            for i in rng:
                o = fxk[i] * ss[i] + fzk[i] * cs[i] - G
                nis_orth += o * o * rik[i]
        else:
            sel = np.flatnonzero(valid[k])
            m = sel.size
            nis_orth = sum((fxk[i] * ss[i] + fzk[i] * cs[i] - G) ** 2 * rik[i] for i in sel.tolist())
        if not coupled:
            # (1) segment accelerometers: m angle rows (a selection of theta) -> (theta, b) only
            nis = nis_orth
            if m:
                # theta_i of different segments stay uncorrelated here (block-diagonal (theta, b)
                # block: the kinematic row leaves it alone), so S is diagonal: no inverse
                if sel is None:
                    A = P[:, :N]
                    Sd = P.diagonal()[:N] + Rangl[k]
                    nu_s = np.array(nu_l)
                else:
                    A = P[:, sel]
                    Sd = A[sel, np.arange(m)] + Rangl[k][sel]
                    nu_s = np.array(nu_l)[sel]
                w = nu_s / Sd
                dx = dot(A, w)
                B = dot(A / Sd, A.T)
                dx[na:] = 0.0
                B[na:, na:] = 0.0
                x = x + dx
                P = P - B
                nis += float(dot(nu_s, w))
            # (2) kinematic pseudo-measurement at the updated theta -> (y, v, b_a) only
            xs = x.tolist()
            h_kin[:N] = [-Ll[i] * cos(xs[i]) for i in rng]
            nu_k = base_height - xs[iy]
            for i in rng:
                nu_k += Ll[i] * sin(xs[i])
            a_vec = dot(P, h_kin)
            inv_s = 1.0 / (float(dot(h_kin, a_vec)) + r_kin)
            ac = a_vec * inv_s
            dx = ac * nu_k
            dx[:na] = 0.0
            x = x + dx
            B = np.multiply.outer(a_vec, ac)
            B[:na, :na] = 0.0
            P -= B
            nis_o[k] = nis + nu_k * nu_k * inv_s
        else:
            # one joint update: m angle rows + the kinematic row at the prior
            y_kin = base_height
            for i in rng:
                y_kin += Ll[i] * ss[i]
            if sel is None:
                Hk = H
                Hk[N, :N] = [-Ll[i] * cs[i] for i in rng]
                nu = np.array(nu_l + [y_kin - xs[iy]])
                Rv = Rv_full[k]
            else:
                Hk = np.zeros((m + 1, d))
                Hk[np.arange(m), sel] = 1.0
                Hk[m, :N] = negL * np.array(cs)
                Hk[m, iy] = 1.0
                nu = np.append(np.array(nu_l)[sel], y_kin - xs[iy])
                Rv = np.append(Rangl[k][sel], r_kin)
            PHt = dot(P, Hk.T)
            S = dot(Hk, PHt)
            S.flat[(m + 2) * np.arange(m + 1) if sel is not None else diagN1] += Rv
            Si = inv(S)
            w = dot(Si, nu)
            x = x + dot(PHt, w)
            P = P - dot(dot(PHt, Si), PHt.T)
            nis_o[k] = nis_orth + float(dot(nu, w))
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
        # prediction k -> k + 1 (first-order hold of the inputs)
        thN = float(x[N - 1])
        sN, cN = sin(thN), cos(thN)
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
            x[:N] += dt_om[k] - dt * x[N:na]
        else:  # a missing rate holds theta and adds process noise
            ok = gyro_ok_a[k]
            x[:N] += np.where(ok, dt_om[k] - dt * x[N:na], 0.0)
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
            x_prior[k + 1] = x
    out = {"x": X, "nis": nis_o, "dof": dof}
    if store:
        out.update(P=P_post, x_prior=x_prior, fy=fy_o, fv=fv_o,
                   q_tcp_missing=~tcp_ok_a, q_gyro_missing=~gyro_ok_a,
                   var=np.diagonal(P_post, axis1=1, axis2=2).copy())
    else:
        out["var"] = V
    return out


def _schmidt_scalar(f_xi, f_zeta, omega, tcp_f_xi, tcp_f_zeta, lengths, base_height,
                    noise: FilterNoise) -> dict:
    """The Schmidt-block whole-boom EKF in plain floats, using its structure.

    With the blocks the (theta_i, b_i) covariance stays block-diagonal per segment (the
    attitude EKFs, 2x2 closed form); what couples is the (y, v, b_a) block Pcc (3x3) and its
    cross-covariance with every (theta_i, b_i) (3 x 2N). Same equations as the matrix loop of
    :func:`boom_ekf_fast` written out, e.g. the prediction
    P_ca' = F_cc P_ca F_aa^T + F_ca P_aa F_aa^T and
    P_cc' = F_cc P_cc F_cc^T + (F_cc u) f^T + f (F_cc u)^T + P_thth,N f f^T + Q_cc
    with u = P(c, theta_N) and f = (d y / d theta_N, d v / d theta_N, 0).
    """
    n, N = f_xi.shape
    Ll = [float(v) for v in lengths]
    dt = noise.dt
    dt2 = dt * dt
    cF = -0.5 * dt2  # F_cc[y, b_a]
    dt2_6 = dt2 / 6.0
    r_kin = noise.r_kin
    q_th = [float(v) for v in noise.q_theta]
    q_b = [float(v) for v in noise.q_bias]
    q_miss = noise.q_missing_theta
    va_ok, va_miss = noise.var_acc, noise.var_acc_missing
    q_ba = noise.q_ba
    x0, P0 = boom_initial_state(f_xi, f_zeta, np.asarray(Ll), base_height, noise)
    th = x0[:N].tolist()
    b = x0[N:2 * N].tolist()
    y, v, ba = float(x0[2 * N]), float(x0[2 * N + 1]), float(x0[2 * N + 2])
    p00 = [float(P0[i, i]) for i in range(N)]
    p01 = [0.0] * N
    p11 = [float(P0[N + i, N + i]) for i in range(N)]
    yy, yv, yb = float(P0[2 * N, 2 * N]), 0.0, 0.0
    vv, vb, bb = float(P0[2 * N + 1, 2 * N + 1]), 0.0, float(P0[2 * N + 2, 2 * N + 2])
    # cross-covariances P(c, theta_i), P(c, b_i) for c = y, v, b_a
    Pyt, Pyb, Pvt, Pvb, Pat, Pab = ([0.0] * N for _ in range(6))

    valid = np.isfinite(f_xi) & np.isfinite(f_zeta)
    r_all = np.column_stack([noise.r_accel(f_xi[:, i], f_zeta[:, i], i) for i in range(N)])
    Rang = (r_all / (G * G)).tolist()
    rinv = (1.0 / r_all).tolist()
    validl = valid.tolist()
    fxl, fzl = f_xi.tolist(), f_zeta.tolist()
    fx0, fz0, fx1, fz1, tcp_ok = (a.tolist() for a in step_tcp(tcp_f_xi, tcp_f_zeta))
    rates = step_rates(omega)
    rate_ok = np.isfinite(rates).tolist()
    ratel = rates.tolist()
    cos, sin = math.cos, math.sin
    inv_g = 1.0 / G
    rng = range(N)
    d = 2 * N + 3
    X = np.empty((n, d))
    V = np.empty((n, d))
    nis_o = np.empty(n)
    dof = np.empty(n)
    Nl = N - 1
    for k in range(n):
        fxk, fzk, vk_ok, Rk, rik = fxl[k], fzl[k], validl[k], Rang[k], rinv[k]
        nis = 0.0
        m = 0
        # (1) accelerometer angle rows -> (theta_i, b_i) only
        for i in rng:
            if not vk_ok[i]:
                continue
            m += 1
            t = th[i]
            s_, c_ = sin(t), cos(t)
            nu = (fxk[i] * c_ - fzk[i] * s_) * inv_g
            o = fxk[i] * s_ + fzk[i] * c_ - G
            a00, a01 = p00[i], p01[i]
            S = a00 + Rk[i]
            w = nu / S
            nis += o * o * rik[i] + nu * w
            th[i] = t + a00 * w
            b[i] += a01 * w
            g0, g1 = a00 / S, a01 / S
            p00[i] = a00 - a00 * g0
            p01[i] = a01 - a00 * g1
            p11[i] -= a01 * g1
            cy, cv, ca = Pyt[i], Pvt[i], Pat[i]
            Pyt[i] = cy - cy * g0
            Pyb[i] -= cy * g1
            Pvt[i] = cv - cv * g0
            Pvb[i] -= cv * g1
            Pat[i] = ca - ca * g0
            Pab[i] -= ca * g1
        # (2) kinematic row at the updated theta -> (y, v, b_a) only
        nu = base_height - y
        ay, av, aa = yy, yv, yb
        h = [0.0] * N
        at = [0.0] * N
        ab = [0.0] * N
        s_k = r_kin + yy
        for i in rng:
            t = th[i]
            nu += Ll[i] * sin(t)
            hi = -Ll[i] * cos(t)
            h[i] = hi
            ay += Pyt[i] * hi
            av += Pvt[i] * hi
            aa += Pat[i] * hi
            at[i] = p00[i] * hi + Pyt[i]
            ab[i] = p01[i] * hi + Pyb[i]
        for i in rng:
            s_k += h[i] * at[i]
        s_k += sum(h[i] * Pyt[i] for i in rng)  # a(y) = sum h_i P(y, theta_i) + yy
        inv_s = 1.0 / s_k
        gy, gv, ga = ay * inv_s, av * inv_s, aa * inv_s
        y += gy * nu
        v += gv * nu
        ba += ga * nu
        yy -= gy * ay
        yv -= gy * av
        yb -= gy * aa
        vv -= gv * av
        vb -= gv * aa
        bb -= ga * aa
        for i in rng:
            ati, abi = at[i], ab[i]
            Pyt[i] -= gy * ati
            Pyb[i] -= gy * abi
            Pvt[i] -= gv * ati
            Pvb[i] -= gv * abi
            Pat[i] -= ga * ati
            Pab[i] -= ga * abi
        nis_o[k] = nis + nu * nu * inv_s
        dof[k] = 2 * m + 1
        X[k] = th + b + [y, v, ba]
        V[k] = p00 + p11 + [yy, vv, bb]
        if k == n - 1:
            break
        # prediction k -> k + 1
        tN = th[Nl]
        sN, cN = sin(tN), cos(tN)
        if tcp_ok[k]:
            a0 = fx0[k] * sN + fz0[k] * cN - G
            a1 = fx1[k] * sN + fz1[k] * cN - G
            d0 = fx0[k] * cN - fz0[k] * sN
            d1 = fx1[k] * cN - fz1[k] * sN
            va = va_ok
        else:
            a0 = a1 = d0 = d1 = 0.0
            va = va_miss
        fy = dt2_6 * (2.0 * d0 + d1)
        fv = 0.5 * dt * (d0 + d1)
        # covariance of (y, v, b_a): uses the posterior P(c, theta_N) and P_thth,N
        uy, uv, ua = Pyt[Nl], Pvt[Nl], Pat[Nl]
        pN00, pN01 = p00[Nl], p01[Nl]
        gyy = yy + dt * yv + cF * yb
        gyv = yv + dt * vv + cF * vb
        gyb = yb + dt * vb + cF * bb
        gvv = vv - dt * vb
        gvb = vb - dt * bb
        wy = uy + dt * uv + cF * ua
        wv = uv - dt * ua
        n_yy = gyy + dt * gyv + cF * gyb + 2.0 * wy * fy + pN00 * fy * fy + va * dt2 * dt2 / 4
        n_yv = gyv - dt * gyb + wy * fv + fy * wv + pN00 * fy * fv + va * dt2 * dt / 2
        n_yb = gyb + fy * ua
        n_vv = gvv - dt * gvb + 2.0 * wv * fv + pN00 * fv * fv + va * dt2
        n_vb = gvb + fv * ua
        bb += q_ba
        yy, yv, yb, vv, vb = n_yy, n_yv, n_yb, n_vv, n_vb
        # cross-covariances: F_cc P_ca F_aa^T + F_ca P_aa F_aa^T
        for i in rng:
            zyt, zvt, zat = Pyt[i] - dt * Pyb[i], Pvt[i] - dt * Pvb[i], Pat[i] - dt * Pab[i]
            zyb, zvb, zab = Pyb[i], Pvb[i], Pab[i]
            Pyt[i] = zyt + dt * zvt + cF * zat
            Pyb[i] = zyb + dt * zvb + cF * zab
            Pvt[i] = zvt - dt * zat
            Pvb[i] = zvb - dt * zab
            Pat[i] = zat
        extra_t = pN00 - dt * pN01
        Pyt[Nl] += fy * extra_t
        Pyb[Nl] += fy * pN01
        Pvt[Nl] += fv * extra_t
        Pvb[Nl] += fv * pN01
        # states
        y, v = y + dt * v + dt2_6 * (2.0 * a0 + a1) + cF * ba, v + 0.5 * dt * (a0 + a1) - dt * ba
        rk, rok = ratel[k], rate_ok[k]
        for i in rng:
            a00, a01, a11 = p00[i], p01[i], p11[i]
            qx = q_th[i]
            if rok[i]:
                th[i] += dt * (rk[i] - b[i])
            else:
                qx += q_miss
            p00[i] = a00 - 2.0 * dt * a01 + dt2 * a11 + qx
            p01[i] = a01 - dt * a11
            p11[i] = a11 + q_b[i]
    return {"x": X, "var": V, "nis": nis_o, "dof": dof}


def rts_smoother_fast(out: dict, noise: FilterNoise, N: int, chunk: int = 20000,
                      block: int = 25) -> tuple[np.ndarray, np.ndarray]:
    """RTS backward pass over ``boom_ekf_fast(..., store=True)``, equal to ``ekf.rts_smoother``;
    returns the smoothed states (n, d) and variances (n, d). Consumes (overwrites) out["P"].

    The predictions P_{k+1|k} = F_k P_k F_k^T + Q_k, the gains C_k = P_k F_k^T P_{k+1|k}^-1 and
    A_k = P_k - C_k P_{k+1|k} C_k^T = P_k - C_k F_k P_k do not depend on the backward recursion
    and are computed batched (chunks of ``chunk`` samples); only
    x_s,k = x_k + C_k (x_s,k+1 - x_{k+1|k}) and P_s,k = A_k + C_k P_s,k+1 C_k^T remain, run
    blocked (below).
    """
    x_post, P_post, x_prior = out["x"], out["P"], out["x_prior"]
    fy, fv = out["fy"], out["fv"]
    n, d = x_post.shape
    iy, iv = 2 * N, 2 * N + 1
    F0 = transition_jacobian(N, noise.dt, 0.0, 0.0)
    Q = process_noise_boom(noise, N)
    dQ_tcp = process_noise_boom(noise, N, noise.var_acc_missing) - Q
    C = np.empty((max(n - 1, 0), d, d))
    for a in range(0, n - 1, chunk):
        b = min(a + chunk, n - 1)
        Pk = P_post[a:b]
        FP = np.matmul(F0, Pk)
        FP[:, iy, :] += fy[a:b, None] * Pk[:, N - 1, :]
        FP[:, iv, :] += fv[a:b, None] * Pk[:, N - 1, :]
        Pp = np.matmul(FP, F0.T)
        Pp[:, :, iy] += fy[a:b, None] * FP[:, :, N - 1]
        Pp[:, :, iv] += fv[a:b, None] * FP[:, :, N - 1]
        Pp += Q
        Pp[out["q_tcp_missing"][a:b]] += dQ_tcp
        kk, ii = np.nonzero(out["q_gyro_missing"][a:b])
        Pp[kk, ii, ii] += noise.q_missing_theta
        Ct = np.linalg.solve(Pp, FP)  # C^T (P_prior symmetric)
        C[a:b] = np.swapaxes(Ct, 1, 2)
        Pk -= np.matmul(C[a:b], FP)  # A_k, in place
    # backward recursions x_k = a_k + C_k x_k+1 and P_k = A_k + C_k P_k+1 C_k^T (affine maps),
    # blocked: inside blocks of ``block`` samples the maps are composed for all blocks at once
    # (alpha, Gamma, Alpha: x_k = alpha_k + Gamma_k x_e, P_k = Alpha_k + Gamma_k P_e Gamma_k^T
    # with e the block end), then a short sequential pass over the block ends, then a batched
    # fill-in. Same result as the plain loop (reassociated sums, ~1e-15).
    xs = np.empty((n, d))
    vs = np.empty((n, d))
    xs[-1] = x_post[-1]
    vs[-1] = P_post[-1].diagonal()
    x_end, P_end = x_post[-1].copy(), P_post[-1].copy()
    c1 = n - 1
    eye = np.eye(d)
    while c1 > 0:
        c0 = max(0, c1 - chunk)
        length = c1 - c0
        nb = -(-length // block)
        pad = nb * block - length
        Cc = np.zeros((nb * block, d, d))
        Cc[pad:] = C[c0:c1]
        Ac = np.zeros((nb * block, d, d))
        Ac[pad:] = P_post[c0:c1]  # A_k
        ac = np.zeros((nb * block, d))
        ac[pad:] = x_post[c0:c1] - np.matmul(C[c0:c1], x_prior[c0 + 1:c1 + 1, :, None])[:, :, 0]
        Cc, Ac, ac = (z.reshape((nb, block) + z.shape[1:]) for z in (Cc, Ac, ac))
        alpha = np.empty((nb, block, d))
        gamma = np.empty((nb, block, d, d))
        big_a = np.empty((nb, block, d, d))
        al, ga, ba = np.zeros((nb, d)), np.broadcast_to(eye, (nb, d, d)), np.zeros((nb, d, d))
        for j in range(block - 1, -1, -1):
            Cj = Cc[:, j]
            al = ac[:, j] + np.matmul(Cj, al[:, :, None])[:, :, 0]
            ga = np.matmul(Cj, ga)
            ba = Ac[:, j] + np.matmul(np.matmul(Cj, ba), np.swapaxes(Cj, 1, 2))
            alpha[:, j], gamma[:, j], big_a[:, j] = al, ga, ba
        x_in = np.empty((nb, d))
        P_in = np.empty((nb, d, d))
        for b in range(nb - 1, -1, -1):  # block ends, sequential
            x_in[b], P_in[b] = x_end, P_end
            g = gamma[b, 0]
            x_end = alpha[b, 0] + g @ x_end
            P_end = big_a[b, 0] + g @ P_end @ g.T
        xc = alpha + np.matmul(gamma, x_in[:, None, :, None])[..., 0]
        GP = np.matmul(gamma, P_in[:, None])
        vc = np.diagonal(big_a, axis1=2, axis2=3) + np.sum(GP * gamma, axis=3)
        xs[c0:c1] = xc.reshape(-1, d)[pad:]
        vs[c0:c1] = vc.reshape(-1, d)[pad:]
        # the next chunk starts from sample c0 (block 0 at position pad)
        g = gamma[0, pad]
        x_end = xs[c0].copy()
        P_end = big_a[0, pad] + g @ P_in[0] @ g.T
        c1 = c0
    return xs, vs
