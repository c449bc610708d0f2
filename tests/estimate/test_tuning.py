"""Parameter spaces, the shortcut evaluations and the bounded search of ``tcpest tune``."""
import math

import numpy as np
import pytest

from report_fixtures import pumping_log
from tcpest.boom import boom_from_dict
from tcpest.errors import ConfigError, UsageError
from tcpest.estimate.complementary import fused_height, fusion_pieces, run_cf, run_cf3
from tcpest.estimate.ekf_params import EkfParams
from tcpest.estimate.observer import check_gains
from tcpest.estimate.params import Cf3Params, CfParams, ObserverParams, Params
from tcpest.estimate.pipelines import PIPELINES
from tcpest.estimate.tuning import (explore_count, height_function, minimize, parameter_space,
                                    tunable_fields)
from tcpest.log import Gap
from tcpest.tomlfile import table_fields

#: what each pipeline fits by default and its parameter class, as declared (``Pipeline``)
TUNE_DEFAULTS = {n: p.tune for n, p in PIPELINES.items() if p.tune}
PARAM_CLASSES = {n: p.params for n, p in PIPELINES.items() if p.params}
RIGID = boom_from_dict({"boom": {"base_height": 4.0, "segment_lengths": [9.0, 8.0, 8.0, 7.5]}})


@pytest.mark.parametrize("pipeline", list(TUNE_DEFAULTS))
def test_declared_bounds_hold_the_defaults_and_are_valid(pipeline):
    """Every default-tuned key has bounds of one sign that contain the paper's default and lie
    inside what the table accepts (gt/ge), so every point of the box is a readable value."""
    fields = tunable_fields(pipeline)
    assert set(TUNE_DEFAULTS[pipeline]) <= set(fields)
    default = PARAM_CLASSES[pipeline]()
    space = parameter_space(pipeline, default, 4)
    for d in space.dims:
        spec = fields[d.key]
        lo, hi = spec.tune
        assert lo * hi > 0 and abs(lo) != abs(hi), d.label
        assert min(lo, hi) <= d.start <= max(lo, hi), d.label  # the box was not widened
        assert (d.low, d.high) == (lo, hi)
        for v in (lo, hi):
            assert spec.gt is None or v > spec.gt
            assert spec.ge is None or v >= spec.ge


def test_unit_coordinates_are_log_space_and_hold_the_start_exactly():
    space = parameter_space("observer", ObserverParams(), 4)
    kt, kb = space.dims
    assert kt.low < kt.high < 0 < kb.low < kb.high
    u = space.start_unit()
    assert space.values(u) == {"k_theta": -5e-3, "k_b": 1e-4}  # exactly, not via exp(log)
    # log space: the middle of the box is the geometric mean of the bounds
    mid = space.values([0.5, 0.5])
    assert mid["k_theta"] == pytest.approx(-math.sqrt(0.5 * 1e-4), rel=1e-12)
    assert mid["k_b"] == pytest.approx(math.sqrt(1e-7 * 0.05), rel=1e-12)
    for x in (0.0, 0.3, 1.0):
        assert kt.to_unit(kt.value(x)) == pytest.approx(x, abs=1e-12)


def test_per_segment_space_and_start_outside_the_bounds():
    base = ObserverParams(k_theta=(-5e-3, -4e-3, -3e-3, -1e-6), k_b=2e-4)
    space = parameter_space("observer", base, 4)  # a per-segment start is tuned per segment
    assert [d.label for d in space.dims] == [f"observer.k_theta[{i}]" for i in range(1, 5)] + [
        "observer.k_b"]
    assert space.dims[3].high == -1e-6  # widened to hold the start
    assert space.values(space.start_unit())["k_theta"] == base.k_theta
    p = space.params(space.values(space.start_unit()))
    assert p.k_theta == base.k_theta and p.k_b == 2e-4
    both = parameter_space("observer", ObserverParams(), 3, per_segment=True)
    assert len(both.dims) == 6 and both.values(both.start_unit())["k_b"] == (1e-4,) * 3


def test_inherited_gains_start_from_the_value_the_run_uses():
    space = parameter_space("cf3", Params().cf3, 4, keys=["w", "k_theta", "k_b"])
    assert space.values(space.start_unit()) == {"w": 0.2, "k_theta": -5e-3, "k_b": 1e-4}
    ekf = parameter_space("ekf", EkfParams(accel_noise_density=2e-3), 4,
                          keys=["tcp_accel_noise_density"])
    assert ekf.dims[0].start == 2e-3  # None: the mean of the segment densities


@pytest.mark.parametrize("pipeline, keys, match", [
    ("accel", None, "pipeline accel has no tunable parameters"),
    ("cf3", ["nope"], r"unknown parameter cf3.nope; tunable parameters of cf3: w, k_theta, k_b"),
    ("cf3", ["start"], "parameter cf3.start is not tunable"),
    ("accel_lp", ["order"], "parameter accel_lp.order is not tunable"),
])
def test_bad_parameter_names(pipeline, keys, match):
    base = PARAM_CLASSES[pipeline]() if pipeline in PARAM_CLASSES else None
    with pytest.raises(UsageError, match=match) as exc:
        parameter_space(pipeline, base, 4, keys)
    assert "\n" not in str(exc.value)


def test_static_noise_densities_cannot_be_tuned():
    with pytest.raises(UsageError, match="static_noise replaces accel_noise_density"):
        parameter_space("ekf_attitude", EkfParams(static_noise="auto"), 4)
    space = parameter_space("ekf_attitude", EkfParams(static_noise="auto"), 4,
                            keys=["trans_accel_std"])
    assert space.keys == ("trans_accel_std",)


