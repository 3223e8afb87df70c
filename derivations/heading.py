"""Topic 3: heading kinematics.

The heading vector h = cos(psi) i + sin(psi) j satisfies the constraint
c = (k x h) . i_B = 0 (eq. heading_constraint_1).  Differentiating c along the motion
(R' = R hat(w), psi' = psi_dot, ...):

* c' = 0 gives psi_dot from the body rates (Snap yaw controller) or, solved the other
  way, omega_z from psi_dot (eq. om_k of the flat-output map);
* c'' = 0 gives alpha_z from psi_ddot (eq. al_k of the snap map).

Everything stays rational by carrying cos(psi) and sin(psi) as symbols with
(cos psi)' = -sin(psi) psi_dot.  Generates ``flatctl/_generated/heading.py``.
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
    require,
    rotation_rules,
    rotation_symbols,
    time_derivative,
)

TITLE = "Heading kinematics"
SOURCE = "derivations/heading.py"

R = rotation_symbols()
w = body_rates("w")
alpha = body_rates("alpha")
c_psi, s_psi = sp.symbols("c_psi s_psi", real=True)
psi_dot, psi_ddot = sp.symbols("psi_dot psi_ddot", real=True)

H = sp.Matrix([c_psi, s_psi, 0])  # heading vector h
KP = sp.Matrix([-s_psi, c_psi, 0])  # k' = k x h
RULES = (
    rotation_rules(R, w)
    | {w[i]: alpha[i] for i in range(3)}
    | {c_psi: -s_psi * psi_dot, s_psi: c_psi * psi_dot, psi_dot: psi_ddot}
)


def constraint() -> sp.Expr:
    """c = (k x h) . i_B."""
    return (KP.T * R[:, 0])[0]


def first_derivative() -> sp.Expr:
    return sp.expand(time_derivative(constraint(), RULES))


def second_derivative() -> sp.Expr:
    return sp.expand(time_derivative(first_derivative(), RULES))


def psi_dot_solution() -> sp.Expr:
    """psi_dot from c' = 0 (in terms of R, w, cos psi, sin psi)."""
    (sol,) = sp.solve(first_derivative(), psi_dot)
    return sol


def omega_z_solution() -> sp.Expr:
    """omega_z from c' = 0 (in terms of R, w_y, psi_dot, cos psi, sin psi)."""
    (sol,) = sp.solve(first_derivative(), w[2])
    return sol


def alpha_z_solution() -> sp.Expr:
    """alpha_z from c'' = 0."""
    (sol,) = sp.solve(second_derivative(), alpha[2])
    return sol


def alpha_z_denominator() -> sp.Expr:
    """k' . j_B, the denominator of eq. (al_k) (zero: singular)."""
    return (KP.T * R[:, 1])[0]


# ---- the paper's printed forms (world vectors; omega, alpha as body components) ----


def _world(v: sp.Matrix) -> sp.Matrix:
    return R * v


def paper_psi_dot() -> sp.Expr:
    j_B, k_B, i_B = R[:, 1], R[:, 2], R[:, 0]
    return (w[2] * (KP.T * j_B)[0] - w[1] * (KP.T * k_B)[0]) / (H.T * i_B)[0]


def paper_omega_z() -> sp.Expr:
    j_B, k_B, i_B = R[:, 1], R[:, 2], R[:, 0]
    return (w[1] * (KP.T * k_B)[0] + psi_dot * (H.T * i_B)[0]) / (KP.T * j_B)[0]


def paper_alpha_z() -> sp.Expr:
    i_B, j_B, k_B = R[:, 0], R[:, 1], R[:, 2]
    om = _world(w)
    V = ((psi_ddot * H + psi_dot**2 * KP).T * i_B)[0] + 2 * psi_dot * (H.T * om.cross(i_B))[0]
    num = V + alpha[1] * (KP.T * k_B)[0] - (KP.T * om.cross(om.cross(i_B)))[0]
    return num / (KP.T * j_B)[0]


def constrained_sampler(seed: int, with_rates: bool = True):
    """Points with R on SO(3) and (k x h) . i_B = 0 exactly (rational heading)."""
    s = RationalSampler(seed)

    def sample(_k: int) -> dict:
        Rs, cp, sn = s.rotation_with_heading()
        subs = {R[i, j]: Rs[i, j] for i in range(3) for j in range(3)}
        subs.update({c_psi: cp, s_psi: sn})
        for sym in (*w, *alpha, psi_dot, psi_ddot):
            subs[sym] = s.scalar()
        return subs

    return sample


