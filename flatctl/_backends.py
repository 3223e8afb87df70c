"""Array namespaces for the generated kernels.

A generated module's ``build(xp)`` takes its elementary functions from one of these:
:data:`MATH` (Python floats; what numba compiles, with :func:`flatctl._jit.wrap` as the
angle wrap), :data:`NUMPY` (arrays of any shape, elementwise), or :func:`casadi_namespace`
(CasADi ``SX``/``MX`` symbols).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["MATH", "NUMPY", "ArrayNamespace", "casadi_namespace"]

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ArrayNamespace:
    """Elementary functions a generated kernel may call.

    ``wrap`` maps an angle to (-pi, pi] [rad] (the control laws' yaw error).
    """

    name: str
    sqrt: Any
    atan2: Any
    cos: Any
    sin: Any
    wrap: Any


def _wrap_float(a: float) -> float:
    """(-pi, pi] wrap of a float, the operations of :func:`flatctl._jit.wrap`."""
    w = a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))
    if w <= -math.pi:
        w += 2.0 * math.pi
    return w


def _wrap_array(a):
    """(-pi, pi] wrap, elementwise (the same operations as :func:`_wrap_float`)."""
    w = a - 2.0 * math.pi * np.floor((a + math.pi) / (2.0 * math.pi))
    return np.where(w <= -math.pi, w + 2.0 * math.pi, w)


MATH = ArrayNamespace("math", math.sqrt, math.atan2, math.cos, math.sin, _wrap_float)
NUMPY = ArrayNamespace("numpy", np.sqrt, np.arctan2, np.cos, np.sin, _wrap_array)


def _wrap_casadi(a):
    """``a - 2 pi floor((a + pi) / (2 pi))`` on CasADi symbols: a piecewise constant offset, so its
    derivative is 1 (the linearization's reading); the (-pi, pi] end point is not kept."""
    import casadi

    return a - 2.0 * np.pi * casadi.floor((a + np.pi) / (2.0 * np.pi))


def casadi_namespace() -> ArrayNamespace:
    """Namespace of CasADi's elementary functions (imports casadi)."""
    import casadi

    return ArrayNamespace("casadi", casadi.sqrt, casadi.atan2, casadi.cos, casadi.sin, _wrap_casadi)
