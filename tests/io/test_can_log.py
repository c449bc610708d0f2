"""CAN recordings (BLF, ASC, candump, TRC, MF4) written by python-can and asammdf, read by
tcpest: decoded values against the values the nodes sent, units, time base, counts, bad input."""
import shutil

import numpy as np
import pytest

pytest.importorskip("can")
pytest.importorskip("cantools")
pytest.importorskip("asammdf")

import can  # noqa: E402
from can_fixtures import (BOOM, DBC, GYRO_AFTER, LATENCY, boom_log, expected, messages, sample_boom,  # noqa: E402
                          write, write_mf4_bus_logging)

from tcpest.boom import boom_from_dict, load_boom  # noqa: E402
from tcpest.errors import ConfigError, InputError  # noqa: E402
from tcpest.io import find_logs, is_log_path, read_log, sniff_format  # noqa: E402
from tcpest.io.signal_units import unit_factor  # noqa: E402

ACC_Q, GYRO_Q = 0.0005, np.radians(0.005)  # half a bit of the int16 signals (m/s^2, rad/s)
COLUMNS = [(node, col) for node in range(1, 5)
           for col in (f"imu{node}_f_xi", f"imu{node}_f_zeta", f"imu{node}_omega")] + \
          [(5, "tcp_f_xi"), (5, "tcp_f_zeta"), (5, "tcp_omega")]


@pytest.fixture(scope="module")
def truth():
    return boom_log()


@pytest.fixture(scope="module")
def recordings(truth, tmp_path_factory):
    d = tmp_path_factory.mktemp("can")
    msgs = messages(truth)
    files = {ext: write(d / f"rec.{ext}", msgs) for ext in ("blf", "asc", "log", "trc", "mf4")}
    files["bus.mf4"] = write_mf4_bus_logging(d / "bus.mf4", msgs)
    return files


def _check_values(log, truth, tol_t=1e-6):
    cols = log.columns()
    for node, col in COLUMNS:
        # the value error of a time-stamp rounding is |df/dt| * tol_t (small here)
        tol = (GYRO_Q if "omega" in col else ACC_Q) + tol_t * 5
        np.testing.assert_allclose(cols[col], expected(truth, node, col, log.t), rtol=0, atol=tol,
                                   err_msg=col)


@pytest.mark.parametrize("ext", ["blf", "asc", "log", "trc", "mf4", "bus.mf4"])
def test_each_format_gives_the_values_the_nodes_sent(recordings, truth, ext):
    """Every value within half a bit of what the node encoded, on the grid of the time base
    (frames of each node at their own stamps, linearly interpolated), gyro converted from deg/s."""
    log = read_log(recordings[ext], sample_boom())
    assert log.meta.format == {"log": "candump", "bus.mf4": "mf4"}.get(ext, ext)
    assert log.n_segments == 4 and log.has_tcp and log.tcp_omega is not None
    assert log.dt == pytest.approx(0.01, rel=1e-4)
    # the grid starts at the latest first frame (node 4's rate frame)
    assert log.t[0] == pytest.approx(max(LATENCY) + GYRO_AFTER, abs=2e-6)
    assert log.meta.time_base.startswith("resampled: channels (IMU1_ACC, IMU1_GYR")
    _check_values(log, truth)
    assert log.meta.channel_info["roles"]["tcp"] == ["f_xi = -IMU5_ACC.AccX",
                                                     "f_zeta = +IMU5_ACC.AccY",
                                                     "omega = -IMU5_GYR.GyrZ"]
    info = log.meta.channel_info["channels"]
    assert set(info) == {f"IMU{n}_{k}" for n in range(1, 6) for k in ("ACC", "GYR")}
    assert all(v["samples"] == truth.n_samples for v in info.values())


def test_blf_is_detected_by_content_not_extension(recordings, tmp_path):
    p = tmp_path / "recording.bin"
    shutil.copy(recordings["blf"], p)
    assert sniff_format(p) == "blf"
    assert read_log(p, sample_boom()).n_samples > 300
    fake = tmp_path / "fake.blf"
    fake.write_text("t,imu1_f_xi\n0,1\n")
    with pytest.raises(InputError, match="fake.blf: not a BLF file"):
        sniff_format(fake)


def test_find_logs_lists_bus_recordings(recordings, tmp_path):
    for ext in ("blf", "asc", "log", "trc", "mf4"):
        shutil.copy(recordings[ext], tmp_path / f"r.{ext}")
    (tmp_path / "notes.log").write_text("some text log of a build\n")
    found = [p.name for p in find_logs(tmp_path)]
    assert found == ["r.asc", "r.blf", "r.log", "r.mf4", "r.trc"]
    assert not is_log_path(tmp_path / "notes.log") and is_log_path(tmp_path / "r.log")


