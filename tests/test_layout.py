"""The "x" rotor layout beside the paper's "+": geometry, mixer, flat-output map, plants, C, CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner

from flatctl import QuadParams
from flatctl._generated.dynamics import ROTOR_LAYOUTS
from flatctl.cli import main
from flatctl.controllers import SnapController
from flatctl.flatness import reference_inputs
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Helix
from flatctl.vehicle import CRAZYFLIE_2X, HUMMINGBIRD, Clamp, mix, unmix
from flatctl.vehicle.aero import body_wrench, rotor_drag_signs, rotor_positions
from tests.helpers import random_rotations

P = QuadParams()
X = P.replace(layout="x")


def mixer_matrix(params: QuadParams) -> np.ndarray:
    return np.column_stack([np.r_[p, t] for p, t in (mix(e, params) for e in np.eye(4))])


def rotorpy_f_to_TM(d: float, k_eta: float, k_m: float) -> np.ndarray:
    """RotorPy's allocation matrix (``Multirotor.f_to_TM``: thrusts -> thrust, moments) of its
    crazyflie_params.py / hummingbird_params.py geometry, rebuilt here from the numbers of those files."""
    rotor_pos = d * np.array(
        [[0.70710678118, 0.70710678118, 0], [0.70710678118, -0.70710678118, 0],
         [-0.70710678118, -0.70710678118, 0], [-0.70710678118, 0.70710678118, 0]]
    )  # fmt: skip
    rotor_dir = np.array([1, -1, 1, -1])
    arms = np.column_stack([np.cross(r, [0, 0, 1])[0:2] for r in rotor_pos])
    return np.vstack([np.ones((1, 4)), arms, (k_m / k_eta) * rotor_dir])


@pytest.mark.parametrize("preset", [CRAZYFLIE_2X, HUMMINGBIRD], ids=lambda v: v.name)
def test_x_mixer_is_rotorpys_allocation_of_the_published_vehicles(preset):
    params = preset.params
    assert params.layout == "x"
    # thrust of rotor i is k_F u_i: flatctl's mixer = RotorPy's f_to_TM times k_F (to the 11 digits of 0.70710678118)
    np.testing.assert_allclose(
        mixer_matrix(params), params.k_F * rotorpy_f_to_TM(params.L, params.k_F, params.k_M), rtol=2e-11, atol=0
    )


def test_the_plus_mixer_is_eq_rotors_and_the_layouts_differ_by_the_45_degree_arms():
    kFL, kM = P.k_F * P.L, P.k_M
    np.testing.assert_allclose(
        mixer_matrix(P),
        [[P.k_F] * 4, [0, -kFL, 0, kFL], [-kFL, 0, kFL, 0], [-kM, kM, -kM, kM]],
        rtol=1e-14,
    )
    l = kFL / math.sqrt(2)
    np.testing.assert_allclose(
        mixer_matrix(X), [[P.k_F] * 4, [l, -l, -l, l], [-l, -l, l, l], [kM, -kM, kM, -kM]], rtol=1e-14
    )


@pytest.mark.parametrize("layout", ["+", "x"])
def test_rotor_geometry_table_and_mixer_agree(layout):
    """Forces k_F u_i k_B at the positions of ROTOR_LAYOUTS plus the drag torques give the generated mixer."""
    params = P.replace(layout=layout)
    d = rotor_positions(params.L, layout)
    sig = rotor_drag_signs(layout)
    np.testing.assert_array_equal(d / params.L, np.array(ROTOR_LAYOUTS[layout]["positions"]))
    cols = []
    for i in range(4):
        torque = np.cross(d[i], [0.0, 0.0, params.k_F]) + sig[i] * params.k_M * np.array([0.0, 0.0, 1.0])
        cols.append(np.r_[params.k_F, torque])
    np.testing.assert_allclose(np.column_stack(cols), mixer_matrix(params), rtol=1e-14, atol=1e-20)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), params.L, rtol=1e-15)


def test_layout_codes_broadcast_per_vehicle():
    d = rotor_positions([0.25, 0.1], np.array([0, 1]))
    np.testing.assert_allclose(d[0], rotor_positions(0.25, "+"))
    np.testing.assert_allclose(d[1], rotor_positions(0.1, "x"))
    np.testing.assert_array_equal(rotor_drag_signs(np.array([0, 1])), [[-1, 1, -1, 1], [1, -1, 1, -1]])
    with pytest.raises(ValueError, match="layout must be one of"):
        QuadParams(layout="h")
    with pytest.raises(ValueError, match="layout must be one of"):
        rotor_positions(0.2, "y")


def test_symbolic_mixers_derive_from_the_geometry_and_decouple_in_pair_sums_and_differences():
    pytest.importorskip("sympy", reason="the derive extra (sympy)")
    import sympy as sp

    from derivations import model

    assert sp.simplify(model.mixing_matrix("+") - model.PAPER_MIXER) == sp.zeros(4, 4)
    for layout in ("+", "x"):
        M = model.mixing_matrix(layout)
        assert model.pairs_decouple(M), layout  # what TorquePriority's closed form relies on
        assert sp.simplify(M.det()) != 0


@pytest.mark.parametrize("layout", ["+", "x"])
def test_without_air_the_rotor_level_wrench_is_the_layouts_mixer(layout, rng):
    params = P.replace(layout=layout)
    n = 8
    s = rng.uniform(0, params.s_max, (n, 4))
    F, M = body_wrench(random_rotations(rng, n), rng.standard_normal((n, 3)), rng.standard_normal((n, 3)), s, params)
    p, tau = mix(s**2, params)
    np.testing.assert_allclose(F, np.stack([0 * p, 0 * p, p], -1), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(M, tau, rtol=1e-13, atol=1e-16)


def test_flat_output_map_rotor_speeds_follow_the_layout_and_nothing_else_does():
    ref = Helix(np.array([0.8])).flat_output(np.linspace(0.0, 10.0, 101))[:, 0]
    plus, x = reference_inputs(ref, P), reference_inputs(ref, X)
    for name in ("R", "p", "p_dot", "p_ddot", "omega", "alpha", "tau"):
        np.testing.assert_array_equal(getattr(x, name), getattr(plus, name))
    # the rotor speeds realize the reference's thrust and torque through the layout's own mixer
    for ri, params in ((plus, P), (x, X)):
        p, tau = mix(ri.u, params)
        np.testing.assert_allclose(p, ri.p, rtol=1e-12)
        np.testing.assert_allclose(tau, ri.tau, rtol=1e-9, atol=1e-12 * np.abs(ri.tau).max())
    assert np.abs(x.u - plus.u).max() > 1.0  # the layouts need different rotor speeds for the same torque


def test_an_unsaturated_flight_is_the_same_on_either_layout():
    """The controllers command thrust and body torque: an exact allocation delivers the same wrench."""
    runs = {
        layout: simulate(SnapController(), Helix(0.5), P.replace(layout=layout), config=SimConfig(record=True))
        for layout in ("+", "x")
    }
    a, b = runs["+"], runs["x"]
    assert a.saturation_fraction[0] == 0 and b.saturation_fraction[0] == 0
    np.testing.assert_allclose(b.recording.r, a.recording.r, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.recording.p, a.recording.p, rtol=1e-12)
    assert b.delta[0] == pytest.approx(a.delta[0], rel=1e-6)
    # the rotor speeds are the layouts' own: the x inverse of the same wrench
    np.testing.assert_allclose(b.recording.s[10, 0] ** 2, unmix(b.recording.p[10, 0], b.recording.tau[10, 0], X))


def test_x_layout_saturates_later_in_roll_and_pitch_torque_on_the_diagonal():
    """A pure roll torque uses all four rotors of the x layout (arms L/sqrt 2) but only two on "+"."""
    tau = np.array([[0.8, 0.0, 0.0]])
    p = np.array([P.m * P.g])
    plus, x = Clamp().allocate(p, tau, P), Clamp().allocate(p, tau, X)
    assert plus.saturated.any() and not x.saturated.any()
    np.testing.assert_allclose(x.tau, tau, rtol=1e-12, atol=1e-15)


def test_c_clamp_allocation_follows_the_layout(rng):
    from flatctl.export import CompilerError, c_controller

    ctrl = SnapController(params=X)
    try:
        cc = c_controller(ctrl, "double")
    except CompilerError as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"no C compiler: {exc}")
    from flatctl.simulation.simulator import initial_state_on
    from flatctl.vehicle.params import stack_params

    ref = Helix(np.linspace(0.2, 1.6, 12)).flat_output(np.array([3.0]))[0]
    state = initial_state_on(ref, stack_params(X, 12))
    state = type(state)(state.r + 0.05 * rng.standard_normal((12, 3)), state.r_dot, state.R, state.omega)
    memory = cc.initial_memory(12)
    command, _ = cc.step(state, ref, memory)
    python = Clamp().allocate(command.p, command.tau, X)
    np.testing.assert_allclose(cc.last_command["s"], python.s, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(cc.last_command["p_realized"], python.p, rtol=1e-12)
    np.testing.assert_allclose(cc.last_command["tau_realized"], python.tau, rtol=1e-9, atol=1e-15)
    plus = Clamp().allocate(command.p, command.tau, P)
    assert np.abs(plus.s - python.s).max() > 1.0


def test_mujoco_rotor_sites_follow_the_layout(rng):
    pytest.importorskip("mujoco", reason="the mujoco extra")
    import mujoco

    from flatctl.plants.mujoco import MuJoCoPlant

    model, data = MuJoCoPlant().engine(X)
    np.testing.assert_allclose(model.site_pos, rotor_positions(X.L, "x"), rtol=1e-15, atol=1e-17)
    for R in random_rotations(rng, 3):
        u = rng.uniform(0.0, X.s_max**2, 4)
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        data.qpos[3:7] = q
        data.ctrl[:] = u
        mujoco.mj_forward(model, data)
        p, tau = mix(u, X)
        np.testing.assert_allclose(data.qfrc_actuator[0:3], p * R[:, 2], rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(data.qfrc_actuator[3:6], tau, rtol=1e-12, atol=1e-15)


def test_cli_simulate_layout_option():
    runner = CliRunner()
    out = runner.invoke(main, ["simulate", "--omega", "0.3", "--duration", "2", "--layout", "x"])
    assert out.exit_code == 0, out.output
    assert "'x' layout" in out.output
    cf = runner.invoke(main, ["simulate", "--omega", "0.3", "--duration", "2", "--vehicle", "crazyflie"])
    assert cf.exit_code == 0 and "'x' layout" in cf.output
    plus = runner.invoke(main, ["simulate", "--duration", "2", "--vehicle", "crazyflie", "--layout", "+"])
    assert plus.exit_code == 0 and "'+' layout" in plus.output
    bad = runner.invoke(main, ["simulate", "--layout", "h"])
    assert bad.exit_code == 2 and "--layout" in bad.output
