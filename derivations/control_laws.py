"""Topic 6: the control laws (Snap, Mellinger, Lee et al.), each defined once.

Each law is written here once, from the building blocks the other topics derive and check
against the paper (the snap map of ``snap_map.py``, the heading kinematics of
``heading.py``, the flat-output map and eq. (i_b) of ``flat_outputs.py``, the translational
chain of ``translational.py``), plus the short law arithmetic itself as ordered sympy
expressions (:mod:`derivations.lawgen`): the Snap position and yaw laws, the Mellinger
F_des and attitude loop, Lee et al.'s eq. (16).  The same definition generates

* ``flatctl/_generated/control_laws.py``: the laws on grouped inputs for the numba
  controllers and CasADi (``build(xp)``), one function per sub-controller for the
  linearization's loop-breaking points, the thresholds of the singularity tests and the
  layout of the C structs;
* ``flatctl/_generated/c/``: the C99 controllers (``flatctl export c`` copies them).

Checks: the law arithmetic equals the paper's equations (symbolic identity), and the
Mellinger gain names of the printed F_des (an erratum of naming).
"""

from __future__ import annotations

import itertools
from functools import cache
from pathlib import Path

import sympy as sp

from . import flat_outputs, heading, model, snap_map, translational
from .codegen import Kernel, generated_header, write_module
from .core import Check, TopicResult, cross, hat, require, vee
from .lawgen import (
    Choose,
    Group,
    Inline,
    Law,
    Let,
    Option,
    Section,
    Var,
    add,
    compose,
    div,
    evaluated,
    matrix,
    mul,
    neg,
    operation_count,
    python_law,
    scalar,
    sub,
    vector,
    wrap,
)

TITLE = "Control laws"
SOURCE = "derivations/control_laws.py"
MODULE = "control_laws.py"

#: Thresholds of the singularity tests (flatctl.controllers.ControllerStatus), shared by the
#: Python controllers and the C code.
THRESHOLDS = {
    "THRUST_EPS": (1e-6, "Snap: ZERO_THRUST where the stored thrust p <= THRUST_EPS m g [-]"),
    "HEADING_EPS": (1e-9, "Snap: SINGULAR_HEADING where |horizontal projection of i_B| <= HEADING_EPS [-]"),
    "YAW_MAP_EPS": (1e-9, "Snap: SINGULAR_YAW_MAP where |(k x h) . j_B| <= YAW_MAP_EPS (eq. al_k) [-]"),
    "FORCE_EPS": (1e-9, "cascades: ZERO_FORCE where |F_des| <= FORCE_EPS [N]; reference: |r''_T + g k| [m/s^2]"),
    "FRAME_EPS": (1e-9, "cascades: SINGULAR_BODY_FRAME where |(k x h_T) x k_B,des| <= FRAME_EPS (eq. i_b) [-]"),
    "REF_YAW_EPS": (1e-9, "Lee: SINGULAR_REFERENCE where |(k x h_T) . j_B,T| <= REF_YAW_EPS (eq. om_k) [-]"),
}

AXES = "xyz"


@cache
def _kernels() -> dict[str, Kernel]:
    """The building blocks by name (one object each, so their CSE is computed once)."""
    out = {}
    for mod in (model, translational, snap_map, heading, flat_outputs):
        for k in mod.kernels():
            out[k.name] = k
    return out


def _k(name: str) -> Kernel:
    return _kernels()[name]


def S(name: str) -> sp.Symbol:  # noqa: N802 - a law variable
    return sp.Symbol(name, real=True)


def _vec(base: str) -> list[sp.Symbol]:
    return [S(f"{base}_{a}") for a in AXES]


# ----------------------------------------------------------------------------- shared inputs

STATE = (
    vector("r", "position, world axes [m]", "state->r"),
    vector("r_dot", "velocity, world axes [m/s]", "state->r_dot"),
    matrix("R", "attitude, rotation body -> world, R = [i_B j_B k_B] [-]", "state->R"),
    vector("omega", "angular velocity, body axes [rad/s]", "state->omega"),
)
REFERENCE = (
    vector("r_T", "reference position, world axes [m]", "ref->r"),
    vector("r_dot_T", "reference velocity, world axes [m/s]", "ref->r_dot"),
    vector("r_ddot_T", "reference acceleration, world axes [m/s^2]", "ref->r_ddot"),
    vector("r_dddot_T", "reference jerk, world axes [m/s^3]", "ref->r_dddot"),
    vector("r_ddddot_T", "reference snap, world axes [m/s^4]", "ref->r_ddddot"),
    scalar("psi_T", "reference yaw [rad]", "ref->psi"),
    scalar("psi_dot_T", "reference yaw rate [rad/s]", "ref->psi_dot"),
    scalar("psi_ddot_T", "reference yaw acceleration [rad/s^2]", "ref->psi_ddot"),
)
_PARAMS = {
    "m": "mass [kg]",
    "g": "gravitational acceleration [m/s^2]",
    "J_x": "inertia about i_B [kg m^2]",
    "J_y": "inertia about j_B [kg m^2]",
    "J_z": "inertia about k_B [kg m^2]",
    "k_F": "rotor thrust constant [N s^2/rad^2]",
    "k_M": "rotor drag constant [N m s^2/rad^2]",
    "L": "arm length [m]",
}


def _params(*names: str) -> tuple[Group, ...]:
    return tuple(scalar(n, _PARAMS[n], f"cfg->params.{n}") for n in names)


def _rotation_inputs() -> dict[str, str]:
    return {f"R_{i}{j}": f"R_{i}{j}" for i in range(3) for j in range(3)}


def _body_rates(prefix: str = "w") -> dict[str, str]:
    return {f"{prefix}_{a}": f"omega_{a}" for a in AXES}


# ----------------------------------------------------------------------------- Snap


