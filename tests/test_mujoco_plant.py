"""The MuJoCo plant: model, frames, closed forms, frozen and non-finite vehicles, agreement with flatctl's plant.

Closed-form tolerances: thrust, gravity and torque are held constant, so the exact solutions below are
polynomials of degree <= 2 in time (and rotations about a fixed axis), which RK4 integrates exactly; what
remains is rounding.  The cross-plant tolerance of delta is justified in reports/validation/README.md.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco", reason="optional extra flatctl[mujoco] (the mujoco package) is not installed")

from analysis.validation import validate  # noqa: E402
from flatctl import QuadParams, so3  # noqa: E402
from flatctl.cli.options import PLANTS  # noqa: E402
from flatctl.plants import MuJoCoIntegrator, MuJoCoPlant, quad_mjcf  # noqa: E402
from flatctl.simulation import RK4Plant, SimConfig, VehicleStatus, simulate  # noqa: E402
from flatctl.studies.paper import paper_configurations  # noqa: E402
from flatctl.studies.sweep import HelixSweep, run_sweep  # noqa: E402
from flatctl.studies.validation import (  # noqa: E402
    BUILTIN,
    MUJOCO,
    ValidationExperiment,
    compare,
    headline,
    order_study,
)
from flatctl.trajectories import Helix  # noqa: E402
from flatctl.vehicle.params import stack_params  # noqa: E402
from flatctl.vehicle.rotors import mix, unmix  # noqa: E402
from tests.helpers import random_rotations  # noqa: E402

PERIOD = 0.01
E3 = np.array([0.0, 0.0, 1.0])


def _state(r=(0, 0, 0), v=(0, 0, 0), R=None, w=(0, 0, 0)) -> np.ndarray:
    R = np.eye(3) if R is None else R
    x = np.zeros((1, 18))
    x[0, 0:3], x[0, 3:6], x[0, 6:15], x[0, 15:18] = r, v, np.asarray(R).ravel(), w
    return x


def _fly(plant, x, p, tau, params, T):
    pa = stack_params(params, x.shape[0])
    p = np.broadcast_to(np.asarray(p, float), (x.shape[0],)).copy()
    tau = np.broadcast_to(np.asarray(tau, float), (x.shape[0], 3)).copy()
    for _ in range(int(round(T / PERIOD))):
        plant.advance(x, p, tau, pa, PERIOD, np.ones(x.shape[0], dtype=np.bool_))
    return x


def test_mjcf_compiles_to_the_table_I_vehicle(params):
    model, data = MuJoCoPlant().engine(params)
    assert model.nbody == 2 and model.njnt == 1 and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.body_mass[1] == params.m
    np.testing.assert_array_equal(model.body_inertia[1], [params.J_x, params.J_y, params.J_z])
    np.testing.assert_array_equal(model.body_ipos[1], 0.0)
    np.testing.assert_array_equal(model.body_iquat[1], [1, 0, 0, 0])
    np.testing.assert_array_equal(model.opt.gravity, [0, 0, -params.g])
    assert model.opt.timestep == 1e-3 and model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    np.testing.assert_array_equal(model.dof_damping, 0.0)
    assert model.nu == 4 and not model.actuator_ctrllimited.any()
    L = params.L
    np.testing.assert_array_equal(model.site_pos, [[L, 0, 0], [0, -L, 0], [-L, 0, 0], [0, L, 0]])  # eq. (rotors)
    km = params.k_M
    np.testing.assert_array_equal(model.actuator_gear[:, [2, 5]], [[params.k_F, s * km] for s in (-1, 1, -1, 1)])


def test_rotor_forces_at_the_sites_realize_the_mixer(params, rng):
    """MuJoCo's wrench from forces at the rotor sites equals flatctl's mixer (eq. rotors), at any attitude."""
    model, data = MuJoCoPlant().engine(params)
    for R in random_rotations(rng, 5):
        u = rng.uniform(0.0, params.s_max**2, 4)
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        data.qpos[3:7] = q
        data.ctrl[:] = u
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(data.xmat[1].reshape(3, 3), R, atol=1e-15)  # quaternion of R is R
        p, tau = mix(u, params)
        # free joint: force in world axes, torque in body axes
        np.testing.assert_allclose(data.qfrc_actuator[0:3], p * R[:, 2], rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(data.qfrc_actuator[3:6], tau, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(unmix(p, tau, params), u, rtol=1e-10)


def test_hover_holds(params):
    x = _fly(MuJoCoPlant(), _state(r=(1.0, -2.0, 3.0)), params.hover_thrust, np.zeros(3), params, 10.0)
    np.testing.assert_allclose(x[0, 0:3], [1.0, -2.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(x[0, 6:15], np.eye(3).ravel(), atol=1e-15)
    np.testing.assert_allclose(x[0, [3, 4, 5, 15, 16, 17]], 0.0, atol=1e-12)


def test_closed_loop_hover_holds(params):
    """Snap controller holding a fixed point (helix with w = 0 and no climb) in MuJoCo."""
    spec = paper_configurations()[0].spec
    result = simulate(
        spec.build(params),
        Helix(0.0, climb_rate=0.0, duration=5.0),
        params,
        config=SimConfig(plant=MuJoCoPlant(), record=False),
    )
    assert result.status[0] == VehicleStatus.OK
    assert result.delta[0] < 1e-12
    np.testing.assert_allclose(result.final_state.r[0], [1.0, 0.0, 0.0], atol=1e-12)


def test_constant_yaw_torque_spin_up_matches_closed_form(params):
    """Hover thrust plus body torque tau_z from rest: omega_z = tau_z t / J_z, psi = tau_z t^2 / (2 J_z)."""
    tau_z, T = 2e-3, 2.0
    x = _fly(MuJoCoPlant(), _state(r=(0, 0, 1)), params.hover_thrust, [0, 0, tau_z], params, T)
    a = tau_z / params.J_z
    np.testing.assert_allclose(x[0, 15:18], [0, 0, a * T], atol=1e-12)
    np.testing.assert_allclose(x[0, 6:15].reshape(3, 3), so3.rotation_about(E3, 0.5 * a * T**2), atol=1e-12)
    np.testing.assert_allclose(x[0, 0:6], [0, 0, 1, 0, 0, 0], atol=1e-12)


def test_tilted_spin_up_in_free_fall_matches_closed_form(params, rng):
    """No thrust, torque about i_B from a random attitude: the body rate read from MuJoCo is in body axes."""
    R0 = random_rotations(rng, 1)[0]
    v0 = np.array([1.0, -0.5, 3.0])
    tau_x, T = 3e-3, 1.5
    x = _fly(MuJoCoPlant(), _state(v=v0, R=R0), 0.0, [tau_x, 0, 0], params, T)
    a = tau_x / params.J_x
    np.testing.assert_allclose(x[0, 15:18], [a * T, 0, 0], atol=1e-12)
    R_exp = R0 @ so3.rotation_about([1, 0, 0], 0.5 * a * T**2)
    np.testing.assert_allclose(x[0, 6:15].reshape(3, 3), R_exp, atol=1e-12)
    np.testing.assert_allclose(x[0, 0:3], v0 * T - 0.5 * params.g * T**2 * E3, atol=1e-11)
    np.testing.assert_allclose(x[0, 3:6], v0 - params.g * T * E3, atol=1e-11)


def test_free_fall_with_steady_spin_matches_closed_form(params, rng):
    R0 = random_rotations(rng, 1)[0]
    v0, w, T = np.array([-0.3, 2.0, 0.5]), 4.0, 2.0
    x = _fly(MuJoCoPlant(), _state(r=(1, 2, 3), v=v0, R=R0, w=(0, 0, w)), 0.0, np.zeros(3), params, T)
    np.testing.assert_allclose(x[0, 0:3], np.array([1, 2, 3]) + v0 * T - 0.5 * params.g * T**2 * E3, atol=1e-11)
    np.testing.assert_allclose(x[0, 6:15].reshape(3, 3), R0 @ so3.rotation_about(E3, w * T), atol=1e-12)
    np.testing.assert_allclose(x[0, 15:18], [0, 0, w], atol=1e-13)


def test_torque_free_tumbling_conserves_momentum_and_energy(rng):
    p = QuadParams(J_x=0.02, J_y=0.03, J_z=0.04)
    R0, w0 = random_rotations(rng, 1)[0], np.array([1.0, 2.0, -0.7])
    x = _fly(MuJoCoPlant(), _state(R=R0, w=w0), 0.0, np.zeros(3), p, 20.0)
    R, w = x[0, 6:15].reshape(3, 3), x[0, 15:18]
    np.testing.assert_allclose(R @ p.J @ w, R0 @ p.J @ w0, rtol=1e-10, atol=1e-12)
    assert abs(w @ p.J @ w - w0 @ p.J @ w0) <= 1e-10 * (w0 @ p.J @ w0)
    assert np.abs(R.T @ R - np.eye(3)).max() < 1e-14


def test_both_plants_are_fourth_order_and_euler_first(params):
    study = order_study(params, steps=(0.01, 0.005, 0.0025))
    for key in ("builtin", "mujoco"):
        np.testing.assert_allclose(study.orders(key), 4.0, atol=0.1)
    np.testing.assert_allclose(study.orders("mujoco-euler"), 1.0, atol=0.1)


def test_frozen_and_non_finite_vehicles(params, capfd):
    plant = MuJoCoPlant()
    x = np.repeat(_state(r=(0, 0, 1)), 5, axis=0)
    x[4, 15:18] = (2e10, 0, 0)  # beyond MuJoCo's 1e10: not handed to MuJoCo
    frozen = x[1].copy()
    p = np.full(5, params.hover_thrust)
    p[3] = 1e8  # rotor controls beyond MuJoCo's 1e10
    tau = np.zeros((5, 3))
    tau[2, 0] = np.nan
    active = np.array([True, False, True, True, True])
    plant.advance(x, p, tau, stack_params(params, 5), PERIOD, active)
    np.testing.assert_allclose(x[0, 0:3], [0, 0, 1], atol=1e-15)
    np.testing.assert_array_equal(x[1], frozen)  # inactive: untouched
    for i in (2, 3, 4):
        assert np.isnan(x[i]).all(), i
    assert "WARNING" not in capfd.readouterr().err  # the out-of-range rows never reached MuJoCo


def test_a_step_mujoco_flags_as_unstable_gives_nan(params, capfd, tmp_path, monkeypatch):
    """Finite state, but the gyroscopic acceleration exceeds 1e10: MuJoCo flags it (auto-reset off) -> NaN row,
    not a vehicle silently reset to the origin; MuJoCo prints nothing and writes no log file."""
    monkeypatch.chdir(tmp_path)
    plant = MuJoCoPlant()
    x = np.concatenate([_state(r=(0, 0, 1), w=(1e6, 0, 1e6)), _state(r=(0, 0, 1))])
    for _ in range(2):  # the counters keep counting after the first warning
        x[0] = _state(r=(0, 0, 1), w=(1e6, 0, 1e6))[0]
        plant.advance(
            x,
            np.full(2, params.hover_thrust),
            np.zeros((2, 3)),
            stack_params(params, 2),
            PERIOD,
            np.ones(2, dtype=np.bool_),
        )
        assert np.isnan(x[0]).all() and np.isfinite(x[1]).all()
    assert "WARNING" not in capfd.readouterr().err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_simulator_records_a_non_finite_break(params):
    """Rotors 1e20 times weaker than the controller's model, without bounds: u beyond MuJoCo's 1e10 -> NaN row."""
    weak = params.replace(k_F=params.k_F * 1e-20, s_max=float("inf"), bidirectional=True)
    spec = paper_configurations()[0].spec
    result = simulate(
        spec.build(params), Helix(0.5, duration=1.0), weak, config=SimConfig(plant=MuJoCoPlant(), record=False)
    )
    assert result.status[0] == VehicleStatus.NON_FINITE
    assert result.t_break[0] == pytest.approx(PERIOD)
    assert np.isfinite(result.final_state.r).all()


def test_batch_equals_single_runs_and_reruns_are_identical(params):
    light = params.replace(m=0.4)
    x0 = np.concatenate([_state(r=(0, 0, 1), w=(0.1, -0.2, 0.3)), _state(r=(1, 0, 0), v=(0.2, 0, 0))])
    plant = MuJoCoPlant()
    batch = x0.copy()
    pa = stack_params([params, light], 2)
    p, tau = np.array([5.0, 4.0]), np.array([[1e-3, 0, 0], [0, 2e-3, -1e-3]])
    for _ in range(50):
        plant.advance(batch, p, tau, pa, PERIOD, np.ones(2, dtype=np.bool_))
    for i, par in enumerate((params, light)):
        single = _fly(MuJoCoPlant(), x0[i : i + 1].copy(), p[i], tau[i], par, 0.5)
        np.testing.assert_array_equal(single[0], batch[i])
    assert len(plant._engines) == 2  # one compiled model per parameter set


@pytest.fixture(scope="module")
def omega_half():
    """delta of the corrected Snap and the Mellinger (complex attitude poles, monic gains) at w = 0.5 rad/s."""
    configs = {c.key: c for c in paper_configurations()}
    out = {}
    for key in ("snap-corrected", "mellinger-complex-monic"):
        c = configs[key]
        out[key] = {
            name: run_sweep(c.spec, HelixSweep((0.5, 1.5)), config=SimConfig(plant=plant, record=False))
            for name, plant in (
                ("builtin", RK4Plant(1e-3)),
                ("mujoco", MuJoCoPlant(1e-3)),
                ("builtin-fine", RK4Plant(2.5e-4)),
                ("mujoco-fine", MuJoCoPlant(2.5e-4)),
            )
        }
    return out


@pytest.mark.parametrize("key", ["snap-corrected", "mellinger-complex-monic"])
def test_delta_agrees_between_the_plants(omega_half, key):
    """Tolerance 1e-8: reports/validation measures 1 ms integration errors of delta <= ~1e-10 for these runs.

    The 100x margin absorbs platform rounding; 1e-8 is six orders of magnitude tighter than the issue's 5 %.
    At a quarter of the step the difference must shrink to the rounding level of the fine runs.
    """
    s = omega_half[key]
    for name in s:
        assert s[name].ok[0], f"{key} on {name}: {s[name].result.reason(0)}"
    b, m = s["builtin"].delta[0], s["mujoco"].delta[0]
    assert abs(m - b) <= 1e-8 * b
    bf, mf = s["builtin-fine"].delta[0], s["mujoco-fine"].delta[0]
    assert abs(mf - bf) <= 1e-10 * bf
    # w = 1.5 is beyond the breaking point (1.4): both plants break the same way at the same instant
    assert s["builtin"].result.status[1] == s["mujoco"].result.status[1] != VehicleStatus.OK
    assert s["builtin"].result.t_break[1] == s["mujoco"].result.t_break[1]


def test_plant_option_and_describe():
    plant = PLANTS["mujoco"]()
    assert isinstance(plant, MuJoCoPlant) and plant.dt == 1e-3 and plant.integrator is MuJoCoIntegrator.RK4
    assert "MuJoCo" in plant.describe() and "1 ms" in plant.describe()
    with pytest.raises(ValueError, match="dt"):
        MuJoCoPlant(dt=-1.0)
    with pytest.raises(ValueError, match="divide"):
        MuJoCoPlant(dt=0.003).substeps(0.01)
    assert 'integrator="Euler"' in quad_mjcf(integrator=MuJoCoIntegrator.EULER)
    assert 'ctrlrange="0.0 90000.0"' in quad_mjcf(rotor_limits=True)
    with pytest.raises(ValueError, match="configurations"):
        ValidationExperiment(configurations=("no-such-configuration",))


def test_validation_report_is_consistent(tmp_path):
    exp = ValidationExperiment(omegas=(0.5, 1.5), configurations=("snap-corrected",), euler=False)
    summary = validate(tmp_path / "validation", exp, command="flatctl validate --test")
    out = summary.out_dir
    readme = (out / "README.md").read_text()
    data = json.loads((out / "results.json").read_text())
    assert data["command"] in readme
    for name in ("delta_both_plants", "relative_difference", "integrator_order"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 1000
    h = data["headline"]
    assert h["runs_compared"] == 1 and h["breaking_points_within_one_step"] and h["runs_outside_tolerance"] == 0
    assert f"{h['max_rel_diff_delta']:.2e}" in readme
    run = data["runs"][0]
    assert run["delta_m"][BUILTIN] == summary.run.sweeps[BUILTIN]["snap-corrected"].delta[0]
    assert f"{run['delta_m'][BUILTIN]:.3e} / {run['delta_m'][MUJOCO]:.3e}" in readme
    assert headline(summary.run, compare(summary.run)).max_rel_diff == summary.headline.max_rel_diff
    assert not list(out.parent.glob(".tmp-*"))
