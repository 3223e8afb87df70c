"""What a minimum-snap problem is, and what its solution holds.

The problem's vocabulary (:class:`YawCost`, :class:`Backend`, :class:`QPSolver`), the
time allocations (:class:`FixedTimes`, :class:`FixedTotalTime`,
:class:`SnapTimeTradeoff`, :class:`MinimumTime`), the :class:`Corridor`, the problem
(:class:`MinSnapProblem`) and the solution (:class:`MinSnapResult`), with the cost and
the equality residual every solver path reports.  The package docstring
(:mod:`flatctl.trajectories.minsnap`) states the problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property

import numpy as np

from ..feasibility import FeasibilityCheck, FeasibilityLimits
from ..polynomial import PolynomialTrajectory
from ..waypoints import Waypoints
from .constraints import (
    ChannelConstraints,
    ChannelGroup,
    ConstraintSet,
    InfeasibleProblemError,
    channel_constraints,
    constraint_set,
    hessian_blocks,
)

__all__ = [
    "Backend",
    "Corridor",
    "DurationTerms",
    "FixedTimes",
    "FixedTotalTime",
    "MinSnapProblem",
    "MinSnapResult",
    "MinimumTime",
    "QPSolver",
    "SnapTimeTradeoff",
    "TimeAllocation",
    "YawCost",
    "costs",
    "equality_residual",
]


class YawCost(Enum):
    """Which yaw derivative's squared integral the yaw cost takes (value: its order k)."""

    #: integral psi''^2 (Mellinger and Kumar's choice).
    ACCELERATION = 2
    #: integral psi'''^2 (default): with rest ends (psi' = psi'' = 0) the natural
    #: analogue of minimum snap, whose optimum is continuous up to psi'''' like position.
    JERK = 3


class Backend(Enum):
    """How the problem is solved."""

    #: KKT for the equality-constrained QP, CASADI_QP with a corridor, CASADI_NLP otherwise.
    AUTO = "auto"
    #: Closed-form sparse KKT system (fixed times, no corridor, no limits).
    KKT = "kkt"
    #: CasADi QP (``casadi.conic``), fixed times; corridors allowed.
    CASADI_QP = "casadi-qp"
    #: CasADi NLP solved by IPOPT (time allocation, rotor feasibility; any problem).
    CASADI_NLP = "casadi-nlp"


class QPSolver(Enum):
    """QP solvers shipped in the CasADi wheel (``casadi.conic`` plugin names)."""

    #: Sparse ADMM with solution polishing (default; exact on the active set).
    OSQP = "osqp"
    #: Sparse proximal augmented Lagrangian.
    PROXQP = "proxqp"
    #: CasADi's own sparse active-set solver (sparse QR).
    QRQP = "qrqp"
    #: Active-set, dense: small problems only.
    QPOASES = "qpoases"


# ------------------------------------------------------------------ time allocation
class TimeAllocation:
    """Base of the time allocations (dispatch on type).

    Attributes common to the optimized ones: ``min_duration`` [s], the shortest segment
    allowed, and ``max_factor``, the longest as a multiple of its initial duration.
    """

    min_duration: float = 0.05
    max_factor: float = 20.0

    def _check(self) -> None:
        if not (math.isfinite(self.min_duration) and self.min_duration > 0):
            raise ValueError(f"{type(self).__name__}.min_duration must be finite and > 0 s, got {self.min_duration!r}")
        if not (math.isfinite(self.max_factor) and self.max_factor > 1):
            raise ValueError(f"{type(self).__name__}.max_factor must be finite and > 1, got {self.max_factor!r}")

    @property
    def optimizes_times(self) -> bool:
        return not isinstance(self, FixedTimes)


@dataclass(frozen=True)
class FixedTimes(TimeAllocation):
    """The segment durations are the waypoint times (or the ``durations`` given)."""


