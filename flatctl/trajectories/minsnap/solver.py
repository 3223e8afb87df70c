"""Solve a minimum-snap problem: pick the solver path, run it, package the result."""

from __future__ import annotations

import time

import numpy as np

from ..feasibility import check_feasibility
from ..polynomial import PiecewisePolynomial, PolynomialTrajectory
from ..waypoints import Waypoints
from .kkt import solve_kkt
from .problem import Backend, DurationTerms, MinSnapProblem, MinSnapResult, QPSolver, costs, equality_residual
from .qp import solve_casadi_qp

__all__ = ["make_result", "minimum_snap", "solve"]


def make_result(
    problem: MinSnapProblem,
    cp: np.ndarray,
    T: np.ndarray,
    backend: Backend,
    solver: str,
    status: str,
    iterations: int,
    wall: float,
    refinements: int = 0,
    points: int = 0,
    feasibility=None,
    terms: DurationTerms | None = None,
) -> MinSnapResult:
    """The :class:`MinSnapResult` of control points at durations T (checks the equalities).

    The trajectory's breakpoints start at the problem's start time (the first waypoint's
    time, 0 without times); its cost and equality residual are computed here, and so is
    the dense feasibility check when the problem has limits and none is given.

    Parameters
    ----------
    problem : MinSnapProblem
        The problem solved.
    cp : ndarray, shape (M, 4, n+1)
        Bernstein control points of each segment and channel: x, y, z [m], psi [rad]
        (the result keeps the trajectory's own read-only copy).
    T : array_like, shape (M,)
        Segment durations [s] of the solution.
    backend : Backend
        The backend that solved it.
    solver : str
        The solver's name ("scipy splu (banded KKT)", a ``casadi.conic`` plugin, "ipopt").
    status : str
        The solver's status.
    iterations : int
        Solver iterations (0 for the closed form).
    wall : float
        Solve time [s].
    refinements : int
        Feasibility re-solves (default 0).
    points : int
        Feasibility constraint points of the final solve (default 0).
    feasibility : FeasibilityCheck or None
        The solver's dense re-check of the limits; None: checked here if the problem has
        limits.
    terms : DurationTerms or None
        :meth:`MinSnapProblem.terms_at` T, when the caller has them (None: computed here).

    Returns
    -------
    MinSnapResult
        With ``cost = cost_position + yaw_weight * cost_yaw`` and the equality residual.

    Raises
    ------
    InfeasibleProblemError
        The equality constraints do not hold at the solution (see :func:`~.problem.equality_residual`).
    """
    T = np.asarray(T, dtype=float)
    t = np.empty(T.shape[0] + 1)
    t[0] = 0.0
    np.cumsum(T, out=t[1:])
    t += problem.start_time  # the breakpoints start + [0, T_0, T_0 + T_1, ...]
    traj = PolynomialTrajectory(PiecewisePolynomial(t, cp))
    cp = traj.polynomial.control_points  # the trajectory's own read-only copy: the same floats
    if terms is None:
        terms = problem.terms_at(T)
    res = equality_residual(problem, cp, T, terms=terms)
    Jp, Jy = costs(problem, cp, T, terms)
    if problem.feasibility is not None and feasibility is None:
        feasibility = check_feasibility(traj, problem.feasibility)
    T = np.array(T)
    T.setflags(write=False)
    return MinSnapResult(
        trajectory=traj,
        control_points=cp,
        durations=T,
        cost=Jp + problem.yaw_weight * Jy,
        cost_position=Jp,
        cost_yaw=Jy,
        backend=backend,
        solver=solver,
        status=status,
        iterations=iterations,
        refinements=refinements,
        constraint_points=points,
        feasibility=feasibility,
        kkt_residual=res,
        wall_time=wall,
        problem=problem,
    )


