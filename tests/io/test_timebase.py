"""The uniform time base rule (tcpest.io.timebase): closed forms on linear signals."""
import json

import numpy as np
import pytest

from tcpest.errors import InputError
from tcpest.io import read_log
from tcpest.io.timebase import Channel, assemble
from tcpest.log import LogMeta


def _lin(i):
    return lambda t: (0.3 + 0.01 * i) + 0.02 * t, lambda t: 9.7 - 0.01 * i * t, lambda t: 0.001 * i * t


def _chan(i, t, required=True):
    fx, fz, w = _lin(i)
    pre = "tcp_" if i == 0 else f"imu{i}_"
    return Channel("tcp" if i == 0 else f"seg{i}", t,
                   {pre + "f_xi": fx(t), pre + "f_zeta": fz(t), pre + "omega": w(t)}, required)


def test_different_rates_offsets_and_jitter():
    rng = np.random.default_rng(0)
    t1 = 1.000 + np.arange(1000) * 0.01 + rng.uniform(-5e-4, 5e-4, 1000)
    t2 = 1.003 + np.arange(1000) * 0.0101  # slightly different rate, later start
    t0 = 0.95 + np.arange(520) * 0.02  # TCP at 50 Hz
    meta = LogMeta(source="x")
    t, cols = assemble([_chan(1, t1), _chan(2, t2), _chan(0, t0)], meta)
    assert meta.dt == pytest.approx(np.median(np.diff(t1)))
    assert np.allclose(np.diff(t), meta.dt, rtol=0, atol=1e-12)
    assert t[0] == pytest.approx(max(t1[0], t2[0], t0[0]))  # latest start
    assert t[-1] <= min(t1[-1], t2[-1], t0[-1]) + 1e-12  # earliest end
    assert min(t1[-1], t2[-1], t0[-1]) - t[-1] < meta.dt
    for i, pre in ((1, "imu1_"), (2, "imu2_"), (0, "tcp_")):
        fx, fz, w = _lin(i)
        assert np.allclose(cols[pre + "f_xi"], fx(t), atol=1e-12)
        assert np.allclose(cols[pre + "f_zeta"], fz(t), atol=1e-12)
        assert np.allclose(cols[pre + "omega"], w(t), atol=1e-12)
    assert meta.gaps == []
    assert "resampled" in meta.time_base and "latest channel start" in meta.time_base
    ch = meta.channel_info["channels"]
    assert ch["tcp"]["rate_hz"] == pytest.approx(50.0)
    assert ch["seg1"]["max_jitter_s"] <= 1e-3 and ch["seg1"]["max_jitter_s"] > 5e-4


def test_gap_in_one_channel_is_a_gap_with_no_samples_inside():
    t1 = np.arange(2000) * 0.01
    t2 = np.delete(t1, np.s_[800:850]) + 0.002  # channel 2 misses 0.5 s
    meta = LogMeta(source="x")
    t, cols = assemble([_chan(1, t1), _chan(2, t2)], meta)
    assert len(meta.gaps) == 1
    g = meta.gaps[0]
    assert g.t_before <= t2[799] and g.t_after >= t2[800]
    assert not np.any((t > t2[799]) & (t < t2[800]))
    assert t[g.index] == g.t_after and t[g.index - 1] == g.t_before
    fx, _, _ = _lin(2)
    assert np.allclose(cols["imu2_f_xi"], fx(t), atol=1e-12)
    d = np.diff(t)
    assert np.allclose(np.delete(d, g.index - 1), meta.dt, atol=1e-12)


def test_optional_channel_nan_outside_its_coverage():
    t1 = np.arange(1000) * 0.01
    tt = np.arange(200, 600) * 0.01
    meta = LogMeta(source="x")
    truth = Channel("truth", tt, {"true_y_tcp": 20.0 + tt}, required=False)
    t, cols = assemble([_chan(1, t1), truth], meta)
    y = cols["true_y_tcp"]
    inside = (t >= tt[0]) & (t <= tt[-1])
    assert np.all(np.isnan(y[~inside]))
    assert np.allclose(y[inside], 20.0 + t[inside], atol=1e-12)


def test_shared_uniform_stamps_pass_through_bit_exact():
    t = 0.1 + np.arange(300) * 0.01
    chans = [_chan(1, t), _chan(2, t)]
    meta = LogMeta(source="x")
    out_t, cols = assemble(chans, meta)
    assert out_t is t or np.array_equal(out_t, t)
    assert np.array_equal(cols["imu2_omega"], chans[1].columns["imu2_omega"])


def test_out_of_order_mcap_stamps_are_sorted_and_repeats_dropped():
    t = np.arange(100) * 0.01
    ts = t.copy()
    ts[[10, 11]] = ts[[11, 10]]
    ts = np.insert(ts, 50, ts[50])  # one repeated stamp
    c = _chan(1, ts)
    meta = LogMeta(source="x")
    out_t, cols = assemble([c], meta, strict_order=False)
    assert np.array_equal(out_t, t)
    fx, _, _ = _lin(1)
    assert np.allclose(cols["imu1_f_xi"], fx(t))
    assert any("1 out-of-order stamps sorted, 1 repeated stamps dropped" in w for w in meta.warnings)


def test_channels_without_overlap_are_refused():
    with pytest.raises(InputError, match="do not overlap"):
        assemble([_chan(1, np.arange(100) * 0.01), _chan(2, 5 + np.arange(100) * 0.01)],
                 LogMeta(source="x"))


def test_jittered_topics_in_json_mcap(tmp_path):
    """Per-topic stamps written with the mcap package directly, read through read_log."""
    from mcap.writer import Writer
    rng = np.random.default_rng(5)
    p = tmp_path / "jit.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("tcpest.ImuSample", "jsonschema", b"{}")
        stamps = {}
        for i in (1, 2, 3):
            cid = w.register_channel(f"/tcpest/imu/seg{i}", "json", sid)
            ts = 2.0 + np.arange(600) * 0.01 + rng.uniform(0, 2e-3, 600) + 1e-3 * i
            stamps[i] = ts
            fx, fz, om = _lin(i)
            for tk in ts.tolist():
                ns = int(round(tk * 1e9))
                msg = {"f_xi": fx(ns * 1e-9), "f_zeta": fz(ns * 1e-9), "omega": om(ns * 1e-9)}
                w.add_message(cid, ns, json.dumps(msg).encode(), ns)  # no "t": log_time is used
        w.finish()
    log = read_log(p)
    assert log.meta.format == "mcap-json" and log.n_segments == 3
    assert "resampled" in log.meta.time_base
    for i in (1, 2, 3):
        fx, fz, om = _lin(i)
        assert np.allclose(log.f_xi[:, i - 1], fx(log.t), atol=1e-9)
        assert np.allclose(log.omega[:, i - 1], om(log.t), atol=1e-9)
    assert log.t[0] >= max(s[0] for s in stamps.values()) - 1e-9
    assert np.allclose(np.diff(log.t), log.dt, atol=1e-9)
