"""The [sim] table of a boom file: fields, sub-tables, validation (one set of declarations for
the file and for parameters built in code)."""
import dataclasses
import tomllib
from dataclasses import replace

import pytest

from tcpest.boom import boom_from_dict
from tcpest.errors import ConfigError
from tcpest.sim.params import (SensorParams, SimParams, check_sim_params, sim_params_for_boom,
                               sim_params_from_table)

TOML = """
[boom]
base_height = 4.0
segment_lengths = [9.0, 8.0, 8.0, 7.5]
mass_per_length = [295.0, 235.0, 170.0, 125.0]
EI = [1.5e8, 8e7, 4e7, 1.5e7]

[sim]
damping_ratio = 0.02
joint_stiffness = [3e7, 1.3e7, 7.6e6, 3.6e6]

[sim.control]
k1 = [10, 20, 20, 30]
k_p = 0.3

[sim.sensors]
fs = 200
noise_f = 0.01

[sim.disturbance]
t_start = 5.0
"""


def test_sim_table_from_boom_file():
    boom = boom_from_dict(tomllib.loads(TOML), source="b.toml")
    p = sim_params_for_boom(boom)
    assert p.damping_ratio == 0.02 and p.joint_stiffness == (3e7, 1.3e7, 7.6e6, 3.6e6)
    assert p.control.k1 == (10.0, 20.0, 20.0, 30.0) and p.control.k_p == 0.3
    assert p.control.k_d == SimParams().control.k_d  # untouched fields keep their defaults
    assert p.sensors.fs == 200 and p.disturbance.t_start == 5.0


def test_defaults_without_table():
    assert sim_params_from_table(None) == SimParams()


@pytest.mark.parametrize("table", [{"dampign_ratio": 0.1}, {"control": {"kp": 1.0}},
                                   {"sensors": {"fs": "fast"}}, {"control": 3}])
def test_bad_tables_raise_config_error(table):
    with pytest.raises(ConfigError, match="b.toml"):
        sim_params_from_table(table, "b.toml")


@pytest.mark.parametrize("table, key", [
    ({"damping_ratio": -0.5}, "damping_ratio"),
    ({"damping_ratio": float("nan")}, "damping_ratio"),
    ({"servo_tau": 0.0}, "servo_tau"),
    ({"f_rayleigh1": 3.0, "f_rayleigh2": 0.5}, "f_rayleigh1"),
    ({"f_rayleigh1": -1.0}, "f_rayleigh1"),
    ({"joint_stiffness": [3e7, -1.0, 7e6, 3e6]}, "joint_stiffness"),
    ({"substeps": 2.5}, "substeps"),
    ({"rtol": 0.0}, "rtol"),
    ({"sensors": {"fs": 0}}, "fs"),
    ({"sensors": {"fs": float("inf")}}, "fs"),
    ({"sensors": {"noise_f": -1}}, "noise_f"),
    ({"sensors": {"gyro_bias": -0.01}}, "gyro_bias"),
    ({"sensors": {"accel_lowpass": -5}}, "accel_lowpass"),
    ({"control": {"T_R": 0}}, "T_R"),
    ({"control": {"omega_hp": -1}}, "omega_hp"),
    ({"control": {"k1": [1.0, float("nan"), 1.0, 1.0]}}, "k1"),
    ({"control": {"k1": [1.0, "x"]}}, "k1"),
    ({"disturbance": {"frequency": 0}}, "frequency"),
    ({"disturbance": {"stroke_fraction": 1.5}}, "stroke_fraction"),
])
def test_out_of_range_values_raise_one_line_config_error(table, key):
    with pytest.raises(ConfigError, match="b.toml") as exc:
        sim_params_from_table(table, "b.toml")
    msg = str(exc.value)
    assert key in msg and "\n" not in msg


def test_boundary_values_are_accepted():
    p = sim_params_from_table({"damping_ratio": 0.0, "sensors": {"accel_lowpass": 0, "noise_f": 0},
                               "control": {"k_p": 0.0}, "disturbance": {"amplitude": 0.0}})
    assert p.damping_ratio == 0.0 and p.sensors.accel_lowpass == 0  # 0 = no low pass


def test_check_sim_params_on_dataclasses():
    assert check_sim_params(SimParams()) == SimParams()
    with pytest.raises(ConfigError, match=r"\[sim.sensors\].noise_omega"):
        check_sim_params(replace(SimParams(), sensors=SensorParams(noise_omega=-1.0)))


def test_per_joint_lists_must_match_the_boom():
    boom = boom_from_dict(tomllib.loads(TOML.replace("joint_stiffness = [3e7, 1.3e7, 7.6e6, 3.6e6]",
                                                     "joint_stiffness = [3e7, 1.3e7, 7.6e6]")),
                          source="b.toml")
    with pytest.raises(ConfigError, match=r"^b.toml: \[sim\].joint_stiffness has 3 entries but "
                                          r"the boom has 4; give 4 values$"):
        sim_params_for_boom(boom)
    boom = boom_from_dict(tomllib.loads(TOML.replace("k1 = [10, 20, 20, 30]", "k1 = [10, 20]")),
                          source="b.toml")
    with pytest.raises(ConfigError, match=r"\[sim.control\].k1 has 2 entries but the boom has 4"):
        sim_params_for_boom(boom)


