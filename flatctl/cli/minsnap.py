"""``flatctl minsnap``: a minimum-snap reference through a waypoint file, optionally flown in simulation."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .options import build_params, params_options

FORMAT_HELP = """\b
Waypoint file (CSV, header row, one row per waypoint, SI units, radians):
  x,y,z             position [m] (required)
  t                 time of arrival [s] (optional; strictly increasing)
  psi               yaw [rad] (optional, default 0; a continuous angle)
  vx,vy,vz ax,ay,az jx,jy,jz psi_dot,psi_ddot
                    derivatives to pass with (optional; an empty cell is
                    free, and at the first/last waypoint means 0: rest)
Lines starting with # are comments."""


def _parse_times(text: str, n_segments: int) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(
            f"cannot read {text!r}: give segment durations in s, e.g. 1.5,2,1.5", param_hint="--times"
        ) from None
    if len(values) == 1:
        values = values * n_segments
    if len(values) != n_segments:
        raise click.BadParameter(
            f"{len(values)} duration(s) for {n_segments} segments: give one per segment, or a single value",
            param_hint="--times",
        )
    for j, v in enumerate(values):
        if not (math.isfinite(v) and v > 0):
            raise click.BadParameter(f"segment {j} duration must be finite and > 0 s, got {v!r}", param_hint="--times")
    return values