def test_other_ids_error_and_remote_frames_are_counted(truth, tmp_path):
    extra = [can.Message(timestamp=0.5 + 0.1 * k, arbitration_id=0x18F00400, is_extended_id=True,
                         data=bytes(8), channel=0) for k in range(20)]
    extra += [can.Message(timestamp=1.01, is_error_frame=True, arbitration_id=0, channel=0),
              can.Message(timestamp=1.02, is_error_frame=True, arbitration_id=0, channel=0),
              can.Message(timestamp=1.03, is_remote_frame=True, arbitration_id=0x185,
                          is_extended_id=False, dlc=8, channel=0)]
    p = write(tmp_path / "r.blf", messages(truth, extra=extra))
    log = read_log(p, sample_boom())
    rep = log.meta.channel_info["can"]
    assert rep["other_ids"] == {"0x18F00400x": 20} and rep["other_frames"] == 20
    assert rep["error_frames"] == 2 and rep["remote_frames"] == {"0x185": 1}
    assert any("2 error frame(s) and 1 remote frame(s)" in w for w in log.meta.warnings)
    _check_values(log, truth)


def test_lost_frames_are_bridged_and_an_outage_is_a_gap(truth, tmp_path):
    """One lost frame (an interval of 2 periods) is interpolated over, as every channel's short
    hole; node 2 silent for 10 periods is a gap of the time base (both stated in info)."""
    drop = lambda node, k: (node == 3 and k == 100) or (node == 2 and 200 <= k < 210)  # noqa: E731
    p = write(tmp_path / "r.blf", messages(truth, drop=drop))
    log = read_log(p, sample_boom())
    assert len(log.meta.gaps) == 1
    g = log.meta.gaps[0]
    assert g.t_before < truth.t[200] + LATENCY[1] and g.t_after > truth.t[209] + LATENCY[1]
    msgs = log.meta.channel_info["can"]["messages"]
    assert msgs["IMU3_ACC"]["lost_frames"] == 1 and msgs["IMU3_ACC"]["gaps"] == 0
    assert msgs["IMU2_ACC"]["lost_frames"] == 10 and msgs["IMU2_ACC"]["gaps"] == 1
    cols = log.columns()
    np.testing.assert_allclose(cols["imu3_f_xi"], expected(truth, 3, "imu3_f_xi", log.t),
                               atol=ACC_Q + 0.05)  # the hole: a chord over 20 ms of noise


def test_unit_table_spellings():
    g = 9.81
    for u, f in (("m/s^2", 1.0), ("m/s²", 1.0), ("m/s/s", 1.0), ("M/S2", 1.0), ("g", g),
                 ("mg", g / 1e3), ("m s-2", 1.0)):
        assert unit_factor(u, "accel") == pytest.approx(f), u
    for u, f in (("rad/s", 1.0), ("rad/sec", 1.0), ("deg/s", np.pi / 180), ("°/s", np.pi / 180),
                 ("dps", np.pi / 180), ("deg/sec", np.pi / 180), ("mdeg/s", np.pi / 180e3)):
        assert unit_factor(u, "gyro") == pytest.approx(f), u
    assert unit_factor("rps", "gyro") is None and unit_factor("deg/s", "accel") is None


def _boom_with(tmp_path, dbc_text=None, **imu1):
    """The sample boom with its database copied (or replaced by ``dbc_text``) and seg1's
    mapping changed."""
    dbc = tmp_path / "imu.dbc"
    dbc.write_text(dbc_text if dbc_text is not None else DBC.read_text())
    text = BOOM.read_text()
    for key, val in imu1.items():
        old = {"xi": '"+IMU1_ACC.AccX"', "zeta": '"+IMU1_ACC.AccY"', "omega": '"+IMU1_GYR.GyrZ"'}[key]
        text = text.replace(f"{key} = {old}", f"{key} = {val}", 1)
    (tmp_path / "boom.toml").write_text(text)
    return load_boom(tmp_path / "boom.toml")


def test_unknown_unit_is_an_error_unless_stated(recordings, truth, tmp_path):
    boom = _boom_with(tmp_path, DBC.read_text().replace('"deg/s"', '"units"'))
    with pytest.raises(ConfigError, match=r"IMU1_GYR.GyrZ: unit 'units' is not in the table of "
                                          r"units .*--gyro-units"):
        read_log(recordings["blf"], boom)
    log = read_log(recordings["blf"], boom, gyro_units="deg/s")
    _check_values(log, truth)


def test_stated_units_beat_the_database(recordings, truth, tmp_path):
    """--gyro-units rad/s on deg/s signals: read as stated (57x too fast), with a warning."""
    log = read_log(recordings["blf"], sample_boom(), gyro_units="rad/s", sensor_check="warn")
    np.testing.assert_allclose(log.omega[:, 0], np.degrees(expected(truth, 1, "imu1_omega", log.t)),
                               atol=0.006)
    assert any("differs from --gyro-units rad/s" in w for w in log.meta.warnings)


