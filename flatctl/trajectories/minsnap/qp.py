"""Minimum snap as a CasADi QP (``casadi.conic``): fixed durations, optionally a corridor.

The four channels form one block-diagonal QP over the variables (channel, segment,
control point); the equality constraints are those of :mod:`.constraints`, and a
:class:`~.problem.Corridor` adds box rows at its sample points.  Each channel's objective
is scaled to a largest entry of 1 (the QP is separable by channel, so the minimizer does
not change), so the solvers' absolute tolerances mean the same for position and yaw.
The solvers ship in the CasADi wheel (:class:`~.problem.QPSolver`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..polynomial import bernstein_derivative_rows
from .constraints import InfeasibleProblemError
from .problem import MinSnapProblem, QPSolver

__all__ = ["QP_OPTIONS", "qp_matrices", "solve_casadi_qp", "to_casadi"]


def to_casadi(A: sp.spmatrix):
    """A scipy sparse matrix as a ``casadi.DM`` of the same sparsity (duplicates summed).

    Parameters
    ----------
    A : scipy.sparse.spmatrix
        Any format and shape; converted to CSC (explicit zeros stay structural nonzeros).

    Returns
    -------
    casadi.DM
        The same shape and values (in the units of ``A``'s entries), CSC sparsity.
    """
    import casadi as ca

    A = sp.csc_matrix(A)
    A.sum_duplicates()
    A.sort_indices()
    # lists, not numpy arrays: SWIG converts a list ~30x faster
    sparsity = ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist())
    return ca.DM(sparsity, A.data)


#: Options of each QP solver (``casadi.conic``), tuned for exact equality constraints.
QP_OPTIONS = {
    # polishing (a reduced KKT solve on the active set) with a small regularization delta and
    # iterative refinement: exact to ~1e-13 here, where the default delta = 1e-6 leaves ~1e-8
    QPSolver.OSQP: {
        "osqp": {
            "eps_abs": 1e-10,
            "eps_rel": 1e-10,
            "polish": True,
            "verbose": False,
            "max_iter": 200000,
            "delta": 1e-10,
            "polish_refine_iter": 30,
        }
    },
    QPSolver.PROXQP: {"proxqp": {"eps_abs": 1e-11, "eps_rel": 0.0, "max_iter": 10000, "backend": "sparse"}},
    QPSolver.QRQP: {"print_iter": False, "print_header": False, "print_info": False},
    QPSolver.QPOASES: {"printLevel": "none", "sparse": True},
}


def qp_matrices(problem: MinSnapProblem, T: np.ndarray):
    """Block-diagonal QP over the four channels; variables (d, j, i): channel, segment, control point.

    The objective is 1/2 x' H x (CasADi's convention) up to a positive factor per channel:
    each channel's Hessian blocks are divided by their largest magnitude (so the channel
    weights drop out; the channels are not coupled).

    Parameters
    ----------
    problem : MinSnapProblem
        The problem: its equality constraints and, when given, its corridor.
    T : ndarray, shape (M,)
        Segment durations [s] (> 0).

    Returns
    -------
    H : scipy.sparse.csc_matrix, shape (4 M (n+1), 4 M (n+1))
        The scaled, block-diagonal Hessian [-].
    A : scipy.sparse.csc_matrix, shape (rows, 4 M (n+1))
        Constraint rows: the equality rows of x, y, z, psi (in that order), then, with a
        corridor, one row per (axis, segment, sample point): the position at the sample.
    lba, uba : ndarray, shape (rows,)
        Lower and upper bounds of ``A x``: equal on the equality rows (their right-hand
        sides, [m] for x, y, z and [rad] for psi), the corridor's box [m] on its rows
        (``-inf``/``inf`` for an open side).
    labels : list of (callable, object)
        Per row ``(fn, arg)``: ``fn(arg)`` describes the row in words (for the error
        message).
    """
    M, nc = problem.n_segments, problem.degree + 1
    nv = M * nc
    ii, jj = np.meshgrid(np.arange(nc), np.arange(nc), indexing="ij")
    base = np.arange(4 * M)[:, None, None] * nc
    # each channel's objective scaled to a largest entry of 1: the QP is block-separable by channel
    # (no constraint couples them), so this leaves the minimizer unchanged, and the solvers'
    # absolute tolerances then mean the same for position and yaw
    blocks = [st.hessian_blocks(T) for st in problem.structures]
    Hv = np.concatenate([(Hb / max(float(np.max(np.abs(Hb))), 1e-300)).reshape(-1) for Hb in blocks])
    H = sp.csc_matrix((Hv, ((base + ii).reshape(-1), (base + jj).reshape(-1))), shape=(4 * nv, 4 * nv))
    rows, cols, vals, lb, ub, labels = [], [], [], [], [], []
    r0 = 0
    for d, st in enumerate(problem.structures):
        rows.append(st.nz_row + r0)
        cols.append(st.nz_col + d * nv)
        vals.append(st.A_values(T))
        rhs = st.b(T)
        lb.append(rhs)
        ub.append(rhs)
        labels.extend((st.label, i) for i in range(st.n_rows))
        r0 += st.n_rows
    if problem.corridor is not None:
        cor = problem.corridor
        s = cor.sample_s
        E0 = bernstein_derivative_rows(problem.degree, 0, s)  # (S, n+1)
        S = s.shape[0]
        r = np.repeat(np.arange(M * S), nc)
        c = (np.repeat(np.arange(M), S)[:, None] * nc + np.arange(nc)).reshape(-1)
        v = np.tile(E0, (M, 1)).reshape(-1)
        for a in range(3):
            rows.append(r + r0)
            cols.append(c + a * nv)
            vals.append(v)
            lb.append(np.repeat(cor.lower[:, a], S))
            ub.append(np.repeat(cor.upper[:, a], S))
            labels.extend((_corridor_label, (cor, j, a, q)) for j in range(M) for q in s)
            r0 += M * S
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, 4 * nv))
    return H, A, np.concatenate(lb), np.concatenate(ub), labels


def _corridor_label(arg) -> str:
    cor, j, a, q = arg
    return f"corridor of segment {j}: {'xyz'[a]} in [{cor.lower[j, a]:g}, {cor.upper[j, a]:g}] m at s = {q:.3g}"


def solve_casadi_qp(problem: MinSnapProblem, T: np.ndarray, qp_solver: QPSolver) -> tuple[np.ndarray, str, int]:
    """Control points, the solver's status and iterations of the QP (:func:`qp_matrices`) at durations T.

    Parameters
    ----------
    problem : MinSnapProblem
        The problem (equality constraints and optional corridor; its time allocation and
        limits are not looked at).
    T : ndarray, shape (M,)
        Segment durations [s] (> 0).
    qp_solver : QPSolver
        The ``casadi.conic`` plugin, with the options of :data:`QP_OPTIONS`.

    Returns
    -------
    control_points : ndarray, shape (M, 4, n+1)
        Bernstein control points of each segment and channel: x, y, z [m], psi [rad].
    status : str
        The solver's return status.
    iterations : int
        Its iteration count (0 when it reports none).

    Raises
    ------
    InfeasibleProblemError
        The solver failed or its solution violates a constraint (named) by more than 1e-6
        (scaled).
    """
    import casadi as ca

    H, A, lba, uba, labels = qp_matrices(problem, T)
    Hc, Ac = to_casadi(H), to_casadi(A)
    opts = {"error_on_fail": False, **QP_OPTIONS[qp_solver]}
    solver = ca.conic("minsnap_qp", qp_solver.value, {"h": Hc.sparsity(), "a": Ac.sparsity()}, opts)
    sol = solver(h=Hc, a=Ac, g=ca.DM.zeros(H.shape[0]), lba=lba, uba=uba)
    stats = solver.stats()
    x = np.array(sol["x"]).reshape(-1)
    status = str(stats.get("return_status", "success" if stats.get("success") else "failed"))
    iters = int(stats.get("iter_count", stats.get("n_iter", 0)) or 0)
    g = A @ x
    viol = np.maximum(lba - g, g - uba)
    scale = 1.0 + np.maximum(np.abs(np.where(np.isfinite(lba), lba, 0)), np.abs(np.where(np.isfinite(uba), uba, 0)))
    i = int(np.argmax(viol / scale))
    if not stats.get("success", False) or not np.all(np.isfinite(x)) or viol[i] > 1e-6 * scale[i]:
        fn, arg = labels[i]
        label = fn(arg)
        raise InfeasibleProblemError(
            f"the QP is infeasible or was not solved ({qp_solver.value}: {status}); most violated constraint: "
            f"{label} (by {viol[i]:.3g})",
            constraint=label,
            violation=float(viol[i]),
        )
    M, nc = problem.n_segments, problem.degree + 1
    cp = x.reshape(4, M, nc).transpose(1, 0, 2).copy()
    return cp, status, iters
