"""Topic 2: the snap map (eqs. proj_2) and the Snap control law.

Given a desired snap s (world axes) and a desired yaw acceleration psi_ddot, solve
m r'''' = R f_2(p'', alpha) for p'' and alpha_x, alpha_y (body axes), then alpha_z from
the second derivative of the heading constraint, and the torque from eq. (rotational)
in body axes: tau_B = J alpha + w x (J w).

Also checks the Snap position and yaw laws of the paper against the error dynamics
they are meant to produce.  Generates ``flatctl/_generated/snap_map.py``.
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from . import heading, translational
from .codegen import Arg, Kernel, Out, render_module, write_module
from .core import Check, RationalSampler, TopicResult, compare, require

TITLE = "Snap map"
SOURCE = "derivations/snap_map.py"

R = translational.R
w = translational.w
alpha = translational.alpha
p, p_dot, p_ddot = translational.p, translational.p_dot, translational.p_ddot
m = translational.m
c_psi, s_psi = heading.c_psi, heading.s_psi
psi_dot, psi_ddot = heading.psi_dot, heading.psi_ddot
J_x, J_y, J_z = sp.symbols("J_x J_y J_z", positive=True)
snap = sp.Matrix(sp.symbols("s_x s_y s_z", real=True))


def solve_snap_map() -> dict[sp.Symbol, sp.Expr]:
    """{p_ddot, alpha_x, alpha_y, alpha_z} for a desired world snap and psi_ddot."""
    _, f2 = translational.body_forms()
    b = m * R.T * snap  # body components of m s (R^T R = I)
    sol = sp.solve(list(f2 - b), [p_ddot, alpha[0], alpha[1]], dict=True)[0]
    alpha_z = heading.alpha_z_solution().xreplace({alpha[1]: sol[alpha[1]]})
    sol[alpha[2]] = alpha_z
    return {k: sp.simplify(v) if k != alpha[2] else v for k, v in sol.items()}


def paper_proj2() -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(p'', alpha_i, alpha_j) as printed in eq. (proj_2)."""
    i_B, j_B, k_B = R[:, 0], R[:, 1], R[:, 2]
    om = R * w
    h_p = m * snap - p * om.cross(om.cross(k_B)) - 2 * p_dot * om.cross(k_B)
    pdd = (h_p.T * k_B)[0]
    h_a = (h_p - pdd * k_B) / p
    return pdd, -(h_a.T * j_B)[0], (h_a.T * i_B)[0]


def _sampler(seed: int):
    s = RationalSampler(seed)

    def sample(_k: int) -> dict:
        Rs = s.rotation()
        subs = {R[i, j]: Rs[i, j] for i in range(3) for j in range(3)}
        for sym in (*w, *snap, p_dot):
            subs[sym] = s.scalar()
        subs[p] = s.scalar(True)
        subs[m] = s.scalar(True)
        return subs

    return sample


def position_feedback(K, e_3, e_2, e_1, e_0) -> sp.Expr:
    """The Snap position law as printed, one axis: -K_1 e_3 - K_2 e_2 - K_3 e_1 - K_4 e_0.

    e_k is the k-th derivative of the position error r - r_T.  The derived law adds the
    reference's snap (see :func:`_law_checks`); the generated controller
    (``derivations/control_laws.py``) is checked against this expression.
    """
    return -K[0] * e_3 - K[1] * e_2 - K[2] * e_1 - K[3] * e_0


def yaw_feedback(K_5, K_6, e_rate, e_angle) -> sp.Expr:
    """The Snap yaw law as printed: -K_5 (psi_dot - psi_dot_T) - K_6 (psi - psi_T)."""
    return -K_5 * e_rate - K_6 * e_angle


