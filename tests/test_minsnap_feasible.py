"""Rotor-feasible minimum snap (CasADi NLP on the generated flat-output map) and closed-loop validation."""

import numpy as np
import pytest

from flatctl import QuadParams
from flatctl.controllers import GainConvention
from flatctl.controllers.specs import MellingerSpec, SnapSpec
from flatctl.flatness import reference_inputs
from flatctl.simulation import SimConfig, VehicleStatus, simulate
from flatctl.trajectories import (
    FeasibilityLimits,
    FixedTotalTime,
    InfeasibleProblemError,
    MinimumTime,
    Waypoints,
    check_feasibility,
    minimum_snap,
)

P = QuadParams()
#: 10 m in 5.4 s with 2 m side steps: the unconstrained reference needs a reversed rotor
ZIGZAG = Waypoints(
    np.array([[0, 0, 1], [2, 1, 1.5], [4, -1, 1], [6, 1, 2], [8, -1, 1], [10, 0, 1.5]], float),
    times=np.array([0.0, 1.2, 2.2, 3.2, 4.2, 5.4]),
)
MODERATE = Waypoints(
    np.array([[0, 0, 1], [1, 0.5, 1.2], [2, 0, 1], [1, -0.5, 0.8], [0, 0, 1]], float),
    psi=np.array([0.0, 0.5, 1.0, 0.5, 0.0]),
    times=np.array([0.0, 2.0, 4.0, 6.0, 8.0]),
)


def dense_speeds(traj, rng, n=3000):
    """Rotor speeds at random times (not the constraint points), by the numpy flat-output map."""
    t = np.sort(rng.uniform(traj.start_time, traj.duration, n))
    return reference_inputs(traj.flat_output(t), P).s


def test_generated_casadi_map_equals_the_numpy_map():
    import casadi as ca

    from flatctl import kernels

    traj = minimum_snap(ZIGZAG).trajectory
    t = np.linspace(0.0, traj.duration, 25)
    fo = traj.flat_output(t)
    args = [
        fo.r_ddot[:, 0],
        fo.r_ddot[:, 1],
        fo.r_ddot[:, 2],
        fo.r_dddot[:, 0],
        fo.r_dddot[:, 1],
        fo.r_dddot[:, 2],
        fo.r_ddddot[:, 0],
        fo.r_ddddot[:, 1],
        fo.r_ddddot[:, 2],
        fo.psi,
        fo.psi_dot,
        fo.psi_ddot,
    ]
    x = ca.SX.sym("x", 25, 12)
    out = kernels.get("flat_output_map", kernels.casadi_namespace())(
        *[x[:, i] for i in range(12)], P.m, P.g, P.J_x, P.J_y, P.J_z, P.k_F, P.k_M, P.L
    )
    f = ca.Function("f", [x], [ca.horzcat(*out[21:25])])
    u = np.array(f(np.column_stack(args)))
    np.testing.assert_allclose(u, reference_inputs(fo, P).u, rtol=1e-12, atol=1e-8)


def test_unconstrained_zigzag_leaves_the_rotor_range_and_breaks_snap():
    res = minimum_snap(ZIGZAG)
    check = check_feasibility(res.trajectory, FeasibilityLimits(margin=0.0, heading_margin=0.0))
    assert check.s_min < 0.0  # a rotor would have to reverse
    sim = simulate(SnapSpec().build(P), res.trajectory, P, config=SimConfig(record=False))
    assert sim.status[0] != VehicleStatus.OK
    assert sim.first_saturation[0] < sim.t_break[0]


@pytest.mark.parametrize("allocation", [None, FixedTotalTime()])
def test_rotor_feasible_zigzag_holds_the_bounds_densely_and_is_tracked(allocation, rng):
    limits = FeasibilityLimits()
    kw = {} if allocation is None else {"time_allocation": allocation}
    res = minimum_snap(ZIGZAG, feasibility=limits, **kw)
    assert res.total_time == pytest.approx(5.4, rel=1e-9)
    assert res.feasibility.ok
    lo, hi = limits.speed_bounds
    tol = limits.tolerance * P.s_max  # the stated tolerance: 0.3 rad/s on the margined bounds
    s = dense_speeds(res.trajectory, rng)
    assert s.min() >= lo - tol and s.max() <= hi + tol
    assert s.min() > 0.0 and s.max() < P.s_max  # inside the vehicle's own range with room to spare
    sim = simulate(SnapSpec().build(P), res.trajectory, P, config=SimConfig(record=False))
    assert sim.status[0] == VehicleStatus.OK
    assert sim.delta[0] < 0.01
    assert sim.saturation_fraction[0] == 0.0


