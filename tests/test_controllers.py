"""Snap and Mellinger controllers: equilibria, error dynamics, tracking, batching, bad input."""

import math

import control
import numpy as np
import pytest

from flatctl import QuadParams, VehicleState, so3
from flatctl.controllers import (
    PAPER_POLES,
    ControllerStatus,
    GainConvention,
    MellingerController,
    SnapController,
    SnapLaw,
    SnapMemory,
    mellinger_gains,
    snap_gains,
    validate_poles,
)
from flatctl.simulation import SimConfig, VehicleStatus, simulate
from flatctl.trajectories import FlatOutput, Helix, TangentYaw
from flatctl.trajectories.flat_output import Trajectory

P = QuadParams()


class Hold(Trajectory):
    """Hover at a point with a constant yaw (a test reference)."""

    def __init__(self, position, psi=0.0, duration=3.0):
        self.position = np.asarray(position, float)
        self.psi = psi
        self.duration = duration

    def flat_output(self, t):
        t = np.asarray(t, float)
        return FlatOutput.hover(np.broadcast_to(self.position, (*t.shape, 3)), self.psi)


@pytest.mark.parametrize(
    "ctrl",
    [SnapController(), MellingerController(), MellingerController(mellinger_gains(convention=GainConvention.MONIC))],
)
def test_hover_commands_weight_and_zero_torque(ctrl):
    state = VehicleState.hover([0.3, 0.1, 2.0])
    ref = FlatOutput.hover(np.array([0.3, 0.1, 2.0]))
    cmd, _ = ctrl.step(state, ref, ctrl.initial_memory(1))
    assert cmd.status == ControllerStatus.OK
    assert cmd.p == pytest.approx(P.m * P.g, rel=1e-15)
    np.testing.assert_allclose(cmd.tau, 0.0, atol=1e-15)


def _linear_error(poles, e0, t):
    """Free response of the placed linear error dynamics from e = e0, derivatives 0."""
    n = len(poles)
    A = np.diag(np.ones(n - 1), 1)
    B = np.zeros((n, 1))
    B[-1] = 1
    K = np.atleast_2d(control.acker(A, B, poles))
    sys = control.ss(A - B @ K, B, np.eye(n)[:1], 0)
    x0 = np.zeros(n)
    x0[0] = e0
    return control.initial_response(sys, t, x0).outputs


@pytest.mark.parametrize("axis", [0, 2])
def test_snap_position_error_follows_the_placed_linear_dynamics(axis):
    """From an offset, e(t) tends to the linear 4th-order response as Delta t -> 0."""
    e0 = 0.02
    errs = []
    for dt in (0.01, 0.0025):
        start = np.zeros(3)
        start[axis] = e0
        t_end = 1.5
        res = simulate(
            SnapController(dt=dt),
            Hold(np.zeros(3), duration=t_end),
            P,
            initial_state=VehicleState.hover(start),
            config=SimConfig(dt_control=dt, dt_physics=dt / 5),
        )
        t = res.t
        e = res.recording.r[:, 0, axis]
        lin = _linear_error(PAPER_POLES.snap_position, e0, t)
        errs.append(np.abs(e - lin).max())
        assert not res.recording.saturated.any()
    # first order in the control period (zero-order hold), and small
    assert errs[1] < 0.4 * errs[0]
    assert errs[1] < 0.01 * e0


def test_snap_yaw_error_follows_the_placed_linear_dynamics():
    psi0 = 0.05  # small enough that the yaw torque J_z K_6 psi0 stays within the rotor bounds
    errs = []
    for dt in (0.01, 0.0025):
        res = simulate(
            SnapController(dt=dt),
            Hold(np.zeros(3), duration=1.5),
            P,
            initial_state=VehicleState(np.zeros(3), np.zeros(3), so3.rotation_about([0, 0, 1], psi0), np.zeros(3)),
            config=SimConfig(dt_control=dt, dt_physics=dt / 5),
        )
        assert not res.recording.saturated.any()
        R = res.recording.R[:, 0]
        psi = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        lin = _linear_error(PAPER_POLES.snap_yaw, psi0, res.t)
        errs.append(np.abs(psi - lin).max())
    assert errs[1] < 0.4 * errs[0] and errs[1] < 0.01 * psi0