def test_missing_signal_names_the_closest(recordings, tmp_path):
    boom = _boom_with(tmp_path, xi='"+IMU1_ACC.AcX"')
    with pytest.raises(ConfigError, match=r"signal IMU1_ACC.AcX is not in the CAN database\(s\) "
                                          r"\(closest: IMU1_ACC.AccX"):
        read_log(recordings["blf"], boom)


def test_database_that_does_not_parse(recordings, tmp_path):
    bad = DBC.read_text().replace('SG_ AccX : 0|16@1- (0.001,0) [-32.768|32.767]',
                                  'SG_ AccX : 0|16@1- (0.001,0) [-32.768|32.767', 1)
    boom = _boom_with(tmp_path, bad)
    with pytest.raises(ConfigError, match=r"imu.dbc: CAN database does not parse: .*line \d+"):
        read_log(recordings["blf"], boom)


def test_message_never_seen(truth, tmp_path):
    p = write(tmp_path / "r.blf", messages(truth, drop=lambda node, k: node == 4))
    with pytest.raises(InputError, match=r"message IMU4_ACC \(0x184\) .* never seen in the log "
                                         r"\(ids present: 0x181, 0x182, 0x183, 0x185"):
        read_log(p, sample_boom())


def test_fd_frames_of_a_mapped_id(truth, tmp_path):
    fd = [can.Message(timestamp=1.0, arbitration_id=0x183, is_extended_id=False, is_fd=True,
                      data=bytes(12), channel=0)]
    p = write(tmp_path / "r.blf", messages(truth, extra=fd))
    with pytest.raises(InputError, match=r"1 CAN FD frames of IMU3_ACC \(0x183\)"):
        read_log(p, sample_boom())


def test_clipping_signal_is_counted_and_warned(truth, tmp_path):
    log2 = boom_log()
    log2.omega[50:53, 0] = np.radians(327.67)  # a node saturates at the int16 field's end
    msgs = messages(log2)
    p = write(tmp_path / "r.blf", msgs)
    log = read_log(p, sample_boom(), sensor_check="warn")
    w = [x for x in log.meta.warnings if "IMU1_GYR.GyrZ: 3 of" in x]
    assert w and "raw limits of its 16-bit field (-32768: 0, 32767: 3)" in w[0]
    assert "-327.68 .. 327.67 deg/s" in w[0]


def test_truncated_blf_keeps_the_complete_prefix(recordings, truth, tmp_path):
    data = recordings["blf"].read_bytes()
    p = tmp_path / "cut.blf"
    p.write_bytes(data[:int(len(data) * 0.6)])
    log = read_log(p, sample_boom())
    assert any("damaged BLF file: cut short inside a container" in w for w in log.meta.warnings)
    assert 0.3 * truth.n_samples < log.n_samples < 0.9 * truth.n_samples
    cols = log.columns()
    for node, col in COLUMNS:
        np.testing.assert_allclose(cols[col], expected(truth, node, col, log.t), rtol=0,
                                   atol=GYRO_Q if "omega" in col else ACC_Q)


def test_truncated_asc_drops_the_cut_line(recordings, tmp_path):
    text = recordings["asc"].read_text()
    p = tmp_path / "cut.asc"
    p.write_text(text[:int(len(text) * 0.5)])
    log = read_log(p, sample_boom())
    assert any("last line is incomplete" in w for w in log.meta.warnings)
    assert log.n_samples > 100


def test_missing_extra_is_one_line(monkeypatch, recordings):
    import sys
    monkeypatch.setitem(sys.modules, "can", None)
    with pytest.raises(InputError, match=r"pip install 'tcpest\[can\]'"):
        read_log(recordings["asc"], sample_boom())


def test_boom_without_database_or_signals(recordings):
    with pytest.raises(ConfigError, match="no \\[\\[imu\\]\\] entry names CAN/MDF signals"):
        read_log(recordings["blf"])
    b = boom_from_dict({"boom": {"base_height": 4.0, "segment_lengths": [9.0, 8.0, 8.0, 7.5]},
                        "imu": [{"role": f"seg{i}", "xi": f"+IMU{i}_ACC.AccX",
                                 "zeta": f"+IMU{i}_ACC.AccY", "omega": f"+IMU{i}_GYR.GyrZ"}
                                for i in range(1, 5)]}, "b.toml")
    with pytest.raises(ConfigError, match=r"needs \[can\].dbc"):
        read_log(recordings["blf"], b)