@dataclass(frozen=True)
class FixedTotalTime(TimeAllocation):
    """Optimize the segment durations for J, keeping their sum (Mellinger and Kumar's allocation).

    Attributes
    ----------
    total : float or None
        Total time [s] (finite, > 0, at least ``min_duration`` per segment); None: the sum
        of the initial durations.
    min_duration : float
        Shortest segment duration allowed [s] (finite, > 0; default 0.05).
    max_factor : float
        Longest segment duration allowed, as a multiple of its initial duration [-]
        (finite, > 1; default 20).

    Raises
    ------
    ValueError
        An attribute out of its range (the total's check against the segments is
        :class:`MinSnapProblem`'s).
    """

    total: float | None = None
    min_duration: float = 0.05
    max_factor: float = 20.0

    def __post_init__(self) -> None:
        self._check()
        if self.total is not None and not (math.isfinite(self.total) and self.total > 0):
            raise ValueError(f"FixedTotalTime.total must be finite and > 0 s, got {self.total!r}")


@dataclass(frozen=True)
class SnapTimeTradeoff(TimeAllocation):
    """Optimize the segment durations for J + rho * sum T_j.

    Attributes
    ----------
    rho : float
        Price of time [units of J per s] (finite, > 0; default 1): J is in m^2/s^7 (plus
        the yaw term).
    min_duration : float
        Shortest segment duration allowed [s] (finite, > 0; default 0.05).
    max_factor : float
        Longest segment duration allowed, as a multiple of its initial duration [-]
        (finite, > 1; default 20).

    Raises
    ------
    ValueError
        An attribute out of its range.
    """

    rho: float = 1.0
    min_duration: float = 0.05
    max_factor: float = 20.0

    def __post_init__(self) -> None:
        self._check()
        if not (math.isfinite(self.rho) and self.rho > 0):
            raise ValueError(f"SnapTimeTradeoff.rho must be finite and > 0, got {self.rho!r}")


@dataclass(frozen=True)
class MinimumTime(TimeAllocation):
    """The shortest total time within the feasibility limits (needs :class:`FeasibilityLimits`).

    Two phases.  1: minimize ``sum T_j / T_0 + regularization * J / J_0`` (T_0, J_0: the
    initial guess's) subject to the limits at the constraint points; the small snap term
    keeps the NLP well posed.  A minimum-time solution rides the limits and exploits the
    gaps between constraint points, so 2: minimize J with the total time fixed at
    ``(1 + slack)^m`` times phase 1's, m = 1, 2, ... until the dense re-check passes (at
    most ``max_tries``).  The result is the smoothest trajectory within the limits at a
    total time within that factor of the minimum found.

    Attributes
    ----------
    regularization : float
        Weight of the normalized snap cost J / J_0 in phase 1 [-] (finite, >= 0, default
        1e-6).
    slack : float
        Relative increase of the total time per phase-2 try [-] (finite, > 0, default 0.01).
    max_tries : int
        Phase-2 solves before giving up (>= 1, default 10).
    min_duration : float
        Shortest segment duration allowed [s] (finite, > 0; default 0.05).
    max_factor : float
        Longest segment duration allowed, as a multiple of its initial duration [-]
        (finite, > 1; default 20).

    Raises
    ------
    ValueError
        An attribute out of its range.
    """

    regularization: float = 1e-6
    slack: float = 0.01
    max_tries: int = 10
    min_duration: float = 0.05
    max_factor: float = 20.0

    def __post_init__(self) -> None:
        self._check()
        if not (math.isfinite(self.regularization) and self.regularization >= 0):
            raise ValueError(f"MinimumTime.regularization must be finite and >= 0, got {self.regularization!r}")
        if not (math.isfinite(self.slack) and self.slack > 0):
            raise ValueError(f"MinimumTime.slack must be finite and > 0, got {self.slack!r}")
        if isinstance(self.max_tries, bool) or not isinstance(self.max_tries, int) or self.max_tries < 1:
            raise ValueError(f"MinimumTime.max_tries must be an integer >= 1, got {self.max_tries!r}")


