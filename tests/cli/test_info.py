"""`tcpest info`: text and JSON output, exit codes, one-line errors without traceback."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "io"))
from io_fixtures import boom_n, make_log  # noqa: E402
from tcpest.io import write_log  # noqa: E402
from tcpest.io.mcap_ros2 import write_ros2_imu  # noqa: E402
from tcpest_cli.main import main  # noqa: E402


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tcpest_cli", *map(str, args)],
                          capture_output=True, text=True)


def test_info_csv_text(tmp_path, capsys):
    p = tmp_path / "a.csv"
    write_log(make_log(n=500), p)
    assert main(["info", str(p)]) == 0
    out = capsys.readouterr().out
    assert "format:     csv" in out and "500 samples at 100 Hz" in out
    assert "4 segment IMUs, TCP IMU with gyro" in out and "true_y_tcp" in out
    assert "gaps:       none" in out


def test_info_json_ros2_with_boom_file(tmp_path, capsys):
    boom = boom_n(3)
    toml = tmp_path / "b.toml"
    toml.write_text("[boom]\nbase_height = 3.0\nsegment_lengths = [6.0, 6.0, 6.0]\n" + "".join(
        f'[[imu]]\nrole = "{r}"\ntopic = "/b/{r}/imu"\nxi = "+x"\nzeta = "+z"\nomega = "-y"\n'
        for r in ("seg1", "seg2", "seg3", "tcp")))
    p = write_ros2_imu(tmp_path / "r.mcap", make_log(boom, n=300), boom)
    assert main(["info", str(p), "--boom", str(toml), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["format"] == "mcap-ros2" and d["log"]["segments"] == 3 and d["log"]["samples"] == 300
    assert [c["messages"] for c in d["mcap"]["channels"]] == [300] * 4


def test_info_any_mcap(tmp_path):
    from mcap.writer import Writer
    p = tmp_path / "x.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start()
        c = w.register_channel("/chatter", "json", w.register_schema("S", "jsonschema", b"{}"))
        w.add_message(c, 1, b"{}", 1)
        w.finish()
    r = _cli("info", p)
    assert r.returncode == 0 and "/chatter" in r.stdout and r.stderr == ""


def test_info_damaged_mcap_warns_on_stderr(tmp_path):
    p = tmp_path / "a.mcap"
    write_log(make_log(n=3000), p)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    r = _cli("info", cut)
    assert r.returncode == 0
    assert "tcpest: warning:" in r.stderr and "recovered" in r.stderr and "byte offset" in r.stderr


@pytest.mark.parametrize("setup, msg", [
    (lambda d: d / "missing.csv", "file not found"),
    (lambda d: (d / "e.csv").write_bytes(b"") and d / "e.csv" or d / "e.csv", "empty file"),
    (lambda d: (d / "p.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64)) and d / "p.png", "not a CSV or MCAP"),
    (lambda d: (d / "c.csv").write_text("t,imu1_f_xi\n0,1\n") and d / "c.csv",
     "missing required columns: imu1_f_zeta, imu1_omega"),
])
def test_bad_inputs_exit_2_one_line(tmp_path, setup, msg):
    p = setup(tmp_path)
    r = _cli("info", p)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcpest: error: ") and msg in lines[0]
    assert str(p.name) in lines[0]


def test_bad_boom_file_exit_2(tmp_path):
    p = tmp_path / "a.csv"
    write_log(make_log(n=100), p)
    b = tmp_path / "b.toml"
    b.write_text("[boom]\nsegment_lengths = [1.0]\n")
    r = _cli("info", p, "--boom", b)
    assert r.returncode == 2 and "missing key [boom].base_height" in r.stderr
    assert "Traceback" not in r.stderr


def test_units_option(tmp_path, capsys):
    """g data: `info` reports the finding and the fix, and never refuses; --accel-units g reads it."""
    from tcpest.conventions import G
    from tcpest.log import LogMeta, SensorLog
    log = make_log(n=200)
    cols = {k: (v / G if k.endswith(("_f_xi", "_f_zeta")) and not k.startswith("true") else v)
            for k, v in log.columns().items()}
    p = tmp_path / "g.csv"
    write_log(SensorLog.from_columns(cols, LogMeta()), p)
    assert main(["info", str(p)]) == 0
    cap = capsys.readouterr()
    assert "pass --accel-units g" in cap.err and "pass --accel-units g" in cap.out
    assert main(["info", str(p), "--accel-units", "g"]) == 0
    assert "--accel-units g" not in capsys.readouterr().err


REPO = Path(__file__).resolve().parents[2]


def test_info_prints_the_sensor_check_and_never_refuses(tmp_path, capsys):
    import numpy as np
    import pandas as pd
    df = pd.read_csv(REPO / "sample_logs" / "pose1.csv")
    for c in [c for c in df.columns if c.endswith("_omega")]:
        df[c] = df[c] * (180 / np.pi)
    p = tmp_path / "deg.csv"
    df.to_csv(p, index=False)
    assert main(["info", str(p)]) == 0
    cap = capsys.readouterr()
    assert "sensor check (gyro vs accelerometer inclination" in cap.out
    assert "seg1  ERROR" in cap.out and "deg/s read as rad/s" not in cap.out
    assert "gyro rates look like deg/s" in cap.err and "pass --gyro-units deg/s" in cap.err
    assert main(["info", str(p), "--gyro-units", "deg/s", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    checks = d["log"]["sensor_check"]
    assert [c["imu"] for c in checks] == ["seg1", "seg2", "seg3", "seg4", "tcp"]
    assert all(c["verdict"] == "ok" for c in checks)  # seg1 by its sign rule, the others by
    assert [c["band_name"] for c in checks] == ["vibration"] + ["kinematics"] * 4  # the boom's kinematics
    assert set(checks[0]) >= {"imu", "verdict", "gain", "coherence", "band", "message"}
    r = _cli("run", p, "--out", tmp_path / "run", "-q")
    assert r.returncode == 2 and r.stderr.count("tcpest: error:") == 1
    assert "gyro rates look like deg/s" in r.stderr and not (tmp_path / "run").exists()


def test_info_window(tmp_path, capsys):
    p = tmp_path / "a.csv"
    write_log(make_log(n=1000), p)
    assert main(["info", str(p), "--start", "+2", "--end", "6.5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["log"]["samples"] == 450 and d["log"]["t_start"] == 2.0
    assert d["log"]["window"]["requested"] == ["+2", 6.5]
    assert main(["info", str(p), "--start", "3", "--end", "4"]) == 0
    assert "window:     3 .. 3.99 s, 100 of 1000 samples (log 0 .. 9.99 s)" in capsys.readouterr().out
    r = _cli("info", p, "--start", "abc")
    assert r.returncode == 2 and "'abc' is not a time in seconds" in r.stderr
    r = _cli("info", p, "--start", "50")
    assert r.returncode == 2 and r.stderr.strip().startswith(f"tcpest: error: {p}: window start 50 s")


def test_info_lists_the_parts_of_a_rosbag2_folder(tmp_path, capsys):
    from tcpest.boom import load_boom
    boom = load_boom(None)
    bag = tmp_path / "rec"
    bag.mkdir()
    log = make_log(boom, n=600, t0=10.0)
    write_ros2_imu(bag / "rec_0.mcap", log.window(None, 13.0), boom)
    write_ros2_imu(bag / "rec_1.mcap", log.window(13.0), boom)
    assert main(["info", str(bag)]) == 0
    cap = capsys.readouterr()
    assert "format:     rosbag2" in cap.out and "parts:      2 MCAP file(s), in file index order" in cap.out
    assert f"{bag / 'rec_0.mcap'}: 1500 messages, 10.000 .. 12.990 s" in cap.out
    assert "600 samples at 100 Hz" in cap.out
    assert "metadata.yaml: missing; parts taken in the order of their index" in cap.err


from shared_data import CONFORMANCE, require  # noqa: E402


def test_info_on_conformance_files(capsys):
    require(CONFORMANCE, "../shared/mcap-conformance")
    # describe() is checked on all 416 in tests/io/test_mcap_scan.py; here the text output
    # of every 8th file (all six inputs, all feature combinations' kinds)
    files = sorted(CONFORMANCE.glob("*/*.mcap"))[::8]
    assert {p.parent.name for p in files} == {p.name for p in CONFORMANCE.iterdir() if p.is_dir()}
    failed = [p.name for p in files if main(["info", str(p)]) != 0]
    out = capsys.readouterr().out
    assert failed == [] and out.count("channels:") == len(files)


def test_info_says_whether_the_imus_are_three_axis(tmp_path, capsys):
    from io_fixtures import make_log3
    boom = boom_n(3)
    p = write_ros2_imu(tmp_path / "r.mcap", make_log3(boom, n=300), boom)
    q = write_log(make_log(boom, n=300), tmp_path / "planar.csv")
    toml = tmp_path / "b.toml"
    toml.write_text("[boom]\nbase_height = 3.0\nsegment_lengths = [6.0, 6.0, 6.0]\n" + "".join(
        f'[[imu]]\nrole = "{r}"\ntopic = "/b/{r}/imu"\n' for r in ("seg1", "seg2", "seg3", "tcp")))
    assert main(["info", str(p), "--boom", str(toml)]) == 0
    out = capsys.readouterr().out
    assert "3-axis:     yes, segment IMUs: f_n, omega_xi, omega_zeta; TCP IMU: f_n, omega_xi, omega_zeta" in out
    assert main(["info", str(p), "--boom", str(toml), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["log"]["axes3"] == {"segments": ["f_n", "omega_xi", "omega_zeta"],
                                 "tcp": ["f_n", "omega_xi", "omega_zeta"]}
    assert main(["info", str(q)]) == 0
    assert "3-axis:     no (planar segment IMUs); TCP IMU: planar" in capsys.readouterr().out
