"""The one model of the Kalman pipelines: state, transition, measurements, process noise, EKF step.

State x = (theta_1..N, b_1..N[, y_T, v_T, b_a]): the inclinations and gyro biases of the N
segment IMUs, and with the height block (``ekf``, ``ekf_rts``) the TCP height, its vertical
velocity and the TCP accelerometer's bias. ``ekf_attitude`` runs the model without the height
block, where the segments' filters are independent (P stays block-diagonal).

* Transition, eq. (26): theta_i += T (omega_i - b_i) with the gyro rate held first-order over
  the step ((omega_k + omega_k+1) / 2); y_T, v_T integrate a_y - b_a exactly for a_y of eq. (32)
  linear between the samples (TCP specific force at both ends, rotated by theta_N).
* Measurements: the 2-axis specific force g (sin theta_i, cos theta_i) of each segment (the
  nonlinear form of eq. 25), covariance R = r I + (r_along - r) u u^T with u = (sin theta_i,
  cos theta_i) at the linearisation point (:func:`accel_covariance`), and the
  pseudo-measurement 0 = y_T - y_kin(theta) of eq. (22).
* One EKF step: :func:`predict` (x <- f(x, u), P <- F P F^T + Q) and :func:`update`, which
  processes the rows one scalar at a time (exact for rows with independent noise; a row is
  linearised where the batch update would linearise it, see :func:`update`).

Every implementation calls these functions: the compiled loops of
:mod:`tcpest.estimate.ekf_fast`, the smoother of :mod:`tcpest.estimate.rts` and the filterpy
reference of :mod:`tcpest.estimate.ekf_reference`. They are compiled with numba
(:mod:`tcpest.estimate.jit`) and callable from Python as well.
"""
from __future__ import annotations

from math import cos, isfinite, sin, sqrt
from typing import NamedTuple

import numpy as np

from tcpest.conventions import G, theta_from_specific_force
from tcpest.estimate.ekf_noise import FilterNoise
from tcpest.estimate.jit import jit


class BoomModel(NamedTuple):
    """Constants of the model at one sample period (see :func:`make_model`)."""

    n_seg: int  # N segment IMUs
    height: bool  # with the (y_T, v_T, b_a) block
    coupled: bool  # joint update of all rows; False: Schmidt blocks (theta, b) / (y, v, b_a)
    dt: float  # s
    lengths: np.ndarray  # (N,) m, segment lengths of eq. (22)
    base_height: float  # m, h_0 of eq. (22)
    r_kin: float  # m^2, variance of the kinematic pseudo-measurement
    Q: np.ndarray  # (d, d) process noise of a step with a TCP sample
    Q_tcp_missing: np.ndarray  # (d, d) process noise of a step without one
    q_missing_theta: float  # rad^2 added to theta_i when its gyro sample is missing


class StepInputs(NamedTuple):
    """Per-sample data of a log as the model reads it (see :func:`make_inputs`)."""

    f_xi: np.ndarray  # (n, N) m/s^2, segment specific force (NaN: missing)
    f_zeta: np.ndarray  # (n, N) m/s^2
    r_accel: np.ndarray  # (n, N) (m/s^2)^2, variance of the accelerometer rows across gravity
    r_along: np.ndarray  # (n, N) (m/s^2)^2, their variance along gravity
    rate: np.ndarray  # (n, N) rad/s, gyro rate held over step k -> k + 1 (NaN: missing)
    tcp: np.ndarray  # (n, 4) m/s^2, TCP (f_xi, f_zeta) at both ends of step k ((0, 4) without height)
    tcp_ok: np.ndarray  # (n,) bool, a TCP sample at either end of step k


class Work(NamedTuple):
    """Scratch arrays of one filter (allocated once by :func:`work_arrays`)."""

    u: np.ndarray  # (N + 4,) step input
    xn: np.ndarray  # (d,)
    x_lin: np.ndarray  # (d,) linearisation point of the update
    h: np.ndarray  # (d,) measurement row
    a: np.ndarray  # (d,) P h
    F: np.ndarray  # (d, d)
    Qk: np.ndarray  # (d, d)
    M: np.ndarray  # (d, d)
    M2: np.ndarray  # (d, d)
    cols: np.ndarray  # (d, d) int, nonzero columns per row of F
    cnt: np.ndarray  # (d,) int
    seg_nis: np.ndarray  # (N,) NIS of each segment's accelerometer rows at the last update


