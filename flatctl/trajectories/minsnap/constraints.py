"""The equality constraints of a minimum-snap problem, one channel at a time.

Every solver path shares them: the closed-form KKT system (:mod:`.kkt`), the CasADi QP
(:mod:`.qp`) and the CasADi NLP (:mod:`.nlp`, with the durations symbolic).

Unknowns of channel d (x, y, z or psi): the Bernstein control points ``b`` of every
segment, ``M (n+1)`` of them, segment by segment.  Rows come in waypoint order (which
makes the KKT system banded) and are of two kinds:

* *fix* rows ``E[end, r] @ b_seg = value T_seg^r / (n!/(n-r)!)``: a value or derivative
  at a segment end (the waypoint itself, rest at the ends, a derivative the file fixes);
* *continuity* rows ``a_L E[1, r] @ b_left - a_R E[0, r] @ b_right = 0`` with
  ``a_L = (T_R/T_L)^(r/2)``, ``a_R = (T_L/T_R)^(r/2)``: derivative r equal on both sides,
  both sides scaled by ``(T_L T_R)^(r/2)`` for conditioning.

``E`` are the scaled end-point derivative rows of :func:`~..polynomial.endpoint_rows`.

What depends only on the course's shape -- the degree, the number of segments, the
continuity order and which derivatives are fixed where -- is a :class:`ConstraintPattern`:
rows, nonzeros and the canonical sparse layout.  Patterns are cached by that shape
(:func:`constraint_pattern`), so solving many small problems of one shape builds them
once.  A :class:`ChannelConstraints` adds a channel's values (its fixed derivatives, its
cost order and weight) and evaluates the matrices at given durations.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache, cached_property, lru_cache
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..polynomial import cost_matrix, endpoint_rows, falling_factorial
from ..waypoints import Waypoints

__all__ = [
    "CHANNELS",
    "PATTERN_CACHE_MAX_SEGMENTS",
    "RowBlocks",
    "ChannelConstraints",
    "ChannelGroup",
    "ConstraintPattern",
    "ConstraintSet",
    "InfeasibleProblemError",
    "channel_constraints",
    "constraint_set",
    "check_determined",
    "constraint_pattern",
    "derivative_name",
    "hessian_blocks",
]

#: Names of the four channels (x, y, z [m]; psi [rad]).
CHANNELS = ("x", "y", "z", "psi")
_DERIV_NAMES = ("position", "velocity", "acceleration", "jerk", "snap", "crackle", "pop")
_YAW_DERIV_NAMES = ("yaw", "yaw rate", "yaw acceleration", "yaw jerk", "yaw snap", "yaw d5", "yaw d6")

#: Patterns (and the KKT layouts built on them) of courses up to this many segments are
#: cached and shared between problems of the same shape; larger ones are built per problem,
#: so that a huge course does not stay in memory after its solve.
PATTERN_CACHE_MAX_SEGMENTS = 2000


def derivative_name(channel: int, order: int) -> str:
    """Name of derivative ``order`` of ``channel``, e.g. "acceleration", "yaw rate".

    Parameters
    ----------
    channel : int
        0, 1, 2 (x, y, z: "position", "velocity", ...) or 3 (psi: "yaw", "yaw rate", ...).
    order : int
        Derivative order r, 0 (the value) to 6.

    Returns
    -------
    str
        The derivative's name, as the error messages and constraint labels use it.

    Raises
    ------
    IndexError
        ``order`` above 6.
    """
    return (_DERIV_NAMES if channel < 3 else _YAW_DERIV_NAMES)[order]


class InfeasibleProblemError(ValueError):
    """The problem has no solution; the message says which constraint fails.

    Attributes
    ----------
    constraint : str
        The constraint that could not be met (most violated at the solver's last iterate).
    violation : float
        How much it is violated, in the units of the constraint's row (stated in
        ``constraint`` or the message): [m] for a corridor or a position equality row, [rad]
        for a yaw equality row, [s] for a segment duration, [-] for a scaled limit row; nan
        when no amount is measured (an over-determined pattern, a singular KKT system).
    """

    def __init__(self, message: str, constraint: str = "", violation: float = math.nan) -> None:
        super().__init__(message)
        self.constraint = constraint
        self.violation = violation


class _RowIndex(NamedTuple):
    """Index arrays of a pattern's rows (fix rows f, continuity rows c) and nonzeros."""

    cont: np.ndarray  # continuity rows
    fix: np.ndarray  # fix rows
    seg_f: np.ndarray  # their segment
    order_f: np.ndarray  # their derivative order
    fac_f: np.ndarray  # n!/(n-r)! of that order
    seg_l: np.ndarray  # left segment of the continuity rows
    seg_r: np.ndarray  # right segment
    half: np.ndarray  # r/2 of the continuity rows
    table_idx: np.ndarray  # factor of each nonzero (CSR order) in [1, a_L (cont rows), -a_R (cont rows)]
    val: np.ndarray  # nonzero values at unit durations, CSR order


_ONE = np.ones(1)
_ZERO = np.zeros(1)
_ONE.setflags(write=False)
_ZERO.setflags(write=False)
#: Index arrays of up to this many entries are np.intp (gathers without a cast), longer ones int32.
_SMALL = 1 << 16


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.setflags(write=False)