@pytest.mark.parametrize("table", [
    {"damping_ratio": -0.5}, {"substeps": 2.5}, {"joint_stiffness": [3e7, -1.0, 7e6, 3e6]},
    {"sensors": {"noise_f": -1.0}}, {"sensors": {"fs": float("inf")}},
    {"control": {"k1": [1.0, float("nan"), 1.0, 1.0]}}, {"disturbance": {"stroke_fraction": 1.5}},
    {"f_rayleigh1": 3.0, "f_rayleigh2": 0.5}, {"sensors": {"accel_lowpass": 60.0}},
])
def test_parameters_built_in_code_get_the_same_message_as_the_table(table):
    """One set of declarations: a value set in code fails check_sim_params with the message the
    boom file's table gets (source aside)."""
    with pytest.raises(ConfigError) as from_file:
        sim_params_from_table(table, "b.toml")
    kw = {k: v for k, v in table.items() if not isinstance(v, dict)}
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in kw.items()}
    subs = {k: replace(getattr(SimParams(), k), **{kk: tuple(vv) if isinstance(vv, list) else vv
                                                   for kk, vv in v.items()})
            for k, v in table.items() if isinstance(v, dict)}
    with pytest.raises(ConfigError) as from_code:
        check_sim_params(SimParams(**kw, **subs), "b.toml")
    assert str(from_code.value) == str(from_file.value)


def test_every_field_is_declared_once_with_its_default():
    from tcpest.sim.params import ControlParams, DisturbanceParams, SensorParams
    from tcpest.tomlfile import table_fields
    for cls in (SimParams, SensorParams, ControlParams, DisturbanceParams):
        for name, default, spec in table_fields(cls):
            assert dataclasses.fields(cls)[[f.name for f in dataclasses.fields(cls)].index(name)] \
                .metadata.get("spec") is spec, f"{cls.__name__}.{name} not declared with setting()"
            assert getattr(cls(), name) == default
    # the defaults of a boom without [sim] are those declarations
    assert sim_params_from_table({}) == SimParams() == check_sim_params(SimParams())


def test_a_none_where_a_number_belongs_is_refused():
    with pytest.raises(ConfigError, match=r"\[sim.sensors\].fs must be a number, got None"):
        check_sim_params(replace(SimParams(), sensors=SensorParams(fs=None)))
    assert check_sim_params(SimParams(sensors=SensorParams(accel_lowpass=None)))  # None = off


def test_simulation_params_apply_the_options_of_simulate():
    """tcpest simulate's parameters: the options where given, the boom file's otherwise; a tour
    of still poses holds its joints stiffer and does not pump unless told to."""
    from tcpest.boom import load_boom
    from tcpest.errors import UsageError
    from tcpest.sim.params import REALISTIC_SENSORS, simulation_params
    from tcpest.sim.scenarios import TOUR_K2, get_scenario
    boom = load_boom(None)
    pose = get_scenario("paper-pose1", 4)
    tour = get_scenario("still-poses", 4, boom=boom, poses=3)
    p = simulation_params(boom, pose, 10.0)
    assert p.sensors == REALISTIC_SENSORS and p == check_sim_params(p)
    assert p.control.k2 == SimParams().control.k2 and p.disturbance == SimParams().disturbance
    q = simulation_params(boom, pose, 10.0, sensors="ideal", fs=200.0, lowpass=5.0,
                          pumping_start=3.0,
                          mounting={"mounting_offsets_deg": (0.3, -0.2, 0.25, -0.15),
                                    "tcp_mounting_roll_deg": 2.0, "mounting_yaw_deg": None})
    assert (q.sensors.fs, q.sensors.accel_lowpass, q.sensors.noise_omega) == (200.0, 5.0, 0.0)
    assert q.sensors.mounting_offsets_deg == (0.3, -0.2, 0.25, -0.15)
    assert q.sensors.tcp_mounting_roll_deg == 2.0 and q.sensors.mounting_yaw_deg is None
    assert q.disturbance.t_start == 3.0 and q.disturbance.amplitude == 700.0
    t = simulation_params(boom, tour, 60.0)
    assert t.control.k2 == TOUR_K2 and t.disturbance.amplitude == 0.0
    assert simulation_params(boom, tour, 60.0, pumping_start=5.0).disturbance.amplitude == 700.0
    assert simulation_params(boom, pose, 10.0, no_pumping=True).disturbance.amplitude == 0.0
    stiff = boom_from_dict({**tomllib.loads(TOML), "sim": {"control": {"k2": 0.3}}})
    assert simulation_params(stiff, tour, 60.0).control.k2 == 0.3  # the boom file's k2 stays
    with pytest.raises(UsageError, match="--duration 0.005 is too short at 100 Hz"):
        simulation_params(boom, pose, 0.005)
    with pytest.raises(ConfigError, match="--lowpass 60 Hz is at or above the Nyquist"):
        simulation_params(boom, pose, 1.0, lowpass=60.0)
    with pytest.raises(ConfigError, match=r"\[sim.sensors\].accel_lowpass = 30 Hz"):
        simulation_params(boom_from_dict({**tomllib.loads(TOML),
                                          "sim": {"sensors": {"accel_lowpass": 30.0}}}, "b.toml"),
                          pose, 1.0, fs=40.0)
