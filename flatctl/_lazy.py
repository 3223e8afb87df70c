"""Lazy package exports (PEP 562): a package names its public objects, a submodule is imported on first use.

``import flatctl`` and ``import flatctl.cli`` then cost what they use: ``flatctl --help`` imports no numba,
and ``flatctl simulate`` no python-control, SciPy's signal module or matplotlib.  ``from flatctl.vehicle
import QuadParams`` imports :mod:`flatctl.vehicle.params` only.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, exports: Mapping[str, Sequence[str]]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """Module ``__getattr__`` and ``__dir__`` of a package whose public names live in submodules.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to sequence of str
        Relative submodule (``".params"``) -> the names it exports through the package.

    Returns
    -------
    getattr : callable
        ``__getattr__(name)``: imports the submodule of ``name``, caches the object on the package and
        returns it; ``AttributeError`` for a name the package does not export.
    dir : callable
        ``__dir__()``: the package's attributes and its exported names, sorted.

    Examples
    --------
    In a package's ``__init__.py``::

        __getattr__, __dir__ = lazy_exports(__name__, {".params": ("QuadParams",)})
    """
    if any(isinstance(names, str) for names in exports.values()):
        raise TypeError("lazy_exports: each submodule maps to a sequence of names, not a str")
    where = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name: str) -> object:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where))

    return __getattr__, __dir__
