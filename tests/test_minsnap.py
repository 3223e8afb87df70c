"""Minimum-snap trajectories: basis, optimality, KKT against CasADi, constraints, the trajectory contract."""

import math

import numpy as np
import pytest
import scipy.linalg
from numpy.polynomial import polynomial as npoly

from flatctl.so3 import wrap_angle
from flatctl.trajectories import (
    Backend,
    Corridor,
    FixedTotalTime,
    Helix,
    InfeasibleProblemError,
    MinSnapProblem,
    PolynomialTrajectory,
    QPSolver,
    SnapTimeTradeoff,
    Waypoints,
    YawCost,
    minimum_snap,
    stack,
)
from flatctl.trajectories.minsnap import solve
from flatctl.trajectories.polynomial import (
    bernstein_derivative_rows,
    bernstein_to_monomial,
    cost_matrix,
    endpoint_rows,
    falling_factorial,
)


def random_course(rng, M, yaw=True, spread=(0.8, 1.6)):
    pos = np.cumsum(rng.uniform(-1.0, 1.0, (M + 1, 3)), axis=0) + [0, 0, 2]
    psi = np.cumsum(rng.uniform(-0.8, 0.8, M + 1)) if yaw else None
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(*spread, M))])
    return Waypoints(pos, psi=psi, times=t)


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


# ---------------------------------------------------------------- basis
@pytest.mark.parametrize("n", [7, 9, 12])
def test_bernstein_tables_match_monomial_calculus(n, rng):
    b = rng.standard_normal(n + 1)
    a = bernstein_to_monomial(n) @ b
    s = np.linspace(0.0, 1.0, 7)
    # the Bernstein form itself
    basis = np.array([[math.comb(n, i) * x**i * (1 - x) ** (n - i) for i in range(n + 1)] for x in s])
    np.testing.assert_allclose(basis @ b, npoly.polyval(s, a), rtol=1e-10, atol=1e-10)
    for r in range(5):
        d = npoly.polyder(a, r)
        scale = falling_factorial(n, r)
        np.testing.assert_allclose(
            bernstein_derivative_rows(n, r, s) @ b * scale, npoly.polyval(s, d), rtol=1e-9, atol=1e-8
        )
        for e in (0, 1):
            assert endpoint_rows(n)[e, r] @ b * scale == pytest.approx(npoly.polyval(e, d), rel=1e-9, abs=1e-8)
    # cost matrix (exact rationals) against Gauss-Legendre quadrature of the squared derivative
    x, w = np.polynomial.legendre.leggauss(n + 1)
    sq = 0.5 * (x + 1.0)
    for k in (2, 3, 4):
        dk = bernstein_derivative_rows(n, k, sq) @ b * falling_factorial(n, k)
        assert b @ cost_matrix(n, k) @ b * falling_factorial(n, k) ** 2 == pytest.approx(0.5 * w @ dk**2, rel=1e-12)


def test_single_rest_to_rest_segment_is_the_papers_sigma():
    """Rest to rest in one segment, degree 7: the unique septic is sigma(s) = 35s^4 - 84s^5 + 70s^6 - 20s^7."""
    T = 2.0
    wp = Waypoints(np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 0.5]]), times=np.array([0.0, T]))
    traj = minimum_snap(wp).trajectory
    t = np.linspace(0.0, T, 41)
    sig = npoly.Polynomial([0, 0, 0, 0, 35, -84, 70, -20])
    fo = traj.flat_output(t)
    for k, name in enumerate(("r", "r_dot", "r_ddot", "r_dddot", "r_ddddot")):
        expect = sig.deriv(k)(t / T) / T**k if k else sig(t / T)
        np.testing.assert_allclose(
            getattr(fo, name), expect[:, None] * np.array([1.0, -2.0, 0.5]), rtol=1e-9, atol=1e-9
        )


# ---------------------------------------------------------------- KKT and CasADi
@pytest.mark.parametrize(("M", "degree", "seed"), [(4, 7, 1), (12, 7, 2), (6, 9, 3)])
def test_kkt_and_casadi_agree(M, degree, seed):
    wp = random_course(np.random.default_rng(seed), M)
    problem = MinSnapProblem(wp, degree=degree)
    kkt = solve(problem, Backend.KKT)
    qp = solve(problem, Backend.CASADI_QP, QPSolver.OSQP)
    assert abs(qp.cost - kkt.cost) <= 1e-8 * kkt.cost
    assert rel(qp.control_points, kkt.control_points) <= 1e-8


