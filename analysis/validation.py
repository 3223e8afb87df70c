"""Report of the plant validation (``reports/validation/``): renders :mod:`flatctl.studies.validation`.

Run: ``python -m analysis validation`` (or ``flatctl validate``); needs ``flatctl[mujoco]``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np

from analysis._report import (
    default_out,
    json_number,
    report_options,
    run_command,
    write_report,
)
from flatctl.cli.errors import BadInput
from flatctl.cli.progress import progress_bar
from flatctl.extras import install_hint
from flatctl.io import ReportFolder
from flatctl.studies.sweep import NO_BREAK
from flatctl.studies.validation import (
    BUILTIN,
    BUILTIN_FINE,
    MUJOCO,
    MUJOCO_EULER,
    MUJOCO_FINE,
    ROUNDING_FLOOR,
    ComparisonRow,
    Headline,
    ValidationExperiment,
    ValidationRun,
    breaking_points_agree,
    compare,
    headline,
    observed_order,
    omega_step,
    run_validation,
)

#: The command that regenerates the committed report (options that differ from the defaults are appended).
COMMAND = "flatctl validate"


# ----------------------------------------------------------------------------------- the report
@dataclass(frozen=True)
class ValidationSummary:
    """What :func:`validate` wrote."""

    out_dir: Path
    run: ValidationRun
    headline: Headline


def _e(v: float, fmt: str = ".2e") -> str:
    return "-" if math.isnan(v) else format(v, fmt)


def _bp(v: float) -> str:
    return "none" if v == NO_BREAK else f"{v:g}"


def _bp_json(sw) -> float | None:
    """A sweep's breaking point for the JSON file: null when no run broke."""
    bp = sw.breaking_point
    return bp.omega_star if bp.broke else None


def _cell(row: ComparisonRow, key: str) -> str:
    return f"{row.delta[key]:.3e}" if row.status[key] == "ok" else f"✗ {row.t_break[key]:.2f} s"


def _results_json(run: ValidationRun, rows: list[ComparisonRow], head: Headline, command: str) -> dict:
    e = run.experiment
    return {
        "format": "flatctl plant validation v1",
        "command": command,
        "versions": _versions(),
        "experiment": {
            "omegas_rad_s": list(e.omegas),
            "duration_s": e.duration,
            "dt_control_s": e.dt_control,
            "dt_physics_s": e.dt_physics,
            "refine": e.refine,
            "rounding_floor_m": ROUNDING_FLOOR,
            "params": {k: getattr(e.params, k) for k in ("m", "g", "L", "J_x", "J_y", "J_z", "k_F", "k_M", "s_max")},
        },
        "plants": {k: {"describe": run.descriptions[k], "control_periods": run.vehicle_steps[k]} for k in run.sweeps},
        "headline": {
            "max_rel_diff_delta": json_number(head.max_rel_diff),
            "max_rel_diff_at": {"config": head.max_rel_diff_at[0], "omega_rad_s": json_number(head.max_rel_diff_at[1])},
            "max_diff_over_integration_error": json_number(head.max_tolerance_ratio),
            "runs_compared": head.n_compared,
            "runs_outside_tolerance": head.n_outside_tolerance,
            "breaking_points_within_one_step": head.breaking_points_agree,
            "breaking_points_equal": head.breaking_points_equal,
            "max_t_break_diff_s": head.max_t_break_diff,
            "max_rel_diff_delta_mujoco_euler": json_number(head.max_rel_diff_euler),
            "mujoco_euler_breaking_points_within_one_step": head.euler_breaking_points_agree,
        },
        "breaking_points_rad_s": {
            c.key: {k: _bp_json(run.sweeps[k][c.key]) for k in run.sweeps} for c in run.configurations
        },
        "order_study": {
            "steps_s": list(run.order.steps),
            "labels": run.order.labels,
            "errors": {
                k: {"r_m": v[:, 0].tolist(), "R_frobenius": v[:, 1].tolist(), "omega_rad_s": v[:, 2].tolist()}
                for k, v in run.order.errors.items()
            },
        },
        "runs": [
            {
                "config": r.config,
                "omega_rad_s": r.omega,
                "delta_m": r.delta,
                "status": r.status,
                "t_break_s": {k: json_number(v) for k, v in r.t_break.items()},
                "compared": r.both_ok,
                "rel_diff": json_number(r.rel_diff),
                "rel_diff_fine": json_number(r.rel_diff_fine),
                "integration_error_builtin": json_number(r.err_builtin),
                "integration_error_mujoco": json_number(r.err_mujoco),
                "tolerance": json_number(r.tolerance),
                "within_tolerance": r.within,
                "rel_diff_mujoco_euler": json_number(r.rel_diff_euler),
            }
            for r in rows
        ],
    }


