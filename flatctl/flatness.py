"""Differential flatness: what a reference asks of the vehicle (the flat-output map).

:func:`reference_inputs` evaluates the generated kernel ``flat_output_map``
(``derivations/flat_outputs.py``) on a :class:`~flatctl.trajectories.FlatOutput`:
the attitude, thrust and its derivatives, body rates and accelerations, torque and
rotor speeds that realize the reference exactly.

The rotor speeds depend on the vehicle's rotor layout and nothing else does: the generated map
gives them for the paper's "+" layout (its inverse of eq. (rotors) is inlined); for the "x"
layout they are the generated ``mixer_inverse_x`` (``derivations/model.py``) of the map's thrust
and torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .trajectories.flat_output import FlatOutput
from .vehicle.params import QuadParams
from .vehicle.rotors import rotor_speeds

__all__ = ["ReferenceInputs", "reference_inputs"]


@dataclass(frozen=True, eq=False)
class ReferenceInputs:
    """Inputs and states that realize a reference exactly (leading shape S of the reference).

    Attributes
    ----------
    R : ndarray, S + (3, 3)
        Attitude R_T, body -> world [-].
    p, p_dot, p_ddot : ndarray, S
        Thrust [N] and its first two derivatives [N/s, N/s^2].
    omega, alpha : ndarray, S + (3,)
        Body rates [rad/s] and angular accelerations [rad/s^2], body axes.
    tau : ndarray, S + (3,)
        Body torque [N m].
    u : ndarray, S + (4,)
        Signed squared rotor speeds [rad^2/s^2] of the vehicle's rotor layout.
    s : ndarray, S + (4,)
        Rotor speeds [rad/s] (negative where the reference needs reversed rotors).
    norm_f, norm_kxk, den_alpha_k : ndarray, S
        Singularity measures: |r'' + g k| [m/s^2], |(k x h) x k_B| [-], (k x h) . j_B [-].
    """

    R: np.ndarray
    p: np.ndarray
    p_dot: np.ndarray
    p_ddot: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    tau: np.ndarray
    u: np.ndarray
    s: np.ndarray
    norm_f: np.ndarray
    norm_kxk: np.ndarray
    den_alpha_k: np.ndarray

    def feasible(self, params: QuadParams, margin: float = 0.0) -> np.ndarray:
        """True where every rotor's squared speed is within its bounds (shrunk by ``margin``, a fraction)."""
        hi = (1.0 - margin) * params.s_max**2
        lo = -hi if params.bidirectional else margin * params.s_max**2
        return np.all((self.u >= lo) & (self.u <= hi), axis=-1)


def reference_inputs(reference: FlatOutput, params: QuadParams) -> ReferenceInputs:
    """Evaluate the flat-output map on ``reference`` for the vehicle ``params``.

    Parameters
    ----------
    reference : FlatOutput
        Flat outputs of leading shape S (times, vehicles, or both).
    params : QuadParams
        The vehicle (m, J, k_F, k_M, L; rotor kind).

    Returns
    -------
    ReferenceInputs
        Attitude, thrust, rates, torque and rotor speeds that fly the reference exactly.
    """
    f = reference
    with np.errstate(divide="ignore", invalid="ignore"):
        out = kernels.get("flat_output_map")(
            f.r_ddot[..., 0],
            f.r_ddot[..., 1],
            f.r_ddot[..., 2],
            f.r_dddot[..., 0],
            f.r_dddot[..., 1],
            f.r_dddot[..., 2],
            f.r_ddddot[..., 0],
            f.r_ddddot[..., 1],
            f.r_ddddot[..., 2],
            f.psi,
            f.psi_dot,
            f.psi_ddot,
            params.m,
            params.g,
            params.J_x,
            params.J_y,
            params.J_z,
            params.k_F,
            params.k_M,
            params.L,
        )
    out = [np.broadcast_to(np.asarray(o, dtype=float), f.shape) for o in out]
    if params.layout != "+":
        with np.errstate(divide="ignore", invalid="ignore"):
            ux = kernels.get("mixer_inverse_x")(out[9], out[18], out[19], out[20], params.k_F, params.k_M, params.L)
        out[21:25] = [np.broadcast_to(np.asarray(o, dtype=float), f.shape) for o in ux]
    u = np.stack(out[21:25], -1)
    return ReferenceInputs(
        R=np.stack(out[0:9], -1).reshape(*f.shape, 3, 3),
        p=out[9],
        p_dot=out[10],
        p_ddot=out[11],
        omega=np.stack(out[12:15], -1),
        alpha=np.stack(out[15:18], -1),
        tau=np.stack(out[18:21], -1),
        u=u,
        s=rotor_speeds(u),
        norm_f=out[25],
        norm_kxk=out[26],
        den_alpha_k=out[27],
    )