def snap_law() -> Law:
    """The Snap controller (paper section "Snap controller"), with the law options of
    ``flatctl.controllers.SnapLaw``."""
    K = {k: _vec(f"K_{k}") for k in (1, 2, 3, 4)}
    r, v = _vec("r"), _vec("r_dot")
    a, j = _vec("r_ddot"), _vec("r_dddot")
    rT, vT, aT, jT, sT = (_vec(n) for n in ("r_T", "r_dot_T", "r_ddot_T", "r_dddot_T", "r_ddddot_T"))
    p, p_dot, p_ddot, dt = S("p"), S("p_dot"), S("p_ddot"), S("dt")
    chain_out = {f"r_ddot_{x}": f"r_ddot_{x}" for x in AXES} | {f"r_dddot_{x}": f"r_dddot_{x}" for x in AXES}
    chain_in = _rotation_inputs() | _body_rates()
    loops = (
        Inline(
            _k("yaw_and_rate"),
            "derivations/heading.py",
            inputs=_rotation_inputs() | _body_rates(),
            outputs={n: n for n in ("psi", "psi_dot", "c_psi", "s_psi", "n_h")},
            comment="eq. (atan) and the Snap yaw controller: yaw psi, heading (c_psi, s_psi) and psi_dot of the vehicle",
        ),
        Choose(
            "jerk_sign_as_printed",
            (Inline(_k("acceleration_jerk_as_printed"), "derivations/translational.py", chain_in, chain_out),),
            (Inline(_k("acceleration_jerk"), "derivations/translational.py", chain_in, chain_out),),
            comment="r'' and r''' from the stored thrust p and its rate p' (the paper's printed jerk sign, or the derived one)",
        ),
        *(
            Let(
                f"snap_fb_{x}",
                add(
                    mul(neg(K[1][i]), sub(j[i], jT[i])),
                    neg(mul(K[2][i], sub(a[i], aT[i]))),
                    neg(mul(K[3][i], sub(v[i], vT[i]))),
                    neg(mul(K[4][i], sub(r[i], rT[i]))),
                ),
                "Snap position controller: r''''_des = [r''''_T] - K_1 (r''' - r'''_T) - K_2 (r'' - r''_T) - K_3 (r' - r'_T) - K_4 (r - r_T)"
                if i == 0
                else "",
            )
            for i, x in enumerate(AXES)
        ),
        Choose(
            "snap_feedforward",
            tuple(Let(f"snap_des_{x}", add(S(f"snap_fb_{x}"), sT[i])) for i, x in enumerate(AXES)),
            tuple(Let(f"snap_des_{x}", S(f"snap_fb_{x}")) for x in AXES),
            comment="the reference's snap r''''_T (derived; the paper omits it)",
        ),
        Let(
            "e_psi",
            wrap(sub(S("psi"), S("psi_T"))),
            "Snap yaw controller: psi''_des = [psi''_T] - K_5 (psi' - psi'_T) - K_6 wrap(psi - psi_T), wrapped to (-pi, pi]",
        ),
        Let(
            "psi_ddot_fb",
            add(mul(neg(S("K_5")), sub(S("psi_dot"), S("psi_dot_T"))), neg(mul(S("K_6"), S("e_psi")))),
        ),
        Choose(
            "yaw_feedforward",
            (Let("psi_ddot_des", add(S("psi_ddot_fb"), S("psi_ddot_T"))),),
            (Let("psi_ddot_des", S("psi_ddot_fb")),),
            comment="the reference's yaw acceleration psi''_T (derived; the paper omits it)",
        ),
    )
    mapping = (
        Inline(
            _k("snap_map"),
            "derivations/snap_map.py",
            inputs={f"s_{x}": f"snap_des_{x}" for x in AXES}
            | {"psi_ddot": "psi_ddot_des"}
            | _rotation_inputs()
            | _body_rates(),
            outputs={"p_ddot": "p_ddot", "den_alpha_k": "den_alpha_k"} | {f"tau_{x}": f"tau_{x}" for x in AXES},
            comment="Mapping to thrust and torque, eq. (proj_2) with alpha_k of eq. (al_k); tau_B = J alpha + omega x J omega",
        ),
        Let(
            "p_next",
            add(p, mul(p_dot, dt), mul(sp.Float(0.5), p_ddot, dt, dt)),
            "p'' integrated twice over the control step: p <- p + p' dt + p'' dt^2/2, p' <- p' + p'' dt",
        ),
        Let("p_dot_next", add(p_dot, mul(p_ddot, dt))),
        Choose(
            "midpoint_hold",
            (Let("p_cmd", add(p, mul(sp.Float(0.5), p_dot, dt), mul(sp.Float(0.125), p_ddot, dt, dt))),),
            (Let("p_cmd", S("p_next")),),
            comment="thrust held over the next step: p at the middle of the step (midpoint hold) or at its end (the paper's)",
        ),
    )
    return Law(
        name="snap",
        title="The Snap controller (paper section 'Snap controller'), rotation-matrix form",
        summary=(
            "Position and yaw loops impose r''''_des and psi''_des; the snap map turns them into the thrust "
            "second derivative p'' and the body torque; p'' is integrated twice over the control step.  The "
            "memory (p, p') is an input and (p_next, p_dot_next) is the memory for the next step.  Singular "
            "where p <= 0 (the caller checks it first), n_h = 0 (heading undefined) or den_alpha_k = 0."
        ),
        groups=(
            *STATE,
            *REFERENCE,
            scalar("p", "stored collective thrust (memory) [N]", "p"),
            scalar("p_dot", "stored thrust rate (memory) [N/s]", "p_dot"),
            vector("K_1", "gain on the jerk error, world axes [1/s]", "cfg->gains.K_1"),
            vector("K_2", "gain on the acceleration error, world axes [1/s^2]", "cfg->gains.K_2"),
            vector("K_3", "gain on the velocity error, world axes [1/s^3]", "cfg->gains.K_3"),
            vector("K_4", "gain on the position error, world axes [1/s^4]", "cfg->gains.K_4"),
            scalar("K_5", "gain on the yaw-rate error [1/s]", "cfg->gains.K_5"),
            scalar("K_6", "gain on the yaw error [1/s^2]", "cfg->gains.K_6"),
            *_params("m", "g", "J_x", "J_y", "J_z"),
            scalar("dt", "control period Delta t [s]", "cfg->law.dt"),
        ),
        options=(
            Option(
                "snap_feedforward",
                "add the reference's snap r''''_T (derived; the paper omits it)",
                "cfg->law.snap_feedforward",
            ),
            Option(
                "yaw_feedforward",
                "add the reference's psi''_T (derived; the paper omits it)",
                "cfg->law.yaw_feedforward",
            ),
            Option(
                "jerk_sign_as_printed",
                "the paper's printed r''' = (p' k_B - p omega x k_B)/m (a sign error)",
                "cfg->law.jerk_sign_as_printed",
            ),
            Option(
                "midpoint_hold",
                "hold the thrust of the middle of the step instead of its end",
                "cfg->law.midpoint_hold",
            ),
        ),
        sections=(
            Section("snap_loops", "Snap position and yaw controllers: r''''_des and psi''_des", loops),
            Section("snap_mapping", "Mapping to thrust and torque, thrust integrated over the step", mapping),
        ),
        outputs=(
            Var("p_cmd", "thrust commanded over the next step [N]"),
            Var("tau_x", "body torque, body x [N m]"),
            Var("tau_y", "body torque, body y [N m]"),
            Var("tau_z", "body torque, body z [N m]"),
            Var("p_next", "stored thrust for the next step (memory) [N]"),
            Var("p_dot_next", "stored thrust rate for the next step (memory) [N/s]"),
            Var("p_ddot", "thrust second derivative p''_des [N/s^2]"),
            Var("n_h", "|horizontal projection of i_B|; 0: heading undefined [-]"),
            Var("den_alpha_k", "(k x h) . j_B, denominator of eq. (al_k); 0: singular [-]"),
        ),
    )


