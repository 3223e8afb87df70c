"""Rotor dynamics and aerodynamics in the plant: closed forms, limits, RotorPy's equations term by term."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flatctl import QuadParams, VehicleState
from flatctl.simulation import RK4Plant
from flatctl.vehicle import dynamics
from flatctl.vehicle.aero import ROTOR_DRAG_SIGNS, Aerodynamics, body_wrench, rotor_positions
from flatctl.vehicle.motors import RotorDynamics
from flatctl.vehicle.params import stack_params
from flatctl.vehicle.rotors import mix
from tests.helpers import random_rotations

P = QuadParams()


def plant_table(params: QuadParams, n: int, rotor=None, aero=None) -> np.ndarray:
    """The per-vehicle table of dynamics.advance_rotors, built here from its column names."""
    rotor = RotorDynamics() if rotor is None else rotor
    aero = Aerodynamics() if aero is None else aero
    pa = stack_params(params, n)
    values = {
        "m": pa.m, "g": pa.g, "J_x": pa.J_x, "J_y": pa.J_y, "J_z": pa.J_z, "k_F": pa.k_F, "k_M": pa.k_M,
        "tau_up": rotor.up, "tau_down": rotor.down, "c_Dx": aero.c_D[0], "c_Dy": aero.c_D[1], "c_Dz": aero.c_D[2],
        "k_d": aero.k_d, "k_z": aero.k_z, "k_h": aero.k_h, "k_flap": aero.k_flap,
        "s_lo": np.where(pa.u_min < 0, -pa.s_max, 0.0), "s_hi": pa.s_max,
    }  # fmt: skip
    return np.ascontiguousarray(
        np.stack([np.broadcast_to(values[c], (n,)) for c in dynamics.PLANT_TABLE_COLUMNS], axis=1)
    )


def fly(x, s, s_cmd, table, params, periods, wind=None, period=0.01):
    """Advance `periods` control periods under a held rotor command; returns the states at every instant."""
    plant = RK4Plant()
    n = x.shape[0]
    wind = np.zeros((n, 3)) if wind is None else np.broadcast_to(wind, (n, 3)).copy()
    pos = np.ascontiguousarray(rotor_positions(np.full(n, params.L)))
    xs, ss = [x.copy()], [s.copy()]
    for _ in range(periods):
        plant.advance_rotors(x, s, s_cmd, table, pos, ROTOR_DRAG_SIGNS, wind, period, np.ones(n, dtype=np.bool_))
        xs.append(x.copy())
        ss.append(s.copy())
    return np.array(xs), np.array(ss)


# ----------------------------------------------------------------------------- rotor lag
@pytest.mark.parametrize("tau", [0.005, 0.03, 0.08])
def test_rotor_step_response_is_the_first_order_exponential(tau):
    """s(t) = s_c + (s_0 - s_c) exp(-t / tau_m) for a step of the command (up and down)."""
    x = dynamics.pack(VehicleState.hover(n=2))
    s0 = np.full((2, 4), P.s_hover)
    s_cmd = np.array([[1.3 * P.s_hover] * 4, [0.6 * P.s_hover] * 4])
    _, ss = fly(x, s0.copy(), s_cmd, plant_table(P, 2, RotorDynamics(tau)), P, 30)
    t = 0.01 * np.arange(31)[:, None, None]
    expected = s_cmd + (s0 - s_cmd) * np.exp(-t / tau)
    np.testing.assert_allclose(ss, expected, rtol=1e-12, atol=1e-9)


def test_up_and_down_constants_apply_to_spin_up_and_spin_down():
    rotor = RotorDynamics(tau_up=0.02, tau_down=0.06)
    x = dynamics.pack(VehicleState.hover(n=1))
    s0 = np.full((1, 4), P.s_hover)
    s_cmd = np.array([[1.2, 0.8, 1.2, 0.8]]) * P.s_hover
    _, ss = fly(x, s0.copy(), s_cmd, plant_table(P, 1, rotor), P, 10)
    t = 0.01 * np.arange(11)[:, None]
    tau = np.array([0.02, 0.06, 0.02, 0.06])
    np.testing.assert_allclose(ss[:, 0], s_cmd[0] + (s0[0] - s_cmd[0]) * np.exp(-t / tau), rtol=1e-12)


def test_the_body_climbs_with_the_thrust_of_the_lagged_rotors():
    """Level vehicle, equal rotors stepping from s_0 to s_c: m z'' = 4 k_F s(t)^2 - m g, integrated in closed form."""
    tau, periods = 0.04, 50
    s_0, s_c = P.s_hover, 1.2 * P.s_hover
    x = dynamics.pack(VehicleState.hover(n=1))
    xs, _ = fly(x, np.full((1, 4), s_0), np.full((1, 4), s_c), plant_table(P, 1, RotorDynamics(tau)), P, periods)
    t = 0.01 * np.arange(periods + 1)
    a, D = 4 * P.k_F / P.m, s_0 - s_c
    e1, e2 = np.exp(-t / tau), np.exp(-2 * t / tau)
    v = a * (s_c**2 * t + 2 * s_c * D * tau * (1 - e1) + D**2 * tau / 2 * (1 - e2)) - P.g * t
    z = a * (s_c**2 * t**2 / 2 + 2 * s_c * D * tau * (t - tau * (1 - e1)) + D**2 * tau / 2 * (t - tau / 2 * (1 - e2)))
    z -= P.g * t**2 / 2
    # RK4 at 1 ms on a smooth input: global error O(h^4), far below 1e-9 m here
    np.testing.assert_allclose(xs[:, 0, 5], v, atol=1e-10)
    np.testing.assert_allclose(xs[:, 0, 2], z, atol=1e-10)
    np.testing.assert_array_equal(xs[:, 0, 0:2], 0.0)


def test_instantaneous_rotors_without_air_are_the_ideal_plant(rng):
    """tau_m = 0, no air: the rotor-level plant equals the held-wrench plant of eq. (rotors) to rounding."""
    n = 16
    R = random_rotations(rng, n)
    x = np.concatenate(
        [rng.standard_normal((n, 3)), rng.standard_normal((n, 3)), R.reshape(n, 9), rng.standard_normal((n, 3))], 1
    )
    u = rng.uniform(0.2, 1.0, (n, 4)) * P.s_max**2
    s_cmd = np.sqrt(u)
    p, tau = mix(u, P)
    x_ideal = x.copy()
    dynamics.advance(x_ideal, p, tau, stack_params(P, n), 1e-3, 10, np.ones(n, dtype=np.bool_))
    xs, ss = fly(x.copy(), np.zeros((n, 4)), s_cmd, plant_table(P, n), P, 1)
    np.testing.assert_allclose(xs[-1], x_ideal, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ss[-1], s_cmd)


def test_rotor_speeds_stay_within_their_bounds():
    """A command beyond the bounds is clipped to [0, s_max] (the rotor state never leaves them)."""
    x = dynamics.pack(VehicleState.hover(n=1))
    s_cmd = np.array([[2 * P.s_max, -50.0, P.s_max, 0.0]])
    _, ss = fly(x, np.full((1, 4), P.s_hover), s_cmd, plant_table(P, 1, RotorDynamics(0.01)), P, 20)
    assert ss.min() >= 0.0 and ss.max() <= P.s_max
    np.testing.assert_allclose(ss[-1, 0], [P.s_max, 0.0, P.s_max, 0.0], atol=1e-6)


def test_rotor_dynamics_validation():
    with pytest.raises(ValueError, match="tau_m must be finite and >= 0"):
        RotorDynamics(tau_m=-0.01)
    with pytest.raises(ValueError, match="needs a rotor lag"):
        RotorDynamics(tau_m=0.0, noise_std=1.0)
    assert not RotorDynamics().active and RotorDynamics(0.02).active
    assert RotorDynamics(0.02, tau_down=0.05).up == 0.02


# ----------------------------------------------------------------------------- aerodynamics
def test_terminal_velocity_under_frame_drag_is_its_closed_form():
    """Rotors stopped, falling from rest: m v' = -m g + c_D,z v^2, so v(t) = -v_t tanh(g t / v_t), v_t = sqrt(m g / c_D,z)."""
    c = 0.02
    x = dynamics.pack(VehicleState.hover(n=1))
    table = plant_table(P, 1, aero=Aerodynamics(c_D=(0.0, 0.0, c)))
    xs, _ = fly(x, np.zeros((1, 4)), np.zeros((1, 4)), table, P, 800)  # 8 s, 5 time constants
    t = 0.01 * np.arange(801)
    v_t = math.sqrt(P.m * P.g / c)
    np.testing.assert_allclose(xs[:, 0, 5], -v_t * np.tanh(P.g * t / v_t), atol=1e-9)
    assert abs(xs[-1, 0, 5] + v_t) < 1e-3 * v_t