# ------------------------------------------------------------------ corridor
@dataclass(frozen=True, eq=False)
class Corridor:
    """Axis-aligned boxes that each segment's position must stay in, at sample points.

    Attributes
    ----------
    lower, upper : ndarray, shape (M, 3)
        Box of segment j [m], world axes (``-inf``/``inf`` for an open side).
    samples_per_segment : int
        Interior sample points per segment (s = 1/(N+1) .. N/(N+1)), >= 1.
    """

    lower: np.ndarray
    upper: np.ndarray
    samples_per_segment: int = 10

    def __post_init__(self) -> None:
        lo = np.array(self.lower, dtype=float)
        hi = np.array(self.upper, dtype=float)
        if lo.ndim != 2 or lo.shape[1] != 3 or hi.shape != lo.shape:
            raise ValueError(f"Corridor.lower and .upper must both have shape (M, 3), got {lo.shape} and {hi.shape}")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ValueError("Corridor bounds must not be nan (use -inf/inf for an open side)")
        if np.any(lo > hi):
            j, a = np.argwhere(lo > hi)[0]
            raise ValueError(f"Corridor of segment {j}: lower {'xyz'[a]} bound {lo[j, a]} > upper {hi[j, a]}")
        n = self.samples_per_segment
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"Corridor.samples_per_segment must be an integer >= 1, got {n!r}")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def around_segments(cls, waypoints: Waypoints, half_width: float, samples_per_segment: int = 10) -> Corridor:
        """The bounding box of each segment's end points grown by ``half_width`` [m] (> 0) on every side."""
        if not (math.isfinite(half_width) and half_width > 0):
            raise ValueError(f"corridor half_width must be finite and > 0 m, got {half_width!r}")
        p = waypoints.position
        lo = np.minimum(p[:-1], p[1:]) - half_width
        hi = np.maximum(p[:-1], p[1:]) + half_width
        return cls(lo, hi, samples_per_segment)

    @property
    def sample_s(self) -> np.ndarray:
        n = self.samples_per_segment
        return np.arange(1, n + 1) / (n + 1)


