"""Allocation strategies: exactness when feasible, torque priority, optimality, rotor kinds."""

import math

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear

from flatctl import QuadParams
from flatctl.controllers import SnapController
from flatctl.simulation import SimConfig, simulate
from flatctl.trajectories import Helix
from flatctl.vehicle import ALLOCATORS, BoundedLeastSquares, Clamp, TorquePriority, mix, unmix

P = QuadParams()
BI = QuadParams(bidirectional=True)
UNBOUNDED_UNI = QuadParams(s_max=math.inf)
UNBOUNDED_BI = QuadParams(s_max=math.inf, bidirectional=True)
X = P.replace(layout="x")
X_BI = BI.replace(layout="x")
VEHICLES = {
    "unidirectional": P,
    "bidirectional": BI,
    "unidirectional-inf": UNBOUNDED_UNI,
    "x-unidirectional": X,
    "x-bidirectional": X_BI,
}
ALL = [
    Clamp(),
    TorquePriority(),
    TorquePriority(yaw_over_thrust=False),
    BoundedLeastSquares(),
    BoundedLeastSquares((1.0, 5.0, 0.5, 0.1)),
]


def mixer_matrix(params: QuadParams) -> np.ndarray:
    """Eq. (rotors) as a 4x4 matrix, column j = wrench of unit u_j (from the generated mixer)."""
    cols = [np.r_[p, t] for p, t in (mix(e, params) for e in np.eye(4))]
    return np.column_stack(cols)


def bounds(params: QuadParams) -> tuple[float, float]:
    hi = params.s_max**2
    return (-hi if params.bidirectional else 0.0), hi


def random_commands(rng, n, scale=1.0):
    """Commands around hover, a good share of them infeasible."""
    p = rng.uniform(-2.0, 18.0, n)
    tau = rng.normal(0.0, 1.0, (n, 3)) * np.array([0.5, 0.5, 0.06]) * scale
    return p, tau


def feasible_commands(rng, params, n):
    lo, hi = bounds(params)
    hi_f = min(hi, 1.5 * P.s_max**2)
    u = rng.uniform(lo if math.isfinite(lo) else -hi_f, hi_f, (n, 4))
    return mix(u, params)


# --------------------------------------------------------------------------- exactness
@pytest.mark.parametrize("allocator", ALL, ids=lambda a: a.name)
@pytest.mark.parametrize("kind", list(VEHICLES))
def test_feasible_command_is_realized_exactly(allocator, kind, rng):
    params = VEHICLES[kind]
    p, tau = feasible_commands(rng, params, 200)
    res = allocator.allocate(p, tau, params)
    ref = Clamp().allocate(p, tau, params)
    assert not res.saturated.any()
    np.testing.assert_allclose(res.p, p, rtol=1e-12)
    np.testing.assert_allclose(res.tau, tau, rtol=1e-9, atol=1e-14)
    # the very same rotor speeds as the exact inverse (and the clamp), bit for bit
    np.testing.assert_array_equal(res.u, ref.u)
    np.testing.assert_array_equal(res.u, res.u_requested)


@pytest.mark.parametrize("allocator", ALL, ids=lambda a: a.name)
def test_no_bounds_no_saturation(allocator, rng):
    p, tau = random_commands(rng, 300, scale=5.0)
    res = allocator.allocate(p, tau, UNBOUNDED_BI)
    assert not res.saturated.any()
    np.testing.assert_allclose(res.p, p, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.tau, tau, rtol=1e-9, atol=1e-13)


