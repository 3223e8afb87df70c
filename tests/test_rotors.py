"""Rotor mixing (eq. rotors), its inverse, and what is particular to the clamp (other allocation tests:
test_allocation.py, which runs every allocator, the clamp included)."""

import numpy as np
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
    """Eq. (rotors) of the paper, the "+" layout (the torque-priority allocator's closed form relies on it)."""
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


def test_clamp_clips_reversed_rotors_at_minus_s_max_squared():
    """Bidirectional rotors: a command needing less than -s_max^2 is clipped there (the other
    allocators' bidirectional behaviour is tested in test_allocation.py)."""
    bi = QuadParams(bidirectional=True)
    res = Clamp().allocate(np.array([-20.0]), np.zeros((1, 3)), bi)
    np.testing.assert_allclose(res.u[0], -(bi.s_max**2))
    np.testing.assert_allclose(rotor_speeds(res.u[0]), -bi.s_max)
