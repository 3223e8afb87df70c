"""Shared symbolic toolkit of the derivations.

* Symbols for the rotation matrix R = [i_B j_B k_B] (entries ``R_ij``, row i, column j),
  the body-axis angular velocity and acceleration, thrust and its derivatives, the
  heading (through cos psi and sin psi, so every expression stays rational).
* :func:`time_derivative`: exact d/dt by the chain rule with R' = R hat(omega),
  omega' = alpha, p' = p_dot, ..., (cos psi)' = -sin psi psi_dot, ...
* :class:`RationalSampler`: random points with exact rational coordinates on SO(3)
  (and on the heading constraint (k x h) . i_B = 0), so an identity is checked by
  exact evaluation rather than by a simplifier that may stall.
* :class:`Check`: one comparison of a printed equation of the paper with the derived
  one, with the verdict the derivation report shows.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass, field

import sympy as sp

__all__ = [
    "Check",
    "RationalSampler",
    "TopicResult",
    "DerivationError",
    "body_rates",
    "compare",
    "cross",
    "require",
    "hat",
    "rotation_symbols",
    "time_derivative",
    "vee",
]

# --------------------------------------------------------------------- symbols


def rotation_symbols(prefix: str = "R") -> sp.Matrix:
    """3x3 matrix of real symbols ``{prefix}_ij`` (row i, column j)."""
    return sp.Matrix(3, 3, lambda i, j: sp.Symbol(f"{prefix}_{i}{j}", real=True))


def body_rates(prefix: str) -> sp.Matrix:
    """Column of real symbols ``{prefix}_x, {prefix}_y, {prefix}_z``."""
    return sp.Matrix([sp.Symbol(f"{prefix}_{a}", real=True) for a in "xyz"])


def hat(v: sp.Matrix) -> sp.Matrix:
    """Skew-symmetric matrix with hat(v) w = v x w."""
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def vee(S: sp.Matrix) -> sp.Matrix:
    """The paper's vee map: [[0,a,b],[-a,0,c],[-b,-c,0]]^vee = (-c, b, -a)."""
    a, b, c = S[0, 1], S[0, 2], S[1, 2]
    return sp.Matrix([-c, b, -a])


def cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    return a.cross(b)


# ----------------------------------------------------------- time derivatives


def time_derivative(expr: sp.Expr | sp.Matrix, rules: dict[sp.Symbol, sp.Expr]) -> sp.Expr:
    """d/dt of ``expr`` by the chain rule, given d/dt of every time-varying symbol.

    Symbols absent from ``rules`` are constants.  Works elementwise on matrices.
    """
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(lambda e: time_derivative(e, rules))
    expr = sp.sympify(expr)
    total = sp.Integer(0)
    for sym in expr.free_symbols:
        rate = rules.get(sym)
        if rate is not None and rate != 0:
            total += sp.diff(expr, sym) * rate
    return total


def rotation_rules(R: sp.Matrix, omega_b: sp.Matrix) -> dict[sp.Symbol, sp.Expr]:
    """Rules R' = R hat(omega_B) (the paper's R' = [w x i_B, w x j_B, w x k_B])."""
    Rdot = R * hat(omega_b)
    return {R[i, j]: Rdot[i, j] for i in range(3) for j in range(3)}


# ------------------------------------------------------------------ sampling


def _frac(rng: random.Random, lo: int = -9, hi: int = 9, den: int = 7) -> sp.Rational:
    return sp.Rational(rng.randint(lo * den, hi * den), den)


def _unit2(rng: random.Random) -> tuple[sp.Rational, sp.Rational]:
    """A rational point (c, s) on the unit circle with c, s != 0 (tangent half-angle)."""
    u = _frac(rng, -3, 3, 5)
    while u in (-1, 0, 1):
        u = _frac(rng, -3, 3, 5)
    d = 1 + u**2
    return (1 - u**2) / d, 2 * u / d