# ------------------------------------------------------------------ problem
@dataclass(frozen=True, eq=False)
class MinSnapProblem:
    """A minimum-snap problem (what to solve; :func:`solve` says how).

    Attributes
    ----------
    waypoints : Waypoints
        The course.  Its ``times`` are the segment times unless ``durations`` is given.
    durations : ndarray, shape (M,), or None
        Segment durations [s] (initial guess when they are optimized).  None: the
        waypoint times; without those, the waypoints' :meth:`~Waypoints.nominal_durations`
        (1 m/s) as an initial guess -- allowed only when the times are optimized.
    degree : int
        Polynomial degree n of every segment and channel (7 <= n <= 15).
    continuity : int
        Highest derivative continuous at interior waypoints, position and yaw (default 4:
        snap; 1 <= continuity <= n - 1).
    yaw_cost : YawCost
        Yaw derivative in the cost (default JERK).
    yaw_weight : float
        mu_psi > 0, weight of the yaw cost [m^2/s^7 per rad^2/s^(2k-1)]; it matters
        only when the channels are coupled (time allocation, feasibility).
    time_allocation : TimeAllocation
        :class:`FixedTimes` (default), :class:`FixedTotalTime`,
        :class:`SnapTimeTradeoff` or :class:`MinimumTime`.
    corridor : Corridor or None
    feasibility : FeasibilityLimits or None
        Rotor-speed (and optional thrust, tilt, body-rate) limits of the flat-output map.
    """

    waypoints: Waypoints
    durations: np.ndarray | None = None
    degree: int = 7
    continuity: int = 4
    yaw_cost: YawCost = YawCost.JERK
    yaw_weight: float = 1.0
    time_allocation: TimeAllocation = field(default_factory=FixedTimes)
    corridor: Corridor | None = None
    feasibility: FeasibilityLimits | None = None

    def __post_init__(self) -> None:
        wp = self.waypoints
        if not isinstance(wp, Waypoints):
            raise TypeError(f"MinSnapProblem.waypoints must be Waypoints, got {type(wp).__name__}")
        n = self.degree
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 7 <= n <= 15:
            raise ValueError(f"MinSnapProblem.degree must be an integer in [7, 15] (minimum snap needs 7), got {n!r}")
        c = self.continuity
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not 1 <= c <= n - 1:
            raise ValueError(f"MinSnapProblem.continuity must be an integer in [1, {n - 1}], got {c!r}")
        if not isinstance(self.yaw_cost, YawCost):
            raise TypeError(f"MinSnapProblem.yaw_cost must be a YawCost, got {self.yaw_cost!r}")
        if not (math.isfinite(self.yaw_weight) and self.yaw_weight > 0):
            raise ValueError(f"MinSnapProblem.yaw_weight must be finite and > 0, got {self.yaw_weight!r}")
        if not isinstance(self.time_allocation, TimeAllocation):
            raise TypeError(f"MinSnapProblem.time_allocation must be a TimeAllocation, got {self.time_allocation!r}")
        if self.corridor is not None and not isinstance(self.corridor, Corridor):
            raise TypeError(f"MinSnapProblem.corridor must be a Corridor or None, got {self.corridor!r}")
        if self.feasibility is not None and not isinstance(self.feasibility, FeasibilityLimits):
            raise TypeError(f"MinSnapProblem.feasibility must be FeasibilityLimits or None, got {self.feasibility!r}")
        if self.durations is not None:
            T = np.array(self.durations, dtype=float).reshape(-1)
            wp.with_durations(T)  # validates the count and positivity with a clear message
            T.setflags(write=False)
            object.__setattr__(self, "durations", T)
        elif wp.times is None and not self.time_allocation.optimizes_times:
            raise ValueError(
                "no segment times: give the waypoints times (a 't' column), or durations, "
                "or optimize the times (time_allocation=FixedTotalTime/SnapTimeTradeoff/MinimumTime)"
            )
        if isinstance(self.time_allocation, MinimumTime) and self.feasibility is None:
            raise ValueError("MinimumTime needs limits to be bounded: give feasibility=FeasibilityLimits(...)")
        if self.time_allocation.optimizes_times:
            _check_moving(wp)
        if isinstance(self.time_allocation, FixedTotalTime) and self.time_allocation.total is not None:
            if self.time_allocation.total < self.time_allocation.min_duration * wp.n_segments:
                raise ValueError(
                    f"FixedTotalTime.total = {self.time_allocation.total} s is shorter than "
                    f"{wp.n_segments} segments x min_duration {self.time_allocation.min_duration} s"
                )
        if self.corridor is not None:
            _check_corridor(self.corridor, wp)

    @property
    def n_segments(self) -> int:
        return self.waypoints.n_segments

    @cached_property
    def initial_durations(self) -> np.ndarray:
        """Segment durations [s]: given, from the waypoint times, or nominal (1 m/s)."""
        if self.durations is not None:
            T = np.array(self.durations)
        elif self.waypoints.times is not None:
            t = self.waypoints.times
            T = t[1:] - t[:-1]  # np.diff's floats
        else:
            T = self.waypoints.nominal_durations()
        ta = self.time_allocation
        if isinstance(ta, FixedTotalTime) and ta.total is not None:
            T = T * (ta.total / T.sum())
        T.setflags(write=False)
        return T

    @property
    def start_time(self) -> float:
        return 0.0 if self.waypoints.times is None else float(self.waypoints.times[0])

    def cost_order(self, channel: int) -> int:
        return 4 if channel < 3 else self.yaw_cost.value

    def cost_weight(self, channel: int) -> float:
        return 1.0 if channel < 3 else float(self.yaw_weight)

    @cached_property
    def _constraints(self) -> tuple[ConstraintSet, np.ndarray]:
        return constraint_set(self.waypoints, self.degree, self.continuity, tuple(self.cost_order(d) for d in range(4)))

    @property
    def constraint_set(self) -> ConstraintSet:
        """The equality constraints of the four channels, laid out to be evaluated together.

        Raises
        ------
        InfeasibleProblemError
            Fixed derivatives that over-determine a segment.
        """
        return self._constraints[0]

    @property
    def fixed_values(self) -> np.ndarray:
        """The values of every fix row (the order of :meth:`ConstraintSet.rhs`)."""
        return self._constraints[1]

    @property
    def channel_groups(self) -> tuple[ChannelGroup, ...]:
        """The channels grouped by shared pattern and cost order (one KKT factorization each)."""
        return self._constraints[0].groups

    @cached_property
    def structures(self) -> tuple[ChannelConstraints, ...]:
        """Equality constraints of each channel (x, y, z, psi).

        Channels whose fixed-derivative pattern is the same (usually x, y and z) share one
        :class:`~.constraints.ConstraintPattern`; only the values differ.

        Raises
        ------
        InfeasibleProblemError
            Fixed derivatives that over-determine a segment.
        """
        cs, values = self._constraints
        return channel_constraints(cs, values, tuple(self.cost_weight(d) for d in range(4)))

    def terms_at(self, T: np.ndarray) -> DurationTerms:
        """The constraint right-hand sides, A's values and the cost blocks at durations T."""
        return DurationTerms.build(self, T)