# ----------------------------------------------------------------------------- cascades


def _position_loop(K_a, e_a, K_b, e_b) -> tuple[Let, ...]:
    """F_des = -K_a e_a - K_b e_b + m g k + m r''_T, written as the hand kernels evaluated it."""
    m, g = S("m"), S("g")
    aT = _vec("r_ddot_T")
    out = []
    for i, x in enumerate(AXES):
        terms = [mul(neg(K_a[i]), e_a[i]), neg(mul(K_b[i], e_b[i]))]
        if x == "z":
            terms.append(mul(m, g))
        terms.append(mul(m, aT[i]))
        out.append(Let(f"F_des_{x}", add(*terms)))
    return tuple(out)


def _errors(base: str, ref: str) -> list[sp.Expr]:
    return [sub(S(f"{base}_{x}"), S(f"{ref}_{x}")) for x in AXES]


def _dot_columns(A: str, i: int, B: str, j: int) -> sp.Expr:
    return add(*(mul(S(f"{A}_{k}{i}"), S(f"{B}_{k}{j}")) for k in range(3)))


def _desired_attitude(Rd: str) -> tuple:
    """p = F_des . k_B, R_des of eq. (i_b) and e_R = 1/2 (R_des^T R - R^T R_des)^vee."""
    F = [S(f"F_des_{x}") for x in AXES]
    return (
        Let(
            "p_cmd",
            add(*(mul(F[i], S(f"R_{i}2")) for i in range(3))),
            "thrust: F_des projected on the current k_B",
        ),
        Let("c_psi_T", sp.cos(S("psi_T")), "heading of the reference, h_T = (cos psi_T, sin psi_T, 0)"),
        Let("s_psi_T", sp.sin(S("psi_T"))),
        Inline(
            _k("body_frame"),
            "derivations/flat_outputs.py",
            inputs={f"f_{x}": f"F_des_{x}" for x in AXES} | {"c_psi": "c_psi_T", "s_psi": "s_psi_T"},
            outputs={f"R_{i}{j}": f"{Rd}_{i}{j}" for i in range(3) for j in range(3)}
            | {"norm_f": "norm_F_des", "norm_kxk": "norm_kxk_des"},
            comment="eq. (i_b): k_B,des = F_des/|F_des|, i_B,des = (k x h_T) x k_B,des/|.|, j_B,des = k_B,des x i_B,des",
        ),
        *(
            Let(
                f"e_R_{x}",
                mul(sp.Float(0.5), sub(_dot_columns(Rd, i2, "R", j2), _dot_columns(Rd, i1, "R", j1))),
                "attitude error e_R = 1/2 (R_des^T R - R^T R_des)^vee (the paper's vee map), body axes"
                if x == "x"
                else "",
            )
            for x, (i2, j2, i1, j1) in zip(AXES, ((2, 1, 1, 2), (0, 2, 2, 0), (1, 0, 0, 1)), strict=True)
        ),
    )