def test_cross_field_checks_make_a_candidate_infeasible():
    space = parameter_space("cf", CfParams(), 4)
    with pytest.raises(ConfigError, match="w_a < w_cf"):
        space.params({"w_cf": 0.1, "w_a": 0.2})


def test_tuning_margin_of_the_observer_gains():
    """The one gain check with a margin: the paper's gains at 100 Hz have a 47.9 s mode."""
    check_gains(100.0, -5e-3, 1e-4, max_time_constant=60.0)
    with pytest.raises(ConfigError, match=r"slowest error mode of 47.9\d* s .* margin of 10 s"):
        check_gains(100.0, -5e-3, 1e-4, max_time_constant=10.0)
    log = pumping_log(T=30.0, fs=50.0)
    space = parameter_space("observer", ObserverParams(), 4)
    height = height_function(space, log, RIGID)
    assert np.isfinite(height(ObserverParams())).all()
    with pytest.raises(ConfigError, match="margin of 600 s"):  # stable, but a 5000 s mode
        height(ObserverParams(k_theta=-5e-3, k_b=1e-8))


def _gap_log():
    log = pumping_log(T=40.0, fs=50.0, seed=3)
    log.meta.gaps.append(Gap(index=900, t_before=float(log.t[899]), t_after=float(log.t[900])))
    return log


@pytest.mark.parametrize("name, run, params", [
    ("cf3", run_cf3, Cf3Params(w=0.37)),
    ("cf", run_cf, CfParams(w_cf=0.8, w_a=0.1)),
    ("cf3", run_cf3, Cf3Params(w=0.5, theta_source="observer", k_theta=-2e-2, k_b=1e-3,
                               start="first")),
])
def test_corner_shortcut_gives_the_pipelines_numbers(name, run, params):
    """With only the corners tuned, cf/cf3 reuse the observer, kinematics and eq. (32) of the
    first evaluation: y_T is the pipeline's own, bit for bit, on a log with a gap too."""
    log = _gap_log()
    assert len(log.pieces()) == 2
    pieces = fusion_pieces(log, RIGID, name, params)
    np.testing.assert_array_equal(fused_height(pieces, name, params, log.fs),
                                  run(log, RIGID, params).y_tcp)
    space = parameter_space(name, params, 4)
    height = height_function(space, log, RIGID)
    other = space.params(space.values(np.full(len(space.dims), 0.4)))
    np.testing.assert_array_equal(height(other), run(log, RIGID, other).y_tcp)


def test_minimize_finds_a_known_minimum_within_the_budget():
    """A smooth bowl in log space with an infeasible corner: the minimum is found to the
    tolerance, never more evaluations than the budget, the same path for the same seed."""
    target = np.array([0.62, 0.27])

    def fun(u):
        if u[0] + u[1] > 1.6:  # infeasible corner (e.g. an unstable observer)
            return math.inf, None
        return float(np.sum((u - target) ** 2) + 0.01), None

    res = minimize(fun, [0.1, 0.9], budget=80, seed=3)
    assert len(res.history) <= 80
    np.testing.assert_allclose(res.best.u, target, atol=5e-3)
    assert res.best.value == pytest.approx(0.01, abs=1e-4)
    assert [e.phase for e in res.history[:1 + explore_count(80)]] == (
        ["start"] + ["explore"] * explore_count(80))
    again = minimize(fun, [0.1, 0.9], budget=80, seed=3)
    assert [tuple(e.u) for e in again.history] == [tuple(e.u) for e in res.history]
    short = minimize(fun, [0.1, 0.9], budget=5, seed=3)
    assert len(short.history) == 5 and short.stop == "budget"


def test_minimize_is_never_worse_than_the_start():
    """When the start is the minimum, it is returned; a budget of 1 evaluates only the start."""
    fun = lambda u: (float(np.sum((u - 0.3) ** 2)), None)  # noqa: E731
    res = minimize(fun, [0.3, 0.3, 0.3], budget=40, seed=0)
    assert res.best.index == 0 and res.best.value == 0.0
    one = minimize(fun, [0.9, 0.1, 0.5], budget=1)
    assert len(one.history) == 1 and one.best is one.start and one.stop == "budget"
    with pytest.raises(UsageError, match="at least 1"):
        minimize(fun, [0.5], budget=0)


def test_explore_count():
    assert [explore_count(b) for b in (1, 7, 8, 20, 50, 80, 200)] == [0, 0, 2, 4, 8, 16, 32]


def test_ekf_attitude_noise_has_one_free_scale():
    """Why the gyro's white noise is not in the default fit: scaling every noise figure and
    prior of ekf_attitude by one factor gives the same estimates, so one figure must anchor the
    scale (the variances scale by c^2, the adaptive inflation gain too)."""
    from tcpest.estimate.ekf import run_ekf_attitude
    log = pumping_log(T=20.0, fs=50.0, seed=2)
    p0, c = EkfParams(adaptive_gain=1.0), 7.0  # the inflation on, to scale it too
    p1 = EkfParams(**{k: c * getattr(p0, k) for k in (
        "gyro_noise_density", "gyro_bias_rw", "gyro_bias_init_std", "accel_noise_density",
        "trans_accel_std", "theta_init_std")}, adaptive_gain=c * c * p0.adaptive_gain)
    y0, y1 = run_ekf_attitude(log, RIGID, p0).y_tcp, run_ekf_attitude(log, RIGID, p1).y_tcp
    np.testing.assert_allclose(y1, y0, rtol=0, atol=1e-9)
    assert "gyro_noise_density" not in TUNE_DEFAULTS["ekf_attitude"]