def test_kkt_and_casadi_agree_with_fixed_derivatives_and_yaw_acceleration_cost(rng):
    wp = random_course(rng, 5)
    vel = np.full((6, 3), np.nan)
    vel[2] = [0.5, -0.2, 0.0]
    acc = np.full((6, 3), np.nan)
    acc[3, 2] = 1.0
    wp = wp.replace(velocity=vel, acceleration=acc, psi_dot=np.array([np.nan, 0.3, np.nan, np.nan, np.nan, np.nan]))
    problem = MinSnapProblem(wp, yaw_cost=YawCost.ACCELERATION)
    kkt = solve(problem, Backend.KKT)
    for solver in (QPSolver.OSQP, QPSolver.QRQP):
        qp = solve(problem, Backend.CASADI_QP, solver)
        assert abs(qp.cost - kkt.cost) <= 1e-8 * kkt.cost
        assert rel(qp.control_points, kkt.control_points) <= 1e-8
    fo = kkt.trajectory.flat_output(wp.times)
    np.testing.assert_allclose(fo.r_dot[2], vel[2], atol=1e-9)
    assert fo.r_ddot[3, 2] == pytest.approx(1.0, abs=1e-9)
    assert fo.psi_dot[1] == pytest.approx(0.3, abs=1e-9)


def _course_with_fixed_derivatives(rng, M=6):
    """A course whose x, y, z have different fixed derivatives (three constraint patterns)."""
    wp = random_course(rng, M)
    vel = np.full((M + 1, 3), np.nan)
    vel[2, 1] = 0.4
    jerk = np.full((M + 1, 3), np.nan)
    jerk[3, 2] = -0.2
    return wp.replace(velocity=vel, jerk=jerk, psi_ddot=np.where(np.arange(M + 1) == 1, 0.1, np.nan))


@pytest.mark.parametrize("fixed", [False, True])
def test_fast_assembly_gives_the_floats_of_scipys_generic_construction(rng, fixed):
    """The cached layouts give bit for bit what building the matrices from coordinates gives.

    A's values, the KKT matrix (banded order, canonical CSC), the right-hand sides and the
    residual A b - rhs (summed as scipy's CSR product sums) equal the plain scipy.sparse
    construction: the KKT solve, its refinement and the reported residual are those of the
    straightforward code.
    """
    import scipy.sparse as sp

    from flatctl.trajectories.minsnap import kkt
    from flatctl.trajectories.minsnap.constraints import hessian_blocks

    wp = _course_with_fixed_derivatives(rng) if fixed else random_course(rng, 7)
    problem = MinSnapProblem(wp)
    T = np.array(problem.initial_durations)
    terms = problem.terms_at(T)
    cs = problem.constraint_set
    assert len(cs.groups) == (4 if fixed else 2)
    cp = rng.standard_normal((problem.n_segments, 4, 8))
    res = cs.residual(terms.values, terms.rhs, cp)
    for g, a in zip(cs.groups, terms.group_values, strict=True):
        st = problem.structures[g.channels[0]]
        A = sp.csr_matrix((st.A_values(T), (st.nz_row, st.nz_col)), shape=(st.n_rows, st.n_vars))
        assert np.array_equal(A.data, a) and np.array_equal(A.indices, g.pattern.csr_indices)
        # the KKT matrix from its coordinates (banded order; Hessian scaled by the geometric-mean segment)
        pos_x, pos_l = kkt.kkt_order(g.pattern)
        nc = 8
        Tref = float(np.exp(np.mean(np.log(T))))
        Hb = hessian_blocks(7, g.k, T) * (Tref ** (2 * g.k - 1) / falling_factorial(7, g.k) ** 2)
        ii, jj = np.meshgrid(np.arange(nc), np.arange(nc), indexing="ij")
        rows_h = (np.arange(problem.n_segments)[:, None, None] * nc + ii).reshape(-1)
        cols_h = (np.arange(problem.n_segments)[:, None, None] * nc + jj).reshape(-1)
        Ac = A.tocoo()
        r = np.concatenate([pos_x[rows_h], pos_l[Ac.row], pos_x[Ac.col]])
        c = np.concatenate([pos_x[cols_h], pos_x[Ac.col], pos_l[Ac.row]])
        v = np.concatenate([2.0 * Hb.reshape(-1), Ac.data, Ac.data])
        K = sp.csc_matrix((v, (r, c)), shape=(pos_x.size + pos_l.size,) * 2)
        K2 = kkt.kkt_matrix(st, T)
        for name in ("data", "indices", "indptr"):
            assert np.array_equal(getattr(K, name), getattr(K2, name)), name
        for d in g.channels:
            r0, r1 = cs.blocks.channel_rows[d]
            assert np.array_equal(terms.rhs[r0:r1], problem.structures[d].b(T))
            assert np.array_equal(res[r0:r1], A @ cp[:, d, :].reshape(-1) - problem.structures[d].b(T))


