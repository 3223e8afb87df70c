"""Topic 0: rigid-body model and rotor mixing of the "+" quadcopter and of the "x" layout.

Derives
* the mixing matrix of eq. (rotors) from the rotor geometry (rotor positions on the
  body axes, spin directions) and its inverse, for the paper's "+" layout and for the
  "x" layout of the published vehicles (:data:`LAYOUTS`);
* the state derivative of eqs. (translation) and (rotational) with R' = R hat(omega),
  omega in body axes, torque in body axes;
and checks them against the paper.  Generates ``flatctl/_generated/dynamics.py``.
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from .codegen import Arg, Kernel, Out, render_module, write_module
from .core import (
    Check,
    RationalSampler,
    TopicResult,
    body_rates,
    compare,
    hat,
    require,
    rotation_rules,
    rotation_symbols,
    time_derivative,
)

TITLE = "Rigid-body model and rotor mixing"
SOURCE = "derivations/model.py"

R = rotation_symbols()
w = body_rates("w")
tau = body_rates("tau")
p, m, g = sp.symbols("p m g", positive=True)
J_x, J_y, J_z = sp.symbols("J_x J_y J_z", positive=True)
k_F, k_M, L = sp.symbols("k_F k_M L", positive=True)
u = sp.Matrix(sp.symbols("u_1:5", real=True))  # signed squared rotor speeds s_i |s_i|

# Rotor geometry, per unit arm length L: rotor i at L * position_i (body frame), drag
# (reaction) torque sign_i * k_M u_i about k_B.
#
# "+" (the paper's, implied by eq. (rotors)): rotor i on a body axis, 1 on +i_B, 2 on -j_B,
#     3 on -i_B, 4 on +j_B (numbered clockwise seen from above); drag torque -k_M u (rotors
#     1, 3) or +k_M u (rotors 2, 4).
# "x" (RotorPy's crazyflie_params.py and hummingbird_params.py, the geometry of the Crazyflie
#     2.x and the AscTec Hummingbird): the arms at 45 degrees to the body axes, rotor 1 at
#     (+i_B + j_B)/sqrt(2), 2 at (+i_B - j_B)/sqrt(2), 3 at (-i_B - j_B)/sqrt(2), 4 at
#     (-i_B + j_B)/sqrt(2) (the "+" positions turned by +45 degrees about k_B, same numbering);
#     drag torque +k_M u (rotors 1, 3) and -k_M u (rotors 2, 4): RotorPy's rotor_directions
#     (1, -1, 1, -1), so that rotor i of flatctl's "x" is rotor i of RotorPy's vehicles.
_S = sp.sqrt(2) / 2
LAYOUTS: dict[str, tuple[tuple[tuple, ...], tuple[int, ...]]] = {
    "+": (((1, 0, 0), (0, -1, 0), (-1, 0, 0), (0, 1, 0)), (-1, 1, -1, 1)),
    "x": (((_S, _S, 0), (_S, -_S, 0), (-_S, -_S, 0), (-_S, _S, 0)), (1, -1, 1, -1)),
}
ROTOR_POSITIONS = [tuple(L * c for c in pos) for pos in LAYOUTS["+"][0]]
DRAG_SIGNS = list(LAYOUTS["+"][1])

PAPER_MIXER = sp.Matrix(
    [
        [k_F, k_F, k_F, k_F],
        [0, -k_F * L, 0, k_F * L],
        [-k_F * L, 0, k_F * L, 0],
        [-k_M, k_M, -k_M, k_M],
    ]
)

#: Generated-kernel suffix of each layout ("+" keeps the unsuffixed names of the paper's kernels).
KERNEL_SUFFIX = {"+": "", "x": "_x"}


def mixing_matrix(layout: str = "+") -> sp.Matrix:
    """[p; tau_B] = M u from the rotor positions and drag directions of ``layout`` ("+" or "x")."""
    positions, signs = LAYOUTS[layout]
    e3 = sp.Matrix([0, 0, 1])
    cols = []
    for pos, sign in zip(positions, signs, strict=True):
        force = k_F * e3  # per unit u
        torque = (L * sp.Matrix(pos)).cross(force) + sign * k_M * e3
        cols.append(sp.Matrix([force[2], *torque]))
    return sp.Matrix.hstack(*cols)


def pairs_decouple(M: sp.Matrix) -> bool:
    """Roll and pitch depend only on u_3 - u_1 and u_4 - u_2; thrust and yaw only on u_1 + u_3, u_2 + u_4.

    The structure :class:`flatctl.vehicle.allocation.TorquePriority` relies on: in the
    coordinates (a, b, d_1, d_2) = (u_1 + u_3, u_2 + u_4, u_3 - u_1, u_4 - u_2) the mixer is
    block diagonal, thrust and yaw on (a, b), roll and pitch on (d_1, d_2).
    """
    a, b, d1, d2 = sp.symbols("a b d_1 d_2")
    sub = {u[0]: (a - d1) / 2, u[2]: (a + d1) / 2, u[1]: (b - d2) / 2, u[3]: (b + d2) / 2}
    w = (M * u).xreplace(sub).applyfunc(sp.expand)
    return all(not (w[i].free_symbols & {d1, d2}) for i in (0, 3)) and all(
        not (w[i].free_symbols & {a, b}) for i in (1, 2)
    )


def rigid_body_rhs() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """(r_ddot, R_dot, omega_dot): eq. (translation), R' = R hat(w), Euler's equation."""
    e3 = sp.Matrix([0, 0, 1])
    J = sp.diag(J_x, J_y, J_z)
    r_ddot = (p * R[:, 2] - m * g * e3) / m
    R_dot = R * hat(w)
    omega_dot = J.inv() * (tau - w.cross(J * w))
    return r_ddot, R_dot, omega_dot


def _checks() -> list[Check]:
    checks: list[Check] = []
    M = mixing_matrix()
    diff = sp.simplify(M - PAPER_MIXER)
    checks.append(
        Check(
            label="eq. (rotors), mixing matrix",
            paper_latex=sp.latex(PAPER_MIXER),
            derived_latex=sp.latex(M),
            verdict="agrees" if diff == sp.zeros(4, 4) else "differs",
            finding=(
                "The printed matrix is the '+' layout with rotor 1 on +i_B, rotor 2 on "
                "-j_B, rotor 3 on -i_B, rotor 4 on +j_B (numbered clockwise seen from "
                "above), rotors 1 and 3 with drag torque -k_M s^2 about k_B and rotors 2 "
                "and 4 with +k_M s^2.  The left side R^T tau is the torque in body axes."
            ),
            code_uses="the derived matrix (identical); torque in body axes, tau_B",
            evidence="symbolic: derived minus printed simplifies to the zero matrix",
        )
    )
    # Euler's equation: d/dt (world angular momentum R J w) = world torque tau_W.
    J = sp.diag(J_x, J_y, J_z)
    al = body_rates("alpha")
    rules = rotation_rules(R, w) | {w[i]: al[i] for i in range(3)}
    tau_w = time_derivative(R * J * w, rules)  # world torque that produces alpha
    body_form = J * al + w.cross(J * w)  # eq. (rotational) read in body axes
    world_form_lhs = J * al + w.cross(J * w)  # the same left side read as world vector
    sampler = RationalSampler(11)

    def sample(_k: int) -> dict:
        Rs = sampler.rotation()
        subs = {R[i, j]: Rs[i, j] for i in range(3) for j in range(3)}
        for s in (*w, *al):
            subs[s] = sampler.scalar()
        subs.update({J_x: sampler.scalar(True), J_y: sampler.scalar(True), J_z: sampler.scalar(True)})
        return subs

    ev_body = require(compare(R.T * tau_w, body_form, sample), "Euler's equation in body axes")
    ok_world, ev_world = compare(tau_w, world_form_lhs, sample)
    checks.append(
        Check(
            label="eq. (rotational), frame of tau",
            paper_latex=r"\boldsymbol{J}\boldsymbol{\alpha} + \boldsymbol{\omega}\times(\boldsymbol{J}\boldsymbol{\omega}) = \boldsymbol{\tau}",
            derived_latex=r"\boldsymbol{J}\boldsymbol{\alpha}_B + \boldsymbol{\omega}_B\times(\boldsymbol{J}\boldsymbol{\omega}_B) = \boldsymbol{R}^T\boldsymbol{\tau} = \boldsymbol{\tau}_B",
            verdict="agrees" if ok_world else "differs",
            finding=(
                "With the diagonal body inertia J, Euler's equation holds in body "
                "components: its right side is R^T tau (body torque), which is what eq. "
                "(rotors) produces.  Read with the world-frame tau of eq. (rotors) it is "
                "wrong unless R = I.  flatctl writes every torque in body axes."
            ),
            code_uses="body-axis form (tau_B = R^T tau)",
            evidence=(
                f"d/dt(R J w_B) = tau_W derived by the chain rule; body form: {ev_body}; world reading: {ev_world}"
            ),
        )
    )
    checks.append(_unit_check())
    return checks


def _unit_check() -> Check:
    """Dimensional analysis of Table I's k_M unit (sympy.physics.units)."""
    from sympy.physics.units import meter, newton, radian, second
    from sympy.physics.units.systems.si import SI, dimsys_SI

    printed = newton * second**2 / radian**2
    speed_sq = radian**2 / second**2
    torque = newton * meter
    d_printed = SI.get_dimensional_expr(printed * speed_sq)
    d_torque = SI.get_dimensional_expr(torque)
    same = dimsys_SI.equivalent_dims(d_printed, d_torque)
    return Check(
        label="Table I, unit of k_M",
        paper_latex=r"k_M:\ 1.1	imes10^{-6}\ \mathrm{N\,s^2/rad^2}",
        derived_latex=r"	au_i = k_M s_i^2\ [\mathrm{N\,m}] \Rightarrow k_M:\ \mathrm{N\,m\,s^2/rad^2}",
        verdict="agrees" if same else "differs",
        finding=(
            f"Typo in the unit: k_M s^2 with the printed unit has dimension {d_printed}, but the "
            f"rotor drag torque of eq. (rotors) has dimension {d_torque}.  flatctl reads the value "
            "as 1.1e-6 N m s^2/rad^2 (k_M/k_F = 0.037 m, a usual ratio)."
        ),
        code_uses="1.1e-6 N m s^2/rad^2",
        evidence="sympy.physics.units dimensional analysis",
    )


