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
    from tcpest.conventions import G
    from tcpest.log import LogMeta, SensorLog
    log = make_log(n=200)
    cols = {k: (v / G if k.endswith(("_f_xi", "_f_zeta")) and not k.startswith("true") else v)
            for k, v in log.columns().items()}
    p = tmp_path / "g.csv"
    write_log(SensorLog.from_columns(cols, LogMeta()), p)
    assert main(["info", str(p)]) == 2
    assert "pass --accel-units g" in capsys.readouterr().err
    assert main(["info", str(p), "--accel-units", "g"]) == 0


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
