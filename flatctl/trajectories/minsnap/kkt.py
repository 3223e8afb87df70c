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

A small course (up to :data:`JOINT_MAX_SEGMENTS` segments) is set-up bound: there the groups'
KKT matrices are factored together as one block-diagonal matrix (:class:`JointKKT`, one
SuperLU call and two triangular solves instead of one and two per group; each group's
right-hand sides in the first columns, zeros in the others).  SuperLU in the natural order
factors a block-diagonal matrix block by block -- no fill, pivot or update crosses a block
-- so the factors, and the solution, are the same floats as the groups' own factorizations
(``tests/test_minsnap.py`` compares them).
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
    ConstraintSet,
    InfeasibleProblemError,
    hessian_blocks,
)
from .problem import DurationTerms, MinSnapProblem

#: Courses of up to this many segments factor all their channel groups as one block-diagonal KKT
#: matrix (:class:`JointKKT`); longer ones one matrix per group (where a group's zero right-hand
#: side columns would cost more than the calls they save).
JOINT_MAX_SEGMENTS = 16

__all__ = [
    "JOINT_MAX_SEGMENTS",
    "JointKKT",
    "KKTLayout",
    "joint_kkt",
    "kkt_layout",
    "kkt_matrix",
    "kkt_order",
    "solve_kkt",
]


