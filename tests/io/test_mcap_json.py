"""tcpest JSON MCAP: schemas and messages as documented (checked with the mcap package), round trips."""
import json

import numpy as np
import pytest
from mcap.reader import make_reader

from io_fixtures import boom_n, make_log
from tcpest.io import read_log, write_log
from tcpest.io.mcap_json import read_series, write_series


def _records(path):
    with open(path, "rb") as f:
        r = make_reader(f)
        return r.get_header(), list(r.iter_messages()), r.get_summary()


def test_write_series_one_sample_per_message(tmp_path):
    t = 3.0 + np.arange(50) * 0.02
    topics = {"/tcpest/estimate/observer": {"y_tcp": 30 + np.sin(t), "theta1": 0.1 * t},
              "/other": {"a": np.cos(t)}}
    p = write_series(tmp_path / "e.mcap", t, topics, metadata={"pipeline": "observer"})
    header, msgs, summary = _records(p)
    assert summary.statistics.message_count == 100
    chans = {c.topic: c for c in summary.channels.values()}
    assert set(chans) == set(topics)
    for topic, fields in topics.items():
        ch = chans[topic]
        sc = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "json" and sc.encoding == "jsonschema"
        schema = json.loads(sc.data)
        assert set(schema["properties"]) == {"t", *fields}
        assert schema["properties"]["t"]["type"] == "number"
        mine = [(m.log_time, m.publish_time, json.loads(m.data)) for _, c, m in msgs if c.topic == topic]
        assert len(mine) == 50
        for k, (lt, pt, d) in enumerate(mine):
            assert lt == pt == round(t[k] * 1e9)
            assert d["t"] == t[k]
            assert all(d[f] == fields[f][k] for f in fields)
    back = read_series(p)
    for topic, fields in topics.items():
        assert np.array_equal(back[topic]["t"], t)
        for f, v in fields.items():
            assert np.array_equal(back[topic][f], v)
    with open(p, "rb") as f:
        meta = list(make_reader(f).iter_metadata())
    assert meta[0].name == "tcpest" and meta[0].metadata == {"pipeline": "observer"}


def test_batch_variant_and_nan_as_null(tmp_path):
    t = np.arange(1000) * 0.01
    y = np.sin(t)
    y[[5, 500]] = np.nan
    y[7] = np.inf
    p = write_series(tmp_path / "b.mcap", t, {"/x": {"y": y}}, batch_seconds=1.0)
    _, msgs, summary = _records(p)
    assert len(msgs) == 10  # one message per second of data
    first = json.loads(msgs[0][2].data)
    assert len(first["t"]) == 100 and first["y"][5] is None and first["y"][7] is None
    assert json.loads(summary.schemas[1].data)["properties"]["y"]["type"] == "array"
    back = read_series(p)["/x"]
    assert np.array_equal(back["t"], t)
    assert np.array_equal(np.isnan(back["y"]), ~np.isfinite(y))
    assert np.array_equal(back["y"][np.isfinite(y)], y[np.isfinite(y)])


def test_write_series_rejects_mismatched_lengths(tmp_path):
    with pytest.raises(ValueError, match="does not match t"):
        write_series(tmp_path / "x.mcap", np.arange(3.0), {"/a": {"v": np.arange(4.0)}})
    assert not (tmp_path / "x.mcap").exists()