def state_size(n_seg: int, height: bool) -> int:
    return 2 * n_seg + (3 if height else 0)


# ---------------------------------------------------------------------------------------------
# Building the model and its inputs (numpy)


def process_noise(noise: FilterNoise, n_seg: int, height: bool,
                  var_acc: float | None = None) -> np.ndarray:
    """Q: gyro white noise on theta, bias random walks, and on (y_T, v_T) white acceleration
    noise of variance ``var_acc`` integrated over the step (va T^4/4, va T^3/2, va T^2)."""
    d = state_size(n_seg, height)
    dt = noise.dt
    Q = np.zeros((d, d))
    idx = np.arange(n_seg)
    Q[idx, idx] = noise.q_theta
    Q[n_seg + idx, n_seg + idx] = noise.q_bias
    if height:
        iy, iv, iba = 2 * n_seg, 2 * n_seg + 1, 2 * n_seg + 2
        va = noise.var_acc if var_acc is None else var_acc
        Q[iy, iy] = va * dt ** 4 / 4
        Q[iy, iv] = Q[iv, iy] = va * dt ** 3 / 2
        Q[iv, iv] = va * dt ** 2
        Q[iba, iba] = noise.q_ba
    return Q


def make_model(noise: FilterNoise, lengths, base_height: float, height: bool) -> BoomModel:
    """The model of N = len(lengths) segments at the figures of ``noise`` (``noise.coupled``)."""
    L = np.ascontiguousarray(lengths, dtype=float)
    n_seg = L.size
    return BoomModel(n_seg=int(n_seg), height=bool(height), coupled=bool(noise.coupled or not height),
                     dt=float(noise.dt), lengths=L, base_height=float(base_height),
                     r_kin=float(noise.r_kin),
                     Q=process_noise(noise, n_seg, height),
                     Q_tcp_missing=process_noise(noise, n_seg, height, noise.var_acc_missing),
                     q_missing_theta=float(noise.q_missing_theta))


def step_rates(omega):
    """Gyro rate over [t_k, t_k+1]: (omega_k + omega_k+1) / 2; one end NaN: the other; both: NaN.

    omega (n, ...) rad/s; row n - 1 (no step after it) repeats omega_{n-1}.
    """
    om = np.asarray(omega, float)
    nxt = np.concatenate([om[1:], om[-1:]], axis=0)
    out = 0.5 * (om + nxt)
    out = np.where(np.isfinite(om) & ~np.isfinite(nxt), om, out)
    return np.where(~np.isfinite(om) & np.isfinite(nxt), nxt, out)


def step_tcp(tcp_f_xi, tcp_f_zeta):
    """TCP specific force at both ends of each step as (n, 4) (f_xi0, f_zeta0, f_xi1, f_zeta1),
    and ok (n,): a missing end takes the other end's value; ok is False when both are missing."""
    fx0, fz0 = np.asarray(tcp_f_xi, float), np.asarray(tcp_f_zeta, float)
    fx1, fz1 = np.append(fx0[1:], fx0[-1]), np.append(fz0[1:], fz0[-1])
    ok0 = np.isfinite(fx0) & np.isfinite(fz0)
    ok1 = np.isfinite(fx1) & np.isfinite(fz1)
    fx0, fz0 = np.where(ok0, fx0, fx1), np.where(ok0, fz0, fz1)
    fx1, fz1 = np.where(ok1, fx1, fx0), np.where(ok1, fz1, fz0)
    return np.column_stack([fx0, fz0, fx1, fz1]), ok0 | ok1


