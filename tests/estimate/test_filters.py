"""Shared filter sections: steady-state and mirrored starts, exact DC gains, time constants,
steppers equal to lfilter."""
import math
import statistics

import numpy as np
import pytest
from scipy import signal

from tcpest.estimate.filters import (MIRROR_TIME_CONSTANTS, CascadeStepper, FilterPath, Section,
                                     bilinear_tf, mirror_samples, run_section)

FS = 100.0


def test_bilinear_first_order_closed_form():
    w, T = 0.5, 1 / FS
    b, a = bilinear_tf([w], [1, w], FS)
    k = 1 + w * T / 2
    assert np.allclose(b, [w * T / 2 / k] * 2, atol=1e-16)
    assert np.allclose(a, [1, -(1 - w * T / 2) / k], atol=1e-16)


def test_section_starts_in_steady_state():
    sec = Section.bilinear([1.0], [1.0, 0.2], FS)  # DC gain 5
    x = np.full(1000, 3.0)
    assert np.max(np.abs(run_section(sec, x) - 15.0)) < 1e-12
    hp = Section.bilinear([1.0, 0.0], [1.0, 1.0], FS)
    assert np.all(run_section(hp, x) == 0.0)


def test_section_with_integrator_refused():
    with pytest.raises(ValueError):
        Section.bilinear([1.0], [1.0, 0.0], FS)


@pytest.mark.parametrize("complement", [False, True])
def test_path_stepper_equals_batch(complement):
    rng = np.random.default_rng(1)
    x = 5 + rng.standard_normal((3000, 3))
    secs = (Section.bilinear([1.0, 0.0], [1.0, 0.3], FS), Section.bilinear([2.0], [1.0, 0.7], FS),
            Section.bilinear([1.0, 0.5, 3.0], [1.0, 2.0, 3.0], FS))
    path = FilterPath(secs, complement)
    batch = path.run(x)
    st = path.stepper(x[0])
    stream = np.array([st.step(row) for row in x])
    assert np.max(np.abs(batch - stream)) < 1e-12


def test_cascade_stepper_scalar():
    sec = Section.bilinear([0.5], [1.0, 0.5], FS)
    x = np.sin(np.arange(500) * 0.1)
    st = CascadeStepper([sec, sec], x[0])
    assert np.max(np.abs(np.array([st.step(v) for v in x]) - run_section(sec, run_section(sec, x)))) < 1e-14


def _loop_from_rest(b, a, x, rest):
    """Per-sample direct form I of b/a (a[0] = 1) at rest on the constant input ``rest``."""
    b, a = list(b), list(a)
    dc = sum(b) / sum(a)
    xs, ys = [rest] * len(b), [dc * rest] * len(a)
    out = []
    for v in x:
        xs = [v] + xs[:-1]
        y = sum(bi * xi for bi, xi in zip(b, xs)) - sum(ai * yi for ai, yi in zip(a[1:], ys))
        ys = [y] + ys[:-1]
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("complement", [False, True])
def test_mirrored_start_is_the_loop_over_the_mirrored_past(complement):
    """run(u, m): a plain loop over u_m ... u_1, u_0, u_1, ..., at rest on median(u_1..u_m)."""
    rng = np.random.default_rng(4)
    u = 3.0 + np.cumsum(rng.standard_normal(1500)) * 0.05
    w = 0.7
    sec = Section.bilinear([w], [1.0, w], FS)
    path = FilterPath((sec, sec), complement)
    m = 400
    rest = statistics.median(u[1:m + 1].tolist())
    ext = [u[k] for k in range(m, 0, -1)] + list(u)
    ref = _loop_from_rest(sec.b, sec.a, _loop_from_rest(sec.b, sec.a, ext, rest), rest)[m:]
    if complement:
        ref = u - ref
    assert np.max(np.abs(path.run(u, m) - ref)) < 1e-12
    # and mirror = 0 is the steady state of the first sample
    ref0 = _loop_from_rest(sec.b, sec.a, _loop_from_rest(sec.b, sec.a, u, u[0]), u[0])
    assert np.max(np.abs(path.run(u) - (u - ref0 if complement else ref0))) < 1e-12


def test_mirrored_start_sees_a_first_sample_spike_once():
    """Linearity: with the mirrored start a spike s in sample 0 adds exactly s times the
    zero-state impulse response (sample 0 is neither mirrored nor in the median); with the
    steady-state start on that sample it acts as a step held since forever."""
    rng = np.random.default_rng(5)
    u = 1.0 + 0.01 * rng.standard_normal(3000)
    spiked = u.copy()
    spiked[0] += 5.0
    sec = Section.bilinear([1.0], [1.0, 0.2], FS)  # DC gain 5
    path = FilterPath((sec,))
    imp = np.zeros(u.size)
    imp[0] = 5.0
    h = signal.lfilter(sec.b, sec.a, imp)
    m = 1000
    d = path.run(spiked, m) - path.run(u, m)
    assert np.max(np.abs(d - h)) < 1e-12 and np.max(np.abs(d)) < 0.05
    held = path.run(spiked) - path.run(u)  # at rest on u_0 + 5 (DC gain 5): 25 - 5 S + h
    step = signal.lfilter(sec.b, sec.a, np.ones(u.size))
    assert held[0] == pytest.approx(25.0, abs=1e-12)
    assert np.max(np.abs(held - (25.0 - 5.0 * step + h))) < 1e-10  # round-off of the reference
    assert held[500] > 9.0  # still 25 exp(-0.2 x 5 s) after 5 s


def test_constant_signal_mirrored_start_is_the_steady_state():
    sec = Section.bilinear([1.0], [1.0, 0.2], FS)
    path = FilterPath((sec, Section.bilinear([1.0, 0.0], [1.0, 1.0], FS)))
    x = np.full(500, 2.5)
    assert np.all(path.run(x, 300) == path.run(x)) and np.max(np.abs(path.run(x))) < 1e-15


@pytest.mark.parametrize("w", [0.05, 0.2, 3.0])
def test_time_constant_of_a_bilinear_first_order_section(w):
    """Pole z = (1 - wT/2)/(1 + wT/2) of the bilinear w/(s + w): tau = -T/ln z, close to 1/w."""
    T = 1 / FS
    z = (1 - w * T / 2) / (1 + w * T / 2)
    sec = Section.bilinear([w], [1.0, w], FS)
    assert sec.time_constant(FS) == pytest.approx(-T / math.log(z), rel=1e-12)
    assert sec.time_constant(FS) == pytest.approx(1 / w, rel=1e-4)
    path = FilterPath((sec, Section.bilinear([1.0], [1.0, 10 * w], FS)), complement=True)
    assert path.time_constant(FS) == sec.time_constant(FS)  # the slowest pole counts


def test_mirror_samples_is_eight_time_constants_at_most_the_log():
    assert MIRROR_TIME_CONSTANTS == 8.0
    assert mirror_samples(5.0, FS, 100000) == 4000
    assert mirror_samples(5.0, FS, 1000) == 999
    assert mirror_samples(5.0, FS, 1) == 0 and mirror_samples(0.0, FS, 100) == 0
