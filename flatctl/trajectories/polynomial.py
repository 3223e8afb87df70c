"""Piecewise polynomials in Bernstein form and the polynomial reference trajectory.

Segment j of a piecewise polynomial spans [t_j, t_j+1] (duration T_j) and is written in
normalized time s = (t - t_j) / T_j in [0, 1] on the Bernstein basis of degree n,

    p_j(t) = sum_i b_ji B_i,n(s),   B_i,n(s) = C(n, i) s^i (1 - s)^(n - i),

with control points b_ji (same units as p).  The r-th time derivative is
T_j^-r d^r p_j / ds^r.  The Bernstein form keeps the minimum-snap problems well
conditioned for any segment durations: the control points have the size of the
positions themselves (the convex-hull property), whereas monomial coefficients of a
septic grow like k! (e.g. the paper's sigma has monomial coefficients up to 84).

Basis tables (derivative rows at the segment ends, cost matrices, the change to the
monomial basis) are computed once per degree in exact rational arithmetic.

:class:`PolynomialTrajectory` is a :class:`~flatctl.trajectories.Trajectory` whose
channels are x, y, z [m] and the (unwrapped) yaw psi [rad]: the result of
:func:`flatctl.trajectories.minsnap.minimum_snap`.
"""

from __future__ import annotations

import json
import os
import tempfile
from fractions import Fraction
from functools import cache
from math import comb, factorial
from pathlib import Path

import numpy as np

from ..so3 import wrap_angle
from .flat_output import FlatOutput, Trajectory

__all__ = [
    "PiecewisePolynomial",
    "PolynomialTrajectory",
    "bernstein_derivative_rows",
    "bernstein_to_monomial",
    "cost_matrix",
    "endpoint_rows",
    "falling_factorial",
]

#: Largest supported degree (the exact basis tables stay cheap and well conditioned).
MAX_DEGREE = 15
_FORMAT = "flatctl polynomial trajectory v1"


def falling_factorial(n: int, r: int) -> int:
    """n! / (n - r)!: the factor of the r-th derivative of a degree-n Bernstein form.

    Parameters
    ----------
    n : int
        Degree, n >= 0.
    r : int
        Derivative order, 0 <= r <= n.

    Returns
    -------
    int
        ``n (n - 1) ... (n - r + 1)`` (1 for r = 0), exact.
    """
    return factorial(n) // factorial(n - r)


@cache
def _b2m_exact(n: int) -> tuple[tuple[Fraction, ...], ...]:
    # a_k = sum_i M[k][i] b_i with M[k][i] = C(n, i) C(n - i, k - i) (-1)^(k - i), k >= i
    return tuple(
        tuple(
            Fraction(comb(n, i) * comb(n - i, k - i) * (-1) ** (k - i)) if k >= i else Fraction(0) for i in range(n + 1)
        )
        for k in range(n + 1)
    )


@cache
def bernstein_to_monomial(n: int) -> np.ndarray:
    """Matrix M (n+1, n+1) with monomial coefficients a = M b of a Bernstein form b (in s)."""
    return np.array([[float(v) for v in row] for row in _b2m_exact(n)])


@cache
def _endpoint_rows(n: int) -> np.ndarray:
    M = _b2m_exact(n)
    out = np.zeros((2, n + 1, n + 1))
    for e in (0, 1):
        for r in range(n + 1):
            scale = Fraction(1, falling_factorial(n, r))
            for i in range(n + 1):
                # d^r/ds^r s^k at s = e: k!/(k-r)! e^(k-r)
                v = sum(
                    (Fraction(falling_factorial(k, r)) * (Fraction(e) ** (k - r))) * M[k][i] for k in range(r, n + 1)
                )
                out[e, r, i] = float(v * scale)
    out.setflags(write=False)
    return out


def endpoint_rows(n: int) -> np.ndarray:
    """Scaled derivative rows at the segment ends, shape (2, n+1, n+1).

    ``rows[e, r] @ b = (n - r)!/n! * d^r p/ds^r`` at s = e (0: start, 1: end): the
    r-th forward difference of the first (e = 0) or last (e = 1) r + 1 control points,
    entries binomial coefficients.  Read-only.

    Parameters
    ----------
    n : int
        Degree, an integer in [1, ``MAX_DEGREE`` (15)].

    Returns
    -------
    ndarray, shape (2, n+1, n+1)
        The rows [-] (integers stored as floats; cached, read-only), indexed by end e, order
        r = 0 ... n, control point i; in normalized time s, so a time derivative is
        ``n!/(n-r)! T^-r rows[e, r] @ b`` [channel unit / s^r].

    Raises
    ------
    ValueError
        ``n`` is not an integer in [1, ``MAX_DEGREE`` (15)].
    """
    _check_degree(n)
    return _endpoint_rows(n)


