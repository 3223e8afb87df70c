"""Rotor mixing (eq. rotors), its inverse, and the clamp allocation with both rotor kinds."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flatctl import QuadParams
from flatctl.vehicle import Clamp, mix, rotor_speeds, unmix

P = QuadParams()
PAPER_MATRIX = np.array(
    [
        [P.k_F, P.k_F, P.k_F, P.k_F],
        [0, -P.k_F * P.L, 0, P.k_F * P.L],
        [-P.k_F * P.L, 0, P.k_F * P.L, 0],
        [-P.k_M, P.k_M, -P.k_M, P.k_M],
    ]
)


def test_mixer_is_the_printed_matrix(rng):
    u = rng.uniform(0, 300**2, (100, 4))
    p, tau = mix(u, P)
    expected = u @ PAPER_MATRIX.T
    np.testing.assert_allclose(p, expected[:, 0], rtol=1e-14)
    np.testing.assert_allclose(tau, expected[:, 1:], rtol=1e-12, atol=1e-18)


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(st.floats(-1e5, 1e5, allow_nan=False), min_size=4, max_size=4))
def test_mixer_inverse_round_trip(u):
    u = np.array(u)
    p, tau = mix(u, P)
    np.testing.assert_allclose(unmix(p, tau, P), u, rtol=1e-9, atol=1e-6)


def test_clamp_exact_when_unsaturated(rng):
    p = rng.uniform(3.0, 7.0, 64)
    tau = rng.uniform(-0.05, 0.05, (64, 3)) * [1, 1, 0.01]
    res = Clamp().allocate(p, tau, P)
    assert not res.saturated.any()
    np.testing.assert_allclose(res.p, p, rtol=1e-12)
    np.testing.assert_allclose(res.tau, tau, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(res.s, np.sqrt(res.u))


def test_clamp_clips_squared_speeds_to_bounds():
    # a large roll torque needs rotor 2 negative and rotor 4 above s_max
    res = Clamp().allocate(np.array([P.m * P.g]), np.array([[2.0, 0.0, 0.0]]), P)
    u_req = res.u_requested[0]
    assert u_req[1] < 0 and u_req[3] > P.s_max**2
    np.testing.assert_array_equal(res.u[0], np.clip(u_req, 0, P.s_max**2))
    np.testing.assert_array_equal(res.saturated[0], [False, True, False, True])
    assert res.s.min() >= 0 and res.s.max() <= P.s_max
    p, tau = mix(res.u, P)
    np.testing.assert_allclose(res.p, p)
    np.testing.assert_allclose(res.tau, tau)


def test_bidirectional_rotors_allow_negative_thrust_per_rotor():
    bi = QuadParams(bidirectional=True)
    res = Clamp().allocate(np.array([bi.m * bi.g]), np.array([[1.0, 0.0, 0.0]]), bi)
    assert res.u[0, 1] < 0 and res.s[0, 1] < 0  # rotor 2 reverses
    assert res.saturated[0].tolist() == [False, False, False, True]  # only the s_max bound is hit
    assert res.s[0, 3] == pytest.approx(bi.s_max)
    # a command needing less than -s_max^2 is clipped there
    res = Clamp().allocate(np.array([-20.0]), np.zeros((1, 3)), bi)
    np.testing.assert_allclose(res.u[0], -(bi.s_max**2))
    np.testing.assert_allclose(rotor_speeds(res.u[0]), -bi.s_max)


def test_allocation_rejects_non_finite_commands():
    with pytest.raises(ValueError, match="must be finite"):
        Clamp().allocate(np.array([np.nan]), np.zeros((1, 3)), P)
