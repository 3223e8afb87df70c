"""Topic 4: the flat-output map (eqs. i_b, proj_1 and beyond).

From the flat outputs (r'', r''', r'''', psi, psi', psi'') of a reference, derive the
attitude R_T, thrust p_T and its derivatives, body rates omega_T (eq. proj_1, om_k),
angular acceleration alpha_T (eq. proj_2 with the reference's quantities), torque
tau_T and the four squared rotor speeds.  Also the body-frame construction of eq.
(i_b) shared with the Mellinger controller, and the attitude error e_R with the
paper's vee map.

Generates ``flatctl/_generated/flat_outputs.py``.
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from . import heading, model, snap_map, translational
from .codegen import Arg, Kernel, Out, render_module, write_module
from .core import Check, RationalSampler, TopicResult, compare, hat, require, rotation_symbols, vee

TITLE = "Flat-output map"
SOURCE = "derivations/flat_outputs.py"

m, g = translational.m, translational.g
J_x, J_y, J_z = snap_map.J_x, snap_map.J_y, snap_map.J_z
k_F, k_M, L = model.k_F, model.k_M, model.L
acc = sp.Matrix(sp.symbols("a_x a_y a_z", real=True))
jerk = sp.Matrix(sp.symbols("j_x j_y j_z", real=True))
snap = snap_map.snap
psi = sp.Symbol("psi", real=True)
psi_dot, psi_ddot = heading.psi_dot, heading.psi_ddot
c_psi, s_psi = heading.c_psi, heading.s_psi
force = sp.Matrix(sp.symbols("f_x f_y f_z", real=True))
E3 = sp.Matrix([0, 0, 1])


def body_frame(f: sp.Matrix, c: sp.Expr, s: sp.Expr) -> tuple[sp.Matrix, sp.Expr, sp.Expr]:
    """Eq. (i_b): R = [i_B j_B k_B] with k_B = f/|f|, i_B = (k' x k_B)/|k' x k_B|.

    Returns (R, |f|, |k' x k_B|).
    """
    nf = sp.sqrt(f.dot(f))
    k_B = f / nf
    kp = sp.Matrix([-s, c, 0])
    v = kp.cross(k_B)
    nv = sp.sqrt(v.dot(v))
    i_B = v / nv
    j_B = k_B.cross(i_B)
    return sp.Matrix.hstack(i_B, j_B, k_B), nf, nv


def rates(R: sp.Matrix, p_T: sp.Expr, c: sp.Expr, s: sp.Expr) -> tuple[sp.Expr, sp.Matrix]:
    """(p'_T, omega_T body): m r''' = R f_1 and c' = 0 (eqs. proj_1, om_k)."""
    b = m * R.T * jerk  # f_1 = p' e3 + p (w x e3) = (p w_y, -p w_x, p')
    p_dot_T = b[2]
    w_x = -b[1] / p_T
    w_y = b[0] / p_T
    sub = {heading.R[i, j]: R[i, j] for i in range(3) for j in range(3)}
    sub.update({heading.w[1]: w_y, c_psi: c, s_psi: s})
    w_z = heading.omega_z_solution().xreplace(sub)
    return p_dot_T, sp.Matrix([w_x, w_y, w_z])


def flat_output_map():
    """Symbolic outputs of the flat-output map as a dict of expressions."""
    c, s = sp.cos(psi), sp.sin(psi)
    R, nf, nv = body_frame(acc + g * E3, c, s)
    p_T = m * nf
    p_dot_T, w = rates(R, p_T, c, s)
    sol = snap_map.solve_snap_map()
    sub = {snap_map.R[i, j]: R[i, j] for i in range(3) for j in range(3)}
    sub.update({snap_map.w[i]: w[i] for i in range(3)})
    sub.update({snap_map.p: p_T, snap_map.p_dot: p_dot_T, c_psi: c, s_psi: s})
    p_ddot_T = sol[snap_map.p_ddot].xreplace(sub)
    al = sp.Matrix([sol[snap_map.alpha[i]].xreplace(sub) for i in range(3)])
    J = sp.diag(J_x, J_y, J_z)
    tau = J * al + w.cross(J * w)
    Minv = model.mixing_matrix().inv()
    u = Minv * sp.Matrix([p_T, *tau])
    den_alpha_k = heading.alpha_z_denominator().xreplace(
        {heading.R[i, j]: R[i, j] for i in range(3) for j in range(3)} | {c_psi: c, s_psi: s}
    )
    return {
        "R": R,
        "p": p_T,
        "p_dot": p_dot_T,
        "p_ddot": p_ddot_T,
        "omega": w,
        "alpha": al,
        "tau": tau,
        "u": u,
        "norm_f": nf,
        "norm_kxk": nv,
        "den_alpha_k": den_alpha_k,
    }


def _checks() -> list[Check]:
    checks: list[Check] = []
    # --- eq. (i_b): heading of R_des equals psi_T; h . i_B > 0 iff k_B . k > 0
    Rb, nf, nv = body_frame(force, c_psi, s_psi)
    kp = sp.Matrix([-s_psi, c_psi, 0])
    h = sp.Matrix([c_psi, s_psi, 0])
    on_circle = {s_psi: sp.sqrt(1 - c_psi**2)}
    c1 = sp.simplify((kp.T * Rb[:, 0])[0])
    hi = sp.simplify(((h.T * Rb[:, 0])[0] - Rb[2, 2] / nv).xreplace(on_circle))
    orth = sp.simplify((Rb.T * Rb - sp.eye(3)).xreplace(on_circle))
    checks.append(
        Check(
            label="eq. (i_b), desired body axes",
            paper_latex=(
                r"\hat{\boldsymbol{i}}_{B,des} = \frac{(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}}_T)\times\hat{\boldsymbol{k}}_{B,des}}"
                r"{\|(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}}_T)\times\hat{\boldsymbol{k}}_{B,des}\|},\quad"
                r"\hat{\boldsymbol{j}}_{B,des} = \hat{\boldsymbol{k}}_{B,des}\times\hat{\boldsymbol{i}}_{B,des}"
            ),
            derived_latex=(
                r"(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}}_T)\cdot\hat{\boldsymbol{i}}_{B,des} = "
                + sp.latex(c1)
                + r",\quad \hat{\boldsymbol{h}}_T\cdot\hat{\boldsymbol{i}}_{B,des} = \frac{\hat{\boldsymbol{k}}_{B,des}\cdot\hat{\boldsymbol{k}}}"
                r"{\|(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}}_T)\times\hat{\boldsymbol{k}}_{B,des}\|}"
            ),
            verdict="agrees" if (c1 == 0 and hi == 0 and orth == sp.zeros(3, 3)) else "differs",
            finding=(
                "R_des is a rotation whose heading is psi_T exactly when k_B,des . k > 0 (the "
                "paper's 'not flipped over' assumption).  The denominator vanishes only when "
                "k_B,des is horizontal and along k x h_T, not in general when about to flip."
            ),
            code_uses="derived (same construction for R_des and R_T)",
            evidence="symbolic simplification on cos^2 + sin^2 = 1",
        )
    )
    # --- vee map and attitude error
    v = sp.Matrix(sp.symbols("v_1:4", real=True))
    checks.append(
        Check(
            label="vee map",
            paper_latex=r"\begin{bmatrix}0&a&b\\-a&0&c\\-b&-c&0\end{bmatrix}^\vee = \begin{bmatrix}-c\\b\\-a\end{bmatrix}",
            derived_latex=r"(\hat{\boldsymbol{v}})^\vee = \boldsymbol{v},\ \hat{\boldsymbol{v}}\boldsymbol{w} = \boldsymbol{v}\times\boldsymbol{w}",
            verdict="agrees" if sp.simplify(vee(hat(v)) - v) == sp.zeros(3, 1) else "differs",
            finding="The printed vee inverts the usual hat map.",
            code_uses="the paper's vee (identical to the usual one)",
            evidence="symbolic: vee(hat(v)) - v = 0",
        )
    )
    Rd = rotation_symbols("Q")
    th = sp.Matrix(sp.symbols("theta_1:4", real=True))
    eps = sp.Symbol("epsilon")
    Rr = Rd * (sp.eye(3) + eps * hat(th))
    e_R = vee((Rd.T * Rr - Rr.T * Rd) / 2)
    samp = RationalSampler(51)

    def sample(_k: int) -> dict:
        Q = samp.rotation()
        d = {Rd[i, j]: Q[i, j] for i in range(3) for j in range(3)}
        d.update({t: samp.scalar() for t in th})
        d[eps] = samp.scalar()
        return d

    first_order = sp.Matrix([sp.diff(e, eps).subs(eps, 0) for e in e_R])
    ok, ev = compare(first_order, th, sample)
    checks.append(
        Check(
            label="Mellinger attitude error e_R",
            paper_latex=r"\boldsymbol{e}_R = \tfrac12\left(\boldsymbol{R}_{des}^T\boldsymbol{R}-\boldsymbol{R}^T\boldsymbol{R}_{des}\right)^\vee",
            derived_latex=r"\boldsymbol{R} = \boldsymbol{R}_{des}(\boldsymbol{I} + \epsilon\hat{\boldsymbol{\theta}}) \Rightarrow \boldsymbol{e}_R = \epsilon\boldsymbol{\theta} + O(\epsilon^2)",
            verdict="agrees" if ok else "differs",
            finding=(
                "e_R is the body-axis rotation error to first order, so tau = -K_R e_R - "
                "K_omega e_omega gives J theta'' + K_omega theta' + K_R theta = 0 near the "
                "reference (the model the Mellinger attitude gains are placed on)."
            ),
            code_uses="as printed",
            evidence=ev,
        )
    )
    # --- eq. (proj_1): h_omega, omega_i, omega_j
    Rs = rotation_symbols()
    p_T = sp.Symbol("p_T", positive=True)
    pdt, wb = rates(Rs, p_T, c_psi, s_psi)
    i_B, j_B, k_B = Rs[:, 0], Rs[:, 1], Rs[:, 2]
    h_w = (m * jerk - m * (jerk.T * k_B)[0] * k_B) / p_T
    samp2 = RationalSampler(52)

    def sample2(_k: int) -> dict:
        Q, cp, sn = samp2.rotation_with_heading()
        d = {Rs[i, j]: Q[i, j] for i in range(3) for j in range(3)}
        d.update({jj: samp2.scalar() for jj in jerk})
        d.update({p_T: samp2.scalar(True), m: samp2.scalar(True), c_psi: cp, s_psi: sn, psi_dot: samp2.scalar()})
        return d

    ok_i, ev_i = compare(wb[0], -(h_w.T * j_B)[0], sample2)
    ok_j, ev_j = compare(wb[1], (h_w.T * i_B)[0], sample2)
    ok_p, ev_p = compare(pdt, m * (jerk.T * k_B)[0], sample2)
    # the solved rates reproduce the reference jerk through the chain
    f1 = pdt * E3 + p_T * wb.cross(E3)
    require(compare(Rs * f1 / m, jerk, sample2), "rates reproduce the jerk")
    checks.append(
        Check(
            label="eq. (proj_1), h_omega, omega_{i,T}, omega_{j,T}",
            paper_latex=(
                r"\boldsymbol{h}_\omega = \frac{m\dddot{\boldsymbol{r}}_T - \dot p_T\hat{\boldsymbol{k}}_{B,T}}{p_T},\quad"
                r"\omega_{i,T} = -\boldsymbol{h}_\omega\cdot\hat{\boldsymbol{j}}_{B,T},\quad \omega_{j,T} = \boldsymbol{h}_\omega\cdot\hat{\boldsymbol{i}}_{B,T}"
            ),
            derived_latex=r"\omega_x = "
            + sp.latex(wb[0])
            + r",\quad \omega_y = "
            + sp.latex(wb[1])
            + r",\quad \dot p_T = "
            + sp.latex(pdt),
            verdict="agrees" if (ok_i and ok_j) else "differs",
            finding=(
                "Agrees, with the correct jerk sign (contradicting the paper's own Snap r''').  "
                "The paper uses p_T, p'_T and the axes of R_T without defining them: flatctl "
                "takes p_T = m |r''_T + g k|, k_B,T = (r''_T + g k)/|.|, R_T by eq. (i_b) with "
                "k_B,T and h_T, and p'_T = m r'''_T . k_B,T (derived)."
            ),
            code_uses="derived (equal)",
            evidence=f"omega_x: {ev_i}; omega_y: {ev_j}; p'_T: {ev_p}",
        )
    )
    checks.append(
        Check(
            label="eq. (proj_1), decomposition of omega_T",
            paper_latex=r"\boldsymbol{\omega}_T=\omega_{i,T}\hat{\boldsymbol{k}}_{B,T}+\omega_{j,T}\hat{\boldsymbol{j}}_{B,T}+\omega_{k,T}\hat{\boldsymbol{k}}_{B,T}",
            derived_latex=r"\boldsymbol{\omega}_T=\omega_{i,T}\hat{\boldsymbol{i}}_{B,T}+\omega_{j,T}\hat{\boldsymbol{j}}_{B,T}+\omega_{k,T}\hat{\boldsymbol{k}}_{B,T}",
            verdict="differs",
            finding=(
                "Typo: the first basis vector is printed k_B,T; it is i_B,T (the printed sum "
                "has no i_B,T component, so it could not represent a general angular velocity)."
            ),
            code_uses="i_B,T",
            evidence="reading of the printed equation against omega_T = R_T (omega_x, omega_y, omega_z)",
        )
    )
    return checks


def kernels() -> list[Kernel]:
    fo = flat_output_map()
    par = [
        Arg(m, "mass [kg]"),
        Arg(g, "gravitational acceleration [m/s^2]"),
        Arg(J_x, "inertia about i_B [kg m^2]"),
        Arg(J_y, "inertia about j_B [kg m^2]"),
        Arg(J_z, "inertia about k_B [kg m^2]"),
        Arg(k_F, "rotor thrust constant [N s^2/rad^2]"),
        Arg(k_M, "rotor drag constant [N m s^2/rad^2]"),
        Arg(L, "arm length [m]"),
    ]
    flat_in = [
        *[Arg(acc[i], f"reference acceleration r''_T, world {a} [m/s^2]") for i, a in enumerate("xyz")],
        *[Arg(jerk[i], f"reference jerk r'''_T, world {a} [m/s^3]") for i, a in enumerate("xyz")],
        *[Arg(snap[i], f"reference snap r''''_T, world {a} [m/s^4]") for i, a in enumerate("xyz")],
        Arg(psi, "reference yaw psi_T [rad]"),
        Arg(psi_dot, "reference yaw rate [rad/s]"),
        Arg(psi_ddot, "reference yaw acceleration [rad/s^2]"),
    ]
    R_out = [
        Out(f"R_{i}{j}", fo["R"][i, j], f"R_T[{i},{j}], reference attitude body->world [-]")
        for i in range(3)
        for j in range(3)
    ]
    w_out = [Out(f"omega_{a}", fo["omega"][i], f"reference body rate, body {a} [rad/s]") for i, a in enumerate("xyz")]
    sing = [
        Out("norm_f", fo["norm_f"], "|r''_T + g k|, zero: thrust direction undefined [m/s^2]"),
        Out("norm_kxk", fo["norm_kxk"], "|(k x h_T) x k_B,T|, zero: eq. (i_b) singular [-]"),
    ]
    rates_k = Kernel(
        name="flat_output_rates",
        summary="Flat-output map up to first derivatives: R_T, p_T, p'_T and omega_T (eqs. i_b, proj_1, om_k).",
        notes="What the Mellinger controller needs (omega_T).",
        inputs=[
            *flat_in[:6],
            flat_in[9],
            flat_in[10],
            Arg(m, "mass [kg]"),
            Arg(g, "gravitational acceleration [m/s^2]"),
        ],
        outputs=[
            *R_out,
            Out("p", fo["p"], "reference thrust p_T [N]"),
            Out("p_dot", fo["p_dot"], "reference thrust rate [N/s]"),
            *w_out,
            *sing,
        ],
        functions=("sqrt", "cos", "sin"),
    )
    full = Kernel(
        name="flat_output_map",
        summary="Full flat-output map: attitude, thrust and derivatives, body rates and accelerations, torque and squared rotor speeds of a reference.",
        notes=(
            "u_i are the signed squared rotor speeds s_i|s_i| that realize the reference exactly; "
            "a unidirectional vehicle needs 0 <= u_i <= s_max^2."
        ),
        inputs=[*flat_in, *par],
        outputs=[
            *R_out,
            Out("p", fo["p"], "reference thrust p_T [N]"),
            Out("p_dot", fo["p_dot"], "reference thrust rate [N/s]"),
            Out("p_ddot", fo["p_ddot"], "reference thrust second derivative [N/s^2]"),
            *w_out,
            *[
                Out(f"alpha_{a}", fo["alpha"][i], f"reference angular acceleration, body {a} [rad/s^2]")
                for i, a in enumerate("xyz")
            ],
            *[Out(f"tau_{a}", fo["tau"][i], f"reference torque, body {a} [N m]") for i, a in enumerate("xyz")],
            *[Out(f"u_{i + 1}", fo["u"][i], f"rotor {i + 1} signed squared speed [rad^2/s^2]") for i in range(4)],
            *sing,
            Out("den_alpha_k", fo["den_alpha_k"], "(k x h_T) . j_B,T, denominator of eq. (al_k) [-]"),
        ],
        functions=("sqrt", "cos", "sin"),
    )
    Rb, nf, nv = body_frame(force, c_psi, s_psi)
    frame = Kernel(
        name="body_frame",
        summary="Eq. (i_b): rotation with k_B along a force f and heading (cos psi, sin psi).",
        notes="The Mellinger controller's R_des (f = F_des); the flat-output map's R_T (f = r''_T + g k).",
        inputs=[
            *[Arg(force[i], f"force or specific force, world {a} [N or m/s^2]") for i, a in enumerate("xyz")],
            Arg(c_psi, "cos(psi) of the heading [-]"),
            Arg(s_psi, "sin(psi) of the heading [-]"),
        ],
        outputs=[
            *[Out(f"R_{i}{j}", Rb[i, j], f"R[{i},{j}] [-]") for i in range(3) for j in range(3)],
            Out("norm_f", nf, "|f|, zero: k_B undefined [same as f]"),
            Out("norm_kxk", nv, "|(k x h) x k_B|, zero: eq. (i_b) singular [-]"),
        ],
        functions=("sqrt",),
    )
    return [frame, rates_k, full]


def generate(out_dir: Path) -> TopicResult:
    source = render_module(
        TITLE,
        SOURCE,
        "Differential flatness of the quadcopter: from a reference's flat outputs (position "
        "derivatives up to snap and yaw up to its second derivative) to the attitude, thrust, "
        "body rates, angular acceleration, torque and rotor speeds that realize it exactly "
        "(eqs. i_b, proj_1, om_k, proj_2, rotational, rotors).",
        kernels(),
    )
    result = TopicResult(topic=TITLE, module=SOURCE)
    result.files.append(write_module(out_dir, "flat_outputs.py", source))
    result.checks.extend(_checks())
    result.summary = "R_T, p_T and derivatives, omega_T, alpha_T, tau_T and rotor speeds from the flat outputs."
    return result