class RationalSampler:
    """Seeded random points with exact rational coordinates.

    Parameters
    ----------
    seed : int
        Seed of the private ``random.Random`` (reproducible across machines).
    """

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)

    def scalar(self, positive: bool = False) -> sp.Rational:
        v = _frac(self.rng)
        if positive:
            v = abs(v) + sp.Rational(1, 3)
        return v

    def rotation(self) -> sp.Matrix:
        """A random rational rotation matrix (Cayley transform of a skew matrix)."""
        a = sp.Matrix([_frac(self.rng, -2, 2, 3) for _ in range(3)])
        A = hat(a)
        eye = sp.eye(3)
        return (eye - A).inv() * (eye + A)

    def rotation_with_heading(self) -> tuple[sp.Matrix, sp.Rational, sp.Rational]:
        """A rational rotation matrix whose heading (cos psi, sin psi) is rational.

        i_B = (c h_x, c h_y, s) with h = (cos psi, sin psi, 0); j_B is a rational unit
        vector orthogonal to i_B, so (k x h) . i_B = 0 holds exactly and h . i_B = c > 0.
        """
        cpsi, spsi = _unit2(self.rng)
        c, s = _unit2(self.rng)
        c = abs(c)  # c > 0: i_B is not vertical and h . i_B > 0
        h = sp.Matrix([cpsi, spsi, 0])
        kp = sp.Matrix([-spsi, cpsi, 0])  # k x h
        i_b = sp.Matrix([c * cpsi, c * spsi, s])
        e2 = i_b.cross(kp)
        ca, sa = _unit2(self.rng)
        j_b = ca * kp + sa * e2
        k_b = i_b.cross(j_b)
        R = sp.Matrix.hstack(i_b, j_b, k_b)
        assert sp.simplify(R.T * R - sp.eye(3)) == sp.zeros(3, 3)
        assert (h.T * i_b)[0] > 0
        return R, cpsi, spsi


# ------------------------------------------------------------------- checks


@dataclass
class Check:
    """One printed equation of the paper compared with its derivation.

    Attributes
    ----------
    label : str
        The paper's equation label or name (e.g. ``"eq. (proj_2), p''"``).
    paper_latex, derived_latex : str
        The equation as printed, and as derived (LaTeX).
    verdict : str
        ``"agrees"`` or ``"differs"``.
    finding : str
        What differs (or the conditions under which it agrees).
    code_uses : str
        Which form flatctl's generated code uses.
    evidence : str
        How the verdict was computed (points evaluated, symbolic difference, ...).
    """

    label: str
    paper_latex: str
    derived_latex: str
    verdict: str
    finding: str
    code_uses: str
    evidence: str


@dataclass
class TopicResult:
    """What a derivation topic produced: generated files and paper checks."""

    topic: str
    module: str
    files: list[str] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    summary: str = ""
    #: Generated control laws (``derivations.lawgen.Law``) and their operation counts
    #: ``(law, variant, counts)``, for the report's section on them.
    laws: tuple = ()
    operation_counts: list = field(default_factory=list)


def exact_difference_at_points(
    lhs: sp.Matrix | sp.Expr,
    rhs: sp.Matrix | sp.Expr,
    sample: Callable[[int], dict[sp.Symbol, sp.Expr]],
    points: int = 12,
) -> list[sp.Expr]:
    """Evaluate lhs - rhs exactly at ``points`` sampled substitutions.

    Returns the largest absolute entry at each point (exact rationals).
    """
    out = []
    lhs_m = sp.Matrix([lhs]) if not isinstance(lhs, sp.MatrixBase) else lhs
    rhs_m = sp.Matrix([rhs]) if not isinstance(rhs, sp.MatrixBase) else rhs
    for k in range(points):
        subs = sample(k)
        diff = (lhs_m - rhs_m).xreplace(subs)
        diff = diff.applyfunc(lambda v: v if v.is_Rational else sp.simplify(v))
        out.append(max(abs(v) for v in diff))
    return out


def compare(
    derived: sp.Matrix | sp.Expr,
    paper: sp.Matrix | sp.Expr,
    sample: Callable[[int], dict[sp.Symbol, sp.Expr]],
    points: int = 12,
) -> tuple[bool, str]:
    """Exact comparison at rational points; returns (equal, evidence text)."""
    diffs = exact_difference_at_points(derived, paper, sample, points)
    equal = all(d == 0 for d in diffs)
    if equal:
        return True, f"difference exactly 0 at {points} seeded random rational points"
    nonzero = sum(1 for d in diffs if d != 0)
    return False, (
        f"difference nonzero at {nonzero} of {points} seeded random rational points "
        f"(largest |difference| {float(max(diffs)):.4g})"
    )


class DerivationError(AssertionError):
    """A derived identity failed its own exact check (a bug in the derivation)."""


def require(result: tuple[bool, str], what: str) -> str:
    """Raise :class:`DerivationError` unless ``result`` (from :func:`compare`) holds."""
    ok, evidence = result
    if not ok:
        raise DerivationError(f"derivation check failed: {what}: {evidence}")
    return evidence
