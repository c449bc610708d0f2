"""The shared EKF model (tcpest.estimate.ekf_model): Jacobians against central differences of the
transition and measurement functions, the measurement model against the sensor physics, the
scalar-row update against the batch formulas, Q against filterpy's white-noise discretisation."""
from __future__ import annotations

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise

from tcpest.conventions import specific_force
from tcpest.estimate import ekf_model as M
from tcpest.estimate.ekf_noise import filter_noise
from tcpest.estimate.ekf_params import EkfParams
from tcpest.estimate.kinematics import rigid_body_tcp

LENGTHS = {1: (9.0,), 3: (10.0, 9.0, 8.0), 4: (9.0, 8.0, 8.0, 7.5), 5: (8.0, 7.0, 7.0, 6.0, 5.0)}


def _model(n_seg, height, coupled=True, dt=0.01):
    noise = filter_noise(EkfParams(coupled=coupled), dt, n_seg)
    return M.make_model(noise, LENGTHS[n_seg], 3.0, height=height)


def _state(rng, model):
    N = model.n_seg
    x = np.concatenate([rng.uniform(-1.2, 1.2, N), rng.normal(0, 0.01, N)])
    if model.height:
        x = np.concatenate([x, [rng.uniform(5, 30), rng.normal(0, 0.5), rng.normal(0, 0.05)]])
    return x


def _input(rng, model):
    return np.concatenate([rng.normal(0, 0.2, model.n_seg), rng.normal([0, 9.81, 0, 9.81], 2.0)])


def _central_jacobian(fun, x, eps=1e-6):
    cols = []
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = eps
        cols.append((fun(x + e) - fun(x - e)) / (2 * eps))
    return np.column_stack(cols)


@pytest.mark.parametrize("n_seg", [1, 3, 4, 5])
@pytest.mark.parametrize("height", [False, True])
def test_transition_jacobian_is_the_derivative_of_the_transition(n_seg, height):
    rng = np.random.default_rng(n_seg + 10 * height)
    model = _model(n_seg, height, dt=0.05)
    for _ in range(5):
        x, u = _state(rng, model), _input(rng, model)

        def f(xx):
            out = np.empty(xx.size)
            M.transition(model, xx, u, out)
            return out

        F = np.empty((x.size, x.size))
        M.transition_jacobian(model, x, u, F)
        np.testing.assert_allclose(F, _central_jacobian(f, x), rtol=0, atol=1e-8)


@pytest.mark.parametrize("n_seg", [1, 4, 5])
@pytest.mark.parametrize("height", [False, True])
def test_measurement_jacobian_is_the_derivative_of_the_measurement(n_seg, height):
    rng = np.random.default_rng(3 + n_seg)
    model = _model(n_seg, height)
    for _ in range(5):
        x = _state(rng, model)
        valid = rng.random(n_seg) < 0.7
        H = M.measurement_jacobian(model, x, valid)
        num = _central_jacobian(lambda xx: M.measurement(model, xx, valid), x)
        assert H.shape == (2 * valid.sum() + height, x.size)
        np.testing.assert_allclose(H, num, rtol=0, atol=1e-7)
        h = np.empty(x.size)
        if height:  # the kinematic row: Jacobian and innovation 0 - (y_T - y_kin)
            nu = M.kinematic_row(model, x, h)
            np.testing.assert_allclose(h, H[-1], atol=0)
            assert nu == pytest.approx(-M.measurement(model, x, valid)[-1], abs=1e-12)


def test_measurements_are_the_sensor_physics():
    """A resting accelerometer at theta reads R(theta)^T g e_y; y_kin is the rigid TCP height."""
    theta = np.linspace(-1.5, 1.5, 31)
    f_xi, f_zeta = specific_force(theta, 0.0, 0.0)
    for t, a, b in zip(theta, f_xi, f_zeta):
        np.testing.assert_allclose(M.accel_measurement(t), (a, b), atol=1e-12)
    rng = np.random.default_rng(0)
    th = rng.uniform(-1, 1, (50, 4))
    y, grad = M.kinematic_height_series(th, np.array(LENGTHS[4]), 3.0)
    np.testing.assert_allclose(y, rigid_body_tcp(th, LENGTHS[4], 3.0)[1], atol=1e-12)
    np.testing.assert_allclose(grad, np.array(LENGTHS[4]) * np.cos(th), atol=1e-12)