def make_inputs(noise: FilterNoise, f_xi, f_zeta, omega, tcp_f_xi=None, tcp_f_zeta=None) -> StepInputs:
    """Per-sample model inputs from the log's arrays (n, N); TCP arrays for the height block."""
    f_xi, f_zeta = (np.ascontiguousarray(a, dtype=float) for a in (f_xi, f_zeta))
    r = np.column_stack([noise.r_accel(f_xi[:, i], f_zeta[:, i], i) for i in range(f_xi.shape[1])])
    r_along = np.column_stack([noise.r_along(f_xi[:, i], f_zeta[:, i], i)
                               for i in range(f_xi.shape[1])])
    if tcp_f_xi is None:
        tcp, tcp_ok = np.zeros((0, 4)), np.zeros(0, dtype=bool)
    else:
        tcp, tcp_ok = step_tcp(tcp_f_xi, tcp_f_zeta)
    return StepInputs(f_xi=f_xi, f_zeta=f_zeta, r_accel=np.ascontiguousarray(r),
                      r_along=np.ascontiguousarray(r_along),
                      rate=np.ascontiguousarray(step_rates(omega)), tcp=np.ascontiguousarray(tcp),
                      tcp_ok=np.ascontiguousarray(tcp_ok))


def first_theta(f_xi, f_zeta) -> float:
    """Eq. (25) at the first sample with both axes present (0 without any)."""
    ok = np.flatnonzero(np.isfinite(f_xi) & np.isfinite(f_zeta))
    return 0.0 if ok.size == 0 else float(theta_from_specific_force(f_xi[ok[0]], f_zeta[ok[0]]))


def initial_state(model: BoomModel, noise: FilterNoise, inp: StepInputs, bias0=None):
    """x0 (theta from eq. 25 at the first valid sample, the gyro biases ``bias0`` (N,) rad/s or
    0, y_T = y_kin, the rest 0) and diagonal P0."""
    N = model.n_seg
    x0 = np.zeros(state_size(N, model.height))
    x0[:N] = [first_theta(inp.f_xi[:, i], inp.f_zeta[:, i]) for i in range(N)]
    if bias0 is not None:
        x0[N:2 * N] = bias0
    p0 = [np.full(N, noise.p0_theta), np.full(N, noise.p0_bias)]
    if model.height:
        x0[2 * N] = kinematic_height(x0[:N], model.lengths, model.base_height, np.empty(N))
        p0.append([noise.p0_y, noise.p0_v, noise.p0_ba])
    return x0, np.diag(np.concatenate(p0))


def work_arrays(model: BoomModel | None = None, d: int | None = None) -> Work:
    """Scratch arrays for ``model`` (or for a d-state smoother without a model)."""
    n_seg = model.n_seg if model is not None else 1
    d = state_size(model.n_seg, model.height) if model is not None else d
    return Work(u=np.zeros(n_seg + 4), xn=np.zeros(d), x_lin=np.zeros(d), h=np.zeros(d),
                a=np.zeros(d), F=np.zeros((d, d)), Qk=np.zeros((d, d)), M=np.zeros((d, d)),
                M2=np.zeros((d, d)), cols=np.zeros((d, d), dtype=np.int64),
                cnt=np.zeros(d, dtype=np.int64), seg_nis=np.zeros(n_seg))


# ---------------------------------------------------------------------------------------------
# Small array helpers (explicit loops: cheaper than slice assignment for these tiny arrays)


@jit(inline=True)
def fill(a, v):
    """a[:] <- v (1-D)."""
    for i in range(a.shape[0]):
        a[i] = v


@jit(inline=True)
def copy_to(dst, src):
    """dst[:] <- src (1-D)."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@jit(inline=True)
def fill2(a, v):
    """a[:, :] <- v (2-D)."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            a[i, j] = v