@dataclass(frozen=True, eq=False)
class DurationTerms:
    """What depends on the segment durations T: computed once per T, shared by a solve and its result.

    Built by :meth:`MinSnapProblem.terms_at`; the arrays are the solver's own, not to be modified.

    Attributes
    ----------
    T : ndarray, shape (M,)
        The durations [s].
    rhs : ndarray, shape (rows of all channels,)
        Right-hand sides of all rows (:meth:`~.constraints.ConstraintSet.rhs`), in the
        units of the control points: [m] on x, y, z rows, [rad] on psi rows (0 on
        continuity rows).
    values : ndarray, shape (nnz of all groups,)
        A's values of every group (:meth:`~.constraints.ConstraintSet.a_values`) [-].
    group_rhs : tuple of ndarray
        Per channel group: right-hand sides (channels, rows), a view of ``rhs`` [m] or [rad].
    group_values : tuple of ndarray
        Per channel group: A's values in canonical CSR order, a view of ``values`` [-].
    hessian : dict
        Unweighted cost blocks (M, n+1, n+1) [s^(1-2k)] per cost order k (see
        :func:`~.constraints.hessian_blocks`).
    t_ref : float
        Geometric mean of T [s] (the KKT system's Hessian scale).
    """

    T: np.ndarray
    rhs: np.ndarray
    values: np.ndarray
    group_rhs: tuple[np.ndarray, ...]
    group_values: tuple[np.ndarray, ...]
    hessian: dict
    t_ref: float

    @staticmethod
    def build(problem: MinSnapProblem, T: np.ndarray) -> DurationTerms:
        T = np.array(T, dtype=float)
        cs = problem.constraint_set
        rhs = cs.rhs(problem.fixed_values, T)
        values = cs.a_values(T)
        group_rhs, group_values = [], []
        hessian = {}
        for g, (r0, r1), (v0, v1) in zip(cs.groups, cs.blocks.rows, cs.blocks.nnz, strict=True):
            group_rhs.append(rhs[r0:r1].reshape(len(g.channels), -1))
            group_values.append(values[v0:v1])
            if g.k not in hessian:
                hessian[g.k] = hessian_blocks(g.pattern.n, g.k, T)
        logT = np.log(T)
        t_ref = float(np.exp(logT.sum() / logT.shape[0]))  # = exp(mean(log T)), the same float
        return DurationTerms(T, rhs, values, tuple(group_rhs), tuple(group_values), hessian, t_ref)


