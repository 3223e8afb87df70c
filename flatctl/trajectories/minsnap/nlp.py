"""The nonlinear minimum-snap problems as a CasADi NLP (IPOPT).

Decision variables: the Bernstein control points b of every segment and channel, and,
when the times are optimized, the duration scale factors tau_j (T_j = T0_j tau_j, so
the variables stay of order one).  The equality constraints are those of the QP
(:class:`~.constraints.ChannelConstraints`) with the durations symbolic:

    fix rows         E[end, r] b_seg - value T_seg^r / (n!/(n-r)!) = 0
    continuity rows  (T0_R/T0_L)^(r/2) tau_R^r E[1, r] b_L - (T0_L/T0_R)^(r/2) tau_L^r E[0, r] b_R = 0

(the polynomial form of "derivative r equal on both sides", scaled to equal the QP's
rows at tau = 1).  The rotor-feasibility constraints evaluate the generated
flat-output map on CasADi SX vectors (one entry per constraint point): from the
acceleration, jerk and snap of x, y, z and psi, psi', psi'' at each point to the
signed squared rotor speeds u_i (scaled by s_ref^2), thrust, tilt cosine and body rates.

After a solve with limits, the trajectory is re-checked on a dense grid; the worst
point of every segment that violates the (margined) limits becomes a new constraint
point and the NLP is solved again from the last solution, up to
``FeasibilityLimits.max_refinements`` times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from ... import kernels
from ..feasibility import FeasibilityCheck, check_feasibility, violations
from ..polynomial import PiecewisePolynomial, PolynomialTrajectory, bernstein_derivative_rows, cost_matrix
from ..polynomial import falling_factorial as ff
from .constraints import ChannelConstraints, InfeasibleProblemError
from .kkt import solve_kkt
from .problem import FixedTimes, FixedTotalTime, MinimumTime, MinSnapProblem, SnapTimeTradeoff, costs
from .qp import to_casadi

__all__ = ["NLPOutcome", "solve_nlp"]

_IPOPT_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True, eq=False)
class NLPOutcome:
    """What :func:`solve_nlp` found (the solver turns it into a :class:`~.problem.MinSnapResult`).

    Attributes
    ----------
    control_points : ndarray, shape (M, 4, n+1)
        Bernstein control points of each segment and channel: x, y, z [m], psi [rad].
    durations : ndarray, shape (M,)
        Segment durations [s].
    status : str
        IPOPT's return status.
    iterations : int
        IPOPT iterations, summed over the solves.
    refinements : int
        Re-solves after adding constraint points (and minimum-time phase-2 tries).
    points : int
        Feasibility constraint points in the final solve.
    feasibility : FeasibilityCheck or None
        The dense re-check of the final solution (None without limits).
    """

    control_points: np.ndarray
    durations: np.ndarray
    status: str
    iterations: int
    refinements: int
    points: int
    feasibility: FeasibilityCheck | None


def _side_matrices(st: ChannelConstraints):
    out = []
    for side in (0, 1, 2):
        m = st.nz_side == side
        out.append(sp.csc_matrix((st.nz_val[m], (st.nz_row[m], st.nz_col[m])), shape=(st.n_rows, st.n_vars)))
    return out


def _sample_matrix(n: int, M: int, seg: np.ndarray, s: np.ndarray, r: int) -> sp.csc_matrix:
    """Rows (K, M (n+1)): (n-r)!/n! d^r p/ds^r at (seg_i, s_i)."""
    nc = n + 1
    E = bernstein_derivative_rows(n, r, s)
    rows = np.repeat(np.arange(s.shape[0]), nc)
    cols = (seg[:, None] * nc + np.arange(nc)).reshape(-1)
    return sp.csc_matrix((E.reshape(-1), (rows, cols)), shape=(s.shape[0], M * nc))


def initial_points(problem: MinSnapProblem) -> tuple[np.ndarray, np.ndarray]:
    """Constraint points (segment, s): N Chebyshev-Lobatto points per segment, the shared ends once.

    s_k = (1 - cos(pi k / N)) / 2, k = 0..N-1 in every segment, and s = 1 at the last one:
    denser near the segment ends, where a polynomial moves most between equispaced points.
    """
    N = problem.feasibility.samples_per_segment
    M = problem.n_segments
    cheb = 0.5 * (1.0 - np.cos(np.pi * np.arange(N) / N))
    seg = np.concatenate([np.repeat(np.arange(M), N), [M - 1]])
    s = np.concatenate([np.tile(cheb, M), [1.0]])
    return seg, s


# Lifted flat quantities per constraint point: (channel, derivative order)
_LIFTED = ((0, 2), (1, 2), (2, 2), (0, 3), (1, 3), (2, 3), (0, 4), (1, 4), (2, 4), (3, 0), (3, 1), (3, 2))


class _Block:
    """A run of constraint rows of one kind (for naming the most violated one)."""

    def __init__(self, kind: str, start: int, size: int, info=None) -> None:
        self.kind, self.start, self.size, self.info = kind, start, size, info


class _NLP:
    """One CasADi NLP (MX graph, IPOPT) for a problem and a set of constraint points.

    Variables x = [b (4 M (n+1)), tau (M, when the times are free), w (12 K, with limits)]:
    w are the lifted normalized derivatives ``(n-r)!/n! d^r p/ds^r`` of ``_LIFTED`` at the K
    constraint points, tied to b by linear equalities, so the flat-output map (a mapped
    per-point SX function) sees 12 inputs and the segment duration only: the Hessian is
    block-sparse and cheap to build.
    """

    def __init__(self, problem: MinSnapProblem, T0: np.ndarray, J0: float, points) -> None:
        import casadi as ca

        self.problem = problem
        self.T0 = T0
        ta = problem.time_allocation
        self.free_times = not isinstance(ta, FixedTimes)
        M, n = problem.n_segments, problem.degree
        nc = n + 1
        nv = M * nc
        self.nv = nv
        lim = problem.feasibility
        self.points = 0 if lim is None else int(points[1].shape[0])
        K = self.points
        nx = 4 * nv + (M if self.free_times else 0) + 12 * K
        x = ca.MX.sym("x", nx)
        b = x[: 4 * nv]
        tau = x[4 * nv : 4 * nv + M] if self.free_times else ca.DM.ones(M)
        T = ca.DM(T0) * tau
        bd = [b[d * nv : (d + 1) * nv] for d in range(4)]
        g, lbg, ubg = [], [], []
        self.blocks: list[_Block] = []
        row = 0

        def add(expr, lo, hi, kind, info=None):
            nonlocal row
            size = int(lo.shape[0])
            g.append(expr)
            lbg.append(lo)
            ubg.append(hi)
            self.blocks.append(_Block(kind, row, size, info))
            row += size

        # equality constraints of the QP, durations symbolic
        for d, st in enumerate(problem.structures):
            Af, AL, AR = (to_casadi(A) for A in _side_matrices(st))
            ci = st.is_cont
            r = st.order.astype(float)
            seg = st.seg
            expr = ca.mtimes(Af, bd[d])
            if self.free_times:
                cL = np.zeros(st.n_rows)
                cR = np.zeros(st.n_rows)
                cL[ci] = (T0[seg[ci] + 1] / T0[seg[ci]]) ** (0.5 * r[ci])
                cR[ci] = (T0[seg[ci]] / T0[seg[ci] + 1]) ** (0.5 * r[ci])
                fac = st.factorials[st.order]
                rhs = np.where(ci, 0.0, st.value * T0[seg] ** r / fac)
                rv = ca.DM(r)
                tau_seg = _take(tau, seg) ** rv
                tau_right = _take(tau, np.minimum(seg + 1, M - 1)) ** rv
                expr = (
                    expr
                    + ca.DM(cL) * tau_right * ca.mtimes(AL, bd[d])
                    - ca.DM(cR) * tau_seg * ca.mtimes(AR, bd[d])
                    - ca.DM(rhs) * tau_seg
                )
                add(expr, np.zeros(st.n_rows), np.zeros(st.n_rows), "eq", st)
            else:
                aL, aR = st.row_factors(T0)
                expr = expr + ca.DM(aL) * ca.mtimes(AL, bd[d]) - ca.DM(aR) * ca.mtimes(AR, bd[d])
                rhs = st.b(T0)
                add(expr, rhs, rhs, "eq", st)
        if isinstance(ta, FixedTotalTime):
            total = float(np.sum(T0))
            add(ca.sum1(T) / total, np.ones(1), np.ones(1), "total", total)
        # corridor
        if problem.corridor is not None:
            cor = problem.corridor
            S = cor.sample_s
            seg = np.repeat(np.arange(M), S.shape[0])
            E0 = to_casadi(_sample_matrix(n, M, seg, np.tile(S, M), 0))
            for a in range(3):
                add(
                    ca.mtimes(E0, bd[a]),
                    np.repeat(cor.lower[:, a], S.shape[0]),
                    np.repeat(cor.upper[:, a], S.shape[0]),
                    "corridor",
                    (seg, np.tile(S, M), a),
                )
        # rotor feasibility at the constraint points
        self.point_seg = self.point_s = None
        if lim is not None:
            seg, s = points
            self.point_seg, self.point_s = seg, s
            w = x[nx - 12 * K :]
            L = _lift_matrix(n, M, seg, s)
            add(w - ca.mtimes(to_casadi(L), b), np.zeros(12 * K), np.zeros(12 * K), "lift")
            F, lo, hi, names = _point_function(lim, n)
            out = F.map(K)(ca.reshape(w, 12, K), _take(T, seg).T)  # (C, K)
            C = len(names)
            add(ca.vec(out), np.tile(lo, K), np.tile(hi, K), "limits", names)
            self.L = L
            self.n_limits = C
        # cost
        J = 0
        for d, st in enumerate(problem.structures):
            Q = ca.DM(cost_matrix(n, st.k))
            B = ca.reshape(bd[d], nc, M)
            q = ca.sum1(B * ca.mtimes(Q, B))  # (1, M)
            J = J + st.weight * float(ff(n, st.k)) ** 2 * ca.mtimes(q, T ** (1 - 2 * st.k))
        J0 = J0 if J0 > 0 else 1.0
        if isinstance(ta, SnapTimeTradeoff):
            f = (J + ta.rho * ca.sum1(T)) / (J0 + ta.rho * float(np.sum(T0)))
        elif isinstance(ta, MinimumTime):
            f = ca.sum1(T) / float(np.sum(T0)) + ta.regularization * J / J0
        else:
            f = J / J0
        self.g_all = ca.vertcat(*g)
        self.lbg = np.concatenate(lbg)
        self.ubg = np.concatenate(ubg)
        self.x = x
        self.g_fun = ca.Function("g", [x], [self.g_all])
        lbx = np.full(nx, -np.inf)
        ubx = np.full(nx, np.inf)
        if self.free_times:
            lbx[4 * nv : 4 * nv + M] = ta.min_duration / T0
            ubx[4 * nv : 4 * nv + M] = ta.max_factor
        self.lbx, self.ubx = lbx, ubx
        opts = {
            "print_time": False,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "tol": 1e-10,
                "acceptable_tol": 1e-7,
                "max_iter": 3000,
                "constr_viol_tol": 1e-9,
                "mu_strategy": "adaptive",
            },
        }
        self.solver = ca.nlpsol("minsnap_nlp", "ipopt", {"x": x, "f": f, "g": self.g_all}, opts)

    def initial(self, cp: np.ndarray, T: np.ndarray) -> np.ndarray:
        """x from control points (M, 4, n+1) and durations (lifted variables consistent)."""
        b = cp.transpose(1, 0, 2).reshape(-1)
        parts = [b]
        if self.free_times:
            parts.append(T / self.T0)
        if self.points:
            parts.append(self.L @ b)
        return np.concatenate(parts)

    def solve(self, x0: np.ndarray):
        x0 = np.clip(x0, self.lbx, self.ubx)
        sol = self.solver(x0=x0, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        stats = self.solver.stats()
        return np.array(sol["x"]).reshape(-1), str(stats["return_status"]), int(stats.get("iter_count", 0))

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        M, nc = self.problem.n_segments, self.problem.degree + 1
        cp = x[: 4 * self.nv].reshape(4, M, nc).transpose(1, 0, 2).copy()
        T = self.T0 * x[4 * self.nv : 4 * self.nv + M] if self.free_times else np.array(self.T0)
        return cp, T

    def most_violated(self, x: np.ndarray) -> tuple[str, float]:
        """The most violated constraint at x, described in its own units.

        Only the limits and the corridor can make these problems infeasible (the equality
        constraints always have a solution, and the duration bounds are checked up front), so
        a violated limit or corridor row is named first even if the solver's last iterate
        violates another row more.
        """
        gv = np.array(self.g_fun(x)).reshape(-1)
        viol = np.maximum(self.lbg - gv, gv - self.ubg)
        viol = np.where(np.isnan(viol), np.inf, viol)
        M = self.problem.n_segments
        tv = np.maximum(self.lbx - x, x - self.ubx)[4 * self.nv : 4 * self.nv + M] if self.free_times else np.zeros(0)
        inequality = np.zeros(viol.shape[0], dtype=bool)
        for blk in self.blocks:
            if blk.kind in ("limits", "corridor"):
                inequality[blk.start : blk.start + blk.size] = True
        if np.any(inequality & (viol > 1e-6)):
            viol = np.where(inequality, viol, -np.inf)
            tv = np.zeros(0)
        i = int(np.argmax(viol))
        cp, T = self.split(x)
        t_nodes = self.problem.start_time + np.concatenate([[0.0], np.cumsum(T)])
        if tv.size and tv.max() > viol[i]:
            j = int(np.argmax(tv))
            ta = self.problem.time_allocation
            return (
                f"duration of segment {j} in [{ta.min_duration:g}, {ta.max_factor * self.T0[j]:g}] s "
                f"(T = {T[j]:.4g} s)",
                float(tv[j]),
            )
        blk = next(b for b in self.blocks if b.start <= i < b.start + b.size)
        off = i - blk.start
        if blk.kind == "eq":
            return f"{blk.info.label(off)} (residual {gv[i] - self.lbg[i]:.3g}, scaled)", float(viol[i])
        if blk.kind == "total":
            return f"total time = {blk.info:g} s", float(viol[i])
        if blk.kind == "lift":
            return "internal consistency of the lifted derivatives", float(viol[i])
        if blk.kind == "corridor":
            seg, S, a = blk.info
            j = int(seg[off])
            cor = self.problem.corridor
            t = t_nodes[j] + S[off] * T[j]
            return (
                f"corridor of segment {j}: {'xyz'[a]} = {gv[i]:.4g} m outside [{cor.lower[j, a]:g}, "
                f"{cor.upper[j, a]:g}] m at t = {t:.4g} s",
                float(viol[i]),
            )
        names = blk.info
        c, k = off % len(names), off // len(names)
        seg_k = int(self.point_seg[k])
        t = t_nodes[seg_k] + float(self.point_s[k]) * T[seg_k]
        where = f"at t = {t:.4g} s (segment {seg_k}, waypoint {seg_k} -> {seg_k + 1})"
        return _describe_limit(self.problem.feasibility, names[c], gv[i]) + " " + where, float(viol[i])


def _take(v, idx: np.ndarray):
    """v[idx] as a column (CasADi returns a row when v is 1 x 1)."""
    import casadi as ca

    return ca.reshape(v[idx.tolist()], idx.shape[0], 1)


def _lift_matrix(n: int, M: int, seg: np.ndarray, s: np.ndarray) -> sp.csr_matrix:
    """L (12 K, 4 M (n+1)) with w = L b: row q + 12 k is quantity q of _LIFTED at point k."""
    nc = n + 1
    nv = M * nc
    K = s.shape[0]
    rows, cols, vals = [], [], []
    for q, (d, r) in enumerate(_LIFTED):
        E = bernstein_derivative_rows(n, r, s)  # (K, nc)
        rows.append(np.repeat(q + 12 * np.arange(K), nc))
        cols.append((d * nv + seg[:, None] * nc + np.arange(nc)).reshape(-1))
        vals.append(E.reshape(-1))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(12 * K, 4 * nv))


def _point_function(lim, n: int):
    """Per-point SX function (w (12), T) -> scaled limit quantities, with their bounds and names."""
    import casadi as ca

    P = lim.params
    w = ca.SX.sym("w", 12)
    T = ca.SX.sym("T")
    fac = [float(ff(n, r)) for r in range(5)]
    val = [fac[r] * w[q] / T**r for q, (_, r) in enumerate(_LIFTED)]
    fmap = kernels.get("flat_output_map", kernels.casadi_namespace())
    out = fmap(*val, P.m, P.g, P.J_x, P.J_y, P.J_z, P.k_F, P.k_M, P.L)
    uref = lim.speed_reference**2
    ulo, uhi = lim.u_bounds
    exprs, lo, hi, names = [], [], [], []
    for i in range(4):
        exprs.append(out[21 + i] / uref)
        lo.append(ulo / uref)
        hi.append(uhi / uref)
        names.append(("rotor", i))
    mg = P.hover_thrust
    tmin, tmax = lim.effective_thrust_min, lim.thrust_max
    if tmin is not None or tmax is not None:
        exprs.append(out[9] / mg)
        lo.append(-np.inf if tmin is None else tmin / mg)
        hi.append(np.inf if tmax is None else tmax / mg)
        names.append(("thrust", None))
    if lim.tilt_max is not None:
        exprs.append(out[8])
        lo.append(math.cos(lim.tilt_max))
        hi.append(np.inf)
        names.append(("tilt", None))
    if lim.body_rate_max is not None:
        for a in range(3):
            exprs.append(out[12 + a] / lim.body_rate_max)
            lo.append(-1.0)
            hi.append(1.0)
            names.append(("rate", a))
    if lim.heading_margin > 0:
        exprs.append(out[26])
        lo.append(lim.heading_margin)
        hi.append(np.inf)
        names.append(("heading", None))
    F = ca.Function("limits", [w, T], [ca.vertcat(*exprs)])
    return F, np.array(lo), np.array(hi), names


def _describe_limit(lim, name, value: float) -> str:
    kind, i = name
    if kind == "rotor":
        u = value * lim.speed_reference**2
        speed = math.copysign(math.sqrt(abs(u)), u)
        lo, hi = lim.speed_bounds
        side = f">= {lo:.4g}" if speed < lo else f"<= {hi:.4g}"
        return f"rotor {i + 1} speed {side} rad/s (it needs {speed:.4g} rad/s)"
    if kind == "thrust":
        tmin = lim.effective_thrust_min
        return (
            f"thrust in [{tmin or 0:.4g}, {lim.thrust_max or math.inf:.4g}] N "
            f"(it needs {value * lim.params.hover_thrust:.4g} N)"
        )
    if kind == "tilt":
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, value))))
        return f"tilt <= {math.degrees(lim.tilt_max):.4g} deg (it needs {tilt:.4g} deg)"
    if kind == "heading":
        return (
            f"|(k x h) x k_B| >= {lim.heading_margin:g}, the distance from the singularity of eq. (i_b) "
            f"(it reaches {value:.3g}: the thrust axis turns towards k x h)"
        )
    return f"|omega_{'xyz'[i]}| <= {lim.body_rate_max:.4g} rad/s (it needs {value * lim.body_rate_max:.4g} rad/s)"


def _refine(problem: MinSnapProblem, check: FeasibilityCheck, points, T: np.ndarray):
    """Add every local maximum of the dense-grid violation that exceeds the tolerance."""
    lim = problem.feasibility
    V, _ = violations(lim, check.s, check.p, check.tilt, check.omega, check.norm_kxk)
    v = np.max(np.where(np.isfinite(V), V, np.inf), axis=1)
    t_nodes = problem.start_time + np.concatenate([[0.0], np.cumsum(T)])
    seg_of = np.clip(np.searchsorted(t_nodes, check.t, side="right") - 1, 0, problem.n_segments - 1)
    left = np.concatenate([[-np.inf], v[:-1]])
    right = np.concatenate([v[1:], [-np.inf]])
    peaks = np.flatnonzero((v > lim.tolerance) & (v >= left) & (v >= right))
    seg = np.concatenate([points[0], seg_of[peaks]]).astype(np.intp)
    s = np.concatenate([points[1], np.clip((check.t[peaks] - t_nodes[seg_of[peaks]]) / T[seg_of[peaks]], 0, 1)])
    return (seg, s), int(peaks.shape[0])


def _kind(problem: MinSnapProblem) -> str:
    ta = problem.time_allocation
    what = {
        FixedTimes: "with fixed segment times",
        FixedTotalTime: "with the total time fixed",
        SnapTimeTradeoff: "trading snap against time",
        MinimumTime: "in minimum time",
    }[type(ta)]
    return f"minimum-snap NLP {what}"


def _hint(problem: MinSnapProblem, label: str) -> str:
    if problem.feasibility is None:
        return ""
    if isinstance(problem.time_allocation, (FixedTimes, FixedTotalTime)) and (
        "rotor" in label or "thrust" in label or "tilt" in label or "omega" in label
    ):
        return (
            "; the course may be too fast for the vehicle in this time: lengthen the segment times, or let "
            "the total time grow (MinimumTime / --min-time, SnapTimeTradeoff / --rho)"
        )
    return ""


def solve_nlp(problem: MinSnapProblem, T0: np.ndarray) -> NLPOutcome:
    """Solve ``problem`` (times optimized and/or feasibility limits), starting from the KKT solution at T0.

    With limits, the solution is re-checked on a dense grid and the NLP re-solved with the
    violating points added, up to ``FeasibilityLimits.max_refinements`` times; the outcome's
    ``feasibility`` says whether the last solution passes.  :class:`~.problem.MinimumTime`
    runs its two phases (see there) and returns the first phase-2 solution that passes.

    Parameters
    ----------
    problem : MinSnapProblem
        A problem with optimized times, feasibility limits, or both (a corridor is kept).
    T0 : ndarray, shape (M,)
        Initial segment durations [s] (> 0): the initial guess (with the KKT solution
        there), the scale of the duration variables (T_j = T0_j tau_j) and, for
        :class:`~.problem.FixedTotalTime`, the total kept (their sum).

    Returns
    -------
    NLPOutcome
        Control points, durations, IPOPT's status and iterations, refinements, constraint
        points and the dense check.

    Raises
    ------
    InfeasibleProblemError
        IPOPT does not succeed (naming the most violated constraint at its last iterate,
        a limit or the corridor first); the KKT system at T0 is singular; or, for
        :class:`~.problem.MinimumTime`, no phase-2 try meets the limits on the dense grid.
    """
    ta = problem.time_allocation
    if not isinstance(ta, MinimumTime):
        return _solve_one(problem, T0, refine=True)
    # phase 1: shortest total time at the constraint points
    first = _solve_one(problem, T0, refine=False)
    iterations = first.iterations
    last_error = None
    for m in range(1, ta.max_tries + 1):
        total = float(np.sum(first.durations)) * (1.0 + ta.slack) ** m
        T = first.durations * (total / np.sum(first.durations))
        fixed = replace(
            problem,
            durations=T,
            time_allocation=FixedTotalTime(total=None, min_duration=ta.min_duration, max_factor=ta.max_factor),
        )
        try:
            out = _solve_one(fixed, np.array(fixed.initial_durations), refine=True)
        except InfeasibleProblemError as exc:
            last_error = exc
            continue
        iterations += out.iterations
        if out.feasibility is not None and out.feasibility.ok:
            return NLPOutcome(
                out.control_points,
                out.durations,
                out.status,
                iterations,
                out.refinements + m,
                out.points,
                out.feasibility,
            )
    raise InfeasibleProblemError(
        f"the minimum-time problem found a total time of {np.sum(first.durations):.4g} s at its constraint points, "
        f"but no trajectory up to {ta.max_tries} x {100 * ta.slack:g} % longer meets the limits on the dense grid"
        + (f" (last: {last_error})" if last_error else "")
        + "; raise FeasibilityLimits.samples_per_segment or "
        "MinimumTime.slack",
        constraint="feasibility limits between constraint points",
    )


def _solve_one(problem: MinSnapProblem, T0: np.ndarray, refine: bool) -> NLPOutcome:
    terms = problem.terms_at(T0)
    cp0, _ = solve_kkt(problem, T0, terms)
    Jp, Jy = costs(problem, cp0, T0, terms)
    J0 = Jp + problem.yaw_weight * Jy
    points = initial_points(problem) if problem.feasibility is not None else None
    cp, T = cp0, np.array(T0)
    iterations = 0
    refinements = 0
    check = None
    while True:
        nlp = _NLP(problem, T0, J0, points)
        x, status, it = nlp.solve(nlp.initial(cp, T))
        iterations += it
        if status not in _IPOPT_OK:
            label, viol = nlp.most_violated(x)
            if problem.feasibility is not None and not any(
                k in label for k in ("rotor", "thrust", "tilt", "omega", "k x h", "corridor")
            ):
                # the solver's last iterate met the limits by giving up an equality; the limits are the cause
                t = problem.start_time + np.concatenate([[0.0], np.cumsum(T0)])
                free = check_feasibility(PolynomialTrajectory(PiecewisePolynomial(t, cp0)), problem.feasibility)
                if free.violation > 0:
                    label = (
                        f"{free.worst} (the minimum-snap reference without limits breaks it; no trajectory "
                        f"through the waypoints meets the limits in this time, and IPOPT's last iterate "
                        f"gives up {label} instead)"
                    )
                    viol = free.violation
            raise InfeasibleProblemError(
                f"the {_kind(problem)} has no solution (IPOPT: {status}); most violated constraint: {label}"
                f"{_hint(problem, label)}",
                constraint=label,
                violation=viol,
            )
        cp, T = nlp.split(x)
        if problem.feasibility is None:
            break
        t = problem.start_time + np.concatenate([[0.0], np.cumsum(T)])
        check = check_feasibility(PolynomialTrajectory(PiecewisePolynomial(t, cp)), problem.feasibility)
        if not refine or check.ok or refinements >= problem.feasibility.max_refinements:
            break
        points, added = _refine(problem, check, points, T)
        if added == 0:
            break
        refinements += 1
    return NLPOutcome(cp, T, status, iterations, refinements, nlp.points, check)