@jit(inline=True)
def copy2_to(dst, src):
    """dst[:, :] <- src (2-D)."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = src[i, j]


# ---------------------------------------------------------------------------------------------
# Kinematics and measurements


@jit(inline=True)
def kinematic_height(theta, lengths, base_height, grad):
    """y_kin = h_0 + sum L_i sin theta_i, eq. (22) (rigid body); grad <- d y_kin / d theta_i.

    The filter's kinematic pseudo-measurement: the one place to add an elastic correction.
    """
    y = base_height
    for i in range(lengths.shape[0]):
        y += lengths[i] * sin(theta[i])
        grad[i] = lengths[i] * cos(theta[i])
    return y


@jit
def kinematic_height_series(theta, lengths, base_height):
    """:func:`kinematic_height` of every row of theta (n, N): y_kin (n,), gradients (n, N)."""
    n = theta.shape[0]
    y = np.empty(n)
    grad = np.empty(theta.shape)
    for k in range(n):
        y[k] = kinematic_height(theta[k], lengths, base_height, grad[k])
    return y, grad


@jit(inline=True)
def accel_measurement(theta):
    """Specific force (f_xi, f_zeta) = g (sin theta, cos theta) of a sensor at rest, eq. (25)."""
    return G * sin(theta), G * cos(theta)


@jit(inline=True)
def accel_jacobian(theta):
    """d (f_xi, f_zeta) / d theta of :func:`accel_measurement`."""
    return G * cos(theta), -G * sin(theta)


def accel_covariance(theta, r, r_along):
    """R (2, 2) of one segment's accelerometer rows linearised at theta: r I + (r_along - r)
    u u^T, u = (sin theta, cos theta) the direction of gravity in the sensor frame (of h) and
    normal to H = dh/dtheta, so that r is the variance across gravity and r_along along it."""
    u = np.array([sin(theta), cos(theta)])
    return r * np.eye(2) + (r_along - r) * np.outer(u, u)


@jit(inline=True)
def accel_row(theta, f_xi, f_zeta):
    """The 2-axis accelerometer rows of one segment, linearised at theta, as one angle row.

    Rotate the innovation y onto H/|H| (H = dh/dtheta, 2-vector) and its normal n = u, the
    direction of gravity: in that basis R of :func:`accel_covariance` is diag(r, r_along), so
    the normal part carries no information on the state (it adds n^2 / r_along to the NIS) and
    the part along H is a row on theta with innovation nu = H.y / |H|^2 and variance r / |H|^2.
    Returns (nu, n, |H|^2).
    """
    h0, h1 = accel_measurement(theta)
    j0, j1 = accel_jacobian(theta)
    e0, e1 = f_xi - h0, f_zeta - h1
    hh = j0 * j0 + j1 * j1
    return (j0 * e0 + j1 * e1) / hh, (j0 * e1 - j1 * e0) / sqrt(hh), hh


@jit(inline=True)
def kinematic_row(model, x, h):
    """Pseudo-measurement 0 = y_T - y_kin(theta), eq. (22): h <- its Jacobian (d,), returns the
    innovation y_kin(theta) - y_T."""
    N = model.n_seg
    fill(h, 0.0)
    y_kin = kinematic_height(x[:N], model.lengths, model.base_height, h[:N])
    for i in range(N):
        h[i] = -h[i]
    h[2 * N] = 1.0
    return y_kin - x[2 * N]


@jit
def measurement(model, x, valid):
    """h(x): g (sin theta_i, cos theta_i) of the segments with ``valid`` samples, then (with the
    height block) y_T - y_kin(theta)."""
    N = model.n_seg
    m = 0
    for i in range(N):
        m += 1 if valid[i] else 0
    z = np.zeros(2 * m + (1 if model.height else 0))
    j = 0
    for i in range(N):
        if valid[i]:
            z[2 * j], z[2 * j + 1] = accel_measurement(x[i])
            j += 1
    if model.height:
        z[2 * m] = -kinematic_row(model, x, np.zeros(x.shape[0]))
    return z


@jit
def measurement_jacobian(model, x, valid):
    """H = dh/dx of :func:`measurement` (rows in the same order)."""
    N = model.n_seg
    m = 0
    for i in range(N):
        m += 1 if valid[i] else 0
    H = np.zeros((2 * m + (1 if model.height else 0), x.shape[0]))
    j = 0
    for i in range(N):
        if valid[i]:
            H[2 * j, i], H[2 * j + 1, i] = accel_jacobian(x[i])
            j += 1
    if model.height:
        kinematic_row(model, x, H[2 * m])
    return H


# ---------------------------------------------------------------------------------------------
# Transition


@jit(inline=True)
def tcp_vertical_accel(theta, f_xi, f_zeta):
    """a_y = f_xi sin theta + f_zeta cos theta - g of eq. (32) and d a_y / d theta."""
    s, c = sin(theta), cos(theta)
    return f_xi * s + f_zeta * c - G, f_xi * c - f_zeta * s


@jit(inline=True)
def step_input(model, x, inp, k, u):
    """u <- the input of step k -> k + 1: the held gyro rates (a missing one: the current bias
    estimate, so theta is held) and the TCP specific force at both ends (missing: g (sin, cos)
    theta_N, so a_y = 0)."""
    N = model.n_seg
    for i in range(N):
        r = inp.rate[k, i]
        u[i] = r if isfinite(r) else x[N + i]
    if model.height:
        if inp.tcp_ok[k]:
            for j in range(4):
                u[N + j] = inp.tcp[k, j]
        else:
            s, c = accel_measurement(x[N - 1])
            u[N], u[N + 1], u[N + 2], u[N + 3] = s, c, s, c


@jit(inline=True)
def transition(model, x, u, out):
    """out <- f(x, u): theta_i += T (rate_i - b_i), eq. (26); y += T v + T^2 (2 a_0 + a_1) / 6
    - T^2 b_a / 2; v += T (a_0 + a_1) / 2 - T b_a (exact for a_y linear over the step)."""
    N, dt = model.n_seg, model.dt
    for i in range(N):
        out[i] = x[i] + dt * (u[i] - x[N + i])
        out[N + i] = x[N + i]
    if model.height:
        a0, _ = tcp_vertical_accel(x[N - 1], u[N], u[N + 1])
        a1, _ = tcp_vertical_accel(x[N - 1], u[N + 2], u[N + 3])
        iy = 2 * N
        y, v, ba = x[iy], x[iy + 1], x[iy + 2]
        out[iy] = y + dt * v + dt * dt * (2.0 * a0 + a1) / 6.0 - 0.5 * dt * dt * ba
        out[iy + 1] = v + 0.5 * dt * (a0 + a1) - dt * ba
        out[iy + 2] = ba


@jit(inline=True)
def transition_jacobian(model, x, u, F):
    """F <- d f / d x of :func:`transition` at (x, u)."""
    N, dt = model.n_seg, model.dt
    d = F.shape[0]
    fill2(F, 0.0)
    for i in range(d):
        F[i, i] = 1.0
    for i in range(N):
        F[i, N + i] = -dt
    if model.height:
        _, d0 = tcp_vertical_accel(x[N - 1], u[N], u[N + 1])
        _, d1 = tcp_vertical_accel(x[N - 1], u[N + 2], u[N + 3])
        iy, iv, iba = 2 * N, 2 * N + 1, 2 * N + 2
        F[iy, iv] = dt
        F[iy, iba] = -0.5 * dt * dt
        F[iv, iba] = -dt
        F[iy, N - 1] = dt * dt * (2.0 * d0 + d1) / 6.0
        F[iv, N - 1] = 0.5 * dt * (d0 + d1)


@jit(inline=True)
def step_process_noise(model, inp, k, Qk):
    """Qk <- Q of step k: without a TCP sample the large acceleration variance, and theta_i of a
    missing gyro sample gets ``q_missing_theta`` more."""
    if model.height and not inp.tcp_ok[k]:
        copy2_to(Qk, model.Q_tcp_missing)
    else:
        copy2_to(Qk, model.Q)
    for i in range(model.n_seg):
        if not isfinite(inp.rate[k, i]):
            Qk[i, i] += model.q_missing_theta


# ---------------------------------------------------------------------------------------------
# The EKF step


@jit(inline=True)
def sparse_rows(F, cols, cnt):
    """cols[i, :cnt[i]] <- the columns of the nonzero entries of row i of F."""
    d = F.shape[0]
    for i in range(d):
        c = 0
        for j in range(d):
            if F[i, j] != 0.0:
                cols[i, c] = j
                c += 1
        cnt[i] = c


@jit(inline=True)
def sparse_matmul(F, cols, cnt, A, out):
    """out <- F A, using the nonzeros of F listed by :func:`sparse_rows` (out is not A)."""
    d = F.shape[0]
    for i in range(d):
        for j in range(A.shape[1]):
            out[i, j] = 0.0
        for c in range(cnt[i]):
            l = cols[i, c]
            f = F[i, l]
            for j in range(A.shape[1]):
                out[i, j] += f * A[l, j]


@jit(inline=True)
def propagate_covariance(P, F, Q, w):
    """P <- F P F^T + Q = F (F P)^T + Q (P symmetric; the upper triangle mirrored, so exactly
    symmetric), using the few nonzeros of F per row; row operations (vectorisable)."""
    d = P.shape[0]
    cols, cnt, FP, G = w.cols, w.cnt, w.M, w.M2
    sparse_rows(F, cols, cnt)
    sparse_matmul(F, cols, cnt, P, FP)
    for i in range(d):
        for j in range(d):
            G[i, j] = FP[j, i]
    sparse_matmul(F, cols, cnt, G, P)
    for i in range(d):
        for j in range(d):
            P[i, j] += Q[i, j]
    for i in range(d):
        for j in range(i):
            P[i, j] = P[j, i]


@jit(inline=True)
def predict(model, x, P, inp, k, w):
    """Prediction k -> k + 1: x <- f(x, u_k), P <- F P F^T + Q_k; F (at the posterior) stays
    in ``w.F``."""
    step_input(model, x, inp, k, w.u)
    transition_jacobian(model, x, w.u, w.F)
    step_process_noise(model, inp, k, w.Qk)
    transition(model, x, w.u, w.xn)
    copy_to(x, w.xn)
    propagate_covariance(P, w.F, w.Qk, w)


@jit(inline=True)
def scalar_update(x, P, h, nu, r, lo, hi, a):
    """Update with one scalar row (Jacobian h, innovation nu, variance r); only the states
    lo..hi-1 are corrected, the others are consider states (Schmidt-Kalman: zero gain rows; the
    Joseph form then subtracts a_i a_j / s where i or j is corrected, a = P h). Returns the
    row's normalised innovation squared nu^2 / s."""
    d = x.shape[0]
    fill(a, 0.0)
    for j in range(d):  # a = P h = sum_j h_j P[j, :] (P symmetric)
        hj = h[j]
        if hj != 0.0:
            for i in range(d):
                a[i] += hj * P[j, i]
    s = r
    for j in range(d):
        s += h[j] * a[j]
    w = nu / s
    inv_s = 1.0 / s
    for i in range(lo, hi):
        x[i] += a[i] * w
    for i in range(d):  # (a_i a_j) / s: the same number for (i, j) and (j, i)
        ai = a[i]
        if lo <= i < hi:
            for j in range(d):
                P[i, j] -= ai * a[j] * inv_s
        else:
            for j in range(lo, hi):
                P[i, j] -= ai * a[j] * inv_s
    return nu * w


