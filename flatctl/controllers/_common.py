"""Compiled helpers shared by the controllers' step kernels."""

from __future__ import annotations

import math

from .. import _jit
from .base import NONFINITE_REFERENCE, NONFINITE_STATE, ControllerStatus

OK = int(ControllerStatus.OK)
ZERO_FORCE = int(ControllerStatus.ZERO_FORCE)
SINGULAR_BODY_FRAME = int(ControllerStatus.SINGULAR_BODY_FRAME)
#: Thresholds of the cascade's singularity tests: |F_des| [N] and |(k x h) x k_B,des| [-].
FORCE_EPS = 1e-9
FRAME_EPS = 1e-9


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


@_jit.njit
def cascade_attitude(n, e1, e1T, e2, e2T, aT, psiT, R, G, gi, m, g, Rd):
    """Position loop and desired attitude of a cascaded controller (Mellinger, Lee).

    F_des = -G[:, 0:3] (e1 - e1T) - G[:, 3:6] (e2 - e2T) + m g k + m r''_T, the thrust
    p_des = F_des . k_B (projection on the current k_B), R_des of eq. (i_b) written into
    ``Rd``, and the attitude error e_R.  The caller chooses which error the first gain
    columns multiply (Mellinger: velocity, the paper's K_p; Lee: position, k_x).

    Returns (status, p_des, e_R x, e_R y, e_R z).
    """
    F0 = -G[gi, 0] * (e1[n, 0] - e1T[n, 0]) - G[gi, 3] * (e2[n, 0] - e2T[n, 0]) + m * aT[n, 0]
    F1 = -G[gi, 1] * (e1[n, 1] - e1T[n, 1]) - G[gi, 4] * (e2[n, 1] - e2T[n, 1]) + m * aT[n, 1]
    F2 = -G[gi, 2] * (e1[n, 2] - e1T[n, 2]) - G[gi, 5] * (e2[n, 2] - e2T[n, 2]) + m * g + m * aT[n, 2]
    Rn = R[n]
    p_des = F0 * Rn[0, 2] + F1 * Rn[1, 2] + F2 * Rn[2, 2]
    bf = _jit.body_frame(F0, F1, F2, math.cos(psiT[n]), math.sin(psiT[n]))
    if not (bf[9] > FORCE_EPS):
        return ZERO_FORCE, 0.0, 0.0, 0.0, 0.0
    if not (bf[10] > FRAME_EPS):
        return SINGULAR_BODY_FRAME, 0.0, 0.0, 0.0, 0.0
    for i in range(3):
        for j in range(3):
            Rd[i, j] = bf[3 * i + j]
    eR0, eR1, eR2 = attitude_error(Rd, Rn)
    return OK, p_des, eR0, eR1, eR2