@pytest.mark.parametrize(
    "poles", [PAPER_POLES.mellinger_attitude_complex, PAPER_POLES.mellinger_attitude_real, (-3.0, -7.0)]
)
def test_plant_convention_realizes_the_requested_poles(poles):
    g = mellinger_gains(PAPER_POLES.mellinger_position, poles, P, GainConvention.PLANT)
    for d in g.designs:
        np.testing.assert_allclose(np.poly(d.realized), np.poly(d.requested), rtol=1e-9, atol=1e-9)
        # each requested pole is matched (defective repeated poles move by ~sqrt(eps) at most)
        for z in d.requested:
            assert min(abs(np.array(d.realized) - z)) < 1e-6 * max(1, abs(z))


def test_snap_realizes_repeated_poles():
    g = snap_gains()
    for d in g.designs:
        np.testing.assert_allclose(np.poly(d.realized), np.poly(d.requested), rtol=1e-9)
        # a 4-fold defective pole: the numerical eigenvalues spread by ~eps^(1/4)
        assert max(abs(np.array(d.realized) + 10)) < 10 * np.finfo(float).eps ** 0.25 * 10


def test_monic_convention_is_unscaled_and_moves_the_poles():
    g = mellinger_gains(convention=GainConvention.MONIC)
    np.testing.assert_allclose(g.K_R, 9.25)  # (s + 0.5)^2 + 9 = s^2 + s + 9.25
    np.testing.assert_allclose(g.K_omega, 1.0)
    att_x = g.designs[1]
    np.testing.assert_allclose(np.sort(np.real(att_x.realized)), np.sort(np.roots([P.J_x, 1.0, 9.25]).real), rtol=1e-9)


def test_corrected_snap_tracks_the_helix_within_a_millimetre():
    res = simulate(SnapController(), Helix(0.5), P, config=SimConfig(record=False))
    assert res.status[0] == VehicleStatus.OK
    assert res.delta[0] < 1e-3


def test_printed_snap_law_breaks_and_each_correction_matters():
    om = np.array([0.5])
    paper = simulate(SnapController(law=SnapLaw.PAPER), Helix(om), P, config=SimConfig(record=False))
    fixed = simulate(SnapController(law=SnapLaw.PAPER_FIXED_SIGN), Helix(om), P, config=SimConfig(record=False))
    corr = simulate(SnapController(), Helix(om), P, config=SimConfig(record=False))
    assert paper.status[0] != VehicleStatus.OK  # printed jerk sign: unstable lateral loop
    assert fixed.status[0] == VehicleStatus.OK and corr.status[0] == VehicleStatus.OK
    assert fixed.delta[0] > 5 * corr.delta[0]  # the omitted feedforward costs accuracy


@pytest.mark.parametrize(
    "ctrl", [SnapController(), MellingerController(mellinger_gains(convention=GainConvention.MONIC))]
)
def test_yaw_reference_crossing_pi_is_tracked_without_a_jump(ctrl):
    res = simulate(ctrl, Helix(1.0, yaw=TangentYaw()), P)
    assert res.status[0] == VehicleStatus.OK
    psi_T = res.recording.psi_T[:, 0]
    assert np.sum(np.abs(np.diff(psi_T)) > math.pi) >= 1  # the reference does cross +-pi
    assert res.yaw_error_max[0] < 0.05
    # the commanded torque stays smooth through the crossing (no 2 pi error kick)
    tau_z = res.recording.tau_cmd[:, 0, 2]
    assert np.abs(np.diff(tau_z)).max() < 0.05


@pytest.mark.parametrize("make", [lambda: SnapController(), lambda: MellingerController()])
def test_batch_equals_single_runs(make):
    om = np.array([0.2, 0.9, 1.6])
    batch = simulate(make(), Helix(om), P, config=SimConfig(record=False))
    for i, w in enumerate(om):
        single = simulate(make(), Helix(float(w)), P, config=SimConfig(record=False))
        assert batch.delta[i] == single.delta[0]
        assert batch.status[i] == single.status[0]
        np.testing.assert_array_equal(batch.final_state.R[i], single.final_state.R[0])