def _results_csv(run: ValidationRun, rows: list[ComparisonRow]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    keys = list(run.sweeps)
    w.writerow(
        [
            "config",
            "omega_rad_s",
            *(f"delta_{k}_m" for k in keys),
            *(f"status_{k}" for k in keys),
            *(f"t_break_{k}_s" for k in keys),
            "rel_diff",
            "rel_diff_fine",
            "integration_error_builtin",
            "integration_error_mujoco",
            "tolerance",
            "within_tolerance",
            "rel_diff_mujoco_euler",
        ]
    )
    for r in rows:
        w.writerow(
            [
                r.config,
                f"{r.omega:g}",
                *(repr(float(r.delta[k])) for k in keys),
                *(r.status[k] for k in keys),
                *("" if math.isnan(r.t_break[k]) else f"{r.t_break[k]:.2f}" for k in keys),
                *(
                    "" if math.isnan(v) else repr(float(v))
                    for v in (r.rel_diff, r.rel_diff_fine, r.err_builtin, r.err_mujoco, r.tolerance)
                ),
                "yes" if r.within else "no",
                "" if math.isnan(r.rel_diff_euler) else repr(float(r.rel_diff_euler)),
            ]
        )
    return buf.getvalue()


FIGURES = {
    "delta_both_plants": "delta versus w on both plants (lines: flatctl's RK4; markers: MuJoCo RK4), breaking points X.",
    "relative_difference": "Relative difference of delta between the plants versus w, with the integration tolerance "
    "(left); MuJoCo's semi-implicit Euler versus flatctl's RK4 (right).",
    "integrator_order": "Errors of the plants' integrators against DOP853 on a tumbling body versus the step.",
}


def _figures(run: ValidationRun, rows: list[ComparisonRow], fig_dir: Path) -> None:
    from flatctl.plots import figure_style

    with figure_style():
        _draw_figures(run, rows, fig_dir)


def _draw_figures(run: ValidationRun, rows: list[ComparisonRow], fig_dir: Path) -> None:
    from analysis.paper_figures import STYLE
    from flatctl.plots import legend_below, plt, save_figure

    fig, axes = plt.subplots(1, 2, figsize=(14, 6.5), sharey=True)
    for ax, kind in zip(axes, ("Snap", "Mellinger"), strict=True):
        for c in (c for c in run.configurations if c.controller == kind):
            color, ls, marker = STYLE.get(c.key, ("k", "-", "o"))
            b, m = run.sweeps[BUILTIN][c.key], run.sweeps[MUJOCO][c.key]
            d_b, d_m = np.maximum(b.delta, 1e-9), np.maximum(m.delta, 1e-9)
            ax.plot(b.omegas[b.ok], d_b[b.ok], color=color, ls=ls, lw=1.2, label=c.label)
            ax.plot(m.omegas[m.ok], d_m[m.ok], color=color, ls="none", marker=marker, ms=5, mfc="none")
            for sw, d, mk in ((b, d_b, "X"), (m, d_m, "P")):
                if sw.breaking_point.broke:
                    i = sw.index(sw.breaking_point.omega_star)
                    ax.plot([sw.omegas[i]], [d[i]], color=color, marker=mk, ms=9, mec="k", ls="none")
        ax.set_yscale("log")
        ax.set_xlabel("helix angular speed w [rad/s]")
        ax.set_title(kind)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(0.0, -0.13), frameon=False)
    axes[0].set_ylabel("delta = max |r - r_T| [m]")
    fig.suptitle("delta on both plants: flatctl's RK4 (lines, X: breaking point) and MuJoCo (markers, P)")
    save_figure(fig, fig_dir / "delta_both_plants.png")

    fig, axes = plt.subplots(1, 2, figsize=(14, 6.5), sharex=True)
    by = {}
    for r in rows:
        if r.both_ok:
            by.setdefault(r.config, []).append(r)
    floor = 1e-16
    for c in run.configurations:
        rs = by.get(c.key, [])
        if not rs:
            continue
        color, ls, marker = STYLE.get(c.key, ("k", "-", "o"))
        om = [r.omega for r in rs]
        axes[0].plot(om, [max(r.rel_diff, floor) for r in rs], color=color, ls=ls, marker=marker, ms=4, label=c.key)
        axes[0].plot(om, [r.tolerance for r in rs], color=color, ls=":", lw=0.8)
        eu = [(r.omega, r.rel_diff_euler) for r in rs if not math.isnan(r.rel_diff_euler)]
        if eu:
            axes[1].plot(*zip(*eu, strict=True), color=color, ls=ls, marker=marker, ms=4, label=c.key)
    axes[0].set_title("MuJoCo RK4 against flatctl RK4\n(dotted: tolerance; zeros drawn at " + f"{floor:g})")
    axes[1].set_title(
        f"MuJoCo semi-implicit Euler against flatctl RK4\n(both at {run.experiment.dt_physics * 1e3:g} ms)"
    )
    for ax in axes:
        ax.set_yscale("log")
        ax.set_xlabel("helix angular speed w [rad/s]")
    axes[0].set_ylabel("|delta_MuJoCo - delta_builtin| / delta_builtin [-]")
    legend_below(fig, ncol=4)
    save_figure(fig, fig_dir / "relative_difference.png")

    fig, axes = plt.subplots(1, 3, figsize=(15, 5), sharex=True)
    h = np.asarray(run.order.steps)
    names = ("|r - r_ref| [m]", "||R - R_ref||_F [-]", "|omega - omega_ref| [rad/s]")
    colors = {BUILTIN: "tab:red", MUJOCO: "tab:blue", MUJOCO_EULER: "tab:green"}
    for j, ax in enumerate(axes):
        for k, err in run.order.errors.items():
            ax.loglog(h, np.maximum(err[:, j], 1e-17), marker="o", color=colors.get(k, "k"), label=run.order.labels[k])
        for q, key, ls in ((4, BUILTIN, "--"), (1, MUJOCO_EULER, ":")):
            if key in run.order.errors:
                ax.loglog(
                    h, run.order.errors[key][0, j] * (h / h[0]) ** q, color="grey", ls=ls, lw=0.8, label=f"slope {q}"
                )
        ax.set_xlabel("step h [s]")
        ax.set_ylabel(f"error {names[j]}")
    legend_below(fig, ncol=5)
    fig.suptitle("Integrators against DOP853 on a tumbling free body")
    save_figure(fig, fig_dir / "integrator_order.png")