def _checks() -> list[Check]:
    sample = constrained_sampler(31)
    checks: list[Check] = []
    # heading definition and the two properties, with h computed from R
    n = sp.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2)
    h_R = sp.Matrix([R[0, 0] / n, R[1, 0] / n, 0])
    c1 = sp.simplify((sp.Matrix([-h_R[1], h_R[0], 0]).T * R[:, 0])[0])
    c2 = sp.simplify((h_R.T * R[:, 0])[0] - n)
    checks.append(
        Check(
            label="eqs. (heading_def), (heading_constraint_1), (heading_constraint_2)",
            paper_latex=(
                r"\hat{\boldsymbol{h}} = \frac{(\hat{\boldsymbol{i}}_B\cdot\hat{\boldsymbol{i}})\hat{\boldsymbol{i}} + (\hat{\boldsymbol{i}}_B\cdot\hat{\boldsymbol{j}})\hat{\boldsymbol{j}}}{\|\cdot\|},\quad"
                r"(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}})\cdot\hat{\boldsymbol{i}}_B = 0,\quad \hat{\boldsymbol{h}}\cdot\hat{\boldsymbol{i}}_B > 0"
            ),
            derived_latex=r"(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}})\cdot\hat{\boldsymbol{i}}_B \equiv "
            + sp.latex(c1)
            + r",\quad \hat{\boldsymbol{h}}\cdot\hat{\boldsymbol{i}}_B = \sqrt{R_{00}^2 + R_{10}^2} > 0",
            verdict="agrees" if (c1 == 0 and c2 == 0) else "differs",
            finding="Both properties hold wherever i_B is not vertical (the stated singularity).",
            code_uses="derived (same)",
            evidence="symbolic simplification with h computed from R",
        )
    )
    atan_value = sp.atan2(sp.sin(-sp.pi), sp.cos(-sp.pi))
    checks.append(
        Check(
            label="eq. (atan), property of atan2",
            paper_latex=r"\operatorname{atan2}(A\sin\theta, A\cos\theta) = \theta,\ \forall\theta\in[-\pi,\pi]",
            derived_latex=r"\operatorname{atan2}(A\sin\theta, A\cos\theta) = \theta,\ \forall\theta\in(-\pi,\pi]",
            verdict="agrees" if atan_value == -sp.pi else "differs",
            finding=(
                f"Typo in the range: at theta = -pi the left side is atan2(0, -A) = {atan_value}, "
                "so the interval is half open.  flatctl wraps yaw and yaw errors to (-pi, pi]."
            ),
            code_uses="(-pi, pi]",
            evidence=f"sympy: atan2(sin(-pi), cos(-pi)) = {atan_value}",
        )
    )
    ok, ev = compare(psi_dot_solution(), paper_psi_dot(), sample)
    checks.append(
        Check(
            label="Snap yaw controller, psi_dot",
            paper_latex=(
                r"\dot{\psi} = \frac{\omega_k(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}})\cdot\hat{\boldsymbol{j}}_B"
                r" - \omega_j(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}})\cdot\hat{\boldsymbol{k}}_B}{\hat{\boldsymbol{h}}\cdot\hat{\boldsymbol{i}}_B}"
            ),
            derived_latex=r"\dot\psi = " + sp.latex(sp.factor(psi_dot_solution())),
            verdict="agrees" if ok else "differs",
            finding="From d/dt[(k x h) . i_B] = 0 with i_B' = omega x i_B = omega_z j_B - omega_y k_B.",
            code_uses="derived (same)",
            evidence=ev,
        )
    )
    ok, ev = compare(omega_z_solution(), paper_omega_z(), sample)
    checks.append(
        Check(
            label="eq. (om_k), omega_{k,T}",
            paper_latex=(
                r"\omega_{k,T} = \frac{\omega_{j,T}(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}}_T)\cdot\hat{\boldsymbol{k}}_{B,T}"
                r" + \dot{\psi}_T\hat{\boldsymbol{h}}_T\cdot\hat{\boldsymbol{i}}_{B,T}}{(\hat{\boldsymbol{k}}\times\hat{\boldsymbol{h}}_T)\cdot\hat{\boldsymbol{j}}_{B,T}}"
            ),
            derived_latex=r"\omega_z = " + sp.latex(sp.factor(omega_z_solution())),
            verdict="agrees" if ok else "differs",
            finding="The same first-derivative constraint solved for omega_z.",
            code_uses="derived (same)",
            evidence=ev,
        )
    )
    ok, ev = compare(alpha_z_solution(), paper_alpha_z(), sample)
    checks.append(
        Check(
            label="eq. (al_k), alpha_k (with V)",
            paper_latex=(
                r"V = (\ddot\psi\hat{\boldsymbol{h}} + \dot\psi^2\hat{\boldsymbol{k}}')\cdot\hat{\boldsymbol{i}}_B"
                r" + 2\dot\psi\hat{\boldsymbol{h}}\cdot(\boldsymbol{\omega}\times\hat{\boldsymbol{i}}_B)),\quad"
                r"\alpha_k = \frac{V + \alpha_j\hat{\boldsymbol{k}}'\cdot\hat{\boldsymbol{k}}_B"
                r" - \hat{\boldsymbol{k}}'\cdot(\boldsymbol{\omega}\times(\boldsymbol{\omega}\times\hat{\boldsymbol{i}}_B))}{\hat{\boldsymbol{k}}'\cdot\hat{\boldsymbol{j}}_B}"
            ),
            derived_latex=r"\alpha_z = \frac{"
            + sp.latex(sp.numer(sp.together(alpha_z_solution())))
            + "}{"
            + sp.latex(sp.denom(sp.together(alpha_z_solution())))
            + "}",
            verdict="agrees" if ok else "differs",
            finding=("Agrees on the constraint (k x h) . i_B = 0 (the term psi_dot^2 k' . i_B of V vanishes there)."),
            code_uses="derived (equal on the constraint)",
            evidence=ev + " on the constraint manifold",
        )
    )
    checks.append(_parenthesis_check())
    return checks