def test_single_vehicle_step_matches_batched_step():
    ctrl = SnapController()
    state = VehicleState(
        np.array([0.1, 0.2, 0.3]),
        np.array([0.0, 0.1, 0.0]),
        so3.rotation_about([1, 0, 0], 0.1),
        np.array([0.1, 0.0, 0.2]),
    )
    ref = Helix(1.0).flat_output(2.0)
    cmd1, mem1 = ctrl.step(state, ref, ctrl.initial_memory(1))
    cmdb, memb = ctrl.step(state.batched(), ref.broadcast_to((1,)), ctrl.initial_memory(1))
    assert cmd1.p.shape == () and cmd1.tau.shape == (3,)
    assert cmd1.p == cmdb.p[0] and (cmd1.tau == cmdb.tau[0]).all()


def test_singular_points_give_a_status_not_nan():
    ctrl = SnapController()
    state = VehicleState.hover()
    ref = FlatOutput.hover(np.zeros(3))
    cmd, _ = ctrl.step(state, ref, SnapMemory(np.array([0.0]), np.array([0.0])))
    assert cmd.status == ControllerStatus.ZERO_THRUST and np.isfinite(cmd.p) and np.isfinite(cmd.tau).all()
    vertical = VehicleState(np.zeros(3), np.zeros(3), so3.rotation_about([0, 1, 0], -math.pi / 2), np.zeros(3))
    cmd, _ = ctrl.step(vertical, ref, ctrl.initial_memory(1))
    assert cmd.status == ControllerStatus.SINGULAR_HEADING
    # Mellinger: a reference in free fall at the vehicle's state gives F_des = 0
    mel = MellingerController()
    falling = FlatOutput(np.zeros(3), np.zeros(3), np.array([0, 0, -P.g]), np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0)
    cmd, _ = mel.step(VehicleState.hover(), falling, None)
    assert cmd.status == ControllerStatus.ZERO_FORCE and np.isfinite(cmd.tau).all()


def test_a_controller_singularity_is_a_result_of_the_simulation():
    # printed Snap law at omega = 1.9: breaks, and the rest of the batch goes on
    res = simulate(SnapController(law=SnapLaw.PAPER), Helix(np.array([0.0, 1.9])), P, config=SimConfig(record=False))
    assert res.status[0] == VehicleStatus.OK
    assert res.status[1] != VehicleStatus.OK and np.isfinite(res.t_break[1])
    assert "at t =" in res.reason(1)


@pytest.mark.parametrize(
    "poles,order,match",
    [
        ((-1.0, 2.0), 2, r"must be stable, real part < 0"),
        ((-1.0 + 1j, -2.0), 2, r"has no conjugate partner"),
        ((-1.0, -1.0, -1.0), 2, r"expected exactly 2 poles, got 3"),
        ((-1.0, np.nan), 2, r"must be finite"),
        ((0.0, -1.0), 2, r"must be stable"),
    ],
)
def test_bad_poles_are_rejected(poles, order, match):
    with pytest.raises(ValueError, match=match):
        validate_poles(poles, order, "test poles")


def test_bad_controller_inputs_raise_clear_errors():
    ctrl = SnapController()
    ref = FlatOutput.hover(np.zeros(3))
    bad = VehicleState(np.array([np.nan, 0, 0]), np.zeros(3), np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="state is not finite"):
        ctrl.step(bad, ref, ctrl.initial_memory(1))
    bad_ref = FlatOutput.hover(np.array([0.0, np.inf, 0.0]))
    with pytest.raises(ValueError, match="reference is not finite"):
        ctrl.step(VehicleState.hover(), bad_ref, ctrl.initial_memory(1))
    with pytest.raises(TypeError, match="memory must be SnapMemory"):
        ctrl.step(VehicleState.hover(), ref, None)
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        SnapController(dt=-0.01)
    with pytest.raises(ValueError, match="Snap position poles: expected exactly 4"):
        snap_gains((-1.0, -2.0))
    with pytest.raises(TypeError, match="GainConvention"):
        mellinger_gains(convention="plant")
    with pytest.raises(ValueError, match="must equal SimConfig.dt_control"):
        simulate(SnapController(dt=0.02), Helix(0.5), P)
