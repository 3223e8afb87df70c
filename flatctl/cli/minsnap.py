"""``flatctl minsnap``: a minimum-snap reference through a waypoint file, optionally flown in simulation."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .errors import BadInput, debug_option, guarded
from .options import build_params, given, params_options

FORMAT_HELP = """\b
Waypoint file (CSV, UTF-8, header row, one row per waypoint, SI units, radians):
  x,y,z             position [m] (required)
  t                 time of arrival [s] (optional; t >= 0, strictly increasing)
  psi               yaw [rad] (optional, default 0; a continuous angle)
  vx,vy,vz ax,ay,az jx,jy,jz psi_dot,psi_ddot
                    derivatives to pass with (optional; an empty cell is
                    free, and at the first/last waypoint means 0: rest)
Lines starting with # are comments; at most 100000 waypoints."""

#: Extensions of the output files.
SAVE_FORMATS = (".json",)
PLOT_FORMATS = (".png", ".pdf", ".svg")
#: Options that set a limit of the rotor-feasible problem (they need --feasible).
FEASIBLE_OPTIONS = ("margin", "tilt_max", "body_rate_max", "thrust_min", "thrust_max", "samples")
#: Options of the simulation (they need --simulate).
SIMULATION_OPTIONS = ("hold", "dt_physics")
#: FeasibilityLimits fields and the options that set them (to name the option in an error).
_LIMIT_OPTIONS = (
    ("margin", "--margin"),
    ("thrust_min", "--thrust-min"),
    ("thrust_max", "--thrust-max"),
    ("tilt_max", "--tilt-max"),
    ("body_rate_max", "--body-rate-max"),
    ("samples_per_segment", "--samples"),
)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _in_range(option: str, value, ok: bool, allowed: str) -> None:
    if not ok:
        raise BadInput(f"{option} must lie in {allowed}, got {value!r}")


def _parse_times(text: str, n_segments: int) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise BadInput(f"--times: cannot read {text!r}; give segment durations in s, e.g. 1.5,2,1.5") from None
    if not values:
        raise BadInput(f"--times: no durations in {text!r}; give segment durations in s, e.g. 1.5,2,1.5")
    if len(values) == 1:
        values = values * n_segments
    if len(values) != n_segments:
        raise BadInput(
            f"--times: {len(values)} duration(s) for {n_segments} segments: give one per segment, or a single value"
        )
    for j, v in enumerate(values):
        if not (math.isfinite(v) and v > 0):
            raise BadInput(f"--times: segment {j} duration must be finite and > 0 s (allowed (0, inf)), got {v!r}")
    return values


def _check_options(ctx: click.Context, o: dict) -> None:
    """Every check that needs no file: ranges, combinations, options that do not apply (BadInput)."""
    set_by_user = given(ctx, o)
    _in_range("--degree", o["degree"], 7 <= o["degree"] <= 15, "[7, 15] (minimum snap needs 7)")
    y = o["yaw_weight"]
    _in_range("--yaw-weight", y, math.isfinite(y) and y > 0, "(0, inf)")
    v = o["speed"]
    _in_range("--speed", v, math.isfinite(v) and v > 0, "(0, inf) m/s")
    if o["rho"] is not None:
        _in_range("--rho", o["rho"], math.isfinite(o["rho"]) and o["rho"] > 0, "(0, inf) (units of J per second)")
        if not o["optimize_times"]:
            raise BadInput("--rho needs --optimize-times (it prices the total time of the time allocation)")
    if o["min_time"] and (o["optimize_times"] or o["rho"] is not None):
        raise BadInput("give either --min-time or --optimize-times, not both")
    if o["min_time"] and not o["feasible"]:
        raise BadInput("--min-time needs --feasible (the limits bound the time from below)")
    if not o["feasible"]:
        extra = [_flag(n) for n in FEASIBLE_OPTIONS if n in set_by_user]
        if extra:
            raise BadInput(f"{', '.join(extra)} set(s) a limit of the rotor-feasible problem: add --feasible")
    m = o["margin"]
    _in_range("--margin", m, math.isfinite(m) and 0.0 <= m < 0.5, "[0, 0.5) (a fraction of s_max)")
    if o["tilt_max"] is not None:
        t = o["tilt_max"]
        _in_range("--tilt-max", t, math.isfinite(t) and 0 < t < 90, "(0, 90) deg")
    if o["body_rate_max"] is not None:
        w = o["body_rate_max"]
        _in_range("--body-rate-max", w, math.isfinite(w) and w > 0, "(0, inf) rad/s")
    for name in ("thrust_min", "thrust_max"):
        if o[name] is not None:
            _in_range(_flag(name), o[name], math.isfinite(o[name]) and o[name] > 0, "(0, inf) N")
    if o["thrust_min"] is not None and o["thrust_max"] is not None and o["thrust_min"] >= o["thrust_max"]:
        raise BadInput(f"--thrust-min ({o['thrust_min']:g} N) must be below --thrust-max ({o['thrust_max']:g} N)")
    _in_range("--samples", o["samples"], o["samples"] >= 2, "[2, inf) points per segment")
    if o["corridor"] is not None:
        c = o["corridor"]
        _in_range("--corridor", c, math.isfinite(c) and c > 0, "(0, inf) m")
    nonlinear = o["feasible"] or o["optimize_times"] or o["min_time"]
    backend = o["backend"]
    if backend in ("kkt", "casadi-qp") and nonlinear:
        raise BadInput(
            f"--backend {backend} solves fixed-time problems without --feasible; use --backend casadi-nlp (or auto)"
        )
    if backend == "kkt" and o["corridor"] is not None:
        raise BadInput("--backend kkt cannot keep a --corridor (no inequalities); use --backend casadi-qp (or auto)")
    resolved = (
        backend if backend != "auto" else ("casadi-nlp" if nonlinear else "casadi-qp" if o["corridor"] else "kkt")
    )
    if "qp_solver" in set_by_user and resolved != "casadi-qp":
        raise BadInput(
            f"--qp-solver applies to the CasADi QP only (--backend casadi-qp, or auto with --corridor and fixed "
            f"times); this problem is solved by {resolved}"
        )
    if not o["controllers"]:
        extra = [_flag(n) for n in SIMULATION_OPTIONS if n in set_by_user]
        if extra:
            raise BadInput(f"{', '.join(extra)} set(s) the simulation: add --simulate CONTROLLER")
    h = o["hold"]
    _in_range("--hold", h, math.isfinite(h) and h >= 0, "[0, inf) s")
    if o["controllers"]:  # the simulator is imported only to simulate
        from ..simulation import SimConfig

        dt = o["dt_physics"]
        try:
            SimConfig(duration=1.0, dt_physics=dt)  # the simulator's own rule: > 0, dividing the 10 ms period
        except ValueError:
            raise BadInput(
                f"--dt-physics must lie in (0, 0.01] s and divide the 10 ms control period, got {dt!r}"
            ) from None


