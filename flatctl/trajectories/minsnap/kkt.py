"""The equality-constrained minimum-snap QP in closed form: a sparse, banded KKT system.

With fixed durations, no corridor and no limits, each channel's problem is

    minimize b' H b  subject to  A b = rhs,

whose optimum solves the KKT system ``[2H A'; A 0] [b; lambda] = [0; rhs]``.  The unknowns
are ordered by a key -- multipliers of the rows at waypoint i get 2 i, the control points
of segment j get 2 j + 1 -- so every row couples only neighbouring blocks and the matrix is
banded (bandwidth ~ n + 1 + rows per waypoint); SuperLU factors it in that order
(``permc_spec="NATURAL"``) with partial pivoting, and one step of iterative refinement
follows.  Channels with the same constraint pattern and cost order (usually x, y and z)
share one factorization.

The ordering and the canonical CSC layout of the KKT matrix depend only on the constraint
pattern (:class:`~.constraints.ConstraintPattern`), so they are built once per pattern
(:class:`KKTLayout`) and a solve only fills in the values: the same floats, in the same
places, as building the matrix from its coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..polynomial import falling_factorial
from .constraints import (
    CHANNELS,
    PATTERN_CACHE_MAX_SEGMENTS,
    ChannelConstraints,
    ConstraintPattern,
    InfeasibleProblemError,
    hessian_blocks,
)
from .problem import DurationTerms, MinSnapProblem

__all__ = ["KKTLayout", "kkt_layout", "kkt_matrix", "kkt_order", "solve_kkt"]


@dataclass(frozen=True, eq=False)
class KKTLayout:
    """Banded ordering and canonical CSC layout of the KKT matrix of a constraint pattern.

    Attributes
    ----------
    size : int
        N = M (n+1) + rows.
    pos_x, pos_l : ndarray
        Position of each control point (shape (M (n+1),)) and multiplier (shape (rows,))
        in the banded order.
    order : ndarray, shape (nnz,)
        The matrix's values in canonical CSC order (by column, then row) are
        ``concatenate([2 H.ravel(), a, a])[order]``, where H are the Hessian blocks
        (M, n+1, n+1) and ``a`` A's values in canonical CSR order.
    indptr, indices : ndarray (int32)
        The CSC layout.
    template : scipy.sparse.csc_matrix
        A matrix of that layout (zero values) that :meth:`matrix` copies.
    """

    size: int
    pos_x: np.ndarray
    pos_l: np.ndarray
    order: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    template: sp.csc_matrix

    def matrix(self, values: np.ndarray) -> sp.csc_matrix:
        """The KKT matrix with ``values`` in canonical CSC order.

        A shallow copy of :attr:`template` with its own ``data``: the layout arrays are
        shared (read-only), and scipy's constructor checks (a tenth of a small solve) are
        not repeated.
        """
        K = object.__new__(type(self.template))
        K.__dict__.update(self.template.__dict__)
        K.data = values
        return K


def kkt_order(pattern: ConstraintPattern) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the variables and multipliers in the banded KKT ordering (see the module docstring)."""
    nc = pattern.n + 1
    key = np.concatenate([2 * (np.arange(pattern.n_vars) // nc) + 1, 2 * pattern.node])
    perm = np.argsort(key, kind="stable")  # perm[new] = old
    pos = np.empty_like(perm)
    pos[perm] = np.arange(perm.shape[0])  # pos[old] = new
    return pos[: pattern.n_vars], pos[pattern.n_vars :]


def _build_layout(pattern: ConstraintPattern) -> KKTLayout:
    nc = pattern.n + 1
    M = pattern.M
    pos_x, pos_l = kkt_order(pattern)
    ii, jj = np.meshgrid(np.arange(nc), np.arange(nc), indexing="ij")
    rows_h = (np.arange(M)[:, None, None] * nc + ii).reshape(-1)
    cols_h = (np.arange(M)[:, None, None] * nc + jj).reshape(-1)
    a_row = np.repeat(np.arange(pattern.n_rows), np.diff(pattern.csr_indptr))
    a_col = pattern.csr_indices
    r = np.concatenate([pos_x[rows_h], pos_l[a_row], pos_x[a_col]])
    c = np.concatenate([pos_x[cols_h], pos_x[a_col], pos_l[a_row]])
    N = pattern.n_vars + pattern.n_rows
    order = np.lexsort((r, c))
    indptr = np.zeros(N + 1, dtype=np.int32)
    np.cumsum(np.bincount(c, minlength=N), out=indptr[1:])
    indices = r[order].astype(np.int32)
    if np.any((np.diff(indices) <= 0) & (np.diff(c[order]) == 0)):  # pragma: no cover - a pattern bug
        raise AssertionError("KKT layout: two entries share a position")
    for a in (pos_x, pos_l, order, indptr, indices):
        a.setflags(write=False)
    template = sp.csc_matrix((np.zeros(indices.shape[0]), indices, indptr), shape=(N, N), copy=False)
    template.has_sorted_indices = True
    template.has_canonical_format = True
    return KKTLayout(size=N, pos_x=pos_x, pos_l=pos_l, order=order, indptr=indptr, indices=indices, template=template)


def kkt_layout(pattern: ConstraintPattern) -> KKTLayout:
    """The :class:`KKTLayout` of a pattern: built once and kept with a cached pattern, built per call for a
    course longer than :data:`~.constraints.PATTERN_CACHE_MAX_SEGMENTS` (whose result should not carry it)."""
    if pattern.M > PATTERN_CACHE_MAX_SEGMENTS:
        return _build_layout(pattern)
    return pattern.derived("kkt-layout", lambda: _build_layout(pattern))


def _kkt_matrix(n: int, k: int, layout: KKTLayout, H: np.ndarray, a: np.ndarray, t_ref: float):
    """The KKT matrix from the unweighted Hessian blocks H, A's values a (CSR order) and the scale t_ref."""
    # Hessian scaled by its geometric-mean segment (same minimizer)
    Hb = H * (t_ref ** (2 * k - 1) / falling_factorial(n, k) ** 2)
    v = np.concatenate([2.0 * Hb.reshape(-1), a, a])
    return layout.matrix(v[layout.order])


def kkt_matrix(st: ChannelConstraints, T: np.ndarray) -> sp.csc_matrix:
    """The KKT matrix of a channel at durations T, in the banded order (canonical CSC).

    The Hessian is scaled by its geometric-mean segment, ``T_ref^(2k-1) / (n!/(n-k)!)^2``
    (same minimizer, entries of order one).
    """
    T = np.asarray(T, dtype=float)
    t_ref = float(np.exp(np.mean(np.log(T))))
    H = hessian_blocks(st.n, st.k, T)
    return _kkt_matrix(st.n, st.k, kkt_layout(st.pattern), H, st.pattern.csr_values(T), t_ref)


def _solve_group(g, g_rhs: np.ndarray, a: np.ndarray, terms: DurationTerms, M: int, nc: int) -> np.ndarray:
    """Control points (M, channels, n+1) of one channel group (its matrices are freed on return)."""
    layout = kkt_layout(g.pattern)
    K = _kkt_matrix(g.pattern.n, g.k, layout, terms.hessian[g.k], a, terms.t_ref)
    q = len(g.channels)
    rhs = np.zeros((layout.size, q))
    rhs[layout.pos_l] = g_rhs.T
    try:
        lu = spla.splu(K, permc_spec="NATURAL", diag_pivot_thresh=1.0)
    except RuntimeError as exc:  # exactly singular
        raise InfeasibleProblemError(
            f"{', '.join(CHANNELS[d] for d in g.channels)}: the equality constraints are inconsistent or the KKT "
            f"system is singular ({exc}); fixed derivatives over-determine the polynomials: raise the degree or "
            "free some derivatives",
            constraint="equality constraints",
        ) from exc
    x = lu.solve(rhs)
    x += lu.solve(rhs - K @ x)  # one step of iterative refinement
    return x[layout.pos_x].reshape(M, nc, q).transpose(0, 2, 1)


def solve_kkt(problem: MinSnapProblem, T: np.ndarray, terms: DurationTerms | None = None) -> tuple[np.ndarray, int]:
    """Control points (M, 4, n+1) of the equality-constrained QP at durations T, and the factorizations used.

    ``terms``: :meth:`~.problem.MinSnapProblem.terms_at` T, when the caller has them.

    Raises
    ------
    InfeasibleProblemError
        A singular KKT system (inconsistent or over-determined equality constraints).
    """
    M, nc = problem.n_segments, problem.degree + 1
    cp = np.empty((M, 4, nc))
    if terms is None:
        terms = problem.terms_at(T)
    groups = problem.channel_groups
    for g, g_rhs, a in zip(groups, terms.group_rhs, terms.group_values, strict=True):
        cp[:, g.index] = _solve_group(g, g_rhs, a, terms, M, nc)
    return cp, len(groups)
