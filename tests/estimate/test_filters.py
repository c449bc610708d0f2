"""Shared filter sections: steady-state start, exact DC gains, steppers equal to lfilter."""
import numpy as np
import pytest

from tcpest.estimate.filters import CascadeStepper, Path, Section, bilinear_tf, run_section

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
    path = Path(secs, complement)
    batch = path.run(x)
    st = path.stepper(x[0])
    stream = np.array([st.step(row) for row in x])
    assert np.max(np.abs(batch - stream)) < 1e-12


def test_cascade_stepper_scalar():
    sec = Section.bilinear([0.5], [1.0, 0.5], FS)
    x = np.sin(np.arange(500) * 0.1)
    st = CascadeStepper([sec, sec], x[0])
    assert np.max(np.abs(np.array([st.step(v) for v in x]) - run_section(sec, run_section(sec, x)))) < 1e-14
