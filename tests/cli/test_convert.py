"""`tcpest convert`: CSV <-> JSON MCAP, ROS 2 input only, never overwrite without --force."""
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
from io_fixtures import make_log  # noqa: E402
from tcpest.boom import load_boom  # noqa: E402
from tcpest.io import read_log, write_log  # noqa: E402
from tcpest.io.mcap_ros2 import write_ros2_imu  # noqa: E402
from tcpest_cli.main import main  # noqa: E402


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tcpest_cli", *map(str, args)],
                          capture_output=True, text=True)


def test_csv_to_mcap_to_csv_exact(tmp_path):
    a = tmp_path / "a.csv"
    write_log(make_log(n=400), a)
    assert main(["convert", str(a), str(tmp_path / "a.mcap")]) == 0
    assert main(["convert", str(tmp_path / "a.mcap"), str(tmp_path / "b.csv")]) == 0
    assert a.read_text() == (tmp_path / "b.csv").read_text()


def test_batch_variant(tmp_path):
    a = tmp_path / "a.csv"
    write_log(make_log(n=400), a)
    assert main(["convert", str(a), str(tmp_path / "b.mcap"), "--batch", "1"]) == 0
    la, lb = read_log(a), read_log(tmp_path / "b.mcap")
    assert all(np.array_equal(v, lb.columns()[k]) for k, v in la.columns().items())


def test_ros2_input(tmp_path):
    boom = load_boom(None)
    log = make_log(boom, n=300)
    r = write_ros2_imu(tmp_path / "r.mcap", log, boom)
    assert main(["convert", str(r), str(tmp_path / "r.csv")]) == 0
    back = read_log(tmp_path / "r.csv")
    assert np.array_equal(back.f_zeta, log.f_zeta) and np.array_equal(back.omega, log.omega)


def test_ros2_output(tmp_path):
    """--to ros2 writes sensor_msgs/msg/Imu with the boom's mapping; it reads back identically."""
    a = tmp_path / "a.csv"
    log = make_log(n=300)
    write_log(log, a)
    r = _cli("convert", a, tmp_path / "o.mcap", "--to", "ros2")
    assert r.returncode == 0, r.stderr
    assert "tcpest: warning:" in r.stderr and "truth/extra column(s) not written" in r.stderr
    back = read_log(tmp_path / "o.mcap")
    assert back.meta.format == "mcap-ros2" and not back.truth
    for name in ("f_xi", "f_zeta", "omega", "tcp_f_xi", "tcp_f_zeta", "tcp_omega"):
        assert np.array_equal(getattr(back, name), getattr(log, name))
    assert main(["convert", str(a), str(tmp_path / "t.mcap"), "--to", "ros2", "--with-truth"]) == 0
    back = read_log(tmp_path / "t.mcap")
    assert np.array_equal(back.truth["true_y_tcp"], log.truth["true_y_tcp"])
    r = _cli("convert", a, tmp_path / "o.csv", "--to", "ros2")
    assert r.returncode == 2 and "to match --to ros2" in r.stderr and "Traceback" not in r.stderr
    r = _cli("convert", a, tmp_path / "x.mcap", "--with-truth")
    assert r.returncode == 2 and "--with-truth is for --to ros2" in r.stderr


def test_convert_window_and_rosbag2_input(tmp_path):
    boom = load_boom(None)
    log = make_log(boom, n=800, t0=50.0)
    bag = tmp_path / "bag"
    bag.mkdir()
    write_ros2_imu(bag / "bag_0.mcap", log.window(None, 54.0), boom)
    write_ros2_imu(bag / "bag_1.mcap", log.window(54.0), boom)
    out = tmp_path / "cut.csv"
    assert main(["convert", str(bag), str(out), "--start", "53", "--end", "+5"]) == 0
    back = read_log(out)
    assert back.t[0] == 53.0 and back.n_samples == 200 and back.meta.gaps == []
    ref = log.window(53.0, 55.0)
    assert np.array_equal(back.omega, ref.omega) and np.array_equal(back.f_xi, ref.f_xi)


