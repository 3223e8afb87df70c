"""The Lee et al. (CDC 2010) geometric controller: equilibrium, exact feedforward, tracking, batching."""

import numpy as np
import pytest

from flatctl import QuadParams, VehicleState, so3
from flatctl.controllers import (
    ControllerStatus,
    GainConvention,
    LeeController,
    LeeGains,
    lee_gains,
    mellinger_gains,
    stack_gains,
)
from flatctl.controllers.specs import LeeSpec, MellingerSpec
from flatctl.flatness import reference_inputs
from flatctl.simulation import DivergenceCriteria, SimConfig, initial_state_on, simulate
from flatctl.studies.poles import pole_pair
from flatctl.trajectories import FlatOutput, Helix, TangentYaw
from flatctl.vehicle.params import stack_params

P = QuadParams()


def test_hover_commands_weight_and_zero_torque():
    ctrl = LeeController(params=P)
    state = VehicleState.hover([0.3, -0.2, 1.5])
    cmd, mem = ctrl.step(state, FlatOutput.hover(np.array([0.3, -0.2, 1.5])), ctrl.initial_memory(1))
    assert mem is None and cmd.status == ControllerStatus.OK
    assert cmd.p == pytest.approx(P.m * P.g, rel=1e-15)
    np.testing.assert_allclose(cmd.tau, 0.0, atol=1e-15)


@pytest.mark.parametrize("t", [0.7, 3.1, 5.0, 8.4])
def test_on_the_reference_the_command_is_the_flat_output_map(t):
    """Zero error: f = p_T and M = tau_T exactly (feedforward), which the printed Mellinger law lacks."""
    h = Helix(1.3, yaw=TangentYaw())
    fo = h.flat_output(np.array([t]))
    state = initial_state_on(fo, stack_params(P, 1)).vehicle(0)
    ri = reference_inputs(fo[0], P)
    cmd, _ = LeeSpec(pole_pair(20.0, 0.7)).build(P).step(state, fo[0], None)
    assert float(cmd.p) == pytest.approx(float(ri.p), rel=1e-12)
    np.testing.assert_allclose(cmd.tau, ri.tau, rtol=1e-9, atol=1e-13)
    mel, _ = MellingerSpec(pole_pair(20.0, 0.7)).build(P).step(state, fo[0], None)
    np.testing.assert_allclose(mel.tau, 0.0, atol=1e-12)  # Mellinger as printed: no reference torque
    assert np.abs(ri.tau).max() > 1e-3


def test_gains_place_the_design_poles_and_mirror_the_mellinger_design():
    for conv in GainConvention:
        g = lee_gains((-3.0, -4.0), pole_pair(20.0, 0.5), P, conv)
        m = mellinger_gains((-3.0, -4.0), pole_pair(20.0, 0.5), P, conv)
        np.testing.assert_allclose(g.k_x, m.K_v)
        np.testing.assert_allclose(g.k_v, m.K_p)
        np.testing.assert_allclose(g.k_R, m.K_R)
        np.testing.assert_allclose(g.k_Omega, m.K_omega)
    g = lee_gains((-3.0, -4.0), (-8.0, -15.0), P, GainConvention.PLANT)
    for d in g.designs:
        np.testing.assert_allclose(np.sort_complex(d.realized), np.sort_complex(d.requested), atol=1e-9)


def test_tracks_the_helix_closer_than_mellinger_with_the_same_gains():
    h = Helix(1.0)
    lee = simulate(LeeSpec(pole_pair(20.0, 1.0)).build(P), h, P, config=SimConfig(record=False))
    mel = simulate(MellingerSpec(pole_pair(20.0, 1.0)).build(P), h, P, config=SimConfig(record=False))
    assert lee.ok[0] and mel.ok[0]
    assert lee.delta[0] < 5e-4 and mel.delta[0] > 10 * lee.delta[0]


def test_attitude_error_decays_from_a_large_tilt():
    """Geometric attitude control recovers from a 2.5 rad tilt (almost-global attraction, Lee et al. [1]).

    With the paper's unidirectional rotors the torque demand saturates them; the property is that of
    the law, so the vehicle here has reversible, fast rotors and upside-down is not a break.
    """
    state = VehicleState(np.array([1.0, 0.0, 0.0]), np.zeros(3), so3.exp_map(np.array([2.5, 0.0, 0.0])), np.zeros(3))
    plant = P.replace(s_max=1e4, bidirectional=True)
    cfg = SimConfig(record=True, divergence=DivergenceCriteria(min_k_B_z=-1.0))
    res = simulate(
        LeeSpec(pole_pair(20.0, 1.0)).build(plant), Helix(0.0, 1.0, 0.0, 4.0), plant, initial_state=state, config=cfg
    )
    R = res.recording.R[-1, 0]
    assert res.ok[0] and np.linalg.norm(R - np.eye(3)) < 1e-4


def test_batch_equals_single_runs():
    specs = [LeeSpec(pole_pair(wn, z)) for wn, z in ((10.0, 0.5), (20.0, 1.0), (40.0, 2.0))]
    batch = simulate(
        LeeController(stack_gains([s.gains(P) for s in specs]), P),
        Helix(np.array([0.5, 1.0, 1.2])),
        P,
        config=SimConfig(record=False),
    )
    for i, (s, w) in enumerate(zip(specs, (0.5, 1.0, 1.2), strict=True)):
        one = simulate(s.build(P), Helix(w), P, config=SimConfig(record=False))
        assert one.delta[0] == batch.delta[i]
        np.testing.assert_array_equal(one.final_state.r[0], batch.final_state.r[i])


def test_singular_points_give_statuses():
    ctrl = LeeController(params=P)
    free_fall = FlatOutput(
        np.zeros(3), np.zeros(3), np.array([0.0, 0.0, -P.g]), np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0
    )
    cmd, _ = ctrl.step(VehicleState.hover(), free_fall, None)
    assert cmd.status == ControllerStatus.ZERO_FORCE and cmd.p == 0.0
    off = VehicleState(np.array([0.1, 0.0, 0.0]), np.zeros(3), np.eye(3), np.zeros(3))
    cmd, _ = ctrl.step(off, free_fall, None)  # F_des != 0, but the reference's own thrust direction is undefined
    assert cmd.status == ControllerStatus.SINGULAR_REFERENCE
    np.testing.assert_array_equal(cmd.tau, 0.0)


def test_bad_input_raises_clear_errors():
    with pytest.raises(TypeError, match="LeeGains"):
        LeeController(mellinger_gains(), P)
    with pytest.raises(ValueError, match="dt must be finite"):
        LeeController(dt=-1.0)
    with pytest.raises(ValueError, match="k_R must be finite and > 0"):
        LeeGains(np.ones(3), np.ones(3), -np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match="Lee attitude poles"):
        lee_gains(attitude_poles=(1.0, -1.0))
    bad = VehicleState(np.array([np.nan, 0, 0]), np.zeros(3), np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="state is not finite"):
        LeeController(params=P).step(bad, FlatOutput.hover(np.zeros(3)), None)