def solve(
    problem: MinSnapProblem, backend: Backend = Backend.AUTO, qp_solver: QPSolver = QPSolver.OSQP
) -> MinSnapResult:
    """Solve a minimum-snap problem.

    Parameters
    ----------
    problem : MinSnapProblem
    backend : Backend
        AUTO: KKT for the equality-constrained QP (fixed times, no corridor, no limits),
        CASADI_QP with a corridor, CASADI_NLP with limits or time allocation.
    qp_solver : QPSolver
        The CasADi QP solver (CASADI_QP only).

    Returns
    -------
    MinSnapResult

    Raises
    ------
    InfeasibleProblemError
        Naming the constraint that cannot be met.
    ValueError
        A backend that cannot solve this problem (e.g. KKT with a corridor).
    """
    if not isinstance(problem, MinSnapProblem):
        raise TypeError(f"solve needs a MinSnapProblem, got {type(problem).__name__}")
    if not isinstance(backend, Backend):
        raise TypeError(f"backend must be a Backend, got {backend!r}")
    if not isinstance(qp_solver, QPSolver):
        raise TypeError(f"qp_solver must be a QPSolver, got {qp_solver!r}")
    nonlinear = problem.feasibility is not None or problem.time_allocation.optimizes_times
    if backend is Backend.AUTO:
        backend = Backend.CASADI_NLP if nonlinear else (Backend.CASADI_QP if problem.corridor else Backend.KKT)
    if backend is Backend.KKT and (nonlinear or problem.corridor is not None):
        raise ValueError(
            "Backend.KKT solves only the equality-constrained QP (fixed times, no corridor, no feasibility limits); "
            "use Backend.CASADI_QP for corridors or Backend.CASADI_NLP for limits and time allocation"
        )
    if backend is Backend.CASADI_QP and nonlinear:
        raise ValueError("Backend.CASADI_QP needs fixed times and no feasibility limits; use Backend.CASADI_NLP")
    T = problem.initial_durations  # read-only; the solvers and the result copy what they keep
    t0 = time.perf_counter()
    if backend is Backend.KKT:
        terms = problem.terms_at(T)
        cp, _ = solve_kkt(problem, T, terms)
        wall = time.perf_counter() - t0
        return make_result(problem, cp, T, backend, "scipy splu (banded KKT)", "solved", 0, wall, terms=terms)
    if backend is Backend.CASADI_QP:
        cp, status, iters = solve_casadi_qp(problem, T, qp_solver)
        return make_result(problem, cp, T, backend, qp_solver.value, status, iters, time.perf_counter() - t0)
    from .nlp import solve_nlp  # CasADi, imported when a nonlinear problem is solved

    out = solve_nlp(problem, T)
    return make_result(
        problem,
        out.control_points,
        out.durations,
        backend,
        "ipopt",
        out.status,
        out.iterations,
        time.perf_counter() - t0,
        out.refinements,
        out.points,
        out.feasibility,
    )


def minimum_snap(
    waypoints: Waypoints,
    durations=None,
    *,
    backend: Backend = Backend.AUTO,
    qp_solver: QPSolver = QPSolver.OSQP,
    **options,
) -> MinSnapResult:
    """Minimum-snap trajectory through ``waypoints``: ``solve(MinSnapProblem(waypoints, durations, **options))``.

    Parameters
    ----------
    waypoints : Waypoints
        The course.
    durations : array_like, shape (M,), or None
        Segment durations [s] (initial guess when they are optimized); None: the
        waypoint times (see :class:`MinSnapProblem`).
    backend : Backend
        How to solve it (default AUTO; see :func:`solve`).
    qp_solver : QPSolver
        The CasADi QP solver (CASADI_QP only; default OSQP).
    **options
        The other :class:`MinSnapProblem` fields (degree, continuity, yaw_cost,
        yaw_weight, time_allocation, corridor, feasibility).

    Returns
    -------
    MinSnapResult
        The solution: trajectory, control points, durations, costs and solver report.

    Raises
    ------
    InfeasibleProblemError
        Naming the constraint that cannot be met.
    ValueError
        An option out of its range, or a backend that cannot solve this problem.
    TypeError
        An option of the wrong type, or an unknown option.

    Examples
    --------
    >>> import numpy as np
    >>> from flatctl.trajectories import Waypoints, minimum_snap
    >>> wp = Waypoints(np.array([[0, 0, 1], [1, 0, 1], [1, 1, 1.5]]), times=np.array([0, 1.5, 3.0]))
    >>> traj = minimum_snap(wp).trajectory
    >>> traj.flat_output(np.array([0.0, 1.5])).r.round(6).tolist()
    [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]
    """
    return solve(MinSnapProblem(waypoints, durations, **options), backend, qp_solver)
