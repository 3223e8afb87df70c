"""``flatctl poles``: linearized loops, pole-placement studies and the cascade-hypothesis report."""

from __future__ import annotations

from pathlib import Path

import click

from .options import build_params, params_options, parse_poles
from .reports import report_verb

CONTROLLERS = ("mellinger", "lee", "snap")
VARIANTS = ("corrected", "corrected-midpoint", "paper", "paper-fixed-sign")


def _spec(controller, variant, attitude_poles, position_poles, yaw_poles, convention):
    """Typed spec from CLI strings (strings end here)."""
    from ..controllers import PAPER_POLES, GainConvention, SnapLaw
    from ..controllers.specs import LeeSpec, MellingerSpec, SnapSpec

    if controller == "snap":
        if attitude_poles:
            raise click.BadParameter(
                "the Snap controller has no attitude loop; use --position-poles/--yaw-poles",
                param_hint="--attitude-poles",
            )
        law = {
            "corrected": SnapLaw.CORRECTED,
            "corrected-midpoint": SnapLaw(midpoint_hold=True),
            "paper": SnapLaw.PAPER,
            "paper-fixed-sign": SnapLaw.PAPER_FIXED_SIGN,
        }[variant]
        pos = parse_poles(position_poles, "--position-poles") if position_poles else PAPER_POLES.snap_position
        yaw = parse_poles(yaw_poles, "--yaw-poles") if yaw_poles else PAPER_POLES.snap_yaw
        return SnapSpec(law, pos, yaw)
    if yaw_poles:
        raise click.BadParameter(
            f"{controller} has no separate yaw loop; use --attitude-poles", param_hint="--yaw-poles"
        )
    if attitude_poles in (None, "complex"):
        att = PAPER_POLES.mellinger_attitude_complex
    elif attitude_poles == "real":
        att = PAPER_POLES.mellinger_attitude_real
    else:
        att = parse_poles(attitude_poles, "--attitude-poles")
    pos = parse_poles(position_poles, "--position-poles") if position_poles else PAPER_POLES.mellinger_position
    cls = LeeSpec if controller == "lee" else MellingerSpec
    return cls(att, pos, GainConvention(convention))


def _controller_options(f):
    f = click.option(
        "--gains-convention",
        "convention",
        type=click.Choice(["plant", "monic"]),
        default="plant",
        show_default=True,
        help="Mellinger/Lee gains scaled by m, J (plant) or monic coefficients.",
    )(f)
    f = click.option(
        "--variant",
        type=click.Choice(VARIANTS),
        default="corrected",
        show_default=True,
        help="Snap law (see `flatctl simulate`; corrected-midpoint: the mid-step thrust hold).",
    )(f)
    f = click.option("--yaw-poles", default=None, help="Snap yaw poles, e.g. -10,-10.")(f)
    f = click.option(
        "--position-poles", default=None, help="Position poles: -5,-5 (Mellinger/Lee, default) or 4 poles (Snap)."
    )(f)
    f = click.option(
        "--attitude-poles",
        default=None,
        help="Mellinger/Lee attitude poles: complex (-0.5±3j, default), real (-1,-1), or a list.",
    )(f)
    f = click.option("--controller", type=click.Choice(CONTROLLERS), default="mellinger", show_default=True)(f)
    return f


@click.group("poles")
def command() -> None:
    """Linearized loops, pole-placement studies and the cascade-hypothesis report."""


@command.command("analyze")
@_controller_options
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
@click.option("--dt", type=float, default=0.01, show_default=True, help="Control period of the sampled loop [s].")
@params_options
def analyze(
    controller,
    attitude_poles,
    position_poles,
    yaw_poles,
    variant,
    convention,
    where,
    omega,
    t,
    dt,
    s_max,
    thrust_to_weight,
    bidirectional,
) -> None:
    """Linearize one configuration: eigenvalues (requested, realized), separation, margins."""
    import numpy as np

    from ..controllers.specs import SnapSpec
    from ..linearization.closed_loop import BreakPoint
    from ..linearization.linearize import OperatingPoint, linearize, time_scales
    from ..trajectories import Helix

    params = build_params(s_max, thrust_to_weight, bidirectional)
    try:
        spec = _spec(controller, variant, attitude_poles, position_poles, yaw_poles, convention)
        at = (
            OperatingPoint.hover()
            if where == "hover"
            else OperatingPoint.on(Helix(omega), t, f"helix w={omega:g}, t={t:g} s")
        )
        lin = linearize(spec, params, at, dt)
    except (ValueError, TypeError) as exc:
        raise click.BadParameter(str(exc)) from exc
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
    cascaded = not isinstance(spec, SnapSpec)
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
            click.echo(
                f"  {m.channel:18s} {'sampled   ' if sampled else 'continuous'}  PM {m.phase_margin:8.3g} deg"
                f" @ {m.gain_crossover:8.4g} rad/s  DM {1e3 * m.delay_margin:8.3g} ms  "
                f"GM x{m.gain_margin_down:.3g} .. x{m.gain_margin_up:.3g}"
                f"{'' if m.closed_loop_stable else '  (closed loop unstable)'}"
            )