def mellinger_law() -> Law:
    """The Mellinger controller (paper section "Mellinger controller")."""
    Kp, Kv, KR, Kw = (_vec(n) for n in ("K_p", "K_v", "K_R", "K_omega"))
    position = _position_loop(Kp, _errors("r_dot", "r_dot_T"), Kv, _errors("r", "r_T"))
    attitude = (
        *_desired_attitude("R_des"),
        Inline(
            _k("flat_output_rates"),
            "derivations/flat_outputs.py",
            inputs={f"a_{x}": f"r_ddot_T_{x}" for x in AXES}
            | {f"j_{x}": f"r_dddot_T_{x}" for x in AXES}
            | {"psi": "psi_T", "psi_dot": "psi_dot_T"},
            outputs={f"omega_{x}": f"omega_T_{x}" for x in AXES} | {"norm_f": "norm_f_T", "norm_kxk": "norm_kxk_T"},
            comment="omega_T: body rates of the reference (eqs. proj_1, om_k)",
        ),
        *(
            Let(
                f"tau_{x}",
                add(mul(neg(KR[i]), S(f"e_R_{x}")), neg(mul(Kw[i], sub(S(f"omega_{x}"), S(f"omega_T_{x}"))))),
                "tau_des = -K_R e_R - K_omega e_omega, e_omega = omega - omega_T (body components, as printed)"
                if x == "x"
                else "",
            )
            for i, x in enumerate(AXES)
        ),
    )
    return Law(
        name="mellinger",
        title="The Mellinger controller (paper section 'Mellinger controller')",
        summary=(
            "F_des = -K_p (r' - r'_T) - K_v (r - r_T) + m g k + m r''_T (the paper's gain names: K_p multiplies "
            "the velocity error), p = F_des . k_B, R_des of eq. (i_b), e_R, and tau_B = -K_R e_R - K_omega "
            "(omega - omega_T).  Singular where |F_des| = 0, eq. (i_b) is undefined, or the reference is "
            "singular (norm_f_T = 0 or norm_kxk_T = 0)."
        ),
        groups=(
            *STATE,
            *REFERENCE[:4],
            *REFERENCE[5:7],
            vector("K_p", "gain on the velocity error (the paper's name), world axes [N s/m]", "cfg->gains.K_p"),
            vector("K_v", "gain on the position error (the paper's name), world axes [N/m]", "cfg->gains.K_v"),
            vector("K_R", "gain on the attitude error e_R, body axes [N m]", "cfg->gains.K_R"),
            vector("K_omega", "gain on the body-rate error, body axes [N m s]", "cfg->gains.K_omega"),
            *_params("m", "g"),
        ),
        options=(),
        sections=(
            Section("mellinger_position", "Mellinger position controller: F_des", position),
            Section("mellinger_attitude", "Mellinger attitude controller: p, R_des, e_R, tau_des", attitude),
        ),
        outputs=(
            Var("p_cmd", "commanded thrust F_des . k_B [N]"),
            Var("tau_x", "body torque, body x [N m]"),
            Var("tau_y", "body torque, body y [N m]"),
            Var("tau_z", "body torque, body z [N m]"),
            Var("norm_F_des", "|F_des|; 0: k_B,des undefined [N]"),
            Var("norm_kxk_des", "|(k x h_T) x k_B,des|; 0: eq. (i_b) singular [-]"),
            Var("norm_f_T", "|r''_T + g k| of the reference [m/s^2]"),
            Var("norm_kxk_T", "|(k x h_T) x k_B,T| of the reference [-]"),
        ),
    )


def lee_law() -> Law:
    """Lee, Leok and McClamroch's geometric controller (CDC 2010) in flatctl's frames, with the
    flatness feedforward Omega_c = omega_T, Omega_c' = alpha_T (see ``flatctl/controllers/lee.py``)."""
    kx, kv, kR, kW = (_vec(n) for n in ("k_x", "k_v", "k_R", "k_Omega"))
    position = _position_loop(kx, _errors("r", "r_T"), kv, _errors("r_dot", "r_dot_T"))
    J = {"x": S("J_x"), "y": S("J_y"), "z": S("J_z")}
    w = {x: S(f"omega_{x}") for x in AXES}
    lets = []
    for x, i in zip(AXES, range(3), strict=True):
        lets.append(
            Let(
                f"Omega_c_world_{x}",
                add(*(mul(S(f"R_c_{i}{k}"), S(f"omega_T_{AXES[k]}")) for k in range(3))),
                "R_c Omega_c and R_c Omega_c' in world axes" if i == 0 else "",
            )
        )
        lets.append(
            Let(f"Omega_c_dot_world_{x}", add(*(mul(S(f"R_c_{i}{k}"), S(f"alpha_T_{AXES[k]}")) for k in range(3))))
        )
    for x, i in zip(AXES, range(3), strict=True):
        lets.append(
            Let(
                f"Omega_c_body_{x}",
                add(*(mul(S(f"R_{k}{i}"), S(f"Omega_c_world_{AXES[k]}")) for k in range(3))),
                "R^T R_c Omega_c and R^T R_c Omega_c' (body axes)" if i == 0 else "",
            )
        )
        lets.append(
            Let(
                f"Omega_c_dot_body_{x}",
                add(*(mul(S(f"R_{k}{i}"), S(f"Omega_c_dot_world_{AXES[k]}")) for k in range(3))),
            )
        )
    for x in AXES:
        lets.append(
            Let(
                f"e_Omega_{x}",
                sub(w[x], S(f"Omega_c_body_{x}")),
                "[1, eq. 11]: e_Omega = Omega - R^T R_c Omega_c" if x == "x" else "",
            )
        )
    for x, (b, c) in zip(AXES, (("y", "z"), ("z", "x"), ("x", "y")), strict=True):
        lets.append(
            Let(f"gyro_{x}", sub(mul(w[b], J[c], w[c]), mul(w[c], J[b], w[b])), "Omega x J Omega" if x == "x" else "")
        )
    for x, (b, c) in zip(AXES, (("y", "z"), ("z", "x"), ("x", "y")), strict=True):
        lets.append(
            Let(
                f"Omega_cross_{x}",
                sub(mul(w[b], S(f"Omega_c_body_{c}")), mul(w[c], S(f"Omega_c_body_{b}"))),
                "hat(Omega) R^T R_c Omega_c = Omega x (R^T R_c Omega_c)" if x == "x" else "",
            )
        )
    for i, x in enumerate(AXES):
        lets.append(
            Let(
                f"tau_{x}",
                add(
                    mul(neg(kR[i]), S(f"e_R_{x}")),
                    neg(mul(kW[i], S(f"e_Omega_{x}"))),
                    S(f"gyro_{x}"),
                    neg(mul(J[x], sub(S(f"Omega_cross_{x}"), S(f"Omega_c_dot_body_{x}")))),
                ),
                "[1, eq. 16]: M = -k_R e_R - k_Omega e_Omega + Omega x J Omega - J (hat(Omega) R^T R_c Omega_c - R^T R_c Omega_c')"
                if x == "x"
                else "",
            )
        )
    attitude = (
        *_desired_attitude("R_c"),
        Inline(
            _k("flat_output_map"),
            "derivations/flat_outputs.py",
            inputs={f"a_{x}": f"r_ddot_T_{x}" for x in AXES}
            | {f"j_{x}": f"r_dddot_T_{x}" for x in AXES}
            | {f"s_{x}": f"r_ddddot_T_{x}" for x in AXES}
            | {"psi": "psi_T", "psi_dot": "psi_dot_T", "psi_ddot": "psi_ddot_T"},
            outputs={f"omega_{x}": f"omega_T_{x}" for x in AXES}
            | {f"alpha_{x}": f"alpha_T_{x}" for x in AXES}
            | {"norm_f": "norm_f_T", "norm_kxk": "norm_kxk_T", "den_alpha_k": "den_alpha_k_T"},
            comment="flatness feedforward: Omega_c = omega_T, Omega_c' = alpha_T of the reference's flat-output map",
        ),
        *lets,
    )
    return Law(
        name="lee",
        title="Lee et al.'s geometric tracking controller on SE(3) (CDC 2010), flatctl's frames",
        summary=(
            "[1, eq. 15]: F_des = -k_x e_x - k_v e_v + m g k + m r''_T, f = F_des . k_B; R_c of eq. (i_b) "
            "(flatctl keeps the paper's yaw), e_R [1, eq. 10], e_Omega [1, eq. 11] and the moment of [1, eq. 16] "
            "with Omega_c = omega_T and Omega_c' = alpha_T.  Singular as the Mellinger law, and where the "
            "reference's den_alpha_k_T = 0."
        ),
        groups=(
            *STATE,
            *REFERENCE,
            vector("k_x", "gain on the position error e_x, world axes [N/m]", "cfg->gains.k_x"),
            vector("k_v", "gain on the velocity error e_v, world axes [N s/m]", "cfg->gains.k_v"),
            vector("k_R", "gain on the attitude error e_R, body axes [N m]", "cfg->gains.k_R"),
            vector("k_Omega", "gain on the angular-velocity error e_Omega, body axes [N m s]", "cfg->gains.k_Omega"),
            *_params("m", "g", "J_x", "J_y", "J_z"),
        ),
        options=(),
        sections=(
            Section("lee_position", "Lee position controller: F_des [1, eq. 15]", position),
            Section("lee_attitude", "Lee attitude controller: f, R_c, e_R, e_Omega, M [1, eqs. 10, 11, 16]", attitude),
        ),
        outputs=(
            Var("p_cmd", "commanded thrust f = F_des . k_B [N]"),
            Var("tau_x", "body torque M, body x [N m]"),
            Var("tau_y", "body torque M, body y [N m]"),
            Var("tau_z", "body torque M, body z [N m]"),
            Var("norm_F_des", "|F_des|; 0: b_3c undefined [N]"),
            Var("norm_kxk_des", "|(k x h_T) x b_3c|; 0: eq. (i_b) singular [-]"),
            Var("norm_f_T", "|r''_T + g k| of the reference [m/s^2]"),
            Var("norm_kxk_T", "|(k x h_T) x k_B,T| of the reference [-]"),
            Var("den_alpha_k_T", "(k x h_T) . j_B,T of the reference, eq. (al_k) [-]"),
        ),
    )


