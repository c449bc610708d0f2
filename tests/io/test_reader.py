"""Format sniffing and the clear errors for files that are not logs at all."""
import pytest

from io_fixtures import make_log
from tcpest.errors import InputError, UsageError
from tcpest.io import read_log, sniff_format, write_log


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"nope\.csv: file not found"):
        read_log(tmp_path / "nope.csv")


def test_empty_file(tmp_path):
    (tmp_path / "e.csv").write_bytes(b"")
    with pytest.raises(InputError, match=r"e\.csv: empty file \(0 bytes\)"):
        read_log(tmp_path / "e.csv")


def test_directory(tmp_path):
    with pytest.raises(InputError, match="is a directory"):
        read_log(tmp_path)


@pytest.mark.parametrize("content", [b"\x89PNG\r\n\x1a\n" + bytes(200), b"\xff\xfe\xfd\xfc" * 100,
                                     bytes(range(256)) * 4])
def test_binary_is_not_csv_or_mcap(tmp_path, content):
    p = tmp_path / "x.dat"
    p.write_bytes(content)
    with pytest.raises(InputError, match=r"x\.dat: not a CSV or MCAP file"):
        read_log(p)


def test_text_that_is_not_a_canonical_csv(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("hello world\nthis is not a log\n")
    with pytest.raises(InputError, match="missing required columns: t, imu1_f_xi"):
        read_log(p)


def test_sniff_by_content_not_extension(tmp_path):
    log = make_log(n=50)
    write_log(log, tmp_path / "a.mcap")
    (tmp_path / "a.csv").write_bytes((tmp_path / "a.mcap").read_bytes())
    assert sniff_format(tmp_path / "a.csv") == "mcap"
    assert read_log(tmp_path / "a.csv").meta.format == "mcap-json"


def test_write_log_unknown_extension(tmp_path):
    with pytest.raises(UsageError, match="unknown output format '.txt'"):
        write_log(make_log(n=10), tmp_path / "x.txt")


def test_read_log_window_equals_the_window_of_the_whole_log(tmp_path):
    import numpy as np
    log = make_log(n=1000)
    p = tmp_path / "a.csv"
    write_log(log, p)
    w = read_log(p, start=2.0, end="+7.5")
    ref = read_log(p).window(2.0, "+7.5")
    np.testing.assert_array_equal(w.t, ref.t)
    np.testing.assert_array_equal(w.omega, ref.omega)
    assert w.t[0] == 2.0 and w.t[-1] == pytest.approx(7.49) and w.meta.window["start"] == 2.0
    assert w.meta.attrs["read_options"]["end"] == "+7.5"
    with pytest.raises(InputError, match=r"a\.csv: window start 20 s is after the last sample "
                                         r"\(the log spans 0 \.\. 9\.99 s\)"):
        read_log(p, start=20)


def test_unknown_sensor_check_mode(tmp_path):
    with pytest.raises(UsageError, match="unknown sensor_check 'off'"):
        read_log(tmp_path / "x.csv", sensor_check="off")


# --- mounting: [calibration] offsets and [[imu]] roll/yaw on 3-axis data ----------------------------
def _mounting_boom(roll, yaw, offsets=None, tcp_offset=0.0):
    from tcpest.boom import boom_from_dict
    from io_fixtures import boom_n
    data = {"boom": {"base_height": 3.0, "segment_lengths": [6.0] * 3},
            "imu": [{"role": s.role, "topic": s.topic, "roll_deg": r, "yaw_deg": y}
                    for s, r, y in zip(boom_n(3).imus, roll, yaw)]}
    if offsets is not None:
        data["calibration"] = {"imu_offsets_deg": offsets, "tcp_imu_offset_deg": tcp_offset}
    return boom_from_dict(data, source="mount.toml")


def _as_mounted(log, boom):
    """The log as IMUs mounted with the boom's offsets, roll and yaw would read it: v_imu =
    R.T v_boom with R = mounting_rotation (the reader must undo exactly this)."""
    import dataclasses
    import math

    import numpy as np
    from tcpest.conventions import mounting_rotation
    cal = boom.calibration
    out = {}
    for role, *_ in log.imus():
        i = None if role == "tcp" else int(role[3:]) - 1
        spec = boom.imu_for_role(role)
        off = 0.0 if cal is None else (cal.tcp_imu_offset_deg if i is None else cal.imu_offsets_deg[i])
        roll, yaw = (0.0, 0.0) if spec is None else (spec.roll_deg, spec.yaw_deg)
        r = mounting_rotation(math.radians(off), math.radians(roll), math.radians(yaw))
        get = (lambda k: getattr(log, f"tcp_{k}")) if i is None else (lambda k: getattr(log, k)[:, i])
        f = r.T @ np.array([get("f_xi"), get("f_zeta"), get("f_n")])
        w = r.T @ np.array([get("omega_xi"), get("omega_zeta"), get("omega")])
        for k, v in zip(("f_xi", "f_zeta", "f_n", "omega_xi", "omega_zeta", "omega"), (*f, *w)):
            if i is None:
                out[f"tcp_{k}"] = v
            else:
                out.setdefault(k, getattr(log, k).copy())[:, i] = v
    return dataclasses.replace(log, **out)


def test_roll_and_yaw_rotate_the_three_axis_data_into_boom_axes(tmp_path):
    import numpy as np
    from io_fixtures import make_log3
    boom = _mounting_boom([2.0, -1.5, 0.0], [1.0, 3.0, -2.5], offsets=[0.4, -0.3, 0.2], tcp_offset=0.5)
    log = make_log3(_mounting_boom([0] * 3, [0] * 3), n=300)
    p = write_log(_as_mounted(log, boom), tmp_path / "m.csv")
    back = read_log(p, boom, sensor_check="warn")
    for k in ("f_xi", "f_zeta", "f_n", "omega_xi", "omega_zeta", "omega", "tcp_f_xi",
              "tcp_f_zeta", "tcp_f_n", "tcp_omega_xi", "tcp_omega_zeta", "tcp_omega"):
        assert np.allclose(getattr(back, k), getattr(log, k), rtol=0, atol=1e-12), k
    assert back.meta.attrs["mounting"]["seg2"] == {"roll_deg": -1.5, "yaw_deg": 3.0}
    assert "seg3" in back.meta.attrs["mounting"] and "tcp" not in back.meta.attrs["mounting"]


def test_offsets_on_three_axis_data_keep_the_planar_correction(tmp_path):
    """roll = yaw = 0: f_xi, f_zeta are corrected exactly as for a planar log (bit for bit),
    omega_xi/omega_zeta turn with the offset, f_n and omega stay."""
    import numpy as np
    from io_fixtures import make_log3
    boom = _mounting_boom([0] * 3, [0] * 3, offsets=[0.4, -0.3, 0.2], tcp_offset=0.5)
    log = make_log3(boom, n=300)
    p3 = write_log(log, tmp_path / "three.csv")
    planar = {k: v for k, v in log.columns().items()
              if not k.endswith(("_f_n", "_omega_xi", "_omega_zeta"))}
    from tcpest.log import SensorLog
    p2 = write_log(SensorLog.from_columns(planar, log.meta), tmp_path / "planar.csv")
    a, b = read_log(p3, boom, sensor_check="warn"), read_log(p2, boom, sensor_check="warn")
    for k in ("f_xi", "f_zeta", "omega", "tcp_f_xi", "tcp_f_zeta"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert np.array_equal(a.f_n, log.f_n) and np.array_equal(a.omega, log.omega)
    c, s = np.cos(np.radians(-0.3)), np.sin(np.radians(-0.3))
    assert np.allclose(a.omega_xi[:, 1], c * log.omega_xi[:, 1] - s * log.omega_zeta[:, 1], atol=1e-15)


def test_roll_on_a_planar_log_is_not_applied_with_a_warning(tmp_path):
    import numpy as np
    from io_fixtures import make_log
    boom = _mounting_boom([2.0, 0.0, 0.0], [0.0] * 3)
    log = make_log(_mounting_boom([0] * 3, [0] * 3), n=300)
    p = write_log(log, tmp_path / "p.csv")
    with pytest.warns(Warning, match=r"p\.csv: \[\[imu\]\] seg1 roll_deg = 2, yaw_deg = 0 not "
                                     r"applied: the log has no 3-axis data for seg1"):
        back = read_log(p, boom)
    assert np.array_equal(back.f_xi, log.f_xi) and "mounting" not in back.meta.attrs
