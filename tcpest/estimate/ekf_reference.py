"""filterpy reference of the Kalman pipelines (``implementation = "filterpy"``).

The same model (:mod:`tcpest.estimate.ekf_model`: f, F, Q, h, H) run by filterpy's
``ExtendedKalmanFilter``: its ``predict`` propagates P = F P F^T + Q densely and its ``update``
processes all rows of a sample at once (2 per segment accelerometer, unreduced, with their 2x2
covariance of :func:`~tcpest.estimate.ekf_model.accel_covariance`, plus the kinematic row) with
the Joseph form. The Schmidt-block update, which filterpy does not have,
is the textbook batch consider update written out below. Slow (Python objects per step) and
it keeps every covariance for the smoother: meant to check the compiled loops on short logs.
The only module of tcpest that imports filterpy.
"""
from __future__ import annotations

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from tcpest.conventions import G
from tcpest.estimate.ekf_model import (BoomModel, StepInputs, accel_covariance, measurement,
                                       measurement_jacobian, state_size, step_input,
                                       step_process_noise, transition, transition_jacobian)


class ReferenceEKF(ExtendedKalmanFilter):
    """filterpy's EKF with the transition of the shared model (filterpy's default is linear)."""

    def __init__(self, model: BoomModel, x0, P0):
        d = state_size(model.n_seg, model.height)
        super().__init__(dim_x=d, dim_z=2 * model.n_seg + 1)
        self.model = model
        self.x = np.array(x0, dtype=float)[:, None]
        self.P = np.array(P0, dtype=float)

    def predict_x(self, u=0):
        out = np.empty(self.dim_x)
        transition(self.model, self.x[:, 0], u, out)
        self.x = out[:, None]

    def hx(self, x, valid):
        return measurement(self.model, x[:, 0], valid)[:, None]

    def jacobian(self, x, valid):
        return measurement_jacobian(self.model, x[:, 0], valid)

    def update_schmidt(self, z, R, valid, updated, model=None) -> float:
        """Schmidt-Kalman batch update with the rows of ``model`` (default: the filter's) for the
        segments ``valid``: the states outside ``updated`` are consider states (gain rows zero);
        the Joseph form keeps P the covariance of this estimate. Returns the NIS."""
        model = self.model if model is None else model
        H = measurement_jacobian(model, self.x[:, 0], valid)
        y = z[:, None] - measurement(model, self.x[:, 0], valid)[:, None]
        PHt = self.P @ H.T
        SI = np.linalg.inv(H @ PHt + R)
        K = PHt @ SI
        K[~updated] = 0.0
        I_KH = np.eye(self.dim_x) - K @ H
        self.x = self.x + K @ y
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T
        return (y.T @ SI @ y).item()


def _schmidt_update(ekf: ReferenceEKF, z, R, valid) -> float:
    """Accelerometer rows -> (theta, b) only, then the kinematic row at the updated theta ->
    (y_T, v_T, b_a) only."""
    N = ekf.model.n_seg
    attitude = np.arange(ekf.dim_x) < 2 * N
    nis = 0.0
    if valid.any():
        nis += ekf.update_schmidt(z[:-1], R[:-1, :-1], valid, attitude,
                                  ekf.model._replace(height=False))
    return nis + ekf.update_schmidt(z[-1:], R[-1:, -1:], np.zeros(N, dtype=bool), ~attitude)


def _noise(ekf: ReferenceEKF, inp: StepInputs, k: int, valid):
    """R of the sample's rows (block-diagonal: 2x2 per segment, then R_kin) at the prior, and
    the NIS share of the rows' components along gravity, (u.y)^2 / r_along per segment."""
    model = ekf.model
    theta = ekf.x[:model.n_seg, 0]
    idx = np.flatnonzero(valid)
    R = np.zeros((2 * idx.size + (1 if model.height else 0),) * 2)
    nis_g = 0.0
    for j, i in enumerate(idx):
        R[2 * j:2 * j + 2, 2 * j:2 * j + 2] = accel_covariance(theta[i], inp.r_accel[k, i],
                                                               inp.r_along[k, i])
        along = np.sin(theta[i]) * inp.f_xi[k, i] + np.cos(theta[i]) * inp.f_zeta[k, i] - G
        nis_g += along ** 2 / inp.r_along[k, i]
    if model.height:
        R[-1, -1] = model.r_kin
    return R, nis_g


def _update(ekf: ReferenceEKF, inp: StepInputs, k: int) -> tuple[float, int, float]:
    """The update of sample k: (NIS, rows used, the NIS's share along gravity)."""
    model = ekf.model
    fx, fz = inp.f_xi[k], inp.f_zeta[k]
    valid = np.isfinite(fx) & np.isfinite(fz)
    z = np.column_stack([fx[valid], fz[valid]]).ravel()
    if model.height:
        z = np.append(z, 0.0)
    if z.size == 0:
        return np.nan, 0, np.nan
    R, nis_g = _noise(ekf, inp, k, valid)
    nis_g = nis_g if valid.any() else np.nan
    if model.height and not model.coupled:
        return _schmidt_update(ekf, z, R, valid), z.size, nis_g
    ekf.update(z[:, None], ekf.jacobian, ekf.hx, R=R, args=(valid,), hx_args=(valid,))
    return (ekf.y.T @ ekf.SI @ ekf.y).item(), z.size, nis_g


def run_filter_filterpy(model: BoomModel, inp: StepInputs, x0, P0, store: bool = False) -> dict:
    """The EKF sample by sample on filterpy: x, var (n, d), nis, dof, nis_g (n,) as
    :func:`tcpest.estimate.ekf_fast.run_filter`; with ``store`` also P (n, d, d), x_prior,
    P_prior (prediction of sample k from k - 1; entry 0 the prior) and F (n, d, d), the Jacobian
    of step k -> k + 1."""
    n = inp.f_xi.shape[0]
    d = state_size(model.n_seg, model.height)
    ekf = ReferenceEKF(model, x0, P0)
    out = {"x": np.empty((n, d)), "var": np.empty((n, d)), "nis": np.empty(n), "dof": np.zeros(n),
           "nis_g": np.empty(n)}
    if store:
        out.update(P=np.empty((n, d, d)), x_prior=np.empty((n, d)), P_prior=np.empty((n, d, d)),
                   F=np.zeros((n, d, d)))
        out["x_prior"][0], out["P_prior"][0] = x0, P0
    u, Q = np.zeros(model.n_seg + 4), np.zeros((d, d))
    for k in range(n):
        out["nis"][k], out["dof"][k], out["nis_g"][k] = _update(ekf, inp, k)
        out["x"][k], out["var"][k] = ekf.x[:, 0], np.diag(ekf.P)
        if store:
            out["P"][k] = ekf.P
        if k == n - 1:
            break
        step_input(model, ekf.x[:, 0], inp, k, u)
        F = np.empty((d, d))
        transition_jacobian(model, ekf.x[:, 0], u, F)
        step_process_noise(model, inp, k, Q)
        ekf.F, ekf.Q = F, Q.copy()
        ekf.predict(u=u.copy())
        if store:
            out["F"][k] = F
            out["x_prior"][k + 1], out["P_prior"][k + 1] = ekf.x[:, 0], ekf.P
    return out
