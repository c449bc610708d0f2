"""IMU and strain-gauge models of the simulated boom (paper section 4), planar or 3-axis on a
slewing turret.

Segment IMU i sits at x = boom.imu_fraction(i) L_i on beam i, the TCP IMU at x = L_N. The sensor
inclination is theta = alpha_i + w_i'(x) (frame angle plus local bending slope, linear in q), the
gyro gives d theta/dt, the accelerometer the specific force
``tcpest.conventions.specific_force(theta + delta, r_ddot)`` with r_ddot of the mounting point
from the equations of motion (not differenced positions) and delta the IMU's mounting offset
(``[sim.sensors].mounting_offsets_deg``, ``tcp_mounting_offset_deg``; default 0): the IMU frame
rotated by delta about the boom-plane normal, so theta_a = theta + delta at rest while the gyro
and the truth (``true_theta{i}``, the segment's tangent) are unchanged.

Slewing (the boom plane turning at Omega about the vertical y0; boom axes xi, zeta, n = x0 x y0),
:func:`slewing_specific_force` and :func:`slewing_rates`: a point at horizontal radius r = x + c
from the slewing axis (x from joint 1, c = ``[boom].slew_axis_offset``) moving in the plane at
x_dot feels, besides its in-plane acceleration, -Omega^2 r along x0 and -(r dOmega/dt +
2 Omega x_dot) along n; the frame turns at Omega y0 + theta_dot n, i.e. (Omega sin theta,
Omega cos theta, theta_dot) in boom axes. Out-of-plane mounting (``mounting_roll_deg``,
``mounting_yaw_deg``) turns the sensor frame further, v_sensor = R^T v_boom with R of
:func:`tcpest.conventions.mounting_rotation`.

Measurement = ideal value + constant bias + white noise, then the optional first-order
accelerometer low pass (the sensor's vibration filter, so it also filters the noise); the
out-of-plane axes draw theirs from a generator of their own, so the planar channels' noise is
the same with and without them. Strain gauge i gives the root curvature w_i'' (1/m) at x = 0
(beam 1: at the support x_m) plus white noise.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tcpest.conventions import mounting_rotation, specific_force
from tcpest.sim.params import SensorParams, check_accel_lowpass

#: entropy added to the seed of the out-of-plane axes' noise generator (planar streams unchanged)
AXES3_STREAM = 3


@dataclass
class SensorFrame:
    """Ideal sensor values of one state. Index N (last) of the IMU arrays is the TCP IMU; the
    3-axis values (sensor axes) are None for a planar frame."""

    theta: np.ndarray  # (N+1,) rad, true inclination of each IMU
    omega: np.ndarray  # (N+1,) rad/s, rate about the sensor's n axis
    f_xi: np.ndarray  # (N+1,) m/s^2
    f_zeta: np.ndarray  # (N+1,) m/s^2
    position: np.ndarray  # (N+1, 2) m, the last row is the TCP (x_T, y_T)
    accel: np.ndarray  # (N+1, 2) m/s^2, r_ddot of the mounting points in the boom plane
    strain: np.ndarray  # (N,) 1/m, root curvatures
    f_n: np.ndarray | None = None  # (N+1,) m/s^2, specific force along the sensor's n axis
    omega_xi: np.ndarray | None = None  # (N+1,) rad/s, rates about the sensor's xi, zeta axes
    omega_zeta: np.ndarray | None = None


def slewing_specific_force(theta, r, x_dot, a_x, a_y, omega, omega_dot):
    """Specific force (f_xi, f_zeta, f_n) in boom axes of a point of the boom plane on a turret
    slewing at ``omega`` (rad/s about +y0) with acceleration ``omega_dot`` (rad/s^2): horizontal
    radius r (m) from the slewing axis, in-plane velocity x_dot and acceleration (a_x, a_y)
    relative to the turning plane. f = R^T (a + g y0) with the centripetal -omega^2 r x0 in the
    plane and the tangential plus Coriolis acceleration -(r omega_dot + 2 omega x_dot) along n."""
    f_xi, f_zeta = specific_force(theta, a_x - omega * omega * r, a_y)
    return f_xi, f_zeta, -(r * omega_dot + 2.0 * omega * x_dot)


def slewing_rates(theta, theta_dot, omega):
    """Rates (omega_xi, omega_zeta, omega_n) in rad/s in boom axes of a frame at inclination
    theta on a turret slewing at ``omega``: the angular velocity omega y0 + theta_dot n."""
    return omega * np.sin(theta), omega * np.cos(theta), theta_dot


class SensorGeometry:
    """Constant maps from the model state to the ideal sensor values; ``axes3``: the frames
    carry the out-of-plane axes too."""

    def __init__(self, model, fractions=None, offsets_deg=None, axes3: bool = False):
        N = model.n
        boom = model.boom
        frac = [boom.imu_fraction(i + 1) for i in range(N)] if fractions is None else list(fractions)
        sp = model.params.sensors
        #: (N+1,) rad, mounting offset of each IMU frame (the last one the TCP IMU)
        self.offset = np.radians(mounting_angles(sp, N, "offset") if offsets_deg is None
                                 else np.asarray(offsets_deg, float))
        roll, yaw = (np.radians(mounting_angles(sp, N, k)) for k in ("roll", "yaw"))
        #: (N+1, 3, 3) R_xi(roll) R_zeta(yaw) of each IMU, None when all are in the plane
        self.tilt = mounting_rotation(0.0, roll, yaw) if np.any(roll) or np.any(yaw) else None
        self.axes3 = bool(axes3)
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

    def frame(self, q, qd, qdd, slew=None) -> SensorFrame:
        """Ideal sensor values at one state (q, qd) with generalised accelerations qdd; ``slew``
        = (Omega rad/s, dOmega/dt rad/s^2) of the turret, None for a boom at rest on it."""
        S = self.beam.size
        f, g = self.model.features(q, qd)
        y = self._C_fJ @ f
        pos = (y[:2 * S] + self._base).reshape(S, 2)
        J = y[2 * S:].reshape(2 * S, -1)
        acc = (J @ qdd + self._C_a @ g).reshape(S, 2)
        theta = self.theta_map @ q
        theta_dot = self.theta_map @ qd
        strain = self.strain_map @ q
        if slew is None and not self.axes3 and self.tilt is None:  # the planar sensor model
            f_xi, f_zeta = specific_force(theta + self.offset, acc[:, 0], acc[:, 1])
            return SensorFrame(theta, theta_dot, f_xi, f_zeta, pos, acc, strain)
        om, om_dot = (0.0, 0.0) if slew is None else (float(slew[0]), float(slew[1]))
        r = pos[:, 0] + self.model.slew_axis_offset
        x_dot = J[::2] @ qd  # horizontal velocities of the mounting points
        # boom axes turned by the in-plane offset (the planar model's frame), then the tilt
        ths = theta + self.offset
        fv = slewing_specific_force(ths, r, x_dot, acc[:, 0], acc[:, 1], om, om_dot)
        wv = slewing_rates(ths, theta_dot, om)
        if self.tilt is not None:  # v_sensor = tilt^T v
            fv, wv = (np.einsum("sji,js->is", self.tilt, np.array(v)) for v in (fv, wv))
        return SensorFrame(theta, wv[2], fv[0], fv[1], pos, acc, strain, fv[2], wv[0], wv[1])


def mounting_angles(sensors: SensorParams, n: int, kind: str = "offset") -> np.ndarray:
    """(n+1,) deg: the mounting ``kind`` ("offset", "roll" or "yaw") of the n segment IMUs and
    the TCP IMU."""
    seg, tcp = {"offset": (sensors.mounting_offsets_deg, sensors.tcp_mounting_offset_deg),
                "roll": (sensors.mounting_roll_deg, sensors.tcp_mounting_roll_deg),
                "yaw": (sensors.mounting_yaw_deg, sensors.tcp_mounting_yaw_deg)}[kind]
    seg = np.zeros(n) if seg is None else np.asarray(seg, float)
    return np.append(seg, tcp)


class SensorNoise:
    """Seeded biases, white noise and accelerometer low pass, applied sample by sample;
    ``axes3``: also for the out-of-plane axes (:meth:`apply3`), from a generator of their own."""

    def __init__(self, n_imu: int, n_strain: int, params: SensorParams, seed: int,
                 axes3: bool = False):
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
        self.rng3 = np.random.default_rng([seed, AXES3_STREAM]) if axes3 else None
        if axes3:  # biases of f_n (accelerometer) and of omega_xi, omega_zeta (gyro)
            self.accel_bias_n = self.rng3.normal(0.0, 1.0, n_imu) * scale
            self.gyro_bias3 = self.rng3.normal(0.0, 1.0, (2, n_imu)) * p.gyro_bias
        self._state3 = None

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

    def apply3(self, fr: SensorFrame):
        """Measured out-of-plane axes (f_n, omega_xi, omega_zeta) of all IMUs (N+1,) each."""
        p, n = self.params, self.n_imu
        noise = self.rng3.standard_normal(3 * n)
        f_n = fr.f_n + self.accel_bias_n + p.noise_f * noise[:n]
        if self.lp is not None:
            self._state3 = f_n.copy() if self._state3 is None else self._state3
            self._state3 = self._state3 + self.lp * (f_n - self._state3)
            f_n = self._state3.copy()
        b, w = self.gyro_bias3, p.noise_omega * noise[n:]
        return f_n, fr.omega_xi + b[0] + w[:n], fr.omega_zeta + b[1] + w[n:]
