"""Rotor feasibility of a reference: limits and their dense re-check.

What a reference asks of the vehicle follows from the flat-output map (the generated
kernel ``flat_output_map``, :func:`flatctl.flatness.reference_inputs`): attitude R_T,
thrust p_T, body rates omega_T and the rotor speeds s_i that realize it exactly.  The
paper finds that both controllers break when the rotor speeds leave [0, s_max];
:class:`FeasibilityLimits` states the range a reference must keep (with a margin left
for feedback), and :func:`check_feasibility` checks it on a dense grid of times.

Speeds, not squared speeds, are the limits' unit: with margin m, a unidirectional
rotor must keep s_i in [m s_ref, (1 - m) s_max] (s_ref = s_max, or 2 s_hover when
s_max is infinite), a bidirectional one |s_i| <= (1 - m) s_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..vehicle.params import QuadParams
from .flat_output import Trajectory

__all__ = ["CHECK_CHUNK", "FeasibilityCheck", "FeasibilityLimits", "check_feasibility"]

#: Points evaluated at once by :func:`check_feasibility` (memory of the flat-output map's
#: intermediates, about 1 kB per point, independent of the course's length).
CHECK_CHUNK = 32768


@dataclass(frozen=True)
class FeasibilityLimits:
    """Limits a rotor-feasible reference keeps at every time.

    Attributes
    ----------
    params : QuadParams
        The vehicle (s_max, bidirectional rotors, Table I).
    margin : float
        Fraction of the rotor speed range kept free at each end, in [0, 0.5) (default
        0.05: s_i in [15, 285] rad/s for s_max = 300), left for the controller's feedback
        and for the violation between the constraint points.
    thrust_min, thrust_max : float or None
        Collective thrust bounds [N].  For bidirectional rotors ``thrust_min`` defaults
        to 0.1 m g (the flat-output map is singular at zero thrust).
    tilt_max : float or None
        Largest angle between the thrust axis k_B and world z [rad], in (0, pi/2).
    body_rate_max : float or None
        Bound on each body-rate component |omega_i| [rad/s] (> 0).
    heading_margin : float
        Lower bound on |(k x h_T) x k_B,T| [-] in [0, 1) (default 0.25), the distance from the
        singularity of eq. (i_b) (the thrust axis along k x h_T: rolled 90 degrees about
        the heading).  Near it the map's body rates and rotor speeds spike between
        constraint points; 0 disables the guard.
    samples_per_segment : int
        Constraint points per segment in the NLP (Chebyshev-Lobatto points
        s_k = (1 - cos(pi k/N))/2, k = 0..N-1, and the course's end), >= 2.
    check_points_per_segment : int
        Points per segment of the dense re-check (>= samples_per_segment).
    tolerance : float
        Accepted violation of the margined limits on the dense grid, as a fraction of each
        limit's scale [-] (s_max, m g, 1 rad, body_rate_max); beyond it, every local maximum of the
        violation on the grid becomes a constraint point and the NLP is solved again.
    max_refinements : int
        Largest number of such re-solves (>= 0).
    """

    params: QuadParams = field(default_factory=QuadParams)
    margin: float = 0.05
    thrust_min: float | None = None
    thrust_max: float | None = None
    tilt_max: float | None = None
    body_rate_max: float | None = None
    heading_margin: float = 0.25
    samples_per_segment: int = 12
    check_points_per_segment: int = 120
    tolerance: float = 1e-3
    max_refinements: int = 8

    def __post_init__(self) -> None:
        if not isinstance(self.params, QuadParams):
            raise TypeError(f"FeasibilityLimits.params must be QuadParams, got {self.params!r}")
        if not (math.isfinite(self.margin) and 0.0 <= self.margin < 0.5):
            raise ValueError(f"FeasibilityLimits.margin must lie in [0, 0.5), got {self.margin!r}")
        for name in ("thrust_min", "thrust_max", "body_rate_max"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"FeasibilityLimits.{name} must be None or finite and > 0, got {v!r}")
        if self.thrust_min is not None and self.thrust_max is not None and self.thrust_min >= self.thrust_max:
            raise ValueError(
                f"FeasibilityLimits.thrust_min ({self.thrust_min}) must be < thrust_max ({self.thrust_max})"
            )
        if self.thrust_max is not None and self.thrust_max <= self.params.hover_thrust:
            raise ValueError(
                f"FeasibilityLimits.thrust_max = {self.thrust_max} N cannot hold hover (m g = "
                f"{self.params.hover_thrust:.4g} N)"
            )
        if self.thrust_min is not None and self.thrust_min >= self.params.hover_thrust:
            raise ValueError(
                f"FeasibilityLimits.thrust_min = {self.thrust_min} N must be below hover (m g = "
                f"{self.params.hover_thrust:.4g} N)"
            )
        if not (math.isfinite(self.heading_margin) and 0.0 <= self.heading_margin < 1.0):
            raise ValueError(f"FeasibilityLimits.heading_margin must lie in [0, 1), got {self.heading_margin!r}")
        if self.tilt_max is not None and not (0 < self.tilt_max < math.pi / 2):
            raise ValueError(f"FeasibilityLimits.tilt_max must lie in (0, pi/2) rad, got {self.tilt_max!r}")
        for name, lo in (("samples_per_segment", 2), ("check_points_per_segment", 2), ("max_refinements", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"FeasibilityLimits.{name} must be an integer >= {lo}, got {v!r}")
        if self.check_points_per_segment < self.samples_per_segment:
            raise ValueError("FeasibilityLimits.check_points_per_segment must be >= samples_per_segment")
        if not (math.isfinite(self.tolerance) and self.tolerance >= 0):
            raise ValueError(f"FeasibilityLimits.tolerance must be finite and >= 0, got {self.tolerance!r}")
        lo, hi = self.speed_bounds
        if self.params.bidirectional is False and not lo < self.params.s_hover < hi:
            raise ValueError(
                f"FeasibilityLimits.margin = {self.margin} leaves rotor speeds [{lo:.4g}, {hi:.4g}] rad/s, which "
                f"exclude hover ({self.params.s_hover:.4g} rad/s)"
            )

    # -------------------------------------------------------------- derived bounds
    @property
    def speed_reference(self) -> float:
        """s_ref [rad/s]: s_max, or 2 s_hover when s_max is infinite (scale of the speed margin)."""
        p = self.params
        return p.s_max if math.isfinite(p.s_max) else 2.0 * p.s_hover

    @property
    def speed_bounds(self) -> tuple[float, float]:
        """(lowest, highest) rotor speed allowed [rad/s] after the margin."""
        p = self.params
        hi = (1.0 - self.margin) * p.s_max
        lo = -hi if p.bidirectional else self.margin * self.speed_reference
        return lo, hi

    @property
    def u_bounds(self) -> tuple[float, float]:
        """Bounds on the signed squared speed u = s|s| [rad^2/s^2]."""
        lo, hi = self.speed_bounds
        return math.copysign(lo * lo, lo), hi * hi

    @property
    def effective_thrust_min(self) -> float | None:
        """thrust_min, or 0.1 m g for bidirectional rotors when not given [N]."""
        if self.thrust_min is None and self.params.bidirectional:
            return 0.1 * self.params.hover_thrust
        return self.thrust_min

    def describe(self) -> str:
        lo, hi = self.speed_bounds
        parts = [
            f"rotor speeds in [{lo:.4g}, {hi:.4g}] rad/s (margin {self.margin:g} of s_max = "
            f"{self.params.s_max:g} rad/s)"
        ]
        tmin = self.effective_thrust_min
        if tmin is not None or self.thrust_max is not None:
            parts.append(f"thrust in [{tmin or 0:.4g}, {self.thrust_max if self.thrust_max else math.inf:.4g}] N")
        if self.tilt_max is not None:
            parts.append(f"tilt <= {math.degrees(self.tilt_max):.4g} deg")
        if self.body_rate_max is not None:
            parts.append(f"|omega_i| <= {self.body_rate_max:.4g} rad/s")
        if self.heading_margin > 0:
            parts.append(f"|(k x h) x k_B| >= {self.heading_margin:g}")
        return "; ".join(parts)


@dataclass(frozen=True, eq=False)
class FeasibilityCheck:
    """Dense re-check of a reference against :class:`FeasibilityLimits`.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Check times [s] (``check_points_per_segment`` per segment, both ends included).
    s : ndarray, shape (K, 4)
        Rotor speeds of the flat-output map [rad/s].
    p : ndarray, shape (K,)
        Thrust [N].
    tilt : ndarray, shape (K,)
        Angle between k_B and world z [rad].
    omega : ndarray, shape (K, 3)
        Body rates [rad/s].
    norm_kxk : ndarray, shape (K,)
        |(k x h_T) x k_B,T|, distance from the singularity of eq. (i_b) [-].
    violation : float
        Largest violation of the margined limits, as a fraction of the limit's scale [-]
        (<= 0: every limit holds everywhere on the grid).
    worst : str
        The most violated (or, when all hold, the tightest) limit, with its time.
    worst_time : float
        Its time [s].
    rotor_range_violation : float
        Largest excursion of the rotor speeds outside the vehicle's own range
        ([0, s_max] or [-s_max, s_max], no margin) [rad/s] (<= 0: inside).
    limits : FeasibilityLimits
    """

    t: np.ndarray
    s: np.ndarray
    p: np.ndarray
    tilt: np.ndarray
    omega: np.ndarray
    norm_kxk: np.ndarray
    violation: float
    worst: str
    worst_time: float
    rotor_range_violation: float
    limits: FeasibilityLimits

    @property
    def ok(self) -> bool:
        """Every limit holds on the grid within ``limits.tolerance``."""
        return self.violation <= self.limits.tolerance

    @property
    def s_min(self) -> float:
        return float(np.min(self.s))

    @property
    def s_max(self) -> float:
        return float(np.max(self.s))


def _grid(traj: Trajectory, per_segment: int) -> np.ndarray:
    bp = getattr(traj, "waypoint_times", None)
    if bp is None:
        return np.linspace(0.0, traj.duration, per_segment + 1)
    s = np.linspace(0.0, 1.0, per_segment + 1)[:-1]
    t = (bp[:-1, None] + np.diff(bp)[:, None] * s).reshape(-1)
    return np.concatenate([t, bp[-1:]])


def violations(
    limits: FeasibilityLimits, s: np.ndarray, p: np.ndarray, tilt: np.ndarray, omega: np.ndarray, norm_kxk: np.ndarray
):
    """Normalized violations (K, C) of each limit and their labels (C,)."""
    lo, hi = limits.speed_bounds
    cols, labels = [], []
    scale = limits.speed_reference
    for i in range(4):
        cols.append((lo - s[:, i]) / scale)
        labels.append(f"rotor {i + 1} speed >= {lo:.4g} rad/s")
        if math.isfinite(hi):
            cols.append((s[:, i] - hi) / scale)
            labels.append(f"rotor {i + 1} speed <= {hi:.4g} rad/s")
    mg = limits.params.hover_thrust
    tmin = limits.effective_thrust_min
    if tmin is not None:
        cols.append((tmin - p) / mg)
        labels.append(f"thrust >= {tmin:.4g} N")
    if limits.thrust_max is not None:
        cols.append((p - limits.thrust_max) / mg)
        labels.append(f"thrust <= {limits.thrust_max:.4g} N")
    if limits.tilt_max is not None:
        cols.append(tilt - limits.tilt_max)
        labels.append(f"tilt <= {math.degrees(limits.tilt_max):.4g} deg")
    if limits.body_rate_max is not None:
        for a in range(3):
            cols.append((np.abs(omega[:, a]) - limits.body_rate_max) / limits.body_rate_max)
            labels.append(f"|omega_{'xyz'[a]}| <= {limits.body_rate_max:.4g} rad/s")
    if limits.heading_margin > 0:
        cols.append(limits.heading_margin - norm_kxk)
        labels.append(f"|(k x h) x k_B| >= {limits.heading_margin:g} (eq. i_b singular at 0)")
    return np.stack(cols, 1), labels


def check_feasibility(
    trajectory: Trajectory, limits: FeasibilityLimits, points_per_segment: int | None = None
) -> FeasibilityCheck:
    """Check a single (unbatched) reference against ``limits`` on a dense grid.

    Parameters
    ----------
    trajectory : Trajectory
        batch_shape ().  A :class:`~flatctl.trajectories.PolynomialTrajectory` is sampled
        per segment; any other trajectory uniformly over [0, duration].
    limits : FeasibilityLimits
        The limits, with their margins, and the vehicle whose flat-output map
        (:func:`flatctl.flatness.reference_inputs`) gives rotor speeds, thrust and body rates.
    points_per_segment : int, optional
        Grid points per segment (per waypoint interval for a polynomial trajectory, else over
        the whole duration), >= 2; default ``limits.check_points_per_segment``.

    Returns
    -------
    FeasibilityCheck
        The rotor speeds [rad/s], thrust [N], tilt [rad], body rates [rad/s] and heading
        distance [-] on the grid, the largest normalized violation [-] and where it occurs.

    Raises
    ------
    ValueError
        A batched trajectory, or ``points_per_segment < 2``.
    """
    from ..flatness import reference_inputs

    if trajectory.batch_shape != ():
        raise ValueError("check_feasibility takes one trajectory (batch_shape ())")
    n = limits.check_points_per_segment if points_per_segment is None else int(points_per_segment)
    if n < 2:
        raise ValueError(f"points_per_segment must be >= 2, got {n}")
    t = _grid(trajectory, n)
    K = t.shape[0]
    s = np.empty((K, 4))
    p = np.empty(K)
    tilt = np.empty(K)
    omega = np.empty((K, 3))
    norm_kxk = np.empty(K)
    worst = (-np.inf, 0, 0)  # (violation, point, limit)
    labels: list[str] = []
    # in chunks: the map's intermediates (~1 kB per point) stay small for long courses
    for a in range(0, K, CHECK_CHUNK):
        b = min(a + CHECK_CHUNK, K)
        ref = reference_inputs(trajectory.flat_output(t[a:b]), limits.params)
        s[a:b], p[a:b], omega[a:b], norm_kxk[a:b] = ref.s, ref.p, ref.omega, ref.norm_kxk
        tilt[a:b] = np.arccos(np.clip(ref.R[:, 2, 2], -1.0, 1.0))
        V, labels = violations(limits, s[a:b], p[a:b], tilt[a:b], omega[a:b], norm_kxk[a:b])
        V = np.where(np.isfinite(V), V, np.inf)
        k, c = np.unravel_index(int(np.argmax(V)), V.shape)
        if V[k, c] > worst[0]:  # the first point of the largest violation, as one argmax over all points
            worst = (float(V[k, c]), a + int(k), int(c))
    violation, k, c = worst
    if limits.params.bidirectional:
        out = np.abs(s) - limits.params.s_max
    else:
        out = np.maximum(-s, s - limits.params.s_max)
    return FeasibilityCheck(
        t=t,
        s=s,
        p=p,
        tilt=tilt,
        omega=omega,
        norm_kxk=norm_kxk,
        violation=violation,
        worst=f"{labels[c]} at t = {t[k]:.4g} s",
        worst_time=float(t[k]),
        rotor_range_violation=float(np.max(out)),
        limits=limits,
    )
