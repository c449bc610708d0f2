"""Channel selection (--extra) and the --compact resolution of simulated logs."""
import numpy as np
import pytest

from tcpest.boom import load_boom
from tcpest.errors import UsageError
from tcpest.sim.channels import COMPACT_DECIMALS, select_channels
from tcpest.sim.simulate import simulate

POSE1 = np.radians([10, -10, -10, -10])


@pytest.fixture(scope="module")
def log():
    return simulate(load_boom(None), POSE1, 0.5, control="damping+pd", actuators="compliant")


def test_extra_all_basic_none(log):
    cols = set(log.columns())
    canonical = {c for c in cols if c not in log.extra}
    assert {"u1", "y_meas", "phi_s1", "F_d", "phi1", "strain4"} <= set(log.extra)
    assert set(select_channels(log, "all").columns()) == cols
    basic = set(select_channels(log, "basic").columns())
    assert basic - canonical == ({f"phi{i}" for i in range(1, 5)} | {"F_d"}
                                 | {f"strain{i}" for i in range(1, 5)})
    assert set(select_channels(log, "none").columns()) == canonical
    with pytest.raises(UsageError, match="choose one of all, basic, none"):
        select_channels(log, "most")


def test_compact_rounds_each_channel_to_its_resolution(log):
    small = select_channels(log, "all", compact=True)
    full, cut = log.columns(), small.columns()
    res = {"tcp_f_zeta": 1e-4, "imu2_omega": 1e-5, "true_y_tcp": 1e-5, "true_theta3": 1e-6,
           "phi2": 1e-6, "strain1": 1e-8, "F_d": 0.1, "u4": 1e-6}
    for name, r in res.items():
        assert np.max(np.abs(cut[name] - full[name])) <= 0.5 * r * (1 + 1e-9), name
        np.testing.assert_allclose(np.round(cut[name] / r), cut[name] / r, atol=1e-6)
    np.testing.assert_array_equal(cut["t"], full["t"])  # the time base is never rounded
    assert small.meta.attrs["compact"] is True
    assert "compact" not in log.meta.attrs  # the input log is not modified
    assert COMPACT_DECIMALS[0] == (r"^t$", None)
