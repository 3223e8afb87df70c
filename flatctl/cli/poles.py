"""``flatctl poles``: linearized loops, pole-placement studies and the cascade-hypothesis report."""

from __future__ import annotations

import math
from pathlib import Path

import click

from .errors import BadInput, debug_option, guarded
from .options import (
    build_params,
    controller_options,
    controller_spec,
    dask_option,
    given,
    make_executor,
    params_options,
    parse_float_list,
)
from .reports import report_verb


@click.group("poles")
def command() -> None:
    """Linearized loops, pole-placement studies and the cascade-hypothesis report."""


def _fmt(x: float, fmt: str) -> str:
    return format(x, fmt) if math.isfinite(x) else ("inf" if x > 0 else "-")


@command.command("analyze")
@controller_options(default="mellinger")
@click.option(
    "--at",
    "where",
    type=click.Choice(["hover", "helix"]),
    default="hover",
    show_default=True,
    help="Operating point: hover, or an instant of the paper's helix.",
)
@click.option("--omega", type=float, default=1.0, show_default=True, help="Helix w [rad/s] (with --at helix).")
@click.option("--t", "t", type=float, default=5.0, show_default=True, help="Helix instant [s] (with --at helix).")
@click.option(
    "--dt-control", type=float, default=0.01, show_default=True, help="Control period of the sampled loop [s], (0, 1]."
)
@params_options
@debug_option
@click.pass_context
def analyze(ctx: click.Context, **kwargs) -> None:
    """Linearize one configuration: eigenvalues (requested, realized), separation, margins."""
    import numpy as np

    from ..controllers.specs import Loop
    from ..linearization.closed_loop import BreakPoint
    from ..linearization.linearize import OperatingPoint, linearize, time_scales
    from ..trajectories import Helix

    debug = kwargs.pop("debug")
    spec = controller_spec(ctx, kwargs)
    params = build_params(kwargs.pop("s_max"), kwargs.pop("thrust_to_weight"), kwargs.pop("bidirectional"))
    where, omega, t, dt = kwargs.pop("where"), kwargs.pop("omega"), kwargs.pop("t"), kwargs.pop("dt_control")
    if where == "hover" and given(ctx, ("omega", "t")):
        raise BadInput("--omega and --t apply to --at helix only")
    if not (math.isfinite(dt) and 0 < dt <= 1.0):
        raise BadInput(f"--dt-control must be in (0, 1] s, got {dt!r}")
    if where == "helix":
        if not (math.isfinite(omega) and abs(omega) <= 100):
            raise BadInput(f"--omega must be finite with |w| <= 100 rad/s, got {omega!r}")
        if not (math.isfinite(t) and 0 <= t <= Helix(omega).duration):
            raise BadInput(f"--t must be in [0, {Helix(omega).duration:g}] s (the helix), got {t!r}")

    def run():
        at = (
            OperatingPoint.hover()
            if where == "hover"
            else OperatingPoint.on(Helix(omega), t, f"helix w={omega:g}, t={t:g} s")
        )
        return at, linearize(spec, params, at, dt)

    at, lin = guarded(debug, run)
    click.echo(f"controller : {spec.label}")
    click.echo(f"at         : {at.label}")
    for d in spec.gains(params).designs:
        req = ", ".join(f"{z:.4g}" for z in d.requested)
        got = ", ".join(f"{z:.4g}" for z in d.realized)
        click.echo(f"  design {d.loop}: requested [{req}] realized [{got}]")
    click.echo("closed loop, continuous eigenvalues [1/s]:")
    click.echo("  " + ", ".join(f"{z:.4g}" for z in lin.eigenvalues))
    click.echo(f"  max Re = {lin.max_real:.4g} 1/s ({'stable' if lin.max_real < 0 else 'UNSTABLE'})")
    click.echo(f"closed loop, sampled (dt = {dt:g} s, ZOH), log(z)/dt [1/s]:")
    click.echo("  " + ", ".join(f"{z:.4g}" for z in lin.sampled_eigenvalues_s))
    click.echo(f"  max |z| = {lin.spectral_radius:.6g} ({'stable' if lin.spectral_radius < 1 else 'UNSTABLE'})")
    if np.linalg.norm(lin.forcing) > 1e-9:
        click.echo(f"forcing    : |error derivative at zero error| = {np.linalg.norm(lin.forcing):.4g}")
    cascaded = Loop.ATTITUDE in dict(spec.loops)
    if cascaded:
        ts = time_scales(spec, params)
        click.echo(
            f"separation : {ts.separation:.4g} (slowest attitude rate {ts.attitude_rate:.4g} 1/s / "
            f"fastest position rate {ts.position_rate:.4g} 1/s)"
        )
    breaks = (
        [BreakPoint.TORQUE, BreakPoint.FORCE]
        if cascaded
        else [BreakPoint.TORQUE, BreakPoint.SNAP, BreakPoint.YAW_ACCELERATION]
    )
    click.echo("loop margins (loop broken at one channel, others closed):")
    for bp in breaks:
        for sampled in (False, True):
            m = lin.margins(bp, 0, sampled)
            if math.isfinite(m.gain_crossover):
                pm = f"PM {m.phase_margin:8.3g} deg @ {m.gain_crossover:8.4g} rad/s  DM {1e3 * m.delay_margin:8.3g} ms"
            else:
                pm = "no gain crossover (loop gain below 1 at every frequency: PM and DM undefined)"
            click.echo(
                f"  {m.channel:18s} {'sampled   ' if sampled else 'continuous'}  {pm}  "
                f"GM x{_fmt(m.gain_margin_down, '.3g')} .. x{_fmt(m.gain_margin_up, '.3g')}"
                f"{'' if m.closed_loop_stable else '  (closed loop unstable)'}"
            )


