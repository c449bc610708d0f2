"""Units on ingest and plausibility checks: g units and deg/s are caught and can be converted."""
import math

import numpy as np
import pytest

from io_fixtures import make_log
from tcpest.conventions import G
from tcpest.errors import InputError, UsageError
from tcpest.io import read_log, write_log
from tcpest.io.reader import IngestWarning
from tcpest.log import LogMeta, SensorLog


def _scaled(log, ka=1.0, kg=1.0):
    cols = {}
    for k, v in log.columns().items():
        if k.endswith(("_f_xi", "_f_zeta")) and not k.startswith("true_"):
            v = v * ka
        elif k.endswith("_omega"):
            v = v * kg
        cols[k] = v
    return SensorLog.from_columns(cols, LogMeta(source="scaled"))


def test_g_units_are_detected_and_converted(tmp_path):
    log = make_log(n=300)
    p = tmp_path / "g.csv"
    write_log(_scaled(log, ka=1 / G), p)
    with pytest.raises(InputError, match=r"g\.csv: accelerations look like g units "
                                         r"\(median \|f\| = [01]\.\d+ m/s\^2\); pass --accel-units g"):
        read_log(p)
    back = read_log(p, accel_units="g")
    assert np.allclose(back.f_xi, log.f_xi, rtol=1e-14, atol=1e-14)
    assert np.allclose(back.tcp_f_zeta, log.tcp_f_zeta, rtol=1e-14)
    assert np.array_equal(back.truth["true_y_tcp"], log.truth["true_y_tcp"])  # truth untouched
    assert back.meta.units["f"] == "m/s^2" and back.meta.attrs["input_units"]["accel"] == "g"


def test_g_option_on_data_already_in_m_s2(tmp_path):
    """Stated units are used as stated; data that disagree give a warning, not a refusal."""
    p = tmp_path / "m.csv"
    write_log(make_log(n=100), p)
    with pytest.warns(IngestWarning, match="look like m/s\\^2 already.*converted from g as stated"):
        log = read_log(p, accel_units="g")
    assert log.f_zeta.mean() > 50  # converted as asked
    assert not any("IMU seg" in w and "median |f|" in w for w in log.meta.warnings)  # said once


def test_m_s2_stated_on_g_data_warns(tmp_path):
    log = make_log(n=300)
    p = tmp_path / "g.csv"
    write_log(_scaled(log, ka=1 / G), p)
    with pytest.warns(IngestWarning, match="look like g units.*read as m/s\\^2 as stated"):
        read_log(p, accel_units="m/s^2")


def test_deg_per_s_is_detected_and_converted(tmp_path):
    log = make_log(n=300)
    # a faster motion so the rates in deg/s exceed 10: omega ~ 0.2 rad/s -> ~11 deg/s
    cols = log.columns()
    for i in range(1, 5):
        cols[f"imu{i}_omega"] = cols[f"imu{i}_omega"] * 0 + 0.3 * np.sin(cols["t"] + i)
    fast = SensorLog.from_columns(cols, LogMeta(source="fast"))
    p = tmp_path / "d.csv"
    write_log(_scaled(fast, kg=180 / math.pi), p)
    with pytest.raises(InputError, match=r"gyro rates look like deg/s \(p99 \|omega\| = 17\.\d.*"
                                         r"pass --gyro-units deg/s"):
        read_log(p)
    back = read_log(p, gyro_units="deg/s")
    assert np.allclose(back.omega, fast.omega, rtol=1e-14, atol=1e-16)


def test_implausible_magnitudes_warn(tmp_path):
    p = tmp_path / "w.csv"
    write_log(_scaled(make_log(n=100), ka=3.0), p)
    with pytest.warns(IngestWarning, match="median \\|f\\| of the segment IMUs is 2[89]"):
        log = read_log(p)
    assert any("far from g" in w for w in log.meta.warnings)


def test_unknown_unit_names():
    with pytest.raises(UsageError, match="unknown accel units 'mg'"):
        read_log("does-not-matter.csv", accel_units="mg")
    with pytest.raises(UsageError, match="unknown gyro units"):
        read_log("does-not-matter.csv", gyro_units="rpm")


def test_unit_evidence_is_the_median_gain_of_the_imus():
    from tcpest.io.checks import unit_evidence
    from tcpest.io.sensor_check import ImuCheck

    def c(gain, verdict="ok", finding=None):
        return ImuCheck("seg1", [], verdict=verdict, finding=finding, gain=gain)
    assert unit_evidence([]) is None and unit_evidence([c(None)]) is None
    assert unit_evidence([c(1.1), c(0.7), c(2.0)]) == "ok"
    assert unit_evidence([c(70, "error", "deg/s"), c(60, "warning", "deg/s"), c(1.0)]) == "deg/s"
    assert unit_evidence([c(70, "warning", "deg/s"), c(60, "warning", "deg/s")]) == "deg/s?"
    assert unit_evidence([c(0.01, "error", "rad/s"), c(0.02, "error", "rad/s")]) == "rad/s"
    assert unit_evidence([c(5.0, "warning", "deg/s")]) == "deg/s?"