# ------------------------------------------------------------------ pattern
@dataclass(frozen=True, eq=False)
class ConstraintPattern:
    """Rows and nonzeros of one channel's equality constraints, independent of values and durations.

    Built by :func:`constraint_pattern`; channels (and problems) with the same shape share one.
    All arrays are read-only.

    Attributes
    ----------
    n, M, continuity, R : int
        Degree, number of segments, highest continuous derivative, highest derivative that
        can be fixed (3 for position, 2 for yaw).
    node, seg, end, order : ndarray of int, shape (rows,)
        Per row: its waypoint; the segment (fix rows) or the left segment (continuity
        rows); 0 start / 1 end of ``seg`` (fix rows; -1 for continuity rows); the
        derivative order r.
    is_cont : ndarray of bool, shape (rows,)
        Per row: continuity (True) or fix row (False).
    nz_row, nz_col, nz_side : ndarray of int, shape (nnz,)
        Nonzeros of A: row, column (control point ``seg (n+1) + i``), side (0 fix row,
        1 left, 2 right segment of a continuity row), in construction order.
    nz_val : ndarray of float, shape (nnz,)
        Their values at unit durations [-]: entries of the scaled end-point rows
        (``endpoint_rows``), before the continuity factors a_L, -a_R.
    csr_order : ndarray of int, shape (nnz,)
        Permutation of the nonzeros into canonical CSR order (by row, then column): what
        ``scipy.sparse.csr_matrix((v, (nz_row, nz_col)))`` stores.
    csr_indptr, csr_indices : ndarray of int32
        That CSR layout: shapes (rows + 1,) and (nnz,).
    """

    n: int
    M: int
    continuity: int
    R: int
    node: np.ndarray
    is_cont: np.ndarray
    seg: np.ndarray
    end: np.ndarray
    order: np.ndarray
    nz_row: np.ndarray
    nz_col: np.ndarray
    nz_val: np.ndarray
    nz_side: np.ndarray
    csr_order: np.ndarray
    csr_indptr: np.ndarray
    csr_indices: np.ndarray
    _derived: dict = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @property
    def n_rows(self) -> int:
        return self.node.shape[0]

    @property
    def n_vars(self) -> int:
        return self.M * (self.n + 1)

    @cached_property
    def factorials(self) -> np.ndarray:
        """n!/(n-r)! for r = 0..n (floats): the factor of the r-th derivative."""
        f = np.array([float(falling_factorial(self.n, r)) for r in range(self.n + 1)])
        f.setflags(write=False)
        return f

    @cached_property
    def _rows(self) -> _RowIndex:
        """Index arrays of the row factors and right-hand sides (fix rows, continuity rows)."""
        ci = np.flatnonzero(self.is_cont)
        fi = np.flatnonzero(~self.is_cont)
        seg_f = self.seg[fi]
        order_f = self.order[fi]
        fac_f = self.factorials[order_f]
        seg_l = self.seg[ci]
        seg_r = seg_l + 1
        half = 0.5 * self.order[ci]
        # factor of each nonzero (canonical CSR order) in the table [1, a_L(cont rows), -a_R(cont rows)]
        pos_in_cont = np.zeros(self.n_rows, dtype=np.intp)
        pos_in_cont[ci] = np.arange(ci.shape[0])
        side = self.nz_side[self.csr_order]
        row = self.nz_row[self.csr_order]
        table_idx = np.where(
            side == 0, 0, np.where(side == 1, 1 + pos_in_cont[row], 1 + ci.shape[0] + pos_in_cont[row])
        )
        val = self.nz_val[self.csr_order]
        _readonly(ci, fi, seg_f, order_f, fac_f, seg_l, seg_r, half, table_idx, val)
        return _RowIndex(ci, fi, seg_f, order_f, fac_f, seg_l, seg_r, half, table_idx, val)

    def continuity_factors(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """a_L = (T_R/T_L)^(r/2) and a_R = (T_L/T_R)^(r/2) of the continuity rows at durations T."""
        ix = self._rows
        TL = T[ix.seg_l]
        TR = T[ix.seg_r]
        return (TR / TL) ** ix.half, (TL / TR) ** ix.half

    def row_factors(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """a_L, a_R per row at durations T (1 for fix rows)."""
        ci = self._rows.cont
        aL = np.ones(self.n_rows)
        aR = np.ones(self.n_rows)
        aL[ci], aR[ci] = self.continuity_factors(T)
        return aL, aR

    def A_values(self, T: np.ndarray) -> np.ndarray:
        """Values of A's nonzeros (``nz_row``, ``nz_col``, construction order) at durations T."""
        aL, aR = self.row_factors(T)
        side = self.nz_side
        return self.nz_val * np.where(side == 0, 1.0, np.where(side == 1, aL[self.nz_row], -aR[self.nz_row]))

    def csr_values(self, T: np.ndarray) -> np.ndarray:
        """Values of A's nonzeros in canonical CSR order (``A_values(T)[csr_order]``, same floats)."""
        ix = self._rows
        aL, aR = self.continuity_factors(T)
        return ix.val * np.concatenate([np.ones(1), aL, -aR])[ix.table_idx]

    def csr_matrix(self, values: np.ndarray) -> sp.csr_matrix:
        """A (rows, M (n+1)) with the given values in canonical CSR order (:meth:`csr_values`)."""
        A = sp.csr_matrix((values, self.csr_indices, self.csr_indptr), shape=(self.n_rows, self.n_vars), copy=False)
        A.has_sorted_indices = True
        A.has_canonical_format = True
        return A

    def A(self, T: np.ndarray) -> sp.csr_matrix:
        """Equality constraint matrix at durations T, shape (rows, M (n+1))."""
        return self.csr_matrix(self.csr_values(T))

    def fixed_rhs_powers(self, T: np.ndarray) -> np.ndarray:
        """T_seg^r of the fix rows at durations T (the rows' duration scaling, before the value)."""
        ix = self._rows
        return T[ix.seg_f] ** ix.order_f

    def derived(self, key, build: Callable[[], object]):
        """A structure derived from this pattern (e.g. a KKT layout), built once and kept with it."""
        hit = self._derived.get(key)
        if hit is None:
            with self._lock:
                hit = self._derived.get(key)
                if hit is None:
                    hit = build()
                    self._derived[key] = hit
        return hit


def _build_pattern(n: int, M: int, c: int, R: int, free: np.ndarray) -> ConstraintPattern:
    """Rows (in waypoint order) and nonzeros of one channel's constraints.

    ``free`` (P, R+1): True where a derivative (order 0..R) is not fixed at a waypoint.
    Candidate rows are columns of a (waypoint, slot) table, masked and read row-major so
    the rows come out in waypoint order.
    """
    nc = n + 1
    E = endpoint_rows(n)
    P = M + 1
    nodes = np.arange(P)
    interior = (nodes > 0) & (nodes < M)
    first, last = nodes == 0, nodes == M
    segL = np.maximum(nodes - 1, 0)
    segR = np.minimum(nodes, M - 1)
    # slots: (mask (P,), is_cont, seg (P,), end, order)
    slots = [(first, False, segR, 0, r) for r in range(R + 1)]
    slots.append((interior, False, segL, 1, 0))
    slots.append((interior, False, segR, 0, 0))
    for r in range(1, R + 1):
        has = interior & ~free[:, r]
        slots.append((has, False, segL, 1, r))
        if r > c:  # no continuity row carries it to the right segment
            slots.append((has, False, segR, 0, r))
    slots += [(interior, True, segL, -1, r) for r in range(1, c + 1)]
    slots += [(last, False, segL, 1, r) for r in range(R + 1)]
    mask = np.column_stack([sl[0] for sl in slots])  # (P, S)
    S = len(slots)

    def scalar(i, dtype):
        return np.broadcast_to(np.array([sl[i] for sl in slots], dtype=dtype), (P, S))[mask]

    is_cont = scalar(1, bool)
    end = scalar(3, np.intp)
    order = scalar(4, np.intp)
    seg = np.column_stack([sl[2] for sl in slots])[mask].astype(np.intp)
    node = np.broadcast_to(nodes[:, None], (P, S))[mask].astype(np.intp)
    # nonzeros: part A (fix rows: E[end, r] at seg; continuity: E[1, r] at the left segment),
    # part B (continuity only: E[0, r] at the right segment)
    q = np.arange(nc)
    rows = np.arange(node.shape[0])
    valA = E[np.where(is_cont, 1, end), order]  # (rows, nc)
    colA = seg[:, None] * nc + q
    ci = np.flatnonzero(is_cont)
    valB = E[0, order[ci]]
    colB = (seg[ci] + 1)[:, None] * nc + q
    nz_row = np.concatenate([np.repeat(rows, nc), np.repeat(ci, nc)])
    nz_col = np.concatenate([colA.reshape(-1), colB.reshape(-1)])
    nz_val = np.concatenate([valA.reshape(-1), valB.reshape(-1)])
    nz_side = np.concatenate([np.repeat(is_cont.astype(np.intp), nc), np.full(ci.shape[0] * nc, 2)])
    keep = nz_val != 0
    nz_row, nz_col, nz_val, nz_side = nz_row[keep], nz_col[keep], nz_val[keep], nz_side[keep]
    # canonical CSR layout (rows, then columns; no two nonzeros share a position)
    csr_order = np.lexsort((nz_col, nz_row))
    n_rows = node.shape[0]
    csr_indptr = np.zeros(n_rows + 1, dtype=np.int32)
    np.cumsum(np.bincount(nz_row, minlength=n_rows), out=csr_indptr[1:])
    csr_indices = nz_col[csr_order].astype(np.int32)
    _readonly(node, is_cont, seg, end, order, nz_row, nz_col, nz_val, nz_side, csr_order, csr_indptr, csr_indices)
    return ConstraintPattern(
        n=n,
        M=M,
        continuity=c,
        R=R,
        node=node,
        is_cont=is_cont,
        seg=seg,
        end=end,
        order=order,
        nz_row=nz_row,
        nz_col=nz_col,
        nz_val=nz_val,
        nz_side=nz_side,
        csr_order=csr_order,
        csr_indptr=csr_indptr,
        csr_indices=csr_indices,
    )


@lru_cache(maxsize=64)
def _cached_pattern(n: int, M: int, c: int, R: int, free: bytes) -> ConstraintPattern:
    return _build_pattern(n, M, c, R, np.frombuffer(free, dtype=bool).reshape(M + 1, R + 1))


def constraint_pattern(n: int, M: int, continuity: int, free: np.ndarray) -> ConstraintPattern:
    """The constraint pattern of a channel of degree n, M segments and the free derivatives ``free``.

    Patterns of up to :data:`PATTERN_CACHE_MAX_SEGMENTS` segments are cached (the same
    object for the same arguments); longer ones are built per call.

    Parameters
    ----------
    n : int
        Polynomial degree of every segment.
    M : int
        Number of segments.
    continuity : int
        Highest derivative continuous at the interior waypoints.
    free : array_like of bool, shape (M+1, R+1)
        ``free[i, r]``: derivative r is not fixed at waypoint i (column 0, the value, is
        always fixed).  R, the highest derivative that can be fixed, is its number of
        columns minus 1 (3 for position, 2 for yaw).

    Returns
    -------
    ConstraintPattern
        Read-only; shared with every other caller of the same shape when cached.
    """
    free = np.ascontiguousarray(free, dtype=bool)
    R = free.shape[1] - 1
    if M <= PATTERN_CACHE_MAX_SEGMENTS:
        return _cached_pattern(int(n), int(M), int(continuity), R, free.tobytes())
    return _build_pattern(int(n), int(M), int(continuity), R, free)


def check_determined(pattern: ConstraintPattern, channel: int) -> None:
    """Refuse fixed derivatives that over-determine adjacent segments (no solution).

    Two checks: a segment with more end conditions (its two values and the derivatives
    fixed at its two waypoints) than its n + 1 coefficients; and two neighbouring segments
    both fully determined by their end conditions while a derivative up to ``continuity``
    at their shared waypoint is not fixed (it cannot also be continuous there).

    Parameters
    ----------
    pattern : ConstraintPattern
        The channel's constraint pattern.
    channel : int
        0, 1, 2 (x, y, z) or 3 (psi): names the channel in the message.

    Raises
    ------
    InfeasibleProblemError
        Naming the channel, the segment(s) and what to change.
    """
    n, M, c = pattern.n, pattern.M, pattern.continuity
    node, is_cont, order = pattern.node, pattern.is_cont, pattern.order
    f = ~is_cont & (order > 0)
    pairs = np.unique(node[f] * 64 + order[f])  # distinct (waypoint, order) fixed
    count = np.bincount(pairs // 64, minlength=M + 1)
    low = np.bincount(pairs[(pairs % 64) <= c] // 64, minlength=M + 1)  # fixed orders <= continuity
    pinned = 2 + count[:-1] + count[1:]
    name = CHANNELS[channel]
    if np.any(pinned > n + 1):
        j = int(np.argmax(pinned > n + 1))
        raise InfeasibleProblemError(
            f"{name}: segment {j} has {pinned[j]} end conditions for {n + 1} polynomial coefficients "
            f"(degree {n}); raise the degree or leave some derivatives free",
            constraint=f"{name}: end conditions of segment {j}",
        )
    full = pinned == n + 1
    bad = np.flatnonzero(full[:-1] & full[1:] & (low[1:M] < c)) + 1
    if bad.size:
        i = int(bad[0])
        fixed_here = set((pairs[pairs // 64 == i] % 64).tolist())
        r = min(q for q in range(1, c + 1) if q not in fixed_here)
        dname = derivative_name(channel, r)
        raise InfeasibleProblemError(
            f"{name}: segments {i - 1} and {i} are both fully determined by the derivatives fixed at "
            f"their ends (degree {n}: {n + 1} coefficients each), so the {dname} cannot also be continuous at "
            f"waypoint {i}; raise the degree (e.g. degree={n + 2}) or leave a derivative free at waypoints "
            f"{i - 1}..{i + 1}",
            constraint=f"{name}: continuity of the {dname} at waypoint {i}",
        )


# ------------------------------------------------------------------ one channel
@dataclass(frozen=True, eq=False)
class ChannelConstraints:
    """Equality constraints of one channel: a :class:`ConstraintPattern` and the channel's values.

    Attributes
    ----------
    channel : int
        0, 1, 2 (x, y, z) or 3 (psi).
    pattern : ConstraintPattern
        The rows and nonzeros (shared by the channels of the same shape).
    k : int
        Cost order: the derivative whose squared integral is minimized (4 for position).
    weight : float
        Weight of the channel's cost: 1 [-] for x, y, z; mu_psi (``yaw_weight``) for psi
        [m^2/s^7 per rad^2/s^(2k-1)].
    value : ndarray, shape (rows,)
        The fixed value or derivative of each fix row (0 for continuity rows), in the
        channel's units per s^r: [m/s^r] for x, y, z, [rad/s^r] for psi.  Read-only.
    """

    channel: int
    pattern: ConstraintPattern
    k: int
    weight: float
    value: np.ndarray

    # pattern views (the names the solvers use)
    n = property(lambda self: self.pattern.n)
    M = property(lambda self: self.pattern.M)
    node = property(lambda self: self.pattern.node)
    is_cont = property(lambda self: self.pattern.is_cont)
    seg = property(lambda self: self.pattern.seg)
    end = property(lambda self: self.pattern.end)
    order = property(lambda self: self.pattern.order)
    nz_row = property(lambda self: self.pattern.nz_row)
    nz_col = property(lambda self: self.pattern.nz_col)
    nz_val = property(lambda self: self.pattern.nz_val)
    nz_side = property(lambda self: self.pattern.nz_side)
    factorials = property(lambda self: self.pattern.factorials)

    @property
    def n_rows(self) -> int:
        return self.pattern.n_rows

    @property
    def n_vars(self) -> int:
        return self.pattern.n_vars

    @property
    def pattern_key(self) -> tuple:
        """Channels with equal keys share A's pattern and values and H (one KKT factorization)."""
        return (id(self.pattern), self.k)

    def label(self, i: int) -> str:
        """What row i of the constraints says, in words."""
        name = CHANNELS[self.channel]
        dname = derivative_name(self.channel, int(self.order[i]))
        node = int(self.node[i])
        if self.is_cont[i]:
            return f"{name}: continuity of the {dname} at waypoint {node}"
        if node == 0 or node == self.M:
            what = ("start" if node == 0 else "end") + (" boundary condition" if self.order[i] > 0 else "")
        elif self.order[i] == 0:
            what = f"{'end' if self.end[i] else 'start'} of segment {int(self.seg[i])}"
        else:
            what = "fixed"
        return f"{name}: {dname} = {self.value[i]:g} at waypoint {node} ({what})"

    def row_factors(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """a_L, a_R per row (1 for fix rows)."""
        return self.pattern.row_factors(T)

    def A_values(self, T: np.ndarray) -> np.ndarray:
        """Values of A's nonzeros (``nz_row``, ``nz_col``) at durations T."""
        return self.pattern.A_values(T)

    def A(self, T: np.ndarray) -> sp.csr_matrix:
        """Equality constraint matrix at durations T, shape (rows, M (n+1)) (shared by the pattern's channels)."""
        return self.pattern.A(T)

    def b(self, T: np.ndarray) -> np.ndarray:
        """Right-hand side at durations T, shape (rows,)."""
        pat = self.pattern
        fi = pat._rows.fix
        out = np.zeros(pat.n_rows)
        out[fi] = self.value[fi] * pat.fixed_rhs_powers(T) / pat._rows.fac_f
        return out

    def hessian_blocks(self, T: np.ndarray, weighted: bool = True) -> np.ndarray:
        """Per-segment blocks (M, n+1, n+1) of the cost: J_d = sum_j b_j @ H_j @ b_j.

        ``weighted``: times the channel's weight (1 for x, y, z; yaw_weight for psi).
        """
        return hessian_blocks(self.n, self.k, T, self.weight if weighted else 1.0)


def hessian_blocks(n: int, k: int, T: np.ndarray, weight: float = 1.0) -> np.ndarray:
    """Per-segment cost blocks of derivative k, degree n, at durations T, times ``weight``.

    Block j is ``weight (n!/(n-k)!)^2 T_j^(1-2k) Q``, Q the :func:`~..polynomial.cost_matrix`,
    so that ``b_j @ H_j @ b_j`` is ``weight`` times the integral of (d^k p/dt^k)^2 over
    segment j.

    Parameters
    ----------
    n : int
        Polynomial degree.
    k : int
        Derivative order of the cost, in [1, n] (4: snap).
    T : ndarray, shape (M,)
        Segment durations [s] (> 0).
    weight : float
        Factor of every block (default 1) [-], or in the units of a channel weight such as
        mu_psi.

    Returns
    -------
    ndarray, shape (M, n+1, n+1)
        The blocks H_j [s^(1-2k)] times the unit of ``weight`` (with control points in [m]
        the cost is in [m^2/s^(2k-1)]).
    """
    fac2, Q = _hessian_table(n, k)
    return (weight * fac2) * T[:, None, None] ** (1 - 2 * k) * Q


@cache
def _hessian_table(n: int, k: int) -> tuple[float, np.ndarray]:
    """(n!/(n-k)!)^2 (the float square of the float) and the cost matrix Q of :func:`hessian_blocks`."""
    fac = float(falling_factorial(n, k))
    return fac**2, cost_matrix(n, k)


@dataclass(frozen=True, eq=False)
class ChannelGroup:
    """Channels that share a :class:`ConstraintPattern` and a cost order (one KKT factorization).

    Attributes
    ----------
    pattern : ConstraintPattern
    channels : tuple of int
        In increasing order (usually (0, 1, 2) and (3,)).
    k : int
        Their cost order.
    index : slice or list of int
        The channels on a channel axis (a slice when they are contiguous).
    """

    pattern: ConstraintPattern
    channels: tuple[int, ...]
    k: int

    @cached_property
    def index(self) -> slice | list[int]:
        c = self.channels
        return slice(c[0], c[-1] + 1) if c == tuple(range(c[0], c[0] + len(c))) else list(c)

    def take(self, a: np.ndarray) -> np.ndarray:
        """The group's channels of an array (M, 4, ...) of all channels: (M, len(channels), ...)."""
        return a[:, self.index]


class RowBlocks(NamedTuple):
    """Where each (group, channel) block of rows and each group's nonzeros sit in a :class:`ConstraintSet`'s
    vectors over all rows and all nonzeros (slices ``start:stop``).

    Parameters
    ----------
    rows : tuple of (int, int)
        Per channel group: (start, stop) of its block of rows (its channels' rows one after
        the other) in the vector of all rows.
    channel_rows : tuple of (int, int)
        Per channel 0..3 (x, y, z, psi): (start, stop) of its rows.
    nnz : tuple of (int, int)
        Per channel group: (start, stop) of its A values in :meth:`ConstraintSet.a_values`.
    starts : ndarray of int, shape (4,)
        Start of each channel's rows, in the order the blocks have in the vector (for
        ``numpy.maximum.reduceat``).
    channels : tuple of int
        The channel of each of those blocks.
    """

    rows: tuple[tuple[int, int], ...]  # per group: (start, stop) of its (channels x rows) block of rows
    channel_rows: tuple[tuple[int, int], ...]  # per channel 0..3: (start, stop)
    nnz: tuple[tuple[int, int], ...]  # per group: (start, stop) of its A values
    starts: np.ndarray  # start of each channel's rows, in the order of the vector
    channels: tuple[int, ...]  # the channel of each of those blocks


@dataclass(frozen=True, eq=False)
class ConstraintSet:
    """The equality constraints of all four channels, laid out to be evaluated together.

    Depends only on the course's shape (degree, segments, continuity, which derivatives are
    fixed where, cost orders), so it is cached like the patterns (:func:`constraint_set`).
    Vectors over "all rows" stack the rows of every channel: for each group in order, its
    channels' rows one channel after the other (channel-major).

    Attributes
    ----------
    groups : tuple of ChannelGroup
        The channels grouped by shared pattern and cost order, position groups first.
    n_rows : int
        Rows of all channels together.
    blocks : RowBlocks
        Where each group's and channel's rows and each group's nonzeros are.
    fix_pos : ndarray of int, shape (fix rows,)
        Position of each fix row (of all channels) in the vector of all rows.
    fix_seg : ndarray of int, shape (pairs,)
        Segments of the distinct (segment, order r) pairs of the fix rows: T_seg^r is
        computed once per pair.
    fix_order : ndarray of float, shape (pairs,)
        Orders r of those pairs [-] (the exponents, as floats).
    fix_power : ndarray of int, shape (fix rows,)
        Per fix row: the index of its pair.
    fix_fac : ndarray of float, shape (fix rows,)
        Per fix row: n!/(n-r)! of its order [-].
    fix_table : ndarray of int, shape (fix rows,)
        Per fix row: where its fixed value sits in the course's flattened table of fixed
        values (position table (4, P, 3), then yaw table (3, P); see :func:`constraint_set`).
    cont_num, cont_den : ndarray of int, shape (factors,)
        Numerator and denominator segments of the distinct continuity factors
        ``(T_num/T_den)^half`` (a_L and a_R of every continuity row; groups with the same
        continuity share them).
    cont_half : ndarray of float, shape (factors,)
        Their exponents r/2 [-].
    nz_val : ndarray of float, shape (nnz,)
        A's nonzeros of all groups at unit durations [-] (canonical CSR order per group,
        groups one after the other), the sign of -a_R included.
    nz_factor : ndarray of int, shape (nnz,)
        Index of each nonzero's factor in ``[1, the distinct factors]``.
    res_map : ndarray of int, shape (residual nnz,)
        Per nonzero of :attr:`res_matrix`: its value's index in :meth:`a_values`.
    res_matrix : scipy.sparse.csr_matrix
        Layout (zero values) of A over all rows, columns the control points (M, 4, n+1)
        flattened: what :meth:`residual` multiplies.  Its index arrays are read-only.

    The index arrays are read-only.
    """

    groups: tuple[ChannelGroup, ...]
    n_rows: int
    blocks: RowBlocks
    # right-hand sides: fix rows of all channels
    fix_pos: np.ndarray  # position in the vector of all rows
    fix_seg: np.ndarray  # the distinct (segment, order r) pairs of the fix rows: T_seg^r is computed once each
    fix_order: np.ndarray  # (floats)
    fix_power: np.ndarray  # per fix row: its pair
    fix_fac: np.ndarray
    fix_table: np.ndarray  # index of the fixed value in concat(position table (4, P, 3), yaw table (3, P)) (flattened)
    # A's values: continuity rows of all groups, nonzeros of all groups (canonical CSR order per group)
    # the distinct factors a_L = (T_R/T_L)^(r/2), a_R = (T_L/T_R)^(r/2) of all continuity rows (groups with the
    # same continuity share them): numerator and denominator segments, r/2
    cont_num: np.ndarray
    cont_den: np.ndarray
    cont_half: np.ndarray
    nz_val: np.ndarray  # at unit durations, the sign of -a_R included
    nz_factor: np.ndarray  # index of each nonzero's factor in [1, the distinct (T_num/T_den)^half]
    # residual A b - rhs of every row: A of all rows (CSR, columns: control points (M, 4, n+1) flattened), whose
    # values are the A values at res_map
    res_map: np.ndarray
    res_matrix: sp.csr_matrix  # its layout (zero values)
    _derived: dict = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def rhs(self, fixed_values: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Right-hand sides of all rows at durations T: ``value T_seg^r / (n!/(n-r)!)`` on fix rows, 0 elsewhere."""
        out = np.zeros(self.n_rows)
        out[self.fix_pos] = fixed_values * (T[self.fix_seg] ** self.fix_order)[self.fix_power] / self.fix_fac
        return out

    def a_values(self, T: np.ndarray) -> np.ndarray:
        """Values of every group's A at durations T, canonical CSR order, groups one after the other.

        The same floats as :meth:`ConstraintPattern.csr_values` of each group.
        """
        # [a_L; a_R] = [(T_R/T_L)^(r/2); (T_L/T_R)^(r/2)], elementwise as for each pattern alone
        factors = (T[self.cont_num] / T[self.cont_den]) ** self.cont_half
        return self.nz_val * np.concatenate((_ONE, factors))[self.nz_factor]

    def derived(self, key, build: Callable[[], object]):
        """A structure derived from this set (e.g. the KKT plan of its groups), built once and kept with it."""
        hit = self._derived.get(key)
        if hit is None:
            with self._lock:
                hit = self._derived.get(key)
                if hit is None:
                    hit = build()
                    self._derived[key] = hit
        return hit

    def residual(self, a_values: np.ndarray, rhs: np.ndarray, control_points: np.ndarray) -> np.ndarray:
        """A b - rhs of all rows at control points (M, 4, n+1).

        One scipy CSR product over all rows: each row summed in CSR order, as the product of
        each channel's own A sums it (the same floats).
        """
        A = object.__new__(type(self.res_matrix))  # a shallow copy of the layout (no constructor checks)
        A.__dict__.update(self.res_matrix.__dict__)
        A.data = a_values[self.res_map]
        return A @ control_points.reshape(-1) - rhs


def _index_dtype(size: int, top: int) -> type:
    """int32 for a long index array whose entries (<= top) fit, np.intp otherwise (a short one gathers without a cast)."""
    return np.int32 if size > _SMALL and top < 2**31 else np.intp


def _build_set(patterns: dict, grouping, cost_orders) -> ConstraintSet:
    """The :class:`ConstraintSet` of groups ``grouping``: ((table, channels in the table), ...)."""
    groups = []
    rows_blocks, nnz_blocks = [], []
    channel_rows: list = [None] * 4
    fix_pos, fix_seg, fix_order, fix_fac, fix_table = [], [], [], [], []
    cont_l, cont_r, cont_half, nz_val, nz_factor = [], [], [], [], []
    res_map, res_indices, res_indptr = [], [], []
    n_res = 0
    row0 = nnz0 = 0
    P = None
    pats = []
    for (table, idx), pat in zip(grouping, patterns, strict=True):
        first = 0 if table == 0 else 3
        chans = tuple(first + c for c in idx)
        groups.append(ChannelGroup(pat, chans, int(cost_orders[chans[0]])))
        pats.append(pat)
        P = pat.M + 1
    n_cont = sum(p._rows.cont.shape[0] for p in pats)
    cont0 = 0
    for (table, idx), g in zip(grouping, groups, strict=True):
        pat = g.pattern
        ix = pat._rows
        nc = pat.n + 1
        q = len(idx)
        rows_blocks.append((row0, row0 + q * pat.n_rows))
        node_f = pat.node[ix.fix]
        for c, ch in zip(idx, g.channels, strict=True):
            start = row0 + pat.n_rows * idx.index(c)
            channel_rows[ch] = (start, start + pat.n_rows)
            fix_pos.append(start + ix.fix)
            fix_seg.append(ix.seg_f)
            fix_order.append(ix.order_f)
            fix_fac.append(ix.fac_f)
            # fixed values: index into concat(pos table (4, P, 3) flat, yaw table (3, P) flat)
            if table == 0:
                fix_table.append((ix.order_f * P + node_f) * 3 + c)
            else:
                fix_table.append(4 * P * 3 + ix.order_f * P + node_f)
            # residual of this channel's rows: the group's A values, columns among all control points
            col = pat.csr_indices.astype(np.intp)
            res_map.append(nnz0 + np.arange(col.shape[0]))
            res_indices.append((col // nc) * 4 * nc + ch * nc + col % nc)
            res_indptr.append(pat.csr_indptr[1:].astype(np.intp) + n_res)
            n_res += col.shape[0]
        cont_l.append(ix.seg_l)
        cont_r.append(ix.seg_r)
        cont_half.append(ix.half)
        # the pattern's factor table [1, aL (its cont rows), -aR] -> the joint one
        t = ix.table_idx
        nc_g = ix.cont.shape[0]
        joint = np.where(t == 0, 0, np.where(t <= nc_g, t + cont0, t - nc_g + n_cont + cont0))
        nz_factor.append(joint)
        nz_val.append(np.where(t > nc_g, -ix.val, ix.val))  # v (-a_R) = (-v) a_R exactly
        nnz_blocks.append((nnz0, nnz0 + ix.val.shape[0]))
        row0 += q * pat.n_rows
        nnz0 += ix.val.shape[0]
        cont0 += nc_g
    n_points = (P - 1) * 4 * (pats[0].n + 1)
    res_indptr = np.concatenate([np.zeros(1, dtype=np.intp), *res_indptr])
    res_matrix = sp.csr_matrix(
        (np.zeros(n_res), np.concatenate(res_indices), res_indptr), shape=(row0, n_points), copy=False
    )
    res_matrix.has_sorted_indices = True
    res_matrix.has_canonical_format = True
    _readonly(res_matrix.indices, res_matrix.indptr)
    # T_seg^r once per distinct pair; each factor (T_num/T_den)^half once per distinct triple (the same floats)
    pairs, fix_power = np.unique(
        np.stack((np.concatenate(fix_seg), np.concatenate(fix_order))), axis=1, return_inverse=True
    )
    n_cont_all = 2 * n_cont
    triples = np.stack(
        (
            np.concatenate(cont_r + cont_l).astype(float),
            np.concatenate(cont_l + cont_r).astype(float),
            np.concatenate(cont_half + cont_half),
        )
    )
    triples, cont_inv = np.unique(triples, axis=1, return_inverse=True)
    nz_factor = np.concatenate(nz_factor)
    nz_factor = np.where(nz_factor == 0, 0, 1 + np.concatenate(([0], cont_inv.reshape(n_cont_all)))[nz_factor])
    arrays = dict(
        fix_pos=np.concatenate(fix_pos),
        fix_seg=pairs[0].astype(np.intp),
        fix_order=pairs[1].astype(float),
        fix_power=fix_power.reshape(-1).astype(np.intp),
        fix_fac=np.concatenate(fix_fac),
        fix_table=np.concatenate(fix_table),
        cont_num=triples[0].astype(np.intp),
        cont_den=triples[1].astype(np.intp),
        cont_half=triples[2].copy(),
        nz_val=np.concatenate(nz_val),
        nz_factor=nz_factor.astype(np.intp),
        res_map=np.concatenate(res_map).astype(_index_dtype(n_res, nnz0)),
    )
    order = sorted(range(4), key=lambda d: channel_rows[d][0])
    starts = np.array([channel_rows[d][0] for d in order], dtype=np.intp)
    _readonly(starts, *arrays.values())
    arrays["res_matrix"] = res_matrix
    blocks = RowBlocks(tuple(rows_blocks), tuple(channel_rows), tuple(nnz_blocks), starts, tuple(order))
    return ConstraintSet(groups=tuple(groups), n_rows=row0, blocks=blocks, **arrays)


def _grouping(free_pos: np.ndarray) -> tuple:
    """Which position channels share a free mask: ((0, channels), ..., (1, (0,))), the yaw group last.

    ``free_pos`` (4, P, 3): the position table's nan mask.
    """
    masks = [free_pos[:, :, c].tobytes() for c in range(3)]
    if masks[0] == masks[1] == masks[2]:
        pos = ((0, (0, 1, 2)),)
    else:
        by_mask: dict[bytes, list[int]] = {}
        for c in range(3):
            by_mask.setdefault(masks[c], []).append(c)
        pos = tuple((0, tuple(v)) for v in by_mask.values())
    return (*pos, (1, (0,)))


def _make_set(degree, M, continuity, cost_orders, free_pos, free_yaw) -> ConstraintSet:
    grouping = _grouping(free_pos)
    patterns = []
    for table, idx in grouping:
        free = free_pos[:, :, idx[0]].T if table == 0 else free_yaw.T  # (P, R+1)
        pat = constraint_pattern(degree, M, continuity, free)
        d0 = idx[0] if table == 0 else 3
        # raises for the first channel with this pattern; a pattern that passed is remembered
        pat.derived("determined", lambda pat=pat, d0=d0: check_determined(pat, d0) or True)
        patterns.append(pat)
    return _build_set(patterns, grouping, cost_orders)


@lru_cache(maxsize=64)
def _cached_set(degree, M, continuity, cost_orders, free: bytes) -> ConstraintSet:
    fp, fy = _split_table(np.frombuffer(free, dtype=bool), M + 1)
    return _make_set(degree, M, continuity, cost_orders, fp, fy)


def _split_table(flat: np.ndarray, P: int) -> tuple[np.ndarray, np.ndarray]:
    """The position (4, P, 3) and yaw (3, P) tables of a flat table (position table first; views)."""
    return flat[: 12 * P].reshape(4, P, 3), flat[12 * P :].reshape(3, P)


@lru_cache(maxsize=64)
def _end_derivatives(P: int) -> np.ndarray:
    """Where the derivatives (order >= 1) at the first and last waypoint sit in the flat table of
    :func:`_flat_table` (a nan there means 0: rest)."""
    pos = np.zeros((4, P, 3), dtype=bool)
    yaw = np.zeros((3, P), dtype=bool)
    pos[1:, :: P - 1] = True
    yaw[1:, :: P - 1] = True
    out = np.flatnonzero(np.concatenate((pos.reshape(-1), yaw.reshape(-1))))
    out.setflags(write=False)
    return out


def _flat_table(wp: Waypoints) -> np.ndarray:
    """The fixed values of a course: the position table (4, P, 3) [order r, waypoint, axis] and the yaw table
    (3, P) [order r, waypoint], flattened one after the other.

    Order 0 is the value, 1.. the derivatives (nan: free), as :meth:`Waypoints.fixed` gives them, except that a nan
    derivative at the first or last waypoint is kept here (it means 0: rest, see :func:`constraint_set`).
    """
    return np.concatenate(
        (
            wp.position.reshape(-1),
            wp.velocity.reshape(-1),
            wp.acceleration.reshape(-1),
            wp.jerk.reshape(-1),
            wp.psi,
            wp.psi_dot,
            wp.psi_ddot,
        )
    )


def constraint_set(
    waypoints: Waypoints, degree: int, continuity: int, cost_orders: tuple[int, ...]
) -> tuple[ConstraintSet, np.ndarray]:
    """The :class:`ConstraintSet` of a course and the fixed values of its fix rows (see :meth:`ConstraintSet.rhs`).

    Channels whose fixed-derivative pattern is the same (usually x, y and z) share one
    :class:`ConstraintPattern`.  Courses of up to :data:`PATTERN_CACHE_MAX_SEGMENTS`
    segments share cached sets.  A derivative (order >= 1) left free at the first or last
    waypoint is fixed to 0 (rest at the ends).

    Parameters
    ----------
    waypoints : Waypoints
        The course: positions and yaw, and the derivatives it fixes (nan: free).
    degree : int
        Polynomial degree n of every segment.
    continuity : int
        Highest derivative continuous at the interior waypoints.
    cost_orders : tuple of int
        Cost order k per channel (x, y, z, psi); hashable (the cache key).

    Returns
    -------
    cs : ConstraintSet
        The constraints' layout (depends on the course's shape only).
    fixed_values : ndarray, shape (fix rows of all channels,)
        The value or derivative of every fix row, in the order of :meth:`ConstraintSet.rhs`:
        [m/s^r] for x, y, z, [rad/s^r] for psi (0 for a rest end).

    Raises
    ------
    InfeasibleProblemError
        Fixed derivatives that over-determine a segment (see :func:`check_determined`).
    """
    M = waypoints.n_segments
    flat = _flat_table(waypoints)
    free = np.isnan(flat)
    free[_end_derivatives(M + 1)] = False  # rest at the ends: fixed to 0
    if M <= PATTERN_CACHE_MAX_SEGMENTS:
        cs = _cached_set(degree, M, continuity, cost_orders, free.tobytes())
    else:
        cs = _make_set(degree, M, continuity, cost_orders, *_split_table(free, M + 1))
    values = flat[cs.fix_table]
    # a nan among the fixed values is an end derivative left free: 0 (rest)
    return cs, np.where(values == values, values, 0.0)


def channel_constraints(cs: ConstraintSet, fixed_values: np.ndarray, weights) -> tuple[ChannelConstraints, ...]:
    """The :class:`ChannelConstraints` of x, y, z, psi.

    Parameters
    ----------
    cs : ConstraintSet
        The course's constraints (:func:`constraint_set`).
    fixed_values : ndarray, shape (fix rows of all channels,)
        The values of the fix rows as :func:`constraint_set` returns them: [m/s^r] for
        x, y, z, [rad/s^r] for psi.
    weights : sequence of float
        Cost weight per channel (x, y, z, psi): 1 [-] for position; mu_psi for yaw
        [m^2/s^7 per rad^2/s^(2k-1)].

    Returns
    -------
    tuple of ChannelConstraints
        Four, in channel order; channels of one group share its pattern.
    """
    out: list = [None] * 4
    fix_start = 0
    for g in cs.groups:
        ix = g.pattern._rows
        nf = ix.fix.shape[0]
        for d in g.channels:
            value = np.zeros(g.pattern.n_rows)
            value[ix.fix] = fixed_values[fix_start : fix_start + nf]
            value.setflags(write=False)
            out[d] = ChannelConstraints(channel=d, pattern=g.pattern, k=g.k, weight=float(weights[d]), value=value)
            fix_start += nf
    return tuple(out)
