"""Effects in closed loop: off is the paper's run, sensing, delay, model error, batches = separate runs."""

from __future__ import annotations

import numpy as np
import pytest

from flatctl import QuadParams
from flatctl.controllers import SnapController
from flatctl.controllers.specs import MellingerSpec
from flatctl.plants.mujoco import mujoco_available
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Helix
from flatctl.vehicle import dynamics
from flatctl.vehicle.aero import Aerodynamics
from flatctl.vehicle.effects import Effects, ModelError, model_params
from flatctl.vehicle.motors import RotorDynamics
from flatctl.vehicle.rotors import mix
from flatctl.vehicle.sensing import Sensing, SensorBank
from flatctl.wind import Dryden, Wind
from tests.helpers import random_rotations

P = QuadParams()
SHORT = SimConfig(duration=3.0)


def same(a, b) -> None:
    """Every array of two results equal bit for bit (NaNs in the same places)."""
    for name in ("status", "t_break", "delta", "yaw_error_max", "saturation_fraction", "first_saturation"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("r", "r_dot", "R", "omega"):
        np.testing.assert_array_equal(getattr(a.final_state, name), getattr(b.final_state, name), err_msg=name)
    if a.recording is not None:
        for name in a.recording.__dataclass_fields__:
            x, y = getattr(a.recording, name), getattr(b.recording, name)
            if x is None or y is None:
                assert x is None and y is None, name
            else:
                np.testing.assert_array_equal(x, y, err_msg=name)


def test_effects_off_is_the_paper_run_bit_for_bit():
    """Effects that are all off (absent, or present with neutral values) take the paper's loop: same bytes."""
    base = simulate(SnapController(), Helix(0.5), P, config=SHORT)
    neutral = Effects(
        rotor=RotorDynamics(tau_m=0.0),
        aero=Aerodynamics(),
        wind=Wind(),
        sensing=Sensing(),
        model_error=ModelError(),
        seed=3,
    )
    assert not neutral.active
    for fx in (Effects(), neutral, [Effects()]):
        res = simulate(SnapController(), Helix(0.5), P, config=SHORT, effects=fx)
        assert res.effects is None and res.final_rotor_speeds is None
        same(base, res)


def test_zero_noise_zero_delay_sensing_returns_the_true_state_bit_for_bit(rng):
    x = dynamics.pack(__import__("flatctl").VehicleState.hover(n=5))
    x[:] += rng.standard_normal(x.shape)
    x[1, 3] = -0.0  # a negative zero survives: channels with zero noise are not touched
    bank = SensorBank([Sensing()] * 5, noise=None)
    z = bank.sensed(x)
    assert z.tobytes() == x.tobytes()
    noisy = [Sensing(position_std=0.1), Sensing()] * 2 + [Sensing(attitude_std=0.2)]
    from flatctl.noise import STREAM_SENSING, NoiseStream

    bank = SensorBank(noisy, NoiseStream(np.arange(5), STREAM_SENSING, 12, np.array([1, 0, 1, 0, 1], bool)).next)
    z = bank.sensed(x)
    assert z[[1, 3]].tobytes() == x[[1, 3]].tobytes()  # the noise-free vehicles of a noisy batch
    np.testing.assert_array_equal(z[0, 3:], x[0, 3:])
    assert not np.array_equal(z[0, :3], x[0, :3])


def test_attitude_noise_is_a_rotation_of_the_stated_size():
    """R_meas = R exp(hat(n)), n ~ N(0, sigma^2 I): orthogonal, det +1, and the rotation vector
    R^T R_meas = exp(hat(n)) has E|n|^2 = 3 sigma^2 (chi-square with 3 dof; 2000 draws: 5 % is 3 standard errors)."""
    from flatctl.noise import STREAM_SENSING, NoiseStream

    sigma, n = 0.05, 2000
    x = np.tile(dynamics.pack(__import__("flatctl").VehicleState.hover(n=1)), (n, 1))
    bank = SensorBank(
        [Sensing(attitude_std=sigma)] * n, NoiseStream(np.arange(n), STREAM_SENSING, 12, np.ones(n, bool)).next
    )
    R = bank.sensed(x)[:, 6:15].reshape(n, 3, 3)
    np.testing.assert_allclose(np.swapaxes(R, 1, 2) @ R, np.broadcast_to(np.eye(3), (n, 3, 3)), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-15)
    angle = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert np.mean(angle**2) == pytest.approx(3 * sigma**2, rel=0.05)


def test_the_attitude_measurement_is_r_times_the_exponential_of_the_drawn_rotation_vector(rng):
    from flatctl.noise import STREAM_SENSING, NoiseStream
    from flatctl.so3 import exp_map

    n, sigma = 50, 0.3
    x = np.tile(dynamics.pack(__import__("flatctl").VehicleState.hover(n=1)), (n, 1))
    x[:, 6:15] = random_rotations(rng, n).reshape(n, 9)
    seeds = np.arange(n)
    e = NoiseStream(seeds, STREAM_SENSING, 12, np.ones(n, bool)).next()
    bank = SensorBank([Sensing(attitude_std=sigma)] * n, NoiseStream(seeds, STREAM_SENSING, 12, np.ones(n, bool)).next)
    expected = x[:, 6:15].reshape(n, 3, 3) @ exp_map(sigma * e[:, 6:9])
    np.testing.assert_allclose(bank.sensed(x)[:, 6:15].reshape(n, 3, 3), expected, rtol=0, atol=1e-15)


def test_the_controller_reads_the_delayed_noisy_measurement_and_delta_is_on_the_truth():
    d, sigma = 2, 0.003
    res = simulate(
        SnapController(),
        Helix(0.5),
        P,
        config=SHORT,
        effects=Effects(sensing=Sensing(position_std=sigma, delay_steps=d), seed=1),
    )
    rec = res.recording
    K = rec.r_sensed.shape[0]
    # noise-free channels, delayed by d periods (the first reading before d exist)
    np.testing.assert_array_equal(rec.r_dot_sensed[d:], rec.r_dot[: K - d])
    np.testing.assert_array_equal(rec.r_dot_sensed[:d], np.broadcast_to(rec.r_dot[0], (d, *rec.r_dot.shape[1:])))
    np.testing.assert_array_equal(rec.R_sensed[d:], rec.R[: K - d])
    e = rec.r_sensed[d:] - rec.r[: K - d]
    assert e.std() == pytest.approx(sigma, rel=0.1)
    delta_true = np.linalg.norm(rec.r - rec.r_T, axis=-1).max(axis=0)
    np.testing.assert_array_equal(res.delta, delta_true)


def test_model_error_the_allocator_inverts_with_the_model_and_the_plant_delivers_the_truth():
    """Controller and allocator believe k_F x 1.25: the allocated rotor speeds deliver 1/1.25 of the
    thrust the controller expects; at t = 0 (hover, p_cmd = m g) the vehicle starts to fall at g (1 - 1/1.25)."""
    fx = Effects(model_error=ModelError(k_F=1.25))
    model = model_params(P, fx)
    assert model.k_F == pytest.approx(1.25 * P.k_F) and model.m == P.m
    res = simulate(SnapController(params=model), Helix(0.0), P, config=SimConfig(duration=0.02), effects=fx)
    rec = res.recording
    p_true, _ = mix(rec.s[0] ** 2, P)
    np.testing.assert_allclose(p_true, rec.p[0] / 1.25, rtol=1e-12)
    a_z = (rec.r_dot[1, 0, 2] - rec.r_dot[0, 0, 2]) / 0.01
    assert a_z == pytest.approx(P.g * (1 / 1.25 - 1), rel=1e-3)


def test_model_error_needs_the_controller_built_on_the_model():
    fx = Effects(model_error=ModelError(m=1.1, J=(0.9, 0.9, 1.0)))
    with pytest.raises(ValueError, match="controller's model must be the ModelError's"):
        simulate(SnapController(), Helix(0.5), P, config=SHORT, effects=fx)
    res = simulate(MellingerSpec().build(model_params(P, fx)), Helix(0.5), P, config=SHORT, effects=fx)
    assert res.ok.all()
    with pytest.raises(ValueError, match="not valid"):
        ModelError(m=3.0).model(P)  # the model's hover speed exceeds s_max
    with pytest.raises(ValueError, match="> 0"):
        ModelError(k_M=0.0)


PER_VEHICLE = [
    Effects(),
    Effects(rotor=RotorDynamics(0.03, noise_std=2.0), seed=1),
    Effects(
        aero=Aerodynamics(c_D=0.01, k_d=2e-6, k_z=2e-6), wind=Wind((1.0, 0.5, 0.0), Dryden.low_altitude(2.0)), seed=2
    ),
    Effects(sensing=Sensing(0.002, 0.004, 0.003, 0.01, delay_steps=1), model_error=ModelError(m=1.05), seed=3),
    Effects(rotor=RotorDynamics(tau_up=0.02, tau_down=0.04), sensing=Sensing(rate_std=0.02), seed=1),
]


def test_per_vehicle_effects_in_one_batch_equal_separate_runs():
    omegas = np.array([0.5, 0.7, 0.9, 0.6, 0.8])
    models = model_params(P, PER_VEHICLE)
    batch = simulate(SnapController(params=models), Helix(omegas), P, config=SHORT, effects=PER_VEHICLE)
    assert batch.effects is not None and batch.recording.s_rotor.shape[1:] == (5, 4)
    for i, fx in enumerate(PER_VEHICLE):
        one = simulate(SnapController(params=models[i]), Helix(float(omegas[i])), P, config=SHORT, effects=fx)
        np.testing.assert_array_equal(batch.delta[i : i + 1], one.delta)
        for name in ("r", "r_dot", "R", "omega"):
            np.testing.assert_array_equal(getattr(batch.final_state, name)[i], getattr(one.final_state, name)[0])
        for name in ("r", "s", "p", "s_rotor", "wind", "r_sensed"):
            a, b = getattr(batch.recording, name), getattr(one.recording, name)
            if b is not None:
                np.testing.assert_array_equal(a[:, i], b[:, 0], err_msg=f"{name} of vehicle {i}")
        if one.final_rotor_speeds is not None:
            np.testing.assert_array_equal(batch.final_rotor_speeds[i], one.final_rotor_speeds[0])


def test_seeds_reproduce_and_differ():
    fx = Effects(rotor=RotorDynamics(0.03, noise_std=3.0), sensing=Sensing(position_std=0.002))
    a = simulate(SnapController(), Helix(0.5), P, config=SHORT, effects=fx.replace(seed=4))
    b = simulate(SnapController(), Helix(0.5), P, config=SHORT, effects=fx.replace(seed=4))
    c = simulate(SnapController(), Helix(0.5), P, config=SHORT, effects=fx.replace(seed=5))
    same(a, b)
    assert a.delta[0] != c.delta[0]


def test_rotor_lag_degrades_tracking_and_the_rotor_state_is_recorded():
    base = simulate(SnapController(), Helix(0.5), P, config=SHORT)
    lag = simulate(SnapController(), Helix(0.5), P, config=SHORT, effects=Effects(rotor=RotorDynamics(0.03)))
    assert lag.delta[0] > 2 * base.delta[0]
    s = lag.recording.s_rotor
    assert np.all((s >= 0) & (s <= P.s_max))
    np.testing.assert_array_equal(s[0], lag.recording.s[0])  # the rotors start at the first command
    np.testing.assert_array_equal(lag.final_rotor_speeds, s[-1])


def test_effects_count_towards_the_batch_size():
    with pytest.raises(ValueError, match="inconsistent numbers of vehicles"):
        simulate(SnapController(), Helix(np.array([0.5, 0.6])), P, effects=[Effects()] * 3)


@pytest.mark.skipif(not mujoco_available(), reason="needs the mujoco extra")
def test_mujoco_refuses_plant_level_effects_and_flies_the_simulator_level_ones():
    from flatctl.plants.mujoco import MuJoCoPlant

    cfg = SimConfig(duration=1.0, plant=MuJoCoPlant())
    for fx, name in (
        (Effects(rotor=RotorDynamics(0.02)), "RotorDynamics"),
        (Effects(aero=Aerodynamics(c_D=0.01)), "Aerodynamics"),
    ):
        with pytest.raises(ValueError, match=f"mujoco plant cannot carry {name}"):
            simulate(SnapController(), Helix(0.5), P, config=cfg, effects=fx)
    fx = Effects(sensing=Sensing(delay_steps=1), model_error=ModelError(m=1.1))
    mj = simulate(SnapController(params=model_params(P, fx)), Helix(0.5), P, config=cfg, effects=fx)
    rk = simulate(SnapController(params=model_params(P, fx)), Helix(0.5), P, config=SimConfig(duration=1.0), effects=fx)
    assert mj.ok.all()
    # the two plants integrate the same model: agreement at their integrators' accuracy
    assert abs(mj.delta[0] - rk.delta[0]) < 1e-6 * rk.delta[0] + 1e-9


def test_motor_noise_is_gaussian_on_top_of_the_exact_lag():
    """Between control instants the rotor state follows the lag exactly; the motor noise adds
    N(0, noise_std^2) per period: s_{k+1} = s_c,k + (s_k - s_c,k) exp(-dt/tau) + noise_std e_k.
    1200 residuals (4 rotors x 300 periods): std within 6 % (3 standard errors), mean within 4 standard errors."""
    tau, sigma = 0.03, 4.0
    res = simulate(
        SnapController(),
        Helix(0.5),
        P,
        config=SHORT,
        effects=Effects(rotor=RotorDynamics(tau, noise_std=sigma), seed=9),
    )
    rec = res.recording
    s, s_c = rec.s_rotor[:, 0], rec.s[:, 0]
    predicted = s_c + (s[:-1] - s_c) * np.exp(-0.01 / tau)
    e = (s[1:] - predicted).ravel()
    assert e.std() == pytest.approx(sigma, rel=0.06)
    assert abs(e.mean()) < 4 * sigma / np.sqrt(e.size)