# ----------------------------------------------------------------------------- motor-aware wrapper

#: The wrench w = (p, tau_x, tau_y, tau_z) of the motor-aware wrapper's lag model, by role.
_WRENCH_DOC = "collective thrust [N]", "body torque, body axes [N m]"


def _wrench(name: str, what: str, c_p: str, c_tau: str) -> tuple[Group, Group]:
    """Thrust and torque inputs of the lag model: ``p_<name>`` and ``tau_<name>_{x,y,z}``."""
    return (
        scalar(f"p_{name}", f"{what}: {_WRENCH_DOC[0]}", c_p),
        vector(f"tau_{name}", f"{what}: {_WRENCH_DOC[1]}", c_tau),
    )


_E_M = scalar(
    "e_m",
    "decay of the rotor lag over one control period, e_m = exp(-Delta t / tau_m) (0 when tau_m = 0) [-]",
    "cfg->e_m",
)


def motor_lead_law() -> Law:
    """The motor-aware command (``flatctl.controllers.MotorAwareController``): the deadbeat inverse
    of the first-order wrench lag, w_c = (w_des - w_k e_m) / (1 - e_m)."""
    e = S("e_m")
    one = sp.Float(1.0)
    lead = [
        Let("d_m", sub(one, e), "1 - e_m: the share of a step of the command the lag delivers in one period"),
        Let(
            "p_c",
            div(sub(S("p_des"), mul(S("p_k"), e)), S("d_m")),
            "deadbeat through the lag dw/dt = (w_c - w)/tau_m: w_c = (w_des - w_k e_m)/(1 - e_m) reaches w_des "
            "after one period",
        ),
    ]
    torque = tuple(Let(f"tau_c_{x}", div(sub(S(f"tau_des_{x}"), mul(S(f"tau_k_{x}"), e)), S("d_m"))) for x in AXES)
    lead.append(
        Choose(
            "lead_torque",
            torque,
            tuple(Let(f"tau_c_{x}", S(f"tau_des_{x}")) for x in AXES),
            comment="the torque through the same inverse, or as the wrapped controller asks (thrust only)",
        )
    )
    return Law(
        name="motor_lead",
        c_function="flatctl_motor_aware_lead",
        title="Motor-aware command: the wrench through the inverse of the rotor lag",
        summary=(
            "Under the lag model dw/dt = (w_c - w)/tau_m of the wrench w = (p, tau), the command w_c held over "
            "one control period carries the delivered wrench w_k to the wrapped controller's w_des exactly: "
            "w_c = (w_des - w_k e_m)/(1 - e_m), e_m = exp(-Delta t/tau_m).  The caller skips it on the first "
            "command (the rotors start at it) and on a zero command (a status)."
        ),
        groups=(
            *_wrench("des", "the wrapped controller's command w_des", "command->p", "command->tau"),
            *_wrench("k", "the lag model's delivered wrench w_k at this instant", "memory->p_k", "memory->tau_k"),
            _E_M,
        ),
        options=(
            Option(
                "lead_torque", "pass the torque through the lag inverse too (else the thrust only)", "cfg->lead_torque"
            ),
        ),
        sections=(Section("motor_lead", "Deadbeat command through the rotor lag", tuple(lead)),),
        outputs=(
            Var("p_c", "thrust to command [N]"),
            *(Var(f"tau_c_{x}", f"torque to command, body {x} [N m]") for x in AXES),
        ),
    )