@jit(inline=True)
def update(model, x, P, inp, k, w):
    """Measurement update at sample k; returns (NIS, rows used (dof), the NIS's share of the
    accelerometer rows' components along gravity (one dof per segment used)).

    The rows are processed one by one, each linearised where the batch EKF update linearises it
    (its innovation corrected by -h.(x - x_lin)): joint mode (``coupled``) every row at the
    prior; Schmidt mode the accelerometer rows at the prior, correcting (theta, b) only, then the
    kinematic row at the updated theta, correcting (y_T, v_T, b_a) only. Accelerometer rows with
    a NaN axis are skipped. ``w.seg_nis`` gets each segment's share of the NIS (NaN: skipped).
    """
    N = model.n_seg
    d = x.shape[0]
    x_lin, h = w.x_lin, w.h
    copy_to(x_lin, x)
    hi = 2 * N if (model.height and not model.coupled) else d
    nis = 0.0
    nis_g = 0.0
    dof = 0
    for i in range(N):
        fx, fz = inp.f_xi[k, i], inp.f_zeta[k, i]
        if not (isfinite(fx) and isfinite(fz)):
            w.seg_nis[i] = np.nan
            continue
        nu, nrm, hh = accel_row(x_lin[i], fx, fz)
        r = inp.r_accel[k, i]
        fill(h, 0.0)
        h[i] = 1.0
        e_g = nrm * nrm / inp.r_along[k, i]
        e = e_g + scalar_update(x, P, h, nu - (x[i] - x_lin[i]), r / hh, 0, hi, w.a)
        w.seg_nis[i] = e
        nis += e
        nis_g += e_g
        dof += 2
    if model.height:
        if not model.coupled:
            copy_to(x_lin, x)
        nu = kinematic_row(model, x_lin, h)
        for j in range(d):
            nu -= h[j] * (x[j] - x_lin[j])
        nis += scalar_update(x, P, h, nu, model.r_kin, 0 if model.coupled else 2 * N, d, w.a)
        dof += 1
    return nis, dof, nis_g