@dataclass(frozen=True, eq=False)
class KKTLayout:
    """Banded ordering and canonical CSC layout of the KKT matrix of a constraint pattern.

    Attributes
    ----------
    size : int
        N = M (n+1) + rows.
    pos_x, pos_l : ndarray of int
        Position of each control point (shape (M (n+1),)) and multiplier (shape (rows,))
        in the banded order (:func:`kkt_order`).
    order : ndarray of int, shape (nnz,)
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
    """Positions of the variables and multipliers in the banded KKT ordering (see the module docstring).

    Each unknown gets a key -- the multipliers of the rows at waypoint i 2 i, the control
    points of segment j 2 j + 1 -- and the unknowns are sorted by it (stably: ties keep
    their order).

    Parameters
    ----------
    pattern : ConstraintPattern
        The channel's constraint pattern.

    Returns
    -------
    pos_x : ndarray of int, shape (M (n+1),)
        Position of each control point (segment-major) in the banded order.
    pos_l : ndarray of int, shape (rows,)
        Position of each row's multiplier.
    """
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
    course longer than :data:`~.constraints.PATTERN_CACHE_MAX_SEGMENTS` (whose result should not carry it).

    Parameters
    ----------
    pattern : ConstraintPattern
        The channel's constraint pattern.

    Returns
    -------
    KKTLayout
        Read-only; shared by every channel and problem of the pattern when it is kept.
    """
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
    (same minimizer, entries of order one).  The channel's weight is not applied (one
    channel's minimizer does not depend on it).

    Parameters
    ----------
    st : ChannelConstraints
        The channel's equality constraints and cost order.
    T : array_like, shape (M,)
        Segment durations [s] (> 0).

    Returns
    -------
    scipy.sparse.csc_matrix, shape (N, N)
        ``[2 H_s A'; A 0]`` (H_s the scaled Hessian blocks) in the banded order of
        :func:`kkt_order`, N = M (n+1) + rows; its layout arrays are the
        :class:`KKTLayout`'s (read-only).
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
        lu = _splu(K)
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


@dataclass(frozen=True, eq=False)
class JointKKT:
    """All channel groups of a :class:`~.constraints.ConstraintSet` as one block-diagonal KKT system.

    Block g is group g's KKT matrix in its banded order (:class:`KKTLayout`); its channels'
    right-hand sides are the first columns of the block's rows, the other columns zero.

    Attributes
    ----------
    size : int
        Rows of the joint matrix (the groups' sizes summed).
    width : int
        Right-hand side columns (the most channels of a group).
    ks : tuple of int
        The groups' cost orders, each once: the order of the Hessian blocks in the value source.
    factorials : tuple of int
        (n!/(n-k)!)^2 of each of ``ks`` (the Hessian scale's denominator).
    src : ndarray of int, shape (nnz,)
        The matrix's values in canonical CSC order are
        ``concatenate([2 Hb_k.ravel() for k in ks] + [a])[src]``, Hb_k the scaled Hessian
        blocks (M, n+1, n+1) and ``a`` A's values of all groups (:meth:`~.constraints.ConstraintSet.a_values`).
    rhs_dst : ndarray of int, shape (rows of all channels,)
        Position of each right-hand side (:meth:`~.constraints.ConstraintSet.rhs`) in the
        flattened (size, width) right-hand side.
    cp_src : ndarray of int, shape (M 4 (n+1),)
        Position of each control point (M, 4, n+1) in the flattened (size, width) solution.
    template : scipy.sparse.csc_matrix
        The layout (zero values; see :meth:`KKTLayout.matrix`).
    """

    size: int
    width: int
    ks: tuple[int, ...]
    factorials: tuple[int, ...]
    src: np.ndarray
    rhs_dst: np.ndarray
    cp_src: np.ndarray
    template: sp.csc_matrix

    def matrix(self, values: np.ndarray) -> sp.csc_matrix:
        """The joint KKT matrix with ``values`` in canonical CSC order (a shallow copy of :attr:`template`)."""
        K = object.__new__(type(self.template))
        K.__dict__.update(self.template.__dict__)
        K.data = values
        return K

    def matrix_at(self, terms: DurationTerms) -> sp.csc_matrix:
        """The joint KKT matrix at the durations of ``terms`` (:meth:`~.problem.MinSnapProblem.terms_at`).

        Each group's Hessian scaled by the geometric-mean segment as in :func:`kkt_matrix`: the same floats.
        """
        t_ref = terms.t_ref
        parts = [
            2.0 * (terms.hessian[k] * (t_ref ** (2 * k - 1) / f)).reshape(-1)
            for k, f in zip(self.ks, self.factorials, strict=True)
        ]
        parts.append(terms.values)
        return self.matrix(np.concatenate(parts)[self.src])


def _build_joint(cs: ConstraintSet) -> JointKKT:
    groups = cs.groups
    n, M = groups[0].pattern.n, groups[0].pattern.M
    nc = n + 1
    width = max(len(g.channels) for g in groups)
    ks = tuple(dict.fromkeys(g.k for g in groups))
    nh = M * nc * nc
    a0 = len(ks) * nh
    src, indptr, indices = [], [np.zeros(1, dtype=np.int64)], []
    rhs_dst = np.empty(cs.n_rows, dtype=np.intp)
    cp_src = np.empty(M * 4 * nc, dtype=np.intp)
    seg_coef = np.arange(M)[:, None] * 4 * nc + np.arange(nc)[None, :]  # (m, i) -> cp index of channel 0
    off = nnz = 0
    for g, (r0, r1), (v0, v1) in zip(groups, cs.blocks.rows, cs.blocks.nnz, strict=True):
        lay = kkt_layout(g.pattern)
        o = lay.order  # into concat([2 Hb, a, a]) of the group
        na = v1 - v0
        h = ks.index(g.k) * nh
        src.append(np.where(o < nh, h + o, np.where(o < nh + na, a0 + v0 + o - nh, a0 + v0 + o - nh - na)))
        indptr.append(lay.indptr[1:].astype(np.int64) + nnz)
        indices.append(lay.indices.astype(np.int64) + off)
        q = len(g.channels)
        # the group's rows of terms.rhs, channel-major, go to column c of the block's multiplier rows
        rhs_dst[r0:r1] = ((off + lay.pos_l)[None, :] * width + np.arange(q)[:, None]).reshape(-1)
        for c, d in enumerate(g.channels):
            cp_src[(seg_coef + d * nc).reshape(-1)] = (off + lay.pos_x) * width + c
        off += lay.size
        nnz += lay.indices.shape[0]
    ip = np.concatenate(indptr).astype(np.int32)
    ix = np.concatenate(indices).astype(np.int32)
    src_all = np.concatenate(src)
    for a in (ip, ix, src_all, rhs_dst, cp_src):
        a.setflags(write=False)
    template = sp.csc_matrix((np.zeros(ix.shape[0]), ix, ip), shape=(off, off), copy=False)
    template.has_sorted_indices = True
    template.has_canonical_format = True
    fac = tuple(falling_factorial(n, k) ** 2 for k in ks)
    return JointKKT(off, width, ks, fac, src_all, rhs_dst, cp_src, template)


def joint_kkt(cs: ConstraintSet) -> JointKKT:
    """The :class:`JointKKT` of a constraint set: built once, kept with the set.

    Parameters
    ----------
    cs : ConstraintSet
        The constraints of a course of up to :data:`JOINT_MAX_SEGMENTS` segments.

    Returns
    -------
    JointKKT

    Raises
    ------
    ValueError
        A longer course (its groups are factored one by one).
    """
    if cs.groups[0].pattern.M > JOINT_MAX_SEGMENTS:
        raise ValueError(f"joint_kkt: courses of up to {JOINT_MAX_SEGMENTS} segments, got {cs.groups[0].pattern.M}")
    return cs.derived("joint-kkt", lambda: _build_joint(cs))


def _splu(K: sp.csc_matrix):
    """SuperLU of a KKT matrix in the banded order (natural order, partial pivoting); RuntimeError when singular."""
    return spla.splu(K, permc_spec="NATURAL", diag_pivot_thresh=1.0)


def _solve_joint(problem: MinSnapProblem, terms: DurationTerms) -> np.ndarray:
    """Control points (M, 4, n+1) of a small course, all groups in one block-diagonal system (see :class:`JointKKT`)."""
    cs = problem.constraint_set
    jk = joint_kkt(cs)
    K = jk.matrix_at(terms)
    rhs = np.zeros(jk.size * jk.width)
    rhs[jk.rhs_dst] = terms.rhs
    rhs = rhs.reshape(jk.size, jk.width)
    try:
        lu = _splu(K)
    except RuntimeError:  # exactly singular: find the group, for its message
        M, nc = problem.n_segments, problem.degree + 1
        for g, g_rhs, a in zip(cs.groups, terms.group_rhs, terms.group_values, strict=True):
            _solve_group(g, g_rhs, a, terms, M, nc)
        raise  # pragma: no cover - a singular block-diagonal matrix has a singular block
    x = lu.solve(rhs)
    x += lu.solve(rhs - K @ x)  # one step of iterative refinement
    return x.reshape(-1)[jk.cp_src].reshape(problem.n_segments, 4, problem.degree + 1)


def solve_kkt(problem: MinSnapProblem, T: np.ndarray, terms: DurationTerms | None = None) -> tuple[np.ndarray, int]:
    """Control points of the equality-constrained QP at durations T, and the factorizations used.

    A course of up to :data:`JOINT_MAX_SEGMENTS` segments is solved as one block-diagonal
    system (:class:`JointKKT`), a longer one group by group; either way one SuperLU
    factorization (natural order) and one step of iterative refinement per system.

    Parameters
    ----------
    problem : MinSnapProblem
        The problem (its waypoints, degree, continuity and cost orders; corridor, limits
        and time allocation are not looked at).
    T : ndarray, shape (M,)
        Segment durations [s] (> 0); only read when ``terms`` is None.
    terms : DurationTerms or None
        :meth:`~.problem.MinSnapProblem.terms_at` T, when the caller has them (None:
        computed here).

    Returns
    -------
    control_points : ndarray, shape (M, 4, n+1)
        Bernstein control points of each segment and channel: x, y, z [m], psi [rad].
    factorizations : int
        SuperLU factorizations used: 1 for the joint system, else one per channel group.

    Raises
    ------
    InfeasibleProblemError
        A singular KKT system (inconsistent or over-determined equality constraints).
    """
    M, nc = problem.n_segments, problem.degree + 1
    if terms is None:
        terms = problem.terms_at(T)
    groups = problem.channel_groups
    if M <= JOINT_MAX_SEGMENTS:
        return _solve_joint(problem, terms), 1
    cp = np.empty((M, 4, nc))
    for g, g_rhs, a in zip(groups, terms.group_rhs, terms.group_values, strict=True):
        cp[:, g.index] = _solve_group(g, g_rhs, a, terms, M, nc)
    return cp, len(groups)