@command.command("study")
@controller_options(default="mellinger")
@click.option(
    "--loop",
    type=click.Choice(["attitude", "position", "yaw"]),
    default="attitude",
    show_default=True,
    help="Which loop's poles the grid varies (attitude/position for Mellinger and Lee; position/yaw for Snap).",
)
@click.option("--wn-min", type=float, default=1.0, show_default=True, help="Smallest natural frequency [rad/s].")
@click.option("--wn-max", type=float, default=300.0, show_default=True, help="Largest natural frequency [rad/s].")
@click.option(
    "--n-wn", type=click.IntRange(1, 1000), default=20, show_default=True, help="Number of natural frequencies."
)
@click.option("--zetas", default=None, help="Damping ratios, e.g. 0.3,0.7,1,2 (default: 20 values 0.1 .. 5).")
@click.option("--omegas", default="0:2:0.1", show_default=True, help="Helix sweep w [rad/s]: list or start:stop:step.")
@click.option("--duration", type=float, default=10.0, show_default=True, help="Helix duration T [s].")
@click.option(
    "--chunk-size", type=click.IntRange(min=1), default=2048, show_default=True, help="Runs per batched simulation."
)
@dask_option
@click.option("--no-linear", is_flag=True, help="Skip the hover linearization of every grid point.")
@click.option(
    "--save",
    type=click.Path(path_type=Path),
    default=None,
    help="Write the result as .npz (flatctl.studies.poles.StudyResult.load reads it back).",
)
@click.option("--quiet", is_flag=True, help="No progress bar.")
@params_options
@debug_option
@click.pass_context
def study(ctx: click.Context, **kwargs) -> None:
    """Grid of pole pairs (w_n x zeta) x the helix sweep: delta(w) and breaking points, batched."""
    import numpy as np

    from ..controllers.specs import Loop
    from ..io import check_output_file
    from ..studies.poles import DEFAULT_DAMPING, PoleGrid, PoleStudy, run_study
    from ..studies.sweep import HelixSweep
    from .progress import progress_bar

    debug, quiet, save = kwargs.pop("debug"), kwargs.pop("quiet"), kwargs.pop("save")
    spec = controller_spec(ctx, kwargs)
    params = build_params(kwargs.pop("s_max"), kwargs.pop("thrust_to_weight"), kwargs.pop("bidirectional"))
    loop = Loop(kwargs.pop("loop"))
    zetas = parse_float_list(kwargs["zetas"], "--zetas") if kwargs["zetas"] is not None else DEFAULT_DAMPING
    omegas = parse_float_list(kwargs["omegas"], "--omegas")
    duration, chunk_size = kwargs["duration"], kwargs["chunk_size"]
    if loop not in dict(spec.loops):
        have = ", ".join(lp.value for lp, _ in spec.loops)
        raise BadInput(f"--loop {loop.value}: the {spec.name} controller has no such loop (its loops: {have})")
    wn_min, wn_max = kwargs["wn_min"], kwargs["wn_max"]
    if not (math.isfinite(wn_min) and math.isfinite(wn_max) and 0 < wn_min <= wn_max):
        raise BadInput(f"--wn-min and --wn-max must satisfy 0 < wn-min <= wn-max < inf rad/s, got {wn_min}, {wn_max}")
    if not all(z > 0 for z in zetas):
        raise BadInput(f"--zetas must all be > 0 (zeta >= 1 gives real pairs), got {zetas}")
    if not all(0 <= w <= 100 for w in omegas):
        raise BadInput(f"--omegas must lie in [0, 100] rad/s, got {omegas}")
    if not (math.isfinite(duration) and duration >= 0.01):
        raise BadInput(f"--duration must be at least one control period (0.01 s), got {duration!r}")
    if save is not None:
        guarded(debug, lambda: check_output_file(save, "--save", (".npz",)))
    executor = make_executor(kwargs["dask_address"], kwargs["dask_timeout"], debug)

    def build():
        grid = PoleGrid.geometric(wn_min, wn_max, kwargs["n_wn"], zetas)
        return grid, PoleStudy(spec, loop, grid, HelixSweep(omegas, duration=duration), params)

    grid, st = guarded(debug, build)
    n_chunks = -(-st.n_runs // chunk_size)
    click.echo(
        f"study      : {st.label} of {spec.label}: {st.n_runs} runs in {n_chunks} chunk(s) on {executor.describe()}"
    )
    with progress_bar(n_chunks, "chunks", quiet) as advance:
        res = guarded(
            debug,
            lambda: run_study(
                st, executor, chunk_size, progress=lambda d, n: advance(), linear=not kwargs["no_linear"]
            ),
        )
    click.echo(f"simulations: {res.wall_time:.1f} s")
    bp = res.breaking_point
    z = grid.damping_ratios
    click.echo("breaking point w [rad/s] ('-': none broke); rows w_n [rad/s], columns zeta:")
    click.echo("          " + " ".join(f"{v:>5g}" for v in z))
    for i, wn in enumerate(grid.natural_frequencies):
        cells = " ".join("    -" if np.isinf(b) else f"{b:5.2g}" for b in bp[i])
        click.echo(f"{wn:9.3g} {cells}")
    if save is not None:
        click.echo(f"saved      : {guarded(debug, lambda: res.save(save))}")


command.add_command(report_verb("report", "poles", "Regenerate reports/poles/: studies, linearizations, the verdict."))
