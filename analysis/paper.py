"""The paper reproduction's report (``reports/paper/``): renders :mod:`flatctl.studies.paper`.

Run: ``python -m analysis paper`` (or ``flatctl reproduce``).  The folder holds ``README.md``
(the report), ``results.json`` and ``results.csv`` (every number of the report,
machine-readable) and ``figures/`` (PNG and SVG); see :mod:`analysis._report` for how it is
written (never over foreign files, complete or absent).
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

from analysis import paper_figures as figures
from analysis._report import default_out, json_number, report_options, run_command, write_report
from flatctl.cli.options import dask_option, make_executor
from flatctl.cli.progress import progress_bar
from flatctl.controllers.base import ControllerStatus
from flatctl.simulation.simulator import VehicleStatus
from flatctl.studies.claims import Claim, check_claims, growth_exponent
from flatctl.studies.executors import Executor
from flatctl.studies.paper import PaperExperiment, PaperRun, run_paper
from flatctl.studies.sweep import BreakingPoint

__all__ = ["COMMAND", "ReproduceSummary", "command", "render_readme", "reproduce"]

#: The command that regenerates the committed report (options that differ from the defaults are appended).
COMMAND = "flatctl reproduce"

FIGURES = {
    "pole_types": "Convergence from 1 to 0 with real and complex poles, with cumulative averages (Fig. pole_types).",
    "tracking_error": "Maximum tracking error delta versus w for every configuration (Fig. tracking).",
    "trajectory_3d": "Real and desired trajectories for w = 0.5 rad/s (Figs. 3d_snap, 3d_mellinger).",
    "components": "Components of real and desired trajectories versus time for w = 0.5 rad/s (Figs. 2d_snap, 2d_mellinger).",
    "rotor_speeds": "Rotor speeds near the breaking point of the Mellinger controller with real poles, 0 and s_max drawn "
    "(Fig. rotor_limit).",
    "dataflow_snap": "Data flow of the Snap controller (Fig. snap_graph), drawn by code.",
    "dataflow_mellinger": "Data flow of the Mellinger controller (Fig. mellinger_graph), drawn by code.",
}


@dataclass(frozen=True)
class ReproduceSummary:
    """What ``reproduce`` wrote."""

    out_dir: Path
    run: PaperRun
    claims: list[Claim]


def _status_text(sw, i: int) -> str:
    st = VehicleStatus(int(sw.result.status[i]))
    if st is VehicleStatus.OK:
        return "ok"
    if st is VehicleStatus.CONTROLLER_SINGULAR:
        return f"controller: {ControllerStatus(int(sw.result.controller_status[i])).reason}"
    return st.label


def _yaw_text(yaw) -> str:
    from flatctl.trajectories.yaw import ConstantYaw

    if isinstance(yaw, ConstantYaw):
        return f"constant, psi_T = {yaw.psi:g} rad"
    return "facing the horizontal direction of travel (psi_T = w sigma_T + pi/2, through +-pi)"


def _bp_json(bp: BreakingPoint) -> float | None:
    """A breaking point for the JSON file: null when no run broke."""
    return bp.omega_star if bp.broke else None


def _fmt_w(bp: BreakingPoint) -> str:
    return f"{bp.omega_star:g}" if bp.broke else "none"


def _results_json(run: PaperRun, claims: list[Claim], command: str) -> dict:
    e = run.experiment
    p = e.params
    out = {
        "format": "flatctl paper reproduction v1",
        "command": command,
        "experiment": {
            "omegas_rad_s": list(e.omegas),
            "duration_s": e.duration,
            "dt_control_s": e.config.dt_control,
            "plant": e.config.physics.describe(),
            "allocator": e.config.allocator.name,
            "max_position_error_m": e.config.divergence.max_position_error,
            "min_k_B_z": e.config.divergence.min_k_B_z,
            "yaw_reference": _yaw_text(e.yaw),
            "params": {k: getattr(p, k) for k in ("m", "g", "L", "J_x", "J_y", "J_z", "k_F", "k_M", "s_max")},
        },
        "configurations": [],
        "claims": [c.__dict__ for c in claims],
    }
    for c in run.configurations:
        sw, free = run.bounded[c.key], run.unbounded[c.key]
        gains = c.spec.gains(p)
        out["configurations"].append(
            {
                "key": c.key,
                "label": c.label,
                "controller": c.controller,
                "poles": c.attitude_poles,
                "note": c.note,
                "designs": [
                    {
                        "loop": d.loop,
                        "requested": [[z.real, z.imag] for z in d.requested],
                        "realized": [[z.real, z.imag] for z in d.realized],
                        "gains": list(d.gains),
                    }
                    for d in gains.designs
                ],
                "breaking_point_rad_s": _bp_json(sw.breaking_point),
                "breaking_monotone": sw.breaking_point.monotone,
                "breaking_point_without_rotor_bounds_rad_s": _bp_json(free.breaking_point),
                "delta_growth_exponent": json_number(growth_exponent(sw.omegas, sw.delta, sw.ok)),
                "delta_m": sw.delta.tolist(),
                "status": [_status_text(sw, i) for i in range(len(sw.omegas))],
                "t_break_s": [json_number(v) for v in sw.result.t_break],
                "saturation_fraction": sw.result.saturation_fraction.tolist(),
                "first_saturation_s": [json_number(v) for v in sw.result.first_saturation],
                "without_rotor_bounds": {
                    "delta_m": free.delta.tolist(),
                    "status": [_status_text(free, i) for i in range(len(free.omegas))],
                },
            }
        )
    return out


def _results_csv(run: PaperRun) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(
        [
            "config",
            "label",
            "omega_rad_s",
            "delta_m",
            "status",
            "t_break_s",
            "saturation_fraction",
            "first_saturation_s",
            "delta_without_rotor_bounds_m",
            "status_without_rotor_bounds",
        ]
    )
    for c in run.configurations:
        sw, free = run.bounded[c.key], run.unbounded[c.key]
        for i, om in enumerate(sw.omegas):
            tb = sw.result.t_break[i]
            fs = sw.result.first_saturation[i]
            w.writerow(
                [
                    c.key,
                    c.label,
                    f"{om:g}",
                    repr(float(sw.delta[i])),
                    _status_text(sw, i),
                    "" if math.isnan(tb) else f"{tb:.2f}",
                    f"{sw.result.saturation_fraction[i]:.4f}",
                    "" if math.isnan(fs) else f"{fs:.2f}",
                    repr(float(free.delta[i])),
                    _status_text(free, i),
                ]
            )
    return buf.getvalue()


def _fmt_delta(sw, i: int) -> str:
    if sw.ok[i]:
        return f"{sw.delta[i]:.2e}"
    return f"✗ {sw.result.t_break[i]:.1f} s"


def _poles(designs) -> str:
    def z(c: complex) -> str:
        return f"{c.real:.3g}" if abs(c.imag) < 1e-9 * max(1, abs(c)) else f"{c.real:.3g}{c.imag:+.3g}j"

    rows = []
    for d in designs:
        rows.append(
            f"{d.loop}: requested {', '.join(z(c) for c in d.requested)}; realized "
            f"{', '.join(z(c) for c in d.realized)}"
        )
    return "<br>".join(rows)


def render_readme(run: PaperRun, claims: list[Claim], command: str) -> str:
    """The report text (figures referenced from ``figures/``)."""
    e = run.experiment
    p = e.params
    cfgs = run.configurations
    lines = [
        "# Reproduction of the paper's experiment",
        "",
        f"Generated by `{command}` — do not edit; rerun the command.  Numbers: `results.json`, `results.csv`.",
        "",
        "El Asslouj and Rastgoftar flew helices of angular speed w = 0 ... 2 rad/s (step 0.1) for T = 10 s in "
        "Gazebo with the Snap and Mellinger controllers at Delta t = 10 ms, with the poles of their Table "
        "'Used poles', and recorded the maximum tracking error delta and the breaking points.  flatctl flies the "
        f"same experiment in simulation (physics: {e.config.physics.name} plant; every configuration's sweep is one "
        "batch of vehicles).",
        "",
        "## Claims of the paper, checked against this run",
        "",
        "| # | claim (section) | evidence from this run | verdict |",
        "|---|---|---|---|",
    ]
    for c in claims:
        lines.append(f"| {c.number} | {c.claim} ({c.where}) | {c.evidence} | **{c.verdict}** |")
    lines += [
        "",
        "Verdicts are computed by `flatctl/studies/claims.py` from the data of this run.",
        "",
        "## Set-up",
        "",
        "| quantity | value | source |",
        "|---|---|---|",
    ]
    for sym, val, unit, what in p.describe():
        src = {
            "s_max": "flatctl's choice (the paper gives none)",
            "rotors": "the paper's vehicle",
            "layout": "the paper's '+' formation (section Quadcopter Model)",
            "s_hover": "derived",
            "T/W": "derived",
        }.get(sym, "Table I")
        lines.append(f"| {sym} ({what}) | {val} {unit} | {src} |")
    lines += [
        f"| helix | r = [cos(w sigma_T), sin(w sigma_T), 0.1 sigma_T], T = {e.duration:g} s, w in "
        f"{{{', '.join(f'{w:g}' for w in e.omegas)}}} rad/s | eq. (sigma) |",
        f"| yaw reference | {_yaw_text(e.yaw)} | flatctl's choice (the paper does not state it); `--yaw` |",
        f"| controller period | {e.config.dt_control * 1e3:g} ms, zero-order hold | the paper's Delta t |",
        f"| physics | {e.config.physics.describe()} | `--plant {e.config.physics.name}` (the paper used Gazebo) |",
        f"| rotor allocation | {e.config.allocator.name}: clip each squared rotor speed to [0, s_max^2] | the paper's |",
        "| initial state | hover at r_T(0) with the reference's attitude | |",
        f"| breaking | \\|r - r_T\\| > {e.config.divergence.max_position_error:g} m, k_B . k < "
        f"{e.config.divergence.min_k_B_z:g}, a non-finite state, or a controller singularity | flatctl's choice |",
        "| delta | max over the control instants of \\|r - r_T\\| (up to the break) | |",
        "",
        "### Readings where the paper is silent or wrong",
        "",
        "- **Mellinger gain convention.**  The paper does not say whether its Mellinger gains absorb m and J.  "
        "`plant`: gains scaled so that the linearized loops have exactly the requested poles; `monic`: gains are the "
        "coefficients of the monic polynomial, unscaled (then the realized poles differ, see the table below).  Both "
        "are run.  For the Snap controller both readings give the same gains (its design model has no m or J).",
        "- **Snap law.**  As printed, the law has a sign error in r''' and omits the reference's snap and yaw "
        "acceleration (see `reports/derivations/README.md`).  `paper` runs it exactly as printed, "
        "`paper, jerk sign fixed` fixes only the sign, `corrected` is the derived law (flatctl's default).  "
        "`midpoint hold` is flatctl's option to hold the thrust of the middle of each 10 ms step.",
        "- **Complex poles for the Snap controller and the Mellinger position loop**: the paper says it tried them but "
        "tabulates none; flatctl uses -10 ± 3j (Snap) and -5 ± 3j (Mellinger position).",
        "",
        "## Configurations, gains and realized closed-loop poles",
        "",
        "| configuration | note | poles (requested; realized by the linearized loop) |",
        "|---|---|---|",
    ]
    for c in cfgs:
        lines.append(f"| {c.label} | {c.note} | {_poles(c.spec.gains(p).designs)} |")
    lines += [
        "",
        "## Breaking points",
        "",
        "| configuration | breaking point w* [rad/s] | all runs above w* broken | how it broke | rotors saturated first at | "
        "w* without rotor bounds | delta growth below w* (delta ~ w^k) | delta just below w* [m] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in cfgs:
        sw, free = run.bounded[c.key], run.unbounded[c.key]
        bp = sw.breaking_point
        k = growth_exponent(sw.omegas, sw.delta, sw.ok)
        if not bp.broke:
            lines.append(
                f"| {c.label} | none up to {sw.omegas.max():g} | - | - | - | {_fmt_w(free.breaking_point)} | "
                f"k = {k:.2f} | - |"
            )
            continue
        i = sw.index(bp.omega_star)
        fs = sw.result.first_saturation[i]
        below = sw.delta[i - 1] if i > 0 and sw.ok[i - 1] else float("nan")
        lines.append(
            f"| {c.label} | {bp.omega_star:g} | {'yes' if bp.monotone else 'no'} | {sw.result.reason(i)} | "
            f"{'never' if math.isnan(fs) else f't = {fs:.2f} s'} | {_fmt_w(free.breaking_point)} | "
            f"{'-' if math.isnan(k) else f'k = {k:.2f}'} | {'-' if math.isnan(below) else f'{below:.2e}'} |"
        )
    lines += [
        "",
        "## Maximum tracking error delta [m] for every w and configuration",
        "",
        "✗ t: the run broke at time t (see `results.csv` for how).",
        "",
        "| w [rad/s] | " + " | ".join(c.key for c in cfgs) + " |",
        "|---|" + "---|" * len(cfgs),
    ]
    for i, om in enumerate(e.omegas):
        lines.append(f"| {om:g} | " + " | ".join(_fmt_delta(run.bounded[c.key], i) for c in cfgs) + " |")
    lines += ["", "## Figures", ""]
    for name, caption in FIGURES.items():
        lines += [f"### {caption}", "", f"![{name}](figures/{name}.png)", ""]
    return "\n".join(lines).rstrip() + "\n"


def _write_figures(run: PaperRun, fig_dir: Path) -> None:
    figures.pole_types(fig_dir / "pole_types.png")
    figures.tracking_error(run, fig_dir / "tracking_error.png")
    keys = ["snap-corrected", "mellinger-complex-monic", "mellinger-complex-plant"]
    figures.trajectories(run, 0.5, keys, fig_dir / "trajectory_3d.png", fig_dir / "components.png")
    figures.rotor_speeds_near_break(run, ["mellinger-real-plant", "mellinger-real-monic"], fig_dir / "rotor_speeds.png")
    figures.dataflow_snap(fig_dir / "dataflow_snap.png")
    figures.dataflow_mellinger(fig_dir / "dataflow_mellinger.png")


def reproduce(
    out_dir: Path,
    experiment: PaperExperiment = PaperExperiment(),
    command: str = COMMAND,
    progress: Callable[[str], None] | None = None,
    executor: Executor | None = None,
) -> ReproduceSummary:
    """Run the experiment and write the report folder ``out_dir`` (claimed before the run starts).

    ``executor``: where the batches fly (default this process; a Dask cluster gives the same bytes).
    """
    out_dir = Path(out_dir)
    with write_report(out_dir, "paper") as staging:
        run = run_paper(experiment, progress=progress, executor=executor)
        claims = check_claims(run)
        with staging() as tmp:
            _write_figures(run, tmp / "figures")
            if progress:
                progress("figures")
            (tmp / "results.json").write_text(
                json.dumps(_results_json(run, claims, command), indent=1, allow_nan=False) + "\n"
            )
            (tmp / "results.csv").write_text(_results_csv(run))
            (tmp / "README.md").write_text(render_readme(run, claims, command))
    return ReproduceSummary(out_dir, run, claims)


@click.command("paper")
@report_options("paper", "paper-quick")
@click.option("--quick", is_flag=True, help="A few helix speeds (0, 0.5, 1, 1.5) instead of the paper's 21.")
@click.option(
    "--yaw",
    type=click.Choice(["constant", "tangent"]),
    default="constant",
    show_default=True,
    help="Helix yaw reference: psi_T = 0, or facing the direction of travel.",
)
@click.option(
    "--max-error",
    type=click.FloatRange(min=0, min_open=True),
    default=2.0,
    show_default=True,
    help="Divergence threshold on |r - r_T| [m] (a run beyond it has broken).",
)
@click.option(
    "--plant",
    "plant_name",
    type=click.Choice(["builtin", "mujoco"]),
    default="builtin",
    show_default=True,
    help="Physics engine: flatctl's RK4 (builtin) or MuJoCo (the mujoco extra).",
)
@dask_option
def command(out, quiet, debug, quick, yaw, max_error, plant_name, dask_address, dask_timeout) -> None:
    """Reproduce the paper: helix sweep, breaking points, figures and the claims table."""
    import dataclasses

    from flatctl.simulation import DivergenceCriteria, SimConfig
    from flatctl.studies.paper import paper_configurations
    from flatctl.trajectories import ConstantYaw, TangentYaw

    def build():
        from flatctl.cli.options import make_plant

        base = PaperExperiment.quick() if quick else PaperExperiment()
        config = SimConfig(
            plant=make_plant(plant_name), divergence=DivergenceCriteria(max_position_error=max_error), record=True
        )
        return dataclasses.replace(base, config=config, yaw=TangentYaw() if yaw == "tangent" else ConstantYaw())

    experiment = run_command(debug, build)
    executor = run_command(debug, lambda: make_executor(dask_address, dask_timeout))
    target = out if out is not None else default_out("paper-quick" if quick else "paper")
    cmd = COMMAND + (" --quick" if quick else "")
    if out is not None and Path(out).resolve() != default_out("paper-quick" if quick else "paper").resolve():
        cmd += f" --out {out}"
    cmd += f" --plant {plant_name}" if plant_name != "builtin" else ""
    cmd += f" --yaw {yaw}" if yaw != "constant" else ""
    cmd += f" --max-error {max_error:g}" if max_error != 2.0 else ""
    n_steps = 2 * len(paper_configurations()) + 1
    with progress_bar(
        n_steps, f"{len(experiment.omegas)} helix speeds x {len(paper_configurations())} configurations", quiet
    ) as step:
        summary = run_command(
            debug, lambda: reproduce(target, experiment, command=cmd, progress=step, executor=executor)
        )
    for c in summary.claims:
        click.echo(f"claim {c.number}: {c.verdict} — {c.claim}")
    click.echo(f"report: {summary.out_dir / 'README.md'}")


if __name__ == "__main__":
    command(prog_name="python -m analysis.paper")
