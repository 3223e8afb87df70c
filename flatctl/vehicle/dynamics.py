"""Rigid-body dynamics (eqs. translation, rotational) and the fixed-step integrator.

The state derivative is the generated kernel ``rigid_body_rhs`` (``derivations/model.py``):

    m r''   = p k_B - m g k                   (translation)
    R'      = R hat(omega_B)                  (R' = [w x i_B, w x j_B, w x k_B])
    J alpha = tau_B - omega_B x (J omega_B)   (rotational, body axes)

Integration is classical RK4 on the embedded state (r, r_dot, R, omega), followed by one
Newton-Schulz step ``R <- R (3 I - R^T R) / 2`` towards the orthogonal polar factor.
The RK4 defect of R^T R is O(h^5) per step, the projection removes it to O(h^10), so R
stays in SO(3) to rounding while the method keeps order 4.

Batched: N vehicles advance together in one compiled loop (state array (N, 18):
r, r_dot, R row-major, omega), each with its own parameters; the arithmetic per vehicle
is independent of N, so a batch equals N single runs bit for bit.

Two kernels advance the state array:

* :func:`advance` - the paper's plant: the realized wrench (thrust ``p`` along k_B, body torque
  ``tau``) held over the control period (zero-order hold).  It is the plant of every run without
  plant effects, unchanged by them.
* :func:`advance_rotors` - the plant with rotor dynamics and aerodynamics
  (:mod:`flatctl.vehicle.motors`, :mod:`flatctl.vehicle.aero`): the rotor speeds ``s`` (N, 4)
  [rad/s] are a separate state array beside ``x`` (the (N, 18) layout is unchanged), advanced
  exactly towards the held command, and the body wrench of rotors and air is evaluated at every
  RK4 stage (same RK4 and projection).  Its right-hand side is plain numba, not a generated
  kernel: the aerodynamic terms are RotorPy's model, not a derived equation of the paper; with no
  air and instantaneous rotors it equals eq. (rotors) (tested).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .. import _jit, kernels
from .aero import PLANT_TABLE_COLUMNS, rotor_wrench
from .params import ParamArrays, QuadParams, stack_params
from .state import VehicleState

__all__ = [
    "PLANT_TABLE_COLUMNS",
    "STATE_SIZE",
    "advance",
    "advance_rotors",
    "integrate",
    "pack",
    "state_derivative",
    "unpack",
]

STATE_SIZE = 18


def pack(state: VehicleState) -> np.ndarray:
    """The state array of a (batched) state.

    Parameters
    ----------
    state : VehicleState
        One vehicle or a batch of N.

    Returns
    -------
    ndarray, shape (N, 18)
        [r [m], r_dot [m/s], R row-major [-], omega [rad/s, body]]; N = 1 for one vehicle.
    """
    s = state.batched()
    n = s.n
    return np.concatenate([s.r, s.r_dot, s.R.reshape(n, 9), s.omega], axis=1)


def unpack(x: np.ndarray) -> VehicleState:
    """Views of a state array as a batched :class:`VehicleState` (no copy).

    Parameters
    ----------
    x : ndarray, shape (N, 18)
        float64 state array [m, m/s, -, rad/s] (:func:`pack`).

    Returns
    -------
    VehicleState
        Batch shape (N,), fields viewing ``x``.

    Raises
    ------
    ValueError
        If ``x`` is not a float64 array of shape (N, 18).
    """
    n = x.shape[0]
    if x.dtype != np.float64 or x.ndim != 2 or x.shape[1] != STATE_SIZE:
        raise ValueError(f"unpack: x must be a float64 array of shape (N, {STATE_SIZE}), got {x.dtype} {x.shape}")
    return VehicleState._unchecked(x[:, 0:3], x[:, 3:6], x[:, 6:15].reshape(n, 3, 3), x[:, 15:18])


def state_derivative(
    state: VehicleState, p: np.ndarray, tau: np.ndarray, params: QuadParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The state derivative (eqs. translation, rotational), evaluated with numpy.

    Parameters
    ----------
    state : VehicleState
        One vehicle or a batch of N.
    p : ndarray, shape () or (N,)
        Thrust along k_B [N].
    tau : ndarray, shape (3,) or (N, 3)
        Body torque [N m, body axes].
    params : QuadParams
        The vehicle (m [kg], g [m/s^2], J [kg m^2]).

    Returns
    -------
    r_dot : ndarray, shape S + (3,)
        Velocity [m/s] (S: the state's batch shape).
    r_ddot : ndarray, shape S + (3,)
        Acceleration [m/s^2].
    R_dot : ndarray, shape S + (3, 3)
        Attitude rate R hat(omega) [1/s].
    omega_dot : ndarray, shape S + (3,)
        Angular acceleration [rad/s^2, body axes].
    """
    R = state.R
    w = state.omega
    tau = np.asarray(tau, dtype=float)
    out = kernels.get("rigid_body_rhs")(
        *(R[..., i, j] for i in range(3) for j in range(3)),
        w[..., 0],
        w[..., 1],
        w[..., 2],
        np.asarray(p, dtype=float),
        tau[..., 0],
        tau[..., 1],
        tau[..., 2],
        params.m,
        params.g,
        params.J_x,
        params.J_y,
        params.J_z,
    )
    out = np.broadcast_arrays(*out)
    r_ddot = np.stack(out[0:3], -1)
    R_dot = np.stack(out[3:12], -1).reshape(*r_ddot.shape[:-1], 3, 3)
    omega_dot = np.stack(out[12:15], -1)
    return state.r_dot.copy(), r_ddot, R_dot, omega_dot


