"""describe(): the summary `tcpest info --json` prints, checked against the log it describes."""
import json

import numpy as np
import pytest
from mcap.writer import Writer

from io_fixtures import boom_n, make_log
from tcpest.errors import InputError
from tcpest.io import describe, write_log
from tcpest.io.mcap_ros2 import write_ros2_imu


def test_csv_summary(tmp_path):
    log = make_log(boom_n(3), n=1000)
    cols = log.columns()
    cols = {k: np.delete(v, np.s_[300:400]) for k, v in cols.items()}  # a 1 s gap
    cols["imu2_omega"][10] = np.nan
    from tcpest.log import LogMeta, SensorLog
    p = tmp_path / "a.csv"
    write_log(SensorLog.from_columns(cols, LogMeta()), p)
    d = describe(p)
    lg = d["log"]
    assert d["format"] == "csv" and lg["segments"] == 3 and lg["samples"] == 900
    assert lg["rate_hz"] == pytest.approx(100) and lg["duration_s"] == pytest.approx(9.99)
    assert lg["gap_count"] == 1 and lg["gaps"][0]["duration_s"] == pytest.approx(1.01)
    assert lg["nan_counts"] == {"imu2_omega": 1}
    assert lg["truth"] and "true_theta3" in lg["truth_columns"]
    assert lg["tcp"] and lg["tcp_omega"]
    assert set(lg["roles"]) == {"seg1", "seg2", "seg3", "tcp"}
    assert any("NaN/inf" in w for w in d["warnings"])
    json.dumps(d)  # JSON-ready


def test_ros2_summary_and_unreadable_log(tmp_path):
    boom = boom_n(2)
    p = write_ros2_imu(tmp_path / "r.mcap", make_log(boom, n=500), boom)
    d = describe(p, boom)
    assert d["format"] == "mcap-ros2" and d["log"]["roles"]["seg2"] == "/b/seg2/imu"
    ch = {c["topic"]: c for c in d["mcap"]["channels"]}
    assert ch["/b/seg1/imu"]["messages"] == 500 and ch["/b/seg1/imu"]["rate_hz"] == pytest.approx(100)
    assert ch["/b/tcp/imu"]["schema"] == "sensor_msgs/msg/Imu"
    # with the default boom the topics do not match: still described, the reason reported
    d = describe(p)
    assert d["format"] == "mcap" and "log" not in d
    assert "topics from the boom file not in the MCAP" in d["log_error"]
    assert len(d["mcap"]["channels"]) == 3


def test_any_mcap_lists_topics_schemas_counts(tmp_path):
    p = tmp_path / "misc.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start(profile="x", library="test")
        s1 = w.register_schema("foo.Bar", "protobuf", b"\x01\x02")
        c1 = w.register_channel("/camera", "protobuf", s1)
        c2 = w.register_channel("/raw", "octets", 0)  # schemaless
        for k in range(7):
            w.add_message(c1, k * 100_000_000, b"abc", k * 100_000_000)
        for k in range(3):
            w.add_message(c2, k, b"z", k)
        w.add_attachment(5, 5, "calib.yaml", "text/yaml", b"a: 1")
        w.add_metadata("run", {"operator": "me"})
        w.finish()
    d = describe(p)
    assert d["format"] == "mcap" and "log" not in d and d["warnings"] == []
    ch = {c["topic"]: c for c in d["mcap"]["channels"]}
    assert ch["/camera"]["messages"] == 7 and ch["/camera"]["schema"] == "foo.Bar"
    assert ch["/camera"]["rate_hz"] == pytest.approx(10.0)
    assert ch["/raw"]["schema"] is None and ch["/raw"]["messages"] == 3
    assert d["mcap"]["attachments"] == [{"name": "calib.yaml", "media_type": "text/yaml", "bytes": 4}]
    assert d["mcap"]["metadata"] == [{"name": "run", "keys": ["operator"]}]
    assert d["mcap"]["profile"] == "x"


def test_csv_errors_raise(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(InputError, match="missing required columns"):
        describe(p)
