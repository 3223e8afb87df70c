"""Array namespaces for the generated kernels.

A generated module's ``build(xp)`` takes its elementary functions from one of these:
:data:`MATH` (Python floats; also what numba compiles), :data:`NUMPY` (arrays of any
shape, elementwise), or :func:`casadi_namespace` (CasADi ``SX``/``MX`` symbols).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["MATH", "NUMPY", "ArrayNamespace", "casadi_namespace"]


@dataclass(frozen=True)
class ArrayNamespace:
    """Elementary functions a generated kernel may call."""

    name: str
    sqrt: Any
    atan2: Any
    cos: Any
    sin: Any


MATH = ArrayNamespace("math", math.sqrt, math.atan2, math.cos, math.sin)
NUMPY = ArrayNamespace("numpy", np.sqrt, np.arctan2, np.cos, np.sin)


def casadi_namespace() -> ArrayNamespace:
    """Namespace of CasADi's elementary functions (imports casadi)."""
    import casadi

    return ArrayNamespace("casadi", casadi.sqrt, casadi.atan2, casadi.cos, casadi.sin)
