"""The whole-boom kinematic test (tcpest.io.kinematic_check) on exact rigid-boom logs of a
pumping boom (tcpest.sim.field): the recorded wiring explains every accelerometer, the gains it
fits are the gyros' scale factors, and the search undoes wiring mistakes."""
import numpy as np
import pytest

from tcpest.io import kinematic_check as kc
from tcpest.io.sensor_check import measure
from tcpest.log import LogMeta, SensorLog
from tcpest.sim.field import joint_move_log


@pytest.fixture(scope="module")
def pumping():
    return joint_move_log(duration=120.0, moves=False, seed=4)


@pytest.fixture(scope="module")
def exact():
    return joint_move_log(duration=120.0, moves=False, seed=4, noise=False)


def kinematic_test(log, boom) -> kc.KinematicTest:
    return measure(log, boom=boom)["kinematic"]


def rewired(log, **cols):
    """Copy of ``log`` with columns replaced by functions of the original columns."""
    c = {k: v.copy() for k, v in log.columns().items()}
    c.update({k: f(log.columns()) for k, f in cols.items()})
    return SensorLog.from_columns(c, LogMeta(source="rewired.csv", dt=log.dt))


def test_the_recorded_wiring_explains_every_accelerometer(exact, pumping):
    log, boom = exact
    test = kinematic_test(log, boom)
    wiring, found, d, fit = test.search()
    assert found == [] and test.accel_roles == ["seg1", "seg2", "seg3", "seg4", "tcp"]
    assert fit.min() > 0.999  # the rigid chain is exact here, up to the linearisation
    np.testing.assert_allclose(test.free_fit([wiring])[0][0], 1.0, atol=1e-3)
    wiring, found, d, fit = kinematic_test(*pumping).search()  # with MEMS noise
    assert found == [] and fit.min() > 0.8  # seg1's small swing is near the noise
    res = kinematic_test(*pumping).evaluate()
    assert list(res) == ["seg1", "seg2", "seg3", "seg4"]  # the gyros (no TCP gyro here)
    assert all(r["margin"] > kc.D_OK for r in res.values())
    assert 100 <= res["seg1"]["seconds"] <= 120 and res["seg1"]["band"] == [0.15, 1.5]


def test_fitted_gains_are_the_gyro_scale_factors_never_a_swap(exact):
    """In one mode all segments turn in proportion: scale errors look like swapped gyros with
    unit gains, but not with fitted ones."""
    log, boom = exact
    scaled = rewired(log, imu2_omega=lambda c: 0.7 * c["imu2_omega"],
                     imu4_omega=lambda c: 1.3 * c["imu4_omega"])
    res = kinematic_test(scaled, boom).evaluate()
    assert not any(r["found"] for r in res.values())
    assert res["seg2"]["gain"] == pytest.approx(0.7, rel=1e-3)
    assert res["seg4"]["gain"] == pytest.approx(1.3, rel=1e-3)
    assert res["seg1"]["gain"] == pytest.approx(1.0, rel=1e-3)


def test_the_axis_maps_are_the_other_seven_symmetries_of_the_plane():
    maps = {k: np.array(v, float) for k, v in kc.AXIS_MAPS.items()}
    assert len({m.tobytes() for m in maps.values()} | {np.eye(2).tobytes()}) == 8
    for name, m in maps.items():
        np.testing.assert_array_equal(m @ m.T, np.eye(2))
        assert round(np.linalg.det(m)) == (-1 if name in kc.REFLECTIONS else 1), name


def test_changes_compose(pumping):
    log, boom = pumping
    test = kinematic_test(log, boom)
    w0 = test.identity()
    same = [[kc.Change("gyro sign", 2)] * 2, [kc.Change("gyro swap", 0, 3)] * 2,
            [kc.Change("turned by +90 deg", 1)] * 4,
            [kc.Change("xi flipped", 4), kc.Change("zeta flipped", 4),
             kc.Change("upside down (xi and zeta flipped)", 4)]]
    for steps in same:
        w = w0
        for ch in steps:
            w = test.apply(w, ch)
        for a, b in zip(w, w0):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("which", ["exact", "pumping"])
def test_the_search_undoes_two_mistakes_at_once(which, request):
    log, boom = request.getfixturevalue(which)
    wrong = rewired(log, imu2_omega=lambda c: -c["imu2_omega"],
                    imu4_f_xi=lambda c: c["imu4_f_zeta"], imu4_f_zeta=lambda c: c["imu4_f_xi"])
    test = kinematic_test(wrong, boom)
    _, found, _, fit = test.search()
    assert {test.describe(ch) for ch, _ in found} == {
        "the seg2 gyro's sign flipped", "the seg4 accelerometer xi/zeta swapped"}
    assert all(d < -kc.D_FIND for _, d in found) and fit.min() > 0.8