def kernels() -> list[Kernel]:
    r_ddot, R_dot, omega_dot = rigid_body_rhs()
    R_in = [
        Arg(R[i, j], f"R[{i},{j}], rotation body->world (column j = body axis j) [-]")
        for i in range(3)
        for j in range(3)
    ]
    w_in = [Arg(w[i], f"angular velocity, body axis {a} [rad/s]") for i, a in enumerate("xyz")]
    tau_in = [Arg(tau[i], f"torque, body axis {a} [N m]") for i, a in enumerate("xyz")]
    par = [
        Arg(m, "mass [kg]"),
        Arg(g, "gravitational acceleration [m/s^2]"),
        Arg(J_x, "inertia about i_B [kg m^2]"),
        Arg(J_y, "inertia about j_B [kg m^2]"),
        Arg(J_z, "inertia about k_B [kg m^2]"),
    ]
    rhs = Kernel(
        name="rigid_body_rhs",
        summary="State derivative of the quadcopter: eqs. (translation), (rotational), R' = R hat(w).",
        notes="Torque and angular velocity are body-axis components (see the derivation report).",
        inputs=[*R_in, *w_in, Arg(p, "collective thrust along k_B [N]"), *tau_in, *par],
        outputs=[
            *[Out(f"r_ddot_{a}", r_ddot[i], f"acceleration, world {a} [m/s^2]") for i, a in enumerate("xyz")],
            *[Out(f"R_dot_{i}{j}", R_dot[i, j], f"d/dt R[{i},{j}] [1/s]") for i in range(3) for j in range(3)],
            *[
                Out(f"alpha_{a}", omega_dot[i], f"angular acceleration, body {a} [rad/s^2]")
                for i, a in enumerate("xyz")
            ],
        ],
    )
    rot = [
        Arg(k_F, "rotor thrust constant [N s^2/rad^2]"),
        Arg(k_M, "rotor drag constant [N m s^2/rad^2]"),
        Arg(L, "arm length [m]"),
    ]
    out = [rhs]
    for layout, suffix in KERNEL_SUFFIX.items():
        M = mixing_matrix(layout)
        funcs = ("sqrt",) if layout == "x" else ()
        where = "the 'x' layout (arms at 45 degrees, RotorPy's)"
        wrench = M * u
        out.append(
            Kernel(
                name=f"mixer{suffix}",
                summary=(
                    "Eq. (rotors): collective thrust and body torque from signed squared rotor speeds."
                    if layout == "+"
                    else f"Eq. (rotors) for {where}: collective thrust and body torque from signed squared rotor speeds."
                ),
                inputs=[
                    *[Arg(u[i], f"rotor {i + 1} signed squared speed s|s| [rad^2/s^2]") for i in range(4)],
                    *rot,
                ],
                outputs=[
                    Out("p", wrench[0], "collective thrust along k_B [N]"),
                    *[Out(f"tau_{a}", wrench[i + 1], f"torque, body {a} [N m]") for i, a in enumerate("xyz")],
                ],
                functions=funcs,
            )
        )
        uu = M.inv() * sp.Matrix([p, *tau])
        out.append(
            Kernel(
                name=f"mixer_inverse{suffix}",
                summary=(
                    "Inverse of eq. (rotors): signed squared rotor speeds for a thrust and body torque."
                    if layout == "+"
                    else f"Inverse of eq. (rotors) for {where}: signed squared rotor speeds for a thrust and body torque."
                ),
                inputs=[Arg(p, "collective thrust along k_B [N]"), *tau_in, *rot],
                outputs=[
                    Out(f"u_{i + 1}", sp.simplify(uu[i]), f"rotor {i + 1} signed squared speed [rad^2/s^2]")
                    for i in range(4)
                ],
                functions=funcs,
            )
        )
    return out