def test_loose_limits_return_the_unconstrained_optimum():
    free = minimum_snap(MODERATE)
    res = minimum_snap(MODERATE, feasibility=FeasibilityLimits())
    assert res.cost == pytest.approx(free.cost, rel=1e-7)
    np.testing.assert_allclose(res.control_points, free.control_points, atol=1e-6)


def test_optional_tilt_and_body_rate_limits_hold_densely(rng):
    limits = FeasibilityLimits(tilt_max=np.radians(35.0), body_rate_max=3.0)
    res = minimum_snap(ZIGZAG, feasibility=limits, time_allocation=FixedTotalTime(total=7.0))
    assert res.feasibility.ok
    t = np.sort(rng.uniform(0.0, res.trajectory.duration, 3000))
    ri = reference_inputs(res.trajectory.flat_output(t), P)
    tilt = np.degrees(np.arccos(ri.R[:, 2, 2]))
    assert tilt.max() <= 35.0 + 0.06
    assert np.abs(ri.omega).max() <= 3.0 * (1 + 1e-3)
    free = check_feasibility(minimum_snap(ZIGZAG.with_durations(res.durations)).trajectory, limits)
    assert free.violation > 0.01  # the limits are active: without them the same times break them


def test_minimum_time_is_feasible_and_faster_than_the_course():
    wp = Waypoints(ZIGZAG.position[:3], times=np.array([0.0, 2.0, 4.0]))
    limits = FeasibilityLimits()
    res = minimum_snap(wp, feasibility=limits, time_allocation=MinimumTime())
    assert res.feasibility.ok
    assert res.total_time < 4.0
    # a little faster (uniformly scaled times) breaks the limits for the minimum-snap shape
    faster = minimum_snap(wp, feasibility=limits, time_allocation=FixedTotalTime(total=res.total_time))
    assert faster.feasibility.ok  # the result's own total time is feasible
    with pytest.raises(InfeasibleProblemError, match="rotor"):
        minimum_snap(wp, feasibility=limits, time_allocation=FixedTotalTime(total=0.8 * res.total_time))


def test_too_fast_for_the_rotors_says_which_constraint():
    fast = ZIGZAG.with_durations(0.6 * np.diff(ZIGZAG.times))
    with pytest.raises(InfeasibleProblemError, match=r"rotor \d speed .* rad/s .* at t = .* \(segment \d") as info:
        minimum_snap(fast, feasibility=FeasibilityLimits())
    assert "lengthen the segment times" in str(info.value)
    assert "rotor" in info.value.constraint


@pytest.mark.parametrize(
    "spec", [SnapSpec(), MellingerSpec(convention=GainConvention.MONIC)], ids=["snap", "mellinger-monic"]
)
def test_controllers_track_a_moderate_minimum_snap_reference(spec):
    traj = minimum_snap(MODERATE).trajectory
    sim = simulate(spec.build(P), traj, P, config=SimConfig(duration=traj.duration + 0.5, record=False))
    assert sim.status[0] == VehicleStatus.OK
    assert sim.delta[0] < 0.01
    assert sim.yaw_error_max[0] < 0.01


def test_bidirectional_rotors_may_reverse_but_stay_within_s_max(rng):
    bi = QuadParams(bidirectional=True)
    limits = FeasibilityLimits(params=bi)
    lo, hi = limits.speed_bounds
    assert lo == -hi
    res = minimum_snap(ZIGZAG.with_durations(0.92 * np.diff(ZIGZAG.times)), feasibility=limits)
    assert res.feasibility.ok
    t = np.sort(rng.uniform(0.0, res.trajectory.duration, 3000))
    ri = reference_inputs(res.trajectory.flat_output(t), bi)
    assert np.abs(ri.s).max() <= hi + limits.tolerance * bi.s_max
    assert ri.p.min() >= 0.1 * bi.hover_thrust * (1 - 1e-3)  # the default thrust floor of a bidirectional vehicle


def test_the_dense_check_is_the_same_in_chunks(monkeypatch):
    """check_feasibility evaluates long courses in chunks: every sample and the worst point are unchanged."""
    from flatctl.trajectories import feasibility

    traj = minimum_snap(ZIGZAG).trajectory
    limits = FeasibilityLimits(params=P, tilt_max=0.6, body_rate_max=3.0)
    whole = check_feasibility(traj, limits)
    monkeypatch.setattr(feasibility, "CHECK_CHUNK", 37)  # 601 points in 17 chunks, the worst not in the first
    parts = check_feasibility(traj, limits)
    for name in ("t", "s", "p", "tilt", "omega", "norm_kxk"):
        np.testing.assert_array_equal(getattr(parts, name), getattr(whole, name))
    assert (parts.violation, parts.worst, parts.worst_time) == (whole.violation, whole.worst, whole.worst_time)
    assert parts.rotor_range_violation == whole.rotor_range_violation
    assert whole.t.shape[0] > 37 and whole.worst_time > whole.t[37]