# eq. (al_k)'s V exactly as printed in the paper's LaTeX source
PRINTED_V = (
    r"V = \left(\ddot{\psi}\vu{h}+\dot{\psi}^2\vu{k'}\right) . \vu{i}_B + "
    r"2\dot{\psi}\vu{h} . \left(\boldsymbol{\omega} \times \vu{i}_B\right))"
)


def _parenthesis_check() -> Check:
    opened = PRINTED_V.count("(")
    closed = PRINTED_V.count(")")
    return Check(
        label="eq. (al_k), parentheses of V",
        paper_latex=PRINTED_V.replace("\\vu", "\\hat"),
        derived_latex=r"V = (\ddot\psi\hat{\boldsymbol{h}}+\dot\psi^2\hat{\boldsymbol{k}}')\cdot\hat{\boldsymbol{i}}_B + 2\dot\psi\hat{\boldsymbol{h}}\cdot(\boldsymbol{\omega}\times\hat{\boldsymbol{i}}_B)",
        verdict="agrees" if opened == closed else "differs",
        finding=f"Typo: the printed V opens {opened} and closes {closed} parentheses; the derivation fixes the grouping above.",
        code_uses="derived grouping",
        evidence="parenthesis count of the printed LaTeX",
    )


def kernels() -> list[Kernel]:
    n = sp.Symbol("n_h", positive=True)
    sub = {c_psi: R[0, 0] / n, s_psi: R[1, 0] / n}
    psi_dot_R = sp.simplify(psi_dot_solution().xreplace(sub).xreplace({n: sp.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2)}))
    n_expr = sp.sqrt(R[0, 0] ** 2 + R[1, 0] ** 2)
    R_in = [Arg(R[i, j], f"R[{i},{j}], rotation body->world [-]") for i in range(3) for j in range(3)]
    w_in = [Arg(w[i], f"angular velocity, body axis {a} [rad/s]") for i, a in enumerate("xyz")]
    yaw = Kernel(
        name="yaw_and_rate",
        summary="Yaw psi = atan2(i_B . j, i_B . i) (eq. atan), heading h and psi_dot (Snap yaw controller).",
        notes="n_h = |horizontal projection of i_B| is zero where the heading is undefined (i_B vertical).",
        inputs=[*R_in, *w_in],
        outputs=[
            Out("psi", sp.atan2(R[1, 0], R[0, 0]), "yaw in (-pi, pi] [rad]"),
            Out("psi_dot", psi_dot_R, "yaw rate [rad/s]"),
            Out("c_psi", R[0, 0] / n_expr, "cos(psi) = h . i [-]"),
            Out("s_psi", R[1, 0] / n_expr, "sin(psi) = h . j [-]"),
            Out("n_h", n_expr, "norm of the horizontal projection of i_B [-]"),
        ],
        functions=("sqrt", "atan2"),
    )
    heading_vec = Kernel(
        name="heading_vector",
        summary="Heading vector h = (cos psi, sin psi, 0) of eq. (heading_def) and yaw psi of eq. (atan).",
        notes="Only i_B's horizontal components R[0,0], R[1,0] enter; n_h = 0 where the heading is undefined.",
        inputs=[R_in[0], R_in[3]],
        outputs=[
            Out("c_psi", R[0, 0] / n_expr, "h . i = cos(psi) [-]"),
            Out("s_psi", R[1, 0] / n_expr, "h . j = sin(psi) [-]"),
            Out("psi", sp.atan2(R[1, 0], R[0, 0]), "yaw in (-pi, pi] [rad]"),
            Out("n_h", n_expr, "norm of the horizontal projection of i_B [-]"),
        ],
        functions=("sqrt", "atan2"),
    )
    return [heading_vec, yaw]


def generate(out_dir: Path) -> TopicResult:
    solved = first_derivative().xreplace({psi_dot: psi_dot_solution()})
    require(compare(solved, sp.Integer(0), constrained_sampler(5)), "psi_dot solves c' = 0")
    source = render_module(
        TITLE,
        SOURCE,
        "Yaw, heading vector and yaw rate of the vehicle from its rotation matrix and body "
        "rates (eq. atan and the first time derivative of eq. heading_constraint_1).",
        kernels(),
    )
    result = TopicResult(topic=TITLE, module=SOURCE)
    result.files.append(write_module(out_dir, "heading.py", source))
    result.checks.extend(_checks())
    result.summary = "psi_dot, omega_z and alpha_z from the heading constraint and its derivatives."
    return result
