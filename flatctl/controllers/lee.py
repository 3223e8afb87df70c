"""The Lee-Leok-McClamroch geometric tracking controller on SE(3), a second cascaded controller.

Lee et al. [1]_ (CDC 2010) control the thrust direction with a position loop and the full
attitude with a geometric attitude loop, like the Mellinger controller, but with the
gyroscopic and feedforward torque terms of their eq. (16).  In flatctl's frames (world
z up, gravity ``-g k``, torque and body rates in body axes):

    e_x     = r - r_T,   e_v = r_dot - r_dot_T                               [1, eq. 11]
    F_des   = -k_x e_x - k_v e_v + m g k + m r''_T                           [1, eq. 15]
    f       = F_des . R e_3                                                  [1, eq. 15]
    b_3c    = F_des / |F_des|                                                [1, eq. 17]
    R_c     = [b_1c, b_2c, b_3c]                                             (see below)
    e_R     = 1/2 (R_c^T R - R^T R_c)^vee                                    [1, eq. 10]
    e_Omega = Omega - R^T R_c Omega_c                                        [1, eq. 11]
    M       = -k_R e_R - k_Omega e_Omega + Omega x J Omega
              - J (hat(Omega) R^T R_c Omega_c - R^T R_c Omega_c')            [1, eq. 16]

Where flatctl follows the paper and where it departs from it
------------------------------------------------------------
* **Follows [1]**: the position law and thrust (eq. 15), b_3c (eq. 17), the attitude and
  angular-velocity errors (eqs. 10-11) and the moment with its gyroscopic and feedforward
  terms (eq. 16), all literally.
* **Flatness feedforward for Omega_c and Omega_c'**: [1] defines the commanded angular
  velocity by ``hat(Omega_c) = R_c^T R_c'`` and assumes R_c' and R_c'' available; both depend
  on the state through F_des (they need the vehicle's jerk and snap).  flatctl takes them from
  the flat-output map of the reference (``flatctl.flatness``; generated kernel
  ``flat_output_map``): ``Omega_c = omega_T`` and ``Omega_c' = alpha_T``, the body rates and
  angular acceleration that realize the reference exactly.  They equal [1]'s on the
  reference (zero error), so the controller tracks the reference exactly there (zero
  residual torque, unlike the printed Mellinger law), and differ by terms of first order in
  the tracking error elsewhere.
* **Heading construction of R_c**: [1] sets ``b_2c = b_3c x b_1d / |.|``, ``b_1c = b_2c x
  b_3c`` (the projection of the desired heading ``b_1d`` on the plane normal to b_3c).
  flatctl uses the paper's eq. (i_b) instead, ``b_1c = (k x h_T) x b_3c / |.|``: it keeps the
  paper's yaw (the heading of i_B is exactly h_T = (cos psi_T, sin psi_T, 0)), so that R_c on
  the reference is the flat-output map's R_T and omega_T, alpha_T are its exact rate and
  acceleration.  The two constructions agree at hover and whenever the tilt is along the
  heading; elsewhere they differ by a rotation about b_3c of second order in the tilt.
* Gains are designed like the Mellinger gains (same linear design models: ``m e'' + k_v e'
  + k_x e = 0`` and ``J_i theta'' + k_Omega theta' + k_R theta = 0``, the latter exact for
  eq. (16) near R = R_c), with :class:`~flatctl.controllers.gains.GainConvention` PLANT or
  MONIC; see :func:`lee_gains`.

Singular points give statuses: ``ZERO_FORCE`` (F_des = 0), ``SINGULAR_BODY_FRAME``
(eq. (i_b) undefined), ``SINGULAR_REFERENCE`` (the reference's flat-output map undefined).

References
----------
.. [1] T. Lee, M. Leok and N. H. McClamroch, "Geometric tracking control of a quadrotor UAV
   on SE(3)", 49th IEEE Conference on Decision and Control (CDC), 2010, pp. 5420-5425.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import _jit
from ..vehicle.params import ParamArrays, QuadParams
from ._common import FORCE_EPS, FRAME_EPS, cascade_attitude, input_status
from .base import ControllerStatus, StatelessController
from .gains import PAPER_POLES, GainConvention, LoopDesign, cascade_designs

__all__ = ["LeeController", "LeeGains", "lee_gains"]

_OK = int(ControllerStatus.OK)
_SING_REF = int(ControllerStatus.SINGULAR_REFERENCE)
#: Smallest |(k x h_T) . j_B,T| of the reference (denominator of eq. om_k) before the
#: reference counts as singular.
REF_YAW_EPS = 1e-9


@dataclass(frozen=True, eq=False)
class LeeGains:
    """Gains of the Lee et al. controller (diagonal gain matrices as vectors) [1, eqs. 15-16].

    Attributes
    ----------
    k_x : ndarray, shape (3,) or (N, 3)
        Gain on the position error e_x, world axes [N/m].
    k_v : ndarray, shape (3,) or (N, 3)
        Gain on the velocity error e_v, world axes [N s/m].
    k_R : ndarray, shape (3,) or (N, 3)
        Gain on the attitude error e_R, body axes [N m].
    k_Omega : ndarray, shape (3,) or (N, 3)
        Gain on the angular-velocity error e_Omega, body axes [N m s].
    designs : tuple of LoopDesign
        Requested and realized eigenvalues of the design models (empty for stacked batches).
    """

    k_x: np.ndarray
    k_v: np.ndarray
    k_R: np.ndarray
    k_Omega: np.ndarray
    designs: tuple[LoopDesign, ...] = ()

    def __post_init__(self) -> None:
        for name in ("k_x", "k_v", "k_R", "k_Omega"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape[-1:] != (3,):
                raise ValueError(f"LeeGains.{name} must have shape (..., 3), got {arr.shape}")
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise ValueError(f"LeeGains.{name} must be finite and > 0, got {arr}")
            object.__setattr__(self, name, arr)


def lee_gains(
    position_poles: Sequence[complex] = PAPER_POLES.mellinger_position,
    attitude_poles: Sequence[complex] = PAPER_POLES.mellinger_attitude_complex,
    params: QuadParams | None = None,
    convention: GainConvention = GainConvention.PLANT,
) -> LeeGains:
    """Lee gains placing the poles of ``m e'' = F`` (position) and ``J_i theta'' = M_i`` (attitude).

    The design is the Mellinger controller's (:func:`~flatctl.controllers.gains.cascade_designs`);
    only the names follow [1]: k_x on the position error, k_v on the velocity error.

    Parameters
    ----------
    position_poles : 2 poles [1/s], the same on the three world axes.
    attitude_poles : 2 poles [1/s], the same on the three body axes.
    params : QuadParams
        Vehicle model (m, J); default Table I.
    convention : GainConvention
        PLANT (scaled by m and J_i: the design models realize the requested poles) or MONIC
        (unscaled monic coefficients), as for the Mellinger gains.
    """
    dp, da = cascade_designs(position_poles, attitude_poles, params, convention, "Lee")
    k_x, k_v = dp.gains
    return LeeGains(
        k_x=np.full(3, k_x),
        k_v=np.full(3, k_v),
        k_R=np.array([d.gains[0] for d in da]),
        k_Omega=np.array([d.gains[1] for d in da]),
        designs=(dp, *da),
    )


@_jit.njit
def lee_step_kernel(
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
    """Batched Lee et al. step over N vehicles (see module docstring).

    G : (1 or N, 12) gains [k_x (3), k_v (3), k_R (3), k_Omega (3)]; M : (1 or N, 8) model
    [m, g, J_x, J_y, J_z, k_F, k_M, L].  A table with one row is shared by every vehicle.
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
        # [1, eq. 15]: F_des = -k_x e_x - k_v e_v + m g k + m r''_T, f = F_des . k_B; [1, eq. 10]: e_R
        code, f, eR0, eR1, eR2 = cascade_attitude(n, r, rT, v, vT, aT, psiT, R, G, gi, mn, gn, Rd)
        if code != _OK:
            out_status[n] = code
            continue
        Rn = R[n]
        fo = _jit.flat_output_map(
            aT[n, 0],
            aT[n, 1],
            aT[n, 2],
            jT[n, 0],
            jT[n, 1],
            jT[n, 2],
            sT[n, 0],
            sT[n, 1],
            sT[n, 2],
            psiT[n],
            psidT[n],
            psiddT[n],
            mn,
            gn,
            M[mi, 2],
            M[mi, 3],
            M[mi, 4],
            M[mi, 5],
            M[mi, 6],
            M[mi, 7],
        )
        # outputs: R_T (9), p, p', p'', omega (3), alpha (3), tau (3), u (4), norm_f, norm_kxk, den
        if not (fo[25] > FORCE_EPS and fo[26] > FRAME_EPS and abs(fo[27]) > REF_YAW_EPS):
            out_status[n] = _SING_REF
            continue
        # Q = R^T R_c: Omega_c and Omega_c' (flatness feedforward) taken to the body frame
        Wc0 = fo[12]
        Wc1 = fo[13]
        Wc2 = fo[14]
        Ac0 = fo[15]
        Ac1 = fo[16]
        Ac2 = fo[17]
        q0 = q1 = q2 = 0.0  # R^T R_c Omega_c
        a0 = a1 = a2 = 0.0  # R^T R_c Omega_c'
        for i in range(3):
            # (R_c Omega_c)_i and (R_c Omega_c')_i in world axes
            cw = Rd[i, 0] * Wc0 + Rd[i, 1] * Wc1 + Rd[i, 2] * Wc2
            ca = Rd[i, 0] * Ac0 + Rd[i, 1] * Ac1 + Rd[i, 2] * Ac2
            q0 += Rn[i, 0] * cw
            q1 += Rn[i, 1] * cw
            q2 += Rn[i, 2] * cw
            a0 += Rn[i, 0] * ca
            a1 += Rn[i, 1] * ca
            a2 += Rn[i, 2] * ca
        w0 = w[n, 0]
        w1 = w[n, 1]
        w2 = w[n, 2]
        # [1, eq. 11]
        eW0 = w0 - q0
        eW1 = w1 - q1
        eW2 = w2 - q2
        J0 = M[mi, 2]
        J1 = M[mi, 3]
        J2 = M[mi, 4]
        # Omega x J Omega
        g0 = w1 * J2 * w2 - w2 * J1 * w1
        g1 = w2 * J0 * w0 - w0 * J2 * w2
        g2 = w0 * J1 * w1 - w1 * J0 * w0
        # hat(Omega) R^T R_c Omega_c = Omega x q
        h0 = w1 * q2 - w2 * q1
        h1 = w2 * q0 - w0 * q2
        h2 = w0 * q1 - w1 * q0
        # [1, eq. 16]
        out_p[n] = f
        out_tau[n, 0] = -G[gi, 6] * eR0 - G[gi, 9] * eW0 + g0 - J0 * (h0 - a0)
        out_tau[n, 1] = -G[gi, 7] * eR1 - G[gi, 10] * eW1 + g1 - J1 * (h1 - a1)
        out_tau[n, 2] = -G[gi, 8] * eR2 - G[gi, 11] * eW2 + g2 - J2 * (h2 - a2)
        out_status[n] = _OK