def _check_moving(wp: Waypoints) -> None:
    """Refuse a segment that need not move (a repeated point) when the times are optimized.

    Between two equal waypoints (position and yaw) whose derivatives are free or zero, the
    segment can stand still at no cost for any duration: its best duration is zero, and
    the NLP degenerates (IPOPT fails without a useful message).
    """
    same = np.all(wp.position[1:] == wp.position[:-1], axis=1) & (wp.psi[1:] == wp.psi[:-1])
    if not same.any():
        return
    still = np.ones(wp.n_points, dtype=bool)  # every fixed derivative is 0 (or free)
    for d, orders in ((0, (1, 2, 3)), (1, (1, 2, 3)), (2, (1, 2, 3)), (3, (1, 2))):
        for r in orders:
            v = wp.fixed(d, r)
            still &= np.isnan(v) | (v == 0)
    stuck = same & still[1:] & still[:-1]
    if stuck.any():
        j = int(np.argmax(stuck))
        x, y, z = wp.position[j]
        raise ValueError(
            f"{wp.describe(j)} and {wp.describe(j + 1)} are the same point (x, y, z = {x:g}, {y:g}, {z:g} m, psi = "
            f"{wp.psi[j]:g} rad): the segment between them need not move, so its best duration is zero and the "
            "segment times cannot be optimized; remove the repeated waypoint, or keep the times fixed to hover there"
        )


def _check_corridor(corridor: Corridor, wp: Waypoints) -> None:
    M = wp.n_segments
    if corridor.lower.shape[0] != M:
        raise ValueError(f"Corridor has {corridor.lower.shape[0]} boxes for {M} segments")
    p = wp.position
    for j in range(M):
        for i in (j, j + 1):
            out = (p[i] < corridor.lower[j]) | (p[i] > corridor.upper[j])
            if np.any(out):
                a = int(np.argmax(out))
                raise InfeasibleProblemError(
                    f"infeasible corridor: waypoint {i} ({'xyz'[a]} = {p[i, a]:g} m) lies outside the box of "
                    f"segment {j} ({'xyz'[a]} in [{corridor.lower[j, a]:g}, {corridor.upper[j, a]:g}] m), which "
                    "the segment must start or end in",
                    constraint=f"corridor of segment {j}, {'xyz'[a]}",
                    violation=float(max(corridor.lower[j, a] - p[i, a], p[i, a] - corridor.upper[j, a])),
                )


# ------------------------------------------------------------------ results
@dataclass(frozen=True, eq=False)
class MinSnapResult:
    """A solved minimum-snap problem.

    Attributes
    ----------
    trajectory : PolynomialTrajectory
        The reference (flat outputs up to snap at any times).
    control_points : ndarray, shape (M, 4, n+1)
        The solution: Bernstein control points of each segment and channel (x, y, z [m],
        psi [rad]).
    durations : ndarray, shape (M,)
        Segment durations [s] (optimized or fixed).
    cost : float
        J = J_position + yaw_weight * J_yaw [m^2/s^7] (see the module docstring).
    cost_position : float
        sum over x, y, z of integral |d^4 r/dt^4|^2 dt [m^2/s^7].
    cost_yaw : float
        integral (d^k psi/dt^k)^2 dt [rad^2/s^(2k-1)].
    backend : Backend
    solver : str
        "scipy splu (banded KKT)", a ``casadi.conic`` plugin, or "ipopt".
    status : str
        The solver's status.
    iterations : int
        Solver iterations (0 for the closed form; summed over refinements).
    refinements : int
        Feasibility re-solves after adding points where the dense check failed.
    constraint_points : int
        Feasibility sample points in the final solve (0 without limits).
    feasibility : FeasibilityCheck or None
        Dense re-check of the limits (None without limits).
    kkt_residual : float
        max |A b - b_rhs| of the equality constraints at the solution, over the rows of all
        channels (:func:`equality_residual`); the rows are scaled to the units of the
        control points, [m] for x, y, z and [rad] for psi.
    wall_time : float
        Solve time [s] (not reproducible; for information).
    problem : MinSnapProblem
    """

    trajectory: PolynomialTrajectory
    control_points: np.ndarray
    durations: np.ndarray
    cost: float
    cost_position: float
    cost_yaw: float
    backend: Backend
    solver: str
    status: str
    iterations: int
    refinements: int
    constraint_points: int
    feasibility: FeasibilityCheck | None
    kkt_residual: float
    wall_time: float
    problem: MinSnapProblem

    @property
    def total_time(self) -> float:
        """Sum of the segment durations [s]."""
        return float(np.sum(self.durations))