def motor_advance_law() -> Law:
    """The lag model over one period under the allocated wrench: the exact solution of
    dw/dt = (w_a - w)/tau_m with w_a held, w_k+1 = w_a + (w_k - w_a) e_m."""
    e = S("e_m")
    steps = [
        Let(
            "p_k_next",
            add(S("p_a"), mul(sub(S("p_k"), S("p_a")), e)),
            "exact over a period of constant input: w_k+1 = w_a + (w_k - w_a) e_m",
        ),
        *(Let(f"tau_k_next_{x}", add(S(f"tau_a_{x}"), mul(sub(S(f"tau_k_{x}"), S(f"tau_a_{x}")), e))) for x in AXES),
    ]
    return Law(
        name="motor_advance",
        c_function="flatctl_motor_aware_advance",
        title="Motor-aware lag model: the delivered wrench after one control period",
        summary=(
            "The lag model advanced exactly over one control period with the wrench the rotors were commanded "
            "after allocation, w_a (the allocator's, which differs from w_c when the rotors saturate): "
            "w_k+1 = w_a + (w_k - w_a) e_m.  On the first period the caller holds it at w_a."
        ),
        groups=(
            *_wrench(
                "a", "the allocated wrench w_a held over the period", "command->p_realized", "command->tau_realized"
            ),
            *_wrench("k", "the lag model's delivered wrench w_k at this instant", "memory->p_k", "memory->tau_k"),
            _E_M,
        ),
        options=(),
        sections=(Section("motor_advance", "The rotor lag over one control period", tuple(steps)),),
        outputs=(
            Var("p_k_next", "delivered thrust at the next instant [N]"),
            *(Var(f"tau_k_next_{x}", f"delivered torque at the next instant, body {x} [N m]") for x in AXES),
        ),
    )


@cache
def wrapper_laws() -> tuple[Law, ...]:
    """The laws of the motor-aware wrapper (they wrap any controller's command)."""
    return (motor_lead_law(), motor_advance_law())


@cache
def laws() -> tuple[Law, ...]:
    return (snap_law(), mellinger_law(), lee_law())


def option_sets(law: Law) -> list[dict[str, bool]]:
    """Every combination of the law's options (one empty set for a law without options)."""
    names = [o.name for o in law.options]
    return [dict(zip(names, bits, strict=True)) for bits in itertools.product((False, True), repeat=len(names))]


#: The Snap law variants flatctl names (flatctl.controllers.SnapLaw), for the report.
SNAP_VARIANTS = {
    "corrected (default)": dict(
        snap_feedforward=True, yaw_feedforward=True, jerk_sign_as_printed=False, midpoint_hold=False
    ),
    "corrected, midpoint hold": dict(
        snap_feedforward=True, yaw_feedforward=True, jerk_sign_as_printed=False, midpoint_hold=True
    ),
    "paper (as printed)": dict(
        snap_feedforward=False, yaw_feedforward=False, jerk_sign_as_printed=True, midpoint_hold=False
    ),
    "paper, jerk sign fixed": dict(
        snap_feedforward=False, yaw_feedforward=False, jerk_sign_as_printed=False, midpoint_hold=False
    ),
}


# ----------------------------------------------------------------------------- checks


