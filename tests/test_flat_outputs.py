"""Flat-output map: open-loop round trip through the physics, consistency with the controllers."""

import math

import numpy as np
import pytest

from flatctl import QuadParams, kernels
from flatctl._backends import MATH
from flatctl.flatness import reference_inputs
from flatctl.simulation import initial_state_on
from flatctl.trajectories import Helix, TangentYaw
from flatctl.vehicle import Clamp, dynamics, mix, stack_params

P = QuadParams()


def _rotor_command(ref, t):
    """Squared rotor speeds of the reference at time t (flat-output map)."""
    return reference_inputs(ref.flat_output(np.array([t])), P).u[0]


def test_rotor_speeds_of_a_reference_reproduce_it_open_loop():
    """Rotor speeds from the flat-output map, fed open loop, fly the reference (2 s at 1 ms)."""
    ref = Helix(1.0, yaw=TangentYaw())
    rhs = kernels.get("rigid_body_rhs", MATH)
    t0, h, steps = 3.0, 1e-3, 2000
    x = dynamics.pack(initial_state_on(ref.flat_output(np.array([t0])), stack_params(P, 1)))[0]
    clamp, pa = Clamp(), stack_params(P, 1)

    def wrench(t):
        u = _rotor_command(ref, t)
        res = clamp.allocate(*mix(u, P), pa)  # through the rotor model: must not saturate
        assert not res.saturated.any()
        return float(res.p[0]), res.tau[0]

    def f(x, p, tau):
        d = rhs(*x[6:15], *x[15:18], p, *tau, P.m, P.g, P.J_x, P.J_y, P.J_z)
        return np.concatenate([x[3:6], d[0:3], d[3:12], d[12:15]])

    worst = 0.0
    for k in range(steps):
        t = t0 + k * h
        w0, wm, w1 = wrench(t), wrench(t + h / 2), wrench(t + h)
        k1 = f(x, *w0)
        k2 = f(x + h / 2 * k1, *wm)
        k3 = f(x + h / 2 * k2, *wm)
        k4 = f(x + h * k3, *w1)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        r_T = ref.flat_output(np.array([t + h])).r[0]
        worst = max(worst, float(np.linalg.norm(x[0:3] - r_T)))
    assert worst < 1e-6, worst


def test_initial_state_on_reference_has_its_heading_and_rates():
    ref = Helix(1.5, yaw=TangentYaw()).flat_output(np.array([4.0]))
    s = initial_state_on(ref, stack_params(P, 1))
    psi = math.atan2(s.R[0, 1, 0], s.R[0, 0, 0])
    assert psi == pytest.approx(float(ref.psi[0]), abs=1e-12)
    # k_B along r'' + g k
    f = ref.r_ddot[0] + [0, 0, P.g]
    np.testing.assert_allclose(s.R[0, :, 2], f / np.linalg.norm(f), atol=1e-14)
    assert np.linalg.norm(s.omega) > 0.1


def test_reference_inputs_agree_with_the_controller_side_kernels():
    """omega_T of the full map equals the rates kernel the Mellinger controller uses."""
    f = Helix(np.array([0.4, 1.3]), yaw=TangentYaw()).flat_output(np.linspace(0.5, 9.5, 7))
    full = reference_inputs(f, P)
    rates = kernels.get("flat_output_rates")(
        *(f.r_ddot[..., i] for i in range(3)), *(f.r_dddot[..., i] for i in range(3)), f.psi, f.psi_dot, P.m, P.g
    )
    np.testing.assert_allclose(np.stack(rates[11:14], -1), full.omega, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(rates[9], full.p, rtol=1e-15)
    assert full.feasible(P).all()
    np.testing.assert_allclose(
        np.einsum("...ji,...jk->...ik", full.R, full.R), np.broadcast_to(np.eye(3), full.R.shape), atol=1e-14
    )