@pytest.mark.parametrize("batch", [None, 0.5])
def test_csv_json_mcap_csv_is_exact(tmp_path, batch):
    log = make_log(boom_n(3), n=700, t0=0.3)
    log.extra["strain1"] = np.linspace(-1, 1, 700)
    log.truth["true_y_tcp"][10] = np.nan
    write_log(log, tmp_path / "a.csv")
    a = read_log(tmp_path / "a.csv")
    write_log(a, tmp_path / "a.mcap", batch_seconds=batch)
    b = read_log(tmp_path / "a.mcap")
    assert b.meta.format == "mcap-json"
    write_log(b, tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()
    ca, cb = a.columns(), b.columns()
    assert list(ca) == list(cb)
    for k in ca:
        assert np.array_equal(ca[k], cb[k], equal_nan=True), k


def test_json_log_topics_follow_the_convention(tmp_path):
    log = make_log(boom_n(2), n=100)
    p = write_log(log, tmp_path / "l.mcap")
    _, msgs, summary = _records(p)
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics == {"/tcpest/imu/seg1": "tcpest.ImuSample", "/tcpest/imu/seg2": "tcpest.ImuSample",
                      "/tcpest/imu/tcp": "tcpest.ImuSample", "/tcpest/truth": "tcpest.TruthSample"}
    d = json.loads(next(m.data for _, c, m in msgs if c.topic == "/tcpest/truth"))
    assert set(d) == {"t", "y_tcp", "x_tcp", "theta1", "theta2"}
    d = json.loads(next(m.data for _, c, m in msgs if c.topic == "/tcpest/imu/seg2"))
    assert set(d) == {"t", "f_xi", "f_zeta", "omega"} and d["f_zeta"] == log.f_zeta[0, 1]


def test_missing_segment_topic_is_an_error(tmp_path):
    from tcpest.errors import InputError
    t = np.arange(20) * 0.01
    imu = {"f_xi": 0 * t, "f_zeta": 9.81 + 0 * t, "omega": 0 * t}
    p = write_series(tmp_path / "h.mcap", t, {"/tcpest/imu/seg1": imu, "/tcpest/imu/seg3": imu})
    with pytest.raises(InputError, match=r"missing IMU topics /tcpest/imu/seg2"):
        read_log(p)


def test_negative_times_are_refused_clearly(tmp_path):
    from tcpest.errors import UsageError
    with pytest.raises(UsageError, match=r"times before 0 s \(t starts at -1 s\)"):
        write_series(tmp_path / "n.mcap", np.arange(-1.0, 1.0, 0.5), {"/a": {"v": np.zeros(4)}})
    assert not (tmp_path / "n.mcap").exists()


def test_non_numeric_value_in_one_message_is_nan_not_damage(tmp_path):
    """A bad field value must not be mistaken for file damage (which dropped the other IMUs):
    the value becomes NaN, is counted, and every channel is still read."""
    import json
    import warnings

    from mcap.writer import Writer

    from tcpest.io import read_log
    p = tmp_path / "badvalue.mcap"
    n = 300
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="test")
        sid = w.register_schema(name="tcpest.ImuSample", encoding="jsonschema",
                                data=json.dumps({"type": "object"}).encode())
        chans = {f"seg{i}": w.register_channel(topic=f"/tcpest/imu/seg{i}", message_encoding="json",
                                               schema_id=sid) for i in (1, 2, 3, 4)}
        for k in range(n):
            t = k / 100
            for i, cid in enumerate(chans.values(), 1):
                f_xi = "abc" if (i == 2 and k == 150) else 0.1 * i
                msg = {"t": t, "f_xi": f_xi, "f_zeta": 9.8, "omega": 0.001 * i}
                ns = round(t * 1e9)
                w.add_message(channel_id=cid, log_time=ns, publish_time=ns,
                              data=json.dumps(msg, separators=(",", ":")).encode())
        w.finish()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = read_log(p)
    assert log.n_segments == 4 and log.n_samples == n
    assert not any("damaged" in str(c.message) for c in caught)
    assert any("not numbers" in m for m in log.meta.warnings)
    np.testing.assert_allclose(log.f_xi[:, 0], 0.1)
    np.testing.assert_allclose(np.delete(log.f_xi[:, 1], 150), 0.2)


@pytest.mark.parametrize("batch", [None, 0.5])
def test_three_axis_json_round_trip(tmp_path, batch):
    """The 3-axis fields ride on the IMU topics (f_n, omega_xi, omega_zeta) and read back bit
    for bit, sample and batch messages."""
    from io_fixtures import make_log3
    from tcpest.io.mcap_json import read_series
    log = make_log3(n=300)
    p = write_log(log, tmp_path / "a.mcap", batch_seconds=batch)
    series = read_series(p)
    assert set(series["/tcpest/imu/seg2"]) == {"t", "f_xi", "f_zeta", "omega", "f_n", "omega_xi",
                                               "omega_zeta"}
    assert np.array_equal(series["/tcpest/imu/tcp"]["f_n"], log.tcp_f_n)
    back = read_log(p)
    assert back.has_axes3
    for k, v in log.columns().items():
        assert np.array_equal(back.columns()[k], v), k
