"""Parameters of the three Kalman pipelines (``[ekf_attitude]``, ``[ekf]``, ``[ekf_rts]`` tables).

The tables share one set of keys, read by :func:`tcpest.estimate.result.read_params` into
:class:`EkfParams`; ``ekf_rts`` starts from the ``[ekf]`` table (its own keys override).
Per-sample figures (variances at the log's sample period): :mod:`tcpest.estimate.ekf_noise`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from tcpest.tomlfile import setting

Figure = float | tuple[float, ...]
IMPLEMENTATIONS = ("fast", "filterpy")
#: initial gyro biases: "fit" (each segment's fitted over the first seconds of the piece,
#: :func:`tcpest.estimate.gyro_bias.fit_gyro_bias`) or "first" (0, the previous release)
EKF_START_RULES = ("fit", "first")


def _static_noise(v):
    """None, "auto" or (t0, t1) in s with t1 > t0."""
    if v is None or v == "auto":
        return v
    if (isinstance(v, (list, tuple)) and len(v) == 2
            and all(isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t)
                    for t in v)
            and v[1] > v[0]):
        return (float(v[0]), float(v[1]))
    raise ValueError('must be "auto" or [t0, t1] with t1 > t0 in s')


def _optional_positive(v):
    """None (use the default rule) or a positive finite number."""
    if v is None:
        return None
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0:
        return float(v)
    raise ValueError("must be a positive number")


def _optional_bool(v):
    if v is None or isinstance(v, bool):
        return v
    raise ValueError("must be true or false")


@dataclass(frozen=True)
class EkfParams:
    """Noise model and options of the three EKF pipelines (per-sample figures follow from dt).

    Sensor defaults are datasheet figures of a current automotive/industrial MEMS IMU class
    (Bosch BMI088: gyro 0.014 deg/s/sqrt(Hz), zero-rate offset +-1 deg/s; accelerometer
    175 ug/sqrt(Hz), offset +-20 mg); the paper gives no figures for its NGS1 sensors.
    """

    # gyro white noise (or one value per segment)
    gyro_noise_density: Figure = setting(2.44e-4, shape="either", gt=0, unit="rad/s/sqrt(Hz)",
                                         tune=(1e-5, 0.1))
    gyro_bias_rw: float = setting(1e-5, ge=0, unit="rad/s/sqrt(s)", tune=(1e-8, 1e-2))  # bias walk
    gyro_bias_init_std: float = setting(0.0175, gt=0, unit="rad/s")  # gyro bias prior (1 deg/s)
    # accelerometer white noise (or one value per segment)
    accel_noise_density: Figure = setting(1.72e-3, shape="either", gt=0, unit="m/s^2/sqrt(Hz)",
                                          tune=(1e-4, 0.5))
    # TCP accelerometer white noise; None: the mean of accel_noise_density
    tcp_accel_noise_density: float | None = setting(None, parse=_optional_positive,
                                                    unit="m/s^2/sqrt(Hz)", tune=(1e-4, 1.0))
    # translational acceleration of the segment IMUs, as white noise
    trans_accel_std: float = setting(0.1, ge=0, unit="m/s^2", tune=(1e-3, 10.0))
    # R += adaptive_gain * max(0, ||f| - g| - adaptive_deadband)^2 per axis; 0: off (default,
    # a variance that follows the motion biases the mean inclination, docs/kalman.md)
    adaptive_gain: float = setting(0.0, ge=0, tune=(1e-2, 1e2))
    adaptive_deadband: float = setting(0.05, ge=0, unit="m/s^2")
    # time constant of the running mean square of |f| - g that sets each accelerometer row's
    # variance along gravity (R = r_f I + q_par u u^T; the theta direction keeps r_f);
    # 0: isotropic R = r_f I (the previous release)
    along_gravity_window: float = setting(10.0, ge=0, unit="s")
    # ekf: accelerometer above, kinematics below (sets R_kin)
    height_crossover: float = setting(0.5, gt=0, unit="rad/s", tune=(0.02, 10.0))
    # joint update (True) or Schmidt blocks (False); None: ekf False, ekf_rts True
    coupled: bool | None = setting(None, parse=_optional_bool)
    # consider terms of the reported sigmas: unobservable segment accelerometer offset, and
    # the offset of y_kin against the flexible boom
    accel_bias_std: float = setting(0.03, ge=0, unit="m/s^2")
    kin_model_std: float = setting(0.03, ge=0, unit="m")
    tcp_accel_bias_rw: float = setting(1e-4, ge=0, unit="m/s^2/sqrt(s)",
                                       tune=(1e-7, 0.1))  # TCP accel bias walk
    tcp_accel_bias_init_std: float = setting(0.2, gt=0, unit="m/s^2")  # its prior (20 mg)
    theta_init_std: float = setting(0.2, gt=0, unit="rad")  # prior of theta (eq. 25 at sample 0)
    # initial gyro biases (their prior std stays gyro_bias_init_std)
    start: str = setting("fit", kind=str, choices=EKF_START_RULES)
    height_init_std: float = setting(1.0, gt=0, unit="m")  # prior of y_T (initial value: y_kin)
    velocity_init_std: float = setting(0.1, gt=0, unit="m/s")  # prior of v_T (initial value 0)
    missing_rate_std: float = setting(0.1, ge=0, unit="rad/s")  # NaN gyro: theta held, this noise
    missing_accel_std: float = setting(1.0, ge=0, unit="m/s^2")  # NaN TCP accel: a_y = 0, this noise
    # None, "auto" or (t0, t1) in s: noise densities from a static stretch of the log
    static_noise: str | tuple[float, float] | None = setting(None, parse=_static_noise)
    static_window: float = setting(5.0, gt=0, unit="s")  # window of the automatic search
    # "fast" (compiled loop) or "filterpy" (reference)
    implementation: str = setting("fast", kind=str, choices=IMPLEMENTATIONS)


#: the noise figures ``tcpest tune`` fits when no parameter is named: process noise (gyro bias
#: walk; TCP accelerometer and its bias walk) and measurement noise (accelerometers,
#: translational acceleration; the kinematic row through the crossover; the adaptive inflation is
#: off by default and tuned only when named).
#: The gyro's white noise stays as given: scaling every noise figure and prior of
#: ``ekf_attitude`` by one factor leaves its estimates unchanged, so the gyro anchors the scale
#: and keeps the reported sigmas in physical units (tunable when named). ``ekf_attitude`` tunes
#: ATTITUDE_NOISE and leaves the TCP figures alone; ``ekf`` and ``ekf_rts`` tune both.
ATTITUDE_NOISE = ("gyro_bias_rw", "accel_noise_density", "trans_accel_std")
HEIGHT_NOISE = ("tcp_accel_noise_density", "tcp_accel_bias_rw", "height_crossover")
