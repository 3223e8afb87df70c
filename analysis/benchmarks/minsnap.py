"""Minimum-snap solve times (issue 7): the banded sparse KKT path against the CasADi QP path.

Solve time against the number of segments M = 5, 20, 100, 400 (random course, seeded;
end to end: problem set-up, assembly, solve, the result with its residual and cost), for
the closed-form KKT path (``Backend.KKT``) and the CasADi QP path (``Backend.CASADI_QP``,
OSQP, the solver built on every call), both solutions compared in the same run; and the
time of a rotor-feasible solve (CasADi NLP, IPOPT) for 10 segments.

Run: OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.minsnap
"""

from __future__ import annotations

from ._common import best_of, pin_blas, write

pin_blas()

import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

from flatctl.trajectories import Backend, FeasibilityLimits, MinSnapProblem, QPSolver, Waypoints  # noqa: E402
from flatctl.trajectories.minsnap import _kkt_matrix, solve  # noqa: E402

SEGMENTS = (5, 20, 100, 400)


def course(M: int, seed: int = 0) -> Waypoints:
    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.uniform(-1.0, 1.0, (M + 1, 3)), axis=0) + [0.0, 0.0, 2.0]
    psi = np.cumsum(rng.uniform(-0.5, 0.5, M + 1))
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.8, 1.6, M))])
    return Waypoints(pos, psi=psi, times=t)


def zigzag(M: int = 10, T: float = 0.95) -> Waypoints:
    """An aggressive 10-segment zigzag: 2 m forward and 2 m sideways per segment."""
    i = np.arange(M + 1)
    pos = np.stack([2.0 * i, np.where(i % 2 == 1, 1.0, -1.0) * (i > 0) * (i < M), 1.0 + 0.5 * (i % 3)], 1)
    return Waypoints(pos, times=T * i)


def main() -> None:
    rows, data = [], {"kkt_ms": {}, "casadi_qp_ms": {}, "kkt_factor_solve_ms": {}, "agreement": {}}
    for M in SEGMENTS:
        wp = course(M)
        kkt = solve(MinSnapProblem(wp), Backend.KKT)
        qp = solve(MinSnapProblem(wp), Backend.CASADI_QP, QPSolver.OSQP)
        d_cost = abs(qp.cost - kkt.cost) / kkt.cost
        d_coef = float(np.max(np.abs(qp.control_points - kkt.control_points)) / np.max(np.abs(kkt.control_points)))
        t_kkt = best_of(lambda wp=wp: solve(MinSnapProblem(wp), Backend.KKT), repeat=7)
        t_qp = best_of(lambda wp=wp: solve(MinSnapProblem(wp), Backend.CASADI_QP, QPSolver.OSQP), repeat=5)
        pr = MinSnapProblem(wp)
        T = np.array(pr.initial_durations)
        K = [_kkt_matrix(st, T) for st in (pr.structures[0], pr.structures[3])]  # position group, yaw
        t_lu = best_of(lambda K=K: [spla.splu(k, permc_spec="NATURAL", diag_pivot_thresh=1.0) for k in K], repeat=7)
        data["kkt_ms"][str(M)] = t_kkt * 1e3
        data["casadi_qp_ms"][str(M)] = t_qp * 1e3
        data["kkt_factor_solve_ms"][str(M)] = t_lu * 1e3
        data["agreement"][str(M)] = {"cost": d_cost, "coefficients": d_coef}
        rows.append(
            [
                str(M),
                str(4 * M * (pr.degree + 1)),
                f"{t_kkt * 1e3:.2f}",
                f"{t_lu * 1e3:.2f}",
                f"{t_qp * 1e3:.1f}",
                f"{t_qp / t_kkt:.1f}",
                f"{d_cost:.1e}",
                f"{d_coef:.1e}",
            ]
        )
    growth_kkt = data["kkt_ms"]["400"] / data["kkt_ms"]["100"]
    growth_qp = data["casadi_qp_ms"]["400"] / data["casadi_qp_ms"]["100"]
    data["growth_100_to_400"] = {"kkt": growth_kkt, "casadi_qp": growth_qp}

    wp = zigzag()
    limits = FeasibilityLimits()
    free = solve(MinSnapProblem(wp), Backend.KKT)
    from flatctl.trajectories import check_feasibility

    free_check = check_feasibility(free.trajectory, FeasibilityLimits(margin=0.0, heading_margin=0.0))
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        feas = solve(MinSnapProblem(wp, feasibility=limits))
        walls.append(time.perf_counter() - t0)
    data["feasible_10_segments"] = {
        "wall_s": min(walls),
        "iterations": feas.iterations,
        "refinements": feas.refinements,
        "constraint_points": feas.constraint_points,
        "unconstrained_rotor_speeds": [free_check.s_min, free_check.s_max],
        "feasible_rotor_speeds": [feas.feasibility.s_min, feas.feasibility.s_max],
        "dense_check_ok": feas.feasibility.ok,
    }
    notes = [
        "End to end: `solve(MinSnapProblem(waypoints), backend)` for x, y, z and yaw together (degree 7, continuity "
        "up to snap, rest at both ends), best of 7 (KKT) or 5 (CasADi) calls after a warm-up; the CasADi conic solver "
        "(OSQP, polishing on) is built on every call, as a one-off solve would.",
        "KKT factor: the SuperLU factorizations alone (two: x, y, z share one KKT matrix; yaw has its own), in the "
        "banded order (multipliers of waypoint i before the control points of segment i).",
        f"Growth from 100 to 400 segments (linear: 4): KKT x{growth_kkt:.2f}, CasADi QP x{growth_qp:.2f}.",
        "Targets (issue 7, this machine): 100 segments under 5 ms by KKT and under 50 ms by CasADi.",
        f"Rotor-feasible solve, 10 segments (zigzag, 0.95 s per 2.2 m segment; unconstrained rotor speeds "
        f"{free_check.s_min:.0f}..{free_check.s_max:.0f} rad/s, feasible {feas.feasibility.s_min:.0f}.."
        f"{feas.feasibility.s_max:.0f} rad/s, margin 5 %): {min(walls):.2f} s wall (best of 3), "
        f"{feas.iterations} IPOPT iterations, {feas.refinements} refinement(s), {feas.constraint_points} constraint "
        f"points; dense re-check {'passes' if feas.feasibility.ok else 'FAILS'}.",
    ]
    header = [
        "segments M",
        "unknowns",
        "KKT end to end [ms]",
        "KKT factorizations [ms]",
        "CasADi QP end to end [ms]",
        "CasADi / KKT",
        "cost rel. diff",
        "coef. rel. diff",
    ]
    write(
        "minsnap",
        "Minimum-snap solve time",
        "OPENBLAS_NUM_THREADS=1 python -m analysis.benchmarks.minsnap",
        rows,
        header,
        notes,
        data,
    )


if __name__ == "__main__":
    from analysis.benchmarks._common import parse_command_line

    parse_command_line("analysis.benchmarks.minsnap", __doc__)
    main()
