"""Causal per-sample estimators equal the batch pipelines (same implementation)."""
import numpy as np
import pytest

from synth import rigid_boom_log, sine_motion
from tcpest.boom import Boom
from tcpest.errors import UsageError
from tcpest.estimate.pipelines import get_pipeline
from tcpest.estimate.stream import make_height_estimator

BOOM = Boom(base_height=4.0, segment_lengths=(9.0, 8.0, 8.0, 7.5))


@pytest.fixture(scope="module")
def log():
    t = np.arange(0, 25, 0.01)
    th, thd, thdd = sine_motion(t, [0.5, 0.2, -0.1, -0.3], [0.004] * 4, [0.3] * 4)
    return rigid_boom_log(BOOM, t, th, thd, thdd, noise_f=0.02, noise_omega=0.002,
                          gyro_bias=0.01, tcp_accel_bias=(0.01, -0.01), tcp_omega=True)


@pytest.mark.parametrize("name, params", [
    ("accel", None), ("accel_lp", None), ("accel_lp", {"cutoff_hz": 2.0, "order": 3}),
    ("observer", None), ("observer", {"k_theta": -2e-2, "k_b": 1e-2}),
    ("cf", None), ("cf", {"theta_source": "tcp_gyro", "w_cf": 0.8}), ("cf3", None)])
def test_stream_equals_batch(log, name, params):
    # the causal estimator starts on its first sample: the batch start "first"
    batch = get_pipeline(name)(log, BOOM, {**(params or {}), "start": "first"})
    est = make_height_estimator(name, BOOM, log.fs, params)
    y = np.array([est.update(log.f_xi[k], log.f_zeta[k], log.omega[k], log.tcp_f_xi[k],
                             log.tcp_f_zeta[k], tcp_omega=log.tcp_omega[k])
                  for k in range(log.n_samples)])
    assert np.max(np.abs(y - batch.y_tcp)) < 1e-12


def test_unknown_stream_estimator():
    with pytest.raises(UsageError, match="choose from"):
        make_height_estimator("ekf_rts", BOOM, 100.0)


def test_wrong_segment_count():
    est = make_height_estimator("observer", BOOM, 100.0)
    with pytest.raises(UsageError, match="4 segment IMUs"):
        est.update(np.zeros(3), np.full(3, 9.81), np.zeros(3))


@pytest.mark.parametrize("name", ["cf", "cf3"])
def test_fused_stream_without_the_tcp_accelerometer_names_its_pipeline(name):
    est = make_height_estimator(name, BOOM, 100.0)
    with pytest.raises(UsageError, match=f"height estimator {name} needs the TCP accelerometer"):
        est.update(np.zeros(4), np.full(4, 9.81), np.zeros(4))
