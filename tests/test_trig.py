"""tcpest.trig: sin/cos through the half-angle tangent against math.sin/math.cos per element."""
import math

import numpy as np
import pytest

from tcpest.estimate.kinematics import rigid_body_tcp
from tcpest.trig import CHUNK, SMALL, rows_per_chunk, sin_cos

TOL = 4e-16  # a few units in the last place of 1


def _math(theta):
    flat = np.asarray(theta, float).ravel()
    return (np.array([math.sin(v) for v in flat]).reshape(np.shape(theta)),
            np.array([math.cos(v) for v in flat]).reshape(np.shape(theta)))


@pytest.mark.parametrize("half_range", [math.pi, 10.0, 1e3, 1e6])
def test_sin_cos_matches_math_per_element(half_range):
    theta = np.random.default_rng(int(half_range)).uniform(-half_range, half_range, 3 * CHUNK + 11)
    s, c = sin_cos(theta)
    ms, mc = _math(theta)
    assert np.max(np.abs(s - ms)) <= TOL and np.max(np.abs(c - mc)) <= TOL


def test_sin_cos_edge_values():
    edges = [0.0, -0.0, 1e-300, -1e-300, math.pi, -math.pi, math.pi / 2, -math.pi / 2,
             np.nextafter(math.pi, 0), 3 * math.pi, -5 * math.pi, 2 * math.pi, 1e-8]
    theta = np.array(edges * 10)  # > SMALL elements: the half-angle path
    assert theta.size >= SMALL
    s, c = sin_cos(theta)
    ms, mc = _math(theta)
    assert np.max(np.abs(s - ms)) <= TOL and np.max(np.abs(c - mc)) <= TOL
    assert math.copysign(1, s[1]) == -1  # sin(-0) = -0
    with np.errstate(invalid="ignore"):
        s, c = sin_cos(np.array([np.nan, np.inf, -np.inf] * 30))
    assert np.all(np.isnan(s)) and np.all(np.isnan(c))


def test_small_and_large_paths_agree_and_keep_shapes():
    rng = np.random.default_rng(4)
    big = rng.uniform(-4, 4, (rows_per_chunk(5) * 2 + 3, 5))
    for theta in (big, np.asfortranarray(big), big.T, big[: SMALL // 10], big[:3, :2].reshape(6),
                  big.reshape(-1, 5, 1)[:50]):
        s, c = sin_cos(theta)
        assert s.shape == c.shape == theta.shape
        assert np.max(np.abs(s - np.sin(theta))) <= TOL and np.max(np.abs(c - np.cos(theta))) <= TOL
    s, c = sin_cos(0.3)  # scalars work
    assert abs(s - math.sin(0.3)) <= TOL and abs(c - math.cos(0.3)) <= TOL


def test_rigid_body_tcp_across_chunk_boundaries_matches_a_loop():
    rng = np.random.default_rng(7)
    lengths, h0 = (10.0, 9.0, 8.0, 7.5, 3.0), 4.0
    n = 2 * rows_per_chunk(len(lengths)) + 17
    theta = np.asfortranarray(rng.uniform(-math.pi, math.pi, (n, len(lengths))))
    x, y = rigid_body_tcp(theta, lengths, h0)
    for k in rng.choice(n, 400, replace=False).tolist() + [0, n - 1, rows_per_chunk(5) - 1,
                                                           rows_per_chunk(5)]:
        rx = sum(L * math.cos(th) for L, th in zip(lengths, theta[k]))
        ry = h0 + sum(L * math.sin(th) for L, th in zip(lengths, theta[k]))
        assert abs(x[k] - rx) < 1e-13 and abs(y[k] - ry) < 1e-13


def test_vertical_acceleration_across_chunk_boundaries_matches_a_loop():
    from tcpest.conventions import G, vertical_acceleration
    rng = np.random.default_rng(8)
    n = 2 * CHUNK + 5
    f_xi, f_zeta = rng.normal(0, 12, n), rng.normal(G, 12, n)
    theta = rng.uniform(-math.pi, math.pi, n)
    a_y = vertical_acceleration(f_xi, f_zeta, theta)
    for k in rng.choice(n, 400, replace=False).tolist() + [0, n - 1, CHUNK - 1, CHUNK]:
        ref = math.sin(theta[k]) * f_xi[k] + math.cos(theta[k]) * f_zeta[k] - G
        assert abs(a_y[k] - ref) < 1e-13
    # broadcasting (one theta for many samples) takes the plain path and agrees
    assert np.max(np.abs(vertical_acceleration(f_xi[:100], f_zeta[:100], 0.3)
                         - (f_xi[:100] * math.sin(0.3) + f_zeta[:100] * math.cos(0.3) - G))) < 1e-13
