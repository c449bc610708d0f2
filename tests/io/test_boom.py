"""Boom-file validation (tcpest.boom.load_boom): every bad key gets a clear ConfigError."""
import numpy as np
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


# --- 3-axis mapping, mounting rotation, slewing keys ---------------------------------------------
def test_three_axis_defaults_complete_a_right_handed_planar_mapping(tmp_path):
    """normal = omega, omega_xi = xi, omega_zeta = zeta; for xi = +x, zeta = +z, omega = -y
    that is n = xi x zeta = x x z = -y: a rotation, so the IMU is 3-axis."""
    spec = _load(tmp_path, GOOD).imus[0]
    assert (spec.normal, spec.omega_xi, spec.omega_zeta, spec.axes3) == ("-y", "+x", "+z", True)
    from tcpest.boom import axis_matrix
    m = axis_matrix((spec.xi, spec.zeta, spec.normal))
    assert np.allclose(np.cross(m[0], m[1]), m[2])  # n = xi x zeta in message axes


def test_left_handed_default_completion_leaves_the_imu_planar(tmp_path):
    """xi = +x, zeta = +z, omega = +y: the default normal +y is opposite to xi x zeta = -y, a
    mirror; no 3-axis key was given, so the IMU is read planar and the note says why."""
    spec = _load(tmp_path, GOOD.replace('omega = "-y"', 'omega = "+y"')).imus[0]
    assert not spec.axes3
    assert "[[imu]] seg1: the accelerometer (xi, zeta, normal) mapping +x, +z, +y is left-handed" \
        in spec.axes3_note and "give normal, omega_xi and omega_zeta" in spec.axes3_note


@pytest.mark.parametrize("keys, msg", [
    ('normal = "+y"', r"the accelerometer \(xi, zeta, normal\) mapping \+x, \+z, \+y is left-handed"),
    ('normal = "+x"', r"mapping \+x, \+z, \+x uses a message axis twice"),
    ('omega_xi = "-x"', r"the gyro \(omega_xi, omega_zeta, omega\) mapping -x, \+z, -y is left-handed"),
    ('omega_zeta = "+y"', r"gyro \(omega_xi, omega_zeta, omega\) mapping \+x, \+y, -y uses a message"),
    ('normal = "y"', r"normal = 'y' is not an axis of the form"),
])
def test_explicit_three_axis_mapping_must_be_a_rotation(tmp_path, keys, msg):
    with pytest.raises(ConfigError, match=r"b\.toml: \[\[imu\]\] seg1: .*" + msg):
        _load(tmp_path, GOOD + keys + "\n")


def test_explicit_mapping_of_a_rotated_sensor_loads(tmp_path):
    """A sensor with its y axis along the segment: xi = +y, zeta = +z, n = y x z = +x."""
    text = GOOD.replace('xi = "+x"', 'xi = "+y"').replace('omega = "-y"', 'omega = "+x"')
    spec = _load(tmp_path, text + 'normal = "+x"\nomega_xi = "+y"\nomega_zeta = "+z"\n').imus[0]
    assert spec.axes3 and spec.normal == "+x"


@pytest.mark.parametrize("value, msg", [
    ("-0.5", r"\[boom\]\.slew_axis_offset must not be negative, got -0\.5"),
    ("nan", r"\[boom\]\.slew_axis_offset must be finite, got nan"),
    ("inf", r"\[boom\]\.slew_axis_offset must be finite"),
    ('"1 m"', r"\[boom\]\.slew_axis_offset must be a number"),
])
def test_bad_slew_axis_offset(tmp_path, value, msg):
    with pytest.raises(ConfigError, match=r"b\.toml: " + msg):
        _load(tmp_path, GOOD.replace("base_height = 3.1", f"base_height = 3.1\nslew_axis_offset = {value}"))


def test_slew_axis_offset_and_slew_table_load(tmp_path):
    b = _load(tmp_path, GOOD.replace("base_height = 3.1", "base_height = 3.1\nslew_axis_offset = 1.2")
              + '[slew]\nsource = "joint"\ntopic = "/joint_states"\njoint = "slew"\nsign = -1\n')
    assert b.slew_axis_offset == 1.2
    assert (b.slew.source, b.slew.topic, b.slew.joint, b.slew.sign) == ("joint", "/joint_states",
                                                                        "slew", -1.0)
    assert b.slew.channel and _load(tmp_path, GOOD).slew.source == "auto"


@pytest.mark.parametrize("table, msg", [
    ('source = "imu"\ntopic = "/turret/imu"', r'\[slew\] source = "imu" needs \[slew\]\.axis'),
    ('source = "joint"\njoint = "slew"', r'\[slew\] source = "joint" needs \[slew\]\.topic'),
    ('source = "gyros"\ntopic = "/a"', r'\[slew\]\.topic is used with source = imu or joint only'),
    ('source = "imu"\ntopic = "/t"\naxis = "z"', r"\[slew\]\.axis = 'z' is not an axis"),
    ('source = "gyros"\nsignal = "rate"', r"\[slew\]\.signal chooses between"),
    ('source = "turret"', r"\[slew\]\.source = 'turret'; choose one of auto, gyros, imu, joint"),
    ('source = "column"\nsign = 2', r"\[slew\]\.sign = 2; choose one of 1\.0, -1\.0"),
])
def test_bad_slew_tables(tmp_path, table, msg):
    with pytest.raises(ConfigError, match=r"b\.toml: " + msg):
        _load(tmp_path, GOOD + "[slew]\n" + table + "\n")


def test_roll_and_yaw_are_bounded(tmp_path):
    with pytest.raises(ConfigError, match=r"\[\[imu\]\] seg1: roll_deg = 50 is implausible"):
        _load(tmp_path, GOOD + "roll_deg = 50\n")
    assert _load(tmp_path, GOOD + "roll_deg = 2.5\nyaw_deg = -1.5\n").imus[0].yaw_deg == -1.5


def test_mounting_rotation_is_a_rotation_about_each_boom_axis():
    """Right-handed about n (the planar offset of mounting_correction), xi and zeta; the order
    R_n(offset) R_xi(roll) R_zeta(yaw) (intrinsic)."""
    from tcpest.boom import mounting_correction
    from tcpest.conventions import mounting_rotation
    a = 0.3
    xi, zeta, n = np.eye(3)
    r = mounting_rotation(a, 0, 0)
    fx, fz = mounting_correction(1.2, 9.7, a)
    assert np.allclose(r @ [1.2, 9.7, 0.0], [fx, fz, 0.0])
    # a rotation about axis k by a turns the next axis (cyclic) towards the one after it
    assert np.allclose(mounting_rotation(0, a, 0) @ zeta, np.cos(a) * zeta + np.sin(a) * n)
    assert np.allclose(mounting_rotation(0, 0, a) @ n, np.cos(a) * n + np.sin(a) * xi)
    assert np.allclose(mounting_rotation(a, 0, 0) @ xi, np.cos(a) * xi + np.sin(a) * zeta)
    r = mounting_rotation(0.2, -0.1, 0.15)
    assert np.allclose(r.T @ r, np.eye(3)) and np.isclose(np.linalg.det(r), 1.0)
    assert np.allclose(r, mounting_rotation(0.2, 0, 0) @ mounting_rotation(0, -0.1, 0)
                       @ mounting_rotation(0, 0, 0.15))