@pytest.mark.parametrize("fixed", [False, True])
@pytest.mark.parametrize("M", [1, 2, 7, 16])
def test_joint_block_diagonal_solve_gives_the_floats_of_one_factorization_per_group(rng, fixed, M, monkeypatch):
    """A short course factors its channel groups as one block-diagonal KKT matrix: its matrix is the groups'
    matrices on the diagonal, and the control points are bit for bit those of one factorization per group."""
    import scipy.sparse as sp

    from flatctl.trajectories.minsnap import kkt

    wp = random_course(rng, M)
    if fixed and M >= 4:
        wp = _course_with_fixed_derivatives(rng, M)
    elif fixed:  # a short course: fix an x velocity only (x, then y with z, then yaw: three groups)
        vel = np.full((M + 1, 3), np.nan)
        vel[-1, 0] = 0.3
        wp = wp.replace(velocity=vel)
    problem = MinSnapProblem(wp)
    T = problem.initial_durations
    terms = problem.terms_at(T)
    assert M <= kkt.JOINT_MAX_SEGMENTS
    cp_joint, used = kkt.solve_kkt(problem, T, terms)
    assert used == 1
    # the joint matrix: the groups' own KKT matrices on the diagonal
    K = kkt.joint_kkt(problem.constraint_set).matrix_at(terms)
    blocks = [kkt.kkt_matrix(problem.structures[g.channels[0]], T) for g in problem.channel_groups]
    assert (K != sp.block_diag(blocks, format="csc")).nnz == 0
    monkeypatch.setattr(kkt, "JOINT_MAX_SEGMENTS", 0)
    cp_groups, used = kkt.solve_kkt(problem, T, terms)
    assert used == len(problem.channel_groups)
    assert cp_joint.tobytes() == cp_groups.tobytes()


def test_kkt_solution_is_the_minimum_on_the_constraint_set(rng):
    """Gradient orthogonal to the feasible directions; every feasible perturbation costs more."""
    wp = random_course(rng, 4)
    problem = MinSnapProblem(wp)
    res = solve(problem, Backend.KKT)
    T = res.durations
    for d, st in enumerate(problem.structures):
        A = st.A(T).toarray()
        N = scipy.linalg.null_space(A)
        assert N.shape[1] == st.n_vars - st.n_rows  # A has full row rank
        Hb = st.hessian_blocks(T)
        H = scipy.linalg.block_diag(*Hb)
        x = res.control_points[:, d, :].reshape(-1)
        grad = 2 * H @ x
        assert np.max(np.abs(N.T @ grad)) <= 1e-7 * np.max(np.abs(grad)) + 1e-12
        J = x @ H @ x
        for _ in range(5):
            y = x + N @ rng.standard_normal(N.shape[1]) * 1e-2
            assert y @ H @ y > J


def test_raising_the_degree_keeps_the_septic_spline(rng):
    """Without other constraints the optimum over degree >= 7 is the C^6 septic spline."""
    wp = random_course(rng, 5, yaw=False)
    r7 = minimum_snap(wp, degree=7)
    r9 = minimum_snap(wp, degree=9)
    assert r9.cost_position == pytest.approx(r7.cost_position, rel=1e-8)
    t = np.linspace(0.0, wp.times[-1], 301)
    np.testing.assert_allclose(
        r9.trajectory.flat_output(t).r_ddddot,
        r7.trajectory.flat_output(t).r_ddddot,
        atol=1e-6 * np.max(np.abs(r7.trajectory.flat_output(t).r_ddddot)),
    )


