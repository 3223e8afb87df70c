"""The RotorPy adapter (the rotorpy extra): RotorPy's own model equals flatctl's, the controller
interface, trajectories both ways, and a flight in both simulators within the integrators' errors."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rotorpy", reason="the rotorpy extra")

from flatctl.controllers import LeeSpec  # noqa: E402
from flatctl.plants.rotorpy import (  # noqa: E402
    FlatctlTrajectory,
    RotorPyController,
    RotorPyTrajectory,
    multirotor,
    quad_params,
)
from flatctl.simulation.simulator import initial_state_on  # noqa: E402
from flatctl.studies.crosscheck import cross_check  # noqa: E402
from flatctl.trajectories import Helix  # noqa: E402
from flatctl.vehicle import CRAZYFLIE_2X, HUMMINGBIRD, Clamp, Effects, RotorDynamics, mix  # noqa: E402
from flatctl.vehicle.aero import Aerodynamics, body_wrench  # noqa: E402
from flatctl.vehicle.params import stack_params  # noqa: E402
from tests.helpers import random_rotations  # noqa: E402

P = CRAZYFLIE_2X.params
FX = Effects(rotor=CRAZYFLIE_2X.rotor, aero=CRAZYFLIE_2X.aero)
HOVER = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0, 0, 0, 1.0]), "w": np.zeros(3),
         "wind": np.zeros(3), "rotor_speeds": np.full(4, P.s_hover)}  # fmt: skip


def test_quad_params_are_rotorpys_crazyflie_but_for_the_inertia():
    from rotorpy.vehicles.crazyflie_params import quad_params as cf

    ours = quad_params(P, FX)
    for key in ("mass", "k_eta", "k_m", "k_d", "k_z", "k_h", "k_flap", "tau_m", "rotor_speed_max", "c_Dx"):
        assert ours[key] == pytest.approx(cf[key], rel=1e-12), key
    np.testing.assert_array_equal(ours["rotor_directions"], cf["rotor_directions"])
    for k in ("r1", "r2", "r3", "r4"):
        np.testing.assert_allclose(ours["rotor_pos"][k], cf["rotor_pos"][k], rtol=1e-10, atol=1e-15)
    assert ours["Izz"] <= ours["Ixx"] + ours["Iyy"]  # Förster's rigid-body inertia, not RotorPy's
    with pytest.raises(ValueError, match="tau_m > 0"):
        quad_params(P, Effects())
    with pytest.raises(ValueError, match="reversible"):
        quad_params(P.replace(bidirectional=True), Effects(rotor=RotorDynamics(0.05)))


def test_rotorpys_allocation_and_wrench_equal_flatctls(rng):
    vehicle = multirotor(P, FX, HOVER)
    # RotorPy's f_to_TM (per-rotor thrust -> thrust, moments) is flatctl's mixer over k_F
    M = np.column_stack([np.r_[p, t] for p, t in (mix(e, P) for e in np.eye(4))])
    np.testing.assert_allclose(vehicle.f_to_TM * P.k_F, M, rtol=1e-12, atol=1e-20)
    # RotorPy's compute_body_wrench against flatctl's rotor-level wrench, with its aerodynamics
    n = 16
    R = random_rotations(rng, n)
    v, w = 2 * rng.standard_normal((n, 3)), 3 * rng.standard_normal((n, 3))
    s = rng.uniform(0.0, P.s_max, (n, 4))
    F, Mb = body_wrench(R, v, w, s, P, FX.aero)
    for i in range(n):
        F_rp, M_rp = vehicle.compute_body_wrench(w[i], s[i], R[i].T @ v[i])
        np.testing.assert_allclose(F[i], F_rp, rtol=1e-12, atol=1e-16)
        np.testing.assert_allclose(Mb[i], M_rp, rtol=1e-11, atol=1e-17)


def test_the_hummingbird_preset_is_the_installed_rotorpys():
    """Every value the preset takes from RotorPy equals the installed (pinned) RotorPy's file."""
    from rotorpy.vehicles.hummingbird_params import quad_params as hb

    p, a = HUMMINGBIRD.params, HUMMINGBIRD.aero
    ours = {"mass": p.m, "Ixx": p.J_x, "Iyy": p.J_y, "Izz": p.J_z, "k_eta": p.k_F, "k_m": p.k_M,
            "c_Dx": a.c_D[0], "c_Dy": a.c_D[1], "c_Dz": a.c_D[2], "k_d": a.k_d, "k_z": a.k_z, "k_h": a.k_h,
            "k_flap": a.k_flap, "tau_m": HUMMINGBIRD.tau_m, "rotor_speed_max": p.s_max,
            "motor_noise_std": HUMMINGBIRD.motor_noise_std}  # fmt: skip
    for key, value in ours.items():
        assert value == pytest.approx(hb[key], rel=1e-12, abs=0.0), key
    assert np.linalg.norm(hb["rotor_pos"]["r1"]) == pytest.approx(p.L, rel=1e-10)


