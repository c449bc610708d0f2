"""Exact rigid-boom logs of a calibration tour (still poses joined by minimum-jerk moves) with
IMU frames rotated by known mounting offsets: the data of the calibration tests."""
import numpy as np

from tcpest.sim.rigid import rigid_boom_log

OFFSETS = np.radians([0.3, -0.2, 0.25, -0.15])
#: joint angles (deg) of 8 distinct poses over the working range (inclinations are cumsums)
POSES = np.array([[40, -33, -31, -27], [25, 2, -39, -30], [55, -62, 6, -34], [18, -4, -2, -37],
                  [48, -14, -68, 17], [33, -33, -22, 14], [62, -42, -30, -49], [14, 26, -38, -52]],
                 float)


def min_jerk(u):
    """s, ds/du, d2s/du2 of the rest-to-rest minimum-jerk profile."""
    return (u ** 3 * (10 - 15 * u + 6 * u * u), 30 * u * u * (1 - u) ** 2,
            60 * u - 180 * u * u + 120 * u ** 3)


def tour_log(boom, poses_deg, hold=8.0, move=6.0, fs=100.0, offsets=OFFSETS, noise_f=0.02,
             noise_omega=0.002, gyro_bias=(0.004, -0.003, 0.002, 0.001), seed=1):
    """Exact rigid-boom log holding each pose ``hold`` s, moving between them in ``move`` s
    (minimum jerk), with IMU frames rotated by ``offsets``; truth columns hold the TCP."""
    th_p = np.radians(np.cumsum(poses_deg, axis=1))
    T = len(th_p) * hold + (len(th_p) - 1) * move
    t = np.arange(int(round(T * fs))) / fs
    th, thd, thdd = (np.zeros((t.size, th_p.shape[1])) for _ in range(3))
    for k in range(len(th_p)):
        a = k * (hold + move)
        m = (t >= a) & (t < a + hold)
        th[m] = th_p[k]
        if k + 1 < len(th_p):
            mv = (t >= a + hold) & (t < a + hold + move)
            u = (t[mv] - a - hold) / move
            s, ds, dds = min_jerk(u)
            d = th_p[k + 1] - th_p[k]
            th[mv], thd[mv], thdd[mv] = (th_p[k] + s[:, None] * d, ds[:, None] * d / move,
                                         dds[:, None] * d / move ** 2)
    log = rigid_boom_log(boom, t, th, thd, thdd, gyro_bias=np.asarray(gyro_bias),
                         noise_f=noise_f, noise_omega=noise_omega, seed=seed)
    c, s = np.cos(offsets), np.sin(offsets)  # the IMU frame rotated by +offset: R(offset)^T f
    log.f_xi, log.f_zeta = c * log.f_xi + s * log.f_zeta, -s * log.f_xi + c * log.f_zeta
    log.meta.dt = 1.0 / fs
    return log, [(k * (hold + move), k * (hold + move) + hold) for k in range(len(th_p))]


def tour_motion(poses_deg, holds, move=6.0):
    """theta(t) (callable, (n, N) rad) of a tour holding each pose (joint angles, deg) for its
    ``holds`` (s) and moving between them by minimum jerk in ``move`` s; the hold intervals."""
    th_p = np.radians(np.cumsum(poses_deg, axis=1))
    starts = np.concatenate([[0.0], np.cumsum(np.asarray(holds[:-1], float) + move)])

    def theta(t):
        t = np.asarray(t, float)
        out = np.repeat(th_p[:1], t.size, 0)
        for k in range(1, len(th_p)):
            u = np.clip((t - starts[k] + move) / move, 0.0, 1.0)
            out = out + min_jerk(u)[0][:, None] * (th_p[k] - th_p[k - 1])
        return out
    return theta, [(a, a + h) for a, h in zip(starts, holds)]
