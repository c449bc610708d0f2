"""Helpers for the I/O tests: small exact logs of a rigid boom (tests/synth.py)."""
import numpy as np

from synth import rigid_boom_log
from tcpest.boom import boom_from_dict, load_boom


def boom_n(n: int):
    """A valid boom with n segments and [[imu]] topics /b/seg{i}/imu, /b/tcp/imu."""
    imus = [{"role": f"seg{i}", "topic": f"/b/seg{i}/imu", "xi": "+x", "zeta": "+z", "omega": "-y"}
            for i in range(1, n + 1)]
    imus.append({"role": "tcp", "topic": "/b/tcp/imu", "xi": "+x", "zeta": "+z", "omega": "-y"})
    return boom_from_dict({"boom": {"base_height": 3.0, "segment_lengths": [6.0] * n},
                           "imu": imus}, source=f"<boom {n}>")


def make_log(boom=None, n=1500, fs=100.0, t0=0.0, seed=1, tcp_omega=True, noise=0.01):
    """Rigid-boom log with smooth motion, noise, truth; t = t0 + k / fs."""
    boom = boom or load_boom(None)
    N = boom.n_segments
    t = t0 + np.arange(n) / fs
    w = 0.4 + 0.1 * np.arange(N)
    theta = 0.2 + 0.1 * np.sin(w * t[:, None] + np.arange(N))
    thd = 0.1 * w * np.cos(w * t[:, None] + np.arange(N))
    thdd = -0.1 * w * w * np.sin(w * t[:, None] + np.arange(N))
    return rigid_boom_log(boom, t, theta, thd, thdd, gyro_bias=0.003, noise_f=noise,
                          noise_omega=noise / 10, seed=seed, tcp_omega=tcp_omega)



def make_log3(boom=None, n=1500, fs=100.0, t0=0.0, seed=1, tcp_omega=True, noise=0.01,
              slews=((3.0, 0.12, 4.0, 2.0),)):
    """A 3-axis log (f_n, omega_xi, omega_zeta) of a rigid boom that luffs and slews
    (tests/slew_synth.py; ``slews`` (t_start, rate, hold, ramp) after t0), with noise and
    truth; t = t0 + k / fs."""
    from slew_synth import joint_sines, ramp_slews, slewing_rigid_log
    boom = boom or load_boom(None)
    N = boom.n_segments
    t = t0 + np.arange(n) / fs
    w = 0.4 + 0.1 * np.arange(N)
    theta = joint_sines(0.2, 0.1, w / (2 * np.pi), np.arange(N))
    return slewing_rigid_log(boom, t, theta, ramp_slews([(t0 + a, *rest) for a, *rest in slews]),
                             gyro_bias=[0.0, 0.0, 0.003], noise_f=noise, noise_omega=noise / 10,
                             seed=seed, tcp_omega=tcp_omega)