def _law_checks() -> list[Check]:
    """The printed Snap position and yaw laws against their intended error dynamics."""
    t = sp.Symbol("t", real=True)
    K = sp.symbols("K_1:7", positive=True)
    e = sp.Function("e")(t)  # position error component, e = r - r_T
    rT = sp.Function("r_T")(t)
    r = e + rT
    printed = position_feedback(
        K[:4], r.diff(t, 3) - rT.diff(t, 3), r.diff(t, 2) - rT.diff(t, 2), r.diff(t) - rT.diff(t), r - rT
    )
    # exact snap tracking: r'''' = r''''_des  =>  residual of the homogeneous error ODE
    homogeneous = e.diff(t, 4) + K[0] * e.diff(t, 3) + K[1] * e.diff(t, 2) + K[2] * e.diff(t) + K[3] * e
    residual = sp.simplify((printed - r.diff(t, 4)) + homogeneous)
    corrected = printed + rT.diff(t, 4)
    residual_c = sp.simplify((corrected - r.diff(t, 4)) + homogeneous)
    psi_e = sp.Function("e_psi")(t)
    psiT = sp.Function("psi_T")(t)
    psi = psi_e + psiT
    printed_y = yaw_feedback(K[4], K[5], psi.diff(t) - psiT.diff(t), psi - psiT)
    hom_y = psi_e.diff(t, 2) + K[4] * psi_e.diff(t) + K[5] * psi_e
    res_y = sp.simplify((printed_y - psi.diff(t, 2)) + hom_y)
    res_yc = sp.simplify((printed_y + psiT.diff(t, 2) - psi.diff(t, 2)) + hom_y)
    return [
        Check(
            label="Snap position controller, r''''_des",
            paper_latex=(
                r"\ddddot{\boldsymbol{r}}_{des} = -\boldsymbol{K}_1(\dddot{\boldsymbol{r}}-\dddot{\boldsymbol{r}}_T)"
                r" - \boldsymbol{K}_2(\ddot{\boldsymbol{r}}-\ddot{\boldsymbol{r}}_T) - \boldsymbol{K}_3(\dot{\boldsymbol{r}}-\dot{\boldsymbol{r}}_T)"
                r" - \boldsymbol{K}_4(\boldsymbol{r}-\boldsymbol{r}_T)"
            ),
            derived_latex=(
                r"\ddddot{\boldsymbol{r}}_{des} = \ddddot{\boldsymbol{r}}_T -\boldsymbol{K}_1(\dddot{\boldsymbol{r}}-\dddot{\boldsymbol{r}}_T)"
                r" - \boldsymbol{K}_2(\ddot{\boldsymbol{r}}-\ddot{\boldsymbol{r}}_T) - \boldsymbol{K}_3(\dot{\boldsymbol{r}}-\dot{\boldsymbol{r}}_T)"
                r" - \boldsymbol{K}_4(\boldsymbol{r}-\boldsymbol{r}_T)"
            ),
            verdict="agrees" if residual == 0 else "differs",
            finding=(
                "Omitted feedforward: with the printed law the error obeys "
                "e'''' + K_1 e''' + K_2 e'' + K_3 e' + K_4 e = "
                + ("-r''''_T" if residual == -rT.diff(t, 4) else str(residual))
                + ", so the placed poles only govern the error if the reference's own snap "
                "is added.  The corrected law makes the right side 0."
            ),
            code_uses="corrected (SnapLaw.snap_feedforward=True) by default; printed in the `paper` variant",
            evidence=f"symbolic error dynamics: residual printed = {residual}, corrected = {residual_c}",
        ),
        Check(
            label="Snap yaw controller, psi''_des",
            paper_latex=r"\ddot{\psi}_{des} = -K_5(\dot\psi-\dot\psi_T) - K_6(\psi-\psi_T)",
            derived_latex=r"\ddot{\psi}_{des} = \ddot\psi_T - K_5(\dot\psi-\dot\psi_T) - K_6(\psi-\psi_T)",
            verdict="agrees" if res_y == 0 else "differs",
            finding=(
                "Omitted feedforward: the printed law gives e_psi'' + K_5 e_psi' + K_6 e_psi = "
                + ("-psi''_T" if res_y == -psiT.diff(t, 2) else str(res_y))
                + ".  The yaw error psi - psi_T must also be wrapped to "
                "(-pi, pi] (the paper is silent)."
            ),
            code_uses="corrected (SnapLaw.yaw_feedforward=True) by default; printed in the `paper` variant",
            evidence=f"symbolic error dynamics: residual printed = {res_y}, corrected = {res_yc}",
        ),
    ]