@pytest.mark.parametrize("anisotropic", [False, True])
def test_the_accelerometer_row_reduction_equals_the_two_row_update(anisotropic):
    """2 rows g (sin, cos) with noise R = r I + (r_along - r) u u^T (accel_covariance; u along
    gravity): the scalar angle row of accel_row plus n^2 / r_along gives the same x, P and NIS
    as the textbook 2-row update, and the along-gravity share is (u.y)^2 / r_along."""
    rng = np.random.default_rng(1 + anisotropic)
    for _ in range(20):
        d = 4
        A = rng.normal(size=(d, d))
        P = A @ A.T + 0.1 * np.eye(d)
        x = rng.normal(size=d)
        fx, fz = rng.normal([3.0, 9.0], 0.5)
        r = rng.uniform(0.01, 1.0)
        r_along = rng.uniform(0.001, 3.0) if anisotropic else r
        H = np.zeros((2, d))
        H[:, 0] = M.accel_jacobian(x[0])
        y = np.array([fx, fz]) - np.array(M.accel_measurement(x[0]))
        R = M.accel_covariance(x[0], r, r_along)
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        x_ref, P_ref = x + K @ y, P - K @ S @ K.T
        nis_ref = y @ np.linalg.solve(S, y)
        nu, nrm, hh = M.accel_row(x[0], fx, fz)
        h = np.eye(d)[0]
        x1, P1 = x.copy(), P.copy()
        nis_g = nrm * nrm / r_along
        nis = nis_g + M.scalar_update(x1, P1, h, nu, r / hh, 0, d, np.empty(d))
        np.testing.assert_allclose(x1, x_ref, atol=1e-12)
        np.testing.assert_allclose(P1, P_ref, atol=1e-12)
        assert nis == pytest.approx(nis_ref, rel=1e-12)
        u = np.array([np.sin(x[0]), np.cos(x[0])])
        assert nis_g == pytest.approx((u @ y) ** 2 / r_along, rel=1e-12)


def test_accel_covariance_is_r_across_gravity_and_r_along_along_it():
    """Eigenvectors of R: h = g (sin, cos) (the specific force at rest, along gravity;
    eigenvalue r_along) and H = dh/dtheta (normal to it, eigenvalue r)."""
    for theta in np.linspace(-1.5, 1.5, 7):
        R = M.accel_covariance(theta, 0.01, 0.3)
        u = np.array(M.accel_measurement(theta))
        H = np.array(M.accel_jacobian(theta))
        np.testing.assert_allclose(R @ u, 0.3 * u, atol=1e-12)
        np.testing.assert_allclose(R @ H, 0.01 * H, atol=1e-12)
        np.testing.assert_array_equal(R, R.T)


def test_schmidt_scalar_update_is_the_joseph_form_with_zero_gain_rows():
    rng = np.random.default_rng(2)
    d, lo, hi = 7, 4, 7
    A = rng.normal(size=(d, d))
    P = A @ A.T + np.eye(d)
    x, h = rng.normal(size=d), rng.normal(size=d)
    nu, r = 0.3, 0.2
    K = P @ h / (h @ P @ h + r)
    K[:lo] = 0.0
    IKH = np.eye(d) - np.outer(K, h)
    P_ref = IKH @ P @ IKH.T + r * np.outer(K, K)
    x1, P1 = x.copy(), P.copy()
    M.scalar_update(x1, P1, h, nu, r, lo, hi, np.empty(d))
    np.testing.assert_allclose(x1, x + K * nu, atol=1e-12)
    np.testing.assert_allclose(P1, P_ref, atol=1e-12)
    np.testing.assert_array_equal(P1, P1.T)


def test_process_noise_is_white_acceleration_noise_discretised():
    dt, N = 0.01, 4
    noise = filter_noise(EkfParams(), dt, N)
    Q = M.process_noise(noise, N, True)
    iy = 2 * N
    np.testing.assert_allclose(Q[iy:iy + 2, iy:iy + 2],
                               Q_discrete_white_noise(dim=2, dt=dt, var=noise.var_acc), rtol=1e-12)
    np.testing.assert_allclose(np.diag(Q)[:N], noise.q_theta)
    np.testing.assert_allclose(np.diag(Q)[N:2 * N], noise.q_bias)
    assert Q[iy + 2, iy + 2] == noise.q_ba
    assert np.count_nonzero(Q - np.diag(np.diag(Q))) == 2  # only the (y, v) cross terms


def test_covariance_prediction_equals_the_dense_product():
    rng = np.random.default_rng(5)
    model = _model(4, True)
    w = M.work_arrays(model)
    for _ in range(5):
        x, u = _state(rng, model), _input(rng, model)
        A = rng.normal(size=(x.size, x.size))
        P = A @ A.T
        F = np.empty_like(P)
        M.transition_jacobian(model, x, u, F)
        P1 = P.copy()
        M.propagate_covariance(P1, F, model.Q, w)
        np.testing.assert_allclose(P1, F @ P @ F.T + model.Q, rtol=1e-13, atol=1e-13)
        np.testing.assert_array_equal(P1, P1.T)