def render_readme(run: ValidationRun, rows: list[ComparisonRow], head: Headline, command: str) -> str:
    """The report text."""
    e = run.experiment
    cfgs = run.configurations
    ms = e.dt_physics * 1e3
    ms_f = e.dt_fine * 1e3
    has_euler = MUJOCO_EULER in run.sweeps
    step = omega_step(e.omegas)
    w_at = head.max_rel_diff_at
    lines = [
        "# Validation of flatctl's plant in an independent physics engine (MuJoCo)",
        "",
        f"Generated by `{command}` — do not edit; rerun the command.  Numbers: `results.json`, `results.csv`.  "
        f"Versions: {', '.join(f'{k} {v}' for k, v in _versions().items())}.",
        "",
        "The paper validated its controllers in Gazebo through ROS, an engine its authors did not write.  flatctl's "
        "results come from its own plant (`flatctl.simulation.RK4Plant`).  Here the paper's experiment (every "
        "configuration of `flatctl reproduce`, the helix sweep, the same runner `run_sweep`) is flown on flatctl's "
        "plant and on `flatctl.plants.MuJoCoPlant`: the quadcopter of Table I as a free body in an MJCF model generated "
        'from `QuadParams`, the rotor thrusts and drag torques applied by four actuators at the rotor sites of the "+" '
        "layout (MuJoCo forms the roll and pitch torques from the geometry), the state read back from MuJoCo every "
        "10 ms.  Both plants get the same realized wrench from the same controllers and the same allocator.",
        "",
        "## Figures for the closing note",
        "",
        f"- **Largest relative difference in delta between the plants below the breaking points: "
        f"{_e(head.max_rel_diff)}** ({w_at[0]}, w = {w_at[1]:g} rad/s), over {head.n_compared} runs that both plants "
        f"track.  No difference exceeds {_e(head.max_tolerance_ratio, '.2f')} times the estimated {ms:g} ms "
        f"integration error of delta (the sum of both plants'), and {head.n_outside_tolerance} runs lie outside the "
        "integration tolerance.",
        f"- **Breaking points agree to within one w step ({step:g} rad/s): "
        f"{'yes' if head.breaking_points_agree else 'no'}**"
        + (" — they are equal for every configuration" if head.breaking_points_equal else "")
        + (
            "; the times of breaking are identical."
            if head.max_t_break_diff == 0
            else f"; the times of breaking differ by at most {head.max_t_break_diff:.2f} s."
        ),
    ]
    if has_euler:
        lines.append(
            f"- With MuJoCo's default integrator (semi-implicit Euler, first order) at the same {ms:g} ms step, the "
            f"relative difference of delta from flatctl's RK4 reaches {_e(head.max_rel_diff_euler, '.3g')}, while the "
            f"breaking points {'still agree' if head.euler_breaking_points_agree else 'do not all agree'} to within one "
            "step (see the last section)."
        )
    lines += [
        "",
        "## Set-up",
        "",
        "| plant | what | vehicle periods of 10 ms simulated |",
        "|---|---|---|",
    ]
    role = {
        BUILTIN: "flatctl's plant (under test)",
        MUJOCO: "the independent check",
        BUILTIN_FINE: f"flatctl's plant at {ms_f:g} ms (its integration error)",
        MUJOCO_FINE: f"MuJoCo at {ms_f:g} ms (its integration error)",
        MUJOCO_EULER: "MuJoCo's default integrator (sensitivity to the integrator)",
    }
    for k in run.sweeps:
        lines.append(f"| `{k}`: {role[k]} | {run.descriptions[k]} | {run.vehicle_steps[k]} |")
    lines += [
        "",
        f"The sweep is {run.vehicle_steps[BUILTIN]} vehicle periods of 10 ms on flatctl's plant (fewer than vehicles x "
        "periods where runs break).  Flatctl's plant advances each configuration's sweep as one "
        "numba-compiled batch, the MuJoCo plant steps each vehicle through MuJoCo from Python (one `mj_step(m, d, n)` "
        "call per vehicle and period; the cost is MuJoCo's RK4, four forward passes per step).  Their wall times "
        "are not part of this report (a committed report carries no timings).",
        "",
        "The MuJoCo model (`flatctl.plants.quad_mjcf(params)`): one body on a free joint with `<inertial>` mass m and "
        "diagonal inertia (J_x, J_y, J_z) at its origin (geoms are visual only, no mass, no contacts); gravity -g k; no "
        'damping, no air; rotor i an actuator `<motor site="rotor{i}" gear="0 0 k_F 0 0 ∓k_M"/>` at +L i_B, -L j_B, '
        "-L i_B, +L j_B (eq. rotors), its control the signed squared speed u_i recovered from the realized wrench by "
        "the inverse of eq. (rotors); no control range in MuJoCo (the rotor limits are the allocator's, the same for "
        "both plants).  State exchange: r = qpos[0:3], r_dot = qvel[0:3] (world), R from the quaternion qpos[3:7] with "
        "MuJoCo's `mju_mat2Quat`/`mju_quat2Mat`, omega_B = qvel[3:6] (MuJoCo's free-joint angular velocity is in the "
        "body frame; `tests/test_mujoco_plant.py` checks it on a constant-torque spin-up from a tilted attitude).  "
        "Frozen vehicles are not stepped; a non-finite state or control, a control beyond MuJoCo's 1e10, or a step "
        "MuJoCo flags as unstable (its automatic reset is disabled) gives a NaN state, which the simulator records as "
        "a non-finite break, as for flatctl's plant.",
        "",
        "## Integration-error budget",
        "",
        "### Order of the integrators",
        "",
        "A tumbling, thrusting, torqued Table I vehicle (r_dot(0) = (1, 0.5, 0) m/s, omega(0) = (3, -2, 5) rad/s, "
        "thrust 1.2 m g, body torque (2, -3, 1) mN m, 1 s) integrated by each plant against DOP853 (scipy, "
        "rtol 1e-13) on Newton-Euler equations written independently in numpy (`flatctl.studies.validation."
        "order_study`):",
        "",
    ]
    h = run.order.steps
    lines += [
        "| plant | quantity | " + " | ".join(f"h = {x * 1e3:g} ms" for x in h) + " | observed orders |",
        "|---|---|" + "---|" * len(h) + "---|",
    ]
    for k, err in run.order.errors.items():
        orders = run.order.orders(k)
        for j, q in enumerate(("r [m]", "R (Frobenius)", "omega [rad/s]")):
            oo = ", ".join("-" if not np.isfinite(o) else f"{o:.2f}" for o in orders[:, j])
            lines.append(f"| {run.order.labels[k]} | {q} | " + " | ".join(f"{v:.2e}" for v in err[:, j]) + f" | {oo} |")
    lines += [
        "",
        "![integrator_order](figures/integrator_order.png)",
        "",
        f"### The {ms:g} ms error of delta",
        "",
        f"Each plant also flies the whole sweep at {ms_f:g} ms.  For a 4th-order method the {ms:g} ms error of delta is "
        f"(delta({ms:g} ms) - delta({ms_f:g} ms)) / (1 - {e.refine}^-4) (Richardson); the difference between the plants "
        f"is judged against 2 (e_builtin + e_MuJoCo) (relative) plus a rounding floor of {ROUNDING_FLOOR:g} m (the factor 2 "
        "covers the estimates; delta is a difference of positions of about 1 m, whose last bit is 2.2e-16 m).  If the plants integrate the same equations, "
        f"their difference must also shrink at {ms_f:g} ms.",
        "",
        f"| configuration | runs compared | max e_builtin | max e_MuJoCo | max difference ({ms:g} ms) | at w | "
        f"max difference ({ms_f:g} ms) | outside tolerance |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in cfgs:
        rs = [r for r in rows if r.config == c.key and r.both_ok]
        if not rs:
            lines.append(f"| {c.key} | 0 | - | - | - | - | - | - |")
            continue
        worst = max(rs, key=lambda r: r.rel_diff)
        lines.append(
            f"| {c.key} | {len(rs)} | {max(r.err_builtin for r in rs):.2e} | {max(r.err_mujoco for r in rs):.2e} | "
            f"{worst.rel_diff:.2e} | {worst.omega:g} | {max(r.rel_diff_fine for r in rs):.2e} | "
            f"{sum(not r.within for r in rs)} |"
        )
    lines += [
        "",
        "![relative_difference](figures/relative_difference.png)",
        "",
        "## Breaking points [rad/s]",
        "",
        "| configuration | " + " | ".join(f"`{k}`" for k in run.sweeps) + " | builtin and MuJoCo within one step |",
        "|---|" + "---|" * len(run.sweeps) + "---|",
    ]
    for c in cfgs:
        bps = {k: run.sweeps[k][c.key].breaking_point.omega_star for k in run.sweeps}
        lines.append(
            f"| {c.key} | "
            + " | ".join(_bp(bps[k]) for k in run.sweeps)
            + f" | {'yes' if breaking_points_agree(bps[BUILTIN], bps[MUJOCO], step) else 'no'} |"
        )
    lines += [
        "",
        f"## delta [m] for every w: flatctl's plant / MuJoCo ({ms:g} ms), relative difference",
        "",
        "✗ t: the run broke at time t.",
        "",
        "| w [rad/s] | " + " | ".join(c.key for c in cfgs) + " |",
        "|---|" + "---|" * len(cfgs),
    ]
    by = {(r.config, r.omega): r for r in rows}
    for om in e.omegas:
        cells = []
        for c in cfgs:
            r = by[(c.key, float(om))]
            diff = f" ({_e(r.rel_diff, '.1e')})" if r.both_ok else ""
            cells.append(f"{_cell(r, BUILTIN)} / {_cell(r, MUJOCO)}{diff}")
        lines.append(f"| {om:g} | " + " | ".join(cells) + " |")
    lines += ["", "![delta_both_plants](figures/delta_both_plants.png)", "", "## What the differences come from", ""]
    lines += _explanations(run, rows, head)
    return "\n".join(lines).rstrip() + "\n"


def _explanations(run: ValidationRun, rows: list[ComparisonRow], head: Headline) -> list[str]:
    """Findings computed from the data: every number and every verdict below comes from ``rows``."""
    e = run.experiment
    ms, ms_f = e.dt_physics * 1e3, e.dt_fine * 1e3
    cmp = [r for r in rows if r.both_ok]
    out = []
    lo_b, hi_b = observed_order(run.order, BUILTIN)
    lo_m, hi_m = observed_order(run.order, MUJOCO)
    if cmp:
        fine = max(r.rel_diff_fine for r in cmp)
        above = [r for r in cmp if r.rel_diff * r.delta[BUILTIN] > 10 * ROUNDING_FLOOR]
        shrink = sum(r.rel_diff_fine <= r.rel_diff for r in above)
        text = (
            f"- **Integration error.**  Below the breaking points the plants differ by at most {head.max_rel_diff:.2e} "
            f"(relative) at {ms:g} ms and by at most {fine:.2e} at {ms_f:g} ms; of the {len(above)} runs whose "
            f"{ms:g} ms difference exceeds 10x the rounding floor ({10 * ROUNDING_FLOOR:g} m), {shrink} differ less "
            f"at {ms_f:g} ms; the other {len(cmp) - len(above)} differ by less than {10 * ROUNDING_FLOOR:g} m, at the "
            "level of rounding.  "
            f"{head.n_outside_tolerance} of {len(cmp)} runs lie outside the integration tolerance."
        )
        if head.n_outside_tolerance == 0 and shrink == len(above):
            text += (
                "  The differences are the integration error of two 4th-order integrators (flatctl's RK4 on the "
                "rotation matrix with a Newton-Schulz re-projection, MuJoCo's RK4 on the quaternion), and they "
                "vanish with the step: the two plants integrate the same equations (mass, inertia, gravity, "
                "rotor geometry and mixer, frames)."
            )
        out.append(text)
        outside = [r for r in cmp if not r.within]
        for r in outside:
            sw = run.sweeps[BUILTIN][r.config]
            bp = sw.breaking_point
            gap = f"{bp - r.omega:.2g} rad/s below its breaking point" if not math.isnan(bp) else "no breaking point"
            out.append(
                f"  - outside: {r.config} at w = {r.omega:g} ({gap}): difference {r.rel_diff:.2e} against a tolerance "
                f"{r.tolerance:.2e}; at {ms_f:g} ms {r.rel_diff_fine:.2e} "
                + (
                    "(it shrinks with the step: integration error underestimated by the Richardson estimate)"
                    if r.rel_diff_fine < r.rel_diff
                    else "(it does not shrink with the step)"
                )
                + "."
            )
        ratios = np.array(
            [r.rel_diff / (r.err_builtin + r.err_mujoco) for r in cmp if r.err_builtin + r.err_mujoco > 0]
        )
        out.append(
            f"- **Accuracy of each plant.**  The estimated {ms:g} ms error of delta reaches "
            f"{max(r.err_builtin for r in cmp):.2e} for flatctl's plant and {max(r.err_mujoco for r in cmp):.2e} for "
            "MuJoCo; the difference between the plants is "
            + (
                f"{np.median(ratios):.2f} times the sum of the two (median over the runs; at most {ratios.max():.2f})"
                if ratios.size
                else "zero where both errors are zero"
            )
            + ".  Agreement between the plants validates the model and its implementation; the accuracy of each "
            f"integrator is checked separately, by the {ms_f:g} ms reruns and by the order study (observed orders "
            f"{lo_b:.2f}..{hi_b:.2f} for flatctl's RK4 and {lo_m:.2f}..{hi_m:.2f} for MuJoCo's, in r, R and omega "
            "against DOP853)."
        )
    broken = [r for r in rows if r.status[BUILTIN] != "ok" or r.status[MUJOCO] != "ok"]
    same = [
        r
        for r in broken
        if r.status[BUILTIN] == r.status[MUJOCO]
        and (
            (math.isnan(r.t_break[BUILTIN]) and math.isnan(r.t_break[MUJOCO]))
            or abs(r.t_break[BUILTIN] - r.t_break[MUJOCO]) < 1e-9
        )
    ]
    text = (
        f"- **Breaking.**  {len(broken)} runs break on at least one plant; {len(same)} of them break on both, the "
        "same way and at the same control instant; the largest difference in the time of breaking is "
        f"{head.max_t_break_diff:.2f} s."
    )
    if len(same) == len(broken):
        text += (
            "  The breaking is decided by the rotor bounds and the controller (see `reports/paper/README.md`); "
            "perturbations at the level of the integration error do not move it by one control period, so both "
            "engines find the same breaking points."
        )
    else:
        for r in (r for r in broken if r not in same):
            text += (
                f"  {r.config} at w = {r.omega:g}: builtin {r.status[BUILTIN]} "
                f"(t = {_e(r.t_break[BUILTIN], '.2f')} s), MuJoCo {r.status[MUJOCO]} "
                f"(t = {_e(r.t_break[MUJOCO], '.2f')} s)."
            )
    out.append(text)
    if MUJOCO_EULER in run.sweeps:
        eu = [r for r in cmp if not math.isnan(r.rel_diff_euler)]
        if eu:
            lo_e, hi_e = observed_order(run.order, MUJOCO_EULER)
            big = [r for r in eu if r.rel_diff_euler > 0.1]
            small = [r for r in eu if r.rel_diff_euler <= 0.1]
            text = (
                f"- **A first-order integrator changes delta.**  With MuJoCo's semi-implicit Euler at {ms:g} ms "
                f"(observed order {lo_e:.2f}..{hi_e:.2f}), delta differs from flatctl's RK4 by "
                f"{min(r.rel_diff_euler for r in eu):.2g} to {max(r.rel_diff_euler for r in eu):.3g} (relative) over "
                f"the {len(eu)} tracked runs, by more than 10 % in {len(big)} of them"
            )
            if big:
                text += f" (delta from {min(r.delta[BUILTIN] for r in big):.1e} to {max(r.delta[BUILTIN] for r in big):.1e} m)"
            if small:
                text += (
                    f"; the runs within 10 % have delta from {min(r.delta[BUILTIN] for r in small):.1e} to "
                    f"{max(r.delta[BUILTIN] for r in small):.1e} m"
                )
            text += (
                f".  The breaking points {'agree' if head.euler_breaking_points_agree else 'do not all agree'} "
                "to within one step.  The small tracking errors of the sweep are of the order of a first-order "
                f"integrator's error at {ms:g} ms, so a simulator with such an integrator (the paper does not "
                "state Gazebo's integrator or step) reports deltas that depend on its integrator; the breaking "
                "points do not."
            )
            out.append(text)
    return out


def _versions() -> dict[str, str]:
    """Versions of the libraries the numbers depend on (pinned by .ci/constraints.txt)."""
    import mujoco
    import numba

    return {"numpy": np.__version__, "numba": numba.__version__, "mujoco": mujoco.__version__}


def validate(
    out_dir: Path,
    experiment: ValidationExperiment = ValidationExperiment(),
    command: str = COMMAND,
    progress: Callable[[str], None] | None = None,
) -> ValidationSummary:
    """Run the validation and write the report folder ``out_dir`` (claimed before the run starts)."""
    out_dir = Path(out_dir)
    with write_report(out_dir, "validation") as staging:
        run = run_validation(experiment, progress=progress)
        rows = compare(run)
        head = headline(run, rows)
        with staging() as tmp:
            _figures(run, rows, tmp / "figures")
            if progress:
                progress("figures")
            (tmp / "results.json").write_text(
                json.dumps(_results_json(run, rows, head, command), indent=1, allow_nan=False) + "\n"
            )
            (tmp / "results.csv").write_text(_results_csv(run, rows))
            (tmp / "README.md").write_text(render_readme(run, rows, head, command))
    return ValidationSummary(out_dir, run, head)


@click.command("validation")
@report_options("validation", "validation-quick")
@click.option("--quick", is_flag=True, help="A few helix speeds (0, 0.5, 1, 1.5) instead of the paper's 21.")
@click.option(
    "--config",
    "configs",
    multiple=True,
    metavar="KEY",
    help="Fly only this configuration (repeatable; keys as in reports/paper, e.g. snap-corrected). Default: all.",
)
@click.option("--no-euler", is_flag=True, help="Skip the sweep with MuJoCo's default (semi-implicit Euler) integrator.")
def command(out, quiet, debug, quick, configs, no_euler) -> None:
    """Validate flatctl's plant against MuJoCo: delta and breaking points on both, integration-error budget.

    Needs the mujoco extra (see the README).
    """
    import dataclasses

    from flatctl.plants.mujoco import mujoco_available
    from flatctl.studies.paper import paper_configurations

    if not mujoco_available():
        raise BadInput(f"validation needs the mujoco extra; install it {install_hint('mujoco')}")
    known = [c.key for c in paper_configurations()]
    bad = [k for k in configs if k not in known]
    if bad:
        raise click.BadParameter(f"unknown configuration(s) {bad}; choose from {known}", param_hint="--config")
    base = ValidationExperiment.quick() if quick else ValidationExperiment()
    experiment = dataclasses.replace(base, configurations=tuple(configs) or None, euler=not no_euler)
    n_steps = len(experiment.selected()) * len(experiment.plants()) + 2
    target = out if out is not None else default_out("validation-quick" if quick else "validation")
    run_command(debug, lambda: ReportFolder.check(target, "validation"))  # before the progress bar
    cmd = (
        COMMAND
        + (" --quick" if quick else "")
        + "".join(f" --config {k}" for k in configs)
        + (" --no-euler" if no_euler else "")
    )
    if out is not None and Path(out).resolve() != default_out("validation-quick" if quick else "validation").resolve():
        cmd += f" --out {out}"
    with progress_bar(
        n_steps,
        f"{len(experiment.omegas)} helix speeds x {len(experiment.selected())} configurations "
        f"x {len(experiment.plants())} plants",
        quiet,
    ) as step:
        summary = run_command(debug, lambda: validate(target, experiment, command=cmd, progress=step))
    h = summary.headline
    click.echo(
        f"largest relative difference in delta below the breaking points: {h.max_rel_diff:.2e} "
        f"({h.max_rel_diff_at[0]}, w = {h.max_rel_diff_at[1]:g}); {h.n_outside_tolerance} of "
        f"{h.n_compared} runs outside the integration tolerance"
    )
    click.echo(f"breaking points within one w step: {'yes' if h.breaking_points_agree else 'no'}")
    click.echo(f"report: {summary.out_dir / 'README.md'}")


if __name__ == "__main__":
    command(prog_name="python -m analysis.validation")