def _checks() -> list[Check]:
    sol = solve_snap_map()
    sample = _sampler(41)
    pdd, ai, aj = paper_proj2()
    ok_p, ev_p = compare(sol[p_ddot], pdd, sample)
    ok_i, ev_i = compare(sol[alpha[0]], ai, sample)
    ok_j, ev_j = compare(sol[alpha[1]], aj, sample)
    # the solution reproduces the desired snap through the translational chain
    r2, r3, r4 = translational.chain()
    r4_sol = r4.xreplace({p_ddot: sol[p_ddot], alpha[0]: sol[alpha[0]], alpha[1]: sol[alpha[1]]})
    require(compare(r4_sol, snap, sample), "snap map inverts the chain")
    latex_p = r"\hat{\boldsymbol{h}}_p = m\ddddot{\boldsymbol{r}} - p\,\boldsymbol{\omega}\times(\boldsymbol{\omega}\times\hat{\boldsymbol{k}}_B) - 2\dot p\,\boldsymbol{\omega}\times\hat{\boldsymbol{k}}_B,\quad \ddot p = \hat{\boldsymbol{h}}_p\cdot\hat{\boldsymbol{k}}_B"
    latex_a = r"\hat{\boldsymbol{h}}_\alpha = \frac{\hat{\boldsymbol{h}}_p - \ddot p\hat{\boldsymbol{k}}_B}{p},\quad \alpha_i = -\hat{\boldsymbol{h}}_\alpha\cdot\hat{\boldsymbol{j}}_B,\quad \alpha_j = \hat{\boldsymbol{h}}_\alpha\cdot\hat{\boldsymbol{i}}_B"
    checks = [
        Check(
            label="eq. (proj_2), p''",
            paper_latex=latex_p,
            derived_latex=r"\ddot p = " + sp.latex(sol[p_ddot]),
            verdict="agrees" if ok_p else "differs",
            finding=(
                "Derived in body axes (b = m R^T s): p'' = b_z + p (w_x^2 + w_y^2).  The "
                "vectors h_p, h_alpha are not unit vectors despite the hats."
            ),
            code_uses="derived (equal)",
            evidence=ev_p,
        ),
        Check(
            label="eq. (proj_2), alpha_i, alpha_j",
            paper_latex=latex_a,
            derived_latex=r"\alpha_x = " + sp.latex(sol[alpha[0]]) + r",\quad \alpha_y = " + sp.latex(sol[alpha[1]]),
            verdict="agrees" if (ok_i and ok_j) else "differs",
            finding="Body-axis components of alpha x k_B = h_alpha.",
            code_uses="derived (equal)",
            evidence=f"alpha_x: {ev_i}; alpha_y: {ev_j}",
        ),
    ]
    checks.extend(_law_checks())
    return checks


def kernels() -> list[Kernel]:
    sol = solve_snap_map()
    al = sp.Matrix([sol[alpha[0]], sol[alpha[1]], sol[alpha[2]]])
    J = sp.diag(J_x, J_y, J_z)
    tau = J * al + w.cross(J * w)
    R_in = [Arg(R[i, j], f"R[{i},{j}], rotation body->world [-]") for i in range(3) for j in range(3)]
    w_in = [Arg(w[i], f"angular velocity, body axis {a} [rad/s]") for i, a in enumerate("xyz")]
    k = Kernel(
        name="snap_map",
        summary="Eq. (proj_2): thrust second derivative, angular acceleration and body torque for a desired snap and yaw acceleration.",
        notes=(
            "Singular where p = 0 or den_alpha_k = (k x h) . j_B = 0; the caller checks both.  "
            "(c_psi, s_psi, psi_dot) describe the heading the constraint is written for: the "
            "vehicle's own in the Snap controller, the reference's in the flat-output map."
        ),
        inputs=[
            *[Arg(snap[i], f"desired snap, world {a} [m/s^4]") for i, a in enumerate("xyz")],
            Arg(psi_ddot, "desired yaw acceleration [rad/s^2]"),
            Arg(p, "collective thrust [N]"),
            Arg(p_dot, "thrust rate [N/s]"),
            *R_in,
            *w_in,
            Arg(c_psi, "cos(psi) of the heading [-]"),
            Arg(s_psi, "sin(psi) of the heading [-]"),
            Arg(psi_dot, "yaw rate [rad/s]"),
            Arg(m, "mass [kg]"),
            Arg(J_x, "inertia about i_B [kg m^2]"),
            Arg(J_y, "inertia about j_B [kg m^2]"),
            Arg(J_z, "inertia about k_B [kg m^2]"),
        ],
        outputs=[
            Out("p_ddot", sol[p_ddot], "thrust second derivative [N/s^2]"),
            *[Out(f"alpha_{a}", al[i], f"angular acceleration, body {a} [rad/s^2]") for i, a in enumerate("xyz")],
            *[Out(f"tau_{a}", tau[i], f"torque, body {a} [N m]") for i, a in enumerate("xyz")],
            Out("den_alpha_k", heading.alpha_z_denominator(), "(k x h) . j_B, denominator of eq. (al_k) [-]"),
        ],
        functions=(),
    )
    return [k]


def generate(out_dir: Path) -> TopicResult:
    source = render_module(
        TITLE,
        SOURCE,
        "The snap map of eq. (proj_2): from a desired snap and yaw acceleration to the thrust "
        "second derivative, body angular acceleration (alpha_z from eq. al_k) and body torque "
        "(eq. rotational in body axes).",
        kernels(),
    )
    result = TopicResult(topic=TITLE, module=SOURCE)
    result.files.append(write_module(out_dir, "snap_map.py", source))
    result.checks.extend(_checks())
    result.summary = (
        "p'', alpha solved from m r'''' = R f_2; the printed laws omit the reference's snap and yaw acceleration."
    )
    return result