@pytest.mark.parametrize("preset", [CRAZYFLIE_2X, HUMMINGBIRD], ids=lambda v: v.name)
def test_rotorpys_wrench_equals_flatctls_with_every_aero_term_on(rng, preset):
    """RotorPy's own compute_body_wrench, with c_D, k_d, k_z, k_h and k_flap all non-zero and of a size
    where each term is a visible share of the wrench, equals flatctl's rotor-level wrench."""
    P_ = preset.params
    k = P_.k_F * P_.s_hover  # scale the rotor terms to the vehicle (thrust per rotor ~ k_F s_h^2)
    c = P_.m / 0.5  # frame drag and translational lift scaled from a 0.5 kg vehicle
    aero = Aerodynamics(c_D=(0.011 * c, 0.013 * c, 0.02 * c), k_d=0.3 * k / 5.0, k_z=0.2 * k / 5.0, k_h=3.39e-3 * c,
                        k_flap=0.05 * k * P_.L / 5.0)  # fmt: skip
    assert all(c > 0 for c in (*aero.c_D, aero.k_d, aero.k_z, aero.k_h, aero.k_flap))
    fx = Effects(rotor=RotorDynamics(0.05), aero=aero)
    hover = {**HOVER, "rotor_speeds": np.full(4, P_.s_hover)}
    vehicle = multirotor(P_, fx, hover)
    n = 16
    R = random_rotations(rng, n)
    v, w = 5 * rng.standard_normal((n, 3)), 3 * rng.standard_normal((n, 3))
    wind = 2 * rng.standard_normal((n, 3))
    s = rng.uniform(0.2 * P_.s_max, P_.s_max, (n, 4))
    F, Mb = body_wrench(R, v, w, s, P_, aero, wind)
    F0, M0 = body_wrench(R, v, w, s, P_, Aerodynamics(), wind)
    # the air is a visible part of the wrench (so the comparison tests the aerodynamic terms; each
    # term alone moves the force or moment by 0.2 % .. 40 % here, far above the tolerances)
    assert np.min(np.linalg.norm(F - F0, axis=1) / np.linalg.norm(F0, axis=1)) > 1e-3
    assert np.min(np.linalg.norm(Mb - M0, axis=1) / np.linalg.norm(M0, axis=1)) > 1e-4
    for i in range(n):
        F_rp, M_rp = vehicle.compute_body_wrench(w[i], s[i], R[i].T @ (v[i] - wind[i]))
        np.testing.assert_allclose(F[i], F_rp, rtol=1e-11, atol=1e-14 * np.abs(F_rp).max())
        np.testing.assert_allclose(Mb[i], M_rp, rtol=1e-10, atol=1e-13 * np.abs(M_rp).max())
    # each coefficient alone moves RotorPy's wrench (none is silently ignored by either model)
    for name in ("c_D", "k_d", "k_z", "k_h", "k_flap"):
        one = Aerodynamics(**{name: getattr(aero, name)})
        F1, M1 = body_wrench(R, v, w, s, P_, one, wind)
        rp = multirotor(P_, Effects(rotor=RotorDynamics(0.05), aero=one), hover)
        F_rp, M_rp = rp.compute_body_wrench(w[0], s[0], R[0].T @ (v[0] - wind[0]))
        assert not np.allclose(np.r_[F_rp, M_rp], np.r_[F0[0], M0[0]], rtol=1e-9, atol=0), name
        np.testing.assert_allclose(np.r_[F1[0], M1[0]], np.r_[F_rp, M_rp], rtol=1e-10, atol=1e-13 * np.abs(M_rp).max())


def test_the_controller_interface_runs_the_flatctl_step_and_allocation():
    spec = LeeSpec((-20.0, -20.0), (-5.0, -5.0))
    ref = Helix(0.5).flat_output(np.array([1.0]))
    state = initial_state_on(ref, stack_params(P, 1))
    adapter = RotorPyController(spec.build(P), P)
    from scipy.spatial.transform import Rotation

    traj = FlatctlTrajectory(Helix(0.5))
    rp_state = {
        "x": state.r[0],
        "v": state.r_dot[0],
        "q": Rotation.from_matrix(state.R[0]).as_quat(),
        "w": state.omega[0],
    }
    control = adapter.update(1.0, rp_state, traj.update(1.0))
    cmd, _ = spec.build(P).step(state, ref, None)
    alloc = Clamp().allocate(cmd.p, cmd.tau, P)
    np.testing.assert_allclose(control["cmd_motor_speeds"], alloc.s[0], rtol=1e-9)
    np.testing.assert_allclose(control["cmd_thrust"], alloc.p[0], rtol=1e-12)


def test_trajectories_convert_both_ways():
    helix = Helix(0.7, duration=5.0)
    back = RotorPyTrajectory(FlatctlTrajectory(helix), 5.0)
    t = np.linspace(0.0, 5.0, 11)
    a, b = helix.flat_output(t), back.flat_output(t)
    for name in ("r", "r_dot", "r_ddot", "r_dddot", "r_ddddot", "psi", "psi_dot", "psi_ddot"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-15, atol=1e-15)
    assert back.flat_output(1.0).shape == ()


def test_a_flight_agrees_with_rotorpy_within_the_integrators_errors():
    spec = LeeSpec((-21.0, -21.0), (-5.25, -5.25))
    check = cross_check(P, FX, cases=(("lee", spec),), trajectories=(("helix", Helix(0.5, duration=2.0)),))
    row = check.rows[0]
    assert not row.broke and row.agree
    # the reference runs agree far better than either default run's error
    assert row.position["fine"] < 0.1 * row.position["e_rotorpy"]