class _Infeasible(click.ClickException):
    """No reference meets the problem's constraints: a result, exit status 1 (not bad input)."""


def _solve(problem, backend, qp_solver):
    from ..trajectories import InfeasibleProblemError
    from ..trajectories.minsnap import solve

    try:
        return solve(problem, backend, qp_solver)
    except InfeasibleProblemError as exc:
        raise _Infeasible(str(exc)) from exc


def _limits_error(exc: ValueError) -> BadInput:
    """A FeasibilityLimits error, named by the option that set the field."""
    text = str(exc)
    for field, option in _LIMIT_OPTIONS:
        if f"FeasibilityLimits.{field} " in text or f"FeasibilityLimits.{field} =" in text:
            return BadInput(f"{option}: {text}")
    return BadInput(f"--feasible: {text}")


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
    type=click.Path(path_type=Path),
    default=None,
    help="Write the trajectory as .json (PolynomialTrajectory.load reads it).",
)
@click.option(
    "--plot",
    type=click.Path(path_type=Path),
    default=None,
    help="Write a summary figure: .png, .pdf or .svg.",
)
@debug_option
@click.pass_context
def command(
    ctx,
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
    debug,
) -> None:
    """Minimum-snap reference through the waypoints in WAYPOINTS (CSV); print it, fly it, plot it."""
    _check_options(ctx, ctx.params)  # before any work
    import numpy as np

    from ..trajectories import (
        Backend,
        Corridor,
        FeasibilityLimits,
        FixedTimes,
        FixedTotalTime,
        MinimumTime,
        MinSnapProblem,
        QPSolver,
        SnapTimeTradeoff,
        WaypointFileError,
        YawCost,
        read_waypoints,
    )

    params = build_params(s_max, thrust_to_weight, bidirectional)
    from ..io import OutputError, check_output_file

    for path, option, formats in ((save, "--save", SAVE_FORMATS), (plot, "--plot", PLOT_FORMATS)):
        if path is not None:
            try:
                check_output_file(path, option, formats)
            except OutputError as exc:
                raise BadInput(str(exc)) from None
    try:
        wp = read_waypoints(waypoints)
    except WaypointFileError as exc:
        raise BadInput(f"WAYPOINTS: {exc}") from None
    if yaw_shortest:
        wp = wp.with_shortest_yaw()
    durations = None
    optimized = optimize_times or min_time
    if times is not None:
        durations = _parse_times(times, wp.n_segments)
    elif wp.times is None:
        if not optimized:
            raise BadInput(
                f"WAYPOINTS: {waypoints} has no t column: give --times, or --optimize-times / --min-time (with a "
                "first guess of distance / --speed)"
            )
        durations = list(wp.nominal_durations(speed=speed))
    if "speed" in given(ctx, ["speed"]) and not (times is None and wp.times is None and optimized):
        raise BadInput(
            "--speed sets the first guess of optimized times of a course without times (no t column, no --times); "
            "it does not apply here"
        )
    if min_time:
        allocation = MinimumTime()
    elif optimize_times:
        allocation = SnapTimeTradeoff(rho=rho) if rho is not None else FixedTotalTime()
    else:
        allocation = FixedTimes()
    limits = None
    if feasible:
        try:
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
        except ValueError as exc:
            raise _limits_error(exc) from None
    try:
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
        _ = problem.constraint_set  # fixed derivatives that over-determine a segment: the file
    except (ValueError, TypeError) as exc:  # the options are checked: what is left is the course
        raise BadInput(f"WAYPOINTS: {exc}") from None
    # no reference meets the limits: _Infeasible, exit 1; any other failure: one line (guarded)
    result = guarded(debug, lambda: _solve(problem, Backend(backend), QPSolver(qp_solver)))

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
        click.echo(f"saved      : {guarded(debug, lambda: traj.save(save))}")
    if plot is not None:
        from ..plots import plot_minsnap

        paths = guarded(debug, lambda: plot_minsnap(result, plot, params, sims))
        click.echo(f"plot       : {', '.join(map(str, paths))}")
