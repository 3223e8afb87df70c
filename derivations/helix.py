"""Topic 5: the helix reference and the sigma time scaling (section "Simulation Results").

r_w(t) = [R cos(w sigma_T(t)), R sin(w sigma_T(t)), c sigma_T(t)], sigma_T(t) = T sigma(t/T),
sigma(s) = -20 s^7 + 70 s^6 - 84 s^5 + 35 s^4  (eq. sigma).

Checks the properties the paper states for sigma and generates the analytic
derivatives of the helix up to snap (``flatctl/_generated/helix.py``).
"""

from __future__ import annotations

from pathlib import Path

import sympy as sp

from .codegen import Arg, Kernel, Out, render_module, write_module
from .core import Check, TopicResult

TITLE = "Helix reference and time scaling"
SOURCE = "derivations/helix.py"

t = sp.Symbol("t", real=True)
T = sp.Symbol("T", positive=True)
omega = sp.Symbol("omega", real=True)
radius = sp.Symbol("radius", positive=True)
climb = sp.Symbol("climb_rate", real=True)
s = sp.Symbol("s", real=True)

SIGMA = -20 * s**7 + 70 * s**6 - 84 * s**5 + 35 * s**4


def sigma_T() -> sp.Expr:
    return T * SIGMA.subs(s, t / T)


def _checks() -> list[Check]:
    d = [sp.diff(SIGMA, s, k) for k in range(4)]
    ends = {k: (d[k].subs(s, 0), d[k].subs(s, 1)) for k in range(4)}
    ok = ends[0] == (0, 1) and all(ends[k] == (0, 0) for k in (1, 2, 3))
    monotone = sp.factor(d[1])
    peak = sp.diff(SIGMA, s).subs(s, sp.Rational(1, 2))
    checks = [
        Check(
            label="eq. (sigma), boundary conditions",
            paper_latex=r"\sigma(t) = -20t^7 + 70t^6 - 84t^5 + 35t^4,\ \text{zero initial and final velocity, acceleration, jerk}",
            derived_latex=(
                r"\sigma(0)=0,\ \sigma(1)=1,\ \sigma^{(k)}(0)=\sigma^{(k)}(1)=0\ (k=1,2,3),\quad \sigma'(s) = "
                + sp.latex(monotone)
            ),
            verdict="agrees" if ok else "differs",
            finding=(
                "sigma is the degree-7 smoothstep; sigma' >= 0 on [0, 1], so sigma_T is monotone. "
                f"The paper's 'vertical velocity of 0.1 m/s' is the mean: z' = 0.1 sigma'(t/T) peaks at "
                f"0.1 x {peak} = {float(0.1 * peak):.4f} m/s at t = T/2."
            ),
            code_uses="as printed; sigma_T(t) = T for t > T (the reference rests at its end)",
            evidence=f"exact: sigma^(k)(0), sigma^(k)(1) = {ends}",
        )
    ]
    return checks


def kernels() -> list[Kernel]:
    sig = sigma_T()
    theta = omega * sig
    r = sp.Matrix([radius * sp.cos(theta), radius * sp.sin(theta), climb * sig])
    outs = []
    names = ["r", "r_dot", "r_ddot", "r_dddot", "r_ddddot"]
    units = ["m", "m/s", "m/s^2", "m/s^3", "m/s^4"]
    for k in range(5):
        dk = r.diff(t, k) if k else r
        for i, a in enumerate("xyz"):
            outs.append(Out(f"{names[k]}_{a}", dk[i], f"d^{k}/dt^{k} of the helix, world {a} [{units[k]}]"))
    for k, (name, unit) in enumerate([("theta", "rad"), ("theta_dot", "rad/s"), ("theta_ddot", "rad/s^2")]):
        outs.append(
            Out(name, sp.diff(theta, t, k) if k else theta, f"d^{k}/dt^{k} of the helix angle w sigma_T [{unit}]")
        )
    k = Kernel(
        name="helix",
        summary="Helix r_w(t) of the paper and its derivatives up to snap, for 0 <= t <= T.",
        notes="theta = w sigma_T(t) is the angle on the circle; the tangent heading is theta + pi/2 (w > 0).",
        inputs=[
            Arg(t, "time, 0 <= t <= T [s]"),
            Arg(T, "duration T [s]"),
            Arg(omega, "helix angular speed w [rad/s]"),
            Arg(radius, "radius [m]"),
            Arg(climb, "mean climb rate [m/s]"),
        ],
        outputs=outs,
        functions=("cos", "sin"),
    )
    return [k]


def generate(out_dir: Path) -> TopicResult:
    source = render_module(
        TITLE,
        SOURCE,
        "The helix reference of the paper's experiment with the degree-7 time scaling sigma of "
        "eq. (sigma), differentiated exactly up to snap.",
        kernels(),
    )
    result = TopicResult(topic=TITLE, module=SOURCE)
    result.files.append(write_module(out_dir, "helix.py", source))
    result.checks.extend(_checks())
    result.summary = "sigma's boundary conditions verified; helix derivatives generated."
    return result
