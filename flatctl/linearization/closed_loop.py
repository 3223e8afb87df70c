"""The closed loop (plant + controller, rotor limits inactive) as CasADi expressions.

Every term comes from the *generated* kernels bound to CasADi
(``kernels.get(name, casadi_namespace())``): the rigid-body right-hand side, the reference's
flat-output map, and the control laws themselves, generated from the same definition as the
numba kernels the controllers run (``derivations/control_laws.py``).  A law is evaluated
section by section (its sub-controllers, ``SECTIONS`` of ``flatctl/_generated/control_laws.py``)
so that its loop-breaking points sit between them; nothing of a law is restated here.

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

from dataclasses import dataclass
from enum import Enum
from functools import cache

import numpy as np

from .. import kernels
from .._generated.control_laws import GAINS, SECTIONS
from ..controllers.gains import MellingerGains, SnapGains
from ..controllers.lee import LeeGains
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
    """The 18 numbers of one reference instant.

    Parameters
    ----------
    reference : FlatOutput
        One instant (shape ()).

    Returns
    -------
    ndarray, shape (18,)
        Position [m], velocity [m/s], acceleration [m/s^2], jerk [m/s^3], snap [m/s^4] (3 each),
        psi [rad], psi' [rad/s], psi'' [rad/s^2].
    """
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


#: The generated law of each gains type (its gain groups give the order of the gain vector).
_LAW_OF_GAINS = {MellingerGains: "mellinger", LeeGains: "lee", SnapGains: "snap"}

#: The law's signals at each loop-breaking point inside a law (generated names).
_BREAK_SIGNALS = {
    BreakPoint.FORCE: ("F_des_x", "F_des_y", "F_des_z"),
    BreakPoint.SNAP: ("snap_des_x", "snap_des_y", "snap_des_z"),
    BreakPoint.YAW_ACCELERATION: ("psi_ddot_des",),
}


def gain_vector(gains) -> np.ndarray:
    """Gains of one (unbatched) gain set as the flat vector the symbolic laws take.

    The order is the generated law's gain groups (``GAINS`` of ``flatctl/_generated/control_laws.py``).

    Parameters
    ----------
    gains : SnapGains, MellingerGains or LeeGains
        One gain set (no batch axis).

    Returns
    -------
    ndarray, shape (n_gains,)
        The gains [each in its own unit: see the gain set's attributes].
    """
    law = _LAW_OF_GAINS.get(type(gains))
    if law is None:
        raise TypeError(f"gain_vector: unsupported gains {type(gains).__name__}")
    return np.concatenate([np.asarray(getattr(gains, name), dtype=float).ravel() for name, _ in GAINS[law]])


def _gain_names(law: str) -> list[str]:
    """Scalar names of the gain vector's entries (``K_1_x``, ..., ``K_6``)."""
    return [f"{name}_{a}" if size == 3 else name for name, size in GAINS[law] for a in ("xyz" if size == 3 else "-")]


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


# ----------------------------------------------------------------------------- the model


class ClosedLoopModel:
    """CasADi functions of one controller kind's closed loop (gains are inputs).

    Parameters
    ----------
    spec : ControllerSpec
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
        law = spec.generated_law
        if law is None:
            raise TypeError(f"no symbolic closed loop for {type(spec).__name__}: it names no generated law")
        self.kind = law
        self._options: dict[str, bool] = dict(spec.law_options)
        self.midpoint_hold = self._options.get("midpoint_hold", False)
        # the law's structure, read from the generated law: its break signals (in the order of
        # _BREAK_SIGNALS), its memory (inputs p, p_dot) and its gains
        outputs = {name for _, _, outs in SECTIONS[f"{law}_law"] for name in outs}
        inputs = {name for _, ins, _ in SECTIONS[f"{law}_law"] for name in ins}
        inner = tuple(bp for bp, names in _BREAK_SIGNALS.items() if set(names) <= outputs)
        self.breaks = (BreakPoint.THRUST, BreakPoint.TORQUE, *inner)
        self.n_m = len(SNAP_MEMORY_STATES) if {"p", "p_dot"} <= inputs else 0
        self.n_K = len(_gain_names(law))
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

    def _law_inputs(self, r, v, R, w, mem_abs, ref, K) -> dict:
        """The generated law's scalar inputs by name."""
        P = self.params
        rT, vT, aT, jT, sT, psiT, psidT, psiddT = _flat(ref)
        env = {}
        for base, vec in (("r", r), ("r_dot", v), ("omega", w), ("r_T", rT), ("r_dot_T", vT)):
            env |= {f"{base}_{a}": vec[i] for i, a in enumerate("xyz")}
        for base, vec in (("r_ddot_T", aT), ("r_dddot_T", jT), ("r_ddddot_T", sT)):
            env |= {f"{base}_{a}": vec[i] for i, a in enumerate("xyz")}
        env |= {f"R_{i}{k}": R[i][k] for i in range(3) for k in range(3)}
        env |= {"psi_T": psiT, "psi_dot_T": psidT, "psi_ddot_T": psiddT}
        env |= dict(zip(_gain_names(self.kind), (K[i] for i in range(self.n_K)), strict=True))
        env |= {"m": P.m, "g": P.g, "J_x": P.J_x, "J_y": P.J_y, "J_z": P.J_z, "dt": self.dt}
        if self.n_m:
            env |= {"p": mem_abs[0], "p_dot": mem_abs[1]}
        return env | self._options

    def _controller(self, r, v, R, w, mem_abs, ref, K, brk: _Breaks, sampled: bool):
        """(u = [p, tau], memory update, computed break signals) of the generated law."""
        env = self._law_inputs(r, v, R, w, mem_abs, ref, K)
        for section, inputs, outputs in SECTIONS[f"{self.kind}_law"]:
            result = kernels.get(section, self.xp)(**{name: env[name] for name in inputs})
            env |= result._asdict()
            for bp, names in _BREAK_SIGNALS.items():
                if set(names) <= set(outputs):
                    env |= dict(zip(names, brk(bp, [env[n] for n in names]), strict=True))
        tau = brk(BreakPoint.TORQUE, [env["tau_x"], env["tau_y"], env["tau_z"]])
        if self.n_m == 0:
            (p,) = brk(BreakPoint.THRUST, [env["p_cmd"]])
            return [p, *tau], [], brk.signals()
        if sampled:  # flatctl.controllers.snap: p'' integrated over Delta t, p_next (or mid-step p) commanded
            mem_next = [env["p_next"], env["p_dot_next"]]
            (p,) = brk(BreakPoint.THRUST, [env["p_cmd"]])
        else:  # continuous: p is a state with p' = p_dot, p_dot' = p''_des
            mem_next = [mem_abs[1], env["p_ddot"]]
            (p,) = brk(BreakPoint.THRUST, [mem_abs[0]])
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

    Parameters
    ----------
    spec : ControllerSpec
        One whose kind names a generated law (:attr:`~flatctl.controllers.ControllerSpec.generated_law`:
        SnapSpec, MellingerSpec, LeeSpec).
    params : QuadParams
        The vehicle model.
    dt : float
        Control period Delta t [s].

    Returns
    -------
    ClosedLoopModel
        The closed loop on CasADi symbols (state, gains and reference as inputs).
    """
    if getattr(spec, "generated_law", None) is None:
        raise TypeError(f"no symbolic closed loop for {type(spec).__name__}: it names no generated law")
    key = spec.model_key
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0 s (allowed range (0, inf)), got {dt!r}")
    return _cached_model(key, params, float(dt))