@cache
def _cost_matrix(n: int, k: int) -> np.ndarray:
    M = _b2m_exact(n)
    # monomial Gram matrix of the k-th derivative on [0, 1]
    Qm = [
        [
            Fraction(falling_factorial(i, k) * falling_factorial(j, k), i + j - 2 * k + 1)
            if (i >= k and j >= k)
            else Fraction(0)
            for j in range(n + 1)
        ]
        for i in range(n + 1)
    ]
    scale = Fraction(1, falling_factorial(n, k) ** 2)
    Q = np.zeros((n + 1, n + 1))
    for a in range(n + 1):
        for b in range(a, n + 1):
            v = scale * sum(M[i][a] * Qm[i][j] * M[j][b] for i in range(k, n + 1) for j in range(k, n + 1))
            Q[a, b] = Q[b, a] = float(v)
    Q.setflags(write=False)
    return Q


def cost_matrix(n: int, k: int) -> np.ndarray:
    """Scaled cost matrix Q (n+1, n+1) of the k-th derivative in Bernstein coefficients.

    ``b @ Q @ b = ((n - k)!/n!)^2 * integral_0^1 (d^k p/ds^k)^2 ds``; the physical cost of a
    segment of duration T is ``(n!/(n-k)!)^2 T^(1 - 2k) b @ Q @ b``.  Read-only.

    Parameters
    ----------
    n : int
        Degree, an integer in [1, ``MAX_DEGREE`` (15)].
    k : int
        Derivative order of the cost, in [1, n] (4: snap).

    Returns
    -------
    ndarray, shape (n+1, n+1)
        Symmetric positive semi-definite Q [-] (normalized time; cached, read-only),
        computed in exact rational arithmetic.

    Raises
    ------
    ValueError
        ``n`` out of range, or ``k`` not in [1, n].
    """
    _check_degree(n)
    if not (1 <= k <= n):
        raise ValueError(f"cost order k must lie in [1, {n}] for degree {n}, got {k!r}")
    return _cost_matrix(n, k)


def bernstein_derivative_rows(n: int, r: int, s: np.ndarray) -> np.ndarray:
    """Rows E (K, n+1) with ``E @ b = (n - r)!/n! * d^r p/ds^r`` at the points s (K,).

    The r-th derivative of a degree-n Bernstein form is n!/(n-r)! times the degree
    n - r Bernstein form of the r-th forward differences of the control points.

    Parameters
    ----------
    n : int
        Degree, an integer in [1, ``MAX_DEGREE`` (15)].
    r : int
        Derivative order, 0 <= r <= n.
    s : array_like, shape (K,)
        Normalized times [-] in the segment (0 start, 1 end; any shape, flattened).

    Returns
    -------
    ndarray, shape (K, n+1)
        The rows E [-]; the time derivative at s is ``n!/(n-r)! T^-r E @ b``
        [channel unit / s^r] for a segment of duration T [s].

    Raises
    ------
    ValueError
        ``n`` is not an integer in [1, ``MAX_DEGREE`` (15)].
    """
    _check_degree(n)
    s = np.asarray(s, dtype=float).reshape(-1)
    m = n - r
    # degree-m Bernstein basis at s: (K, m+1)
    i = np.arange(m + 1)
    binom = np.array([comb(m, q) for q in range(m + 1)], dtype=float)
    with np.errstate(invalid="ignore"):
        basis = binom * s[:, None] ** i * (1.0 - s[:, None]) ** (m - i)
    # forward-difference operator D^r: (m+1, n+1)
    D = np.zeros((m + 1, n + 1))
    for q in range(m + 1):
        for p in range(r + 1):
            D[q, q + p] = comb(r, p) * (-1) ** (r - p)
    return basis @ D


def _check_degree(n: int) -> None:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not (1 <= n <= MAX_DEGREE):
        raise ValueError(f"polynomial degree must be an integer in [1, {MAX_DEGREE}], got {n!r}")


