"""Aerodynamics as RotorPy models them: frame drag, rotor drag, induced inflow, translational
lift and blade flapping, with the rotor wrench formed from the rotor geometry.

For body airspeed ``v_B = R^T (r_dot - w)`` (``w``: the wind, world frame, :mod:`flatctl.wind`),
body rates ``omega`` and rotor speeds ``s_i`` at rotor positions ``d_i`` (body frame), RotorPy's
``Multirotor.compute_body_wrench`` [1]_ is, term by term (flatctl's names; RotorPy's in brackets):

* local airspeed of rotor i: ``v_i = v_B + omega x d_i``;
* thrust of rotor i along k_B: ``T_i = k_F s_i^2 + k_h (v_i,x^2 + v_i,y^2)``
  [``k_eta``; translational lift ``k_h``];
* rotor drag ("H force") and induced inflow at the hub: ``H_i = -s_i diag(k_d, k_d, k_z) v_i``
  [``rotor_drag_matrix``];
* flapping moment: ``M_flap,i = -k_flap s_i (v_i x k_B)`` [``k_flap``];
* parasitic frame drag at the centre of mass: ``D = -|v_B| diag(c_D,x, c_D,y, c_D,z) v_B``
  [``drag_matrix`` of ``c_Dx, c_Dy, c_Dz``];
* force ``F_B = sum_i (T_i k_B + H_i) + D`` and moment
  ``M_B = sum_i [d_i x (T_i k_B + H_i) + M_flap,i] + sum_i sigma_i k_M s_i^2 k_B``
  (``sigma_i`` the drag-torque sign of rotor i, eq. (rotors): -, +, -, + for the "+" layout).

Without air (all coefficients zero) the wrench is eq. (rotors) of the paper: ``F_B = p k_B``,
``M_B = tau`` (a test checks the two agree).  flatctl's differences: bidirectional rotors (the
paper's future-work vehicle) use ``s_i |s_i|`` for thrust and drag torque, as everywhere in
flatctl, and ``|s_i|`` in the rotor drag and flapping terms (drag opposes the airspeed whichever
way a rotor spins; RotorPy has no reversible rotors); for ``s_i >= 0`` the terms are RotorPy's.
The forces are applied in the body frame and rotated by ``R`` into the world; gravity is
``-m g k``.  The rotor positions come from :func:`rotor_positions` (the paper's "+" layout), so
another layout changes only that function and the mixer.

Units: ``c_D`` [N/(m/s)^2 = kg/m], ``k_d``, ``k_z`` [N/((rad/s)(m/s)) = kg/rad], ``k_h``
[N/(m/s)^2 = kg/m], ``k_flap`` [N m/((rad/s)(m/s)) = kg m/rad].

References
----------
.. [1] S. Folk, J. Paulos, V. Kumar, "RotorPy: A Python-based Multirotor Simulator with
   Aerodynamics for Education and Research", arXiv:2306.04485 (2023); code
   ``rotorpy/vehicles/multirotor.py`` (``compute_body_wrench``), https://github.com/spencerfolk/rotorpy
.. [2] El Asslouj and Rastgoftar, eq. (rotors) ("+" layout, drag-torque signs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _jit
from .params import ParamArrays, QuadParams

__all__ = ["PLANT_TABLE_COLUMNS", "ROTOR_DRAG_SIGNS", "Aerodynamics", "body_wrench", "rotor_positions", "rotor_wrench"]

#: Sign sigma_i of rotor i's drag torque about k_B (eq. rotors: -k_M, +k_M, -k_M, +k_M).
ROTOR_DRAG_SIGNS = np.array([-1.0, 1.0, -1.0, 1.0])


def rotor_positions(L: np.ndarray | float) -> np.ndarray:
    """Rotor positions d_i in the body frame [m] for arm length(s) L, shape (..., 4, 3).

    The paper's "+" layout: rotor 1 at ``+L i_B``, 2 at ``-L j_B``, 3 at ``-L i_B``, 4 at ``+L j_B``.
    """
    L = np.asarray(L, dtype=float)[..., None, None]
    unit = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return L * unit


def _coefficient(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"Aerodynamics.{name} must be a real number, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"Aerodynamics.{name} must be finite and >= 0 (allowed range [0, inf)), got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Aerodynamics:
    """RotorPy's aerodynamic coefficients (see the module docstring for the model and units).

    Attributes
    ----------
    c_D : (float, float, float)
        Parasitic frame drag along i_B, j_B, k_B [N/(m/s)^2], >= 0 (one number: all three).
    k_d : float
        Rotor drag, in the rotor plane [N/((rad/s)(m/s))], >= 0.
    k_z : float
        Induced inflow, along k_B [N/((rad/s)(m/s))], >= 0.
    k_h : float
        Translational lift [N/(m/s)^2], >= 0.
    k_flap : float
        Blade flapping moment [N m/((rad/s)(m/s))], >= 0.
    """

    c_D: tuple[float, float, float] = (0.0, 0.0, 0.0)
    k_d: float = 0.0
    k_z: float = 0.0
    k_h: float = 0.0
    k_flap: float = 0.0

    def __post_init__(self) -> None:
        c = self.c_D
        if isinstance(c, (int, float)) and not isinstance(c, bool):
            c = (c, c, c)
        c = tuple(c)
        if len(c) != 3:
            raise ValueError(f"Aerodynamics.c_D must be 3 numbers (i_B, j_B, k_B) or one, got {self.c_D!r}")
        object.__setattr__(self, "c_D", tuple(_coefficient(f"c_D[{i}]", v) for i, v in enumerate(c)))
        for name in ("k_d", "k_z", "k_h", "k_flap"):
            object.__setattr__(self, name, _coefficient(name, getattr(self, name)))

    @property
    def active(self) -> bool:
        """False when every coefficient is zero (no air: no effect)."""
        return any(v > 0 for v in (*self.c_D, self.k_d, self.k_z, self.k_h, self.k_flap))

    def describe(self) -> str:
        c = ", ".join(f"{v:g}" for v in self.c_D)
        return f"aerodynamics c_D = ({c}) kg/m, k_d = {self.k_d:g}, k_z = {self.k_z:g}, k_h = {self.k_h:g}, k_flap = {self.k_flap:g}"


#: Columns of the per-vehicle table of the rotor-level plant (:func:`rotor_wrench`,
#: :func:`flatctl.vehicle.dynamics.advance_rotors`); units as in QuadParams, RotorDynamics and
#: Aerodynamics; s_lo, s_hi: the rotor speed bounds [rad/s].
PLANT_TABLE_COLUMNS = (
    "m", "g", "J_x", "J_y", "J_z", "k_F", "k_M", "tau_up", "tau_down",
    "c_Dx", "c_Dy", "c_Dz", "k_d", "k_z", "k_h", "k_flap", "s_lo", "s_hi",
)  # fmt: skip


@_jit.njit(inline="always")
def rotor_wrench(x, s, P, d, sig, wind, out):
    """Body force and moment of the rotors and the air (module docstring), compiled.

    Plain numba rather than a generated kernel: the aerodynamic terms are RotorPy's model, not
    one of the paper's equations (no derivation in ``derivations/``).  Scalars are read from the
    rows in place (slicing them costs more than the arithmetic).

    Parameters
    ----------
    x : (18,) state row [r, r_dot, R row-major, omega]; s : (4,) rotor speeds [rad/s];
    P : (len(PLANT_TABLE_COLUMNS),) the vehicle's table row; d : (4, 3) rotor positions, body
    frame [m]; sig : (4,) drag-torque signs; wind : (3,) world wind [m/s].
    out : (6,) receives (F_B, M_B) [N, N m].
    """
    k_F = P[5]
    k_M = P[6]
    k_d = P[12]
    k_z = P[13]
    k_h = P[14]
    k_flap = P[15]
    # body airspeed v_B = R^T (r_dot - wind)
    ax = x[3] - wind[0]
    ay = x[4] - wind[1]
    az = x[5] - wind[2]
    bx = x[6] * ax + x[9] * ay + x[12] * az
    by = x[7] * ax + x[10] * ay + x[13] * az
    bz = x[8] * ax + x[11] * ay + x[14] * az
    speed = math.sqrt(bx * bx + by * by + bz * bz)
    Fx = -speed * P[9] * bx
    Fy = -speed * P[10] * by
    Fz = -speed * P[11] * bz
    Mx = 0.0
    My = 0.0
    Mz = 0.0
    wx = x[15]
    wy = x[16]
    wz = x[17]
    for i in range(4):
        dx = d[i, 0]
        dy = d[i, 1]
        dz = d[i, 2]
        # local airspeed v_i = v_B + omega x d_i
        vx = bx + wy * dz - wz * dy
        vy = by + wz * dx - wx * dz
        vz = bz + wx * dy - wy * dx
        si = s[i]
        sa = abs(si)
        u = si * sa
        T = k_F * u + k_h * (vx * vx + vy * vy)
        Hx = -sa * k_d * vx
        Hy = -sa * k_d * vy
        fz = T - sa * k_z * vz
        Fx += Hx
        Fy += Hy
        Fz += fz
        # d_i x (H_x, H_y, T + H_z)
        Mx += dy * fz - dz * Hy
        My += dz * Hx - dx * fz
        Mz += dx * Hy - dy * Hx
        # flapping -k_flap |s| (v_i x k_B) = -k_flap |s| (v_y, -v_x, 0); drag torque sigma_i k_M u_i
        Mx -= k_flap * sa * vy
        My += k_flap * sa * vx
        Mz += sig[i] * k_M * u
    out[0] = Fx
    out[1] = Fy
    out[2] = Fz
    out[3] = Mx
    out[4] = My
    out[5] = Mz


@_jit.njit
def _wrench_batch(x, s, P, d, sig, wind, out):
    for n in range(x.shape[0]):
        rotor_wrench(x[n], s[n], P[n], d[n], sig, wind[n], out[n])


def body_wrench(
    state_R: np.ndarray,
    r_dot: np.ndarray,
    omega: np.ndarray,
    s: np.ndarray,
    params: QuadParams | ParamArrays,
    aero: Aerodynamics = Aerodynamics(),
    wind: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Body force F_B [N] and moment M_B [N m] of rotors and air for N vehicles (numpy front end).

    Parameters
    ----------
    state_R : (N, 3, 3) attitude; r_dot : (N, 3) world velocity [m/s]; omega : (N, 3) body
    rates [rad/s]; s : (N, 4) rotor speeds [rad/s]; params : one QuadParams or N (ParamArrays);
    aero : Aerodynamics; wind : (3,) or (N, 3) world wind [m/s] (default calm).
    """
    R = np.ascontiguousarray(np.asarray(state_R, dtype=float).reshape(-1, 9))
    n = R.shape[0]
    v = np.broadcast_to(np.asarray(r_dot, dtype=float), (n, 3))
    w = np.broadcast_to(np.asarray(omega, dtype=float), (n, 3))
    s = np.broadcast_to(np.asarray(s, dtype=float), (n, 4))
    wind = np.zeros((n, 3)) if wind is None else np.broadcast_to(np.asarray(wind, dtype=float), (n, 3))

    def col(name):
        return np.broadcast_to(np.asarray(getattr(params, name), dtype=float), (n,))

    table = {c: np.zeros(n) for c in PLANT_TABLE_COLUMNS}
    for c in ("m", "k_F", "k_M"):
        table[c] = col(c)
    table["c_Dx"], table["c_Dy"], table["c_Dz"] = (np.full(n, c) for c in aero.c_D)
    for c in ("k_d", "k_z", "k_h", "k_flap"):
        table[c] = np.full(n, getattr(aero, c))
    P = np.ascontiguousarray(np.stack([table[c] for c in PLANT_TABLE_COLUMNS], axis=1))
    x = np.zeros((n, 18))
    x[:, 3:6] = v
    x[:, 6:15] = R
    x[:, 15:18] = w
    d = np.ascontiguousarray(rotor_positions(col("L")))
    s = np.ascontiguousarray(s)
    wind = np.ascontiguousarray(wind)
    out = np.empty((n, 6))
    _wrench_batch(x, s, P, d, ROTOR_DRAG_SIGNS, wind, out)
    return out[:, :3], out[:, 3:]
