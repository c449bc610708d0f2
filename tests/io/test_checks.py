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
    p = tmp_path / "m.csv"
    write_log(make_log(n=100), p)
    with pytest.raises(InputError, match="already in m/s\\^2.*drop --accel-units g"):
        read_log(p, accel_units="g")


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


def test_deg_per_s_at_ordinary_boom_rates_is_caught_by_consistency(tmp_path):
    """Gyros in deg/s at a boom's ordinary rates (|omega| well below the magnitude limit) are
    recognised because they run 57.3x faster than the accelerometer inclination; the reverse
    mistake (--gyro-units deg/s on rad/s data) too. Logs without enough motion give no verdict."""
    import numpy as np
    from io_fixtures import make_log

    from tcpest.errors import InputError
    from tcpest.io import read_log, write_log
    from tcpest.io.checks import gyro_scale
    log = make_log(n=3000, noise=0.005)
    assert gyro_scale(log) == pytest.approx(1.0, rel=0.1)
    assert np.percentile(np.abs(log.omega), 99) * 180 / np.pi < 10.0  # below the magnitude check
    p = tmp_path / "rad.csv"
    write_log(log, p)
    read_log(p)  # fine in rad/s
    with pytest.raises(InputError, match="drop --gyro-units deg/s"):
        read_log(p, gyro_units="deg/s")
    log.omega = log.omega * 180 / np.pi
    q = tmp_path / "deg.csv"
    write_log(log, q)
    with pytest.raises(InputError, match="gyro rates look like deg/s.*pass --gyro-units deg/s"):
        read_log(q)
    back = read_log(q, gyro_units="deg/s")
    assert gyro_scale(back) == pytest.approx(1.0, rel=0.1)
    static = make_log(n=3000, noise=0.005)
    static.omega[:] = 0.0
    static.f_xi[:] = static.f_xi[0]
    static.f_zeta[:] = static.f_zeta[0]
    assert gyro_scale(static) is None