def test_unfinalised_mf4_is_finalised_with_a_warning(recordings, truth, tmp_path):
    """An MDF4 its writer left unfinalised (UnFinMF, record counts not updated) reads as the
    finalised file, with a warning; the input is not modified."""
    data = bytearray(recordings["bus.mf4"].read_bytes())
    data[0:8] = b"UnFinMF "
    data[60:62] = (0x1 | 0x4).to_bytes(2, "little")  # update CG counters and the last DT length
    p = tmp_path / "unfin.mf4"
    p.write_bytes(bytes(data))
    log = read_log(p, sample_boom())
    assert any("not finalised by its writer" in w for w in log.meta.warnings)
    _check_values(log, truth)
    assert p.read_bytes() == bytes(data)


def test_mf4_cut_before_its_channel_descriptions_is_one_line(recordings, tmp_path, capfd):
    from tcpest_cli.main import main
    data = recordings["bus.mf4"].read_bytes()
    p = tmp_path / "cut.mf4"
    p.write_bytes(data[:len(data) // 2])
    with pytest.raises(InputError, match=r"cut.mf4: damaged MDF file .*channel descriptions are "
                                         r"lost .*nothing can be recovered"):
        read_log(p, sample_boom())
    capfd.readouterr()
    assert main(["run", str(p), "--boom", str(BOOM), "--out", str(tmp_path / "r")]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tcpest: error: ") and "Traceback" not in err[0]


def test_the_3_axis_keys_name_signals_too(tmp_path):
    """A 3-axis IMU on the bus: `normal`, `omega_xi`, `omega_zeta` name the third accelerometer
    signal and the two in-plane gyro signals (sensor z along the boom-plane normal, x along the
    segment: x y z right-handed); the log gets f_n, omega_xi, omega_zeta of every IMU, each
    within half a bit of what its node sent (gyros converted from deg/s)."""
    import cantools

    from io_fixtures import make_log3
    from tcpest.log import AXES3
    src = make_log3(sample_boom(), n=600, noise=0.02)
    db = cantools.database.load_file(str(DBC))
    msgs = []
    for node, (role, prefix, fx, fz, w) in enumerate(src.imus(), 1):
        s = -1.0 if role == "tcp" else 1.0  # node 5 turned half a turn about y (the sample's)
        cols = src.columns()
        acc = np.column_stack([s * fx, fz, s * cols[f"{prefix}_f_n"]])
        gyr = np.degrees(np.column_stack([s * cols[f"{prefix}_omega_xi"],
                                          cols[f"{prefix}_omega_zeta"], s * w]))
        ma, mg = db.get_message_by_name(f"IMU{node}_ACC"), db.get_message_by_name(f"IMU{node}_GYR")
        for k, t in enumerate(src.t):
            ts = float(t + LATENCY[node - 1])
            msgs.append(can.Message(timestamp=ts, arbitration_id=ma.frame_id, is_extended_id=False,
                                    data=ma.encode(dict(zip(("AccX", "AccY", "AccZ"), acc[k])))))
            msgs.append(can.Message(timestamp=ts + GYRO_AFTER, arbitration_id=mg.frame_id,
                                    is_extended_id=False,
                                    data=mg.encode(dict(zip(("GyrX", "GyrY", "GyrZ"), gyr[k])))))
    rec = write(tmp_path / "rec3.blf", sorted(msgs, key=lambda m: m.timestamp))
    text = BOOM.read_text().replace('dbc = "imu.dbc"', f'dbc = "{DBC}"')
    for node in range(1, 5):
        text = text.replace(f'omega = "+IMU{node}_GYR.GyrZ"\n',
                            f'omega = "+IMU{node}_GYR.GyrZ"\nnormal = "+IMU{node}_ACC.AccZ"\n'
                            f'omega_xi = "+IMU{node}_GYR.GyrX"\nomega_zeta = "+IMU{node}_GYR.GyrY"\n')
    text = text.replace('omega = "-IMU5_GYR.GyrZ"\n', 'omega = "-IMU5_GYR.GyrZ"\n'
                        'normal = "-IMU5_ACC.AccZ"\nomega_xi = "-IMU5_GYR.GyrX"\n'
                        'omega_zeta = "+IMU5_GYR.GyrY"\n')
    (tmp_path / "boom3.toml").write_text(text)
    log = read_log(rec, load_boom(tmp_path / "boom3.toml"), sensor_check="warn")
    assert log.has_axes3 and log.tcp_f_n is not None and log.tcp_omega_xi is not None
    got = log.columns()
    for node, (_, prefix, *_r) in enumerate(src.imus(), 1):
        for kind in AXES3:
            col = f"{prefix}_{kind}"
            tol = (GYRO_Q if "omega" in kind else ACC_Q) + 5e-6
            np.testing.assert_allclose(got[col], expected(src, node, col, log.t), rtol=0,
                                       atol=tol, err_msg=col)
    planar = read_log(rec, sample_boom(), sensor_check="warn")  # the planar mapping: no 3 axes
    assert not planar.has_axes3