def test_a_hovering_vehicle_is_carried_by_a_steady_wind_as_the_closed_form_says():
    """Hover thrust, horizontal wind w along x, frame drag c_x: u = w - v_x obeys m u' = -c_x u^2,
    so u(t) = u_0 / (1 + c_x u_0 t / m); the vertical and lateral motion stay zero."""
    c, w = 0.01, 4.0
    x = dynamics.pack(VehicleState.hover(n=1))
    table = plant_table(P, 1, aero=Aerodynamics(c_D=(c, 2 * c, 3 * c)))
    s = np.full((1, 4), P.s_hover)
    xs, _ = fly(x, s.copy(), s, table, P, 500, wind=np.array([w, 0.0, 0.0]))
    t = 0.01 * np.arange(501)
    u = w / (1 + c * w * t / P.m)
    np.testing.assert_allclose(xs[:, 0, 3], w - u, atol=1e-10)
    np.testing.assert_allclose(xs[:, 0, [1, 2, 4, 5]], 0.0, atol=1e-12)


def rotorpy_wrench(R, v, omega, s, k_eta, k_m, rotor_pos, rotor_dir, c_D, k_d, k_z, k_h, k_flap, wind):
    """RotorPy's Multirotor.compute_body_wrench (rotorpy/vehicles/multirotor.py), rewritten in numpy
    for one vehicle as it is printed there: airspeed, local airspeeds, T, D, H, M_flap, translational lift."""

    def hat(a):
        return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])

    body_airspeed = R.T @ (v - wind)
    local = body_airspeed[:, None] + hat(omega) @ rotor_pos.T
    T = np.array([0, 0, k_eta])[:, None] * s**2
    D = -np.linalg.norm(body_airspeed) * np.diag(c_D) @ body_airspeed
    H = -s * (np.diag([k_d, k_d, k_z]) @ local)
    M_flap = -k_flap * s * np.array([np.cross(local[:, i], [0, 0, 1]) for i in range(4)]).T
    T = T + np.array([0, 0, k_h])[:, None] * (local[0] ** 2 + local[1] ** 2)
    M_force = -np.einsum("ijk,ik->j", np.array([hat(p) for p in rotor_pos]).transpose(1, 2, 0), T + H)
    M_yaw = rotor_dir * (np.array([0, 0, k_m])[:, None] * s**2)
    return np.sum(T + H, axis=1) + D, M_force + np.sum(M_yaw + M_flap, axis=1)