def costs(
    problem: MinSnapProblem, control_points: np.ndarray, T: np.ndarray, terms: DurationTerms | None = None
) -> tuple[float, float]:
    """The position and yaw costs of control points at durations T (unweighted).

    Parameters
    ----------
    problem : MinSnapProblem
        The problem (its degree and cost orders).
    control_points : ndarray, shape (M, 4, n+1)
        Bernstein control points of each segment and channel: x, y, z [m], psi [rad].
    T : ndarray, shape (M,)
        Segment durations [s] (> 0); only read when ``terms`` is None.
    terms : DurationTerms or None
        :meth:`MinSnapProblem.terms_at` T, when the caller has them (None: computed here).

    Returns
    -------
    J_position : float
        Sum over x, y, z of the integral of (d^4 r/dt^4)^2 [m^2/s^7].
    J_yaw : float
        Integral of (d^k psi/dt^k)^2, k the yaw cost order [rad^2/s^(2k-1)], without the
        yaw weight (the total cost is ``J_position + yaw_weight * J_yaw``).
    """
    blocks = (problem.terms_at(T) if terms is None else terms).hessian
    out = []
    for d in range(4):
        H = blocks[problem.cost_order(d)]  # unweighted blocks depend on the cost order only
        b = control_points[:, d, :]
        out.append(float(np.einsum("mi,mij,mj->", b, H, b)))
    return out[0] + out[1] + out[2], out[3]


def equality_residual(
    problem: MinSnapProblem,
    cp: np.ndarray,
    T: np.ndarray,
    tol: float = 1e-7,
    terms: DurationTerms | None = None,
) -> float:
    """Largest scaled residual max |A b - rhs| of the equality constraints at control points.

    Parameters
    ----------
    problem : MinSnapProblem
        The problem (its constraints).
    cp : ndarray, shape (M, 4, n+1)
        Bernstein control points of each segment and channel: x, y, z [m], psi [rad].
    T : ndarray, shape (M,)
        Segment durations [s] (> 0); only read when ``terms`` is None.
    tol : float
        Relative tolerance [-] (default 1e-7): a channel's rows may miss by up to ``tol (1 +
        max |rhs|)`` of that channel.
    terms : DurationTerms or None
        :meth:`MinSnapProblem.terms_at` T, when the caller has them (None: computed here).

    Returns
    -------
    float
        max |A b - rhs| over the rows of all channels, in the units of the control points
        ([m] on x, y, z rows, [rad] on psi rows; the rows are scaled to them).

    Raises
    ------
    InfeasibleProblemError
        A residual above ``tol`` times (1 + the largest right-hand side) of its channel,
        naming the row (the first such channel in x, y, z, psi order).
    """
    if terms is None:
        terms = problem.terms_at(T)
    cs = problem.constraint_set
    res = cs.residual(terms.values, terms.rhs, cp)
    absres = np.abs(res)
    worst = float(absres.max())
    if worst <= tol:  # within every channel's limit tol (1 + max |rhs|) (nan compares false)
        return worst
    starts = cs.blocks.starts
    largest = np.maximum.reduceat(absres, starts)  # per channel, in the order of cs.blocks.channels
    limit = tol * (1.0 + np.maximum.reduceat(np.abs(terms.rhs), starts))
    if not (largest <= limit).all():  # a violated row, or nan
        for d in range(4):
            r0, r1 = cs.blocks.channel_rows[d]
            r = res[r0:r1]
            i = int(np.argmax(absres[r0:r1]))
            lim = limit[cs.blocks.channels.index(d)]
            if not np.isfinite(r).all() or abs(r[i]) > lim:
                label = problem.structures[d].label(i)
                raise InfeasibleProblemError(
                    f"the equality constraints have no solution: {label} is violated by {r[i]:.3g} (scaled); "
                    "fixed derivatives over-determine the polynomials: raise the degree or free some derivatives",
                    constraint=label,
                    violation=float(r[i]),
                )
    return worst
