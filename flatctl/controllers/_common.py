"""Compiled helpers shared by the controllers' batch loops.

The control laws themselves are generated (``derivations/control_laws.py`` ->
``flatctl/_generated/control_laws.py``, compiled in :mod:`flatctl._jit`); what is written
here is the small code around them: input checks, and the named columns of the per-vehicle
gain and model tables the batch loops read.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _jit
from .._generated.control_laws import FORCE_EPS, FRAME_EPS, GAINS, REF_YAW_EPS
from .base import NONFINITE_REFERENCE, NONFINITE_STATE, ControllerStatus

__all__ = [
    "FORCE_EPS",
    "FRAME_EPS",
    "MODEL_COLUMNS",
    "REF_YAW_EPS",
    "gain_columns",
    "gain_fields",
    "columns3",
    "gain_table",
    "input_status",
    "row3",
]

OK = int(ControllerStatus.OK)
ZERO_FORCE = int(ControllerStatus.ZERO_FORCE)
SINGULAR_BODY_FRAME = int(ControllerStatus.SINGULAR_BODY_FRAME)
SINGULAR_REFERENCE = int(ControllerStatus.SINGULAR_REFERENCE)

#: Columns of the model table (:func:`flatctl.controllers.base.model_table`), by name.
MODEL_COLUMNS = ("m", "g", "J_x", "J_y", "J_z", "k_F", "k_M", "L")
MASS, GRAVITY, J_X, J_Y, J_Z, K_F, K_M, ARM = range(len(MODEL_COLUMNS))

wrap = _jit.wrap


def gain_fields(law: str) -> tuple[str, ...]:
    """The gain fields of a law in the order of its gain table (generated from the law)."""
    return tuple(name for name, _ in GAINS[law])


def gain_columns(law: str) -> dict[str, int]:
    """First column of each gain field in the law's gain table."""
    out, k = {}, 0
    for name, size in GAINS[law]:
        out[name] = k
        k += size
    return out


def gain_table(gains, law: str) -> np.ndarray:
    """Contiguous (rows, columns) gain table of a gains dataclass (1 row shared, or N)."""
    parts = [np.asarray(getattr(gains, name), dtype=float).reshape(-1, size) for name, size in GAINS[law]]
    return np.ascontiguousarray(np.concatenate(parts, axis=1))


@_jit.njit
def input_status(n, r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT):
    """OK, or the non-finite-input code for vehicle n's state or reference."""
    for i in range(3):
        if not (math.isfinite(r[n, i]) and math.isfinite(v[n, i]) and math.isfinite(w[n, i])):
            return NONFINITE_STATE
        for j in range(3):
            if not math.isfinite(R[n, i, j]):
                return NONFINITE_STATE
    for i in range(3):
        if not (
            math.isfinite(rT[n, i])
            and math.isfinite(vT[n, i])
            and math.isfinite(aT[n, i])
            and math.isfinite(jT[n, i])
            and math.isfinite(sT[n, i])
        ):
            return NONFINITE_REFERENCE
    if not (math.isfinite(psiT[n]) and math.isfinite(psidT[n]) and math.isfinite(psiddT[n])):
        return NONFINITE_REFERENCE
    return OK


@_jit.njit(inline="always")
def row3(a, n):
    """Row n of an (N, 3) array as a tuple (a view per vehicle would cost reference counting)."""
    return (a[n, 0], a[n, 1], a[n, 2])


@_jit.njit(inline="always")
def columns3(table, n, k):
    """Columns k, k+1, k+2 of row n of a table, as a tuple (a gain vector of one vehicle)."""
    return (table[n, k], table[n, k + 1], table[n, k + 2])


@_jit.njit
def cascade_status(norm_F_des, norm_kxk_des, norm_f_T, norm_kxk_T):
    """Status of a cascaded law's singularity tests (Mellinger, Lee), in the order they apply."""
    if not (norm_F_des > FORCE_EPS):
        return ZERO_FORCE
    if not (norm_kxk_des > FRAME_EPS):
        return SINGULAR_BODY_FRAME
    if not (norm_f_T > FORCE_EPS and norm_kxk_T > FRAME_EPS):
        return SINGULAR_REFERENCE
    return OK
