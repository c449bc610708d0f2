"""Signal conventions every part of tcpest relies on (see the README, "Signal conventions").

Planar boom, inertial frame x0 horizontal (away from the truck), y0 up. theta is the inclination
of an IMU's xi axis above horizontal (counter-clockwise positive); zeta is xi rotated +90 deg.
Accelerometers give specific force f = R(theta)^T (r_ddot + g e_y) in m/s^2; gyros give
d theta/dt in rad/s.
"""
import numpy as np

from tcpest.trig import SMALL, sin_cos, sin_cos_chunks

#: Gravitational acceleration used everywhere in tcpest (m/s^2).
G = 9.81


def theta_from_specific_force(f_xi, f_zeta):
    """Accelerometer inclination theta_a = atan2(f_xi, f_zeta) in rad, eq. (25) in our signs."""
    return np.arctan2(f_xi, f_zeta)


def vertical_acceleration(f_xi, f_zeta, theta):
    """Vertical acceleration a_y = f_xi sin(theta) + f_zeta cos(theta) - g in m/s^2, eq. (32)."""
    theta = np.asarray(theta, dtype=float)
    f_xi, f_zeta = np.asarray(f_xi, dtype=float), np.asarray(f_zeta, dtype=float)
    if theta.size < SMALL or not theta.shape == f_xi.shape == f_zeta.shape:
        s, c = sin_cos(theta)
        return f_xi * s + f_zeta * c - G
    out = np.empty(theta.shape)
    for rows, s, c in sin_cos_chunks(theta):  # in cache-sized chunks
        a = out[rows]
        np.multiply(f_xi[rows], s, out=a)
        c *= f_zeta[rows]
        a += c
        a -= G
    return out


def specific_force(theta, a_x, a_y):
    """Specific force (f_xi, f_zeta) of a sensor at inclination theta with acceleration (a_x, a_y).

    f = R(theta)^T (a + g e_y): the inverse of eq. (25)/(32), used by the simulator's sensors.
    """
    s, c = sin_cos(theta)
    ay = a_y + G
    return c * a_x + s * ay, -s * a_x + c * ay


def _axis_rotation(angle, axis: int) -> np.ndarray:
    """(3, 3) right-handed rotation by ``angle`` (rad) about boom axis ``axis`` (0 xi, 1 zeta,
    2 n): its columns are the rotated axes in the unrotated ones."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = [k for k in range(3) if k != axis]
    if axis == 1:  # about zeta: n -> xi is the positive sense (zeta = n x xi)
        i, j = j, i
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def mounting_rotation(offset_rad, roll_rad, yaw_rad) -> np.ndarray:
    """(3, 3) rotation R from an IMU's own axes to its segment's boom axes (xi, zeta, n).

    The IMU frame is the segment's tangent frame turned by ``offset_rad`` about n (the in-plane
    mounting offset of [calibration]: it reads theta + offset), then by ``roll_rad`` about its
    own xi, then by ``yaw_rad`` about its own zeta (intrinsic, right-handed about each axis):
    R = R_n(offset) R_xi(roll) R_zeta(yaw). Its columns are the IMU's axes in boom axes, so a
    vector measured by the IMU is v_boom = R @ v_imu (and v_imu = R.T @ v_boom). With roll =
    yaw = 0 its upper-left 2 x 2 block is the planar rotation of
    :func:`tcpest.boom.mounting_correction`.
    """
    return (_axis_rotation(offset_rad, 2) @ _axis_rotation(roll_rad, 0)
            @ _axis_rotation(yaw_rad, 1))
