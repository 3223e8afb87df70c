"""Rigid-body dynamics and the RK4 integrator: equilibria, invariants, order, batching."""

import numpy as np
import pytest

from flatctl import QuadParams, VehicleState, so3
from flatctl.vehicle import dynamics
from tests.helpers import random_rotations


def test_hover_is_an_exact_equilibrium(params):
    s = VehicleState.hover([1.0, -2.0, 3.0])
    r_dot, r_ddot, R_dot, omega_dot = dynamics.state_derivative(s, params.m * params.g, np.zeros(3), params)
    assert not r_dot.any() and not r_ddot.any() and not R_dot.any() and not omega_dot.any()
    s2 = dynamics.integrate(s, params.m * params.g, np.zeros(3), params, 1e-3, 10_000)
    np.testing.assert_array_equal(s2.r, s.r)
    np.testing.assert_array_equal(s2.R, np.eye(3))
    np.testing.assert_array_equal(s2.r_dot, 0.0)


def test_free_fall_matches_closed_form(params, rng):
    R0 = random_rotations(rng, 1)[0]
    v0 = np.array([1.0, -0.5, 3.0])
    s = VehicleState(np.zeros(3), v0, R0, np.zeros(3))
    T = 2.0
    s2 = dynamics.integrate(s, 0.0, np.zeros(3), params, 1e-3, 2000)
    expected = v0 * T - 0.5 * params.g * T**2 * np.array([0, 0, 1.0])
    np.testing.assert_allclose(s2.r, expected, atol=1e-11)
    np.testing.assert_allclose(s2.r_dot, v0 - params.g * T * np.array([0, 0, 1.0]), atol=1e-11)
    np.testing.assert_allclose(s2.R, R0, atol=1e-14)


@pytest.fixture(scope="module")
def torque_free_run():
    p = QuadParams(J_x=0.02, J_y=0.03, J_z=0.04)  # three distinct moments
    rng = np.random.default_rng(7)
    s = VehicleState(np.zeros(3), np.zeros(3), random_rotations(rng, 1)[0], np.array([1.0, 2.0, -0.7]))
    out = dynamics.integrate(s, 0.0, np.zeros(3), p, 1e-3, 100_000)  # 100 s
    return p, s, out


def test_torque_free_body_conserves_momentum_and_energy(torque_free_run):
    p, s, out = torque_free_run
    J = p.J
    L0 = s.R @ J @ s.omega
    L1 = out.R @ J @ out.omega
    np.testing.assert_allclose(L1, L0, rtol=1e-10, atol=1e-12)
    E0 = 0.5 * s.omega @ J @ s.omega
    E1 = 0.5 * out.omega @ J @ out.omega
    assert abs(E1 - E0) <= 1e-10 * E0


def test_rotation_stays_orthonormal_over_1e5_steps(torque_free_run):
    _, _, out = torque_free_run
    assert np.abs(out.R.T @ out.R - np.eye(3)).max() < 1e-12
    assert abs(np.linalg.det(out.R) - 1.0) < 1e-12


def test_rk4_converges_with_fourth_order(params):
    s = VehicleState(
        np.zeros(3), np.array([0.2, 0.0, 0.1]), so3.rotation_about([1, 1, 0], 0.3), np.array([0.5, -0.8, 0.3])
    )
    thrust, torque, T = 1.2 * params.m * params.g, np.array([0.01, -0.02, 0.005]), 1.0
    ref = dynamics.pack(dynamics.integrate(s, thrust, torque, params, T / 6400, 6400).batched())
    errors = []
    for n in (25, 50, 100, 200):
        out = dynamics.pack(dynamics.integrate(s, thrust, torque, params, T / n, n).batched())
        errors.append(np.abs(out - ref).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.8) & (orders < 4.3)), (errors, orders)


def test_batch_equals_single_runs_bit_for_bit(rng):
    n = 6
    R = random_rotations(rng, n)
    state = VehicleState(rng.standard_normal((n, 3)), rng.standard_normal((n, 3)), R, rng.standard_normal((n, 3)))
    p = rng.uniform(3, 8, n)
    tau = 0.01 * rng.standard_normal((n, 3))
    batch = dynamics.integrate(state, p, tau, QuadParams(), 1e-3, 500)
    for i in range(n):
        single = dynamics.integrate(state.vehicle(i), p[i], tau[i], QuadParams(), 1e-3, 500)
        for name in ("r", "r_dot", "R", "omega"):
            np.testing.assert_array_equal(getattr(batch, name)[i], getattr(single, name))


def test_parallel_and_serial_kernels_agree_bit_for_bit(rng):
    n = 300  # above the parallel threshold
    R = random_rotations(rng, n)
    x = dynamics.pack(
        VehicleState(rng.standard_normal((n, 3)), rng.standard_normal((n, 3)), R, rng.standard_normal((n, 3)))
    )
    from flatctl.vehicle import stack_params

    pa = stack_params(QuadParams(), n)
    p = rng.uniform(3, 8, n)
    tau = 0.01 * rng.standard_normal((n, 3))
    a, b = x.copy(), x.copy()
    act = np.ones(n, dtype=bool)
    dynamics.advance_serial(a, p, tau, pa.m, pa.g, pa.J_x, pa.J_y, pa.J_z, 1e-3, 50, act)
    dynamics.advance_parallel(b, p, tau, pa.m, pa.g, pa.J_x, pa.J_y, pa.J_z, 1e-3, 50, act)
    np.testing.assert_array_equal(a, b)


def test_integrate_rejects_bad_input(params):
    s = VehicleState.hover()
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        dynamics.integrate(s, 1.0, np.zeros(3), params, 0.0, 10)
    with pytest.raises(ValueError, match="state.r is not finite"):
        dynamics.integrate(
            VehicleState(np.full(3, np.nan), np.zeros(3), np.eye(3), np.zeros(3)), 1.0, np.zeros(3), params, 1e-3, 1
        )
    with pytest.raises(ValueError, match="VehicleState.R must have shape"):
        VehicleState(np.zeros(3), np.zeros(3), np.eye(4), np.zeros(3))
