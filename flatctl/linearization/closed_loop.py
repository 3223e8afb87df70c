"""The closed loop (plant + controller, rotor limits inactive) as CasADi expressions.

The controllers' step kernels are numba; for exact linearization flatctl restates each
control law here on CasADi symbols, with every model term taken from the *generated*
kernels bound to CasADi (``kernels.get(name, casadi_namespace())``): the rigid-body right-hand
side, the body-frame construction of eq. (i_b), the flat-output map, the heading kinematics
and the Snap map.  Only the short control laws themselves are restated (Mellinger, Lee et
al., Snap); ``tests/test_linearize.py`` checks at random states that they equal the numba
step kernels to ~1e-12, so the two cannot drift apart.

Coordinates
-----------
The closed loop is written in **error coordinates about a reference instant** (a frozen
reference: hover, or one instant of a trajectory).  With the reference's flat outputs and
its flat-output map (R_T, omega_T, alpha_T, p_T, p'_T, p''_T):

===========  ====  =====================================================  =================
state        size  definition                                             frame / unit
===========  ====  =====================================================  =================
dr           3     r - r_T                                                world [m]
dv           3     r' - r'_T                                              world [m/s]
theta        3     R = R_T exp(hat(theta))                                body of R_T [rad]
dw           3     omega - omega_T (the paper's e_omega)                  body [rad/s]
dp, dp_dot   0/2   Snap only: memory p - p_T, p' - p'_T                   [N], [N/s]
===========  ====  =====================================================  =================

Their exact derivatives are ``dr' = dv``, ``dv' = r'' - r''_T``,
``theta' = Jr^-1(theta) (omega - exp(-hat theta) omega_T)`` (right Jacobian of SO(3);
its series to second order is used, exact for the Jacobian at theta = 0) and
``dw' = omega' - alpha_T``.  The Jacobian of this field at zero error is the exact
linearization of the nonlinear error dynamics at that instant (for a trajectory: the
frozen-time Jacobian of the linear time-varying error dynamics).

Loop-breaking points
--------------------
Every law passes its intermediate signals through *break points* (:class:`BreakPoint`):
``used = computed - cut * (computed - computed_0) + d``, with ``computed_0`` the signal's value
at zero error.  With ``cut = 0``, ``d`` is an additive injection; with ``cut = 1`` the loop is
opened there (the signal held at its operating value, plus ``d``), and the map from ``d`` to
the computed signal is the (negated) loop transfer function at that point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from functools import cache

import numpy as np

from .. import kernels
from ..controllers.gains import MellingerGains, SnapGains
from ..controllers.lee import LeeGains
from ..controllers.snap import SnapLaw
from ..controllers.specs import LeeSpec, MellingerSpec, SnapSpec
from ..vehicle.params import QuadParams

__all__ = [
    "BreakPoint",
    "ClosedLoopModel",
    "ERROR_STATES",
    "REFERENCE_SIZE",
    "SNAP_MEMORY_STATES",
    "closed_loop_model",
    "gain_vector",
    "reference_vector",
]

#: Layout of the reference vector: r, r', r'', r''', r'''' (world, 3 each), psi, psi', psi''.
REFERENCE_SIZE = 18

ERROR_STATES = (
    "dr_x",
    "dr_y",
    "dr_z",
    "dv_x",
    "dv_y",
    "dv_z",
    "theta_x",
    "theta_y",
    "theta_z",
    "dw_x",
    "dw_y",
    "dw_z",
)
SNAP_MEMORY_STATES = ("dp", "dp_dot")


class BreakPoint(Enum):
    """Where a loop can be broken (signal, number of channels, frame)."""

    #: Collective thrust p commanded to the rotors [N] (plant input).
    THRUST = "thrust"
    #: Body torque tau_B commanded to the rotors [N m], body axes x, y, z (plant input; the
    #: output of a cascade's attitude loop).
    TORQUE = "torque"
    #: Mellinger / Lee: the position loop's desired force F_des [N], world axes x, y, z (the
    #: signal the cascade passes from its position loop to its attitude loop).
    FORCE = "force"
    #: Snap: the position loop's desired snap r''''_des [m/s^4], world axes.
    SNAP = "snap"
    #: Snap: the yaw loop's desired yaw acceleration psi''_des [rad/s^2].
    YAW_ACCELERATION = "yaw_acceleration"

    @property
    def size(self) -> int:
        return 1 if self in (BreakPoint.THRUST, BreakPoint.YAW_ACCELERATION) else 3

    @property
    def channel_names(self) -> tuple[str, ...]:
        if self.size == 1:
            return (self.value,)
        return tuple(f"{self.value}_{a}" for a in "xyz")


def reference_vector(reference) -> np.ndarray:
    """The 18 numbers of one reference instant (a :class:`~flatctl.trajectories.FlatOutput` of shape ())."""
    if reference.shape != ():
        raise ValueError(f"reference_vector: need one instant (FlatOutput of shape ()), got shape {reference.shape}")
    return np.concatenate(
        [
            reference.r,
            reference.r_dot,
            reference.r_ddot,
            reference.r_dddot,
            reference.r_ddddot,
            [reference.psi, reference.psi_dot, reference.psi_ddot],
        ]
    ).astype(float)


def gain_vector(gains) -> np.ndarray:
    """Gains of one (unbatched) gain set as the flat vector the symbolic laws take."""
    if isinstance(gains, MellingerGains):
        parts = [gains.K_p, gains.K_v, gains.K_R, gains.K_omega]
    elif isinstance(gains, LeeGains):
        parts = [gains.k_x, gains.k_v, gains.k_R, gains.k_Omega]
    elif isinstance(gains, SnapGains):
        parts = [gains.K_1, gains.K_2, gains.K_3, gains.K_4, np.atleast_1d(gains.K_5), np.atleast_1d(gains.K_6)]
    else:
        raise TypeError(f"gain_vector: unsupported gains {type(gains).__name__}")
    out = np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts])
    return out


# ----------------------------------------------------------------------------- helpers


class _Breaks:
    """Collects the computed value of each break signal and returns the used value."""

    def __init__(self, ca, points: tuple[BreakPoint, ...], d, cut, zero=()) -> None:
        self.ca = ca
        self.zero = ca.vertcat(*zero) if zero else None
        self.offset = {}
        k = 0
        for bp in points:
            self.offset[bp] = k
            k += bp.size
        self.d = d
        self.cut = cut
        self.computed: dict[BreakPoint, list] = {}

    def __call__(self, bp: BreakPoint, values: list) -> list:
        if bp not in self.offset:
            return values
        self.computed[bp] = list(values)
        k = self.offset[bp]
        ca = self.ca
        at0 = ca.substitute(ca.vertcat(*values), self.zero, ca.SX.zeros(self.zero.numel()))
        return [v - self.cut[k + i] * (v - at0[i]) + self.d[k + i] for i, v in enumerate(values)]

    def signals(self) -> list:
        out = []
        for bp in self.offset:
            out += self.computed[bp]
        return out


def _cols(R, j):
    return [R[0][j], R[1][j], R[2][j]]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _attitude_error(Rd, R):
    """e_R = 1/2 (R_d^T R - R^T R_d)^vee (paper's vee); same expression as the numba helper."""
    return [
        0.5 * (_dot(_cols(Rd, 2), _cols(R, 1)) - _dot(_cols(Rd, 1), _cols(R, 2))),
        0.5 * (_dot(_cols(Rd, 0), _cols(R, 2)) - _dot(_cols(Rd, 2), _cols(R, 0))),
        0.5 * (_dot(_cols(Rd, 1), _cols(R, 0)) - _dot(_cols(Rd, 0), _cols(R, 1))),
    ]


def _matmul(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _matvec(A, v):
    return [A[i][0] * v[0] + A[i][1] * v[1] + A[i][2] * v[2] for i in range(3)]


def _matTvec(A, v):
    return [A[0][i] * v[0] + A[1][i] * v[1] + A[2][i] * v[2] for i in range(3)]


def _hat(t):
    return [[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]]


def _exp_series(theta, order: int = 8):
    """exp(hat(theta)) by its Taylor series (exact Jacobian at 0; error |theta|^(order+1)/(order+1)!)."""
    A = _hat(theta)
    E = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    term = [[1.0 if i == j else 0.0 for j in range(3)] for i in range(3)]
    for k in range(1, order + 1):
        term = [[x / k for x in row] for row in _matmul(term, A)]
        E = [[E[i][j] + term[i][j] for j in range(3)] for i in range(3)]
    return E


def _flat(ref):
    r = [ref[i] for i in range(0, 3)]
    v = [ref[i] for i in range(3, 6)]
    a = [ref[i] for i in range(6, 9)]
    j = [ref[i] for i in range(9, 12)]
    s = [ref[i] for i in range(12, 15)]
    return r, v, a, j, s, ref[15], ref[16], ref[17]


@dataclass(frozen=True)
class _RefMap:
    """The reference's flat-output map on symbols (R_T, p_T, ..., tau_T)."""

    R: list
    p: object
    p_dot: object
    p_ddot: object
    omega: list
    alpha: list
    tau: list


def _reference_map(ca, xp, ref, P: QuadParams) -> _RefMap:
    r, v, a, j, s, psi, psid, psidd = _flat(ref)
    fo = kernels.get("flat_output_map", xp)(
        *a, *j, *s, psi, psid, psidd, P.m, P.g, P.J_x, P.J_y, P.J_z, P.k_F, P.k_M, P.L
    )
    R = [[fo[3 * i + k] for k in range(3)] for i in range(3)]
    return _RefMap(R, fo[9], fo[10], fo[11], list(fo[12:15]), list(fo[15:18]), list(fo[18:21]))


# ----------------------------------------------------------------------------- control laws


@dataclass(frozen=True)
class _LawOut:
    p: object  # thrust that the law computes from its inputs (Snap: p'' below instead)
    tau: list  # body torque
    p_ddot: object  # Snap: desired thrust second derivative, else None


def _mellinger_law(ca, xp, r, v, R, w, mem, ref, K, P: QuadParams, brk: _Breaks) -> _LawOut:
    """Mellinger (as flatctl.controllers.mellinger.mellinger_step_kernel)."""
    rT, vT, aT, jT, _sT, psiT, psidT, _psiddT = _flat(ref)
    Kp, Kv, KR, Kw = K[0:3], K[3:6], K[6:9], K[9:12]
    m, g = P.m, P.g
    F = [-Kp[i] * (v[i] - vT[i]) - Kv[i] * (r[i] - rT[i]) + m * aT[i] for i in range(3)]
    F[2] = F[2] + m * g
    F = brk(BreakPoint.FORCE, F)
    p = _dot(F, _cols(R, 2))
    bf = kernels.get("body_frame", xp)(F[0], F[1], F[2], ca.cos(psiT), ca.sin(psiT))
    Rd = [[bf[3 * i + k] for k in range(3)] for i in range(3)]
    eR = _attitude_error(Rd, R)
    fr = kernels.get("flat_output_rates", xp)(*aT, *jT, psiT, psidT, m, g)
    wT = fr[11:14]
    tau = [-KR[i] * eR[i] - Kw[i] * (w[i] - wT[i]) for i in range(3)]
    return _LawOut(p, tau, None)


def _lee_law(ca, xp, r, v, R, w, mem, ref, K, P: QuadParams, brk: _Breaks) -> _LawOut:
    """Lee et al. (as flatctl.controllers.lee.lee_step_kernel)."""
    rT, vT, aT, jT, sT, psiT, psidT, psiddT = _flat(ref)
    kx, kv, kR, kW = K[0:3], K[3:6], K[6:9], K[9:12]
    m, g = P.m, P.g
    F = [-kx[i] * (r[i] - rT[i]) - kv[i] * (v[i] - vT[i]) + m * aT[i] for i in range(3)]
    F[2] = F[2] + m * g
    F = brk(BreakPoint.FORCE, F)
    f = _dot(F, _cols(R, 2))
    bf = kernels.get("body_frame", xp)(F[0], F[1], F[2], ca.cos(psiT), ca.sin(psiT))
    Rc = [[bf[3 * i + k] for k in range(3)] for i in range(3)]
    eR = _attitude_error(Rc, R)
    fo = kernels.get("flat_output_map", xp)(
        *aT, *jT, *sT, psiT, psidT, psiddT, m, g, P.J_x, P.J_y, P.J_z, P.k_F, P.k_M, P.L
    )
    Wc = fo[12:15]
    Ac = fo[15:18]
    q = _matTvec(R, _matvec(Rc, Wc))
    qa = _matTvec(R, _matvec(Rc, Ac))
    J = (P.J_x, P.J_y, P.J_z)
    Jw = [J[i] * w[i] for i in range(3)]
    gyro = _cross(w, Jw)
    h = _cross(w, q)
    tau = [-kR[i] * eR[i] - kW[i] * (w[i] - q[i]) + gyro[i] - J[i] * (h[i] - qa[i]) for i in range(3)]
    return _LawOut(f, tau, None)


def _snap_law(law: SnapLaw):
    def snap(ca, xp, r, v, R, w, mem, ref, K, P: QuadParams, brk: _Breaks) -> _LawOut:
        """Snap (as flatctl.controllers.snap.snap_step_kernel), given the memory p, p'."""
        rT, vT, aT, jT, sT, psiT, psidT, psiddT = _flat(ref)
        K1, K2, K3, K4, K5, K6 = K[0:3], K[3:6], K[6:9], K[9:12], K[12], K[13]
        p, pd = mem[0], mem[1]
        Rf = [R[i][k] for i in range(3) for k in range(3)]
        psi, psi_dot, c_psi, s_psi, _n_h = kernels.get("yaw_and_rate", xp)(*Rf, *w)
        name = "acceleration_jerk_as_printed" if law.jerk_sign_as_printed else "acceleration_jerk"
        aj = kernels.get(name, xp)(p, pd, *Rf, *w, P.m, P.g)
        snap_des = []
        for i in range(3):
            s_i = (
                -K1[i] * (aj[3 + i] - jT[i]) - K2[i] * (aj[i] - aT[i]) - K3[i] * (v[i] - vT[i]) - K4[i] * (r[i] - rT[i])
            )
            if law.snap_feedforward:
                s_i = s_i + sT[i]
            snap_des.append(s_i)
        snap_des = brk(BreakPoint.SNAP, snap_des)
        e = psi - psiT
        e_psi = e - 2.0 * np.pi * ca.floor((e + np.pi) / (2.0 * np.pi))
        psi_dd = -K5 * (psi_dot - psidT) - K6 * e_psi
        if law.yaw_feedforward:
            psi_dd = psi_dd + psiddT
        (psi_dd,) = brk(BreakPoint.YAW_ACCELERATION, [psi_dd])
        res = kernels.get("snap_map", xp)(
            *snap_des, psi_dd, p, pd, *Rf, *w, c_psi, s_psi, psi_dot, P.m, P.J_x, P.J_y, P.J_z
        )
        return _LawOut(None, [res[4], res[5], res[6]], res[0])

    return snap


# ----------------------------------------------------------------------------- the model


class ClosedLoopModel:
    """CasADi functions of one controller kind's closed loop (gains are inputs).

    Parameters
    ----------
    spec : MellingerSpec, LeeSpec or SnapSpec
        The controller kind (and, for Snap, its law); its poles are not used: gains are an
        input of every function (see :func:`gain_vector`).
    params : QuadParams
        Vehicle model of both the plant and the controller.
    dt : float
        Control period [s] of the sampled law (Snap integrates p'' over it).

    Attributes
    ----------
    breaks : tuple of BreakPoint
        The loop-breaking points of this kind, in the order of the injection vector ``d``.
    n_x, n_m, n_d, n_K : int
        Sizes of the error state (12), the memory (Snap 2, else 0), ``d`` and the gains.
    """

    def __init__(self, spec, params: QuadParams, dt: float) -> None:
        import casadi as ca

        self.ca = ca
        self.xp = kernels.casadi_namespace()
        self.params = params
        self.dt = float(dt)
        if isinstance(spec, MellingerSpec):
            self.kind = "mellinger"
            self._law: Callable = _mellinger_law
            self.breaks = (BreakPoint.THRUST, BreakPoint.TORQUE, BreakPoint.FORCE)
            self.n_m, self.n_K = 0, 12
        elif isinstance(spec, LeeSpec):
            self.kind = "lee"
            self._law = _lee_law
            self.breaks = (BreakPoint.THRUST, BreakPoint.TORQUE, BreakPoint.FORCE)
            self.n_m, self.n_K = 0, 12
        elif isinstance(spec, SnapSpec):
            self.kind = "snap"
            self._law = _snap_law(spec.law)
            self.midpoint_hold = spec.law.midpoint_hold
            self.breaks = (BreakPoint.THRUST, BreakPoint.TORQUE, BreakPoint.SNAP, BreakPoint.YAW_ACCELERATION)
            self.n_m, self.n_K = 2, 14
        else:
            raise TypeError(f"no symbolic closed loop for {type(spec).__name__}; use MellingerSpec, LeeSpec, SnapSpec")
        self.n_x = len(ERROR_STATES)
        self.n_d = sum(bp.size for bp in self.breaks)
        self.state_names = ERROR_STATES + (SNAP_MEMORY_STATES if self.n_m else ())
        self.channels = tuple((bp, i) for bp in self.breaks for i in range(bp.size))
        self.channel_names = tuple(n for bp in self.breaks for n in bp.channel_names)
        self._build()

    # -- symbolic pieces
    def _state(self, x, ref, rm: _RefMap):
        r0, v0, *_ = _flat(ref)
        r = [r0[i] + x[i] for i in range(3)]
        v = [v0[i] + x[3 + i] for i in range(3)]
        theta = [x[6 + i] for i in range(3)]
        E = _exp_series(theta)
        R = _matmul(rm.R, E)
        w = [rm.omega[i] + x[9 + i] for i in range(3)]
        return r, v, R, w, theta, E

    def _controller(self, r, v, R, w, mem_abs, ref, K, brk: _Breaks, sampled: bool):
        """(u = [p, tau], memory update, computed break signals) of the law."""
        out = self._law(self.ca, self.xp, r, v, R, w, mem_abs, ref, K, self.params, brk)
        if self.n_m == 0:
            (p,) = brk(BreakPoint.THRUST, [out.p])
            tau = brk(BreakPoint.TORQUE, out.tau)
            return [p, *tau], [], brk.signals()
        p_mem, pd_mem = mem_abs[0], mem_abs[1]
        if sampled:  # flatctl.controllers.snap: p'' integrated over Delta t, p_next (or mid-step p) commanded
            dt = self.dt
            p_next = p_mem + pd_mem * dt + 0.5 * out.p_ddot * dt * dt
            mem_next = [p_next, pd_mem + out.p_ddot * dt]
            p_cmd = p_mem + 0.5 * pd_mem * dt + 0.125 * out.p_ddot * dt * dt if self.midpoint_hold else p_next
            (p,) = brk(BreakPoint.THRUST, [p_cmd])
        else:  # continuous: p is a state with p' = p_dot, p_dot' = p''_des
            mem_next = [pd_mem, out.p_ddot]
            (p,) = brk(BreakPoint.THRUST, [p_mem])
        tau = brk(BreakPoint.TORQUE, out.tau)
        return [p, *tau], mem_next, brk.signals()

    def _build(self) -> None:
        ca = self.ca
        P = self.params
        SX = ca.SX
        x = SX.sym("x", self.n_x)
        m = SX.sym("m", self.n_m)
        d = SX.sym("d", self.n_d)
        ref = SX.sym("ref", REFERENCE_SIZE)
        K = SX.sym("K", self.n_K)
        cut = SX.sym("cut", self.n_d)
        u = SX.sym("u", 4)
        rm = _reference_map(ca, self.xp, ref, P)
        r, v, R, w, theta, E = self._state(x, ref, rm)

        # plant in error coordinates
        Rf = [R[i][k] for i in range(3) for k in range(3)]
        rhs = kernels.get("rigid_body_rhs", self.xp)(*Rf, *w, u[0], u[1], u[2], u[3], P.m, P.g, P.J_x, P.J_y, P.J_z)
        acc = rhs[0:3]
        wdot = rhs[12:15]
        rel = [w[i] - c for i, c in enumerate(_matTvec(E, rm.omega))]  # omega - E^T omega_T
        Th = _hat(theta)
        Th2 = _matmul(Th, Th)
        jinv = [[(1.0 if i == k else 0.0) + 0.5 * Th[i][k] + Th2[i][k] / 12.0 for k in range(3)] for i in range(3)]
        theta_dot = _matvec(jinv, rel)
        xdot = ca.vertcat(
            *[x[3 + i] for i in range(3)],
            *[acc[i] - ref[6 + i] for i in range(3)],
            *theta_dot,
            *[wdot[i] - rm.alpha[i] for i in range(3)],
        )
        self.plant = ca.Function(
            "plant",
            [x, u, ref],
            [xdot, ca.jacobian(xdot, x), ca.jacobian(xdot, u)],
            ["x", "u", "ref"],
            ["xdot", "A", "B"],
        )

        mem_T = [rm.p, rm.p_dot] if self.n_m else []
        mem_abs = [mem_T[i] + m[i] for i in range(self.n_m)]
        outs = {}
        for sampled in (False, True):
            brk = _Breaks(ca, self.breaks, d, cut, zero=(x, m, d))
            uu, mnext, sig = self._controller(r, v, R, w, mem_abs, ref, K, brk, sampled)
            uu = ca.vertcat(*uu)
            if self.n_m:
                if sampled:
                    mn = ca.vertcat(*[mnext[i] - mem_T[i] for i in range(2)])
                else:  # error-coordinate rates: (p' - p'_T, p''_des - p''_T)
                    mn = ca.vertcat(mnext[0] - rm.p_dot, mnext[1] - rm.p_ddot)
            else:
                mn = SX(0, 1)
            sig = ca.vertcat(*sig)
            args = [x, m, d]
            jac = [ca.jacobian(e, a) for e in (uu, mn, sig) for a in args]
            name = "sampled" if sampled else "continuous"
            outs[name] = ca.Function(f"law_{name}", [x, m, d, ref, K, cut], [uu, mn, sig, *jac])
        self.law_continuous = outs["continuous"]
        self.law_sampled = outs["sampled"]

        # the absolute-state step (what the numba kernel computes), for the consistency test
        rr = SX.sym("r", 3)
        vv = SX.sym("v", 3)
        RR = SX.sym("R", 9)
        ww = SX.sym("w", 3)
        mm = SX.sym("mem", self.n_m)
        Rl = [[RR[3 * i + k] for k in range(3)] for i in range(3)]
        brk = _Breaks(ca, (), SX(0, 1), SX(0, 1))
        uu, mnext, _ = self._controller(
            [rr[i] for i in range(3)],
            [vv[i] for i in range(3)],
            Rl,
            [ww[i] for i in range(3)],
            [mm[i] for i in range(self.n_m)],
            ref,
            K,
            brk,
            True,
        )
        self.step_function = ca.Function(
            "step", [rr, vv, RR, ww, mm, ref, K], [ca.vertcat(*uu), ca.vertcat(*mnext) if self.n_m else SX(0, 1)]
        )

    # -- numeric evaluation
    def step(self, r, v, R, w, memory, reference, gains) -> tuple[float, np.ndarray, np.ndarray]:
        """Symbolic law evaluated on one absolute state: (p, tau_B, next memory), like the numba step."""
        mem = np.zeros(0) if memory is None else np.asarray(memory, float)
        u, mn = self.step_function(
            r, v, np.asarray(R, float).ravel(), w, mem, reference_vector(reference), gain_vector(gains)
        )
        u = np.asarray(u).ravel()
        return float(u[0]), u[1:4], np.asarray(mn).ravel()

    def jacobians(
        self, ref_vec: np.ndarray, K_vec: np.ndarray, cut: np.ndarray | None = None, sampled: bool = False
    ) -> dict[str, np.ndarray]:
        """Plant and law Jacobians at zero error (see :mod:`flatctl.linearization.linearize`)."""
        cut = np.zeros(self.n_d) if cut is None else np.asarray(cut, float)
        zx, zm, zd = np.zeros(self.n_x), np.zeros(self.n_m), np.zeros(self.n_d)
        fn = self.law_sampled if sampled else self.law_continuous
        res = [np.asarray(o, dtype=float) for o in fn(zx, zm, zd, ref_vec, K_vec, cut)]
        u0, m0, s0, Kx, Km, Kd, Mx, Mm, Md, Sx, Sm, Sd = res
        u0 = u0.ravel()
        xdot0, A, B = (np.asarray(o, dtype=float) for o in self.plant(zx, u0, ref_vec))

        def shape(M, rows, cols):
            return np.asarray(M, dtype=float).reshape(rows, cols)

        nx, nm, nd = self.n_x, self.n_m, self.n_d
        return {
            "u0": u0,
            "f0": xdot0.ravel(),
            "m0": m0.ravel(),
            "s0": s0.ravel(),
            "A_p": shape(A, nx, nx),
            "B_p": shape(B, nx, 4),
            "K_x": shape(Kx, 4, nx),
            "K_m": shape(Km, 4, nm),
            "K_d": shape(Kd, 4, nd),
            "M_x": shape(Mx, nm, nx),
            "M_m": shape(Mm, nm, nm),
            "M_d": shape(Md, nm, nd),
            "S_x": shape(Sx, nd, nx),
            "S_m": shape(Sm, nd, nm),
            "S_d": shape(Sd, nd, nd),
        }


@cache
def _cached_model(kind_key, params: QuadParams, dt: float) -> ClosedLoopModel:
    return ClosedLoopModel(kind_key, params, dt)


def closed_loop_model(spec, params: QuadParams = QuadParams(), dt: float = 0.01) -> ClosedLoopModel:
    """The (cached) :class:`ClosedLoopModel` of a spec's controller kind.

    The cache key is the kind (and the Snap law), the vehicle model and Delta t: the poles
    of ``spec`` do not matter (gains are an input).
    """
    if isinstance(spec, SnapSpec):
        key = SnapSpec(law=spec.law)
    elif isinstance(spec, LeeSpec):
        key = LeeSpec()
    elif isinstance(spec, MellingerSpec):
        key = MellingerSpec()
    else:
        raise TypeError(f"no symbolic closed loop for {type(spec).__name__}; use MellingerSpec, LeeSpec or SnapSpec")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0 s (allowed range (0, inf)), got {dt!r}")
    return _cached_model(key, params, float(dt))