@click.command("minsnap", epilog=FORMAT_HELP)
@click.argument("waypoints", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--times",
    default=None,
    help="Segment durations [s], comma-separated (one value: every segment); overrides the file's t column.",
)
@click.option(
    "--optimize-times",
    is_flag=True,
    help="Optimize the segment durations (CasADi NLP), keeping the total time unless --rho is given.",
)
@click.option(
    "--rho",
    type=float,
    default=None,
    help="With --optimize-times: minimize J + RHO * total time (RHO in the units of J per second, J in m^2/s^7).",
)
@click.option("--min-time", is_flag=True, help="Shortest total time within the --feasible limits.")
@click.option(
    "--feasible",
    is_flag=True,
    help="Rotor-feasible: the flat-output map's rotor speeds stay in "
    "[margin, 1 - margin] s_max at every time (CasADi NLP, IPOPT).",
)
@click.option(
    "--margin",
    type=float,
    default=0.05,
    show_default=True,
    help="Fraction of the rotor speed range kept free at each end (with --feasible).",
)
@click.option("--tilt-max", type=float, default=None, help="With --feasible: largest tilt of the thrust axis [deg].")
@click.option("--body-rate-max", type=float, default=None, help="With --feasible: bound on |omega_i| [rad/s].")
@click.option("--thrust-min", type=float, default=None, help="With --feasible: lowest collective thrust [N].")
@click.option("--thrust-max", type=float, default=None, help="With --feasible: highest collective thrust [N].")
@click.option("--samples", type=int, default=12, show_default=True, help="Feasibility constraint points per segment.")
@click.option(
    "--corridor",
    type=float,
    default=None,
    help="Keep each segment inside its end points' bounding box grown by this half-width [m].",
)
@click.option("--degree", type=int, default=7, show_default=True, help="Polynomial degree (7..15).")
@click.option(
    "--yaw-cost",
    type=click.Choice(["jerk", "acceleration"]),
    default="jerk",
    show_default=True,
    help="Yaw derivative whose squared integral is minimized.",
)
@click.option(
    "--yaw-weight",
    type=float,
    default=1.0,
    show_default=True,
    help="Weight of the yaw cost (matters with time allocation or limits).",
)
@click.option(
    "--yaw-shortest",
    is_flag=True,
    help="Turn the short way between waypoint yaws (instead of the file's angles taken literally).",
)
@click.option(
    "--speed",
    type=float,
    default=1.0,
    show_default=True,
    help="Without times: initial guess of the durations, distance / SPEED [m/s].",
)
@click.option(
    "--backend",
    type=click.Choice(["auto", "kkt", "casadi-qp", "casadi-nlp"]),
    default="auto",
    show_default=True,
    help="Solver path.",
)
@click.option(
    "--qp-solver",
    type=click.Choice(["osqp", "proxqp", "qrqp", "qpoases"]),
    default="osqp",
    show_default=True,
    help="CasADi QP solver (casadi-qp backend).",
)
@click.option(
    "--simulate",
    "controllers",
    type=click.Choice(["snap", "mellinger", "lee"]),
    multiple=True,
    help="Fly the reference in simulation (repeatable).",
)
@click.option(
    "--gains-convention",
    "convention",
    type=click.Choice(["plant", "monic"]),
    default="plant",
    show_default=True,
    help="Mellinger gains scaled by m, J (plant) or monic.",
)
@click.option("--attitude-poles", default=None, help="Mellinger attitude poles: complex (default), real, or a list.")
@click.option(
    "--hold",
    type=float,
    default=0.5,
    show_default=True,
    help="Simulate this long [s] past the end of the reference (it rests there).",
)
@click.option("--dt-physics", type=float, default=0.001, show_default=True, help="RK4 step [s].")
@params_options
@click.option(
    "--save",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the trajectory as JSON (PolynomialTrajectory.load reads it).",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write a summary figure (PNG and SVG).",
)
def command(
    waypoints,
    times,
    optimize_times,
    rho,
    min_time,
    feasible,
    margin,
    tilt_max,
    body_rate_max,
    thrust_min,
    thrust_max,
    samples,
    corridor,
    degree,
    yaw_cost,
    yaw_weight,
    yaw_shortest,
    speed,
    backend,
    qp_solver,
    controllers,
    convention,
    attitude_poles,
    hold,
    dt_physics,
    s_max,
    thrust_to_weight,
    bidirectional,
    save,
    plot,
) -> None:
    """Minimum-snap reference through the waypoints in WAYPOINTS (CSV); print it, fly it, plot it."""
    import numpy as np

    from ..trajectories import (
        Backend,
        Corridor,
        FeasibilityLimits,
        FixedTimes,
        FixedTotalTime,
        InfeasibleProblemError,
        MinimumTime,
        MinSnapProblem,
        QPSolver,
        SnapTimeTradeoff,
        WaypointFileError,
        YawCost,
        read_waypoints,
    )
    from ..trajectories.minsnap import solve

    params = build_params(s_max, thrust_to_weight, bidirectional)
    try:
        wp = read_waypoints(waypoints)
    except WaypointFileError as exc:
        raise click.BadParameter(str(exc), param_hint="WAYPOINTS") from None
    if yaw_shortest:
        wp = wp.with_shortest_yaw()
    if not feasible:
        ctx = click.get_current_context()
        given = [
            f"--{name.replace('_', '-')}"
            for name in ("margin", "tilt_max", "body_rate_max", "thrust_min", "thrust_max", "samples")
            if ctx.get_parameter_source(name) is not click.core.ParameterSource.DEFAULT
        ]
        if given:
            raise click.UsageError(f"{', '.join(given)} set(s) a limit of the rotor-feasible problem: add --feasible")
    if rho is not None and not optimize_times:
        raise click.UsageError("--rho needs --optimize-times")
    if min_time and (optimize_times or rho is not None):
        raise click.UsageError("give either --min-time or --optimize-times, not both")
    if min_time and not feasible:
        raise click.UsageError("--min-time needs --feasible (the limits bound the time from below)")
    if backend in ("kkt", "casadi-qp") and (feasible or optimize_times or min_time):
        raise click.UsageError(f"--backend {backend} solves fixed-time problems without --feasible; use casadi-nlp")
    durations = None
    if times is not None:
        durations = _parse_times(times, wp.n_segments)
    elif wp.times is None:
        if not (optimize_times or min_time):
            raise click.UsageError(
                f"{waypoints} has no t column: give --times, or --optimize-times / --min-time (with a first guess "
                "of distance / --speed)"
            )
        try:
            durations = list(wp.nominal_durations(speed=speed))
        except ValueError as exc:
            raise click.BadParameter(str(exc), param_hint="--speed") from None
    try:
        if min_time:
            allocation = MinimumTime()
        elif optimize_times:
            allocation = SnapTimeTradeoff(rho=rho) if rho is not None else FixedTotalTime()
        else:
            allocation = FixedTimes()
        limits = None
        if feasible:
            limits = FeasibilityLimits(
                params=params,
                margin=margin,
                samples_per_segment=samples,
                check_points_per_segment=max(120, samples),
                tilt_max=None if tilt_max is None else math.radians(tilt_max),
                body_rate_max=body_rate_max,
                thrust_min=thrust_min,
                thrust_max=thrust_max,
            )
        problem = MinSnapProblem(
            wp,
            durations=durations,
            degree=degree,
            yaw_cost=YawCost[yaw_cost.upper()],
            yaw_weight=yaw_weight,
            time_allocation=allocation,
            feasibility=limits,
            corridor=None if corridor is None else Corridor.around_segments(wp, corridor),
        )
    except InfeasibleProblemError as exc:
        raise click.ClickException(str(exc)) from None
    except (ValueError, TypeError) as exc:
        raise click.BadParameter(str(exc)) from None
    try:
        result = solve(problem, Backend(backend), QPSolver(qp_solver))
    except InfeasibleProblemError as exc:
        raise click.ClickException(str(exc)) from None
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None

    from ..trajectories import check_feasibility
    from ..trajectories.feasibility import FeasibilityLimits as _FL

    traj = result.trajectory
    check = result.feasibility or check_feasibility(traj, _FL(params=params, margin=0.0, heading_margin=0.0))
    tt = np.linspace(traj.start_time, traj.duration, 2000)
    fo = traj.flat_output(tt)
    click.echo(f"course     : {waypoints} ({wp.n_points} waypoints, {wp.n_segments} segments)")
    click.echo(
        f"problem    : degree {degree}, continuity up to snap, yaw cost {yaw_cost}, "
        f"time allocation {type(allocation).__name__}"
        + (f", corridor +-{corridor:g} m" if corridor is not None else "")
    )
    click.echo(
        f"solver     : {result.backend.value} ({result.solver}), {result.status}, "
        f"{result.iterations} iterations, {result.wall_time:.3g} s"
    )
    if limits is not None:
        click.echo(f"limits     : {limits.describe()}")
        click.echo(f"             {result.constraint_points} constraint points, {result.refinements} refinement(s)")
    click.echo(f"durations  : {', '.join(f'{T:.4g}' for T in result.durations)} s (total {result.total_time:.4g} s)")
    click.echo(
        f"cost J     : {result.cost:.6g} (position {result.cost_position:.6g} m^2/s^7, yaw {result.cost_yaw:.6g})"
    )
    click.echo(
        f"max speed  : {np.max(np.linalg.norm(fo.r_dot, axis=1)):.4g} m/s, max acceleration "
        f"{np.max(np.linalg.norm(fo.r_ddot, axis=1)):.4g} m/s^2"
    )
    lo = -params.s_max if params.bidirectional else 0.0
    inside = check.rotor_range_violation <= 0
    click.echo(
        f"rotors     : reference needs {check.s_min:.4g} .. {check.s_max:.4g} rad/s "
        f"(vehicle range [{lo:g}, {params.s_max:g}]): {'inside' if inside else 'OUTSIDE the range'}"
    )
    if result.feasibility is not None:
        state = "hold" if result.feasibility.ok else "are VIOLATED"
        click.echo(
            f"dense check: the limits {state} on {check.t.shape[0]} points "
            f"(worst: {result.feasibility.worst}, violation {result.feasibility.violation:.3g})"
        )
    sims = []
    if controllers:
        from ..controllers.specs import spec_from_options
        from ..simulation import SimConfig, simulate

        for name in controllers:
            try:
                cascade = {} if name == "snap" else {"attitude_poles": attitude_poles, "convention": convention}
                spec = spec_from_options(name, **cascade)
                ctrl = spec.build(params)
                duration = round((traj.duration + hold) / 0.01) * 0.01  # whole control periods
                config = SimConfig(duration=duration, dt_physics=dt_physics, record=plot is not None)
            except (ValueError, TypeError) as exc:
                raise click.BadParameter(str(exc)) from None
            sim = simulate(ctrl, traj, params, config=config)
            sims.append((spec.label, sim))
            click.echo(
                f"simulate   : {spec.label}: delta = {sim.delta[0]:.4e} m, {sim.reason(0)}, rotors on a "
                f"bound in {100 * sim.saturation_fraction[0]:.1f} % of control steps"
            )
    if save is not None:
        click.echo(f"saved      : {traj.save(save)}")
    if plot is not None:
        from ..plots import plot_minsnap

        paths = plot_minsnap(result, plot, params, sims)
        click.echo(f"plot       : {', '.join(map(str, paths))}")