@_jit.njit
def _rhs(x, p, tx, ty, tz, m, g, Jx, Jy, Jz, out):
    d = _jit.rigid_body_rhs(
        x[6],
        x[7],
        x[8],
        x[9],
        x[10],
        x[11],
        x[12],
        x[13],
        x[14],
        x[15],
        x[16],
        x[17],
        p,
        tx,
        ty,
        tz,
        m,
        g,
        Jx,
        Jy,
        Jz,
    )
    out[0] = x[3]
    out[1] = x[4]
    out[2] = x[5]
    for k in range(3):
        out[3 + k] = d[k]
    for k in range(9):
        out[6 + k] = d[3 + k]
    for k in range(3):
        out[15 + k] = d[12 + k]


@_jit.njit(inline="always")
def _newton_schulz(R0, R1, R2, R3, R4, R5, R6, R7, R8):
    """One Newton-Schulz step R (3I - R^T R)/2 of a row-major R, as 9 scalars (no array: no allocation)."""
    # M = R^T R, M[3 i + j] = R[i] R[j] + R[3 + i] R[3 + j] + R[6 + i] R[6 + j]
    M0 = R0 * R0 + R3 * R3 + R6 * R6
    M1 = R0 * R1 + R3 * R4 + R6 * R7
    M2 = R0 * R2 + R3 * R5 + R6 * R8
    M3 = R1 * R0 + R4 * R3 + R7 * R6
    M4 = R1 * R1 + R4 * R4 + R7 * R7
    M5 = R1 * R2 + R4 * R5 + R7 * R8
    M6 = R2 * R0 + R5 * R3 + R8 * R6
    M7 = R2 * R1 + R5 * R4 + R8 * R7
    M8 = R2 * R2 + R5 * R5 + R8 * R8
    # C = 3 I - M (column j: C[k, j] = (3 if k == j else 0) - M[3 k + j])
    C0 = 3.0 - M0
    C1 = 0.0 - M1
    C2 = 0.0 - M2
    C3 = 0.0 - M3
    C4 = 3.0 - M4
    C5 = 0.0 - M5
    C6 = 0.0 - M6
    C7 = 0.0 - M7
    C8 = 3.0 - M8
    # Rn[3 i + j] = 0.5 (((0 + R[3 i] C[0, j]) + R[3 i + 1] C[1, j]) + R[3 i + 2] C[2, j])
    return (
        0.5 * (((0.0 + R0 * C0) + R1 * C3) + R2 * C6),
        0.5 * (((0.0 + R0 * C1) + R1 * C4) + R2 * C7),
        0.5 * (((0.0 + R0 * C2) + R1 * C5) + R2 * C8),
        0.5 * (((0.0 + R3 * C0) + R4 * C3) + R5 * C6),
        0.5 * (((0.0 + R3 * C1) + R4 * C4) + R5 * C7),
        0.5 * (((0.0 + R3 * C2) + R4 * C5) + R5 * C8),
        0.5 * (((0.0 + R6 * C0) + R7 * C3) + R8 * C6),
        0.5 * (((0.0 + R6 * C1) + R7 * C4) + R8 * C7),
        0.5 * (((0.0 + R6 * C2) + R7 * C5) + R8 * C8),
    )


