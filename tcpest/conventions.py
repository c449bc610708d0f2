"""Signal conventions every part of tcpest relies on (see the README, "Signal conventions").

Planar boom, inertial frame x0 horizontal (away from the truck), y0 up. theta is the inclination
of an IMU's xi axis above horizontal (counter-clockwise positive); zeta is xi rotated +90 deg.
Accelerometers give specific force f = R(theta)^T (r_ddot + g e_y) in m/s^2; gyros give
d theta/dt in rad/s. 3-axis IMUs in boom axes (xi, zeta, n), n = xi x zeta = x0 x y0 the
boom-plane normal; an IMU's frame sits in them as :func:`mounting_rotation` says.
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
    """(..., 3, 3) right-handed rotation by ``angle`` (rad) about boom axis 0 (xi), 1 (zeta) or
    2 (n)."""
    i, j = (axis + 1) % 3, (axis + 2) % 3
    c, s = np.cos(angle), np.sin(angle)
    rot = np.zeros(np.shape(angle) + (3, 3))
    rot[..., axis, axis] = 1.0
    rot[..., i, i] = rot[..., j, j] = c
    rot[..., j, i], rot[..., i, j] = s, -s
    return rot


def mounting_rotation(offset, roll=0.0, yaw=0.0) -> np.ndarray:
    """Orientation R of an IMU frame in its boom axes (xi, zeta, n): the columns of R are the
    sensor's axes, so a vector reads v_sensor = R^T v_boom and v_boom = R v_sensor.

    R = R_n(offset) R_xi(roll) R_zeta(yaw), angles in rad, right-handed, intrinsic: the frame
    turned by ``offset`` about n (the in-plane mounting offset: theta_a = theta + offset at rest),
    then by ``roll`` about its new xi axis, then by ``yaw`` about its new zeta axis. Arrays of
    angles broadcast; the result has shape (..., 3, 3).
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (offset, roll, yaw)))
    return _axis_rotation(a, 2) @ _axis_rotation(b, 0) @ _axis_rotation(c, 1)