def _checks() -> list[Check]:
    """Mellinger gain naming (printed equation) and internal identities (raise on failure)."""
    snap, mel, lee = laws()
    # 1. the generated Snap law arithmetic equals the printed / derived law of snap_map.py
    K = [S(f"K_{k}_x") for k in (1, 2, 3, 4)]
    e = [
        S("r_dddot_x") - S("r_dddot_T_x"),
        S("r_ddot_x") - S("r_ddot_T_x"),
        S("r_dot_x") - S("r_dot_T_x"),
        S("r_x") - S("r_T_x"),
    ]
    fb = next(s for s in snap.sections[0].statements if isinstance(s, Let) and s.name == "snap_fb_x")
    require((sp.simplify(evaluated(fb.expr) - snap_map.position_feedback(K, *e)) == 0, "symbolic"), "Snap position law")
    yaw = next(s for s in snap.sections[0].statements if isinstance(s, Let) and s.name == "psi_ddot_fb")
    printed_yaw = snap_map.yaw_feedback(S("K_5"), S("K_6"), S("psi_dot") - S("psi_dot_T"), S("e_psi"))
    require((sp.simplify(evaluated(yaw.expr) - printed_yaw) == 0, "symbolic"), "Snap yaw law")
    # 2. e_R of the cascades equals vee((R_des^T R - R^T R_des)/2) of flat_outputs.py's check
    Rd = sp.Matrix(3, 3, lambda i, j: S(f"R_des_{i}{j}"))
    Rm = sp.Matrix(3, 3, lambda i, j: S(f"R_{i}{j}"))
    e_R = vee((Rd.T * Rm - Rm.T * Rd) / 2)
    for x, i in zip(AXES, range(3), strict=True):
        st = next(s for s in mel.sections[1].statements if isinstance(s, Let) and s.name == f"e_R_{x}")
        require((sp.expand(evaluated(st.expr) - e_R[i]) == 0, "symbolic"), f"e_R_{x}")
    # 3. F_des as printed, and the naming of its gains
    v, vT, r, rT, aT = (sp.Matrix(_vec(n)) for n in ("r_dot", "r_dot_T", "r", "r_T", "r_ddot_T"))
    m, g = S("m"), S("g")
    Kp, Kv = sp.diag(*_vec("K_p")), sp.diag(*_vec("K_v"))
    F_printed = -Kp * (v - vT) - Kv * (r - rT) + m * g * sp.Matrix([0, 0, 1]) + m * aT
    F_law = sp.Matrix([evaluated(s.expr) for s in mel.sections[0].statements])
    require((sp.expand(F_law - F_printed) == sp.zeros(3, 1), "symbolic"), "Mellinger F_des")
    coeff_pos = sp.diff(F_printed[0], S("r_x"))
    coeff_vel = sp.diff(F_printed[0], S("r_dot_x"))
    # 4. Lee's moment equals [1, eq. 16] in vector form
    Rc = sp.Matrix(3, 3, lambda i, j: S(f"R_c_{i}{j}"))
    Wc, Ac, W = (sp.Matrix(_vec(n)) for n in ("omega_T", "alpha_T", "omega"))
    Jm = sp.diag(S("J_x"), S("J_y"), S("J_z"))
    eR = sp.Matrix(_vec("e_R"))
    q = Rm.T * Rc * Wc
    M16 = (
        -sp.diag(*_vec("k_R")) * eR
        - sp.diag(*_vec("k_Omega")) * (W - q)
        + cross(W, Jm * W)
        - Jm * (hat(W) * q - Rm.T * Rc * Ac)
    )
    env = {}
    for st in lee.sections[1].statements:
        if isinstance(st, Let) and not st.name.startswith(("p_cmd", "c_psi", "s_psi", "e_R")):
            env[S(st.name)] = evaluated(st.expr).xreplace(env)
    M_law = sp.Matrix([env[S(f"tau_{x}")] for x in AXES])
    require((sp.expand(M_law - M16) == sp.zeros(3, 1), "symbolic"), "Lee eq. (16)")
    # 5. the motor-aware wrapper: its lag model is the exact solution of dw/dt = (w_a - w)/tau_m
    #    over one period of constant input, and its command is deadbeat through that model
    t, tau_m, w0, w_a = sp.symbols("t tau_m w_0 w_a", positive=True)
    w = sp.Function("w")
    sol = sp.dsolve(sp.Eq(w(t).diff(t), (w_a - w(t)) / tau_m), w(t), ics={w(0): w0}).rhs
    lead, advance = (compose(law, {o.name: True for o in law.options}) for law in wrapper_laws())
    stepped = advance["p_k_next"].xreplace({S("p_a"): w_a, S("p_k"): w0, S("e_m"): sp.exp(-S("dt") / tau_m)})
    require((sp.simplify(stepped - sol.subs(t, S("dt"))) == 0, "symbolic"), "motor lag model: exact over a period")
    pairs = [("p_c", "p_a", "p_k_next", "p_des")]
    pairs += [(f"tau_c_{x}", f"tau_a_{x}", f"tau_k_next_{x}", f"tau_des_{x}") for x in AXES]
    for command, allocated, delivered, wanted in pairs:  # allocated = commanded (no saturation)
        reached = advance[delivered].xreplace({S(allocated): lead[command]})
        require((sp.simplify(reached - S(wanted)) == 0, "symbolic"), f"motor-aware command is deadbeat ({wanted})")
    # 6. every law's composition depends on its declared inputs only
    for law in laws() + wrapper_laws():
        allowed = {S(n) for n in law.input_scalars()}
        for opts in option_sets(law)[:1] + option_sets(law)[-1:]:
            free = set().union(*(sp.sympify(e).free_symbols for e in compose(law, opts).values()))
            require((free <= allowed, f"undeclared {sorted(map(str, free - allowed))}"), f"{law.name} inputs")
    return [
        Check(
            label="Mellinger position controller, gain names of F_des",
            paper_latex=(
                r"\boldsymbol{F}_{des} = - \boldsymbol{K}_p (\dot{\boldsymbol{r}} - \dot{\boldsymbol{r}}_T)"
                r" - \boldsymbol{K}_v (\boldsymbol{r} - \boldsymbol{r}_T) + mg\hat{\boldsymbol{k}} + m\ddot{\boldsymbol{r}}_T"
            ),
            derived_latex=(
                r"\frac{\partial \boldsymbol{F}_{des}}{\partial \boldsymbol{r}} = "
                + sp.latex(coeff_pos)
                + r",\quad \frac{\partial \boldsymbol{F}_{des}}{\partial \dot{\boldsymbol{r}}} = "
                + sp.latex(coeff_vel)
                + r"\quad\text{(x axis; usual naming: } \boldsymbol{F}_{des} = -\boldsymbol{K}_p\boldsymbol{e}_p - \boldsymbol{K}_v\boldsymbol{e}_v + \dots)"
            ),
            verdict="agrees" if coeff_pos == -S("K_p_x") else "differs",
            finding=(
                "Naming erratum: the printed K_p multiplies the velocity error and K_v the position error, the "
                "reverse of Mellinger and Kumar (ICRA 2011) and of the usual names (K_p proportional, on the "
                "position error; K_v on the velocity error).  The law itself is a PD law either way; only which "
                "gain is called which differs, so gains taken from another implementation land on the wrong error."
            ),
            code_uses=(
                "the paper's symbols: MellingerGains.K_p multiplies the velocity error [N s/m] and K_v the position "
                "error [N/m] (flatctl/controllers/mellinger.py, gains.py, the C struct flatctl_mellinger_gains_t); "
                "the Lee controller uses Lee et al.'s k_x (position) and k_v (velocity)"
            ),
            evidence="symbolic: coefficients of r - r_T and r' - r'_T in the printed F_des",
        )
    ]


# ----------------------------------------------------------------------------- generation


def gain_groups(law: Law) -> list[Group]:
    """The law's gain groups, in the order of the controllers' gain tables."""
    return [g for g in law.groups if g.c.startswith("cfg->gains.")]


