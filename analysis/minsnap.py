"""Report: minimum-snap references that respect the rotor bounds (issue 7) -> reports/minsnap/.

An aggressive waypoint course (``analysis/courses/zigzag.csv``): the unconstrained
minimum-snap reference asks for rotor speeds outside [0, s_max] and breaks the
controllers through rotor saturation; rotor-feasible references (CasADi NLP on the
generated flat-output map) in the same segment times, or in the smallest feasible total
time, are tracked.  Every number in the README is computed here.

Run: python -m analysis minsnap      (about a minute on 2 cores)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np

from analysis._report import ROOT, default_out, report_options, run_command, write_report
from flatctl import QuadParams
from flatctl.cli.progress import progress_bar
from flatctl.controllers import GainConvention
from flatctl.controllers.specs import MellingerSpec, SnapSpec
from flatctl.simulation import SimConfig, SimResult, simulate
from flatctl.trajectories import (
    Backend,
    FeasibilityLimits,
    FixedTimes,
    MinimumTime,
    MinSnapProblem,
    MinSnapResult,
    QPSolver,
    check_feasibility,
    read_waypoints,
)
from flatctl.trajectories.minsnap import solve

COURSE = ROOT / "analysis" / "courses" / "zigzag.csv"
MODERATE = ROOT / "analysis" / "courses" / "moderate.csv"
COMMAND = "python -m analysis minsnap"
HOLD = 0.5  # s simulated past the end of each reference

P = QuadParams()
CONTROLLERS = (
    ("Snap", SnapSpec()),
    ("Mellinger monic", MellingerSpec(convention=GainConvention.MONIC)),
    ("Mellinger plant", MellingerSpec()),
)


@dataclass
class Case:
    key: str
    title: str
    result: MinSnapResult
    sims: dict


def fly(result: MinSnapResult) -> dict[str, SimResult]:
    traj = result.trajectory
    cfg = SimConfig(duration=round((traj.duration + HOLD) / 0.01) * 0.01, record=True)  # whole 10 ms periods
    return {name: simulate(spec.build(P), traj, P, config=cfg) for name, spec in CONTROLLERS}


def timed(problem: MinSnapProblem, backend: Backend = Backend.AUTO) -> MinSnapResult:
    return solve(problem, backend)


def outcome(sim: SimResult) -> str:
    if sim.ok[0]:
        return "tracked"
    return f"**breaks** ({sim.reason(0)})"


def fmt_t(x: float) -> str:
    return "-" if np.isnan(x) else f"{x:.2f} s"


#: Steps of :func:`compute_and_write` (the progress bar's total): cases A-D, the QP check, the
#: moderate course, the figures and README.
N_STEPS = 7


def compute_and_write(out: Path, step: Callable[..., None] = lambda message=None: None) -> str:
    """Solve the course's references, fly them, write the report into ``out`` (a staging folder).

    ``step(message)`` is called after each of the :data:`N_STEPS` steps (a progress bar's advance).
    """
    wp = read_waypoints(COURSE)
    rng_margin = FeasibilityLimits(margin=0.0, heading_margin=0.0)  # the vehicle's own range, for checks
    cases: list[Case] = []

    free = timed(MinSnapProblem(wp))
    cases.append(Case("A", "unconstrained minimum snap, the course's times", free, fly(free)))
    step("A: unconstrained")
    lim5 = FeasibilityLimits(params=P, margin=0.05)
    lim15 = FeasibilityLimits(params=P, margin=0.15)
    same = timed(MinSnapProblem(wp, feasibility=lim5, time_allocation=FixedTimes()))
    cases.append(Case("B", "rotor-feasible (margin 5 %), the same segment times", same, fly(same)))
    step("B: feasible, same times")
    fast = timed(MinSnapProblem(wp, feasibility=lim5, time_allocation=MinimumTime()))
    cases.append(Case("C", "rotor-feasible (margin 5 %), minimum total time", fast, fly(fast)))
    step("C: feasible, minimum time")
    safe = timed(MinSnapProblem(wp, feasibility=lim15, time_allocation=MinimumTime()))
    cases.append(Case("D", "rotor-feasible (margin 15 %), minimum total time", safe, fly(safe)))
    step("D: margin 15 %")

    # independent check of the closed form on this course
    qp = timed(MinSnapProblem(wp), Backend.CASADI_QP)
    d_cost = abs(qp.cost - free.cost) / free.cost
    d_coef = float(np.max(np.abs(qp.control_points - free.control_points)) / np.max(np.abs(free.control_points)))
    step("QP check")

    # moderate course: both tracking controllers within millimetres
    mod = solve(MinSnapProblem(read_waypoints(MODERATE)))
    mod_sims = fly(mod)
    mod_check = check_feasibility(mod.trajectory, rng_margin)
    step("moderate course")

    figures(cases, out)
    text = readme(wp, cases, rng_margin, d_cost, d_coef, mod, mod_sims, mod_check)
    (out / "README.md").write_text(text)
    step("figures and README")
    return text


# ---------------------------------------------------------------------- figures
def figures(cases: list[Case], out: Path) -> None:
    from flatctl.plots import figure_style

    with figure_style():
        _draw_figures(cases, out)


def _draw_figures(cases: list[Case], out: Path) -> None:
    import matplotlib.pyplot as plt

    from flatctl.plots import legend_below, plot_reference_rotor_speeds, plot_rotor_speeds, save_figure

    # reference rotor speeds of every case
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharey=True)
    for ax, c in zip(axes.flat, cases, strict=True):
        plot_reference_rotor_speeds(
            ax,
            c.result,
            P,
            f"{c.key}: {c.title} (T = {c.result.total_time:.3g} s)",
            limits=c.result.problem.feasibility,
        )
    legend_below(fig, ncol=7)
    fig.suptitle("Rotor speeds the references ask for (flat-output map); dashed: s_max, dotted: 0")
    save_figure(fig, out / "reference_rotor_speeds")

    # closed-loop rotor speeds: each controller on A and on B
    fig, axes = plt.subplots(len(CONTROLLERS), 2, figsize=(12, 3.2 * len(CONTROLLERS)), sharey=True)
    for i, (name, _) in enumerate(CONTROLLERS):
        for j, c in enumerate(cases[:2]):
            ax = axes[i, j]
            plot_rotor_speeds(ax, c.sims[name], 0, P.s_max, P.bidirectional)
            ax.set_title(f"{name} on {c.key}: {outcome(c.sims[name]).replace('**', '')}")
            ax.set_ylim(-20, P.s_max + 20)
    legend_below(fig, ncol=7)
    fig.suptitle(
        "Simulated rotor speeds (after the paper's clamp): left A (unconstrained), right B (rotor-feasible, "
        "same segment times)"
    )
    save_figure(fig, out / "closed_loop_rotor_speeds")

    # tracking error of every controller on every reference
    fig, axes = plt.subplots(1, len(cases), figsize=(4 * len(cases), 4.4), sharey=True)
    for ax, c in zip(axes, cases, strict=True):
        for name, _ in CONTROLLERS:
            sim = c.sims[name]
            rec = sim.recording
            err = np.linalg.norm(rec.r[:, 0] - rec.r_T[:, 0], axis=-1)
            n = err.shape[0] if np.isnan(sim.t_break[0]) else int(np.searchsorted(sim.t, sim.t_break[0], "right"))
            ax.semilogy(sim.t[:n], np.maximum(err[:n], 1e-7), label=f"{name}: {sim.delta[0]:.2g} m")
        ax.axhline(2.0, color="k", ls=":", lw=1)
        ax.set_title(f"{c.key} (T = {c.result.total_time:.3g} s)")
        ax.set_xlabel("t [s]")
        ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.18), frameon=False)
    axes[0].set_ylabel("|r - r_T| [m] (until the break)")
    fig.suptitle("Tracking error (legend: delta of each run); dotted: the 2 m divergence threshold")
    save_figure(fig, out / "tracking_error")

    # paths
    fig = plt.figure(figsize=(10, 5))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    wp = cases[0].result.problem.waypoints
    for c in cases:
        t = np.linspace(0, c.result.trajectory.duration, 800)
        ax.plot(*c.result.trajectory.flat_output(t).r.T, lw=1.4, label=f"{c.key}: {c.title}")
    ax.scatter(*wp.position.T, color="k", s=20, depthshade=False, label="waypoints")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.05, 1.0))
    save_figure(fig, out / "paths")


# ---------------------------------------------------------------------- README
def readme(wp, cases, rng_margin, d_cost, d_coef, mod, mod_sims, mod_check) -> str:
    A, B, C, D = cases
    chk = {c.key: check_feasibility(c.result.trajectory, rng_margin) for c in cases}
    lines = [
        "# Minimum-snap references that respect the rotor bounds",
        "",
        f"Generated by `{COMMAND}`; every number and figure below comes from that run (solver wall times: "
        "`python -m analysis.benchmarks.minsnap`).  Code: `flatctl/trajectories/minsnap/` (problem, KKT, CasADi QP "
        "and NLP), `flatctl/trajectories/feasibility.py` (limits, dense re-check).",
        "",
        "The paper's main finding is that both controllers lose stability when the thrust and torques they ask for "
        "map to rotor speeds outside [0, s_max] and get clamped.  A reference whose own rotor speeds (its "
        "flat-output map) leave that range cannot be flown exactly by any controller.  `flatctl minsnap --feasible` "
        "builds minimum-snap references whose rotor speeds stay inside the range, with a margin, by construction.",
        "",
        "## Setup",
        "",
        f"* Vehicle: Table I, s_max = {P.s_max:g} rad/s (thrust-to-weight {P.thrust_to_weight:.2f}), "
        "unidirectional rotors, the paper's clamp allocator; RK4 at 1 ms, controllers every 10 ms.",
        "* Controllers: Snap (corrected law, paper poles -10 x4 / -10 x2); Mellinger with the paper's complex "
        "attitude poles -0.5±3j and position poles -5, -5, with monic gains (the monic polynomial's "
        "coefficients) and with plant gains (scaled by m and J, flatctl's default `GainConvention.PLANT`).",
        f"* Each run lasts the reference's duration plus {HOLD:g} s at rest; it breaks when |r - r_T| > 2 m or the "
        "vehicle flips (`DivergenceCriteria`).",
        f"* Course `{COURSE.relative_to(ROOT)}`: {wp.n_points} waypoints, {wp.n_segments} segments, "
        f"{wp.times[-1]:g} s, 10 m along x with 2 m side steps:",
        "",
        "| waypoint | t [s] | x [m] | y [m] | z [m] |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {i} | {wp.times[i]:g} | {p[0]:g} | {p[1]:g} | {p[2]:g} |" for i, p in enumerate(wp.position)]
    lines += [
        "",
        "* Problem: degree 7 per segment (Bernstein form), minimum integral of squared snap for x, y, z and of "
        "squared yaw jerk for the yaw (held at 0 by the waypoints here), continuity up to snap at the waypoints, "
        "rest at both ends.  Rotor-feasible references add, at 12 Chebyshev points per segment, the flat-output "
        "map's rotor speeds within [m s_max, (1 - m) s_max] (margin m) and |(k x h) x k_B| >= 0.25 (away from the "
        "singularity of eq. (i_b)); after each solve the limits are re-checked on 120 points per segment and "
        "violating points are added (see `FeasibilityLimits`).",
        "",
        "## References",
        "",
        "| | reference | total time [s] | segment times [s] | J [m^2/s^7] | rotor speeds (dense) [rad/s] | "
        "in [0, s_max] | solver |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in cases:
        r = c.result
        k = chk[c.key]
        lines.append(
            f"| {c.key} | {c.title} | {r.total_time:.3f} | {', '.join(f'{T:.3f}' for T in r.durations)} | "
            f"{r.cost:.4g} | {k.s_min:.1f} .. {k.s_max:.1f} | {'yes' if k.rotor_range_violation <= 0 else '**no**'}"
            f" | {r.solver} |"
        )
    lines += [
        "",
        "![reference rotor speeds](reference_rotor_speeds.png)",
        "",
        "## Closed loop",
        "",
        "delta = max |r - r_T| over the control instants (until the break); saturation = fraction of control steps "
        "with a rotor on a bound.",
        "",
        "| reference | controller | outcome | delta [m] | saturation | first saturation |",
        "|---|---|---|---|---|---|",
    ]
    for c in cases:
        for name, _ in CONTROLLERS:
            s = c.sims[name]
            lines.append(
                f"| {c.key} | {name} | {outcome(s)} | {s.delta[0]:.3g} | "
                f"{100 * s.saturation_fraction[0]:.1f} % | {fmt_t(s.first_saturation[0])} |"
            )
    lines += [
        "",
        "![tracking error](tracking_error.png)",
        "",
        "![closed-loop rotor speeds](closed_loop_rotor_speeds.png)",
        "",
        "![paths](paths.png)",
        "",
        "## What this shows",
        "",
    ]
    lines += findings(cases, chk)
    snap_mod, mell_mod = mod_sims["Snap"], mod_sims["Mellinger monic"]
    lines += [
        "",
        "## Checks on the way",
        "",
        f"* Closed form against CasADi: on reference A the sparse KKT solution and the CasADi QP ({QPSolver.OSQP.value}"
        f") agree to {d_cost:.1e} relative in cost and {d_coef:.1e} in the control points "
        "(`tests/test_minsnap.py` asserts 1e-8 on random courses).",
        f"* A moderate course (`{MODERATE.relative_to(ROOT)}`, 8 s, with yaw; rotor speeds {mod_check.s_min:.0f}.."
        f"{mod_check.s_max:.0f} rad/s): Snap delta = {snap_mod.delta[0]:.2e} m ({outcome(snap_mod)}), Mellinger "
        f"monic delta = {mell_mod.delta[0]:.2e} m ({outcome(mell_mod)}); Mellinger plant: "
        f"{outcome(mod_sims['Mellinger plant'])}.",
        "* The rotor bounds of B, C, D hold on a dense grid, not only at the constraint points: "
        + "; ".join(
            f"{c.key} worst {c.result.feasibility.worst} (violation {c.result.feasibility.violation:.2g} of s_max)"
            for c in cases[1:]
        )
        + ".  `tests/test_minsnap_feasible.py` re-checks at 3000 random times.",
        "",
        "## Choices and limits",
        "",
        "* The margin is what the controller has left for feedback.  Snap's feedback stays small on a reference it "
        "can fly exactly; Mellinger's cascade lags and needs more headroom (compare C and D).",
        "* A minimum-time solution rides the limits and exploits the gaps between constraint points, so "
        "`MinimumTime` runs in two phases: the shortest total time at the constraint points, then minimum snap with "
        "the total fixed at 1 %, 2 %, ... more until the dense re-check passes; its total time is within that step "
        "of the smallest the search found (a local optimum of a non-convex problem).",
        "* Rest boundary conditions fix velocity, acceleration and jerk at the ends, not snap: a reference starts "
        "with a non-zero angular acceleration (visible at t = 0 in the rotor speeds).",
        "* The yaw term: squared yaw jerk (default; with psi' = psi'' = 0 at the ends the natural analogue of minimum "
        "snap), or squared yaw acceleration (Mellinger and Kumar's), `--yaw-cost acceleration`.",
        "",
        "## Reproduce",
        "",
        "```bash",
        COMMAND,
        f"flatctl minsnap {COURSE.relative_to(ROOT)} --simulate snap --simulate mellinger --gains-convention monic",
        f"flatctl minsnap {COURSE.relative_to(ROOT)} --feasible --simulate snap --plot zigzag.png",
        f"flatctl minsnap {COURSE.relative_to(ROOT)} --feasible --min-time --margin 0.15 --simulate mellinger "
        "--gains-convention monic",
        "```",
        "",
    ]
    return "\n".join(lines)


def findings(cases, chk) -> list[str]:
    A, B, C, D = cases
    out = []
    a = chk["A"]
    out.append(
        f"* **The unconstrained reference is not flyable.**  Reference A asks for rotor speeds from {a.s_min:.0f} to "
        f"{a.s_max:.0f} rad/s; the vehicle has [0, {P.s_max:g}]."
        + (" A rotor would have to turn backwards." if a.s_min < 0 else "")
    )
    broke = [n for n, _ in CONTROLLERS if not A.sims[n].ok[0]]
    if broke:
        out.append(
            f"* **It breaks {', '.join(broke)} through rotor saturation**: "
            + "; ".join(
                f"{n} first saturates at {fmt_t(A.sims[n].first_saturation[0])} and breaks at "
                f"{fmt_t(A.sims[n].t_break[0])}"
                for n in broke
            )
            + "."
        )
    b = chk["B"]
    held = [n for n, _ in CONTROLLERS if B.sims[n].ok[0]]
    out.append(
        "* **In the same segment times a rotor-feasible reference exists** "
        f"(B: rotor speeds {b.s_min:.0f}..{b.s_max:.0f} rad/s, J {B.result.cost / A.result.cost:.2f} x A's)"
        + (
            ": " + ", ".join(f"{n} tracks it with delta = {B.sims[n].delta[0] * 1e3:.1f} mm" for n in held)
            if held
            else ": no controller tracks it"
        )
        + "."
    )
    out.append(
        f"* The smallest total time with the 5 % margin is {C.result.total_time:.3f} s (C, "
        f"{100 * (C.result.total_time / A.result.total_time - 1):+.1f} % against the course's "
        f"{A.result.total_time:.3g} s); with a 15 % margin {D.result.total_time:.3f} s (D)."
    )
    for n, _ in CONTROLLERS:
        res = ", ".join(f"{c.key}: {'ok' if c.sims[n].ok[0] else 'breaks'}" for c in cases)
        out.append(f"* {n}: {res}.")
    return out


@click.command("minsnap")
@report_options("minsnap")
def command(out, quiet, debug) -> None:
    """Minimum-snap references that respect the rotor bounds, flown by the controllers (reports/minsnap/)."""
    target = out if out is not None else default_out("minsnap")
    with write_report(target, "minsnap") as staging:
        with staging() as tmp:
            with progress_bar(N_STEPS, "minimum snap", quiet) as step:
                run_command(debug, lambda: compute_and_write(tmp, step))
    click.echo(f"report: {Path(target) / 'README.md'}")


if __name__ == "__main__":
    command(prog_name="python -m analysis.minsnap")