def test_the_wrench_is_rotorpys_term_by_term(rng):
    aero = Aerodynamics(c_D=(0.011, 0.013, 0.02), k_d=1.19e-4, k_z=2.32e-4, k_h=3e-3, k_flap=2e-5)
    n = 32
    R = random_rotations(rng, n)
    v = 3 * rng.standard_normal((n, 3))
    w = 2 * rng.standard_normal((n, 3))
    s = rng.uniform(0.0, P.s_max, (n, 4))
    wind = rng.standard_normal(3)
    F, M = body_wrench(R, v, w, s, P, aero, wind)
    pos = rotor_positions(P.L)
    for i in range(n):
        F_ref, M_ref = rotorpy_wrench(
            R[i], v[i], w[i], s[i], P.k_F, P.k_M, pos, ROTOR_DRAG_SIGNS, aero.c_D, aero.k_d, aero.k_z, aero.k_h,
            aero.k_flap, wind,
        )  # fmt: skip
        np.testing.assert_allclose(F[i], F_ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(M[i], M_ref, rtol=1e-12, atol=1e-15)


def test_without_air_the_wrench_is_eq_rotors(rng):
    n = 8
    s = rng.uniform(0, P.s_max, (n, 4))
    F, M = body_wrench(random_rotations(rng, n), rng.standard_normal((n, 3)), rng.standard_normal((n, 3)), s, P)
    p, tau = mix(s**2, P)
    np.testing.assert_allclose(F, np.stack([0 * p, 0 * p, p], -1), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(M, tau, rtol=1e-13, atol=1e-16)


def test_aerodynamics_validation():
    with pytest.raises(ValueError, match="k_d must be finite and >= 0"):
        Aerodynamics(k_d=-1.0)
    assert Aerodynamics(c_D=0.1).c_D == (0.1, 0.1, 0.1)
    assert not Aerodynamics().active
