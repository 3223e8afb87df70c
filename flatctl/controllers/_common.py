"""Compiled helpers shared by the controllers' step kernels."""

from __future__ import annotations

import math

from .. import _jit
from .base import NONFINITE_REFERENCE, NONFINITE_STATE, ControllerStatus

OK = int(ControllerStatus.OK)


wrap = _jit.wrap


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
        if not (math.isfinite(rT[n, i]) and math.isfinite(vT[n, i]) and math.isfinite(aT[n, i])
                and math.isfinite(jT[n, i]) and math.isfinite(sT[n, i])):
            return NONFINITE_REFERENCE
    if not (math.isfinite(psiT[n]) and math.isfinite(psidT[n]) and math.isfinite(psiddT[n])):
        return NONFINITE_REFERENCE
    return OK


@_jit.njit
def _dot_cols(A, i, B, j):
    return A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]


@_jit.njit
def attitude_error(Rd, R):
    """e_R = 1/2 (R_d^T R - R^T R_d)^vee with the paper's vee map (body axes).

    With E = R_d^T R (E_ij = column i of R_d . column j of R), the skew part's vee is
    1/2 (E_21 - E_12, E_02 - E_20, E_10 - E_01).
    """
    return (
        0.5 * (_dot_cols(Rd, 2, R, 1) - _dot_cols(Rd, 1, R, 2)),
        0.5 * (_dot_cols(Rd, 0, R, 2) - _dot_cols(Rd, 2, R, 0)),
        0.5 * (_dot_cols(Rd, 1, R, 0) - _dot_cols(Rd, 0, R, 1)),
    )
