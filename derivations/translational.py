"""Topic 1: the translational flatness chain.

From m r'' = p k_B - m g k and R' = R hat(omega) derive r''' and r'''' in terms of
(p, p', p'', omega, alpha, R) by exact differentiation, and check the paper's printed
r'' and r''' (Snap position controller, section "Snap position controller").

Body-frame form used by the other topics: with k_B = R e_3,

    m r''  + m g k = R (p e_3)
    m r''' = R f_1,  f_1 = p' e_3 + p (w x e_3)
    m r''''= R f_2,  f_2 = p'' e_3 + 2 p' (w x e_3) + p (alpha x e_3 + w x (w x e_3))

Generates ``flatctl/_generated/translational.py``.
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

TITLE = "Translational flatness chain"
SOURCE = "derivations/translational.py"

R = rotation_symbols()
w = body_rates("w")
alpha = body_rates("alpha")
p = sp.Symbol("p", real=True)
p_dot, p_ddot = sp.symbols("p_dot p_ddot", real=True)
m, g = sp.symbols("m g", positive=True)
E3 = sp.Matrix([0, 0, 1])

RULES = rotation_rules(R, w) | {w[i]: alpha[i] for i in range(3)} | {p: p_dot, p_dot: p_ddot}


def chain() -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """(r'', r''', r'''') in world axes by exact chain-rule differentiation."""
    r2 = (p * R[:, 2] - m * g * E3) / m
    r3 = time_derivative(r2, RULES)
    r4 = time_derivative(r3, RULES)
    return r2, sp.expand(r3), sp.expand(r4)


def body_forms() -> tuple[sp.Matrix, sp.Matrix]:
    """(f_1, f_2): m r''' = R f_1 and m r'''' = R f_2 (body-axis vectors)."""
    f1 = p_dot * E3 + p * w.cross(E3)
    f2 = p_ddot * E3 + 2 * p_dot * w.cross(E3) + p * (alpha.cross(E3) + w.cross(w.cross(E3)))
    return f1, f2


def printed_jerk() -> sp.Matrix:
    """The paper's printed r''' = (p' k_B - p (omega x k_B)) / m (world vectors)."""
    k_B = R[:, 2]
    omega_w = R * w
    return (p_dot * k_B - p * omega_w.cross(k_B)) / m


def _sampler(seed: int):
    s = RationalSampler(seed)

    def sample(_k: int) -> dict:
        Rs = s.rotation()
        subs = {R[i, j]: Rs[i, j] for i in range(3) for j in range(3)}
        for sym in (*w, *alpha, p_dot, p_ddot):
            subs[sym] = s.scalar()
        subs[p] = s.scalar(True)
        subs[m] = s.scalar(True)
        subs[g] = s.scalar(True)
        return subs

    return sample


def _checks() -> list[Check]:
    r2, r3, r4 = chain()
    f1, f2 = body_forms()
    sample = _sampler(21)
    require(compare(m * r3, R * f1, sample), "m r''' = R f_1")
    require(compare(m * r4, R * f2, sample), "m r'''' = R f_2")
    k_B = R[:, 2]
    omega_w = R * w
    checks = []
    paper_r2 = (p * k_B - m * g * E3) / m
    ok, ev = compare(r2, paper_r2, sample)
    checks.append(
        Check(
            label="Snap position controller, r''",
            paper_latex=r"\ddot{\boldsymbol{r}} = \frac{p\hat{\boldsymbol{k}}_B - mg\hat{\boldsymbol{k}}}{m}",
            derived_latex=r"\ddot{\boldsymbol{r}} = \frac{p\hat{\boldsymbol{k}}_B - mg\hat{\boldsymbol{k}}}{m}",
            verdict="agrees" if ok else "differs",
            finding="Eq. (translation) divided by m.",
            code_uses="derived (same)",
            evidence=ev,
        )
    )
    derived_vec = (p_dot * k_B + p * omega_w.cross(k_B)) / m
    require(compare(r3, derived_vec, sample), "r''' vector form")
    ok, ev = compare(r3, printed_jerk(), sample)
    # the discrepancy is exactly twice the rotational term:
    require(compare(r3 - printed_jerk(), 2 * p * omega_w.cross(k_B) / m, sample), "jerk sign discrepancy")
    checks.append(
        Check(
            label="Snap position controller, r'''",
            paper_latex=r"\dddot{\boldsymbol{r}} = \frac{\dot{p}\hat{\boldsymbol{k}}_B - p(\boldsymbol{\omega}\times\hat{\boldsymbol{k}}_B)}{m}",
            derived_latex=r"\dddot{\boldsymbol{r}} = \frac{\dot{p}\hat{\boldsymbol{k}}_B + p(\boldsymbol{\omega}\times\hat{\boldsymbol{k}}_B)}{m}",
            verdict="agrees" if ok else "differs",
            finding=(
                "Sign error: since k_B' = omega x k_B, the rotational term enters with +.  "
                "The printed minus flips the lateral jerk the Snap controller feeds back "
                "(derived minus printed = 2 p (omega x k_B)/m), which makes the "
                "linearized lateral error dynamics s^4 - K_1 s^3 + K_2 s^2 + K_3 s + K_4: "
                "unstable for any positive K_1.  The paper's own eq. (proj_1) (h_omega) "
                "uses the correct sign."
            ),
            code_uses=(
                "derived sign in the corrected Snap (default); the printed sign only in "
                "SnapLaw(jerk_sign_as_printed=True), which the `paper` variant selects"
            ),
            evidence=ev + "; the difference equals 2 p (omega x k_B)/m exactly at the same points",
        )
    )
    derived4 = (
        p_ddot * k_B + 2 * p_dot * omega_w.cross(k_B) + p * ((R * alpha).cross(k_B) + omega_w.cross(omega_w.cross(k_B)))
    ) / m
    ok, ev = compare(r4, derived4, sample)
    require((ok, ev), "r'''' vector form")
    checks.append(
        Check(
            label="r'''' (used by eq. (proj_2))",
            paper_latex=r"\text{(not printed; implied by } \hat{\boldsymbol{h}}_p\text{ of eq. (proj\_2))}",
            derived_latex=(
                r"m\ddddot{\boldsymbol{r}} = \ddot{p}\hat{\boldsymbol{k}}_B + 2\dot{p}\,\boldsymbol{\omega}\times\hat{\boldsymbol{k}}_B"
                r" + p\left(\boldsymbol{\alpha}\times\hat{\boldsymbol{k}}_B + \boldsymbol{\omega}\times(\boldsymbol{\omega}\times\hat{\boldsymbol{k}}_B)\right)"
            ),
            verdict="agrees",
            finding="Second derivative of eq. (translation); consistent with h_p of eq. (proj_2).",
            code_uses="derived",
            evidence=ev,
        )
    )
    return checks


def kernels() -> list[Kernel]:
    r2, r3, r4 = chain()
    f1, _ = body_forms()
    R_in = [Arg(R[i, j], f"R[{i},{j}], rotation body->world [-]") for i in range(3) for j in range(3)]
    w_in = [Arg(w[i], f"angular velocity, body axis {a} [rad/s]") for i, a in enumerate("xyz")]
    al_in = [Arg(alpha[i], f"angular acceleration, body axis {a} [rad/s^2]") for i, a in enumerate("xyz")]
    mg = [Arg(m, "mass [kg]"), Arg(g, "gravitational acceleration [m/s^2]")]
    acc_jerk = Kernel(
        name="acceleration_jerk",
        summary="r'' and r''' of the vehicle from thrust p, its rate p', R and body rates (derived signs).",
        notes="Used by the Snap controller, with p and p' from its memory.",
        inputs=[Arg(p, "collective thrust [N]"), Arg(p_dot, "thrust rate [N/s]"), *R_in, *w_in, *mg],
        outputs=[
            *[Out(f"r_ddot_{a}", r2[i], f"acceleration, world {a} [m/s^2]") for i, a in enumerate("xyz")],
            *[Out(f"r_dddot_{a}", (R * f1 / m)[i], f"jerk, world {a} [m/s^3]") for i, a in enumerate("xyz")],
        ],
        functions=(),
    )
    pj = printed_jerk()
    acc_jerk_printed = Kernel(
        name="acceleration_jerk_as_printed",
        summary="r'' and r''' with the paper's printed sign of the p (omega x k_B) term (wrong; see report).",
        notes="Only for the Snap controller's `paper` variant, which reproduces the law exactly as printed.",
        inputs=[Arg(p, "collective thrust [N]"), Arg(p_dot, "thrust rate [N/s]"), *R_in, *w_in, *mg],
        outputs=[
            *[Out(f"r_ddot_{a}", r2[i], f"acceleration, world {a} [m/s^2]") for i, a in enumerate("xyz")],
            *[Out(f"r_dddot_{a}", sp.expand(pj[i]), f"printed jerk, world {a} [m/s^3]") for i, a in enumerate("xyz")],
        ],
        functions=(),
    )
    full = Kernel(
        name="translational_chain",
        summary="r'', r''' and r'''' (world axes) from (p, p', p'', R, omega_B, alpha_B).",
        inputs=[
            Arg(p, "collective thrust [N]"),
            Arg(p_dot, "thrust rate [N/s]"),
            Arg(p_ddot, "thrust second derivative [N/s^2]"),
            *R_in,
            *w_in,
            *al_in,
            *mg,
        ],
        outputs=[
            *[Out(f"r_ddot_{a}", r2[i], f"acceleration, world {a} [m/s^2]") for i, a in enumerate("xyz")],
            *[Out(f"r_dddot_{a}", r3[i], f"jerk, world {a} [m/s^3]") for i, a in enumerate("xyz")],
            *[Out(f"r_ddddot_{a}", r4[i], f"snap, world {a} [m/s^4]") for i, a in enumerate("xyz")],
        ],
        functions=(),
    )
    return [acc_jerk, acc_jerk_printed, full]


def generate(out_dir: Path) -> TopicResult:
    source = render_module(
        TITLE,
        SOURCE,
        "Acceleration, jerk and snap of the quadcopter's centre of mass from thrust, its "
        "derivatives, attitude and body rates (differentiation of eq. translation with "
        "R' = R hat(w)).  acceleration_jerk_as_printed keeps the paper's sign error for the "
        "`paper` variant of the Snap controller.",
        kernels(),
    )
    result = TopicResult(topic=TITLE, module=SOURCE)
    result.files.append(write_module(out_dir, "translational.py", source))
    result.checks.extend(_checks())
    result.summary = "r''' and r'''' by exact differentiation; the paper's r''' has a sign error."
    return result
