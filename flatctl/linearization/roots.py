"""Computed eigenvalues as the roots they are: repeated roots with their multiplicity, within solver error.

An eigenvalue solver in double precision returns an m-fold root lambda of a defective matrix
(one Jordan block, e.g. the Snap position chain e'''' = v placed at -10 x4) as m values spread
around lambda by about

    |delta lambda| ~ 2 eps^(1/m) |lambda|,     eps = 2.2e-16 (float64),

because a relative perturbation eps of the characteristic polynomial's coefficients
(binom(m, k) |lambda|^(m-k)) moves its m-fold root by (2^m eps)^(1/m) |lambda|: about 3e-8
|lambda| for m = 2, 2.4e-4 |lambda| for m = 4.  The mean of the m values (trace / m) stays
accurate to about eps.  So the placed quadruple root -10 comes back as -10 +- 0.00127j,
-9.9987, -10.0013, which reads as a placement error; it is one root of multiplicity 4.

:func:`group_roots` returns the computed values as :class:`RootGroup` s: a set of m values
whose spread (largest distance from their mean) is at most :func:`root_tolerance` (m, mean)
``= safety * eps^(1/m) * |mean|`` is one root of multiplicity m at the mean.  The default
``safety`` :data:`ROOT_SAFETY` = 4 is twice the constant 2 above (4000 random placements of
chains of order 2 ... 6 with roots between -0.01 and -1000 and input gains 1e-3 ... 1e3 spread
by at most 2.4 eps^(1/m) |lambda|).  The bound is the worst case (one Jordan block of size m):
for large m it is loose (4 eps^(1/8) = 4.5 % of |lambda|), so distinct roots closer than that
would print as one; the raw values are what the data files keep.

A group is real when its mean's imaginary part is within the same tolerance; its damping ratio
is then 1, else -Re / |.|.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["EPS", "ROOT_SAFETY", "RootGroup", "damping_ratios", "group_roots", "root_tolerance"]

#: Unit roundoff of float64 (numpy's machine epsilon, 2.2e-16).
EPS = float(np.finfo(float).eps)

#: Safety factor on 2 eps^(1/m) |lambda| (see the module docstring).
ROOT_SAFETY = 4.0


def root_tolerance(multiplicity: int, value: complex, safety: float = ROOT_SAFETY) -> float:
    """Largest spread of m computed values of one m-fold root ``value``: safety eps^(1/m) |value|.

    Parameters
    ----------
    multiplicity : int
        m >= 1.
    value : complex
        The root [same unit as the values, e.g. 1/s].
    safety : float
        Multiplies eps^(1/m) |value| [-] (default :data:`ROOT_SAFETY`).

    Returns
    -------
    float
        ``safety * eps^(1/m) * |value|`` [unit of ``value``, e.g. 1/s].

    Raises
    ------
    ValueError
        ``multiplicity < 1``.
    """
    m = int(multiplicity)
    if m < 1:
        raise ValueError(f"multiplicity must be >= 1, got {multiplicity!r}")
    return float(safety) * EPS ** (1.0 / m) * abs(complex(value))


@dataclass(frozen=True)
class RootGroup:
    """One root of a computed spectrum.

    Attributes
    ----------
    value : complex
        Mean of the computed values of the group [unit of the values, e.g. 1/s]; its
        imaginary part is exactly 0 when the group is real (:attr:`is_real`).
    multiplicity : int
        How many computed values the group holds.
    spread : float
        Largest distance of a computed value from ``value`` (eigensolver noise) [unit of the
        values].
    tolerance : float
        :func:`root_tolerance` of the group (``spread <= tolerance``) [unit of the values].
    """

    value: complex
    multiplicity: int
    spread: float
    tolerance: float

    @property
    def is_real(self) -> bool:
        return self.value.imag == 0.0

    @property
    def damping_ratio(self) -> float:
        """-Re(value) / |value| [-]: 1 for a stable real root, in (-1, 1) for a complex one (0 at 0)."""
        size = abs(self.value)
        return float(-self.value.real / size) if size > 0 else 0.0


def group_roots(values: Sequence[complex] | np.ndarray, safety: float = ROOT_SAFETY) -> tuple[RootGroup, ...]:
    """Group computed roots (eigenvalues, polynomial roots) into roots with multiplicities.

    Sorted values are taken in turn; the largest set of not yet grouped values nearest to the
    first one whose spread about its mean is within :func:`root_tolerance` (set size, mean)
    becomes a group.  Groups are returned sorted by (real part, imaginary part); the
    conjugate of a complex group is a group of its own.

    Parameters
    ----------
    values : sequence of complex
        Computed roots [any unit, e.g. 1/s], any shape (flattened); must be finite.
    safety : float
        Safety factor of :func:`root_tolerance` [-] (default :data:`ROOT_SAFETY`).

    Returns
    -------
    tuple of RootGroup
        The roots with their multiplicities (summing to ``len(values)``), sorted by (real
        part, imaginary part).

    Raises
    ------
    ValueError
        A value is not finite.
    """
    arr = np.asarray(values, dtype=complex).ravel()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"group_roots: values must be finite, got {arr.tolist()}")
    left = sorted((complex(z) for z in arr), key=lambda z: (z.real, z.imag))
    groups: list[RootGroup] = []
    while left:
        z0 = left[0]
        order = sorted(range(len(left)), key=lambda k: (abs(left[k] - z0), k))
        for m in range(len(order), 0, -1):
            members = [left[k] for k in order[:m]]
            mean = complex(np.mean(members))
            spread = max(abs(z - mean) for z in members)
            tol = root_tolerance(m, mean, safety)
            if spread <= tol:
                break
        if abs(mean.imag) <= tol:
            mean = complex(mean.real, 0.0)
        groups.append(RootGroup(mean, m, float(spread), float(tol)))
        taken = set(order[:m])
        left = [z for k, z in enumerate(left) if k not in taken]
    return tuple(sorted(groups, key=lambda g: (g.value.real, g.value.imag)))


def damping_ratios(values: Sequence[complex] | np.ndarray, safety: float = ROOT_SAFETY) -> tuple[float, ...]:
    """Damping ratio of each root group of ``values`` (:func:`group_roots`) [-].

    Parameters
    ----------
    values : sequence of complex
        Computed roots [any unit, e.g. 1/s]; must be finite.
    safety : float
        Safety factor of :func:`root_tolerance` [-] (default :data:`ROOT_SAFETY`).

    Returns
    -------
    tuple of float
        :attr:`RootGroup.damping_ratio` [-] of each group, in the order of
        :func:`group_roots` (one entry per distinct root, not per computed value).
    """
    return tuple(g.damping_ratio for g in group_roots(values, safety))