def test_never_overwrites_without_force(tmp_path):
    a = tmp_path / "a.csv"
    write_log(make_log(n=50), a)
    out = tmp_path / "o.mcap"
    out.write_bytes(b"precious")
    r = _cli("convert", a, out)
    assert r.returncode == 2 and "already exists; use --force" in r.stderr
    assert out.read_bytes() == b"precious"
    # a file tcpest did not write is never replaced, not even with --force
    r = _cli("convert", a, out, "--force")
    assert r.returncode == 2 and "not written by tcpest" in r.stderr and "Traceback" not in r.stderr
    assert out.read_bytes() == b"precious"
    mine = tmp_path / "mine.mcap"
    assert _cli("convert", a, mine).returncode == 0
    assert _cli("convert", a, mine, "--force").returncode == 0  # its own output: replaced
    assert read_log(mine).n_samples == 50


def test_input_is_never_the_output(tmp_path):
    a = tmp_path / "a.csv"
    write_log(make_log(n=50), a)
    before = a.read_bytes()
    r = _cli("convert", a, a, "--force")
    assert r.returncode == 2 and "the input is never modified" in r.stderr
    assert a.read_bytes() == before


def test_bad_extension_and_bad_input(tmp_path):
    a = tmp_path / "a.csv"
    write_log(make_log(n=50), a)
    r = _cli("convert", a, tmp_path / "o.txt")
    assert r.returncode == 2 and "must end in .csv" in r.stderr
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n1,2\n")
    r = _cli("convert", bad, tmp_path / "o.mcap")
    assert r.returncode == 2 and "missing required columns" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o.mcap").exists()
    assert list(tmp_path.glob(".o.mcap*")) == []  # no temp file left behind


def test_three_axis_round_trips_between_all_formats(tmp_path):
    """A 3-axis log with a slew column: CSV -> JSON MCAP -> CSV is the same file byte for byte;
    CSV -> ROS 2 (--with-truth) -> JSON MCAP -> CSV keeps every IMU axis bit for bit."""
    from io_fixtures import make_log3
    log = make_log3(n=400)
    log.extra["slew_rate"] = log.truth["true_slew_rate"] + 1e-3
    a = write_log(log, tmp_path / "a.csv")
    assert main(["convert", str(a), str(tmp_path / "a.mcap")]) == 0
    assert main(["convert", str(tmp_path / "a.mcap"), str(tmp_path / "b.csv")]) == 0
    assert a.read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert main(["convert", str(a), str(tmp_path / "r.mcap"), "--to", "ros2", "--with-truth",
                 "--sensor-check", "warn"]) == 0
    assert main(["convert", str(tmp_path / "r.mcap"), str(tmp_path / "r2.mcap"),
                 "--sensor-check", "warn"]) == 0
    assert main(["convert", str(tmp_path / "r2.mcap"), str(tmp_path / "c.csv"),
                 "--sensor-check", "warn"]) == 0
    back = read_log(tmp_path / "c.csv", sensor_check="warn")
    assert back.has_axes3
    for k, v in log.columns().items():
        if k != "t":
            assert np.array_equal(back.columns()[k], v), k
    assert np.allclose(back.t, log.t, rtol=0, atol=1e-9)


def test_conversion_keeps_the_data_as_recorded_so_a_read_applies_the_mounting_once(tmp_path):
    """The slewing sample's boom file turns its IMUs out of the plane (roll_deg, yaw_deg):
    converted with it and read back with it, the log is the one read from the original
    (the rotation applied once, by the read, not also by the conversion)."""
    import numpy as np

    from tcpest.boom import load_boom
    from tcpest.io import read_log
    repo = Path(__file__).resolve().parents[2]
    src = repo / "sample_logs" / "slewing" / "slew.mcap"
    boom_file = repo / "sample_logs" / "slewing" / "boom.toml"
    boom = load_boom(boom_file)
    assert any(s.roll_deg or s.yaw_deg for s in boom.imus)
    out = tmp_path / "slew.csv"
    assert main(["convert", str(src), str(out), "--boom", str(boom_file), "-q"]) == 0
    a, b = (read_log(p, boom, sensor_check="warn") for p in (src, out))
    for name in ("f_xi", "f_zeta", "omega", "f_n", "omega_xi", "omega_zeta"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-9)
