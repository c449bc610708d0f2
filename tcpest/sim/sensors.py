"""IMU and strain-gauge models of the simulated boom (paper section 4).

Segment IMU i sits at x = boom.imu_fraction(i) L_i on beam i, the TCP IMU at x = L_N. The sensor
inclination is theta = alpha_i + w_i'(x) (frame angle plus local bending slope, linear in q), the
gyro gives d theta/dt, the accelerometer the specific force
``tcpest.conventions.specific_force(theta + delta, r_ddot)`` with r_ddot of the mounting point
from the equations of motion (not differenced positions) and delta the IMU's mounting offset
(``[sim.sensors].mounting_offsets_deg``, ``tcp_mounting_offset_deg``; default 0): the IMU frame
rotated by delta about the boom-plane normal, so theta_a = theta + delta at rest while the gyro
and the truth (``true_theta{i}``, the segment's tangent) are unchanged. Measurement = ideal value + constant bias +
white noise, then the optional first-order accelerometer low pass (the sensor's vibration filter,
so it also filters the noise). Strain gauge i gives the root curvature w_i'' (1/m) at x = 0 (beam
1: at the support x_m) plus white noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcpest.conventions import specific_force
from tcpest.sim.params import SensorParams, check_accel_lowpass


@dataclass
class SensorFrame:
    """Ideal sensor values of one state. Index N (last) of the IMU arrays is the TCP IMU."""

    theta: np.ndarray  # (N+1,) rad, true inclination of each IMU
    omega: np.ndarray  # (N+1,) rad/s
    f_xi: np.ndarray  # (N+1,) m/s^2
    f_zeta: np.ndarray  # (N+1,) m/s^2
    position: np.ndarray  # (N+1, 2) m, the last row is the TCP (x_T, y_T)
    accel: np.ndarray  # (N+1, 2) m/s^2, r_ddot of the mounting points
    strain: np.ndarray  # (N,) 1/m, root curvatures


class SensorGeometry:
    """Constant maps from the model state to the ideal sensor values."""

    def __init__(self, model, fractions=None, offsets_deg=None):
        N = model.n
        boom = model.boom
        frac = [boom.imu_fraction(i + 1) for i in range(N)] if fractions is None else list(fractions)
        #: (N+1,) rad, mounting offset of each IMU frame (the last one the TCP IMU)
        self.offset = np.radians(mounting_offsets(model.params.sensors, N) if offsets_deg is None
                                 else np.asarray(offsets_deg, float))
        self.beam = np.array(list(range(N)) + [N - 1])
        self.x = np.array([frac[i] * model.L[i] for i in range(N)] + [model.L[-1]])
        psi, dpsi = zip(*(model.psi_at(int(i), float(x)) for i, x in zip(self.beam, self.x)))
        self.psi = np.array(psi)  # (N+1, 4)
        self.theta_map = np.array([model.A[i] + d @ model.E[i] for i, d in zip(self.beam, dpsi)])
        self.strain_map = np.zeros((N, model.n_q))
        for i in range(N):
            for k in range(2):
                self.strain_map[i, model.h_index(i, k)] = model.kappa_root[i, k]
        self.model = model
        # constant maps of the model's features: [positions; J of the points] = C_fJ f,
        # (dJ/dt) qd of the points = C_a g (psi applied to the maps of P_ia, J_ia, a0_ia)
        S, n_q = self.beam.size, model.n_q
        CP = np.einsum("sa,saxk->sxk", self.psi, model._CP.reshape(N, 4, 2, -1)[self.beam])
        CJ = np.einsum("sa,saxk->sxk", self.psi, model._CJ.reshape(N, 4, 2 * n_q, -1)[self.beam])
        Ca = np.einsum("sa,saxk->sxk", self.psi, model._Ca.reshape(N, 4, 2, -1)[self.beam])
        self._C_fJ = np.concatenate([CP.reshape(2 * S, -1), CJ.reshape(2 * S * n_q, -1)])
        self._C_a = Ca.reshape(2 * S, -1)
        self._base = np.tile([0.0, model.base_height], S)

    def frame(self, q, qd, qdd) -> SensorFrame:
        """Ideal sensor values at one state (q, qd) with generalised accelerations qdd."""
        S = self.beam.size
        f, g = self.model.features(q, qd)
        y = self._C_fJ @ f
        pos = (y[:2 * S] + self._base).reshape(S, 2)
        acc = (y[2 * S:].reshape(2 * S, -1) @ qdd + self._C_a @ g).reshape(S, 2)
        theta = self.theta_map @ q
        f_xi, f_zeta = specific_force(theta + self.offset, acc[:, 0], acc[:, 1])
        return SensorFrame(theta, self.theta_map @ qd, f_xi, f_zeta, pos, acc, self.strain_map @ q)


def mounting_offsets(sensors: SensorParams, n: int) -> np.ndarray:
    """(n+1,) deg: the mounting offsets of the n segment IMUs and the TCP IMU."""
    seg = sensors.mounting_offsets_deg
    seg = np.zeros(n) if seg is None else np.asarray(seg, float)
    return np.append(seg, sensors.tcp_mounting_offset_deg)


class SensorNoise:
    """Seeded biases, white noise and accelerometer low pass, applied sample by sample."""

    def __init__(self, n_imu: int, n_strain: int, params: SensorParams, seed: int):
        check_accel_lowpass(params, "[sim.sensors].accel_lowpass =")
        p = self.params = params
        rng = np.random.default_rng(seed)
        self.rng = rng
        self.gyro_bias = rng.normal(0.0, 1.0, n_imu) * p.gyro_bias
        bias = rng.normal(0.0, 1.0, (2, n_imu))
        scale = np.full(n_imu, p.accel_bias)
        scale[-1] = p.tcp_accel_bias
        self.accel_bias = bias * scale  # (2, n_imu): xi, zeta
        self.n_imu, self.n_strain = n_imu, n_strain
        dt = 1.0 / p.fs
        self.lp = None if not p.accel_lowpass else 1.0 - np.exp(-2 * np.pi * p.accel_lowpass * dt)
        self._state = None

    def apply(self, fr: SensorFrame):
        """Measured (f_xi, f_zeta, omega) of all IMUs (N+1,) and strain (N,)."""
        p, rng, n = self.params, self.rng, self.n_imu
        noise = rng.standard_normal(3 * n + self.n_strain)
        f = (np.concatenate((fr.f_xi, fr.f_zeta)).reshape(2, n) + self.accel_bias
             + p.noise_f * noise[:2 * n].reshape(2, n))
        if self.lp is not None:
            if self._state is None:
                self._state = f.copy()
            self._state = self._state + self.lp * (f - self._state)
            f = self._state.copy()
        omega = fr.omega + self.gyro_bias + p.noise_omega * noise[2 * n:3 * n]
        strain = fr.strain + p.noise_strain * noise[3 * n:]
        return f[0], f[1], omega, strain