@_jit.njit
def _project_rotation(x):
    """One Newton-Schulz step R <- R (3I - R^T R)/2 on x[6:15] (row-major R)."""
    Rn = _newton_schulz(x[6], x[7], x[8], x[9], x[10], x[11], x[12], x[13], x[14])
    for k in range(9):
        x[6 + k] = Rn[k]


@_jit.njit
def _rk4_vehicle(x, p, tx, ty, tz, m, g, Jx, Jy, Jz, dt, n_steps, k1, k2, k3, k4, xt):
    for _ in range(n_steps):
        _rhs(x, p, tx, ty, tz, m, g, Jx, Jy, Jz, k1)
        for i in range(18):
            xt[i] = x[i] + 0.5 * dt * k1[i]
        _rhs(xt, p, tx, ty, tz, m, g, Jx, Jy, Jz, k2)
        for i in range(18):
            xt[i] = x[i] + 0.5 * dt * k2[i]
        _rhs(xt, p, tx, ty, tz, m, g, Jx, Jy, Jz, k3)
        for i in range(18):
            xt[i] = x[i] + dt * k3[i]
        _rhs(xt, p, tx, ty, tz, m, g, Jx, Jy, Jz, k4)
        for i in range(18):
            x[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        _project_rotation(x)


@_jit.njit
def advance_serial(x, p, tau, m, g, Jx, Jy, Jz, dt, n_steps, active):
    """Advance every active vehicle of x (N, 18) by n_steps RK4 steps of dt under a held wrench."""
    work = np.empty((5, 18))
    advance_serial_into(x, p, tau, m, g, Jx, Jy, Jz, dt, n_steps, active, work)


@_jit.njit
def advance_serial_into(x, p, tau, m, g, Jx, Jy, Jz, dt, n_steps, active, work):
    """:func:`advance_serial` with the caller's work array (5, 18) (a loop allocates it once)."""
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xt = work[4]
    for n in range(x.shape[0]):
        if active[n]:
            _rk4_vehicle(
                x[n],
                p[n],
                tau[n, 0],
                tau[n, 1],
                tau[n, 2],
                m[n],
                g[n],
                Jx[n],
                Jy[n],
                Jz[n],
                dt,
                n_steps,
                k1,
                k2,
                k3,
                k4,
                xt,
            )


@_jit.njit(parallel=True)
def advance_parallel(x, p, tau, m, g, Jx, Jy, Jz, dt, n_steps, active):
    """As :func:`advance_serial`, vehicles spread over threads (same arithmetic per vehicle)."""
    for n in numba.prange(x.shape[0]):
        if active[n]:
            k1 = np.empty(18)
            k2 = np.empty(18)
            k3 = np.empty(18)
            k4 = np.empty(18)
            xt = np.empty(18)
            _rk4_vehicle(
                x[n],
                p[n],
                tau[n, 0],
                tau[n, 1],
                tau[n, 2],
                m[n],
                g[n],
                Jx[n],
                Jy[n],
                Jz[n],
                dt,
                n_steps,
                k1,
                k2,
                k3,
                k4,
                xt,
            )


@_jit.njit(inline="always")
def _rhs_soa(X, p, tx, ty, tz, m, g, Jx, Jy, Jz, out):
    """:func:`_rhs` for every vehicle (column) of a structure-of-arrays state X (18, n)."""
    for v in range(X.shape[1]):
        d = _jit.rigid_body_rhs_inline(
            X[6, v],
            X[7, v],
            X[8, v],
            X[9, v],
            X[10, v],
            X[11, v],
            X[12, v],
            X[13, v],
            X[14, v],
            X[15, v],
            X[16, v],
            X[17, v],
            p[v],
            tx[v],
            ty[v],
            tz[v],
            m[v],
            g[v],
            Jx[v],
            Jy[v],
            Jz[v],
        )
        out[0, v] = X[3, v]
        out[1, v] = X[4, v]
        out[2, v] = X[5, v]
        out[3, v] = d[0]
        out[4, v] = d[1]
        out[5, v] = d[2]
        out[6, v] = d[3]
        out[7, v] = d[4]
        out[8, v] = d[5]
        out[9, v] = d[6]
        out[10, v] = d[7]
        out[11, v] = d[8]
        out[12, v] = d[9]
        out[13, v] = d[10]
        out[14, v] = d[11]
        out[15, v] = d[12]
        out[16, v] = d[13]
        out[17, v] = d[14]


@_jit.njit(inline="always")
def _project_soa(X):
    """:func:`_project_rotation` for every vehicle (column) of X (18, n), the same operations in the same order.

    The arithmetic of :func:`_newton_schulz`, written out per column: calling that tuple-valued
    helper inside the vector loop costs 7 % more instructions (callgrind, N = 192).
    """
    for v in range(X.shape[1]):
        R0 = X[6, v]
        R1 = X[7, v]
        R2 = X[8, v]
        R3 = X[9, v]
        R4 = X[10, v]
        R5 = X[11, v]
        R6 = X[12, v]
        R7 = X[13, v]
        R8 = X[14, v]
        # M = R^T R, M[3 i + j] = R[i] R[j] + R[3 + i] R[3 + j] + R[6 + i] R[6 + j]
        M0 = R0 * R0 + R3 * R3 + R6 * R6
        M1 = R0 * R1 + R3 * R4 + R6 * R7
        M2 = R0 * R2 + R3 * R5 + R6 * R8
        M3 = R1 * R0 + R4 * R3 + R7 * R6
        M4 = R1 * R1 + R4 * R4 + R7 * R7
        M5 = R1 * R2 + R4 * R5 + R7 * R8
        M6 = R2 * R0 + R5 * R3 + R8 * R6
        M7 = R2 * R1 + R5 * R4 + R8 * R7
        M8 = R2 * R2 + R5 * R5 + R8 * R8
        # C = 3 I - M (column j: C[k, j] = (3 if k == j else 0) - M[3 k + j])
        C0 = 3.0 - M0
        C1 = 0.0 - M1
        C2 = 0.0 - M2
        C3 = 0.0 - M3
        C4 = 3.0 - M4
        C5 = 0.0 - M5
        C6 = 0.0 - M6
        C7 = 0.0 - M7
        C8 = 3.0 - M8
        # Rn[3 i + j] = 0.5 (((0 + R[3 i] C[0, j]) + R[3 i + 1] C[1, j]) + R[3 i + 2] C[2, j])
        X[6, v] = 0.5 * (((0.0 + R0 * C0) + R1 * C3) + R2 * C6)
        X[7, v] = 0.5 * (((0.0 + R0 * C1) + R1 * C4) + R2 * C7)
        X[8, v] = 0.5 * (((0.0 + R0 * C2) + R1 * C5) + R2 * C8)
        X[9, v] = 0.5 * (((0.0 + R3 * C0) + R4 * C3) + R5 * C6)
        X[10, v] = 0.5 * (((0.0 + R3 * C1) + R4 * C4) + R5 * C7)
        X[11, v] = 0.5 * (((0.0 + R3 * C2) + R4 * C5) + R5 * C8)
        X[12, v] = 0.5 * (((0.0 + R6 * C0) + R7 * C3) + R8 * C6)
        X[13, v] = 0.5 * (((0.0 + R6 * C1) + R7 * C4) + R8 * C7)
        X[14, v] = 0.5 * (((0.0 + R6 * C2) + R7 * C5) + R8 * C8)


@_jit.njit
def advance_soa(X, p, tx, ty, tz, m, g, Jx, Jy, Jz, dt, n_steps, active, K1, K2, K3, K4, XT, X0):
    """:func:`advance_serial` on a structure-of-arrays state: the same bytes, vectorized across vehicles.

    Parameters
    ----------
    X : ndarray, shape (18, n)
        State of n vehicles, one column each (rows as in :func:`pack`) [m, m/s, -, rad/s]; the
        active columns are advanced in place.
    p, tx, ty, tz : ndarray, shape (n,)
        Held thrust [N] and body torque [N m].
    m, g, Jx, Jy, Jz : ndarray, shape (n,)
        Mass [kg], gravity [m/s^2], inertia [kg m^2].
    dt : float
        RK4 step [s].
    n_steps : int
        Number of steps.
    active : ndarray of bool, shape (n,)
        Vehicles to advance; the others keep their state.
    K1, K2, K3, K4, XT, X0 : ndarray, shape (18, n)
        Work arrays [units of X and X / s].

    Notes
    -----
    Every vehicle's arithmetic is that of :func:`_rk4_vehicle` operation for operation (no
    fast-math, so vector lanes round like scalars); loops over vehicles are innermost, so LLVM
    vectorizes them.  Inactive vehicles are computed too and restored at the end.
    """
    n = X.shape[1]
    for i in range(18):
        for v in range(n):
            X0[i, v] = X[i, v]
    for _ in range(n_steps):
        _rhs_soa(X, p, tx, ty, tz, m, g, Jx, Jy, Jz, K1)
        for i in range(18):
            for v in range(n):
                XT[i, v] = X[i, v] + 0.5 * dt * K1[i, v]
        _rhs_soa(XT, p, tx, ty, tz, m, g, Jx, Jy, Jz, K2)
        for i in range(18):
            for v in range(n):
                XT[i, v] = X[i, v] + 0.5 * dt * K2[i, v]
        _rhs_soa(XT, p, tx, ty, tz, m, g, Jx, Jy, Jz, K3)
        for i in range(18):
            for v in range(n):
                XT[i, v] = X[i, v] + dt * K3[i, v]
        _rhs_soa(XT, p, tx, ty, tz, m, g, Jx, Jy, Jz, K4)
        for i in range(18):
            for v in range(n):
                X[i, v] = X[i, v] + (dt / 6.0) * (K1[i, v] + 2.0 * K2[i, v] + 2.0 * K3[i, v] + K4[i, v])
        _project_soa(X)
    for v in range(n):
        if not active[v]:
            for i in range(18):
                X[i, v] = X0[i, v]


PARALLEL_THRESHOLD = 256  # vehicles; below this the serial loop is faster


def advance(
    x: np.ndarray, p: np.ndarray, tau: np.ndarray, params: ParamArrays, dt: float, n_steps: int, active: np.ndarray
) -> None:
    """In place: RK4-advance the state array by ``n_steps`` steps under a held wrench.

    Parameters
    ----------
    x : ndarray, shape (N, 18)
        State array [m, m/s, -, rad/s] (:func:`pack`); the active rows are advanced.
    p : ndarray, shape (N,)
        Thrust along k_B [N], held.
    tau : ndarray, shape (N, 3)
        Body torque [N m, body axes], held.
    params : ParamArrays
        The N vehicles.
    dt : float
        RK4 step [s].
    n_steps : int
        Number of steps.
    active : ndarray of bool, shape (N,)
        Vehicles to advance (the others are left as they are).
    """
    kernel = advance_parallel if x.shape[0] >= PARALLEL_THRESHOLD else advance_serial
    kernel(x, p, tau, params.m, params.g, params.J_x, params.J_y, params.J_z, float(dt), int(n_steps), active)


# ----------------------------------------------------------------- rotors and air
@_jit.njit(inline="always")
def _rhs_body(x, F, m, g, Jx, Jy, Jz, out):
    """State derivative under a body force F[0:3] [N] and body moment F[3:6] [N m].

    m r'' = R F_B - m g k;  R' = R hat(omega);  J omega' = M_B - omega x (J omega)
    (eqs. translation, rotational with a general body force; plain numba, see the module docstring).
    """
    wx = x[15]
    wy = x[16]
    wz = x[17]
    out[0] = x[3]
    out[1] = x[4]
    out[2] = x[5]
    out[3] = (x[6] * F[0] + x[7] * F[1] + x[8] * F[2]) / m
    out[4] = (x[9] * F[0] + x[10] * F[1] + x[11] * F[2]) / m
    out[5] = (x[12] * F[0] + x[13] * F[1] + x[14] * F[2]) / m - g
    for i in range(3):
        a = x[6 + 3 * i]
        b = x[7 + 3 * i]
        c = x[8 + 3 * i]
        # row i of R hat(omega), hat(omega) = [[0, -wz, wy], [wz, 0, -wx], [-wy, wx, 0]]
        out[6 + 3 * i] = b * wz - c * wy
        out[7 + 3 * i] = c * wx - a * wz
        out[8 + 3 * i] = a * wy - b * wx
    out[15] = (F[3] - (wy * Jz * wz - wz * Jy * wy)) / Jx
    out[16] = (F[4] - (wz * Jx * wx - wx * Jz * wz)) / Jy
    out[17] = (F[5] - (wx * Jy * wy - wy * Jx * wx)) / Jz


@_jit.njit(inline="always")
def _rhs_rotors(x, s, P, d, sig, wind, F, out):
    rotor_wrench(x, s, P, d, sig, wind, F)
    _rhs_body(x, F, P[0], P[1], P[2], P[3], P[4], out)


@_jit.njit
def _rk4_rotors_vehicle(x, s, s_cmd, P, d, sig, wind, dt, n_steps, k1, k2, k3, k4, xt, F, sa, sb, sc, decay):
    """n_steps RK4 steps of one vehicle with rotor speeds s(t) exact under the held command."""
    for i in range(4):
        c = min(max(s_cmd[i], P[16]), P[17])
        sc[i] = c
        tau = P[7] if abs(c) > abs(s[i]) else P[8]
        if tau > 0.0:
            decay[i] = math.exp(-0.5 * dt / tau)  # over half an RK4 step
        else:
            decay[i] = 0.0
            s[i] = c  # instantaneous rotor
    for _ in range(n_steps):
        for i in range(4):
            sa[i] = s[i]
            sb[i] = sc[i] + (s[i] - sc[i]) * decay[i]  # t + dt/2
            s[i] = sc[i] + (sb[i] - sc[i]) * decay[i]  # t + dt
        _rhs_rotors(x, sa, P, d, sig, wind, F, k1)
        for i in range(18):
            xt[i] = x[i] + 0.5 * dt * k1[i]
        _rhs_rotors(xt, sb, P, d, sig, wind, F, k2)
        for i in range(18):
            xt[i] = x[i] + 0.5 * dt * k2[i]
        _rhs_rotors(xt, sb, P, d, sig, wind, F, k3)
        for i in range(18):
            xt[i] = x[i] + dt * k3[i]
        _rhs_rotors(xt, s, P, d, sig, wind, F, k4)
        for i in range(18):
            x[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        _project_rotation(x)


@_jit.njit
def _rotors_one(x, s, s_cmd, P, d, sig, wind, dt, n_steps):
    k1 = np.empty(18)
    k2 = np.empty(18)
    k3 = np.empty(18)
    k4 = np.empty(18)
    xt = np.empty(18)
    F = np.empty(6)
    sa = np.empty(4)
    sb = np.empty(4)
    sc = np.empty(4)
    decay = np.empty(4)
    _rk4_rotors_vehicle(x, s, s_cmd, P, d, sig, wind, dt, n_steps, k1, k2, k3, k4, xt, F, sa, sb, sc, decay)


@_jit.njit
def advance_rotors_serial(x, s, s_cmd, P, d, sig, wind, dt, n_steps, active):
    """Advance the active vehicles of x (N, 18) and their rotor speeds s (N, 4) by n_steps RK4 steps."""
    for n in range(x.shape[0]):
        if active[n]:
            _rotors_one(x[n], s[n], s_cmd[n], P[n], d[n], sig[n], wind[n], dt, n_steps)


@_jit.njit(parallel=True)
def advance_rotors_parallel(x, s, s_cmd, P, d, sig, wind, dt, n_steps, active):
    """As :func:`advance_rotors_serial`, vehicles spread over threads (same arithmetic per vehicle)."""
    for n in numba.prange(x.shape[0]):
        if active[n]:
            _rotors_one(x[n], s[n], s_cmd[n], P[n], d[n], sig[n], wind[n], dt, n_steps)


def advance_rotors(
    x: np.ndarray,
    s: np.ndarray,
    s_cmd: np.ndarray,
    table: np.ndarray,
    positions: np.ndarray,
    signs: np.ndarray,
    wind: np.ndarray,
    dt: float,
    n_steps: int,
    active: np.ndarray,
) -> None:
    """In place: RK4-advance x (N, 18) and the rotor speeds s (N, 4) [rad/s] by ``n_steps`` steps of ``dt``.

    Parameters
    ----------
    x : ndarray, shape (N, 18)
        State array [m, m/s, -, rad/s]; the active rows are advanced.
    s : ndarray, shape (N, 4)
        Rotor speeds [rad/s], advanced with the state.
    s_cmd : (N, 4)
        Commanded rotor speeds [rad/s], held; clipped to [s_lo, s_hi].
    table : (N, len(PLANT_TABLE_COLUMNS))
        Per-vehicle constants, columns :data:`PLANT_TABLE_COLUMNS`.
    positions : (N, 4, 3)
        Rotor positions, body frame [m] (:func:`flatctl.vehicle.aero.rotor_positions`).
    signs : (4,) or (N, 4)
        Drag-torque signs of the rotors, one set for all vehicles or one per vehicle
        (:func:`flatctl.vehicle.aero.rotor_drag_signs` of the rotor layout).
    wind : (N, 3)
        World wind velocity [m/s], held.
    dt : float
        RK4 step [s].
    n_steps : int
        Number of steps.
    active : ndarray of bool, shape (N,)
        Vehicles to advance.
    """
    kernel = advance_rotors_parallel if x.shape[0] >= PARALLEL_THRESHOLD else advance_rotors_serial
    sig = np.ascontiguousarray(np.broadcast_to(np.asarray(signs, dtype=np.float64), (x.shape[0], 4)))
    kernel(x, s, s_cmd, table, positions, sig, wind, float(dt), int(n_steps), active)


def integrate(
    state: VehicleState,
    p: np.ndarray | float,
    tau: np.ndarray,
    params: QuadParams,
    dt: float,
    n_steps: int,
) -> VehicleState:
    """Integrate under a constant thrust ``p`` [N] and body torque ``tau`` [N m] (open loop).

    Parameters
    ----------
    state : VehicleState
        Initial state, one vehicle or a batch of N.
    p : float or array, shape (N,)
        Thrust along k_B [N].
    tau : array, shape (3,) or (N, 3)
        Body torque [N m, body axes].
    params : QuadParams
        The vehicle.
    dt : float
        RK4 step [s], > 0.
    n_steps : int
        Number of steps, >= 0.

    Returns
    -------
    VehicleState
        The state after ``n_steps * dt`` [s], batch shape of ``state``.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0 (allowed range (0, inf)) s, got {dt!r}")
    if int(n_steps) != n_steps or n_steps < 0:
        raise ValueError(f"n_steps must be an integer >= 0, got {n_steps!r}")
    state.check_finite()
    x = pack(state)
    n = x.shape[0]
    pv = np.broadcast_to(np.asarray(p, dtype=float), (n,)).copy()
    tv = np.broadcast_to(np.asarray(tau, dtype=float), (n, 3)).copy()
    advance(x, pv, tv, stack_params(params, n), dt, int(n_steps), np.ones(n, dtype=np.bool_))
    out = unpack(x)
    return out if state.batch_shape else out.vehicle(0)
