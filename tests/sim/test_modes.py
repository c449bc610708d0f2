"""``--modes``: eigenfrequencies of a pose locked and with the actuators' joint stiffness."""
import numpy as np
import pytest

from tcpest.boom import boom_from_dict, load_boom
from tcpest.errors import ConfigError
from tcpest.sim.actuators import joint_stiffness_of
from tcpest.sim.hydraulics import joint_stiffness
from tcpest.sim.mechanics import BoomModel
from tcpest.sim.modes import format_modes, pose_modes
from tcpest.sim.params import sim_params_for_boom
from tcpest.sim.scenarios import get_scenario


def test_pose_modes_are_the_models_eigenfrequencies_with_the_oil_columns():
    boom = load_boom(None)
    sc = get_scenario("paper-pose1", 4)
    m = pose_modes(boom, sc, "hydraulic")
    model = BoomModel(boom)
    h, tau = model.static_equilibrium(sc.phi)
    np.testing.assert_array_equal(m.locked, model.modes(sc.phi))
    k = joint_stiffness(boom, sc.phi, tau=tau)
    np.testing.assert_array_equal(m.jointed, model.modes(sc.phi, k))
    assert 0.30 < m.jointed[0] < 0.37 < 0.45 < m.locked[0] < 0.55  # the notes' FE: 0.33 / 0.47 Hz
    assert m.y_rigid - m.y_static == pytest.approx(1.687, abs=0.01)  # static sag of pose 1
    text = format_modes(m, n_show=2)
    assert text.splitlines()[2].startswith("  hydraulic actuators (oil column): ")
    assert text.splitlines()[1] == f"  locked joints (ideal servo): {m.locked[0]:.3f}  {m.locked[1]:.3f}"


def test_compliant_stiffness_is_the_servos_choice():
    """[sim] joint_stiffness wins for compliant joints, never for hydraulic ones."""
    boom = boom_from_dict({"boom": {"base_height": 4.0, "segment_lengths": [9.0, 8.0, 8.0, 7.5],
                                    "mass_per_length": [295.0, 235.0, 170.0, 125.0],
                                    "EI": [1.5e8, 8e7, 4e7, 1.5e7], "tip_mass": 70.0,
                                    "support_x1": 1.5},
                           "sim": {"joint_stiffness": [1e9] * 4}})
    p = sim_params_for_boom(boom)
    phi = np.radians([10.0, -10.0, -10.0, -10.0])
    _, tau = BoomModel(boom, p).static_equilibrium(phi)
    np.testing.assert_array_equal(joint_stiffness_of("compliant", boom, p, phi, tau), [1e9] * 4)
    np.testing.assert_array_equal(joint_stiffness_of("hydraulic", boom, p, phi, tau),
                                  joint_stiffness(boom, phi, tau=tau))


def test_a_boom_without_joint_stiffness():
    """3 segments, no [hydraulics] and no [sim] joint_stiffness: the compliant line says why it
    is missing; the hydraulic modes are an error."""
    boom = boom_from_dict({"boom": {"base_height": 4.0, "segment_lengths": [10.0, 10.0, 10.0],
                                    "mass_per_length": [200.0] * 3, "EI": [1e8] * 3}},
                          source="three.toml")
    sc = get_scenario("pose", 3, "10,-10,-10")
    m = pose_modes(boom, sc)
    assert m.jointed is None and "joint_stiffness" in m.jointed_error
    assert "compliant joints (oil column): n/a (three.toml: compliant actuators need" in format_modes(m)
    with pytest.raises(ConfigError, match="three.toml"):
        pose_modes(boom, sc, "hydraulic")
