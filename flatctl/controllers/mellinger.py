"""The Mellinger controller (paper section "Mellinger controller").

Cascaded position and attitude loops, stateless:

    F_des   = -K_p (r_dot - r_dot_T) - K_v (r - r_T) + m g k + m r''_T
    p_des   = F_des . k_B                                   (projection on the current k_B)
    R_des   = [i_B,des j_B,des k_B,des],  k_B,des = F_des / |F_des|,
              i_B,des = (k x h_T) x k_B,des / |.|,  j_B,des = k_B,des x i_B,des   (eq. i_b)
    e_R     = 1/2 (R_des^T R - R^T R_des)^vee
    omega_T = flat-output map of the reference (eqs. proj_1, om_k)
    e_omega = omega - omega_T
    tau_B   = -K_R e_R - K_omega e_omega

Notes
-----
* The paper's gain names are kept: **K_p multiplies the velocity error and K_v the
  position error** (the reverse of the usual naming).
* e_omega subtracts body-axis components of omega_T (expressed in the reference body
  frame B_T) from those of omega (frame B), as printed; the two frames coincide on the
  reference.  No gyroscopic or feedforward torque is added, as printed.
* R_des uses the reference's heading h_T (cos psi_T, sin psi_T).

References
----------
.. [1] D. Mellinger and V. Kumar, "Minimum snap trajectory generation and control for
   quadrotors", ICRA 2011.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import _jit
from ..vehicle.params import ParamArrays, QuadParams
from ._common import FORCE_EPS, FRAME_EPS, cascade_attitude, input_status
from .base import ControllerStatus, StatelessController
from .gains import GainConvention, MellingerGains, mellinger_gains

__all__ = ["MellingerController"]

_OK = int(ControllerStatus.OK)
_SING_REF = int(ControllerStatus.SINGULAR_REFERENCE)


@_jit.njit
def mellinger_step_kernel(
    r,
    v,
    R,
    w,
    rT,
    vT,
    aT,
    jT,
    sT,
    psiT,
    psidT,
    psiddT,
    G,
    M,
    out_p,
    out_tau,
    out_status,
):
    """Batched Mellinger step over N vehicles (see module docstring).

    G : (1 or N, 12) gains [K_p (3), K_v (3), K_R (3), K_omega (3)]; M : (1 or N, 5) model
    [m, g, J_x, J_y, J_z].  A table with one row is shared by every vehicle.
    """
    Rd = np.empty((3, 3))
    for n in range(r.shape[0]):
        gi = n if G.shape[0] > 1 else 0
        mi = n if M.shape[0] > 1 else 0
        out_p[n] = 0.0
        out_tau[n, 0] = 0.0
        out_tau[n, 1] = 0.0
        out_tau[n, 2] = 0.0
        code = input_status(n, r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT)
        if code != _OK:
            out_status[n] = code
            continue
        mn = M[mi, 0]
        gn = M[mi, 1]
        # F_des: K_p (columns 0:3) multiplies the velocity error, K_v the position error (the paper's naming)
        code, p_des, eR0, eR1, eR2 = cascade_attitude(n, v, vT, r, rT, aT, psiT, R, G, gi, mn, gn, Rd)
        if code != _OK:
            out_status[n] = code
            continue
        fr = _jit.flat_output_rates(
            aT[n, 0], aT[n, 1], aT[n, 2], jT[n, 0], jT[n, 1], jT[n, 2], psiT[n], psidT[n], mn, gn
        )
        # outputs: R_T (9), p, p_dot, omega (3), norm_f, norm_kxk
        if not (fr[14] > FORCE_EPS and fr[15] > FRAME_EPS):
            out_status[n] = _SING_REF
            continue
        out_p[n] = p_des
        out_tau[n, 0] = -G[gi, 6] * eR0 - G[gi, 9] * (w[n, 0] - fr[11])
        out_tau[n, 1] = -G[gi, 7] * eR1 - G[gi, 10] * (w[n, 1] - fr[12])
        out_tau[n, 2] = -G[gi, 8] * eR2 - G[gi, 11] * (w[n, 2] - fr[13])
        out_status[n] = _OK


class MellingerController(StatelessController):
    """The Mellinger controller.

    Parameters
    ----------
    gains : MellingerGains, optional
        Default: the paper's poles with complex attitude poles (-0.5 +- 3j), position
        poles (-5, -5), ``GainConvention.PLANT``.
    params : QuadParams or sequence of QuadParams
        Vehicle model (m, g); one set or one per vehicle.
    dt : float
        Control period [s] (default 0.01); the law itself is memoryless.
    """

    _kernel = staticmethod(mellinger_step_kernel)
    _gains_type = MellingerGains
    _gain_fields = ("K_p", "K_v", "K_R", "K_omega")  # kernel column order

    def __init__(
        self,
        gains: MellingerGains | None = None,
        params: QuadParams | Sequence[QuadParams] | ParamArrays = QuadParams(),
        dt: float = 0.01,
    ) -> None:
        super().__init__(gains, params, dt)

    def _default_gains(self, params: QuadParams) -> MellingerGains:
        return mellinger_gains(params=params, convention=GainConvention.PLANT)

    def __repr__(self) -> str:
        return f"MellingerController(dt={self.dt})"
