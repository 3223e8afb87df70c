"""Access to the generated kernels, bound to an array namespace.

>>> from flatctl import kernels
>>> snap_map = kernels.get("snap_map")                 # numpy: floats or arrays
>>> fo = kernels.get("flat_output_map", kernels.casadi_namespace())  # CasADi symbols

Every kernel is generated from a sympy derivation in ``derivations/`` (see the header
of each file in ``flatctl/_generated/``).  The numba-compiled versions used by the
batched simulator and controllers live in ``flatctl._jit``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from functools import cache

from ._backends import MATH, NUMPY, ArrayNamespace, casadi_namespace
from ._generated import MODULES

__all__ = ["MATH", "NUMPY", "ArrayNamespace", "casadi_namespace", "get", "names"]


@cache
def _module_of() -> dict[str, str]:
    index = {}
    for mod in MODULES:
        module = importlib.import_module(f"flatctl._generated.{mod}")
        for name in module.KERNELS:
            index[name] = mod
    return index


def names() -> list[str]:
    """Names of all generated kernels.

    Returns
    -------
    list of str
        Sorted.
    """
    return sorted(_module_of())


@cache
def _built(mod: str, xp: ArrayNamespace) -> dict[str, Callable]:
    return importlib.import_module(f"flatctl._generated.{mod}").build(xp)


def get(name: str, xp: ArrayNamespace = NUMPY) -> Callable:
    """The generated kernel ``name`` with elementary functions from ``xp``.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    xp : ArrayNamespace
        Where ``sin``, ``sqrt``, ... come from: :data:`NUMPY` (arrays), :data:`MATH` (floats) or
        :func:`casadi_namespace` (symbols).

    Returns
    -------
    callable
        The kernel: scalar or array arguments in, a tuple of outputs (units of its derivation).

    Raises
    ------
    KeyError
        For an unknown name (the message lists the known ones).
    """
    index = _module_of()
    if name not in index:
        raise KeyError(f"no generated kernel named {name!r}; available: {', '.join(sorted(index))}")
    return _built(index[name], xp)[name]