class LeeController(StatelessController):
    """The Lee et al. geometric SE(3) tracking controller (see module docstring).

    Parameters
    ----------
    gains : LeeGains, optional
        Default: :func:`lee_gains` with the paper's Mellinger poles (complex attitude poles
        -0.5 +- 3j, position poles -5, -5), ``GainConvention.PLANT``.
    params : QuadParams or sequence of QuadParams
        Vehicle model (m, g, J, and k_F, k_M, L for the flat-output map); one set or one per
        vehicle.
    dt : float
        Control period [s] (default 0.01); the law itself is memoryless.

    References
    ----------
    .. [1] T. Lee, M. Leok and N. H. McClamroch, "Geometric tracking control of a quadrotor
       UAV on SE(3)", CDC 2010.
    """

    _kernel = staticmethod(lee_step_kernel)
    _gains_type = LeeGains
    _gain_fields = ("k_x", "k_v", "k_R", "k_Omega")  # kernel column order

    def __init__(
        self,
        gains: LeeGains | None = None,
        params: QuadParams | Sequence[QuadParams] | ParamArrays = QuadParams(),
        dt: float = 0.01,
    ) -> None:
        super().__init__(gains, params, dt)

    def _default_gains(self, params: QuadParams) -> LeeGains:
        return lee_gains(params=params, convention=GainConvention.PLANT)

    def __repr__(self) -> str:
        return f"LeeController(dt={self.dt})"