# ---------------------------------------------------------------- constraints of the result
@pytest.mark.parametrize("degree", [7, 9])
def test_waypoints_continuity_and_rest(degree):
    wp = random_course(np.random.default_rng(7), 8)
    res = minimum_snap(wp, degree=degree)
    pp = res.trajectory.polynomial
    fo = res.trajectory.flat_output(wp.times)
    np.testing.assert_allclose(fo.r, wp.position, atol=1e-10)
    np.testing.assert_allclose(res.trajectory.yaw_unwrapped(wp.times), wp.psi, atol=1e-10)
    for i in range(1, wp.n_segments):
        for r in range(5):  # continuity up to snap, position and yaw
            left = pp.evaluate_local([i - 1], [1.0], r)[0]
            right = pp.evaluate_local([i], [0.0], r)[0]
            scale = 1.0 + np.max(np.abs(left))
            np.testing.assert_allclose(left, right, atol=1e-9 * scale, err_msg=f"order {r} at waypoint {i}")
    ends = res.trajectory.flat_output(np.array([wp.times[0], wp.times[-1]]))
    for name in ("r_dot", "r_ddot", "r_dddot"):
        np.testing.assert_allclose(getattr(ends, name), 0.0, atol=1e-9)
    np.testing.assert_allclose(ends.psi_dot, 0.0, atol=1e-10)
    np.testing.assert_allclose(ends.psi_ddot, 0.0, atol=1e-10)