def _render_python(all_laws: tuple[Law, ...], wrappers: tuple[Law, ...] = ()) -> str:
    from collections import namedtuple  # noqa: F401 - the generated module's import

    header = generated_header(SOURCE, TITLE)
    parts = [
        header,
        '"""Control laws: the Snap, Mellinger and Lee et al. controllers, generated from one definition each.\n\n'
        "Each ``<name>_law`` takes the state, reference, memory, gains and vehicle model as grouped inputs\n"
        "(vectors ``r[0..2]``, the rotation ``R[i, j]``) and returns a named tuple; the ``<section>`` functions\n"
        "are its sub-controllers on scalars (the linearization breaks the loop between them).  The batch\n"
        "loops, input checks and status handling are the controllers' (``flatctl/controllers``); the C\n"
        "versions of the same laws are in ``flatctl/_generated/c/``.  ``motor_lead_law`` and\n"
        "``motor_advance_law`` are the motor-aware wrapper's (``flatctl.controllers.MotorAwareController``):\n"
        "the command through the inverse of the rotor lag, and the lag model over one period.\n"
        '"""\n',
        "from collections import namedtuple\n",
    ]
    parts.append("#: Thresholds of the singularity tests (statuses of flatctl.controllers.ControllerStatus).")
    for name, (value, doc) in THRESHOLDS.items():
        parts.append(f"#: {doc}")
        parts.append(f"{name} = {value!r}")
    parts.append("")
    sections_index = {}
    section_lines = []
    body = []
    for law in all_laws + wrappers:
        lines, infos = python_law(law, indent="    ")
        body += lines + [""]
        sections_index[law.function] = infos
    for law in all_laws + wrappers:
        parts.append(f"#: Outputs of ``{law.function}``.")
        parts.append(f"{law.result_type} = namedtuple({law.result_type!r}, {tuple(o.name for o in law.outputs)!r})")
        for name, _inputs, outs in sections_index[law.function]:
            rt = "".join(p.capitalize() for p in name.split("_")) + "Result"
            section_lines.append(f"{rt} = namedtuple({rt!r}, {tuple(outs)!r})")
    parts += section_lines
    parts.append("")
    parts.append("#: Gain groups of each law, in the order of the controllers' gain tables: (name, size).")
    parts.append(
        "GAINS = {\n"
        + "".join(
            f"    {law.name!r}: {tuple((g.name, 1 if g.shape == () else 3) for g in gain_groups(law))!r},\n"
            for law in all_laws
        )
        + "}"
    )
    parts.append("#: Sections (sub-controllers) of each law, in order: name -> (inputs, outputs).")
    parts.append(
        "SECTIONS = {\n"
        + "".join(
            f"    {law.function!r}: (\n"
            + "".join(f"        ({n!r}, {tuple(i)!r}, {tuple(o)!r}),\n" for n, i, o in sections_index[law.function])
            + "    ),\n"
            for law in all_laws + wrappers
        )
        + "}"
    )
    every = all_laws + wrappers
    names = [law.function for law in every] + [n for law in every for n, _, _ in sections_index[law.function]]
    parts.append(f"KERNELS = {tuple(names)!r}\n")
    from .c_code import c_layout

    parts.append("#: Layout of the C structs of flatctl/_generated/c (for ctypes / numpy structured arrays).")
    parts.append("C_STRUCTS = " + c_layout() + "\n")
    parts.append("")
    parts.append("def build(xp):")
    parts.append(
        '    """Return ``{name: function}`` with elementary functions taken from ``xp``.\n\n'
        "    ``xp`` needs ``sqrt``, ``atan2``, ``cos``, ``sin`` and ``wrap`` (angle to (-pi, pi]); see\n"
        '    ``flatctl._backends``.\n    """'
    )
    for f in ("sqrt", "atan2", "cos", "sin", "wrap"):
        parts.append(f"    {f} = xp.{f}")
    parts.append("")
    parts += body
    parts.append("    return {" + ", ".join(f"{n!r}: {n}" for n in names) + "}")
    return "\n".join(parts) + "\n"


def operation_counts() -> list[tuple[str, str, dict[str, int]]]:
    """(law, variant, counts) of every law the controllers name."""
    snap, mel, lee = laws()
    rows = [("Snap", label, operation_count(snap, opts)) for label, opts in SNAP_VARIANTS.items()]
    rows.append(("Mellinger", "as printed", operation_count(mel, {})))
    rows.append(("Lee et al.", "flatness feedforward", operation_count(lee, {})))
    lead, advance = wrapper_laws()
    rows.append(
        ("Motor-aware", "command (lag inverse, thrust and torque)", operation_count(lead, {"lead_torque": True}))
    )
    rows.append(("Motor-aware", "lag model (one period)", operation_count(advance, {})))
    return rows


def generate(out_dir: Path) -> TopicResult:
    from .c_code import write_c_sources

    all_laws = laws()
    result = TopicResult(topic=TITLE, module=SOURCE)
    result.files.append(write_module(out_dir, MODULE, _render_python(all_laws, wrapper_laws())))
    result.files += write_c_sources(out_dir / "c", all_laws, wrapper_laws())
    result.checks.extend(_checks())
    result.laws = all_laws + wrapper_laws()
    result.operation_counts = operation_counts()
    result.summary = (
        "Each control law defined once from the checked building blocks; generated for numba/CasADi "
        "(`flatctl/_generated/control_laws.py`) and C99 (`flatctl/_generated/c/`)."
    )
    return result


def kernels() -> list[Kernel]:
    """The laws are not scalar kernels (see ``tests/test_generated_laws.py`` for their tests)."""
    return []


__all__ = [
    "THRESHOLDS",
    "generate",
    "kernels",
    "laws",
    "lee_law",
    "mellinger_law",
    "motor_advance_law",
    "motor_lead_law",
    "option_sets",
    "snap_law",
    "wrapper_laws",
]
