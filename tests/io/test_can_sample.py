"""The CAN sample (sample_logs/can/): its three files agree, tcpest's decoding equals cantools'
and asammdf's on every mapped signal, and the README walkthrough runs as written."""
import re
import shlex

import numpy as np
import pytest

can = pytest.importorskip("can")
cantools = pytest.importorskip("cantools")
pytest.importorskip("asammdf")

from can_fixtures import BOOM, DBC, REPO, sample_boom  # noqa: E402

from tcpest.io import read_log  # noqa: E402
from tcpest.io.can_frames import frames_from_messages  # noqa: E402
from tcpest.io.can_log import can_plan, frame_channels  # noqa: E402
from tcpest_cli.main import main  # noqa: E402

SAMPLE = REPO / "sample_logs" / "can"


def test_every_mapped_signal_decodes_as_cantools_does():
    """tcpest's vectorised decoding of pump.blf, frame by frame, against cantools'
    decode_message of the same frames (as python-can's BLFReader yields them)."""
    path = SAMPLE / "pump.blf"
    boom = sample_boom()
    plan, keys, _ = can_plan(path, boom, None, None)
    frames = frames_from_messages(can.BLFReader(str(path)), str(path))
    chans, _, _ = frame_channels(path, frames, plan, keys)
    db = cantools.database.load_file(str(DBC))
    got = {col: (c.t, v) for c in chans for col, v in c.columns.items()}
    assert len(got) == 15
    for s in plan:
        t, v = got[s.column]
        idx = frames.select(keys[s.message])
        sig = s.name.split(".")[1]
        want = np.array([db.decode_message(keys[s.message], bytes(d), decode_choices=False)[sig]
                         for d in frames.data[idx]])
        np.testing.assert_array_equal(t, frames.t[idx])
        np.testing.assert_allclose(v, want * s.sign * s.factor, rtol=1e-14, atol=0, err_msg=s.name)


def test_blf_bus_logging_mf4_and_decoded_mf4_are_one_recording():
    """The BLF and the MF4 bus logging decoded by tcpest, and the channels asammdf decoded
    itself (pump_decoded.mf4), give the same log: BLF keeps whole nanoseconds, MF4 the float
    stamps, so the grids differ by microseconds (the values by that times their slope)."""
    boom = sample_boom()
    logs = [read_log(SAMPLE / f, boom) for f in ("pump.blf", "pump.mf4", "pump_decoded.mf4")]
    for other in logs[1:]:
        np.testing.assert_allclose(other.t, logs[0].t, rtol=0, atol=1e-5)
        shift = float(np.max(np.abs(other.t - logs[0].t))) + 2e-9
        for k, v in logs[0].columns().items():
            if k == "t":
                continue
            slope = np.max(np.abs(np.diff(v) / np.diff(logs[0].t)))
            np.testing.assert_allclose(other.columns()[k], v, rtol=0, atol=2 * slope * shift + 1e-12,
                                       err_msg=k)
    assert [len(x.meta.gaps) for x in logs] == [1, 1, 1]  # node 3 silent for 80 ms


def test_the_readme_walkthrough_runs_as_written(tmp_path, monkeypatch, capsys):
    text = (REPO / "README.md").read_text()
    section = text[text.index("## CAN and MDF4 recordings"):]
    section = section[:section.index("\n## ", 3)]
    blocks = re.findall(r"```\n(.*?)\n *```", section, re.S)
    commands = [shlex.split(line.strip()) for b in blocks for line in b.splitlines()
                if line.strip().startswith("tcpest ")]
    assert [c[1] for c in commands] == ["info", "run", "convert"]
    (tmp_path / "sample_logs").symlink_to(REPO / "sample_logs")
    monkeypatch.chdir(tmp_path)
    for cmd in commands:
        assert main(cmd[1:]) == 0, (cmd, capsys.readouterr().err)
    out, err = capsys.readouterr()
    assert re.search(r"0x181 +IMU1_ACC +IMU1 .* AccX -> seg1 imu1_f_xi", out)
    assert re.search(r"0x18F00400x +ENGINE_EEC1", out) and "3 error frames, 1 remote frames" in out
    assert (tmp_path / "out" / "can-pump" / "metrics.json").is_file()
    csv = read_log(tmp_path / "out" / "can-pump.csv")
    blf = read_log(SAMPLE / "pump.blf", sample_boom())
    np.testing.assert_array_equal(csv.t, blf.t)
    np.testing.assert_array_equal(csv.f_xi, blf.f_xi)
    np.testing.assert_array_equal(csv.omega, blf.omega)
    assert BOOM.parent == SAMPLE and not list(SAMPLE.rglob("*.tmp*"))  # inputs untouched


def test_info_without_boom_lists_the_ids_and_says_what_is_missing(capsys):
    assert main(["info", str(SAMPLE / "pump.blf")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"0x285 +\(unknown\)", out)
    assert "no [[imu]] entry names CAN/MDF signals" in out


@pytest.mark.parametrize("to", ["json", "ros2"])
def test_convert_to_mcap_reads_back_the_same_log(tmp_path, to):
    """BLF -> tcpest JSON MCAP or ROS 2 MCAP (the shipped default topics, as the CAN boom
    file has none) -> the same IMU channels."""
    out = tmp_path / "pump.mcap"
    assert main(["convert", str(SAMPLE / "pump.blf"), str(out), "--to", to,
                 "--boom", str(BOOM)]) == 0
    blf = read_log(SAMPLE / "pump.blf", sample_boom())
    back = read_log(out)  # the default boom reads /boom/seg{i}/imu, /boom/tcp/imu
    np.testing.assert_allclose(back.t, blf.t, rtol=0, atol=1e-9)
    for k in ("f_xi", "f_zeta", "omega", "tcp_f_xi", "tcp_omega"):
        np.testing.assert_array_equal(getattr(back, k), getattr(blf, k), err_msg=k)


def test_flipped_gyro_sign_points_at_the_boom_file(tmp_path):
    """The sensor check's fix for a CAN log names the [[imu]] signs of the boom file (not a
    CSV's column wiring)."""
    (tmp_path / "imu.dbc").write_text(DBC.read_text())
    (tmp_path / "boom.toml").write_text(BOOM.read_text().replace('omega = "+IMU1_GYR.GyrZ"',
                                                                 'omega = "-IMU1_GYR.GyrZ"'))
    from tcpest.boom import load_boom
    from tcpest.errors import InputError
    with pytest.raises(InputError, match=r"IMU seg1 .*fix the omega/xi/zeta signs of \[\[imu\]\] "
                                         r"seg1 in the boom file"):
        read_log(SAMPLE / "pump.blf", load_boom(tmp_path / "boom.toml"))