def test_trajectory_contract_like_the_helix(rng):
    wp = random_course(rng, 3).replace(psi=np.array([0.0, 2.5, 4.0, 7.0]))  # winds through +-pi
    traj = minimum_snap(wp).trajectory
    assert traj.batch_shape == ()
    assert traj.duration == pytest.approx(wp.times[-1])
    t = np.linspace(-0.5, traj.duration + 0.5, 801)
    fo = traj.flat_output(t)
    assert fo.shape == (801,)
    assert np.all(fo.psi > -math.pi) and np.all(fo.psi <= math.pi)
    # psi_dot, psi_ddot and r derivatives consistent with the values (central differences)
    h = 1e-5
    tm = np.linspace(0.1, traj.duration - 0.1, 50)
    a, b, c = traj.flat_output(tm - h), traj.flat_output(tm), traj.flat_output(tm + h)
    np.testing.assert_allclose(wrap_angle(c.psi - a.psi) / (2 * h), b.psi_dot, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose((c.psi_dot - a.psi_dot) / (2 * h), b.psi_ddot, rtol=1e-5, atol=1e-5)
    for lo, hi in (("r", "r_dot"), ("r_dot", "r_ddot"), ("r_ddot", "r_dddot"), ("r_dddot", "r_ddddot")):
        np.testing.assert_allclose((getattr(c, lo) - getattr(a, lo)) / (2 * h), getattr(b, hi), rtol=1e-5, atol=1e-4)
    # at rest outside [t_0, t_M]
    after = traj.flat_output(np.array([traj.duration + 0.3, traj.duration + 5.0]))
    np.testing.assert_allclose(after.r, np.tile(wp.position[-1], (2, 1)), atol=1e-10)
    for name in ("r_dot", "r_ddot", "r_dddot", "r_ddddot"):
        assert np.all(getattr(after, name) == 0.0)
    assert np.all(after.psi_dot == 0.0)
    assert traj.flat_output(0.7).shape == ()
    batch = stack([traj, Helix(0.5)]).flat_output(np.array([0.0, 1.0]))
    assert batch.shape == (2, 2)


def test_save_and_load_round_trip_exactly(tmp_path, rng):
    traj = minimum_snap(random_course(rng, 3)).trajectory
    back = PolynomialTrajectory.load(traj.save(tmp_path / "traj.json"))
    np.testing.assert_array_equal(back.polynomial.control_points, traj.polynomial.control_points)
    np.testing.assert_array_equal(back.waypoint_times, traj.waypoint_times)


# ---------------------------------------------------------------- corridor
def test_corridor_holds_at_the_samples_and_costs_snap():
    wp = Waypoints(np.array([[0, 0, 1], [2, 0, 1], [2, 2, 1], [0, 2, 1.0]]), times=np.array([0, 1.5, 3.0, 4.5]))
    free = minimum_snap(wp)
    cor = Corridor.around_segments(wp, 0.05, samples_per_segment=20)
    boxed = minimum_snap(wp, corridor=cor)
    assert boxed.backend is Backend.CASADI_QP
    pp = boxed.trajectory.polynomial
    for j in range(3):
        p = pp.evaluate_local(np.full(20, j), cor.sample_s, 0)[:, :3]
        assert np.all(p >= cor.lower[j] - 1e-7) and np.all(p <= cor.upper[j] + 1e-7)
    # the free trajectory overshoots the corners: the corridor is active and costs snap
    fp = free.trajectory.polynomial.evaluate_local(np.zeros(20, int), cor.sample_s, 0)[:, :3]
    assert np.any(fp < cor.lower[0] - 1e-3) or np.any(fp > cor.upper[0] + 1e-3)
    assert boxed.cost > free.cost * 1.01
    # the same problem as an NLP (IPOPT) finds the same optimum
    nlp = solve(MinSnapProblem(wp, corridor=cor), Backend.CASADI_NLP)
    assert nlp.cost == pytest.approx(boxed.cost, rel=1e-6)


# ---------------------------------------------------------------- time allocation
def _kkt_cost(wp, T):
    return solve(MinSnapProblem(wp, durations=T), Backend.KKT).cost


def test_snap_time_tradeoff_is_stationary(rng):
    wp = random_course(rng, 4)
    rho = 80.0
    res = minimum_snap(wp, time_allocation=SnapTimeTradeoff(rho=rho))
    T = res.durations
    assert res.cost == pytest.approx(_kkt_cost(wp, T), rel=1e-9)
    for j in range(T.shape[0]):
        e = np.zeros_like(T)
        e[j] = 1e-5 * T[j]
        dJ = (_kkt_cost(wp, T + e) - _kkt_cost(wp, T - e)) / (2 * e[j])
        assert dJ == pytest.approx(-rho, rel=1e-4)


def test_single_segment_tradeoff_matches_the_closed_form():
    """J(T) = J_1 T^-7 for one rest-to-rest segment, so J + rho T is least at T* = (7 J_1 / rho)^(1/8)."""
    wp = Waypoints(np.array([[0.0, 0, 0], [1.5, 0.5, 0.2]]), times=np.array([0.0, 1.0]))
    J1 = _kkt_cost(wp, np.array([1.0]))
    res = minimum_snap(wp, time_allocation=SnapTimeTradeoff(rho=50.0))
    assert res.durations[0] == pytest.approx((7 * J1 / 50.0) ** 0.125, rel=1e-7)


def test_fixed_total_time_equalizes_the_marginal_costs(rng):
    wp = random_course(rng, 4)
    res = minimum_snap(wp, time_allocation=FixedTotalTime())
    T = res.durations
    assert T.sum() == pytest.approx(wp.times[-1] - wp.times[0], rel=1e-10)
    assert res.cost <= _kkt_cost(wp, np.diff(wp.times))
    g = []
    for j in range(T.shape[0]):
        e = np.zeros_like(T)
        e[j] = 1e-5 * T[j]
        g.append((_kkt_cost(wp, T + e) - _kkt_cost(wp, T - e)) / (2 * e[j]))
    np.testing.assert_allclose(g, np.mean(g), rtol=1e-4)


# ---------------------------------------------------------------- problem errors
def test_problem_errors_name_the_parameter():
    wp = Waypoints(np.array([[0, 0, 1], [1, 0, 1.0]]), times=np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="degree must be an integer in \\[7, 15\\]"):
        MinSnapProblem(wp, degree=5)
    with pytest.raises(ValueError, match="continuity"):
        MinSnapProblem(wp, continuity=7)
    with pytest.raises(ValueError, match="no segment times"):
        MinSnapProblem(Waypoints(np.array([[0, 0, 1], [1, 0, 1.0]])))
    with pytest.raises(ValueError, match="segment duration 0"):
        MinSnapProblem(wp, durations=[0.0])
    with pytest.raises(ValueError, match="MinimumTime needs limits"):
        from flatctl.trajectories import MinimumTime

        MinSnapProblem(wp, time_allocation=MinimumTime())
    with pytest.raises(ValueError, match="Backend.KKT solves only"):
        solve(MinSnapProblem(wp, corridor=Corridor.around_segments(wp, 0.1)), Backend.KKT)


def test_waypoint_outside_its_corridor_is_named():
    wp = Waypoints(np.array([[0, 0, 1], [1, 0, 1.0], [2, 0, 1]]), times=np.array([0.0, 1.0, 2.0]))
    cor = Corridor(np.array([[-1, -1, 0], [1.5, -1, 0]]), np.array([[2, 1, 2], [3, 1, 2.0]]))
    with pytest.raises(InfeasibleProblemError, match="waypoint 1 \\(x = 1 m\\) lies outside the box of segment 1"):
        minimum_snap(wp, corridor=cor)


def test_over_determined_derivatives_are_refused():
    """Degree 7 with velocity, acceleration and jerk fixed at an interior waypoint: snap cannot be continuous."""
    P = 3
    full = np.full((P, 3), np.nan)
    full[1] = 0.5
    wp = Waypoints(
        np.array([[0, 0, 1], [1, 0, 1.0], [2, 0, 1]]),
        times=np.array([0.0, 1.0, 2.0]),
        velocity=full,
        acceleration=full,
        jerk=full,
    )
    with pytest.raises(InfeasibleProblemError, match="continuous at waypoint 1; raise the degree"):
        minimum_snap(wp)
    res = minimum_snap(wp, degree=9)  # enough freedom
    np.testing.assert_allclose(res.trajectory.flat_output(np.array([1.0])).r_dddot[0], 0.5, atol=1e-8)


def test_nlp_backend_on_the_plain_problem_equals_the_closed_form(rng):
    wp = random_course(rng, 4)
    kkt = minimum_snap(wp)
    nlp = minimum_snap(wp, backend=Backend.CASADI_NLP)
    assert nlp.solver == "ipopt"
    assert nlp.cost == pytest.approx(kkt.cost, rel=1e-8)
    assert rel(nlp.control_points, kkt.control_points) <= 1e-6


def test_fixed_derivative_above_the_continuity_order_holds_on_both_sides(rng):
    wp = random_course(rng, 3)
    jerk = np.full((4, 3), np.nan)
    jerk[1] = [0.3, -0.2, 0.1]
    wp = wp.replace(jerk=jerk)
    problem = MinSnapProblem(wp, continuity=2)
    kkt = solve(problem, Backend.KKT)
    qp = solve(problem, Backend.CASADI_QP)
    assert rel(qp.control_points, kkt.control_points) <= 1e-8
    pp = kkt.trajectory.polynomial
    np.testing.assert_allclose(pp.evaluate_local([0], [1.0], 3)[0, :3], jerk[1], atol=1e-9)
    np.testing.assert_allclose(pp.evaluate_local([1], [0.0], 3)[0, :3], jerk[1], atol=1e-9)
    for r in range(3):
        np.testing.assert_allclose(pp.evaluate_local([0], [1.0], r), pp.evaluate_local([1], [0.0], r), atol=1e-9)


def test_a_course_that_starts_later_rests_until_its_first_time(rng):
    wp = random_course(rng, 2)
    late = wp.replace(times=wp.times + 1.5)
    traj = minimum_snap(late).trajectory
    assert traj.start_time == pytest.approx(1.5) and traj.duration == pytest.approx(wp.times[-1] + 1.5)
    before = traj.flat_output(np.array([0.0, 1.0]))
    np.testing.assert_allclose(before.r, np.tile(wp.position[0], (2, 1)), atol=1e-12)
    assert np.all(before.r_dot == 0.0)
    shifted = minimum_snap(wp).trajectory
    t = np.linspace(0.0, wp.times[-1], 50)
    np.testing.assert_allclose(traj.flat_output(t + 1.5).r_ddddot, shifted.flat_output(t).r_ddddot, atol=1e-8)


def test_shortest_yaw_turns_the_short_way():
    wp = Waypoints(np.zeros((3, 3)) + [[0, 0, 1], [1, 0, 1], [2, 0, 1]], psi=np.array([3.0, -3.0, 3.0]))
    short = wp.with_shortest_yaw()
    np.testing.assert_allclose(short.psi, [3.0, 2 * np.pi - 3.0, 3.0])
    assert np.all(np.abs(np.diff(short.psi)) <= np.pi)
