"""Boom-file validation (tcpest.boom.load_boom): every bad key gets a clear ConfigError."""
import pytest

from io_fixtures import boom_n, make_log
from tcpest.boom import load_boom
from tcpest.errors import ConfigError
from tcpest.io import read_log, write_log

GOOD = """
[boom]
base_height = 3.1
segment_lengths = [7.2, 6.6, 6.4, 5.9]

[[imu]]
role = "seg1"
topic = "/boom/seg1/imu"
xi = "+x"
zeta = "+z"
omega = "-y"
"""


def _load(tmp_path, text):
    p = tmp_path / "b.toml"
    p.write_text(text)
    return load_boom(p)


def test_issue_example_loads(tmp_path):
    b = _load(tmp_path, GOOD)
    assert b.n_segments == 4 and b.base_height == 3.1 and b.imus[0].omega == "-y"


def test_default_boom_is_the_synthetic_36m_boom():
    b = load_boom(None)
    assert b.synthetic and b.segment_lengths == (9.0, 8.0, 8.0, 7.5) and b.base_height == 4.0
    assert b.mass_per_length == (295.0, 235.0, 170.0, 125.0) and b.tip_mass == 70.0
    assert b.EI == (1.5e8, 8e7, 4e7, 1.5e7)
    assert [s.role for s in b.imus] == ["seg1", "seg2", "seg3", "seg4", "tcp"]


@pytest.mark.parametrize("text, msg", [
    (GOOD.replace("base_height = 3.1\n", ""), r"missing key \[boom\]\.base_height"),
    (GOOD.replace("segment_lengths = [7.2, 6.6, 6.4, 5.9]\n", ""), r"missing key \[boom\]\.segment_lengths"),
    ("[imu]\nrole='seg1'\n", r"missing table \[boom\]"),
    (GOOD.replace("base_height = 3.1", 'base_height = "high"'), r"\[boom\]\.base_height must be a number"),
    (GOOD.replace("[7.2, 6.6, 6.4, 5.9]", '"7.2"'), r"segment_lengths must be a list of numbers"),
    (GOOD.replace("[7.2, 6.6, 6.4, 5.9]", "[7.2, -6.6]"), r"segment_lengths must be positive"),
    (GOOD.replace("[7.2, 6.6, 6.4, 5.9]", "[]"), r"segment_lengths is empty"),
    (GOOD.replace("segment_lengths", "mass_per_length = [1.0, 2.0]\nsegment_lengths"),
     r"mass_per_length has 2 entries but segment_lengths has 4"),
    (GOOD.replace('role = "seg1"', 'role = "seg7"'), r"unknown role 'seg7'; use seg1\.\.seg4 or tcp"),
    (GOOD.replace('xi = "+x"', 'xi = "x"'), r"xi = 'x' is not an axis of the form \[\+-\]\[xyz\]"),
    (GOOD.replace('omega = "-y"', 'omega = "-w"'), r"omega = '-w' is not an axis"),
    (GOOD.replace('zeta = "+z"', 'zeta = "-x"'), r"xi and zeta use the same axis x"),
    (GOOD + GOOD[GOOD.index("[[imu]]"):], r"role 'seg1' appears twice"),
    (GOOD.replace('topic = "/boom/seg1/imu"', "topic = 3"), r"topic must be a string"),
    ("[boom\nbase_height=1", r"not a valid TOML boom file"),
])
def test_bad_boom_files(tmp_path, text, msg):
    with pytest.raises(ConfigError, match=r"b\.toml: .*" + msg):
        _load(tmp_path, text)


def test_missing_boom_file(tmp_path):
    with pytest.raises(ConfigError, match=r"none\.toml: boom file not found; pass an existing TOML"):
        load_boom(tmp_path / "none.toml")


def test_segment_count_must_match_the_log(tmp_path):
    p = tmp_path / "a.csv"
    write_log(make_log(boom_n(3), n=50), p)
    with pytest.raises(ConfigError, match=r"boom has 4 segments but log .*a\.csv has 3; use a boom "
                                          r"file with one segment length per segment IMU"):
        read_log(p, load_boom(None))
    assert read_log(p, boom_n(3)).n_segments == 3


def test_unknown_keys_warn(tmp_path):
    import warnings
    p = tmp_path / "b.toml"
    p.write_text('[boom]\nbase_height = 3.0\nsegment_lengths = [5.0, 4.0]\nsegment_length = [1.0]\n'
                 '[[imu]]\nrole = "seg1"\ntopic = "/a"\nfoo = 1\n')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        b = load_boom(p)
    msgs = [str(c.message) for c in caught]
    assert b.n_segments == 2
    assert any("unknown key(s) in [boom]: segment_length" in m for m in msgs)
    assert any("unknown key(s) in [[imu]] 'seg1': foo" in m for m in msgs)


def test_elastic_kinematics_need_the_beam_data(tmp_path):
    p = tmp_path / "b.toml"
    p.write_text('[boom]\nbase_height = 4.0\nsegment_lengths = [9.0, 8.0]\nkinematics = "elastic"\n')
    with pytest.raises(ConfigError, match=r'kinematics = "elastic" needs \[boom\]\.EI and mass_per_length'):
        load_boom(p)
    p.write_text('[boom]\nbase_height = 4.0\nsegment_lengths = [9.0, 8.0]\n')
    assert load_boom(p).kinematics == "rigid"  # the default without beam data
    p.write_text('[boom]\nbase_height = 4.0\nsegment_lengths = [9.0, 8.0]\nkinematics = "bent"\n')
    with pytest.raises(ConfigError, match=r"kinematics = 'bent'; choose one of rigid, elastic"):
        load_boom(p)
