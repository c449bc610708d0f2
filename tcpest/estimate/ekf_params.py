"""Parameters of the three Kalman pipelines (``[ekf_attitude]``, ``[ekf]``, ``[ekf_rts]`` tables).

The tables share one set of keys, read by :func:`tcpest.tomlfile.read_table` into
:class:`EkfParams`; ``ekf_rts`` starts from the ``[ekf]`` table (its own keys override).
Per-sample figures (variances at the log's sample period) follow in :mod:`tcpest.estimate.ekf_noise`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from tcpest.tomlfile import read_table, setting

Figure = float | tuple[float, ...]
IMPLEMENTATIONS = ("fast", "filterpy")


def _static_noise(v):
    """None, "auto" or (t0, t1) in s with t1 > t0."""
    if v is None or v == "auto":
        return v
    if (isinstance(v, (list, tuple)) and len(v) == 2
            and all(isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) for t in v)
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

    gyro_noise_density: Figure = setting(2.44e-4, shape="either", gt=0, unit="rad/s/sqrt(Hz)")  # or per segment
    gyro_bias_rw: float = setting(1e-5, ge=0, unit="rad/s/sqrt(s)")  # random walk of the gyro bias
    gyro_bias_init_std: float = setting(0.0175, gt=0, unit="rad/s")  # prior std of the gyro bias (1 deg/s)
    accel_noise_density: Figure = setting(1.72e-3, shape="either", gt=0, unit="m/s^2/sqrt(Hz)")  # or per segment
    tcp_accel_noise_density: float | None = setting(None, parse=_optional_positive,
                                                    unit="m/s^2/sqrt(Hz)")  # None: accel_noise_density
    trans_accel_std: float = setting(0.1, ge=0, unit="m/s^2")  # segment IMU translational accel as white noise
    adaptive_gain: float = setting(1.0, ge=0)  # 1, R += gain * max(0, ||f| - g| - deadband)^2 per axis
    adaptive_deadband: float = setting(0.05, ge=0, unit="m/s^2")  # |f| - g tolerated without inflation
    height_crossover: float = setting(0.5, gt=0, unit="rad/s")  # ekf: accelerometer above, kinematics below
    coupled: bool | None = setting(None, parse=_optional_bool)  # joint update / Schmidt blocks; None: ekf False, ekf_rts True
    accel_bias_std: float = setting(0.03, ge=0, unit="m/s^2")  # unobservable segment accel offset (sigma only)
    kin_model_std: float = setting(0.03, ge=0, unit="m")  # offset of y_kin vs the flexible boom (sigma only)
    tcp_accel_bias_rw: float = setting(1e-4, ge=0, unit="m/s^2/sqrt(s)")  # random walk of the TCP accel bias
    tcp_accel_bias_init_std: float = setting(0.2, gt=0, unit="m/s^2")  # prior std of the TCP accel bias (20 mg)
    theta_init_std: float = setting(0.2, gt=0, unit="rad")  # prior std of theta (initial value: eq. 25)
    height_init_std: float = setting(1.0, gt=0, unit="m")  # prior std of y_T (initial value: y_kin)
    velocity_init_std: float = setting(0.1, gt=0, unit="m/s")  # prior std of v_T (initial value 0)
    missing_rate_std: float = setting(0.1, ge=0, unit="rad/s")  # a NaN gyro sample: theta held, this much noise
    missing_accel_std: float = setting(1.0, ge=0, unit="m/s^2")  # a NaN TCP accel sample: a_y = 0, this much noise
    static_noise: str | tuple[float, float] | None = setting(None, parse=_static_noise)  # None, "auto" or (t0, t1) s
    static_window: float = setting(5.0, gt=0, unit="s")  # window of the automatic static-stretch search
    implementation: str = setting("fast", kind=str, choices=IMPLEMENTATIONS)  # numba kernels or filterpy reference


def ekf_params(params: dict | EkfParams | None, where: str = "ekf",
               source: str = "parameters") -> EkfParams:
    """Validate a params table (a dict from the params file) into :class:`EkfParams`.

    ``where`` names the table in messages (``[ekf]``), ``source`` the file.
    """
    if isinstance(params, EkfParams):
        return params
    return read_table(EkfParams, dict(params or {}), source=source, table=where)