def _parse_list(text: str, name: str) -> tuple[float, ...]:
    try:
        if ":" in text:
            a, b, c = (float(x) for x in text.split(":"))
            if c <= 0 or b < a:
                raise ValueError
            n = int(round((b - a) / c)) + 1
            return tuple(round(a + k * c, 10) for k in range(n))
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as exc:
        raise click.BadParameter(
            f"cannot read {text!r}: use a list 0.5,1,2 or start:stop:step", param_hint=name
        ) from exc


@command.command("study")
@_controller_options
@click.option(
    "--loop",
    type=click.Choice(["attitude", "position", "yaw"]),
    default="attitude",
    show_default=True,
    help="Which loop's poles the grid varies (attitude/position for Mellinger and Lee; position/yaw for Snap).",
)
@click.option("--wn-min", type=float, default=1.0, show_default=True, help="Smallest natural frequency [rad/s].")
@click.option("--wn-max", type=float, default=300.0, show_default=True, help="Largest natural frequency [rad/s].")
@click.option("--n-wn", type=int, default=20, show_default=True, help="Number of natural frequencies (geometric).")
@click.option("--zetas", default=None, help="Damping ratios, e.g. 0.3,0.7,1,2 (default: 20 values 0.1 .. 5).")
@click.option("--omegas", default="0:2:0.1", show_default=True, help="Helix sweep w [rad/s]: list or start:stop:step.")
@click.option("--duration", type=float, default=10.0, show_default=True, help="Helix duration T [s].")
@click.option("--chunk-size", type=int, default=2048, show_default=True, help="Runs per batched simulate call.")
@click.option(
    "--dask",
    "dask_address",
    default=None,
    metavar="ADDRESS",
    help="Send the chunks to a Dask scheduler (e.g. tcp://host:8786) instead of this process.",
)
@click.option("--no-linear", is_flag=True, help="Skip the hover linearization of every grid point.")
@click.option(
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the result (.npz; flatctl.studies.poles.StudyResult.load).",
)
@params_options
def study(
    controller,
    attitude_poles,
    position_poles,
    yaw_poles,
    variant,
    convention,
    loop,
    wn_min,
    wn_max,
    n_wn,
    zetas,
    omegas,
    duration,
    chunk_size,
    dask_address,
    no_linear,
    out,
    s_max,
    thrust_to_weight,
    bidirectional,
) -> None:
    """Grid of pole pairs (w_n x zeta) x the helix sweep: delta(w) and breaking points, batched."""
    import time

    import numpy as np

    from ..studies.executors import DaskExecutor, LocalExecutor
    from ..studies.poles import DEFAULT_DAMPING, HelixSweep, PoleGrid, PoleStudy, StudyLoop, run_study

    params = build_params(s_max, thrust_to_weight, bidirectional)
    try:
        spec = _spec(controller, variant, attitude_poles, position_poles, yaw_poles, convention)
        grid = PoleGrid.geometric(wn_min, wn_max, n_wn, _parse_list(zetas, "--zetas") if zetas else DEFAULT_DAMPING)
        st = PoleStudy(
            spec, StudyLoop(loop), grid, HelixSweep(_parse_list(omegas, "--omegas"), duration=duration), params
        )
        executor = DaskExecutor(dask_address) if dask_address else LocalExecutor()
        if chunk_size < 1:
            raise ValueError(f"--chunk-size must be >= 1, got {chunk_size}")
    except (ValueError, TypeError) as exc:
        raise click.BadParameter(str(exc)) from exc
    click.echo(
        f"study      : {st.label} of {spec.label}: {st.n_runs} runs in chunks of {chunk_size} on {executor.describe()}"
    )
    t0 = time.perf_counter()
    res = run_study(
        st,
        executor,
        chunk_size,
        progress=lambda d, n: click.echo(f"  chunk {d}/{n}  {time.perf_counter() - t0:6.1f} s"),
        linear=not no_linear,
    )
    click.echo(f"wall time  : {time.perf_counter() - t0:.1f} s (simulations {res.wall_time:.1f} s)")
    bp = res.breaking_point
    z = grid.damping_ratios
    click.echo("breaking point w [rad/s] ('-': none broke); rows w_n [rad/s], columns zeta:")
    click.echo("          " + " ".join(f"{v:>5g}" for v in z))
    for i, wn in enumerate(grid.natural_frequencies):
        cells = " ".join("    -" if np.isnan(b) else f"{b:5.2g}" for b in bp[i])
        click.echo(f"{wn:9.3g} {cells}")
    if out is not None:
        click.echo(f"saved      : {res.save(out)}")


command.add_command(report_verb("report", "poles", "Regenerate reports/poles/: studies, linearizations, the verdict."))
