"""The Mellinger controller (paper section "Mellinger controller").

Cascaded position and attitude loops, stateless::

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
* The law is generated (``derivations/control_laws.py``, ``mellinger_law``); this module
  holds the batch loop around it: input checks, the statuses of its singularity tests.

References
----------
.. [1] D. Mellinger and V. Kumar, "Minimum snap trajectory generation and control for
   quadrotors", ICRA 2011.
"""

from __future__ import annotations

from collections.abc import Sequence

from .. import _jit
from ..vehicle.params import ParamArrays, QuadParams
from ._common import GRAVITY, MASS, OK, cascade_status, columns3, gain_columns, gain_fields, input_status, row3
from .base import CompiledLaw, StatelessController
from .gains import GainConvention, MellingerGains, mellinger_gains

__all__ = ["MellingerController"]

#: First column of each gain in the gain table (the generated law's order).
_COL = gain_columns("mellinger")
_K_P, _K_V, _K_R, _K_OMEGA = _COL["K_p"], _COL["K_v"], _COL["K_R"], _COL["K_omega"]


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
    """Batched Mellinger step over N vehicles: input checks, the generated law, its statuses.

    G : (1 or N, 12) gain table (columns ``gain_columns("mellinger")``); M : (1 or N, 8) model
    table (``_common.MODEL_COLUMNS``).  A table with one row is shared by every vehicle.
    """
    for n in range(r.shape[0]):
        gi = n if G.shape[0] > 1 else 0
        mi = n if M.shape[0] > 1 else 0
        out_p[n] = 0.0
        out_tau[n, 0] = 0.0
        out_tau[n, 1] = 0.0
        out_tau[n, 2] = 0.0
        code = input_status(n, r, v, R, w, rT, vT, aT, jT, sT, psiT, psidT, psiddT)
        if code != OK:
            out_status[n] = code
            continue
        law = _jit.mellinger_law(
            row3(r, n),
            row3(v, n),
            R[n],
            row3(w, n),
            row3(rT, n),
            row3(vT, n),
            row3(aT, n),
            row3(jT, n),
            psiT[n],
            psidT[n],
            columns3(G, gi, _K_P),
            columns3(G, gi, _K_V),
            columns3(G, gi, _K_R),
            columns3(G, gi, _K_OMEGA),
            M[mi, MASS],
            M[mi, GRAVITY],
        )
        code = cascade_status(law.norm_F_des, law.norm_kxk_des, law.norm_f_T, law.norm_kxk_T)
        if code != OK:
            out_status[n] = code
            continue
        out_p[n] = law.p_cmd
        out_tau[n, 0] = law.tau_x
        out_tau[n, 1] = law.tau_y
        out_tau[n, 2] = law.tau_z
        out_status[n] = OK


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
    _compiled_law = CompiledLaw.MELLINGER  # the same kernel in the simulator's compiled loop
    _gains_type = MellingerGains
    _gain_fields = gain_fields("mellinger")  # the gain table's column order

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
