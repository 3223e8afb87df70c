"""Minimum-snap reference trajectories through waypoints (CasADi and a closed-form KKT solver).

The problem (Mellinger and Kumar [1]_; yaw as a fourth flat output): piecewise
polynomials of degree n >= 7 in x, y, z and psi through waypoints at times
t_0 < t_1 < ... < t_M, minimizing

    J = sum_{d in x,y,z} integral (d^4 r_d / dt^4)^2 dt  +  mu_psi integral (d^k psi / dt^k)^2 dt

(k = 3, yaw jerk, by default; k = 2, yaw acceleration, as in [1]_), subject to

* the waypoints: every segment starts and ends at its waypoints;
* continuity of the derivatives up to ``continuity`` (default 4: snap) at every
  interior waypoint, for position and yaw;
* boundary conditions: rest at both ends (velocity, acceleration and jerk zero; yaw
  rate and acceleration zero) unless the waypoints give other values;
* optionally, derivatives fixed at waypoints (velocity, acceleration, jerk, yaw rate,
  yaw acceleration);
* optionally, corridor boxes sampled along each segment (:class:`Corridor`);
* optionally, rotor feasibility at sample points (:class:`FeasibilityLimits`): the
  rotor speeds of the flat-output map (eqs. i_b, proj_1, om_k, proj_2, rotational,
  rotors of the paper, the generated kernel ``flat_output_map`` on CasADi symbols) stay
  in [0, s_max] with a margin, and optionally thrust, tilt and body-rate limits.  The
  paper's main finding is that both controllers break when the rotor bounds are hit:
  such a reference respects them by construction.

Segment times are fixed (:class:`FixedTimes`), or optimized as a CasADi NLP: with the
total kept (:class:`FixedTotalTime`), trading snap against time (J + rho sum T_j,
:class:`SnapTimeTradeoff`), or the shortest total time within the limits
(:class:`MinimumTime`).

Backends (:class:`Backend`): the equality-constrained QP (fixed times, no corridor, no
limits) is solved in closed form by the sparse KKT system, banded in the segment order
(:attr:`Backend.KKT`, the default for that case), or as a CasADi QP with a solver that
ships in the CasADi wheel (:attr:`Backend.CASADI_QP`, :class:`QPSolver`, also for
corridors); everything nonlinear (time allocation, feasibility) is a CasADi NLP solved
by IPOPT (:attr:`Backend.CASADI_NLP`).  The KKT and CasADi solutions agree to 1e-8
(``tests/test_minsnap.py``).

Each segment is a Bernstein form in normalized time (:mod:`.polynomial`); the
unknowns are its control points.  The result is a :class:`PolynomialTrajectory`: flat
outputs and their derivatives up to snap at any times, like the helix, so every
controller and the simulator accept it.

References
----------
.. [1] D. Mellinger and V. Kumar, "Minimum snap trajectory generation and control for
   quadrotors", ICRA 2011.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .feasibility import FeasibilityCheck, FeasibilityLimits, check_feasibility
from .polynomial import (
    PiecewisePolynomial,
    PolynomialTrajectory,
    bernstein_derivative_rows,
    cost_matrix,
    endpoint_rows,
    falling_factorial,
)
from .waypoints import Waypoints

__all__ = [
    "Backend",
    "Corridor",
    "FixedTimes",
    "FixedTotalTime",
    "InfeasibleProblemError",
    "MinSnapProblem",
    "MinSnapResult",
    "MinimumTime",
    "QPSolver",
    "SnapTimeTradeoff",
    "TimeAllocation",
    "YawCost",
    "minimum_snap",
    "solve",
]

#: Names of the four channels (x, y, z [m]; psi [rad]).
CHANNELS = ("x", "y", "z", "psi")
_DERIV_NAMES = ("position", "velocity", "acceleration", "jerk", "snap", "crackle", "pop")
_YAW_DERIV_NAMES = ("yaw", "yaw rate", "yaw acceleration", "yaw jerk", "yaw snap", "yaw d5", "yaw d6")


class InfeasibleProblemError(ValueError):
    """The problem has no solution; the message says which constraint fails.

    Attributes
    ----------
    constraint : str
        The constraint that could not be met (most violated at the solver's last iterate).
    violation : float
        How much it is violated, in the constraint's own units (stated in ``constraint``).
    """

    def __init__(self, message: str, constraint: str = "", violation: float = math.nan) -> None:
        super().__init__(message)
        self.constraint = constraint
        self.violation = violation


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
        Total time [s]; None: the sum of the initial durations.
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
        Price of time [units of J per s] (> 0): J is in m^2/s^7 (plus the yaw term).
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
        Weight of the normalized snap cost in phase 1 (>= 0, default 1e-6).
    slack : float
        Relative increase of the total time per phase-2 try (> 0, default 0.01).
    max_tries : int
        Phase-2 solves before giving up (>= 1, default 10).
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
            T = np.diff(self.waypoints.times)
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
    def structures(self) -> tuple[_Structure, ...]:
        """Constraint structure of each channel (x, y, z, psi).

        Channels whose fixed-derivative pattern is the same (usually x, y and z) share one
        row pattern; only the values differ.
        """
        shared: dict = {}
        return tuple(_Structure.build(self, d, shared) for d in range(4))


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


# ------------------------------------------------------------------ constraint structure
@dataclass(frozen=True, eq=False)
class _Structure:
    """Equality constraints of one channel: rows in waypoint order (banded KKT).

    Row kinds: *fix* rows ``E[end, r] @ b_seg = value * T_seg^r / (n!/(n-r)!)`` (a value
    or derivative at a segment end) and *continuity* rows
    ``a_L E[1, r] @ b_left - a_R E[0, r] @ b_right = 0`` with
    ``a_L = (T_R/T_L)^(r/2)``, ``a_R = (T_L/T_R)^(r/2)`` (derivative r equal on both
    sides, both sides scaled by (T_L T_R)^(r/2) for conditioning).
    """

    channel: int
    n: int
    M: int
    k: int
    weight: float
    # per row
    node: np.ndarray
    is_cont: np.ndarray
    seg: np.ndarray  # fix: the segment; continuity: the left segment
    end: np.ndarray  # fix: 0 start, 1 end of seg; continuity: -1
    order: np.ndarray
    value: np.ndarray  # fix rows (0 for continuity)
    # nonzeros of A at T = 1: (row, col, value, side) with side 0 fix, 1 left, 2 right
    nz_row: np.ndarray
    nz_col: np.ndarray
    nz_val: np.ndarray
    nz_side: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n_rows(self) -> int:
        return self.node.shape[0]

    @property
    def n_vars(self) -> int:
        return self.M * (self.n + 1)

    @cached_property
    def pattern_key(self) -> tuple:
        """Channels with equal keys share A's pattern and values and H (one KKT factorization)."""
        return (self.n, self.k, self.is_cont.tobytes(), self.seg.tobytes(), self.end.tobytes(), self.order.tobytes())

    def label(self, i: int) -> str:
        """What row i of the constraints says, in words."""
        name = CHANNELS[self.channel]
        dname = (_DERIV_NAMES if self.channel < 3 else _YAW_DERIV_NAMES)[int(self.order[i])]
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

    @staticmethod
    def build(problem: MinSnapProblem, d: int, shared: dict | None = None) -> _Structure:
        wp = problem.waypoints
        n, M, c = problem.degree, wp.n_segments, problem.continuity
        R = 3 if d < 3 else 2  # highest order that can be fixed
        fixed = np.column_stack(
            [wp.position[:, d] if d < 3 else wp.psi] + [wp.fixed(d, r) for r in range(1, R + 1)]
        )  # (P, R+1), order 0 = value
        key = (R, np.isnan(fixed).tobytes())
        pat = None if shared is None else shared.get(key)
        if pat is None:
            pat = _pattern(n, M, c, R, np.isnan(fixed))
            _check_determined(problem, d, pat["node"], pat["is_cont"], pat["order"])
            if shared is not None:
                shared[key] = pat
        value = np.where(pat["is_cont"], 0.0, fixed[pat["node"], pat["order"] * ~pat["is_cont"]])
        return _Structure(
            channel=d,
            n=n,
            M=M,
            k=problem.cost_order(d),
            weight=problem.cost_weight(d),
            value=value,
            **{f: pat[f] for f in ("node", "is_cont", "seg", "end", "order", "nz_row", "nz_col", "nz_val", "nz_side")},
        )

    # -------------------------------------------------------------- numeric assembly
    def row_factors(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """a_L, a_R per row (1 for fix rows)."""
        aL = np.ones(self.n_rows)
        aR = np.ones(self.n_rows)
        ci = self.is_cont
        TL = T[self.seg[ci]]
        TR = T[self.seg[ci] + 1]
        h = 0.5 * self.order[ci]
        aL[ci] = (TR / TL) ** h
        aR[ci] = (TL / TR) ** h
        return aL, aR

    def A_values(self, T: np.ndarray) -> np.ndarray:
        """Values of A's nonzeros (``nz_row``, ``nz_col``) at durations T."""
        aL, aR = self.row_factors(T)
        side = self.nz_side
        return self.nz_val * np.where(side == 0, 1.0, np.where(side == 1, aL[self.nz_row], -aR[self.nz_row]))

    def A(self, T: np.ndarray) -> sp.csr_matrix:
        """Equality constraint matrix at durations T, shape (rows, M (n+1)) (the last one is cached)."""
        key = np.asarray(T, dtype=float).tobytes()
        hit = self._cache.get("A")
        if hit is not None and hit[0] == key:
            return hit[1]
        A = sp.csr_matrix((self.A_values(T), (self.nz_row, self.nz_col)), shape=(self.n_rows, self.n_vars))
        self._cache["A"] = (key, A)
        return A

    @cached_property
    def _fac(self) -> np.ndarray:
        return np.array([float(falling_factorial(self.n, r)) for r in range(self.n + 1)])

    def b(self, T: np.ndarray) -> np.ndarray:
        """Right-hand side at durations T, shape (rows,)."""
        fi = ~self.is_cont
        out = np.zeros(self.n_rows)
        out[fi] = self.value[fi] * T[self.seg[fi]] ** self.order[fi] / self._fac[self.order[fi]]
        return out

    def hessian_blocks(self, T: np.ndarray, weighted: bool = True) -> np.ndarray:
        """Per-segment blocks (M, n+1, n+1) of the cost: J_d = sum_j b_j @ H_j @ b_j.

        ``weighted``: times the channel's weight (1 for x, y, z; yaw_weight for psi).
        """
        fac = float(falling_factorial(self.n, self.k))
        Q = cost_matrix(self.n, self.k)
        w = self.weight if weighted else 1.0
        return (w * fac**2) * T[:, None, None] ** (1 - 2 * self.k) * Q


def _pattern(n: int, M: int, c: int, R: int, free: np.ndarray) -> dict:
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
    return {
        "node": node,
        "is_cont": is_cont,
        "seg": seg,
        "end": end,
        "order": order,
        "nz_row": nz_row[keep],
        "nz_col": nz_col[keep],
        "nz_val": nz_val[keep],
        "nz_side": nz_side[keep],
    }


def _check_determined(problem: MinSnapProblem, d: int, node, is_cont, order) -> None:
    """Refuse fixed derivatives that over-determine adjacent segments (no solution)."""
    n, M, c = problem.degree, problem.n_segments, problem.continuity
    f = ~is_cont & (order > 0)
    pairs = np.unique(node[f] * 64 + order[f])  # distinct (waypoint, order) fixed
    count = np.bincount(pairs // 64, minlength=M + 1)
    low = np.bincount(pairs[(pairs % 64) <= c] // 64, minlength=M + 1)  # fixed orders <= continuity
    pinned = 2 + count[:-1] + count[1:]
    if np.any(pinned > n + 1):
        j = int(np.argmax(pinned > n + 1))
        raise InfeasibleProblemError(
            f"{CHANNELS[d]}: segment {j} has {pinned[j]} end conditions for {n + 1} polynomial coefficients "
            f"(degree {n}); raise the degree or leave some derivatives free",
            constraint=f"{CHANNELS[d]}: end conditions of segment {j}",
        )
    full = pinned == n + 1
    bad = np.flatnonzero(full[:-1] & full[1:] & (low[1:M] < c)) + 1
    if bad.size:
        i = int(bad[0])
        fixed_here = set((pairs[pairs // 64 == i] % 64).tolist())
        r = min(q for q in range(1, c + 1) if q not in fixed_here)
        name = (_DERIV_NAMES if d < 3 else _YAW_DERIV_NAMES)[r]
        raise InfeasibleProblemError(
            f"{CHANNELS[d]}: segments {i - 1} and {i} are both fully determined by the derivatives fixed at "
            f"their ends (degree {n}: {n + 1} coefficients each), so the {name} cannot also be continuous at "
            f"waypoint {i}; raise the degree (e.g. degree={n + 2}) or leave a derivative free at waypoints "
            f"{i - 1}..{i + 1}",
            constraint=f"{CHANNELS[d]}: continuity of the {name} at waypoint {i}",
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
        J = J_position + yaw_weight * J_yaw (see the module docstring).
    cost_position : float
        sum over x, y, z of integral |d^4 r/dt^4|^2 dt [m^2/s^7].
    cost_yaw : float
        integral (d^k psi/dt^k)^2 dt [rad^2/s^(2k-1)].
    backend : Backend
    solver : str
        "scipy splu (KKT)", a ``casadi.conic`` plugin, or "ipopt".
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
        max |A b - b_rhs| of the equality constraints at the solution (scaled rows).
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


def costs(problem: MinSnapProblem, control_points: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """(J_position [m^2/s^7], J_yaw) of control points (M, 4, n+1) at durations T."""
    out = []
    for d, st in enumerate(problem.structures):
        H = st.hessian_blocks(T, weighted=False)
        b = control_points[:, d, :]
        out.append(float(np.einsum("mi,mij,mj->", b, H, b)))
    return out[0] + out[1] + out[2], out[3]


def _make_result(
    problem, cp, T, backend, solver, status, iterations, wall, refinements=0, points=0, feasibility=None
) -> MinSnapResult:
    t = problem.start_time + np.concatenate([[0.0], np.cumsum(T)])
    traj = PolynomialTrajectory(PiecewisePolynomial(t, cp))
    res = _check_equalities(problem, cp, T)
    Jp, Jy = costs(problem, cp, T)
    if problem.feasibility is not None and feasibility is None:
        feasibility = check_feasibility(traj, problem.feasibility)
    cp = np.array(cp)
    cp.setflags(write=False)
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


# ------------------------------------------------------------------ KKT (closed form)
def _kkt_order(st: _Structure) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the variables and multipliers in the banded KKT ordering.

    Unknowns are sorted by a key: multipliers of the rows at waypoint i get 2 i, the
    control points of segment j get 2 j + 1, so every row couples only neighbouring
    blocks and the KKT matrix is banded (bandwidth ~ n + 1 + rows per waypoint).
    """
    nc = st.n + 1
    key = np.concatenate([2 * (np.arange(st.n_vars) // nc) + 1, 2 * st.node])
    perm = np.argsort(key, kind="stable")  # perm[new] = old
    pos = np.empty_like(perm)
    pos[perm] = np.arange(perm.shape[0])  # pos[old] = new
    return pos[: st.n_vars], pos[st.n_vars :]


def _kkt_matrix(st: _Structure, T: np.ndarray) -> sp.csc_matrix:
    nc = st.n + 1
    nv = st.n_vars
    pos_x, pos_l = _kkt_order(st)
    Tref = float(np.exp(np.mean(np.log(T))))
    # Hessian scaled by its geometric-mean segment (same minimizer)
    Hb = st.hessian_blocks(T, weighted=False) * (Tref ** (2 * st.k - 1) / falling_factorial(st.n, st.k) ** 2)
    ii, jj = np.meshgrid(np.arange(nc), np.arange(nc), indexing="ij")
    rows_h = (np.arange(st.M)[:, None, None] * nc + ii).reshape(-1)
    cols_h = (np.arange(st.M)[:, None, None] * nc + jj).reshape(-1)
    A = st.A(T).tocoo()
    r = np.concatenate([pos_x[rows_h], pos_l[A.row], pos_x[A.col]])
    c = np.concatenate([pos_x[cols_h], pos_x[A.col], pos_l[A.row]])
    v = np.concatenate([2.0 * Hb.reshape(-1), A.data, A.data])
    N = nv + st.n_rows
    return sp.csc_matrix((v, (r, c)), shape=(N, N))


def _solve_kkt(problem: MinSnapProblem, T: np.ndarray) -> tuple[np.ndarray, int]:
    """Control points (M, 4, n+1) of the equality-constrained QP at durations T."""
    M, nc = problem.n_segments, problem.degree + 1
    cp = np.empty((M, 4, nc))
    groups: dict[tuple, list[int]] = {}
    for d, st in enumerate(problem.structures):
        groups.setdefault(st.pattern_key, []).append(d)
    for chans in groups.values():
        st = problem.structures[chans[0]]
        K = _kkt_matrix(st, T)
        pos_x, pos_l = _kkt_order(st)
        rhs = np.zeros((K.shape[0], len(chans)))
        for q, d in enumerate(chans):
            rhs[pos_l, q] = problem.structures[d].b(T)
        try:
            lu = spla.splu(K, permc_spec="NATURAL", diag_pivot_thresh=1.0)
        except RuntimeError as exc:  # exactly singular
            raise InfeasibleProblemError(
                f"{', '.join(CHANNELS[d] for d in chans)}: the equality constraints are inconsistent or the KKT system "
                f"is singular ({exc}); fixed derivatives over-determine the polynomials: raise the degree or free "
                "some derivatives",
                constraint="equality constraints",
            ) from exc
        x = lu.solve(rhs)
        x += lu.solve(rhs - K @ x)  # one step of iterative refinement
        for q, d in enumerate(chans):
            cp[:, d, :] = x[pos_x, q].reshape(M, nc)
    return cp, len(groups)


def _check_equalities(problem: MinSnapProblem, cp: np.ndarray, T: np.ndarray, tol: float = 1e-7) -> float:
    """Largest scaled residual of the equality constraints; raise if they do not hold."""
    worst = 0.0
    for d, st in enumerate(problem.structures):
        rhs = st.b(T)
        res = st.A(T) @ cp[:, d, :].reshape(-1) - rhs
        scale = 1.0 + np.max(np.abs(rhs), initial=0.0)
        i = int(np.argmax(np.abs(res)))
        if not np.all(np.isfinite(res)) or abs(res[i]) > tol * scale:
            raise InfeasibleProblemError(
                f"the equality constraints have no solution: {st.label(i)} is violated by {res[i]:.3g} (scaled); "
                "fixed derivatives over-determine the polynomials: raise the degree or free some derivatives",
                constraint=st.label(i),
                violation=float(res[i]),
            )
        worst = max(worst, float(abs(res[i])))
    return worst


# ------------------------------------------------------------------ CasADi QP
def _to_casadi(A: sp.spmatrix):
    import casadi as ca

    A = sp.csc_matrix(A)
    A.sum_duplicates()
    A.sort_indices()
    # lists, not numpy arrays: SWIG converts a list ~30x faster
    sparsity = ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist())
    return ca.DM(sparsity, A.data)


_QP_OPTIONS = {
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


def _qp_matrices(problem: MinSnapProblem, T: np.ndarray):
    """Block-diagonal QP over the four channels: H, A, lba, uba, labels; variables (d, j, i).

    The objective is 1/2 x' H x (CasADi's convention) up to a positive factor per channel.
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


def _solve_casadi_qp(problem: MinSnapProblem, T: np.ndarray, qp_solver: QPSolver) -> tuple[np.ndarray, str, int]:
    import casadi as ca

    H, A, lba, uba, labels = _qp_matrices(problem, T)
    Hc, Ac = _to_casadi(H), _to_casadi(A)
    opts = {"error_on_fail": False, **_QP_OPTIONS[qp_solver]}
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


# ------------------------------------------------------------------ dispatch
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
    T = np.array(problem.initial_durations)
    t0 = time.perf_counter()
    if backend is Backend.KKT:
        cp, groups = _solve_kkt(problem, T)
        return _make_result(problem, cp, T, backend, "scipy splu (banded KKT)", "solved", 0, time.perf_counter() - t0)
    if backend is Backend.CASADI_QP:
        cp, status, iters = _solve_casadi_qp(problem, T, qp_solver)
        return _make_result(problem, cp, T, backend, qp_solver.value, status, iters, time.perf_counter() - t0)
    from ._minsnap_nlp import solve_nlp

    out = solve_nlp(problem, T)
    return _make_result(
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

    ``options`` are the other :class:`MinSnapProblem` fields (degree, continuity,
    yaw_cost, yaw_weight, time_allocation, corridor, feasibility).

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
