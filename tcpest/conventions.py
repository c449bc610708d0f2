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