class PiecewisePolynomial:
    """D channels of a piecewise polynomial on breakpoints t_0 < ... < t_M (Bernstein form).

    Parameters
    ----------
    breakpoints : array_like, shape (M+1,)
        Segment boundaries [s], strictly increasing and finite.
    control_points : array_like, shape (M, D, n+1)
        Bernstein control points of segment j, channel d [unit of the channel, e.g. m or
        rad]; degree n in [1, ``MAX_DEGREE`` (15)], finite.

    Raises
    ------
    ValueError
        Shapes that do not match, breakpoints not strictly increasing, non-finite values or
        a degree out of range.
    """

    def __init__(self, breakpoints, control_points) -> None:
        t = np.array(breakpoints, dtype=float)
        b = np.array(control_points, dtype=float)
        if t.ndim != 1 or t.shape[0] < 2:
            raise ValueError(f"breakpoints must have shape (M+1,) with M >= 1, got {t.shape}")
        if not (np.isfinite(t).all() and (t[1:] > t[:-1]).all()):
            raise ValueError("breakpoints must be finite and strictly increasing [s]")
        if b.ndim != 3 or b.shape[0] != t.shape[0] - 1:
            raise ValueError(f"control_points must have shape ({t.shape[0] - 1}, D, n+1), got {b.shape}")
        _check_degree(b.shape[2] - 1)
        if not np.isfinite(b).all():
            raise ValueError("control_points must be finite")
        t.setflags(write=False)
        b.setflags(write=False)
        self._t = t
        self._b = b
        self._diff_cache: dict[int, np.ndarray] = {}

    @property
    def breakpoints(self) -> np.ndarray:
        """Segment boundaries t_0..t_M [s], shape (M+1,)."""
        return self._t

    @property
    def control_points(self) -> np.ndarray:
        """Bernstein control points, shape (M, D, n+1)."""
        return self._b

    @property
    def degree(self) -> int:
        return self._b.shape[2] - 1

    @property
    def n_segments(self) -> int:
        return self._b.shape[0]

    @property
    def n_channels(self) -> int:
        return self._b.shape[1]

    @property
    def durations(self) -> np.ndarray:
        """Segment durations T_j [s], shape (M,)."""
        return np.diff(self._t)

    def segment_of(self, t: np.ndarray) -> np.ndarray:
        """Index of the segment holding each time (clipped to [0, M-1])."""
        t = np.asarray(t, dtype=float)
        return np.clip(np.searchsorted(self._t, t, side="right") - 1, 0, self.n_segments - 1)

    def evaluate_local(self, segment: np.ndarray, s: np.ndarray, order: int = 0) -> np.ndarray:
        """The ``order``-th time derivative of segment ``segment`` at normalized times ``s``.

        Parameters
        ----------
        segment : array_like of int, shape (K,)
        s : array_like, shape (K,)
            Normalized time in the segment (0 start, 1 end; not clipped).
        order : int
            Derivative order r >= 0.

        Returns
        -------
        ndarray, shape (K, D)
            T_j^-r d^r p_j/ds^r (channel units per s^r), evaluated in Bernstein form
            (r-th forward differences of the control points, non-negative basis weights
            on [0, 1]: no cancellation, unlike a monomial form of high degree).
        """
        seg = np.asarray(segment, dtype=np.intp).reshape(-1)
        s = np.asarray(s, dtype=float).reshape(-1)
        n = self.degree
        if order > n:
            return np.zeros((s.shape[0], self.n_channels))
        # r-th forward differences of the control points: a degree n - r Bernstein form
        diff = self._differences(order)[seg]  # (K, D, n-r+1)
        m = n - order
        i = np.arange(m + 1)
        binom = np.array([comb(m, q) for q in range(m + 1)], dtype=float)
        basis = binom * s[:, None] ** i * (1.0 - s[:, None]) ** (m - i)  # (K, m+1)
        out = np.einsum("ki,kdi->kd", basis, diff) * float(falling_factorial(n, order))
        T = self.durations[seg]
        return out / (T**order)[:, None]

    def _differences(self, r: int) -> np.ndarray:
        cache = self._diff_cache
        if r not in cache:
            cache[r] = np.diff(self._b, n=r, axis=2) if r else self._b
        return cache[r]

    def evaluate(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """The ``order``-th derivative at times ``t`` (shape (K,)) inside [t_0, t_M] -> (K, D).

        Times outside are clipped to the ends (the end segments are evaluated there).
        """
        t = np.clip(np.asarray(t, dtype=float).reshape(-1), self._t[0], self._t[-1])
        seg = self.segment_of(t)
        s = (t - self._t[seg]) / self.durations[seg]
        return self.evaluate_local(seg, s, order)


class PolynomialTrajectory(Trajectory):
    """A reference whose flat outputs are piecewise polynomials (e.g. minimum snap).

    Channels 0..2 are the position x, y, z [m] (world axes), channel 3 the yaw psi
    [rad], kept unwrapped in the polynomial (so a full turn is a smooth 2 pi ramp) and
    wrapped to (-pi, pi] in :meth:`flat_output`.  Before t_0 the reference rests at its
    first point, after t_M at its last (all derivatives zero), as the
    :class:`~flatctl.trajectories.Trajectory` contract asks; :attr:`duration` is t_M.

    Parameters
    ----------
    polynomial : PiecewisePolynomial
        Four channels (x, y, z, psi).
    """

    def __init__(self, polynomial: PiecewisePolynomial) -> None:
        if not isinstance(polynomial, PiecewisePolynomial):
            raise TypeError(f"PolynomialTrajectory needs a PiecewisePolynomial, got {polynomial!r}")
        if polynomial.n_channels != 4:
            raise ValueError(f"PolynomialTrajectory needs 4 channels (x, y, z, psi), got {polynomial.n_channels}")
        if polynomial.breakpoints[0] < 0:
            raise ValueError(f"PolynomialTrajectory must start at t_0 >= 0 s, got {polynomial.breakpoints[0]!r}")
        self.polynomial = polynomial

    @property
    def duration(self) -> float:  # type: ignore[override]
        """End time t_M [s] (the reference rests at its last point afterwards)."""
        return float(self.polynomial.breakpoints[-1])

    @property
    def start_time(self) -> float:
        """t_0 [s] (the reference rests at its first point before)."""
        return float(self.polynomial.breakpoints[0])

    @property
    def waypoint_times(self) -> np.ndarray:
        return self.polynomial.breakpoints

    @property
    def durations(self) -> np.ndarray:
        return self.polynomial.durations

    def flat_output(self, t: np.ndarray | float) -> FlatOutput:
        t = np.asarray(t, dtype=float)
        shape = t.shape
        tt = t.reshape(-1)
        pp = self.polynomial
        tc = np.clip(tt, pp.breakpoints[0], pp.breakpoints[-1])
        seg = pp.segment_of(tc)
        s = (tc - pp.breakpoints[seg]) / pp.durations[seg]
        moving = ((tt >= pp.breakpoints[0]) & (tt <= pp.breakpoints[-1]))[:, None]
        d = [pp.evaluate_local(seg, s, r) for r in range(5)]
        d = [d[0]] + [np.where(moving, x, 0.0) for x in d[1:]]
        vec = [x[:, :3].reshape(*shape, 3) for x in d]
        psi = wrap_angle(d[0][:, 3]).reshape(shape)
        return FlatOutput(*vec, psi, d[1][:, 3].reshape(shape), d[2][:, 3].reshape(shape))

    def yaw_unwrapped(self, t: np.ndarray | float) -> np.ndarray:
        """The continuous yaw polynomial psi(t) [rad] (not wrapped)."""
        t = np.asarray(t, dtype=float)
        return self.polynomial.evaluate(t.reshape(-1), 0)[:, 3].reshape(t.shape)

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict:
        """JSON-ready description (format tag, breakpoints, control points; exact floats)."""
        pp = self.polynomial
        return {
            "format": _FORMAT,
            "basis": "Bernstein in normalized segment time s = (t - t_j)/T_j",
            "channels": ["x [m]", "y [m]", "z [m]", "psi [rad, unwrapped]"],
            "degree": pp.degree,
            "breakpoints": pp.breakpoints.tolist(),
            "control_points": pp.control_points.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> PolynomialTrajectory:
        if not isinstance(data, dict) or data.get("format") != _FORMAT:
            raise ValueError(f"not a flatctl polynomial trajectory (expected format {_FORMAT!r})")
        return cls(PiecewisePolynomial(data["breakpoints"], data["control_points"]))

    def save(self, path: str | Path) -> Path:
        """Write the trajectory as JSON (whole or not at all); ``load`` reads it back exactly."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as fh:
                json.dump(self.to_dict(), fh)
                fh.write("\n")
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> PolynomialTrajectory:
        with open(path) as fh:
            return cls.from_dict(json.load(fh))

    def __repr__(self) -> str:
        pp = self.polynomial
        return (
            f"PolynomialTrajectory(segments={pp.n_segments}, degree={pp.degree}, "
            f"t=[{pp.breakpoints[0]:g}, {pp.breakpoints[-1]:g}] s)"
        )