@pytest.mark.parametrize("allocator", ALL, ids=lambda a: a.name)
@pytest.mark.parametrize("kind", list(VEHICLES))
def test_realized_wrench_is_the_mix_of_speeds_within_bounds(allocator, kind, rng):
    params = VEHICLES[kind]
    lo, hi = bounds(params)
    p, tau = random_commands(rng, 500)
    res = allocator.allocate(p, tau, params)
    assert np.all(res.u >= lo) and np.all(res.u <= hi)
    pm, tm = mix(res.u, params)
    np.testing.assert_allclose(res.p, pm, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(res.tau, tm, rtol=1e-12, atol=1e-15)
    # a rotor is flagged exactly when the request is infeasible and it sits on a bound
    infeasible = ((res.u_requested < lo) | (res.u_requested > hi)).any(axis=1)
    on_bound = (res.u == lo) | (res.u == hi)
    np.testing.assert_array_equal(res.saturated, on_bound & infeasible[:, None])
    assert np.all(res.saturated.any(axis=1) == infeasible)
    np.testing.assert_allclose(res.u_requested, unmix(p, tau, params), rtol=1e-12)


@pytest.mark.parametrize("allocator", ALL, ids=lambda a: a.name)
def test_deterministic_and_row_independent(allocator, rng):
    p, tau = random_commands(rng, 64)
    a = allocator.allocate(p, tau, P)
    b = allocator.allocate(p, tau, P)
    np.testing.assert_array_equal(a.u, b.u)
    perm = rng.permutation(64)
    c = allocator.allocate(p[perm], tau[perm], P)
    np.testing.assert_array_equal(c.u, a.u[perm])
    # per-vehicle parameters: each row uses its own bounds and layout
    plist = [P, BI, X, X_BI] * 16
    mixed = allocator.allocate(p, tau, _stack(plist))
    for i in (0, 1, 2, 3, 4, 5, 6, 7):
        single = allocator.allocate(p[i : i + 1], tau[i : i + 1], plist[i])
        np.testing.assert_array_equal(mixed.u[i], single.u[0])


def _stack(plist):
    from flatctl.vehicle import stack_params

    return stack_params(plist, len(plist))


# --------------------------------------------------------------------------- torque priority
def _lp_min_abs_error(row, target, eq_rows, eq_targets, extra_ub, lo, hi, scale):
    """min |row . v - target| over v in [lo, hi]^4 (scaled by `scale`) with equalities: an LP (HiGHS)."""
    # variables (v_1..v_4, t); minimize t
    c = np.r_[np.zeros(4), 1.0]
    A_ub = [np.r_[row * scale, -1.0], np.r_[-row * scale, -1.0]]
    b_ub = [target, -target]
    for r_, bound_ in extra_ub:
        A_ub.append(np.r_[r_ * scale, 0.0])
        b_ub.append(bound_)
    A_eq = [np.r_[r * scale, 0.0] for r in eq_rows] or None
    b_eq = list(eq_targets) or None
    res = linprog(
        c,
        A_ub=np.array(A_ub),
        b_ub=np.array(b_ub),
        A_eq=None if A_eq is None else np.array(A_eq),
        b_eq=b_eq,
        bounds=[(lo / scale, hi / scale)] * 4 + [(0, None)],
        method="highs",
    )
    return res


@pytest.mark.parametrize("yaw_over_thrust", [True, False])
@pytest.mark.parametrize("kind", ["unidirectional", "bidirectional", "x-unidirectional", "x-bidirectional"])
def test_torque_priority_is_the_lexicographic_optimum(yaw_over_thrust, kind, rng):
    params = VEHICLES[kind]
    lo, hi = bounds(params)
    M = mixer_matrix(params)
    p, tau = random_commands(rng, 90, scale=1.5)
    res = TorquePriority(yaw_over_thrust).allocate(p, tau, params)
    n_feasible_rp = 0
    for i in range(p.size):
        w = np.r_[p[i], tau[i]]
        # is there any rotor set within the bounds with exactly this roll and pitch torque?
        feas = linprog(np.zeros(4), A_eq=M[1:3] * hi, b_eq=w[1:3], bounds=[(lo / hi, 1.0)] * 4, method="highs")
        if feas.status != 0:
            # infeasible roll/pitch: scaled down with the direction kept, one pair at its full span
            cross = res.tau[i, 0] * w[2] - res.tau[i, 1] * w[1]
            assert abs(cross) <= 1e-9 * np.linalg.norm(w[1:3]) ** 2
            assert np.dot(res.tau[i, :2], w[1:3]) > 0
            assert np.linalg.norm(res.tau[i, :2]) < np.linalg.norm(w[1:3])
            u = res.u[i]
            span = max(abs(u[3] - u[1]), abs(u[2] - u[0]))
            assert span == pytest.approx(hi - lo, rel=1e-9)
            continue
        n_feasible_rp += 1
        np.testing.assert_allclose(res.tau[i, :2], w[1:3], rtol=1e-9, atol=1e-12)
        first, second = (3, 0) if yaw_over_thrust else (0, 3)
        # the first secondary axis: as close as any rotor set with exact roll/pitch gets
        lp1 = _lp_min_abs_error(M[first], w[first], [M[1], M[2]], w[1:3], [], lo, hi, hi)
        assert lp1.status == 0
        err1 = abs(res.p[i] - w[0]) if first == 0 else abs(res.tau[i, 2] - w[3])
        assert err1 <= lp1.fun + 1e-7 * (1.0 + abs(w[first]))
        # the second axis, given the first at its optimum
        tol1 = lp1.fun + 1e-9 * (1.0 + abs(w[first]))
        extra = [(M[first], w[first] + tol1), (-M[first], -(w[first] - tol1))]
        lp2 = _lp_min_abs_error(M[second], w[second], [M[1], M[2]], w[1:3], extra, lo, hi, hi)
        assert lp2.status == 0
        err2 = abs(res.p[i] - w[0]) if second == 0 else abs(res.tau[i, 2] - w[3])
        assert err2 <= lp2.fun + 1e-6 * (1.0 + abs(w[second]))
    assert n_feasible_rp > 20  # the test covers the preserving branch


def test_torque_priority_gives_up_thrust_before_yaw_and_the_other_order():
    # hover thrust with a yaw torque that needs more than the hover thrust allows:
    # b - a = tau_z / k_M = 172727 > a + b = m g / k_F = 163500 (a, b: squared speeds of pairs {1,3}, {2,4})
    p = np.array([P.m * P.g])
    tau = np.array([[0.0, 0.0, 0.19]])
    yaw_first = TorquePriority().allocate(p, tau, P)
    thrust_first = TorquePriority(yaw_over_thrust=False).allocate(p, tau, P)
    # yaw kept, thrust changed / thrust kept, yaw reduced
    assert yaw_first.tau[0, 2] == pytest.approx(0.19, rel=1e-9)
    assert yaw_first.p[0] == pytest.approx(P.k_F * 0.19 / P.k_M, rel=1e-9)  # pair {1, 3} off, thrust raised
    assert thrust_first.p[0] == pytest.approx(p[0], rel=1e-12)
    assert thrust_first.tau[0, 2] == pytest.approx(P.k_M * p[0] / P.k_F, rel=1e-9)  # pair {1, 3} off
    for res in (yaw_first, thrust_first):
        np.testing.assert_allclose(res.tau[0, :2], 0.0, atol=1e-15)


def test_x_layout_pair_sums_and_differences_decouple_as_torque_priority_needs():
    """On "x": thrust and yaw depend only on u_1 + u_3, u_2 + u_4; roll and pitch only on u_3 - u_1, u_4 - u_2."""
    M = mixer_matrix(X)
    # columns of the change of variables u = T (a, b, d_1, d_2)
    T = 0.5 * np.array([[1, 0, -1, 0], [0, 1, 0, -1], [1, 0, 1, 0], [0, 1, 0, 1]], dtype=float)
    B = M @ T
    scale = np.abs(B).max(axis=1, keepdims=True)
    np.testing.assert_allclose(B[[0, 3]][:, 2:] / scale[[0, 3]], 0.0, atol=1e-15)
    np.testing.assert_allclose(B[[1, 2]][:, :2] / scale[[1, 2]], 0.0, atol=1e-15)
    assert abs(np.linalg.det(B[1:3, 2:])) > 0  # roll/pitch an invertible map of (d_1, d_2)
    l = X.k_F * X.L / math.sqrt(2)
    np.testing.assert_allclose(B[1:3, 2:], [[-l, l], [l, l]], rtol=1e-14)


# --------------------------------------------------------------------------- optimality
@pytest.mark.parametrize("weights", [(1.0, 1.0, 1.0, 1.0), (1.0, 5.0, 0.5, 0.1)])
@pytest.mark.parametrize("kind", list(VEHICLES))
def test_bounded_least_squares_is_optimal(weights, kind, rng):
    params = VEHICLES[kind]
    lo, hi = bounds(params)
    M = mixer_matrix(params)
    c = np.asarray(weights) / np.array([params.m, params.J_x, params.J_y, params.J_z])
    A = c[:, None] * M
    p, tau = random_commands(rng, 150, scale=2.0)
    res = BoundedLeastSquares(weights).allocate(p, tau, params)
    scale = P.s_max**2  # scipy in scaled units v = u / scale
    n_active = 0
    for i in range(p.size):
        w = np.r_[p[i], tau[i]]
        ref = lsq_linear(A * scale, c * w, bounds=(lo / scale, hi / scale), method="bvls", tol=1e-15)
        cost_ref = float(np.sum((A @ (ref.x * scale) - c * w) ** 2))
        cost = float(np.sum((A @ res.u[i] - c * w) ** 2))
        assert cost <= cost_ref * (1 + 1e-9) + 1e-18
        # KKT certificate of our solution: gradient of the cost in the box's normal cone
        g = A.T @ (A @ res.u[i] - c * w)
        gscale = np.abs(A).max() ** 2 * scale
        at_lo = res.u[i] == lo
        at_hi = res.u[i] == hi
        free = ~(at_lo | at_hi)
        assert np.all(np.abs(g[free]) <= 1e-8 * gscale)
        assert np.all(g[at_lo] >= -1e-8 * gscale)
        assert np.all(g[at_hi] <= 1e-8 * gscale)
        n_active += res.saturated[i].any()
    assert n_active > 30  # enough saturated cases


def test_bounded_least_squares_against_brute_force_on_a_grid(rng):
    # a fine brute force over the box for one infeasible command (independent of any solver)
    params = P
    M = mixer_matrix(params)
    c = 1.0 / np.array([params.m, params.J_x, params.J_y, params.J_z])
    w = np.array([12.0, 0.6, -0.2, 0.05])
    res = BoundedLeastSquares().allocate(w[:1], w[None, 1:], params)
    hi = params.s_max**2
    grid = np.linspace(0.0, hi, 41)
    U = np.stack(np.meshgrid(grid, grid, grid, grid, indexing="ij"), -1).reshape(-1, 4)
    costs = np.sum(((U @ M.T) - w) ** 2 * c**2, axis=1)
    ours = float(np.sum(((M @ res.u[0]) - w) ** 2 * c**2))
    assert ours <= costs.min() + 1e-12
    assert res.saturated[0].any()


# --------------------------------------------------------------------------- bidirectional rotors
@pytest.mark.parametrize("allocator", ALL, ids=lambda a: a.name)
def test_bidirectional_limits_allow_negative_thrust_per_rotor(allocator):
    # a roll torque that needs rotor 2 reversed (u_2 = -5792 rad^2/s^2), rotor 4 within s_max
    p = np.array([BI.m * BI.g])
    tau = np.array([[0.7, 0.0, 0.0]])
    bi = allocator.allocate(p, tau, BI)
    uni = allocator.allocate(p, tau, P)
    assert bi.u[0, 1] < 0 and bi.s[0, 1] < 0
    assert not bi.saturated.any()
    np.testing.assert_allclose(bi.tau[0], tau[0], rtol=1e-12, atol=1e-15)
    assert uni.saturated.any() and np.all(uni.u >= 0)
    # negative collective thrust: realizable only with reversible rotors
    down = allocator.allocate(np.array([-3.0]), np.zeros((1, 3)), BI)
    assert down.p[0] == pytest.approx(-3.0, rel=1e-12) and np.all(down.s < 0)
    assert allocator.allocate(np.array([-3.0]), np.zeros((1, 3)), P).p[0] >= 0


# --------------------------------------------------------------------------- in the simulator
def test_an_unsaturated_flight_is_identical_under_every_allocator():
    base = simulate(SnapController(), Helix(0.5), P)
    assert base.saturation_fraction[0] == 0
    for allocator in ALL[1:]:
        res = simulate(SnapController(), Helix(0.5), P, config=SimConfig(allocator=allocator))
        np.testing.assert_array_equal(res.recording.r, base.recording.r)
        np.testing.assert_array_equal(res.recording.s, base.recording.s)
        assert res.delta[0] == base.delta[0]


def test_allocators_are_selectable_and_change_a_saturated_flight():
    cfg = {a.name: SimConfig(allocator=a, record=False) for a in ALL}
    out = {name: simulate(SnapController(), Helix(1.5), P, config=c) for name, c in cfg.items()}
    assert all(r.saturation_fraction[0] > 0 for r in out.values())
    assert len({float(r.delta[0]) for r in out.values()}) == len(out)


def test_registry_and_bad_input():
    assert set(ALLOCATORS) == {"clamp", "torque-priority", "torque-priority-thrust", "optimal"}
    assert all(a.name == k for k, a in ALLOCATORS.items())
    with pytest.raises(ValueError, match="weights"):
        BoundedLeastSquares((1.0, 0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="weights"):
        BoundedLeastSquares((1.0, 1.0, 1.0))
    with pytest.raises(TypeError, match="weights"):
        BoundedLeastSquares("abcd")
    with pytest.raises(TypeError, match="yaw_over_thrust"):
        TorquePriority(yaw_over_thrust=1)


@pytest.mark.parametrize("allocator", ALL, ids=lambda a: a.name)
def test_non_finite_commands_are_refused(allocator):
    with pytest.raises(ValueError, match="must be finite"):
        allocator.allocate(np.array([np.inf]), np.zeros((1, 3)), P)
    with pytest.raises(ValueError, match="must be finite"):
        allocator.allocate(np.array([P.m * P.g]), np.array([[np.nan, 0.0, 0.0]]), P)