def _layout_table() -> dict:
    """The rotor geometry as numbers (the generated ROTOR_LAYOUTS): positions per unit L, drag signs."""
    return {
        name: {
            "positions": tuple(tuple(float(c) for c in pos) for pos in positions),
            "drag_signs": tuple(float(sg) for sg in signs),
        }
        for name, (positions, signs) in LAYOUTS.items()
    }


def generate(out_dir: Path) -> TopicResult:
    source = render_module(
        TITLE,
        SOURCE,
        "State derivative of the rigid body (eqs. translation and rotational of the paper, "
        "with R' = R hat(w) and body-axis torque) and the rotor mixing of eq. (rotors) with its "
        "inverse.  Rotor i on the '+' layout: 1 on +i_B, 2 on -j_B, 3 on -i_B, 4 on +j_B.  The '_x' "
        "kernels are the same for the 'x' layout: rotor i at L (+-1, +-1, 0)/sqrt(2) (1 front left, "
        "numbered clockwise seen from above), drag torque signs +, -, +, - (RotorPy's vehicles).  "
        "ROTOR_LAYOUTS gives each layout's rotor positions per unit arm length and drag-torque signs.",
        kernels(),
        constants={"ROTOR_LAYOUTS": _layout_table()},
    )
    result = TopicResult(topic=TITLE, module=SOURCE)
    result.files.append(write_module(out_dir, "dynamics.py", source))
    result.checks.extend(_checks())
    result.summary = "Mixer derived from rotor geometry; Euler's equation derived from d/dt of world angular momentum."
    return result
