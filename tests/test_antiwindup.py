"""Snap anti-windup: bit-identical when nothing saturates, re-synchronization when it does."""

import math

import numpy as np
import pytest

from flatctl import QuadParams
from flatctl.controllers import SnapController, SnapMemory
from flatctl.controllers.snap import ANTIWINDUP_RTOL, SnapAntiWindup
from flatctl.simulation import SimConfig, initial_state_on, simulate
from flatctl.trajectories import Helix
from flatctl.vehicle import BoundedLeastSquares, Clamp, TorquePriority

P = QuadParams()
MODES = [SnapAntiWindup.THRUST, SnapAntiWindup.THRUST_AND_RATE]
RECORDED = ("r", "r_dot", "R", "omega", "p_cmd", "tau_cmd", "p", "tau", "s", "saturated")


def assert_identical(a, b):
    for name in RECORDED:
        np.testing.assert_array_equal(getattr(a.recording, name), getattr(b.recording, name), err_msg=name)
    np.testing.assert_array_equal(a.delta, b.delta)
    np.testing.assert_array_equal(a.status, b.status)


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
@pytest.mark.parametrize(
    "params, allocator, omega",
    [
        (P, Clamp(), np.array([0.0, 0.5, 1.0])),  # the paper's vehicle, below its breaking point
        (QuadParams(s_max=math.inf, bidirectional=True), BoundedLeastSquares(), np.array([1.6])),  # no bounds
        (QuadParams(bidirectional=True), TorquePriority(), np.array([1.2])),
    ],
    ids=["clamp", "unbounded", "bidirectional"],
)
def test_unsaturated_run_is_bit_identical(mode, params, allocator, omega):
    cfg = SimConfig(allocator=allocator)
    plain = simulate(SnapController(), Helix(omega), params, config=cfg)
    assert np.all(plain.saturation_fraction == 0)
    aw = simulate(SnapController(anti_windup=mode), Helix(omega), params, config=cfg)
    assert_identical(plain, aw)


def test_default_is_no_anti_windup_and_returns_the_memory_unchanged(rng):
    ctrl = SnapController()
    assert ctrl.anti_windup is SnapAntiWindup.NONE
    mem = SnapMemory(rng.uniform(3, 7, 5), rng.normal(0, 5, 5))
    out = ctrl.observe_actuation(mem, mem.p, np.zeros((5, 3)), mem.p - 1.0, np.zeros((5, 3)))
    assert out is mem


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
def test_resynchronizes_with_the_delivered_thrust(mode, rng):
    ctrl = SnapController(anti_windup=mode)
    n = 6
    p_cmd = rng.uniform(3, 9, n)
    mem = SnapMemory(p_cmd.copy(), rng.normal(0, 20, n))
    p_real = p_cmd.copy()
    p_real[:3] -= rng.uniform(0.1, 2.0, 3)  # clipped
    p_real[3] += 1e-12  # rounding-level difference: ignored
    out = ctrl.observe_actuation(mem, p_cmd, np.zeros((n, 3)), p_real, np.zeros((n, 3)))
    np.testing.assert_array_equal(out.p[:3], p_real[:3])
    np.testing.assert_array_equal(out.p[3:], mem.p[3:])
    np.testing.assert_array_equal(out.p_dot[3:], mem.p_dot[3:])
    if mode is SnapAntiWindup.THRUST:
        np.testing.assert_array_equal(out.p_dot, mem.p_dot)
    else:
        np.testing.assert_allclose(out.p_dot[:3], mem.p_dot[:3] + 2 * (p_real[:3] - p_cmd[:3]) / ctrl.dt)
    assert 1e-12 < ANTIWINDUP_RTOL * P.m * P.g  # the ignored difference is below the threshold


def test_back_calculated_rate_is_the_controllers_own_integration_landing_on_the_delivered_thrust():
    # one controller step from a perturbed memory, then the hook with a clipped thrust:
    # p_delivered = p_k + p'_k dt + p''_d dt^2 / 2 and p'_new = p'_k + p''_d dt for one p''_d
    ctrl = SnapController(anti_windup=SnapAntiWindup.THRUST_AND_RATE)
    ref = Helix(1.0).flat_output(np.array([3.0]))[0].broadcast_to((1,))
    state = initial_state_on(ref)
    mem = SnapMemory(np.array([5.3]), np.array([4.0]))
    cmd, new = ctrl.step(state, ref, mem)
    assert cmd.p.shape == (1,)
    p_real = cmd.p - 0.4
    out = ctrl.observe_actuation(new, cmd.p, cmd.tau, p_real, cmd.tau)
    dt = ctrl.dt
    p_ddot_d = (out.p_dot[0] - mem.p_dot[0]) / dt
    landed = mem.p[0] + mem.p_dot[0] * dt + 0.5 * p_ddot_d * dt**2
    assert landed == pytest.approx(p_real[0], rel=1e-12)
    assert out.p[0] == p_real[0]


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
def test_acts_in_a_saturated_flight(mode):
    params = P.with_thrust_to_weight(1.5)
    cfg = SimConfig(record=True)
    plain = simulate(SnapController(), Helix(1.1), params, config=cfg)
    aw = simulate(SnapController(anti_windup=mode), Helix(1.1), params, config=cfg)
    assert plain.saturation_fraction[0] > 0
    k0 = int(np.flatnonzero(plain.recording.saturated[:, 0].any(axis=1))[0])
    # identical up to the first saturated step, different after it
    np.testing.assert_array_equal(plain.recording.p_cmd[: k0 + 1], aw.recording.p_cmd[: k0 + 1])
    assert not np.array_equal(plain.recording.p_cmd[k0 + 1 :], aw.recording.p_cmd[k0 + 1 :])


def test_bad_anti_windup_option():
    with pytest.raises(TypeError, match="anti_windup"):
        SnapController(anti_windup="thrust")
    assert "thrust-and-rate" in repr(SnapController(anti_windup=SnapAntiWindup.THRUST_AND_RATE))
